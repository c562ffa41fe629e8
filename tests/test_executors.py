"""Executors: realizations on a real ``dask.distributed`` cluster of two worker
processes on loopback equal the local executor's bit for bit; the two executors share one cache
(a sweep resumes on the other and never recomputes); a worker killed with SIGKILL mid-sweep loses
no result; an interrupt cancels the submitted tasks and leaves only whole cache entries; bad
executor options are one-line errors.

The local references run in this process (``jobs = 1``: no fork of a process that holds a Dask
client's threads). Small N and few steps: the file takes ~30-40 s, most of it the cluster start
and the SIGKILLed worker's restart.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

distributed = pytest.importorskip("distributed")

from delay_vicsek_ros import make_params  # noqa: E402
from delay_vicsek_ros.cli import main  # noqa: E402
from delay_vicsek_ros.experiments.cache import MemoryCache, ResultCache  # noqa: E402
from delay_vicsek_ros.experiments.executors import (DaskExecutor, ExecutorError,  # noqa: E402
                                                    LocalExecutor, make_executor)
from delay_vicsek_ros.experiments.runner import RunStats, run_tasks  # noqa: E402
from delay_vicsek_ros.experiments.tasks import Task, make_units  # noqa: E402
from conftest import terminal_signals  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PREFIX = "delay-vicsek-"
# ~0.8 s per realization on this machine (2·10⁷ particle-steps): long enough to be caught
# running by a SIGKILL 0.1 s after it starts (at 6000 steps, 0.2 s, it could finish first)
SLOW = dict(n_particles=1000, boundary="periodic", density=4.0, init="uniform", noise=0.1,
            delay=2, steps=20000, record_every=200)
BIAS = dict(n_particles=100, boundary="periodic", density=4.0, speed=0.5, noise=0.1, delay=3,
            init="uniform", leader_rule="bias", n_leaders=5, leader_start=151, steps=400,
            record_every=2)


def _slow_tasks():
    return [Task.of(make_params(SLOW | {"seed": s})) for s in range(4)]


def _mixed_tasks():
    kicks = [Task.of(make_params(n_particles=30, steps=60, seed=s, leader_rule="kick",
                                 turn_angle=1.0, noise=0.1, delay=2)) for s in range(4)]
    bias = [Task.of(make_params(BIAS | {"seed": 4, "turn_angle": phi}))
            for phi in (0.0, 0.05, 0.3)]
    return kicks + bias


def _same(a: dict, b: dict) -> bool:
    return sorted(a) == sorted(b) and all(
        a[k].dtype == b[k].dtype and np.array_equal(a[k], b[k]) for k in a)


@pytest.fixture(scope="module")
def cluster():
    cl = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None)
    client = distributed.Client(cl, set_as_default=False)
    client.wait_for_workers(2, timeout=120)
    yield cl, client
    client.close()
    cl.close()


@pytest.fixture(scope="module")
def slow_reference():
    return run_tasks(_slow_tasks(), jobs=1, cache=MemoryCache())


def _our_tasks(cl) -> list:
    return [k for k in list(cl.scheduler.tasks) if str(k).startswith(PREFIX)]


def _wait_idle(cl, client, timeout=20.0) -> None:
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        if not _our_tasks(cl) and not any(client.processing().values()):
            return
        time.sleep(0.1)
    raise AssertionError(f"tasks still on the cluster: {_our_tasks(cl)}")


# ============================================================================ equality
def test_dask_results_equal_local_bit_for_bit(cluster):
    cl, client = cluster
    tasks = _mixed_tasks()
    assert sorted(len(u.tasks) for u in make_units(tasks)) == [1, 1, 1, 1, 3]  # a shared transient
    ref = run_tasks(tasks, executor=LocalExecutor(1), cache=MemoryCache())
    st = RunStats()
    got = run_tasks(tasks, executor=DaskExecutor(client=client), cache=MemoryCache(), stats=st)
    assert st.computed == len(tasks) and st.cached == 0
    assert all(_same(ref[t.key], got[t.key]) for t in tasks)
    # the progress bar's feed: every realization counted once, as it finishes, on both
    for ex in (LocalExecutor(1), DaskExecutor(client=client)):
        counts, keys = [], []
        ex.run(make_units(tasks), MemoryCache(), lambda k, r: keys.append(k), counts.append)
        assert sum(counts) == len(tasks) and sorted(keys) == sorted(t.key for t in tasks)
    _wait_idle(cl, client)


def test_a_sweep_resumes_on_the_other_executor(cluster, tmp_path):
    cl, client = cluster
    tasks = _mixed_tasks()
    cache = ResultCache(tmp_path / "cache")
    a = RunStats()
    run_tasks(tasks[:3], executor=LocalExecutor(1), cache=cache, stats=a)  # "interrupted"
    b = RunStats()
    on_dask = run_tasks(tasks, executor=DaskExecutor(client=client), cache=cache, stats=b)
    assert (a.computed, b.computed, b.cached) == (3, len(tasks) - 3, 3)
    c = RunStats()
    back = run_tasks(tasks, executor=LocalExecutor(1), cache=cache, stats=c)
    assert (c.computed, c.cached) == (0, len(tasks))      # dask's results are in the cache
    fresh = run_tasks(tasks, jobs=1, cache=MemoryCache())
    assert all(_same(fresh[t.key], on_dask[t.key]) and _same(fresh[t.key], back[t.key])
               for t in tasks)


def test_a_worker_killed_mid_sweep_loses_no_result(cluster, slow_reference):
    """SIGKILL the worker process that is running a realization: the scheduler reruns its
    tasks on the other (and the restarted) worker; every result equals the local one."""
    cl, client = cluster
    pids = client.run(os.getpid)
    killed: dict = {}
    stop = threading.Event()

    def killer():
        while not stop.is_set():
            busy = {w: ks for w, ks in client.processing().items() if ks}
            if busy:
                time.sleep(0.1)                            # let it start computing
                w = next(iter(busy))
                keys = client.processing().get(w)          # what it runs now
                if not keys:
                    continue
                killed.update(worker=w, keys=list(keys), pid=pids[w])
                os.kill(pids[w], signal.SIGKILL)
                return
            time.sleep(0.02)

    th = threading.Thread(target=killer, daemon=True)
    th.start()
    st = RunStats()
    try:
        got = run_tasks(_slow_tasks(), executor=DaskExecutor(client=client),
                        cache=MemoryCache(), stats=st)
    finally:
        stop.set()
        th.join(5)
    assert killed, "no worker was caught running a task"
    with pytest.raises(ProcessLookupError):
        os.kill(killed["pid"], 0)                          # it really died
    for key in killed["keys"]:                             # its tasks ran again elsewhere
        into = [s[2] for s in cl.scheduler.story(key) if s[0] == key]
        assert into.count("processing") >= 2 and "memory" in into, into
    assert st.computed == 4
    assert all(_same(slow_reference[k], got[k]) for k in slow_reference)
    client.wait_for_workers(2, timeout=120)                # the nanny restarted it


def test_interrupt_cancels_submitted_tasks_and_keeps_whole_entries(cluster, slow_reference,
                                                                   tmp_path):
    cl, client = cluster
    tasks = _slow_tasks()
    cache = ResultCache(tmp_path / "cache")
    seen = []

    def ctrl_c(n):
        seen.append(n)
        raise KeyboardInterrupt

    ex = DaskExecutor(client=client)
    with pytest.raises(KeyboardInterrupt):
        ex.run(make_units(tasks), cache, lambda k, r: None, ctrl_c)
    _wait_idle(cl, client)                                 # nothing left queued or running
    done = [t for t in tasks if t.key in cache]
    assert len(done) == 1 and seen == [1]
    assert all(_same(cache.load(t.key), slow_reference[t.key]) for t in done)
    assert not [f for _, _, fs in os.walk(tmp_path) for f in fs if f.endswith(".tmp")]
    st = RunStats()
    run_tasks(tasks, executor=ex, cache=cache, stats=st)
    assert (st.computed, st.cached) == (3, 1)


# ============================================================================ the sweep command
def _sweep_args(out):
    return ["sweep", "linear_response", "--set", "n_particles=100", "--set", "n_leaders=5",
            "--set", "leader_start=200", "--steps", "500", "--grid", "delay=0,4",
            "--grid", "turn_angle=0.02,0.04,0.08", "--realizations", "2",
            "--measure", "polarization,kappa,alpha", "--out", str(out), "--no-cache", "--quiet",
            "--no-plot"]


def test_sweep_table_on_dask_is_identical_to_local(cluster, tmp_path, capsys, monkeypatch):
    """The sweep command on the cluster (address from DASK_SCHEDULER_ADDRESS) vs the local
    executor: byte-identical tidy and summary tables."""
    cl, client = cluster
    assert main(_sweep_args(tmp_path / "local.csv") + ["--jobs", "1"]) == 0
    assert "on local" in capsys.readouterr().out
    monkeypatch.setenv("DASK_SCHEDULER_ADDRESS", cl.scheduler_address)
    assert main(_sweep_args(tmp_path / "dask.csv") + ["--executor", "dask"]) == 0
    assert "on dask" in capsys.readouterr().out
    for suffix in (".csv", ".summary.csv"):
        local = (tmp_path / f"local{suffix}").read_bytes()
        assert local == (tmp_path / f"dask{suffix}").read_bytes()
    assert len(local.splitlines()) == 1 + 6
    _wait_idle(cl, client)


def test_sigint_of_a_dask_sweep_exits_130_and_cancels(cluster, tmp_path):
    """A real Ctrl-C (SIGINT) of ``delay-vicsek sweep --executor dask``: exit status 130 within
    seconds, no task left on the cluster, every cache entry whole. (Realizations of ~0.8 s, as
    SLOW: the signal must land before the fourth is done.)"""
    cl, client = cluster
    cache = tmp_path / "cache"
    args = ["sweep", "noise_decay", "--grid", "delay=1,2", "--realizations", "2",
            "--set", "n_particles=1000", "--set", "boundary=periodic", "--set", "init=uniform",
            "--steps", "20000", "--every", "200", "--out", str(tmp_path / "s.csv"),
            "--cache", str(cache), "--executor", "dask", "--scheduler", cl.scheduler_address,
            "--quiet"]
    proc = subprocess.Popen([sys.executable, "-m", "delay_vicsek_ros.cli", *args], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=terminal_signals)
    try:
        t_end = time.monotonic() + 120
        while time.monotonic() < t_end and proc.poll() is None:
            if cache.is_dir() and any(f.endswith(".npz") for _, _, fs in os.walk(cache)
                                      for f in fs):
                break
            time.sleep(0.05)
        assert proc.poll() is None, proc.communicate()
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    assert "interrupted" in err and "rerun the same command to resume" in err
    assert "Traceback" not in err
    _wait_idle(cl, client)
    entries = [os.path.join(d, f) for d, _, fs in os.walk(cache) for f in fs]
    assert entries and all(e.endswith(".npz") for e in entries) and len(entries) < 4
    rc = ResultCache(cache)
    assert all(rc.load(os.path.basename(e)[:-4]) is not None for e in entries)
    assert not (tmp_path / "s.csv").exists()


# ============================================================================ bad options
def test_bad_executor_options_are_one_line_errors(tmp_path, capsys, monkeypatch):
    import dask

    monkeypatch.delenv("DASK_SCHEDULER_ADDRESS", raising=False)
    base = ["noise_decay", "--grid", "delay=0", "--steps", "10", "--no-cache", "--quiet",
            "--out", str(tmp_path / "s.csv")]
    cases = [(["sweep", *base, "--executor", "dask"], "needs a scheduler address"),
             (["sweep", *base, "--scheduler", "tcp://127.0.0.1:9"], "needs --executor dask"),
             (["reproduce", "AnalyticalModel", "--executor", "dask", "--out",
               str(tmp_path / "f")], "needs a scheduler address"),
             (["reproduce", "AnalyticalModel", "--executor", "mpi"], "executor 'mpi'"),
             # refused before a Client exists (a Client given it printed a traceback 60 s on)
             (["sweep", *base, "--executor", "dask", "--scheduler", "notaurl"],
              "--scheduler 'notaurl' is not a Dask scheduler address (missing port number"),
             (["sweep", *base, "--executor", "dask", "--scheduler", "http://h:1"],
              "unknown address scheme 'http'"),
             (["sweep", *base, "--executor", "dask", "--scheduler", "tcp://127.0.0.1:9",
               "--worker-wait", "-1"], "--worker-wait = -1.0 is out of range: valid range")]
    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}):
        cases.append((["sweep", *base, "--executor", "dask", "--scheduler",
                       "tcp://127.0.0.1:9"], "cannot reach the Dask scheduler"))
        for args, words in cases:
            assert main(args) == 2, args
            err = capsys.readouterr().err
            assert words in err and err.count("\n") == 1, err
    assert os.listdir(tmp_path) == []
    with pytest.raises(ExecutorError, match="valid range"):
        make_executor("local", jobs=0)


def _pretend_other_code(restore: bool = False) -> None:
    """Runs on the workers: make them report another code version (or the real one again)."""
    from delay_vicsek_ros.experiments import cache, executors

    executors.current_code_version = (cache.current_code_version if restore
                                      else (lambda: "0.0.0+000000000000"))


def test_workers_running_other_code_are_refused(cluster):
    """A result computed by other code would be cached under this code's key: refuse it."""
    cl, client = cluster
    tasks = _mixed_tasks()[:2]
    cache = MemoryCache()
    client.run(_pretend_other_code)
    try:
        with pytest.raises(ExecutorError, match="code version 0.0.0"):
            run_tasks(tasks, executor=DaskExecutor(client=client), cache=cache)
    finally:
        client.run(_pretend_other_code, True)
    assert not any(t.key in cache for t in tasks)
    _wait_idle(cl, client)


def test_scheduler_local_starts_and_stops_a_cluster_of_its_own():
    tasks = _mixed_tasks()[:2]
    ref = run_tasks(tasks, jobs=1, cache=MemoryCache())
    ex = make_executor("dask", scheduler="local", jobs=1)
    with ex:
        got = run_tasks(tasks, executor=ex, cache=MemoryCache())
        info = ex.describe()
        cluster = ex._cluster
    assert info == {"executor": "dask", "scheduler": "local", "workers": 1}
    assert all(_same(ref[t.key], got[t.key]) for t in tasks)
    assert ex._cluster is None and cluster.status.name == "closed"


# ============================================================================ lost workers
def test_the_only_worker_killed_without_a_restart_is_reported_and_stops_the_run(tmp_path):
    """SIGKILL of the only worker, with no nanny to restart it: the run says that the
    scheduler has no worker left, waits ``worker_wait`` and stops with one line (it hung)."""
    cl = distributed.LocalCluster(n_workers=0, processes=True, host="127.0.0.1",
                                  dashboard_address=None)
    worker = subprocess.Popen([os.path.join(os.path.dirname(sys.executable), "dask"), "worker",
                               cl.scheduler_address, "--no-nanny", "--nthreads", "1",
                               "--host", "127.0.0.1", "--no-dashboard"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    client = distributed.Client(cl, set_as_default=False)
    lines: list[str] = []
    try:
        client.wait_for_workers(1, timeout=60)
        (address,) = client.nthreads()

        def kill_when_busy():
            while not any(client.processing().values()):
                time.sleep(0.02)
            worker.kill()

        th = threading.Thread(target=kill_when_busy, daemon=True)
        th.start()
        ex = DaskExecutor(client=client, worker_wait=1.0, log=lines.append)
        t0 = time.monotonic()
        with pytest.raises(ExecutorError) as info:
            run_tasks(_slow_tasks(), executor=ex, cache=MemoryCache())
        assert time.monotonic() - t0 < 30
    finally:
        worker.kill()
        worker.wait(10)
        client.close()
        cl.close()
    assert len(lines) == 1 and f"has no worker left (lost: {address})" in lines[0], lines
    assert "waiting up to 1 s for a worker to join" in lines[0]
    msg = str(info.value)
    assert f"every Dask worker of the client's scheduler is gone (lost: {address}) and none " \
           "joined within 1 s; 4 task(s) did not run" in msg, msg
    assert "\n" not in msg
