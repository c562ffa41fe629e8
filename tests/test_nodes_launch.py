"""launch/demo.launch.py with the real ``ros2 launch`` (ros2launch from ROS 2 Jazzy: a ROS 2
install, or ros2cli and launch built from source into a venv, see docs/ros-interface.md). The
``ros2`` on PATH, else the repository's .venv/bin/ros2, is used if its venv has ros2launch;
skipped cleanly where there is none."""
from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest

import msg_tools
from delay_vicsek_ros import make_params
from delay_vicsek_ros.nodes.runtime import _gone
from delay_vicsek_ros.params import list_configs

from conftest import ROOT, new_domain_id, ros_env_for, terminal_signals, wait_until


def _ros2() -> str | None:
    """A ``ros2`` whose venv has ros2launch."""
    for ros2 in (shutil.which("ros2"), str(ROOT / ".venv" / "bin" / "ros2")):
        if ros2 and os.path.exists(ros2):
            venv = Path(ros2).resolve().parent.parent
            if any(venv.glob("lib/python3*/site-packages/ros2launch")):
                return ros2
    return None


ROS2 = _ros2()
pytestmark = pytest.mark.skipif(ROS2 is None, reason="ros2 launch is not installed (ROS 2 "
                                "Jazzy's ros2cli and launch; see docs/ros-interface.md)")


def _prefix(tmp_path):
    """An ament prefix holding the package as colcon would install it."""
    x = tmp_path / "prefix"
    share = x / "share" / "delay_vicsek_ros"
    (x / "share" / "ament_index" / "resource_index" / "packages").mkdir(parents=True)
    (x / "share" / "ament_index" / "resource_index" / "packages" / "delay_vicsek_ros").touch()
    (share / "launch").mkdir(parents=True)
    (share / "config").mkdir()
    shutil.copy(ROOT / "package.xml", share)
    shutil.copy(ROOT / "launch" / "demo.launch.py", share / "launch")
    for f in (ROOT / "delay_vicsek_ros" / "config").glob("*.yaml"):
        shutil.copy(f, share / "config")
    lib = x / "lib" / "delay_vicsek_ros"
    lib.mkdir(parents=True)
    for name in ("simulator", "analyzer", "leader_controller", "recorder"):
        exe = lib / name
        exe.write_text(f'#!/bin/sh\nexec {sys.executable} -m delay_vicsek_ros.nodes.{name} "$@"\n')
        exe.chmod(0o755)
    return x


def _launch_env(tmp_path) -> dict:
    env = ros_env_for(new_domain_id())
    venv = os.path.dirname(os.path.dirname(ROS2))
    env["AMENT_PREFIX_PATH"] = os.pathsep.join([str(_prefix(tmp_path)), venv])
    stubs = os.path.join(venv, "ros2-stubs")
    env["PYTHONPATH"] = os.pathsep.join([p for p in (stubs, env.get("PYTHONPATH")) if p])
    return env


def _scenario(tmp_path, **values) -> Path:
    import yaml

    scen = tmp_path / "small.yaml"
    scen.write_text(yaml.safe_dump({"/**": {"ros__parameters": values}}))
    return scen


def test_launch_file_runs_a_namespaced_flock_overwrites_and_ends(tmp_path):
    scenario = dict(n_particles=60, steps=150, leader_rule="bias", n_leaders=3, turn_angle=0.1,
                    leader_start=20, boundary="periodic", init="uniform", seed=2)
    scen = _scenario(tmp_path, **scenario)
    bag = tmp_path / "bag"
    bag.mkdir()                                    # an existing (empty) bag directory
    env = _launch_env(tmp_path)
    cmd = [ROS2, "launch", "delay_vicsek_ros", "demo.launch.py", f"scenario:={scen}",
           f"output:={bag}", "namespace:=flockL"]
    refused = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=120,
                             cwd=tmp_path)
    assert "already exists" in refused.stdout + refused.stderr      # overwrite defaults false
    done = subprocess.run(cmd + ["overwrite:=true"], env=env, capture_output=True, text=True,
                          timeout=180, cwd=tmp_path)
    out = done.stdout + done.stderr
    assert done.returncode == 0, out[-4000:]
    assert "shutting down launched system" in out       # the simulator's exit ended the launch
    p = make_params(scenario)
    reader = msg_tools.BagReader(bag)
    assert reader.custom_data["delay_vicsek_ros.namespace"] == "/flockL"
    assert len(list(reader.messages("/flock/poses"))) == p.steps + 1


def test_an_unknown_scenario_stops_the_launch_in_one_line(tmp_path):
    done = subprocess.run([ROS2, "launch", "delay_vicsek_ros", "demo.launch.py",
                           "scenario:=demoo"], env=_launch_env(tmp_path), capture_output=True,
                          text=True, timeout=120, cwd=tmp_path)
    out = done.stdout + done.stderr
    assert done.returncode != 0, out
    errors = [line for line in out.splitlines() if "ERROR" in line]
    assert len(errors) == 1 and "scenario:=demoo" in errors[0], out
    assert all(name in errors[0] for name in list_configs())
    assert "Parameter file path is not a file" not in out and "process started" not in out


def test_nodes_exit_and_close_the_bag_when_ros2_launch_is_hung_up(tmp_path):
    """``launch`` does not handle SIGHUP: it dies, and its nodes see their parent go."""
    scen = _scenario(tmp_path, n_particles=60, steps=3000)
    bag = tmp_path / "bag"
    log = open(tmp_path / "launch.log", "w+")
    proc = subprocess.Popen([ROS2, "launch", "delay_vicsek_ros", "demo.launch.py",
                             f"scenario:={scen}", f"output:={bag}", "rate_hz:=100"],
                            env=_launch_env(tmp_path), stdout=log, stderr=subprocess.STDOUT,
                            cwd=tmp_path, start_new_session=True,
                            preexec_fn=terminal_signals)
    nodes = []
    try:
        wait_until(lambda: "progress step=" in (tmp_path / "launch.log").read_text(), 120,
                   "the simulator's first progress line")
        nodes = [int(p) for p in subprocess.run(["ps", "-o", "pid=", "--ppid", str(proc.pid)],
                                                capture_output=True, text=True).stdout.split()]
        assert len(nodes) == 4
        proc.send_signal(signal.SIGHUP)
        assert proc.wait(30) == -signal.SIGHUP
        wait_until(lambda: all(_gone(p) for p in nodes), 30, "the launched nodes to exit")
        assert msg_tools.BagReader(bag).check_counts()["/flock/poses"] >= 1
    finally:
        for p in nodes:
            if not _gone(p):
                os.kill(p, signal.SIGKILL)
        if proc.poll() is None:
            proc.kill()
        proc.wait(10)
        log.close()
