"""The other history convention of study 6: the flock *frozen* at its t = 0 state for t < 0.

The engine's convention (Sec. III of the paper; ``engine.initial.straight_history``) is straight
motion along the initial headings: r_i(−k) = r_i(0) − k v0 h_i(0). The alternative is
r_i(−k) = r_i(0), h_i(−k) = h_i(0) for k = 1..τ (the flock stood still before t = 0).
No engine hook exists for it, so :class:`FrozenHistorySimulation` overwrites the delay ring
buffer of a fresh :class:`~delay_vicsek_ros.engine.Simulation` at step 0 — before the kick of
step 0 is applied (commands are applied by the first ``step``/``iterate``) — with copies of the
t = 0 state. Everything else (noise stream, leaders, commands) is the engine's own.
:class:`FrozenHistoryTask` runs it through the cached, parallel machinery under its own task kind
(so its own cache keys).
"""
from __future__ import annotations

from dataclasses import dataclass

from ...engine import Simulation
from ..tasks import Task

__all__ = ["FrozenHistorySimulation", "FrozenHistoryTask", "HISTORIES", "history_task"]

#: history conventions for t < 0: name -> description
HISTORIES = {"straight": "straight motion along the initial headings (the engine's, Sec. III)",
             "frozen": "the flock frozen at its t = 0 state (positions and headings)"}


class FrozenHistorySimulation(Simulation):
    """A :class:`Simulation` whose history for t < 0 is the t = 0 state repeated."""

    def reset(self, params=None, *, commands=None) -> None:
        super().reset(params, commands=commands)
        st = self.state
        now = st.slot(0)
        for k in range(st.depth):
            if k != now:
                st.positions_history[k] = st.positions_history[now]
                st.headings_history[k] = st.headings_history[now]


@dataclass(frozen=True)
class FrozenHistoryTask(Task):
    """A realization with the frozen history (its own ``kind``: separate cache keys)."""

    kind: str = "run_frozen_history"

    def simulation(self):
        return FrozenHistorySimulation(self.params)


def history_task(params, history: str, **options) -> Task:
    """The task of ``params`` under a history convention of :data:`HISTORIES`."""
    if history not in HISTORIES:
        raise ValueError(f"history {history!r} is not valid: expected one of "
                         f"{', '.join(HISTORIES)}")
    if history == "straight":
        return Task.of(params, **options)
    return FrozenHistoryTask(params, tuple(options.items()))
