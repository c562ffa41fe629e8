"""A leader rule defined OUTSIDE the package, loaded with ``DELAY_VICSEK_PARTS=plugin_rule_zigzag``
(tests/test_rule_plugin.py): the proof that a new rule is one module, its registration and its
tests, with no edit of any module of delay_vicsek_ros.

``zigzag``: the leader is kicked by +φ at t_I, by −φ at t_I + Z, by +φ at t_I + 2Z, ... (Z =
``zigzag_period``): a heading that zigzags about its course. Each kick is the state at that step
itself (like ``kick``), free dynamics in between; a later command for the leader ends it.
"""
from __future__ import annotations

import dataclasses

from delay_vicsek_ros.engine.parts import RULES, Rule
from delay_vicsek_ros.engine.rules.paper import rotate_headings
from delay_vicsek_ros.spec import Field, Spec

ZIGZAG_PERIOD = Field("zigzag_period", 20, Spec(
    "Z", "period of leader_rule = zigzag: the leader is kicked by +φ, −φ, +φ, ... every Z "
    "steps from t_I", "steps", low=1, high=10**6))


def _zigzag(controls, idx, angle, headings):
    rotate_headings(headings, idx, angle)
    controls.driven[idx], controls.rotation[idx] = False, 0.0


def _next(cmd, params):
    return dataclasses.replace(cmd, step=cmd.step + params.zigzag_period, angle=-cmd.angle)


RULES.register(Rule("zigzag", "kicked by +φ, −φ, ... every zigzag_period steps", _zigzag,
                    follow_up=_next, fields=(ZIGZAG_PERIOD,), impulse=True,
                    topic_doc="zigzag: kicked by data rad, then by -data, +data, ... every "
                              "zigzag_period steps"))
