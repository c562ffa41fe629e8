"""launch/demo.launch.py with the real ``ros2 launch`` (ros2launch from ROS 2 Jazzy's public
source; not on PyPI: docs/ros-interface.md, "The ros2 command and a colcon build"). Skipped
cleanly where it is not installed."""
from __future__ import annotations

import importlib.util
import os
import shutil
import subprocess
import sys

import pytest

import msg_tools
from delay_vicsek_ros import make_params

from conftest import ROOT, new_domain_id, ros_env_for

pytestmark = pytest.mark.skipif(
    importlib.util.find_spec("ros2launch") is None or shutil.which("ros2") is None
    and not (ROOT / ".venv" / "bin" / "ros2").exists(),
    reason="ros2 launch is not installed (docs/ros-interface.md#the-ros2-command-and-a-colcon-build)")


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


def test_launch_file_runs_a_namespaced_flock_overwrites_and_ends(tmp_path):
    scenario = dict(n_particles=60, steps=150, leader_rule="bias", n_leaders=3, turn_angle=0.1,
                    leader_start=20, boundary="periodic", init="uniform", seed=2)
    import yaml

    scen = tmp_path / "small.yaml"
    scen.write_text(yaml.safe_dump({"/**": {"ros__parameters": scenario}}))
    bag = tmp_path / "bag"
    bag.mkdir()                                    # an existing (empty) bag directory
    env = ros_env_for(new_domain_id())
    ros2 = shutil.which("ros2") or str(ROOT / ".venv" / "bin" / "ros2")
    venv = os.path.dirname(os.path.dirname(ros2))
    env["AMENT_PREFIX_PATH"] = os.pathsep.join([str(_prefix(tmp_path)), venv])
    stubs = os.path.join(venv, "ros2-stubs")
    env["PYTHONPATH"] = os.pathsep.join([p for p in (stubs, env.get("PYTHONPATH")) if p])
    cmd = [ros2, "launch", "delay_vicsek_ros", "demo.launch.py", f"scenario:={scen}",
           f"output:={bag}", "namespace:=flockL"]
    refused = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=120)
    assert "already exists" in refused.stdout + refused.stderr      # overwrite defaults false
    done = subprocess.run(cmd + ["overwrite:=true"], env=env, capture_output=True, text=True,
                          timeout=180)
    out = done.stdout + done.stderr
    assert done.returncode == 0, out[-4000:]
    assert "shutting down launched system" in out       # the simulator's exit ended the launch
    p = make_params(scenario)
    reader = msg_tools.BagReader(bag)
    assert reader.custom_data["delay_vicsek_ros.namespace"] == "/flockL"
    assert len(list(reader.messages("/flock/poses"))) == p.steps + 1
