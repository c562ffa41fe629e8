"""Batch runs to bags and the `delay-vicsek` command line (no ROS graph)."""
import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

import msg_tools
from delay_vicsek_ros import Simulation, load_config
from delay_vicsek_ros.batch import (POSES_TOPIC, PROVENANCE_KEY, PROVENANCE_TOPIC, record_run,
                                    recorded_params)
from delay_vicsek_ros.cli import main
from conftest import new_domain_id

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _cli(*args, cwd=None):
    """Run the CLI in a fresh interpreter: exit status, stdout, stderr."""
    proc = subprocess.run([sys.executable, "-m", "delay_vicsek_ros.cli", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=300)
    return proc.returncode, proc.stdout, proc.stderr


def _mcap(bag):
    return open(os.path.join(bag, os.path.basename(bag) + "_0.mcap"), "rb").read()


def test_bag_holds_the_engine_trajectory(tmp_path):
    p = load_config("sudden_turn", {"delay": 2, "steps": 60, "record_every": 3, "seed": 5})
    res = record_run(p, tmp_path / "bag")
    traj = Simulation(p).run(p.steps, p.record_every)
    with msg_tools.BagReader(tmp_path / "bag") as reader:
        counts = reader.check_counts()
        assert counts[POSES_TOPIC] == len(traj.steps) == 21
        assert counts[PROVENANCE_TOPIC] == 1
        prov = json.loads(reader.custom_data[PROVENANCE_KEY])
        stamps = [m.log_time_ns for m in reader.messages(POSES_TOPIC)]
    assert stamps == [int(s) * p.time_step_ns for s in traj.steps]
    assert prov["params"] == recorded_params(p) and prov["leaders"] == [0]
    assert prov["commands"] == [{"rule": "kick", "angle": 1.0, "step": 0, "leaders": [0]}]
    series = msg_tools.read_pose_frames(tmp_path / "bag")
    assert np.array_equal(series.positions, traj.positions)       # positions exactly
    np.testing.assert_allclose(series.headings, traj.headings, atol=1e-15)
    np.testing.assert_array_equal(res.steps, traj.steps)


def test_same_seed_byte_identical_bag_different_seed_not(tmp_path):
    """The bag's own name is inside it (rosbag2 records its file names), so compare bags
    written to the same path."""
    p = load_config("collective_turn", {"delay": 5, "steps": 50})
    bag = tmp_path / "bag"
    record_run(p, bag)
    first, meta = _mcap(bag), open(bag / "metadata.yaml").read()
    record_run(p, bag, overwrite=True)
    assert _mcap(bag) == first and open(bag / "metadata.yaml").read() == meta
    record_run(p.replace(seed=1), bag, overwrite=True)
    assert _mcap(bag) != first


def test_cli_run_writes_bag_plot_and_prints_polarization(tmp_path):
    out = tmp_path / "run"
    rc = main(["run", "sudden_turn", "--set", "delay=1", "--steps", "40", "--seed", "2",
               "--out", str(out), "--quiet"])
    assert rc == 0
    assert (out / "metadata.yaml").exists() and (tmp_path / "run.png").stat().st_size > 10_000
    with msg_tools.BagReader(out) as r:
        prov = json.loads(r.custom_data[PROVENANCE_KEY])
    assert prov["params"]["delay"] == 1 and prov["seed"] == 2 and prov["params"]["steps"] == 40


@pytest.mark.parametrize("args, message", [
    (["--set", "delay=-1"], "parameter 'delay' = -1 is out of range: valid range [0, 100000]"),
    (["--set", "delay=1.5"], "parameter 'delay' must be an integer in [0, 100000], got 1.5"),
    (["--set", "n_particles=0"], "parameter 'n_particles' = 0 is out of range"),
    (["--set", "noise=4"], "parameter 'noise' = 4.0 is out of range: valid range [0, pi]"),
    (["--set", "speed=-1"], "parameter 'speed' = -1.0 is out of range"),
    (["--set", "speed=nan"], "parameter 'speed' must be finite"),
    (["--set", "turn_angle=inf"], "parameter 'turn_angle' must be finite"),
    (["--set", "n_leaders=40", "--set", "leader_rule=bias"], "'n_leaders' = 40 exceeds"),
    (["--set", "boundary=periodic", "--set", "box_size=2"], "box too small for the cell list"),
    (["--set", "boundary=periodic", "--set", "box_size=-3"], "'box_size' = -3.0 is out of"),
    (["--set", "tau=3"], "unknown parameter 'tau'"),
    (["--set", "delay"], "must have the form key=value"),
])
def test_cli_bad_input_exit_2_no_traceback_no_bag(tmp_path, args, message):
    out = tmp_path / "bag"
    rc, stdout, stderr = _cli("run", "sudden_turn", "--out", str(out), "--quiet", *args)
    assert rc == 2
    assert message in stderr, stderr
    assert "Traceback" not in stderr and stderr.count("\n") == 1
    assert not out.exists()


def test_cli_bad_files_and_existing_output(tmp_path):
    empty = tmp_path / "empty.yaml"
    empty.write_text("")
    broken = tmp_path / "broken.yaml"
    broken.write_text("delay: [\n")
    unknown = tmp_path / "unknown.yaml"
    unknown.write_text("/**:\n  ros__parameters:\n    dleay: 3\n")
    for cfg, message in [(empty, "is empty"), (broken, "not valid YAML"),
                         (unknown, "unknown parameter 'dleay'"),
                         (tmp_path / "nope.yaml", "neither a file nor a packaged scenario")]:
        rc, _, stderr = _cli("run", str(cfg), "--out", str(tmp_path / "o"), "--quiet")
        assert rc == 2 and message in stderr and "Traceback" not in stderr
        assert not (tmp_path / "o").exists()
    # an existing bag is never overwritten without --force
    out = tmp_path / "exists"
    assert main(["run", "sudden_turn", "--steps", "5", "--out", str(out), "--quiet",
                 "--no-plot"]) == 0
    before = _mcap(out)
    rc, _, stderr = _cli("run", "sudden_turn", "--steps", "7", "--out", str(out), "--quiet")
    assert rc == 2 and "exists; use --force" in stderr and _mcap(out) == before
    assert main(["run", "sudden_turn", "--steps", "7", "--out", str(out), "--quiet",
                 "--no-plot", "--force"]) == 0
    with msg_tools.BagReader(out) as r:
        assert r.check_counts()[POSES_TOPIC] == 8


def test_params_and_scenarios_commands(capsys):
    assert main(["params"]) == 0
    table = capsys.readouterr().out
    assert "| `delay` | τ |" in table and "| `noise` | η |" in table
    readme = open(os.path.join(ROOT, "docs", "parameters.md"), encoding="utf-8").read()
    for line in table.splitlines()[2:]:
        assert line in readme, f"docs/parameters.md parameter table is stale: {line}"
    assert main(["scenarios"]) == 0
    assert "linear_response" in capsys.readouterr().out


def test_colcon_build_installs_executables_and_ament_marker(tmp_path):
    """`colcon build` puts the console scripts where `ros2 run` looks for them."""
    colcon = shutil.which("colcon", path=os.path.dirname(sys.executable)) or shutil.which("colcon")
    assert colcon, "colcon is installed by requirements-test.txt"
    src = tmp_path / "ws" / "src" / "delay_vicsek_ros"
    files = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard"],
                           cwd=ROOT, capture_output=True, text=True, check=True).stdout.split()
    for f in files:
        if not os.path.lexists(os.path.join(ROOT, f)):
            continue
        dst = src / f
        dst.parent.mkdir(parents=True, exist_ok=True)
        if os.path.islink(os.path.join(ROOT, f)):
            os.symlink(os.readlink(os.path.join(ROOT, f)), dst)
        else:
            shutil.copy2(os.path.join(ROOT, f), dst)
    ws = tmp_path / "ws"
    proc = subprocess.run([colcon, "build", "--base-paths", "src"], cwd=ws, capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    lib = ws / "install" / "delay_vicsek_ros" / "lib" / "delay_vicsek_ros"
    for exe in ("simulator", "leader_controller", "analyzer", "recorder", "delay-vicsek"):
        assert os.access(lib / exe, os.X_OK), exe
    marker = ws / "install" / "delay_vicsek_ros" / "share" / "ament_index" / \
        "resource_index" / "packages" / "delay_vicsek_ros"
    assert marker.exists()
    assert (ws / "install" / "delay_vicsek_ros" / "share" / "delay_vicsek_ros" / "package.xml"
            ).exists()
    # the installed executable starts (from the install tree, not the source tree)
    env = dict(os.environ)
    site = next((ws / "install" / "delay_vicsek_ros" / "lib").glob("python3*/site-packages"))
    env["PYTHONPATH"] = str(site)
    run = subprocess.run([sys.executable, str(lib / "delay-vicsek"), "scenarios"], env=env,
                         cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert run.returncode == 0 and "sudden_turn" in run.stdout, run.stderr
    # an installed node starts too (rclpy imported, parameters declared from the schema): a bad
    # parameter ends it at once with one line and status 2
    env.update(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=str(new_domain_id()))
    node = subprocess.run([sys.executable, str(lib / "simulator"), "--ros-args", "-p",
                           "delay:=-1"], env=env, cwd=tmp_path, capture_output=True, text=True,
                          timeout=120)
    assert node.returncode == 2, node.stdout + node.stderr
    assert "parameter 'delay' = -1 is out of range" in node.stdout + node.stderr
