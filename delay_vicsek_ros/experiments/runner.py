"""Run many realizations: cached, on an executor, with a progress bar.

:func:`run_tasks` deduplicates the tasks by key, loads every one already in the cache, groups the
rest into units (:func:`~.tasks.make_units`, longest first) and hands them to an executor
(:mod:`.executors`): by default this machine's worker processes (``jobs``), or a Dask cluster.
Every finished realization is written to the cache at once, so an interrupted sweep restarts
where it stopped — on either executor. The bar (tqdm, stderr) counts realizations; cached ones
are counted from the start.
"""
from __future__ import annotations

import os
import sys
import time
from typing import Iterable

import numpy as np

from .cache import MemoryCache, ResultCache
from .executors import Executor, LocalExecutor
from .tasks import Task, make_units

__all__ = ["run_tasks", "RunStats", "default_jobs"]


def default_jobs() -> int:
    return os.cpu_count() or 1


class RunStats:
    """What :func:`run_tasks` did: counts and wall time (for the tables and the benchmark)."""

    def __init__(self):
        self.total = self.cached = self.computed = 0
        self.seconds = 0.0

    def as_dict(self) -> dict:
        return {"realizations": self.total, "cached": self.cached, "computed": self.computed,
                "seconds": round(self.seconds, 2)}


def _bar(total: int, initial: int, desc: str, quiet: bool):
    if quiet:
        return None
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, desc=desc, unit="run", file=sys.stderr,
                mininterval=0.5, dynamic_ncols=True, leave=False)


def run_tasks(tasks: Iterable[Task], *, jobs: int = 1,
              cache: ResultCache | MemoryCache | None = None, quiet: bool = True,
              desc: str = "realizations", stats: RunStats | None = None,
              executor: Executor | None = None) -> dict[str, dict[str, np.ndarray]]:
    """Compute (or load) every task; returns ``{task.key: summary}``.

    ``executor``: where to compute (:mod:`.executors`); default ``LocalExecutor(jobs)``
    (``jobs`` worker processes, 1 = in this process). ``cache``: a :class:`ResultCache`
    (resumable) or :class:`MemoryCache` (default: a fresh MemoryCache, i.e. nothing on disk).
    """
    t0 = time.perf_counter()
    cache = MemoryCache() if cache is None else cache
    unique: dict[str, Task] = {}
    for t in tasks:
        unique.setdefault(t.key, t)
    results: dict[str, dict] = {}
    missing = []
    for key, t in unique.items():
        got = cache.load(key) if key in cache else None
        if got is None:
            missing.append(t)
        else:
            results[key] = got
    st = stats if stats is not None else RunStats()
    st.total += len(unique)
    st.cached += len(results)
    st.computed += len(missing)
    if missing:
        ex = executor if executor is not None else LocalExecutor(max(1, int(jobs)))
        bar = _bar(len(unique), len(results), desc, quiet)
        try:
            ex.run(make_units(missing), cache, results.__setitem__,
                   bar.update if bar is not None else (lambda n: None))
        finally:
            if bar is not None:
                bar.close()
    st.seconds += time.perf_counter() - t0
    return results
