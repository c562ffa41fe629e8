"""An analysis never misrepresents its run: live parameter changes split the run into segments
of constant parameters, two records of the provenance that disagree are refused, a bag too short
for the rule's statistics gets what can be analysed, and a full disk is one line.

No ROS graph: the "live" bag here is written the way the recorder writes one (frames, the
provenance topic and custom_data, the simulator's ``noise_changed`` event on flock/status) from
an engine run whose noise changes at the event's step; tests/test_nodes_live.py makes one with
real nodes.
"""
from __future__ import annotations

import errno
import json
import math

import numpy as np
import pytest

import msg_tools
from delay_vicsek_ros import Simulation, make_params
from delay_vicsek_ros.analysis import curvature_stats
from delay_vicsek_ros.batch import (POSES_TOPIC, PROVENANCE_KEY, PROVENANCE_TOPIC, provenance,
                                    record_run)
from delay_vicsek_ros.cli import main
from delay_vicsek_ros.experiments.offline import analyze

BIAS = dict(n_particles=60, boundary="periodic", density=4.0, speed=0.5, noise=0.1, delay=2,
            init="uniform", leader_rule="bias", n_leaders=3, turn_angle=0.1, leader_start=0,
            steps=300, seed=3)
CHANGE_AT, NEW_NOISE = 120, 0.4


def _engine_frames(params, change_at=None, noise=None):
    """(step, positions, headings) copies; η set to ``noise`` for the updates into
    ``change_at`` and later (what the simulator does from the event's from_step)."""
    sim = Simulation(params)
    frames = [(0, sim.state.positions.copy(), sim.state.headings.copy())]
    for t in range(1, params.steps + 1):
        if t == change_at:
            sim.set_noise(noise)
        sim.step()
        frames.append((t, sim.state.positions.copy(), sim.state.headings.copy()))
    return frames


def _write_live_bag(path, params, frames, events):
    sim = Simulation(params)          # (its scenario commands: what the frames were run with)
    prov = dict(provenance(params, sim.leaders, list(sim.pending), source="live"),
                run_id="run-1")
    text = json.dumps(prov, sort_keys=True)
    with msg_tools.BagWriter(path) as w:
        w.add_topic(POSES_TOPIC, "geometry_msgs/msg/PoseArray")
        w.add_topic(PROVENANCE_TOPIC, "std_msgs/msg/String", qos="transient_local")
        w.add_topic("/flock/status", "std_msgs/msg/String")
        w.write(PROVENANCE_TOPIC, 0, msg_tools.encode_string(text))
        pending = sorted(events, key=lambda e: e[0])
        for step, pos, head in frames:
            while pending and pending[0][0] <= step:
                body = dict(pending.pop(0)[1], run_id="run-1")
                w.write("/flock/status", params.stamp_ns(step),
                        msg_tools.encode_string(json.dumps(body)))
            w.write(POSES_TOPIC, params.stamp_ns(step),
                    msg_tools.encode_pose_array(pos, head, params.stamp_ns(step),
                                                params.frame_id))
        w.set_custom_data(PROVENANCE_KEY, text)
    return path


def _kappa(frames, lo, hi):
    """κ(t) = Φ̄(t−1) × Φ̄(t) for lo < t < hi (the frames of one segment only)."""
    mean = np.array([h.mean(axis=0) for s, _, h in frames if lo <= s < hi])
    return mean[:-1, 0] * mean[1:, 1] - mean[:-1, 1] * mean[1:, 0]


def test_a_live_noise_change_splits_the_run_into_segments_labelled_by_their_values(tmp_path):
    p = make_params(BIAS)
    frames = _engine_frames(p, CHANGE_AT, NEW_NOISE)
    event = {"node": "simulator", "event": "noise_changed", "noise": NEW_NOISE,
             "from_step": CHANGE_AT}
    bag = _write_live_bag(tmp_path / "live", p, frames, [(CHANGE_AT - 1, event)])
    lines: list[str] = []
    rep = analyze([str(bag)], str(tmp_path / "a"), plots=False, log=lines.append)
    names = [g["name"] for g in rep["groups"]]
    assert names == [f"bias_N60_tau2_v0.5_eta0.1_phi0.1_steps0-{CHANGE_AT - 1}",
                     f"bias_N60_tau2_v0.5_eta0.4_phi0.1_steps{CHANGE_AT}-300"], names
    assert "noise 0.1 -> 0.4 from step 120" in lines[0] and "2 segments" in lines[0], lines
    assert any("eta0.4" in line and "Var κ" in line for line in lines)
    for g, (lo, hi), eta in zip(rep["groups"], ((0, CHANGE_AT), (CHANGE_AT, 10 ** 9)),
                                (0.1, NEW_NOISE)):
        assert g["params"]["noise"] == eta and g["segment"]["first_step"] == lo
        ref = curvature_stats(_kappa(frames, lo, hi))             # this segment's frames only
        assert g["kappa"]["n_samples"] == ref.n
        assert math.isclose(g["kappa"]["var"], ref.var, rel_tol=1e-9)
        assert math.isclose(g["kappa"]["mean"], ref.mean, rel_tol=1e-6, abs_tol=1e-12)
    # the physics: the fluctuations of κ grow with η² (≈ 16x here), never pooled into one
    ratio = rep["groups"][1]["kappa"]["var"] / rep["groups"][0]["kappa"]["var"]
    assert 8 < ratio < 32, ratio
    assert (tmp_path / "a" / names[1] / "phi.csv").read_text().splitlines()[1].startswith("120,")


def test_a_change_event_the_schema_refuses_is_one_line(tmp_path, capsys):
    p = make_params(BIAS | {"steps": 20})
    frames = _engine_frames(p)
    event = {"node": "simulator", "event": "noise_changed", "noise": 9.0, "from_step": 5}
    bag = _write_live_bag(tmp_path / "bad", p, frames, [(4, event)])
    rc = main(["analyze", str(bag), "--out", str(tmp_path / "a"), "--no-plots"])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1, err
    assert "noise_changed event for step 5: parameter 'noise' = 9.0 is out of range" in err


def test_a_segment_the_rule_cannot_analyse_gets_phi_and_says_why(tmp_path):
    """A hold run whose η changes after the turn at t_s: the first segment holds the turn and is
    analysed; the second starts after it, gets Φ(t) and the decay time, and says why not more."""
    p = make_params(n_particles=60, flock_diameter=5.0, speed=0.5, delay=1, leader_rule="hold",
                    leader_position="center", turn_angle=0.1, steps=60, seed=2)
    frames = _engine_frames(p, 30, 0.3)
    event = {"node": "simulator", "event": "noise_changed", "noise": 0.3, "from_step": 30}
    bag = _write_live_bag(tmp_path / "hold", p, frames, [(29, event)])
    lines: list[str] = []
    rep = analyze([str(bag)], None, log=lines.append)
    first, second = rep["groups"]
    assert "signal" in first and "not_analysed" not in first
    assert "signal" not in second and second["params"]["noise"] == 0.3
    assert second["not_analysed"].startswith("hold analysis not possible in this segment: "
                                             "hold run: no frame at the leader's start step")
    assert lines[-1].endswith(": Φ and the decay time only") and "eta0.3" in lines[-1]


# ------------------------------------------------------------------ two records of one fact
@pytest.fixture(scope="module")
def short_bias_bag(tmp_path_factory):
    """A bias bag that ends before t_I (``run demo --steps ...`` stopped early)."""
    out = tmp_path_factory.mktemp("bags") / "short"
    record_run(make_params(BIAS | {"leader_start": 100, "steps": 40}), out)
    return out


def _copy(src, dst):
    dst.mkdir()
    for f in src.iterdir():
        (dst / f.name.replace(src.name, dst.name)).write_bytes(f.read_bytes())
    meta = dst / "metadata.yaml"
    meta.write_text(meta.read_text().replace(src.name + "_0.mcap", dst.name + "_0.mcap"))
    return dst


@pytest.mark.parametrize("old, new", [('\\"delay\\": 2', '\\"delay\\": 3'),     # one bit
                                      ('\\"delay\\": 2', '\\"delay\\": 50')])   # a hand edit
def test_metadata_yaml_that_contradicts_the_mcap_provenance_is_refused(tmp_path, capsys,
                                                                       short_bias_bag, old, new):
    bag = _copy(short_bias_bag, tmp_path / "edited")
    meta = bag / "metadata.yaml"
    text = meta.read_text()
    assert text.count(old) == 1
    meta.write_text(text.replace(old, new))
    rc = main(["analyze", str(bag), "--out", str(tmp_path / "a"), "--no-plots"])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1, err
    assert (f"says params.delay = {new.split(': ')[1]}, the CRC-checked /flock/provenance "
            "message in the MCAP file says 2") in err, err
    assert not (tmp_path / "a").exists()


# ------------------------------------------------------------------ what can be analysed
def test_a_bias_bag_shorter_than_t_i_gives_phi_and_one_line_on_kappa(tmp_path, capsys,
                                                                      short_bias_bag):
    rc = main(["analyze", str(short_bias_bag), "--out", str(tmp_path / "a"), "--no-plots"])
    cap = capsys.readouterr()
    assert rc == 0 and cap.err == "", cap.err
    assert ("κ statistics: fewer than 2 frames after t_I = 100 (the run ends at step 40): Φ "
            "and the decay time only") in cap.out
    summary = json.loads((tmp_path / "a" / "summary.json").read_text())
    (g,) = summary["groups"]
    assert "kappa" not in g and summary["response"] == {}
    phi = (tmp_path / "a" / g["name"] / "phi.csv").read_text().splitlines()
    # (a bias run keeps every 10th Φ)
    assert [row.split(",")[0] for row in phi[1:]] == ["0", "10", "20", "30", "40"]


def test_analyze_onto_a_full_disk_is_one_line(tmp_path, capsys, short_bias_bag, monkeypatch):
    from delay_vicsek_ros.experiments import offline

    def full(path, header, rows):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(offline, "write_csv", full)
    rc = main(["analyze", str(short_bias_bag), "--out", str(tmp_path / "a"), "--no-plots"])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1, err
    assert f"cannot write the analysis into --out '{tmp_path / 'a'}': No space left on device; " \
           "the bags are unchanged" in err
