"""A stretch of steps timed the same way at every size (``bench_large.py``): the cost of a step
depends on how far the flock has clustered since its start, so every size is timed over the same
steps, and a small flock's stretch is stepped several times, each from a fork of the flock at its start (it uses only
``Simulation.fork`` and ``advance``, so ``compare.py`` also times the trees of other revisions
with it)."""
from __future__ import annotations

import time


def timed_stretch(sim, steps: int, reps: int):
    """Step ``sim``'s flock ``steps`` steps ``reps`` times (forks of it if reps > 1); returns
    (seconds spent stepping, the flock at the stretch's end: ``sim`` itself, or a fork — every
    fork steps alike)."""
    total, run = 0.0, sim
    for _ in range(reps):
        run = sim.fork() if reps > 1 else sim
        t0 = time.perf_counter()
        run.advance(steps)
        total += time.perf_counter() - t0
    return total, run
