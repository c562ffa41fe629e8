"""Topological neighbours and the inertial spin model end to end:
`delay-vicsek run` (YAML keys and --set) writes a bag whose provenance names the parts, and the
ROS nodes (separate processes, real DDS on loopback) step the variant exactly as the batch run.
"""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np

import msg_tools
from delay_vicsek_ros import Simulation
from delay_vicsek_ros.batch import PROVENANCE_KEY, recorded_params
from delay_vicsek_ros.nodes import interface as I
from delay_vicsek_ros.params import load_config

from test_parts_nodes import nodes_and_batch_bags

VARIANT = dict(n_particles=50, flock_diameter=5.0, speed=0.4, delay=2, neighbours="topological",
               n_nearest=6, dynamics="inertial_spin", inertia=0.5, coupling=1.0, friction=0.5,
               temperature=0.02, spin_time_step=0.2, leader_rule="hold", turn_angle=0.8,
               leader_start=5, steps=100, seed=3)


def test_cli_run_names_topological_and_inertial_spin_in_the_bag(tmp_path):
    cfg = tmp_path / "ism.yaml"
    cfg.write_text("/**:\n  ros__parameters:\n    n_particles: 30\n    steps: 25\n"
                   "    dynamics: inertial_spin\n    inertia: 0.5\n    temperature: 0.1\n"
                   "    leader_rule: kick\n    turn_angle: 1.0\n")
    bag = tmp_path / "bag"
    proc = subprocess.run([sys.executable, "-m", "delay_vicsek_ros.cli", "run", str(cfg),
                           "--out", str(bag), "--no-plot", "--quiet", "--set",
                           "neighbours=topological", "--set", "n_nearest=5", "--set", "delay=3"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    prov = json.loads(msg_tools.BagReader(bag).custom_data[PROVENANCE_KEY])
    v = prov["variant"]
    assert v["neighbours"] == "topological" and v["dynamics"] == "inertial_spin"
    assert not v["paper_path"]
    p = load_config(str(cfg), {"neighbours": "topological", "n_nearest": 5, "delay": 3})
    assert prov["params"] == recorded_params(p) and prov["params"]["inertia"] == 0.5
    frames = msg_tools.read_pose_frames(bag)
    ref = Simulation(p).run(25)
    assert np.array_equal(frames.positions, ref.positions)
    bad = subprocess.run([sys.executable, "-m", "delay_vicsek_ros.cli", "run", str(cfg),
                          "--out", str(tmp_path / "b2"), "--no-plot", "--set", "noise=0.2"],
                         capture_output=True, text=True, timeout=300)
    assert bad.returncode == 2 and "Traceback" not in bad.stderr
    assert "'noise' = 0.2 with dynamics = 'inertial_spin'" in bad.stderr
    assert not (tmp_path / "b2").exists()


def test_topological_inertial_spin_through_the_nodes_equals_the_batch_run(tmp_path):
    (live, ref), (prov, want), bag = nodes_and_batch_bags(tmp_path, VARIANT)
    assert len(live) == len(ref) == VARIANT["steps"] + 1
    assert all(a.data == b.data for a, b in zip(live, ref))
    assert prov["variant"] == want["variant"]
    assert prov["variant"]["neighbours"] == "topological"
    assert prov["variant"]["dynamics"] == "inertial_spin"
    status = [json.loads(msg_tools.decode_string(m.data))
              for m in msg_tools.BagReader(bag).messages("/" + I.STATUS)]
    assert [e["applied_step"] for e in status if e["event"] == "command_applied"] == [5]
