"""The ``pulse`` leader rule, added the new way (one module + its registration + tests): a
periodic kick. The leader's heading h_L(t) is rotated by φ at t_I, t_I + P, t_I + 2P, ... (like
``kick`` each time: the state at that step itself, free dynamics in between), P =
``pulse_period``. The rule schedules its next pulse itself (``follow_up``); any later command for
the same leaders (``release``, say) ends the train.

A periodic signal source: with delay τ each pulse reaches the leader's neighbours τ + 1 steps
after it is emitted, as a kick does (Sec. IV).
"""
from __future__ import annotations

import dataclasses

from ...spec import Field, Spec
from ..parts import RULES, Rule
from .paper import rotate_headings

PULSE_PERIOD = Field("pulse_period", 100, Spec(
    "P", "period of leader_rule = pulse: the leader is kicked by φ every P steps from t_I",
    "steps", low=1, high=10**12))


def _pulse(controls, idx, angle, headings):
    rotate_headings(headings, idx, angle)
    controls.driven[idx], controls.rotation[idx] = False, 0.0


def _next_pulse(cmd, params):
    return dataclasses.replace(cmd, step=cmd.step + params.pulse_period)


RULES.register(Rule("pulse", "kicked by φ every pulse_period steps", _pulse,
                    follow_up=_next_pulse, fields=(PULSE_PERIOD,), impulse=True,
                    topic_doc="pulse: kicked by data rad, again every pulse_period steps "
                              "(the running scenario's P) until a later command"))
