"""What a new user meets first: a clean set-up, sane progress estimates, and one-line answers to
the usual slips (a closed pipe, ``--set KEY VALUE``, ``--out`` on a file), scenario descriptions
printed whole."""
from __future__ import annotations

import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

import msg_tools

from delay_vicsek_ros.batch import POSES_TOPIC
from delay_vicsek_ros.cli import main, scenario_description
from delay_vicsek_ros.params import config_path, list_configs

ROOT = Path(__file__).resolve().parent.parent


def test_the_editable_install_is_a_plain_path_in_setuptools_default_mode():
    """scripts/setup.sh installs with setuptools' default editable mode (no transitional
    'compat' mode and its 14-line warning), and setup.py's layout makes that mode a static .pth
    of the checkout (the condition setuptools checks), not an import hook with its own
    warning."""
    from setuptools._distutils.core import run_setup
    from setuptools.command.editable_wheel import _simple_layout

    line = next(x for x in (ROOT / "scripts" / "setup.sh").read_text().splitlines()
                if "pip install" in x and " -e ." in x)
    assert "editable_mode" not in line and "config-settings" not in line, line
    cwd = os.getcwd()
    os.chdir(ROOT)
    try:
        dist = run_setup("setup.py", stop_after="init")
    finally:
        os.chdir(cwd)
    assert {"delay_vicsek_ros", "msg_tools"} <= set(dist.packages)
    assert set(dist.package_dir) == {""} and _simple_layout(dist.packages, dist.package_dir,
                                                             str(ROOT))
    scripts = {e.split(" = ")[0] for e in dist.entry_points["console_scripts"]}
    assert scripts == {"delay-vicsek", "simulator", "leader_controller", "analyzer", "recorder",
                       "foxglove_server"}


def test_progress_times_the_steps_not_the_start_up():
    """The bar starts at the first step reported: 2 steps after 0.4 s of start-up and 2 more
    0.05 s later give an estimate of seconds (0.05 s per 2 steps), not the hours of
    2 steps / 0.4 s."""
    from tqdm import tqdm

    from delay_vicsek_ros.cli_args import step_progress as _progress

    update, close = _progress(4000, "simulating", quiet=False)
    time.sleep(0.4)                 # imports, compilation, a ROS graph coming up
    t_first = time.time()
    update(2)
    time.sleep(0.05)
    update(4)
    (bar,) = [b for b in tqdm._instances if b.desc == "simulating"]
    try:
        assert bar.start_t >= t_first - 1e-3 and bar.initial == 2 and bar.n == 4
        d = bar.format_dict
        rate = (d["n"] - d["initial"]) / d["elapsed"]
        assert (4000 - 4) / rate < 600      # 10 min at most; from the start-up it reads > 8 min
    finally:
        close()
    assert _progress(10, "x", quiet=True)[0] is None


@pytest.mark.parametrize("command", ["params", "scenarios"])
def test_a_closed_pipe_ends_quietly(command):
    """``delay-vicsek params | head``: the reader goes away; no BrokenPipeError traceback."""
    p = subprocess.Popen([sys.executable, "-m", "delay_vicsek_ros.cli", command],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=ROOT)
    p.stdout.close()
    err = p.stderr.read().decode()
    assert p.wait(timeout=60) == 0 and err == "", err


@pytest.mark.parametrize("command", ["run", "demo", "sweep"])
def test_set_key_space_value_is_one_line_naming_the_form(command, capsys):
    argv = [command, "sudden_turn", "--set", "delay", "5"] + (
        ["--out", "x.csv"] if command == "sweep" else ["--out", "x"] if command == "run" else [])
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err == ("delay-vicsek: error: --set delay 5: an override is one word, --set "
                   "KEY=VALUE: write --set delay=5\n")
    with pytest.raises(SystemExit):       # another stray word: argparse's own message
        main(["params", "extra"])
    assert "unrecognized arguments: extra" in capsys.readouterr().err


def test_an_output_that_force_cannot_replace_is_not_offered_force(tmp_path, capsys):
    (tmp_path / "README.md").write_text("mine\n")
    (tmp_path / "docs").mkdir()
    (tmp_path / "docs" / "notes.md").write_text("mine\n")
    for out, word in (("README.md", "it is not a directory; choose another --out"),
                      ("docs", "not a bag directory written by msg_tools")):
        for force in ([], ["--force"]):
            assert main(["run", "sudden_turn", "--out", str(tmp_path / out), "--quiet",
                         *force]) == 2
            err = capsys.readouterr().err
            assert word in err and "use --force" not in err and len(err.splitlines()) == 1
    assert (tmp_path / "README.md").read_text() == "mine\n"
    assert (tmp_path / "docs" / "notes.md").read_text() == "mine\n"


def test_scenarios_print_each_description_whole(capsys):
    assert main(["scenarios"]) == 0
    out = capsys.readouterr().out
    blocks = re.split(r"\n(?=\S)", out.strip())
    assert [b.split()[0] for b in blocks] == list(list_configs())
    for block in blocks:
        name, text = block.split(None, 1)
        text = " ".join(text.split())
        assert text == " ".join(scenario_description(name).split())
        comments = [ln.lstrip("# ").rstrip() for ln in
                    Path(config_path(name)).read_text(encoding="utf-8").splitlines()
                    if ln.startswith("#")]
        assert comments[0] in text    # it starts where the file does...
        assert text.endswith(".")     # ... and ends at the end of a sentence


RECORDER = r'''
import sys
import numpy as np
import rclpy
import msg_tools
from delay_vicsek_ros.batch import POSES_TOPIC
from delay_vicsek_ros.nodes.recorder import RecorderNode

rclpy.init(args=["rec", "--ros-args", "-p", f"output:={sys.argv[1]}"])
rec = RecorderNode()
print(rec.get_parameter("compression").value)
rng = np.random.default_rng(0)
rec.writer.add_topic(POSES_TOPIC, "geometry_msgs/msg/PoseArray")
for k in range(3):
    pos, ang = rng.uniform(0, 30, (1000, 2)), rng.uniform(-np.pi, np.pi, 1000)
    rec.writer.write(POSES_TOPIC, k, msg_tools.encode_pose_array(
        pos, np.stack([np.cos(ang), np.sin(ang)], 1), k, "world"))
path = rec.output
rec.close()
rec.destroy_node()
rclpy.try_shutdown()
print(path)
'''


def test_the_recorder_compresses_with_lz4_by_default(tmp_path):
    """The live recorder's default chunk compression is lz4 (benchmarks/bench_bag_compression.py:
    0.63 of the size for ~0.07 ms of CPU per N = 1000 frame, inside the live budget; zstd's
    ~0.35 ms is not); its bags read back with msg_tools and mcap."""
    from mcap.reader import make_reader

    from conftest import new_domain_id, ros_env_for

    proc = subprocess.run([sys.executable, "-c", RECORDER, str(tmp_path / "bag")], cwd=ROOT,
                          env=ros_env_for(new_domain_id()), capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr[-3000:]
    codec, path = proc.stdout.split()[-2:]
    assert codec == "lz4"
    (mcap,) = Path(path).glob("*.mcap")
    with open(mcap, "rb") as fh:
        chunks = make_reader(fh).get_summary().chunk_indexes
    assert chunks and {c.compression for c in chunks} == {"lz4"}
    assert sum(c.compressed_size for c in chunks) < 0.8 * sum(c.uncompressed_size for c in chunks)
    with msg_tools.BagReader(path) as r:
        assert r.topics()[POSES_TOPIC][1] == 3
        assert len(list(r.messages(POSES_TOPIC))) == 3


def test_the_quick_size_variable_is_checked(monkeypatch, capsys):
    """DELAY_VICSEK_QUICK_SIZE (documented in docs/reproduction.md; the docs test sets it to
    smoke) takes quick or smoke; anything else is one line before any run."""
    from delay_vicsek_ros.experiments.commands import quick_size

    monkeypatch.delenv("DELAY_VICSEK_QUICK_SIZE", raising=False)
    assert quick_size() == "quick"
    monkeypatch.setenv("DELAY_VICSEK_QUICK_SIZE", "smoke")
    assert quick_size() == "smoke"
    monkeypatch.setenv("DELAY_VICSEK_QUICK_SIZE", "huge")
    for argv in (["reproduce", "AnalyticalModel"], ["explore", "recovery_law", "--quick"]):
        assert main(argv) == 2
        assert capsys.readouterr().err == ("delay-vicsek: error: DELAY_VICSEK_QUICK_SIZE = 'huge' "
                                           "is not valid: expected quick or smoke (or unset)\n")
