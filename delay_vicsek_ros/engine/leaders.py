"""Leader commands that take effect at a named step; the rules themselves are registered rule
objects (``engine/rules/``, :data:`..parts.RULES`).

A :class:`LeaderCommand` says *what* (rule, angle), *who* (particle indices) and *when* (the step
``t`` at which it takes effect, i.e. before ``t -> t+1`` is computed):

The paper's rules are turn, kick, hold, bias and release (:mod:`.rules.paper`); :data:`RULE_NAMES`
lists every registered rule.

The same commands come from the scenario parameters (batch runs) and from the leader-controller
node (live runs), so both paths drive the engine identically.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..errors import CommandError
from .parts import RULES as _REGISTRY

if TYPE_CHECKING:  # pragma: no cover
    from .schema import SimParams

__all__ = ["RULE_NAMES", "LeaderCommand", "LeaderControls", "scenario_commands", "CommandError"]

#: names of the registered leader rules (commands may name any of them)
RULE_NAMES = _REGISTRY.names()


@dataclass(frozen=True)
class LeaderCommand:
    rule: str
    angle: float
    step: int
    leaders: tuple[int, ...]

    def validate(self, n_particles: int) -> "LeaderCommand":
        if self.rule not in RULE_NAMES:
            raise CommandError(f"leader command rule {self.rule!r} is not one of {RULE_NAMES}")
        if not math.isfinite(self.angle) or abs(self.angle) > math.pi:
            raise CommandError(f"leader command angle {self.angle!r} must be finite, in "
                               "[-pi, pi] rad")
        if int(self.step) != self.step or self.step < 0:
            raise CommandError(f"leader command step {self.step!r} must be an integer >= 0")
        if not self.leaders:
            raise CommandError("leader command names no leader")
        bad = [i for i in self.leaders if not 0 <= int(i) < n_particles]
        if bad:
            raise CommandError(f"leader indices {bad} out of range [0, {n_particles - 1}]")
        return self


def scenario_commands(params: "SimParams", leaders: np.ndarray) -> list[LeaderCommand]:
    """The command list a scenario's parameters describe (empty for leader_rule = none)."""
    if params.leader_rule == "none" or len(leaders) == 0:
        return []
    return [LeaderCommand(params.leader_rule, float(params.turn_angle), int(params.leader_start),
                          tuple(int(i) for i in leaders))]


class LeaderControls:
    """Per-particle control arrays consumed by the step kernel, updated by commands.

    ``driven`` (N,) bool: the particle ignores interaction and noise, h(t+1) = T_b h(t).
    ``rotation`` (N,) float: the extra rotation b_i in rad applied after the noise (or to the
    driven heading).
    """

    def __init__(self, n_particles: int):
        self.driven = np.zeros(n_particles, dtype=np.bool_)
        self.rotation = np.zeros(n_particles, dtype=np.float64)

    def copy(self) -> "LeaderControls":
        c = LeaderControls(len(self.driven))
        c.driven[:] = self.driven
        c.rotation[:] = self.rotation
        return c

    def apply(self, cmd: LeaderCommand, headings: np.ndarray) -> None:
        """Apply ``cmd``; ``headings`` (N,2) is h(t) at the command's step, rotated in place by
        kick and hold."""
        idx = np.asarray(cmd.leaders, dtype=np.int64)
        _REGISTRY[cmd.rule].apply(self, idx, cmd.angle, headings)
