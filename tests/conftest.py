"""Fixtures for the multi-process ROS tests.

Every ROS participant of a test runs in a child process whose environment has
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and a ``ROS_DOMAIN_ID`` of its own (1..100, from the
pytest process id and a counter), so tests never talk to each other, to other test runs or to
the network. The pytest process itself never initialises rclpy. Children are always stopped
(SIGINT, then SIGKILL) when the test ends.
"""
from __future__ import annotations

import itertools
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
_counter = itertools.count()


def _domain_range() -> tuple[int, int]:
    """The domain ids this test run may use: ``DELAY_VICSEK_TEST_DOMAINS=LO-HI`` (inclusive, within
    0..232) for runs that must not meet each other on one machine; default 1..100."""
    spec = os.environ.get("DELAY_VICSEK_TEST_DOMAINS", "").strip()
    if not spec:
        return 1, 100
    lo, _, hi = spec.partition("-")
    lo, hi = int(lo), int(hi or lo)
    if not 0 <= lo <= hi <= 232:
        raise ValueError(f"DELAY_VICSEK_TEST_DOMAINS={spec!r} must be LO-HI with 0 <= LO <= HI <= 232")
    return lo, hi


def new_domain_id() -> int:
    """A ROS domain id for one test (in 1..100 unless ``DELAY_VICSEK_TEST_DOMAINS`` says
    otherwise): the process id spreads concurrent pytest runs, the counter separates the tests of
    one run."""
    lo, hi = _domain_range()
    return lo + (os.getpid() * 17 + next(_counter) * 37) % (hi - lo + 1)


def ros_env_for(domain_id: int) -> dict:
    from delay_vicsek_ros.nodes.runtime import ros_env

    env = ros_env(domain_id)
    env["PYTHONPATH"] = os.pathsep.join(
        [str(ROOT)] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
    return env


def terminal_signals() -> None:
    """``preexec_fn`` of a child that a test stops with signals: SIGINT, SIGTERM and SIGHUP at
    their defaults, as in a job started from a terminal, whatever the test run inherited (under
    ``nohup`` SIGHUP is ignored, and a shell's background job ignores SIGINT; a child would
    inherit that and the teardown tests would test the wrong thing)."""
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, signal.SIG_DFL)


class RosProcesses:
    """Child processes of one test (nodes and probes), with their logs in ``logdir``."""

    def __init__(self, env: dict, logdir: Path):
        self.env = env
        self.logdir = Path(logdir)
        self.logdir.mkdir(parents=True, exist_ok=True)
        self.procs: dict[str, subprocess.Popen] = {}
        self._logs = {}

    def start(self, name: str, argv: list[str]) -> subprocess.Popen:
        log = open(self.logdir / f"{name}.log", "wb")
        self._logs[name] = log
        proc = subprocess.Popen(argv, env=self.env, stdout=log, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL, cwd=str(ROOT),
                                preexec_fn=terminal_signals)
        self.procs[name] = proc
        return proc

    def node(self, module: str, *ros_args: str, name: str | None = None) -> subprocess.Popen:
        argv = [sys.executable, "-m", f"delay_vicsek_ros.nodes.{module}"]
        if ros_args:
            argv += ["--ros-args", *ros_args]
        return self.start(name or module, argv)

    def script(self, name: str, path: Path, *args: str) -> subprocess.Popen:
        return self.start(name, [sys.executable, str(path), *map(str, args)])

    def wait(self, name: str, timeout: float) -> int:
        try:
            return self.procs[name].wait(timeout)
        except subprocess.TimeoutExpired:
            raise AssertionError(f"{name} did not exit within {timeout:g} s; log:\n"
                                 f"{self.log(name)[-3000:]}") from None

    def stop(self, name: str, timeout: float = 15.0) -> int | None:
        """SIGINT, wait, SIGKILL if needed; returns the exit status (None if killed)."""
        proc = self.procs[name]
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                return proc.wait(timeout)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(10)
                return None
        return proc.returncode

    def kill(self, name: str) -> None:
        proc = self.procs[name]
        if proc.poll() is None:
            proc.kill()
            proc.wait(10)

    def stop_all(self) -> None:
        for name in reversed(list(self.procs)):
            try:
                self.stop(name, 10.0)
            finally:
                self._logs[name].close()

    def log(self, name: str) -> str:
        self._logs[name].flush()
        return (self.logdir / f"{name}.log").read_text(encoding="utf-8", errors="replace")

    def running(self, name: str) -> bool:
        return self.procs[name].poll() is None


@pytest.fixture
def ros_env() -> dict:
    """Environment for the ROS child processes of one test (own domain, loopback only)."""
    return ros_env_for(new_domain_id())


@pytest.fixture
def ros_procs(ros_env, tmp_path):
    procs = RosProcesses(ros_env, tmp_path / "logs")
    try:
        yield procs
    finally:
        procs.stop_all()


def wait_until(predicate, timeout: float, what: str, interval: float = 0.05):
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        value = predicate()
        if value:
            return value
        time.sleep(interval)
    raise AssertionError(f"timed out after {timeout:g} s waiting for {what}")
