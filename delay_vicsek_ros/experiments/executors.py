"""Where realizations are computed: this machine's process pool, or a Dask cluster.

:func:`~.runner.run_tasks` decides *what* to compute (deduplicated tasks minus those already in the
cache, grouped into units by :func:`~.tasks.make_units`); an executor decides *where*:

``local`` (:class:`LocalExecutor`, the default)
    ``jobs`` worker processes of this machine (``ProcessPoolExecutor``, ``fork`` start method where
    available so the workers inherit the loaded numba kernels), or this process for ``jobs = 1``.
    Each worker writes every finished realization to the on-disk cache itself.
``dask`` (:class:`DaskExecutor`)
    a ``dask.distributed`` cluster: every unit is one Dask task — a unit is one realization,
    except the biased runs of Sec. VI that differ only in φ, which share one transient and stay
    one task (bit for bit the runs fresh simulations give, :mod:`.tasks`). The workers need only
    this package (same code version: checked on every result), not the cache: this process
    writes each result to the same content-addressed cache (:mod:`.cache`, atomic writes) the
    moment it arrives, so a sweep started on one executor resumes on the other and finished
    realizations are never recomputed. A worker that dies mid-task (``kill -9``, a lost node)
    costs only its running tasks: the scheduler reruns them elsewhere (up to
    ``distributed.scheduler.allowed-failures`` times per task).

Both count realizations on the progress bar as they finish. An interrupt (Ctrl-C) stops the
workers (local) or cancels every submitted task (Dask) and re-raises; the cache holds exactly the
realizations finished so far, each written atomically.

The command-line options are defined here once (:func:`add_arguments`, :func:`from_args`) for
every sub-command that runs realizations (``reproduce``, ``sweep``, ...).
"""
from __future__ import annotations

import hashlib
import math
import multiprocessing as mp
import os
import queue as queue_mod
import uuid
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from typing import Any, Callable, Sequence

from ..errors import UserError
from .cache import MemoryCache, ResultCache, current_code_version
from .tasks import Task, Unit, execute_unit

__all__ = ["Executor", "LocalExecutor", "DaskExecutor", "ExecutorError", "EXECUTORS",
           "make_executor", "add_arguments", "from_args", "SCHEDULER_ENV"]

EXECUTORS = ("local", "dask")
SCHEDULER_ENV = "DASK_SCHEDULER_ADDRESS"

Done = Callable[[str, dict], None]          # (task key, summary) -> None, in this process
Progress = Callable[[int], None]            # realizations finished (for the bar)


class ExecutorError(UserError):
    """Bad executor settings, an unreachable scheduler, or workers running other code."""


class Executor:
    """Computes units of tasks; results go to ``cache`` and to ``done`` in this process."""

    name = "?"

    def run(self, units: Sequence[Unit], cache: ResultCache | MemoryCache, done: Done,
            progress: Progress) -> None:
        raise NotImplementedError

    def describe(self) -> dict[str, Any]:
        """What ran where (for a sweep's or figure's JSON)."""
        return {"executor": self.name}

    def close(self) -> None:
        """Release what the executor holds (a Dask client, a cluster it started)."""

    def __enter__(self) -> "Executor":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


# ================================================================================ local
_WORKER: dict = {}


def _init_worker(cache_dir: str | None, progress_queue) -> None:
    _WORKER["cache"] = ResultCache(cache_dir) if cache_dir else None
    _WORKER["queue"] = progress_queue


def _work(unit: Unit) -> list[tuple[str, dict]]:
    out = []
    cache, q = _WORKER.get("cache"), _WORKER.get("queue")

    def finished(task: Task, result: dict) -> None:
        if cache is not None:
            cache.save(task.key, result, task.meta())
        out.append((task.key, result))
        if q is not None:
            q.put(1)

    execute_unit(unit, finished)
    return out


def _context():
    methods = mp.get_all_start_methods()
    return mp.get_context("fork" if "fork" in methods else "spawn")


def _drain(q, progress: Progress) -> None:
    while True:
        try:
            n = q.get_nowait()
        except queue_mod.Empty:
            return
        progress(n)


class LocalExecutor(Executor):
    """``jobs`` worker processes on this machine (1: in this process)."""

    name = "local"

    def __init__(self, jobs: int = 1):
        if isinstance(jobs, bool) or not isinstance(jobs, int) or not 1 <= jobs <= 1024:
            raise ExecutorError(f"jobs = {jobs!r} is out of range: valid range [1, 1024]")
        self.jobs = jobs

    def describe(self) -> dict[str, Any]:
        return {"executor": self.name, "jobs": self.jobs}

    def run(self, units, cache, done, progress) -> None:
        if self.jobs <= 1 or len(units) == 1:
            def finished(task: Task, result: dict) -> None:
                cache.save(task.key, result, task.meta())
                done(task.key, result)
                progress(1)

            for unit in units:
                execute_unit(unit, finished)
            return
        ctx = _context()
        q = ctx.Queue()
        disk = cache.directory if isinstance(cache, ResultCache) else None
        pool = ProcessPoolExecutor(max_workers=min(self.jobs, len(units)), mp_context=ctx,
                                   initializer=_init_worker, initargs=(disk, q))
        try:
            pending = {pool.submit(_work, u) for u in units}
            while pending:
                finished, pending = wait(pending, timeout=0.25, return_when=FIRST_COMPLETED)
                _drain(q, progress)
                for fut in finished:
                    for key, result in fut.result():
                        if disk is None:
                            cache.save(key, result, {})
                        done(key, result)
            _drain(q, progress)
        except BaseException:
            procs = list((getattr(pool, "_processes", None) or {}).values())
            pool.shutdown(wait=False, cancel_futures=True)
            for proc in procs:      # our own workers: stop them now, finished runs are cached
                if proc.is_alive():
                    proc.terminate()
            raise
        pool.shutdown(wait=True)


# ================================================================================ dask
def _dask_unit(unit: Unit) -> tuple[str, list[tuple[str, dict]]]:
    """Runs on a Dask worker: (the worker's code version, [(task key, summary)])."""
    out: list[tuple[str, dict]] = []
    execute_unit(unit, lambda task, result: out.append((task.key, result)))
    return current_code_version(), out


def _unit_key(unit: Unit) -> str:
    h = hashlib.sha256("".join(t.key for t in unit.tasks).encode()).hexdigest()[:16]
    # unique per submission: a key cancelled by an interrupted sweep is never reused
    return f"delay-vicsek-{h}-{uuid.uuid4().hex[:8]}"


#: seconds a Dask run waits for a worker when the scheduler has none left (then it stops)
WORKER_WAIT_S = 60.0


def _stderr(text: str) -> None:
    import sys

    print(text, file=sys.stderr, flush=True)


def _batches(done_iter, idle: Callable[[], None]):
    """The batches of ``as_completed(...)``; ``idle()`` runs every 0.1 s while none is ready."""
    while not done_iter.is_empty():
        if done_iter.has_ready():
            yield done_iter.next_batch(block=False)
            continue
        with done_iter.thread_condition:
            done_iter.thread_condition.wait(timeout=0.1)
        if not done_iter.has_ready():
            idle()


class _WorkerWatch:
    """Looks at the scheduler's workers (once a second) while a Dask run waits for results:
    says when none is left and when one joins again, and stops the run after ``worker_wait``
    seconds without a worker."""

    def __init__(self, executor: "DaskExecutor", client, waiting: Callable[[], int]):
        import time

        self._ex, self._client, self._waiting = executor, client, waiting
        self._clock = time.monotonic
        self._next = self._clock()
        self._gone_since: float | None = None
        self._last: list[str] = self._workers()

    def _workers(self) -> list[str]:
        try:
            return sorted(self._client.nthreads())
        except Exception:      # noqa: BLE001 - the scheduler unreachable: no worker either
            return []

    def __call__(self) -> None:
        now = self._clock()
        if now < self._next:
            return
        self._next = now + 1.0
        workers = self._workers()
        if workers:
            if self._gone_since is not None:
                self._ex._log(f"delay-vicsek: a Dask worker joined ({workers[0]}); going on")
                self._gone_since = None
            self._last = workers
            return
        where = self._ex.scheduler or "the client's scheduler"
        lost = ", ".join(self._last) or "?"
        if self._gone_since is None:
            self._gone_since = now
            self._ex._log(f"delay-vicsek: the Dask scheduler {where} has no worker left (lost: "
                          f"{lost}); {self._waiting()} task(s) wait; waiting up to "
                          f"{self._ex.worker_wait:g} s for a worker to join")
        if now - self._gone_since >= self._ex.worker_wait:
            raise ExecutorError(f"every Dask worker of {where} is gone (lost: {lost}) and none "
                                f"joined within {self._ex.worker_wait:g} s; {self._waiting()} "
                                "task(s) did not run; the finished realizations are cached: "
                                "start workers and rerun the same command to resume")


def _check_address(address: str) -> None:
    """A scheduler address ``distributed`` can connect to, or ExecutorError. (A ``Client``
    given a malformed one fails, and then, when it is collected, prints a traceback after a
    60 s timeout.)"""
    try:
        from distributed.comm.addressing import get_address_host_port, parse_address
    except ImportError:         # pragma: no cover - a dependency of the package
        return
    try:
        scheme, _ = parse_address(address)
        if scheme in ("tcp", "tls", "ws", "wss"):
            host, port = get_address_host_port(address)
            if not host or not 1 <= port <= 65535:
                raise ValueError(f"host {host!r}, port {port}: need a host and a port in "
                                 "[1, 65535]")
    except (ValueError, TypeError) as exc:
        raise ExecutorError(f"--scheduler {address!r} is not a Dask scheduler address ("
                            f"{' '.join(str(exc).split())[:120]}): expected tcp://HOST:PORT "
                            "(or HOST:PORT, tls://HOST:PORT), or 'local'") from None


class DaskExecutor(Executor):
    """Every unit one task on the ``dask.distributed`` cluster at ``scheduler``.

    ``scheduler``: a scheduler address (``tcp://host:8786``), or ``"local"`` for a
    ``LocalCluster`` of ``jobs`` single-threaded worker processes on this machine started for
    the run (and stopped with the executor). ``client``: an existing ``distributed.Client``
    instead (not closed by :meth:`close`). ``timeout``: seconds to reach the scheduler
    (default: dask's ``distributed.comm.timeouts.connect``). The client connects at the first
    unit to compute: a run whose realizations are all cached needs no cluster.

    Lost workers: when the scheduler has no worker left while tasks wait (the last one was
    killed and nothing restarts it), ``log`` (default: stderr) says so and the run waits
    ``worker_wait`` seconds (default :data:`WORKER_WAIT_S`) for one to join (a nanny's restart,
    a new ``dask worker``), then stops with :class:`ExecutorError`; the finished realizations
    are cached.
    """

    name = "dask"

    def __init__(self, scheduler: str | None = None, *, client=None, jobs: int = 2,
                 timeout: float | None = None, worker_wait: float | None = None,
                 log: Callable[[str], None] | None = None):
        if client is None and not scheduler:
            raise ExecutorError(f"the dask executor needs a scheduler address: pass --scheduler "
                                f"ADDRESS (e.g. tcp://host:8786, or 'local' for a cluster on "
                                f"this machine) or set {SCHEDULER_ENV}")
        if isinstance(jobs, bool) or not isinstance(jobs, int) or not 1 <= jobs <= 1024:
            raise ExecutorError(f"jobs = {jobs!r} is out of range: valid range [1, 1024]")
        if timeout is not None and not (isinstance(timeout, (int, float)) and timeout > 0):
            raise ExecutorError(f"timeout = {timeout!r} is out of range: valid range (0, inf) s")
        if client is None and scheduler != "local":
            _check_address(scheduler)
        worker_wait = WORKER_WAIT_S if worker_wait is None else worker_wait
        if isinstance(worker_wait, bool) or not (isinstance(worker_wait, (int, float))
                                                 and worker_wait >= 0):
            raise ExecutorError(f"worker_wait = {worker_wait!r} is out of range: valid range "
                                "[0, inf) s")
        self.scheduler = scheduler
        self.jobs = jobs
        self.timeout = timeout
        self.worker_wait = float(worker_wait)
        self._log = log if log is not None else _stderr
        self._client = client
        self._own_client = client is None
        self._cluster = None

    # ----------------------------------------------------------------- connection
    @property
    def client(self):
        if self._client is None:
            self._client = self._connect()
        return self._client

    def _connect(self):
        try:
            from distributed import Client, LocalCluster
        except ImportError as exc:      # pragma: no cover - a dependency of the package
            raise ExecutorError(f"the dask executor needs dask[distributed] ({exc})") from None
        kw = {} if self.timeout is None else {"timeout": self.timeout}
        if self.scheduler == "local":
            import logging

            self._cluster = LocalCluster(n_workers=self.jobs, threads_per_worker=1,
                                         processes=True, host="127.0.0.1",
                                         dashboard_address=None, silence_logs=logging.ERROR)
            return Client(self._cluster, set_as_default=False, **kw)
        try:
            return Client(self.scheduler, set_as_default=False, **kw)
        except (OSError, TimeoutError, ValueError) as exc:
            msg = " ".join(str(exc).split()) or type(exc).__name__
            raise ExecutorError(f"cannot reach the Dask scheduler at --scheduler "
                                f"{self.scheduler!r}: {msg[:200]}") from None

    def describe(self) -> dict[str, Any]:
        out: dict[str, Any] = {"executor": self.name, "scheduler": self.scheduler}
        if self._client is not None:
            try:
                out["workers"] = len(self._client.scheduler_info().get("workers", {}))
            except Exception:       # a describe must not fail a finished run
                pass
        return out

    def close(self) -> None:
        if self._client is not None and self._own_client:
            self._client.close()
            self._client = None
        if self._cluster is not None:
            self._cluster.close()
            self._cluster = None

    # ----------------------------------------------------------------- running
    def run(self, units, cache, done, progress) -> None:
        from distributed import as_completed
        from distributed.scheduler import KilledWorker

        client = self.client
        here = current_code_version()
        # one message for all submissions, results gathered in batches: ~3x less overhead per
        # task than submit + result() one by one (tiny realizations of ~10 ms)
        futures = client.map(_dask_unit, list(units), key=[_unit_key(u) for u in units],
                             pure=False)
        pending = {f.key: (f, u) for f, u in zip(futures, units)}
        try:
            done_iter = as_completed(futures, loop=client.loop, with_results=True,
                                     raise_errors=False)
            watch = _WorkerWatch(self, client, lambda: len(pending))
            for batch in _batches(done_iter, watch):
                for fut, value in batch:
                    _, unit = pending.pop(fut.key)
                    if fut.status == "error":
                        _, exc, tb = value
                        if isinstance(exc, KilledWorker):
                            p = unit.tasks[0].params
                            raise ExecutorError(
                                f"Dask workers died running the realization(s) "
                                f"{', '.join(t.key[:12] for t in unit.tasks)} (seed {p.seed}, "
                                f"N = {p.n_particles}): {' '.join(str(exc).split())[:160]}; "
                                "out of memory? the finished realizations are cached") \
                                from None
                        raise exc.with_traceback(tb)
                    version, out = value
                    if version != here:
                        raise ExecutorError(f"a Dask worker runs code version {version}, this "
                                            f"process {here}: install the same "
                                            "delay_vicsek_ros on every worker")
                    tasks = {t.key: t for t in unit.tasks}
                    for key, result in out:
                        cache.save(key, result, tasks[key].meta())
                        done(key, result)
                    progress(len(out))
                    fut.release()
        except BaseException:
            if pending:
                try:
                    client.cancel([f for f, _ in pending.values()], force=True)
                except Exception:   # the interrupt matters more than a failed cancel
                    pass
            raise


# ================================================================================ selection
def make_executor(kind: str = "local", *, jobs: int | None = None, scheduler: str | None = None,
                  timeout: float | None = None, worker_wait: float | None = None) -> Executor:
    """``local`` (``jobs`` processes, default all CPUs) or ``dask`` (``scheduler``, default
    ``$DASK_SCHEDULER_ADDRESS``; ``jobs`` = workers of ``scheduler="local"``)."""
    if kind not in EXECUTORS:
        raise ExecutorError(f"executor {kind!r} is not valid: expected one of "
                            f"{', '.join(EXECUTORS)}")
    n = (os.cpu_count() or 1) if jobs is None else jobs
    if kind == "local":
        if scheduler:
            raise ExecutorError(f"--scheduler {scheduler!r} needs --executor dask")
        return LocalExecutor(n)
    scheduler = scheduler or os.environ.get(SCHEDULER_ENV) or None
    return DaskExecutor(scheduler, jobs=n, timeout=timeout, worker_wait=worker_wait)


def add_arguments(parser) -> None:
    """``--executor local|dask`` and ``--scheduler ADDRESS`` (``--jobs`` is the caller's)."""
    parser.add_argument("--executor", default="local", metavar="local|dask",
                        help="where realizations run: local = worker processes of this machine "
                             "(default), dask = tasks on a dask.distributed cluster")
    parser.add_argument("--scheduler", metavar="ADDRESS",
                        help=f"Dask scheduler address for --executor dask, e.g. "
                             f"tcp://host:8786 (default: ${SCHEDULER_ENV}); 'local' starts "
                             "a cluster of --jobs worker processes on this machine")
    parser.add_argument("--worker-wait", metavar="SECONDS",
                        help=f"--executor dask: how long to wait for a worker when the "
                             f"scheduler has none left, then stop (default: {WORKER_WAIT_S:g})")


def from_args(args, jobs: int | None) -> Executor:
    """The executor the parsed options name (raises :class:`ExecutorError` for bad ones)."""
    wait = getattr(args, "worker_wait", None)
    if wait is not None:
        try:
            wait = float(wait)
        except ValueError:
            raise ExecutorError(f"--worker-wait = {wait!r} is not a number: valid range "
                                "[0, inf) s") from None
        if not (math.isfinite(wait) and wait >= 0):
            raise ExecutorError(f"--worker-wait = {wait!r} is out of range: valid range "
                                "[0, inf) s")
        if args.executor != "dask":
            raise ExecutorError("--worker-wait needs --executor dask")
    return make_executor(args.executor, jobs=jobs, scheduler=args.scheduler, worker_wait=wait)
