"""``delay-vicsek explore``: the studies' reductions on synthetic inputs with known
answers, the frozen history of study 6, the skip of studies whose model variants are missing, and
``explore all --smoke`` end to end."""
import json
import math

import numpy as np
import pytest

from delay_vicsek_ros.cli import main
from delay_vicsek_ros.experiments import explore as ex
from delay_vicsek_ros.experiments.ensemble import spike_amplitudes
from delay_vicsek_ros.experiments.studies import (NAMES, StudyDef, get, missing_keys,
                                                  recovery_law, spikes)
from delay_vicsek_ros.experiments.studies import reductions as rd
from delay_vicsek_ros.experiments.studies.history import (FrozenHistorySimulation,
                                                          FrozenHistoryTask, history_task)
from delay_vicsek_ros.analysis import AnalysisError
from delay_vicsek_ros.engine import Simulation
from delay_vicsek_ros.params import SCHEMA, load_config, make_params


# ----------------------------------------------------------------------------- synthetic Φ(t)
def recovery_curve(t, plateau=0.99, dip=0.02, scale=20.0, shift=0.0):
    """Φ = Φ∞ − D e^{−(t−shift)/T} for t ≥ shift, Φ∞ − D before: t_R(f) = shift + T ln 1/(1−f)."""
    x = np.maximum(np.asarray(t, float) - shift, 0.0)
    return plateau - dip * np.exp(-x / scale)


def spiky_curve(t, period, amplitude, count=4, base_rise=1e-4, smear=1):
    """A slowly rising Φ with drops of ``amplitude`` (spread over ``smear`` steps) at k·period,
    each spike half the previous one."""
    phi = 0.98 + base_rise * np.asarray(t, float)
    for k in range(1, count + 1):
        a = amplitude / 2 ** (k - 1)
        for j in range(smear):
            phi[t >= k * period + j] -= a / smear
    return phi


def test_spike_amplitude_is_the_first_drop():
    t = np.arange(200.0)
    phi = spiky_curve(t, 6, 3e-3)
    amp = rd.spike_amplitude(t, phi, window=12)
    assert amp == pytest.approx(3e-3 - 1e-4, abs=1e-12)
    # the same as the first spike height of the Fig. 3 table for one delay τ = 5
    assert amp == pytest.approx(spike_amplitudes(t, phi, 5)[0], abs=1e-15)
    # a drop shared among 3 steps (spread delays) is a third as high
    assert rd.spike_amplitude(t, spiky_curve(t, 6, 3e-3, smear=3), 14) == pytest.approx(
        1e-3 - 1e-4, abs=1e-12)
    assert rd.spike_amplitude(t, 0.98 + 1e-4 * t, 12) == 0.0       # never drops
    with pytest.raises(AnalysisError, match="spacing 1"):
        rd.spike_amplitude(t[::2], phi[::2], 12)
    with pytest.raises(AnalysisError, match="window"):
        rd.spike_amplitude(t, phi, 0)


def test_period_signal_finds_the_spike_period_and_not_in_a_smooth_curve():
    t = np.arange(300.0)
    ps = rd.period_signal(t, spiky_curve(t, 6, 3e-3, count=40), 6)
    assert ps.shows and ps.dominant == 6.0 and ps.strength > ps.band
    rng = np.random.default_rng(0)
    smooth = recovery_curve(t) + 1e-6 * rng.standard_normal(t.size)
    assert not rd.period_signal(t, smooth, 6).shows
    with pytest.raises(AnalysisError, match="period"):
        rd.period_signal(t, smooth, 0)


@pytest.mark.parametrize("f", rd.FRACTIONS)
def test_recovery_times_of_a_known_curve(f):
    t = np.arange(0.0, 600.0)
    runs = np.stack([recovery_curve(t, scale=20.0) for _ in range(5)])
    v, e = rd.recovery_times(t, runs, [f], n_boot=10)
    assert v[0] == pytest.approx(20.0 * math.log(1 / (1 - f)), abs=0.05)
    assert e[0] == pytest.approx(0.0, abs=1e-12)          # identical runs: no spread


def test_slope_of_points_on_a_line_and_the_law():
    x = np.array([0, 1, 2, 5, 10, 20.0])
    s = rd.delay_slope(x, 3.0 + 0.7 * x, np.full(x.size, 0.1))
    assert s.slope == pytest.approx(0.7, abs=1e-12) and s.intercept == pytest.approx(3.0)
    assert s.error == pytest.approx(0.0, abs=1e-9)
    rng = np.random.default_rng(1)
    y = 2.0 + 1.0 * x + 0.3 * rng.standard_normal(x.size)
    s = rd.delay_slope(x, y, np.full(x.size, 0.3))
    assert abs(s.slope - 1.0) < 3 * s.error and s.error > 0
    assert rd.law_holds(1.05, 0.01) and rd.law_holds(1.3, 0.2) and not rd.law_holds(1.3, 0.05)
    assert not rd.law_holds(math.nan, 0.1)


def _runs_shifted(t, delays, law: bool, n=6, seed=0):
    """Φ runs per τ: the τ = 0 curve shifted by τ (law: t_R(τ) = t_R(0) + τ) or not shifted."""
    rng = np.random.default_rng(seed)
    return {tau: np.stack([recovery_curve(t, scale=15.0, shift=tau if law else 0.0)
                           + 1e-7 * rng.standard_normal(t.size) for _ in range(n)])
            for tau in delays}


def test_recovery_ensemble_slope_one_for_shifted_curves_zero_for_fixed_ones():
    t = np.arange(0.0, 500.0)
    delays = [0, 2, 5, 8, 12]
    good = rd.recovery_ensemble(t, _runs_shifted(t, delays, True), delays, n_boot=10)
    np.testing.assert_allclose(good["slope"], 1.0, atol=0.02)
    assert good["holds"].all()
    np.testing.assert_allclose(good["t_R"][0], 15.0 * np.log(1 / (1 - np.array(rd.FRACTIONS))),
                               atol=0.05)
    bad = rd.recovery_ensemble(t, _runs_shifted(t, delays, False), delays, n_boot=10)
    np.testing.assert_allclose(bad["slope"], 0.0, atol=0.02)
    assert not bad["holds"].any()


# ------------------------------------------------------------- whole studies on synthetic runs
def _summary(t, phi):
    return {"phi_steps": t.astype(np.int64), "polarization": phi, "start": np.asarray(0)}


@pytest.mark.parametrize("law,verdict", [(True, "supported"), (False, "not supported")])
def test_recovery_law_study_on_synthetic_runs(law, verdict):
    cfg = dict(recovery_law.SIZES["smoke"]) | {"delays": (0, 2, 5, 8, 12), "runs": 6}
    t = np.arange(0.0, 400.0)
    per = _runs_shifted(t, cfg["delays"], law)
    runs = {(h, tau, s): _summary(t, per[tau][s]) for h in ("straight", "frozen")
            for tau in cfg["delays"] for s in range(cfg["runs"])}
    res = recovery_law.compute(cfg, runs)
    rows = recovery_law.claims(cfg, res)
    assert [c.verdict for c in rows[:4]] == [verdict] * 4
    assert res["identical"] and rows[6].verdict == "supported"      # same runs: same slope
    assert all(c.criterion for c in rows if c.verdict != "info")


def test_spike_study_reduction_on_synthetic_runs():
    """Spread delays that smear the first drop over w + 1 steps: amplitude falls as 1/(w + 1)."""
    cfg = dict(spikes.SIZES["smoke"]) | {"means": (5,), "spreads": (0.0, 1.0), "runs": 6}
    t = np.arange(0.0, 200.0)
    rng = np.random.default_rng(2)
    runs = {}
    for name in spikes.distributions(cfg, 5):
        smear = 1 if name == "uniform w=0" else 6
        for s in range(cfg["runs"]):
            phi = spiky_curve(t, 6, 3e-3, count=20, smear=smear) + 1e-6 * rng.standard_normal(
                t.size)
            runs[(5, name, s)] = _summary(t, phi)
    res = spikes.compute(cfg, runs)
    st = res["stats"]
    assert st[(5, "uniform w=0")]["amplitude"] == pytest.approx(3e-3 - 1e-4, abs=2e-6)
    assert st[(5, "uniform w=5")]["amplitude"] == pytest.approx(5e-4 - 1e-4, abs=2e-6)
    rows = spikes.claims(cfg, res)
    assert rows[0].verdict == "supported"                          # 4e-4 < 2.9e-3 / 3
    assert st[(5, "uniform w=0")]["period_shows"]


def test_verdict_helpers_of_the_variant_studies():
    from delay_vicsek_ros.experiments.studies import (distributed_response, hierarchy, inertia,
                                                      topological)
    assert spikes._amp_verdict(3.0, 0.1, 0.5, 0.1) == "supported"
    assert spikes._amp_verdict(3.0, 0.1, 2.0, 0.1) == "not supported"
    assert spikes._amp_verdict(3.0, 0.1, 1.0, 0.2) == "inconclusive"
    assert inertia.nearest(12.0, {0.5: 5.0, 1.0: 11.0, 2.0: 20.0}) == 1.0
    assert math.isnan(inertia.nearest(math.nan, {1.0: 3.0}))
    assert inertia.kept({"escaped": 0.25, "escaped_err": 0.05}) == (0.75, 0.05)
    sig = (0.0, 0.001, 0.002)
    stats = {s: {"mean": 0.4 * s, "mean_err": 1e-5} for s in sig}
    a, e = distributed_response.alpha_of(stats, sig, 0.0025)
    assert a == pytest.approx(0.4, rel=1e-12) and e > 0
    assert hierarchy._compare((1.0, 0.1), (0.5, 0.1)) == "up"
    assert hierarchy._compare((0.5, 0.1), (0.6, 0.1)) == "same"
    same, resolved = topological._same_beta({"exponent": 0.5, "exponent_err": 0.01},
                                            {"exponent": 0.9, "exponent_err": 0.01})
    assert not same and resolved
    assert recovery_law._verdict([1.0, 0.95], [0.05, 0.05]) == "supported"
    assert recovery_law._verdict([1.0, 0.3], [0.05, 0.05]) == "not supported"
    assert recovery_law._verdict([1.0, 0.3], [0.05, 0.5]) == "inconclusive"


# ----------------------------------------------------------------------------- frozen history
def test_frozen_history_fills_the_ring_with_the_t0_state():
    p = load_config("sudden_turn", {"delay": 4, "steps": 10})
    sim = FrozenHistorySimulation(p)
    st = sim.state
    for k in range(st.depth):
        np.testing.assert_array_equal(st.positions_history[k], st.positions)
        np.testing.assert_array_equal(st.headings_history[k], st.headings)
    assert history_task(p, "frozen").key != history_task(p, "straight").key
    assert isinstance(history_task(p, "frozen"), FrozenHistoryTask)
    with pytest.raises(ValueError, match="history 'moving'"):
        history_task(p, "moving")


def test_frozen_equals_straight_for_an_aligned_flock_but_not_for_random_headings():
    """n_ij(t − τ) compares delayed positions with each other: a common translation of the
    history (straight motion of an aligned flock) changes nothing, different headings do."""
    p = load_config("sudden_turn", {"delay": 5, "steps": 60})
    a, b = Simulation(p).run(60), FrozenHistorySimulation(p).run(60)
    np.testing.assert_array_equal(a.headings, b.headings)
    q = make_params(n_particles=40, flock_diameter=3.0, delay=5, initial_headings="random",
                    steps=40, seed=3)
    a, b = Simulation(q).run(40), FrozenHistorySimulation(q).run(40)
    assert not np.array_equal(a.headings, b.headings)
    np.testing.assert_array_equal(a.headings[0], b.headings[0])


# ----------------------------------------------------------------------------- skip + CLI
def test_studies_needing_unknown_keys_are_skipped_with_the_keys_named():
    for name in NAMES:
        st = get(name)
        miss = missing_keys(st)
        assert miss == [k for k in st.requires if k not in SCHEMA]
        out = ex.explore_study(name, "smoke") if miss else None
        if miss:
            assert out["status"] == "skipped" and repr(miss[0]) in out["reason"]
    assert missing_keys(get("recovery_law")) == []
    fake = StudyDef("x", 0, "q", "s", "e", {}, None, None, None, None, ("delay", "noise"))
    assert missing_keys(fake) == []
    fake = StudyDef("x", 0, "q", "s", "e", {}, None, None, None, None, ("delay", "nope_key"))
    assert missing_keys(fake) == ["nope_key"]


def test_explore_all_smoke(tmp_path, capsys):
    out = tmp_path / "figures" / "outlook"     # the repository layout: OUTLOOK.md two up
    rc = main(["explore", "all", "--smoke", "--out", str(out), "--no-cache", "--jobs", "1",
               "--quiet"])
    assert rc == 0
    text = capsys.readouterr().out
    runnable = [n for n in NAMES if not missing_keys(get(n))]
    assert "recovery_law" in runnable
    for name in NAMES:
        if name in runnable:
            doc = json.loads((out / f"{name}.json").read_text())
            assert doc["size"] == "smoke" and doc["claims"]
            assert doc["executor"] == {"executor": "local", "jobs": 1}   # as reproduce's JSON
            assert all(c["criterion"] for c in doc["claims"] if c["verdict"] != "info")
            assert all(c["verdict"] in ("supported", "not supported", "inconclusive", "info")
                       for c in doc["claims"])
            assert (out / f"{name}.png").stat().st_size > 1000
        else:
            assert f"{name:22s} skipped" in text and not (out / f"{name}.json").exists()
    report = (tmp_path / "OUTLOOK.md").read_text()
    assert "criterion" in report and "recovery_law" in report
    for name in NAMES:
        if name not in runnable:
            assert f"`{name}`" in report and repr(missing_keys(get(name))[0]) in report


@pytest.mark.parametrize("argv,match", [
    (["explore", "nope"], "unknown study 'nope'"),
    (["explore", "all", "--jobs", "0"], "--jobs = 0 is out of range"),
    (["explore", "all", "--jobs", "x"], "--jobs = 'x' is not an integer"),
])
def test_bad_input_one_line_exit_2(argv, match, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert match in err and len(err.splitlines()) == 1


def test_bad_size_and_jobs_in_the_api():
    with pytest.raises(ex.ExploreError, match="size 'huge'"):
        ex.explore_study("recovery_law", "huge")
    with pytest.raises(ex.ExploreError, match="jobs = 0"):
        ex.explore("all", "smoke", jobs=0, out=None)


# the variant studies' pipelines (tasks -> compute -> claims -> plot) on the paper's model with
# the variant keys dropped: the plumbing, apart from the variants' physics
PLUMBING = {
    "spikes": {"runs": 3, "steps": 120},
    "distributed_response": {"n": 100, "t_i": 200, "steps": 600},
    "inertia": {"runs": 2, "kick_runs": 3, "steps": 300, "kick_steps": 150},
    "topological": {"runs": 2, "speeds": (0.5,)},
    "hierarchy": {"n": 100, "t_i": 200, "steps": 600, "kick_runs": 3, "kick_steps": 150},
}


@pytest.mark.parametrize("name", sorted(PLUMBING))
def test_variant_study_pipeline_on_the_paper_model(name, tmp_path):
    from delay_vicsek_ros.experiments.reproduce import run_definition
    from delay_vicsek_ros.experiments.studies.variants import paper_model_only

    st = get(name)
    with paper_model_only():
        done = run_definition(st, "smoke", overrides=PLUMBING[name])
    rows = done["claims"]
    assert rows and all(c.verdict in ("supported", "not supported", "inconclusive", "info")
                        for c in rows)
    assert all(c.criterion for c in rows if c.verdict != "info")
    assert st.plot(done["config"], done["result"], str(tmp_path / "p.png"))
    assert (tmp_path / "p.png").stat().st_size > 1000


def test_paper_model_only_drops_unknown_keys_and_keeps_variants_apart():
    from delay_vicsek_ros import params
    from delay_vicsek_ros.experiments.studies.variants import paper_model_only

    unknown = {"no_such_variant": "x", "no_such_level": 3}
    with paper_model_only():
        a = params.load_config("sudden_turn", {"delay": 2} | unknown)
        b = params.load_config("sudden_turn", {"delay": 2})
    assert a.delay == b.delay == 2 and a.frame_id != b.frame_id
    assert (a.n_particles, a.steps) == (b.n_particles, b.steps)
    with pytest.raises(ValueError, match="no_such_level"):
        params.load_config("sudden_turn", unknown)    # outside the block: an error again


def test_default_report_is_never_two_levels_above_an_arbitrary_directory(tmp_path):
    assert ex.default_report(str(tmp_path / "figures" / "outlook")) == str(tmp_path / "OUTLOOK.md")
    assert ex.default_report(str(tmp_path / "x" / "y")) == str(tmp_path / "x" / "y" / "OUTLOOK.md")
