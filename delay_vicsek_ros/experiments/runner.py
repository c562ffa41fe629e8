"""Run many realizations: cached, in parallel worker processes, with a progress bar.

:func:`run_tasks` deduplicates the tasks by key, loads every one already in the cache, groups the
rest into units (:func:`~.tasks.make_units`, longest first) and computes them in a
``ProcessPoolExecutor`` (``fork`` start method where available, so the workers inherit the loaded
numba kernels; the kernels are single-threaded). Each worker writes every finished realization to
the cache at once, so an interrupted sweep restarts where it stopped. The bar (tqdm, stderr)
counts realizations; cached ones are counted from the start.
"""
from __future__ import annotations

import multiprocessing as mp
import os
import queue as queue_mod
import sys
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from typing import Iterable

import numpy as np

from .cache import MemoryCache, ResultCache
from .tasks import Task, Unit, execute_unit, make_units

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


# ---------------------------------------------------------------------------- worker side
_WORKER: dict = {}


def _init_worker(cache_dir: str | None, progress_queue) -> None:
    _WORKER["cache"] = ResultCache(cache_dir) if cache_dir else None
    _WORKER["queue"] = progress_queue


def _work(unit: Unit) -> list[tuple[str, dict]]:
    out = []
    cache, q = _WORKER.get("cache"), _WORKER.get("queue")

    def done(task: Task, result: dict) -> None:
        if cache is not None:
            cache.save(task.key, result, task.meta())
        out.append((task.key, result))
        if q is not None:
            q.put(1)

    execute_unit(unit, done)
    return out


# ---------------------------------------------------------------------------- main side
def _bar(total: int, initial: int, desc: str, quiet: bool):
    if quiet:
        return None
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, desc=desc, unit="run", file=sys.stderr,
                mininterval=0.5, dynamic_ncols=True, leave=False)


def run_tasks(tasks: Iterable[Task], *, jobs: int = 1,
              cache: ResultCache | MemoryCache | None = None, quiet: bool = True,
              desc: str = "realizations", stats: RunStats | None = None
              ) -> dict[str, dict[str, np.ndarray]]:
    """Compute (or load) every task; returns ``{task.key: summary}``.

    ``jobs``: worker processes (1 = in this process). ``cache``: a :class:`ResultCache`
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
        units = make_units(missing)
        bar = _bar(len(unique), len(results), desc, quiet)
        try:
            if jobs <= 1 or len(units) == 1:
                _run_serial(units, cache, results, bar)
            else:
                _run_parallel(units, cache, results, bar, jobs)
        finally:
            if bar is not None:
                bar.close()
    st.seconds += time.perf_counter() - t0
    return results


def _run_serial(units, cache, results, bar) -> None:
    def done(task: Task, result: dict) -> None:
        cache.save(task.key, result, task.meta())
        results[task.key] = result
        if bar is not None:
            bar.update(1)

    for unit in units:
        execute_unit(unit, done)


def _context():
    methods = mp.get_all_start_methods()
    return mp.get_context("fork" if "fork" in methods else "spawn")


def _run_parallel(units, cache, results, bar, jobs) -> None:
    ctx = _context()
    q = ctx.Queue()
    disk = cache.directory if isinstance(cache, ResultCache) else None
    pool = ProcessPoolExecutor(max_workers=min(jobs, len(units)), mp_context=ctx,
                               initializer=_init_worker, initargs=(disk, q))
    try:
        pending = {pool.submit(_work, u) for u in units}
        while pending:
            finished, pending = wait(pending, timeout=0.25, return_when=FIRST_COMPLETED)
            _drain(q, bar)
            for fut in finished:
                for key, result in fut.result():
                    results[key] = result
                    if disk is None:
                        cache.save(key, result, {})
        _drain(q, bar)
    except BaseException:
        procs = list((getattr(pool, "_processes", None) or {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for proc in procs:          # our own workers: stop them now, finished runs are cached
            if proc.is_alive():
                proc.terminate()
        raise
    pool.shutdown(wait=True)


def _drain(q, bar) -> None:
    while True:
        try:
            n = q.get_nowait()
        except queue_mod.Empty:
            return
        if bar is not None:
            bar.update(n)
