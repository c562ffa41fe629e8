"""Teardown: ``delay-vicsek demo`` stops every node on SIGINT, SIGTERM and SIGHUP; a node whose
launcher died exits and closes its bag (so it never records a later run); a Ctrl-C while the
nodes are still starting leaves no traceback; launch/demo.launch.py checks its arguments like the
CLI. (The same with the real ``ros2 launch``: tests/test_nodes_launch.py.)"""
from __future__ import annotations

import importlib.util
import os
import signal
import subprocess
import sys
import types

import pytest

import msg_tools
from delay_vicsek_ros.nodes import runtime as RT
from delay_vicsek_ros.nodes.demo import NODES, launch_settings, node_parameters
from delay_vicsek_ros.params import ParameterError, config_path, list_configs

from conftest import ROOT, new_domain_id, ros_env_for, terminal_signals, wait_until

POSES = "/flock/poses"


# ------------------------------------------------------------------------------ helpers
def children(pid: int) -> list[int]:
    """The pids whose parent is ``pid`` (from /proc)."""
    out = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat", encoding="ascii", errors="replace") as fh:
                    fields = fh.read().rpartition(")")[2].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                out.append(int(entry))
    return out


def alive(pids) -> list[int]:
    return [p for p in pids if not RT._gone(p)]


class Demo:
    """``delay-vicsek demo`` on a small flock in a session of its own (like a shell job: its
    process group is the one a terminal's Ctrl-C reaches)."""

    def __init__(self, tmp_path, steps=3000, rate=100.0, domain=None):
        self.out = tmp_path / "demo"
        self.logs = tmp_path / "demo.logs"
        self.env = ros_env_for(new_domain_id() if domain is None else domain)
        self.stderr = open(tmp_path / "demo.stderr", "w+")
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "delay_vicsek_ros.cli", "demo", "sudden_turn", "--out",
             str(self.out), "--quiet", "--no-plot", "--set", "n_particles=60", "--steps",
             str(steps), "--rate", str(rate), "--timeout", "90",
             "--domain-id", self.env["ROS_DOMAIN_ID"]],
            env=self.env, stdout=subprocess.DEVNULL, stderr=self.stderr, cwd=ROOT,
            start_new_session=True, preexec_fn=terminal_signals)
        self.nodes: list[int] = []

    def wait_nodes(self) -> list[int]:
        self.nodes = wait_until(lambda: (k := children(self.proc.pid)) and len(k) == 4 and k,
                                60, "the demo's four node processes")
        return self.nodes

    def wait_frames(self) -> None:
        """Until the simulator reports a published frame (all four nodes are up)."""
        log = self.logs / "simulator.log"
        wait_until(lambda: log.exists() and "progress step=" in log.read_text(), 90,
                   "the simulator's first progress line")

    def log(self, name: str) -> str:
        return (self.logs / f"{name}.log").read_text(errors="replace")

    def err(self) -> str:
        self.stderr.seek(0)
        return self.stderr.read()

    def cleanup(self) -> None:
        for pid in alive(self.nodes):
            os.kill(pid, signal.SIGKILL)
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait(10)
        self.stderr.close()


@pytest.fixture
def demo(tmp_path):
    made = []

    def make(**kw):
        made.append(Demo(tmp_path, **kw))
        return made[-1]

    yield make
    for d in made:
        d.cleanup()


# ------------------------------------------------------------------------ demo, signals
@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGHUP], ids=["SIGTERM", "SIGHUP"])
def test_demo_stops_every_node_and_closes_the_bag_on(signum, demo):
    d = demo()
    nodes = d.wait_nodes()
    d.wait_frames()
    d.proc.send_signal(signum)
    rc = d.proc.wait(40)
    assert rc == 128 + signum, d.err()
    assert alive(nodes) == []                     # reaped by the demo, none left behind
    with pytest.raises(ProcessLookupError):       # nor anything else of their process group
        os.killpg(nodes[0], 0)
    assert f"demo: stopped by {signal.Signals(signum).name}; the nodes are stopped" in d.err()
    counts = msg_tools.BagReader(d.out).check_counts()      # closed: metadata.yaml, summary
    assert counts[POSES] >= 1
    for name in NODES:
        assert "Traceback" not in d.log(name)


def test_killed_demo_orphans_exit_close_their_bag_and_record_no_later_run(demo, ros_procs):
    d = demo(domain=int(ros_procs.env["ROS_DOMAIN_ID"]))
    nodes = d.wait_nodes()
    d.wait_frames()
    d.proc.kill()                                 # SIGKILL: the demo cannot stop anything
    d.proc.wait(10)
    wait_until(lambda: not alive(nodes), 30, "the orphaned nodes to exit")
    assert "exited: shutting down" in d.log("recorder")
    counts = msg_tools.BagReader(d.out).check_counts()      # closed, no recover=True needed
    assert counts[POSES] >= 1
    # a later run on the same domain: no recorder of the killed demo is there to record it
    ros_procs.node("simulator", "-p", "n_particles:=20", "-p", "steps:=20", "-p",
                   "rate_hz:=40.0", "-p", "exit_on_finish:=true")
    assert ros_procs.wait("simulator", 60) == 0, ros_procs.log("simulator")
    assert sorted(p.name for p in d.out.parent.iterdir() if p.name.startswith("demo_run")) == []
    assert msg_tools.BagReader(d.out).check_counts() == counts


def test_early_ctrl_c_stops_the_starting_nodes_without_a_traceback(demo):
    d = demo()
    nodes = d.wait_nodes()               # just spawned: every node is still importing
    os.killpg(d.proc.pid, signal.SIGINT)  # what Ctrl-C at the terminal sends
    assert d.proc.wait(60) == 130, d.err()
    assert alive(nodes) == []
    assert "Traceback" not in d.err()
    for name in NODES:
        log = d.log(name)
        assert "Traceback" not in log and "KeyboardInterrupt" not in log, (name, log)


# ---------------------------------------------------------------- the parent watch itself
def test_watched_parent_follows_the_launcher_named_in_the_environment():
    parent = os.getppid()
    assert RT.watched_parent({}) == (parent if parent != 1 else None)
    assert RT.watched_parent({RT.LAUNCHER_PID: str(parent)}) == parent
    assert RT.watched_parent({RT.LAUNCHER_PID: "0"}) is None          # opted out
    with pytest.raises(RT.NodeError, match="must be a process id"):
        RT.watched_parent({RT.LAUNCHER_PID: "abc"})
    gone = subprocess.Popen(["true"])
    gone.wait()                                    # a launcher that has exited
    with pytest.raises(RT.LauncherGone, match=f"pid {gone.pid}"):
        RT.watched_parent({RT.LAUNCHER_PID: str(gone.pid)})
    # a launcher that runs but is not the parent (a launch prefix in between): the parent
    assert RT.watched_parent({RT.LAUNCHER_PID: str(os.getpid())}) == parent


def test_a_process_started_with_the_stop_signals_held_inherits_them_blocked():
    with RT.stop_signals_held():
        child = subprocess.Popen(["sleep", "5"])
    try:
        status = open(f"/proc/{child.pid}/status").read()
        blocked = int(status.split("SigBlk:")[1].split()[0], 16)
        for signum in RT.STOP_SIGNALS:
            assert blocked >> (signum - 1) & 1, signal.Signals(signum).name
        here = signal.pthread_sigmask(signal.SIG_BLOCK, [])
        assert not set(RT.STOP_SIGNALS) & here                    # this thread: as it was
    finally:
        child.kill()
        child.wait()


# ---------------------------------------------------------------------- launch arguments
def test_launch_arguments_are_checked_like_the_cli(tmp_path):
    for bad in ("demoo", str(tmp_path / "missing.yaml")):
        with pytest.raises(ParameterError) as exc:
            launch_settings(bad, "bags/x", "false", "0.0")
        text = str(exc.value)
        assert "\n" not in text and f"scenario:={bad}" in text
        assert all(name in text for name in list_configs())
    bad_value = tmp_path / "bad.yaml"
    bad_value.write_text("/**:\n  ros__parameters:\n    noise: 5.0\n")
    with pytest.raises(ParameterError, match=r"scenario:=.*'noise' = 5.0 is out of range"):
        launch_settings(str(bad_value), "bags/x", "false", "0.0")
    with pytest.raises(ParameterError, match="overwrite:=maybe must be true or false"):
        launch_settings("demo", "bags/x", "maybe", "0.0")
    for rate in ("-1", "fast", "inf", "nan"):
        with pytest.raises(ParameterError, match=f"rate_hz:={rate} must be a number >= 0"):
            launch_settings("demo", "bags/x", "false", rate)
    path, nodes = launch_settings("demo", "bags/x", "True", "25")
    assert path == os.path.abspath(config_path("demo"))
    assert nodes == node_parameters("bags/x", True, 25.0, 1.0)
    assert list(nodes) == list(NODES)


def _load_launch_file(monkeypatch):
    """launch/demo.launch.py with stand-ins for the ``launch`` and ``launch_ros`` classes."""
    class Action:
        def __init__(self, *args, **kwargs):
            self.args, self.kwargs = args, kwargs

    class LaunchConfiguration:
        def __init__(self, name):
            self.name = name

        def perform(self, context):
            return context[self.name]

    fakes = {"launch": {"LaunchDescription": Action},
             "launch.actions": {"DeclareLaunchArgument": Action, "OpaqueFunction": Action,
                                "Shutdown": Action},
             "launch.substitutions": {"LaunchConfiguration": LaunchConfiguration},
             "launch_ros": {}, "launch_ros.actions": {"Node": Action}}
    for name, attrs in fakes.items():
        monkeypatch.setitem(sys.modules, name, types.SimpleNamespace(**attrs))
    spec = importlib.util.spec_from_file_location("demo_launch", ROOT / "launch" /
                                                  "demo.launch.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_launch_file_checks_its_arguments_and_names_itself_to_its_nodes(monkeypatch):
    launch = _load_launch_file(monkeypatch)
    defaults = {a.args[0]: a.kwargs["default_value"]
                for a in launch.generate_launch_description().args[0] if a.args}
    with pytest.raises(ParameterError, match="scenario:=demoo: .*packaged scenarios: "):
        launch._nodes(dict(defaults, scenario="demoo"))
    actions = launch._nodes(dict(defaults, output="bags/y", namespace="f1"))
    assert [a.kwargs["name"] for a in actions] == list(NODES)
    for a in actions:
        assert a.kwargs["additional_env"] == {RT.LAUNCHER_PID: str(os.getpid())}
        assert a.kwargs["parameters"][0] == os.path.abspath(config_path("demo"))
        assert a.kwargs["namespace"] == "f1"
    assert actions[0].kwargs["parameters"][1] == {"output": "bags/y", "overwrite": False}
