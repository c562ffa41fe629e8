"""Offline analysis from bags (``delay-vicsek analyze``): the bag path and the batch (engine) path
give the same numbers for the same seed; bad input ends in one line and exit status 2.

No ROS graph: bags are written by ``batch.record_run`` (msg_tools) and read back by msg_tools.
Headings go through the yaw quaternion of the pose, so bag and engine agree to rounding
(~1e-15), not bit for bit; the tolerances below say so.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from delay_vicsek_ros import Simulation, make_params
from delay_vicsek_ros.batch import record_run
from delay_vicsek_ros.experiments.ensemble import (curvature_analysis, relaxation_analysis,
                                                   signal_ensemble)
from delay_vicsek_ros.experiments.offline import analyze
from delay_vicsek_ros.experiments.summaries import (RunSummarizer, bag_frames, read_bag_run,
                                                    summarize)

KICK = dict(n_particles=30, flock_diameter=6.0, speed=0.5, delay=3, leader_rule="kick",
            turn_angle=1.0, steps=150)
BIAS = dict(n_particles=120, boundary="periodic", density=4.0, speed=0.5, noise=0.1, delay=2,
            init="uniform", leader_rule="bias", n_leaders=6, turn_angle=0.1, leader_start=200,
            steps=600)
HOLD = dict(n_particles=150, flock_diameter=8.0, speed=0.5, delay=1, leader_rule="hold",
            leader_position="center", turn_angle=0.1, steps=80)


def _engine_summary(params):
    sim = Simulation(params)
    return summarize(params, sim.leaders, sim.iterate(params.steps, params.record_every))


def _bag_summary(path):
    run = read_bag_run(path)
    return run, summarize(run.params, run.leaders, bag_frames(run))


def _bags(tmp_path, base, seeds):
    paths = []
    for s in seeds:
        p = make_params(base | {"seed": s})
        out = tmp_path / f"{base['leader_rule']}_{s}"
        record_run(p, out)
        paths.append(str(out))
    return paths


@pytest.mark.parametrize("base", [KICK, BIAS, HOLD], ids=["kick", "bias", "hold"])
def test_bag_and_engine_give_the_same_summary(tmp_path, base):
    params = make_params(base | {"seed": 7})
    (path,) = _bags(tmp_path, base, [7])
    run, from_bag = _bag_summary(path)
    from_engine = _engine_summary(params)
    assert run.params == params                          # parameters from the provenance
    assert np.array_equal(run.leaders, Simulation(params).leaders)
    assert run.counts["/flock/poses"] == params.steps + 1    # counts checked vs metadata.yaml
    assert sorted(from_bag) == sorted(from_engine)
    for key, a in from_engine.items():
        b = from_bag[key]
        assert a.shape == b.shape, key
        if a.dtype.kind in "biu":
            # integer outputs (steps, signal times, masks) must be identical
            assert np.array_equal(a, b), key
        else:
            # float outputs: quaternion round trip of the headings, 1e-15 per value
            np.testing.assert_allclose(b, a, rtol=1e-9, atol=1e-12, err_msg=key)


def test_bag_and_engine_ensembles_give_the_same_numbers(tmp_path):
    """Ensemble statistics (t_R, κ moments, dispersion fits) from bags equal the engine's."""
    seeds = [1, 2, 3]
    checks = []
    for base, fn in ((KICK, lambda s: relaxation_analysis(s, 3, n_boot=20)),
                     (BIAS, lambda s: curvature_analysis(s, 0.1 * 6 / 120)),
                     (HOLD, lambda s: signal_ensemble(s, n_boot=0))):
        paths = _bags(tmp_path, base, seeds)
        bag = fn([_bag_summary(p)[1] for p in paths])
        eng = fn([_engine_summary(make_params(base | {"seed": s})) for s in seeds])
        checks.append((bag, eng))
    (kb, ke), (cb, ce), (sb, se) = checks
    for k in ("t_R_literal", "t_R_recovery", "t_R_recovery_settle", "spike_period"):
        assert kb[k] == pytest.approx(ke[k], rel=1e-9, abs=1e-12), k
    for k in ("mean", "var", "mean_err", "var_err", "response"):
        assert cb[k] == pytest.approx(ce[k], rel=1e-9, abs=1e-15), k
    for name in ("total", "upper", "lower"):
        assert sb["dispersion"][name]["slope"] == pytest.approx(
            se["dispersion"][name]["slope"], rel=1e-9), name
    assert cb["mean"] > 0                   # σ > 0: the flock turns with the bias
    assert kb["t_R_literal"] < 1.0          # the literal 99 % level is crossed in step 1


def test_summarizer_streams_and_copies_like_a_fresh_run():
    """A copy taken mid-run and fed the rest equals the uninterrupted reduction."""
    params = make_params(HOLD | {"seed": 3})
    sim = Simulation(params)
    frames = [(s, p.copy(), h.copy()) for s, p, h in sim.iterate(params.steps)]
    whole = RunSummarizer(params, sim.leaders).feed(frames).result()
    part = RunSummarizer(params, sim.leaders).feed(frames[:40])
    dup = part.copy().feed(frames[40:]).result()
    part.feed(frames[40:])
    for k in whole:
        assert np.array_equal(whole[k], dup[k]), k
        assert np.array_equal(whole[k], part.result()[k]), k


def test_analyze_writes_tables_and_groups_by_parameters(tmp_path):
    paths = _bags(tmp_path, KICK, [1, 2]) + _bags(tmp_path, BIAS, [1, 2])
    lines = []
    report = analyze(paths, str(tmp_path / "out"), log=lines.append)
    names = sorted(g["name"] for g in report["groups"])
    assert names == ["bias_N120_tau2_v0.5_eta0.1_phi0.1", "kick_N30_tau3_v0.5_eta0_phi1"]
    out = tmp_path / "out"
    for f in ("summary.json", "response.csv", "relaxation.csv",
              "kick_N30_tau3_v0.5_eta0_phi1/phi.csv",
              "kick_N30_tau3_v0.5_eta0_phi1/relaxation.json",
              "kick_N30_tau3_v0.5_eta0_phi1/polarization.png",
              "bias_N120_tau2_v0.5_eta0.1_phi0.1/kappa.json",
              "bias_N120_tau2_v0.5_eta0.1_phi0.1/kappa_hist.csv",
              "bias_N120_tau2_v0.5_eta0.1_phi0.1/kappa_hist.png"):
        assert (out / f).is_file(), f
    summary = json.loads((out / "summary.json").read_text())
    bias = next(g for g in summary["groups"] if g["rule"] == "bias")
    assert bias["kappa"]["transient"] == 200                 # t_I from the provenance
    assert bias["kappa"]["n_samples"] == 600 - 200 + 1
    phi = np.loadtxt(out / "kick_N30_tau3_v0.5_eta0_phi1/phi.csv", delimiter=",", skiprows=1)
    assert phi.shape == (151, 4) and np.all(phi[:, 3] == 2)
    assert phi[0, 1] < phi[-1, 1] <= 1.0                     # dips at the kick, recovers
    assert any("⟨κ⟩" in line for line in lines)


def test_analyze_rejects_duplicate_seeds(tmp_path):
    (p,) = _bags(tmp_path, KICK, [5])
    from delay_vicsek_ros.experiments.offline import AnalyzeError

    with pytest.raises(AnalyzeError, match="repeats seed 5"):
        analyze([p, p], None, log=lambda *_: None)


def _cli(*args, cwd):
    env = dict(os.environ, PYTHONWARNINGS="ignore")
    code = "import sys; from delay_vicsek_ros.cli import main; sys.exit(main(sys.argv[1:]))"
    return subprocess.run([sys.executable, "-c", code, *args], cwd=cwd,
                          capture_output=True, text=True, env=env, timeout=120)


def test_analyze_cli_and_bad_input(tmp_path):
    (p,) = _bags(tmp_path, KICK, [1])
    ok = _cli("analyze", p, "--out", str(tmp_path / "a"), "--no-plots", cwd=tmp_path)
    assert ok.returncode == 0, ok.stderr
    assert "t_R" in ok.stdout and (tmp_path / "a" / "summary.json").is_file()
    missing = _cli("analyze", str(tmp_path / "nope"), cwd=tmp_path)
    assert missing.returncode == 2
    assert missing.stderr.strip().count("\n") == 0 and "no bag at" in missing.stderr
    assert "Traceback" not in missing.stderr
    # a bag whose metadata.yaml disagrees with its content
    meta = tmp_path / "kick_1" / "metadata.yaml"
    text = meta.read_text()
    meta.write_text(text.replace("message_count: 151", "message_count: 150", 1))
    bad = _cli("analyze", p, cwd=tmp_path)
    assert bad.returncode == 2 and "Traceback" not in bad.stderr
    assert "do not match" in bad.stderr
    assert _cli("analyze", p, "--window", "0", cwd=tmp_path).returncode == 2
