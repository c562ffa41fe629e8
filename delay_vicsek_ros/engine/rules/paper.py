"""The paper's five leader rules as registered rule objects.

* ``turn``  — v_L(t+1) = T_φ v_L(t) for every later step (Eq. 3: noiseless, no interaction).
* ``kick``  — h_L(t) is rotated by φ once (the state at step t itself), then free dynamics
  (Sec. IV). With delay τ the neighbours see it in their step t+τ -> t+τ+1.
* ``hold``  — h_L(t) is rotated by φ once and kept fixed afterwards (Sec. V).
* ``bias``  — v_L(t+1) = v0 T_φ R_η[...] (Eq. 15) for every later step.
* ``release`` — the particles go back to the free dynamics (Eq. 1).
"""
from __future__ import annotations

import math

import numpy as np

from ..parts import RULES, Rule

__all__ = ["rotate_headings"]


def rotate_headings(headings: np.ndarray, idx: np.ndarray, angle: float) -> None:
    """h_i <- T_angle h_i in place for the particles ``idx``."""
    c, s = math.cos(angle), math.sin(angle)
    hx, hy = headings[idx, 0].copy(), headings[idx, 1].copy()
    headings[idx, 0] = c * hx - s * hy
    headings[idx, 1] = s * hx + c * hy


def _turn(controls, idx, angle, headings):
    controls.driven[idx], controls.rotation[idx] = True, angle


def _kick(controls, idx, angle, headings):
    rotate_headings(headings, idx, angle)
    controls.driven[idx], controls.rotation[idx] = False, 0.0


def _hold(controls, idx, angle, headings):
    rotate_headings(headings, idx, angle)
    controls.driven[idx], controls.rotation[idx] = True, 0.0


def _bias(controls, idx, angle, headings):
    controls.driven[idx], controls.rotation[idx] = False, angle


def _release(controls, idx, angle, headings):
    controls.driven[idx], controls.rotation[idx] = False, 0.0


RULES.register(Rule("turn", "Eq. (3)", _turn, topic="turn_rate",
                    topic_doc="turn: leaders rotate by data rad per step (Eq. 3)"))
RULES.register(Rule("kick", "turned once then free (Sec. IV)", _kick, impulse=True,
                    topic_doc="kick: headings rotated once by data rad, then free (Sec. IV)"))
RULES.register(Rule("hold", "turned once and kept (Sec. V)", _hold,
                    topic_doc="hold: rotated once by data rad, then kept (Sec. V)"))
RULES.register(Rule("bias", "Eq. (15) on N_L leaders", _bias, leaders="many",
                    topic_doc="bias: Eq. (15), data rad per step on top of the Vicsek update "
                              "(Sec. VI)"))
RULES.register(Rule("release", "back to the free dynamics", _release, scenario=False,
                    argument="none", topic_doc="back to the free dynamics (Eq. 1)"))
