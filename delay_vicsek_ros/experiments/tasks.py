"""Realizations as tasks, and how a worker process computes them.

A :class:`Task` is one realization: the engine run of ``params`` (seed included) reduced by
:class:`~.summaries.RunSummarizer` with ``options``. Its cache key hashes exactly these (plus the
code version), so two figures that need the same run share it.

Tasks are executed in *units*. A unit is normally one task. Biased runs of Sec. VI that differ only
in the bias angle φ form one unit: the unbiased transient 0 → t_I is run once, then each bias
branches off a copy of the state (``Simulation.fork``) — bit-for-bit the run a fresh
``Simulation(params)`` would give, since the transient does not depend on φ and the noise stream
is copied with the state (``tests/test_experiments.py`` checks it). For the paper's LinearResp
(t_I = 10⁴ of 3·10⁴ steps, 6 biases) this saves 5 × 10⁴ of 1.8·10⁵ steps per (τ, realization).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Iterable

import numpy as np

from ..params import SimParams
from .cache import task_key
from .summaries import RunSummarizer

__all__ = ["Task", "Unit", "make_units", "execute_unit", "task_cost"]


@dataclass(frozen=True)
class Task:
    """One realization: ``params`` (resolved, seed included) + summarizer ``options``."""

    params: SimParams
    options: tuple[tuple[str, Any], ...] = ()
    kind: str = "run"
    key: str = field(default="", compare=False)

    def __post_init__(self) -> None:
        opts = tuple(sorted((str(k), v) for k, v in dict(self.options).items()))
        object.__setattr__(self, "options", opts)
        object.__setattr__(self, "key", task_key(self.kind, self.params.to_dict(), dict(opts)))

    @classmethod
    def of(cls, params: SimParams, **options: Any) -> "Task":
        return cls(params, tuple(options.items()))

    def meta(self) -> dict:
        return {"kind": self.kind, "params": self.params.to_dict(), "options": dict(self.options)}

    def simulation(self):
        """The engine run of this task. A subclass with its own ``kind`` (so its own cache keys)
        may prepare it differently, e.g. another history for t < 0
        (:class:`~.studies.history.FrozenHistoryTask`)."""
        from ..engine import Simulation

        return Simulation(self.params)


def task_cost(task: Task) -> float:
    """Rough cost (particle-steps) for scheduling the longest units first."""
    return float(task.params.n_particles + 30) * task.params.steps


@dataclass(frozen=True)
class Unit:
    """Tasks computed together in one worker call (a shared transient, or a single task)."""

    tasks: tuple[Task, ...]

    @property
    def cost(self) -> float:
        if len(self.tasks) == 1:
            return task_cost(self.tasks[0])
        p = self.tasks[0].params
        shared = (p.n_particles + 30) * p.leader_start
        return sum(task_cost(t) for t in self.tasks) - shared * (len(self.tasks) - 1)


def _branch_group(task: Task):
    p = task.params
    if task.kind == "run" and p.leader_rule == "bias" and p.leader_start > 0:
        return (p.replace(turn_angle=0.0), task.options)
    return None


def make_units(tasks: Iterable[Task]) -> list[Unit]:
    """Group bias tasks that differ only in φ into branch units; the rest one per unit.
    Units come longest first."""
    groups: dict[Any, list[Task]] = {}
    singles: list[Unit] = []
    for t in tasks:
        g = _branch_group(t)
        if g is None:
            singles.append(Unit((t,)))
        else:
            groups.setdefault(g, []).append(t)
    units = singles + [Unit(tuple(v)) for v in groups.values()]
    units.sort(key=lambda u: -u.cost)
    return units


def _run_single(task: Task) -> dict[str, np.ndarray]:
    p = task.params
    sim = task.simulation()
    summ = RunSummarizer(p, sim.leaders, **dict(task.options))
    for step, pos, head in sim.iterate(p.steps, p.record_every):
        summ.add(step, pos, head)
    return summ.result()


def execute_unit(unit: Unit, done: Callable[[Task, dict], None]) -> None:
    """Compute every task of ``unit``; ``done(task, summary)`` as soon as each one finishes."""
    from ..engine import LeaderCommand, Simulation

    if len(unit.tasks) == 1:
        done(unit.tasks[0], _run_single(unit.tasks[0]))
        return
    first = unit.tasks[0].params
    t_i, every = first.leader_start, first.record_every
    base = first.replace(turn_angle=0.0)
    sim = Simulation(base)
    opts = dict(unit.tasks[0].options)
    summ = RunSummarizer(first, sim.leaders, **opts)
    n_shared = t_i if t_i % every == 0 else (t_i // every) * every
    for step, pos, head in sim.iterate(n_shared, every):
        summ.add(step, pos, head)
    sim.advance(t_i - sim.step_index)  # t_I not on the recording grid: step up to it
    leaders = tuple(int(i) for i in sim.leaders)
    for task in unit.tasks:
        p = task.params
        branch = sim.fork(params=p, commands=[LeaderCommand("bias", float(p.turn_angle), t_i,
                                                            leaders)])
        s = summ.copy()
        s.params = p
        for step, pos, head in branch.iterate(p.steps - t_i, every, include_initial=False):
            s.add(step, pos, head)
        done(task, s.result())
