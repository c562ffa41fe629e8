"""``delay-vicsek explore``: the studies' reductions on synthetic inputs with known
answers, the frozen history of study 6, the report of studies not run, and ``explore all
--smoke`` end to end."""
import json
import math
import os
from pathlib import Path

import numpy as np
import pytest

from delay_vicsek_ros.cli import build_parser, main
from delay_vicsek_ros.experiments import explore as ex
from delay_vicsek_ros.experiments.ensemble import spike_amplitudes
from delay_vicsek_ros.experiments.studies import NAMES, get, recovery_law, spikes
from delay_vicsek_ros.experiments.studies import reductions as rd
from delay_vicsek_ros.experiments.studies.history import (FrozenHistorySimulation,
                                                          FrozenHistoryTask, history_task)
from delay_vicsek_ros.analysis import AnalysisError
from delay_vicsek_ros.engine import Simulation
from delay_vicsek_ros.params import load_config, make_params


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
    runs = {(tau, s): _summary(t, per[tau][s]) for tau in cfg["delays"]
            for s in range(cfg["runs"])}
    res = recovery_law.compute(cfg, runs)
    rows = recovery_law.claims(cfg, res)
    assert [c.verdict for c in rows[:4]] == [verdict] * 4
    assert res["readings"]["integrated"]["slope"] == pytest.approx(1.0 if law else 0.0,
                                                                   abs=1e-3)
    assert all(c.criterion for c in rows if c.verdict != "info")


def test_integrated_relaxation_shifts_by_exactly_tau_and_the_slope_interval():
    """T_int of Φ∞ − D e^{−t/T} is 1/(1 − e^{−1/T}) (the left sum); held at the dip for τ
    steps it is τ more; the slope interval is slope ± t_{n−2} SE."""
    t = np.arange(0.0, 600.0)
    base = rd.integrated_relaxation(t, recovery_curve(t, scale=15.0), plateau=0.99)
    assert base == pytest.approx(1.0 / (1.0 - math.exp(-1.0 / 15.0)), rel=1e-9)
    for tau in (1, 4, 11):
        got = rd.integrated_relaxation(t, recovery_curve(t, scale=15.0, shift=tau))
        assert got - base == pytest.approx(tau, abs=1e-6)
    assert math.isnan(rd.integrated_relaxation(t, np.ones_like(t)))
    lo, hi = rd.slope_interval(rd.DelaySlope(1.1, 0.05, 0.0, 6))
    assert (lo, hi) == (pytest.approx(1.1 - 2.7764 * 0.05, abs=1e-4),
                        pytest.approx(1.1 + 2.7764 * 0.05, abs=1e-4))
    assert recovery_law.verdict({"slope": 1.0, "low": 0.95, "high": 1.05}) == "supported"
    assert recovery_law.verdict({"slope": 1.1, "low": lo, "high": hi}) == "inconclusive"
    assert recovery_law.verdict({"slope": 1.5, "low": 1.3, "high": 1.7}) == "not supported"
    assert recovery_law.verdict({"slope": 0.5, "low": 0.4, "high": 0.6}) == "not supported"


def test_echo_strengths_and_spectral_weight_on_known_curves():
    """E_k of drops a/2^(k−1) at k·P is that, smeared over 3 steps or not (kinematics keeps
    it); a sinusoidal dΦ/dt of period P has its power in the band, white noise ≈ the band's
    share of frequencies."""
    t = np.arange(0.0, 200.0)
    for smear in (1, 3):
        e = rd.echo_strengths(t, spiky_curve(t, 6, 3e-3, count=4, base_rise=0.0, smear=smear),
                              6, 3)
        np.testing.assert_allclose(e, [3e-3, 1.5e-3, 7.5e-4], rtol=1e-9)
    sine = np.cumsum(np.sin(2 * np.pi * t / 6))
    assert rd.spectral_weight(t, sine, 6, 199) > 0.9
    noise = np.cumsum(np.random.default_rng(1).standard_normal(t.size))
    assert rd.spectral_weight(t, noise, 6, 199) < 0.15


@pytest.mark.parametrize("damped,verdict", [(False, "inconclusive"), (True, "supported")])
def test_spike_study_on_synthetic_runs(damped, verdict):
    """Spread laws that only smear each drop over 6 steps: the one-step drop falls as 1/6 but
    the echoes keep their strength (inconclusive: kinematics is no suppression); laws that
    also damp the echoes to 30 % → supported."""
    cfg = dict(spikes.SIZES["smoke"]) | {"means": (5,), "spreads": (0.0, 1.0), "runs": 6}
    t = np.arange(0.0, 200.0)
    rng = np.random.default_rng(2)
    runs = {}
    for name in spikes.distributions(cfg, 5):
        one = name == "uniform w=0"
        amp = 3e-3 if one or not damped else 9e-4
        for s in range(cfg["runs"]):
            phi = spiky_curve(t, 6, amp, count=20, smear=1 if one else 6) \
                + 1e-6 * rng.standard_normal(t.size)
            runs[(5, name, s)] = _summary(t, phi)
    res = spikes.compute(cfg, runs)
    st = res["stats"]
    assert st[(5, "uniform w=0")]["amplitude"] == pytest.approx(3e-3 - 1e-4, abs=2e-5)
    rows = spikes.claims(cfg, res)
    assert rows[0].verdict == verdict
    assert st[(5, "uniform w=0")]["period_shows"]
    assert st[(5, "geometric")]["lag0"] == pytest.approx(1 / 6, abs=0.01)
    assert st[(5, "binomial w=4")]["lag0"] == 0.0


def test_verdict_helpers_of_the_variant_studies():
    from delay_vicsek_ros.experiments.studies import (distributed_response, hierarchy, inertia,
                                                      topological)
    assert spikes._lower((3.0, 0.1), (2.0, 0.1), 2.0) == "lower"
    assert spikes._lower((3.0, 0.1), (3.1, 0.1), 2.0) == "same"
    assert spikes._lower((3.0, 0.1), (4.0, 0.1), 2.0) == "higher"
    assert inertia.nearest(12.0, {0.5: 5.0, 1.0: 11.0, 2.0: 20.0}) == 1.0
    assert math.isnan(inertia.nearest(math.nan, {1.0: 3.0}))
    assert inertia.kept({"escaped": 0.25, "escaped_err": 0.05}) == (0.75, 0.05)
    sig = (0.0, 0.001, 0.002)
    stats = {s: {"mean": 0.4 * s, "mean_err": 1e-5} for s in sig}
    a, e = distributed_response.alpha_of(stats, sig, 0.0025)
    assert a == pytest.approx(0.4, rel=1e-12) and e > 0
    assert hierarchy.naive_ratio(1.0, 0.05) == 1.0
    assert hierarchy.naive_ratio(10.0, 0.05) == pytest.approx(10 / 1.45)
    assert hierarchy.ratio((2.0, 0.2), (1.0, 0.1)) == (2.0, pytest.approx(2 * math.sqrt(0.02)))
    assert hierarchy.fitness((0.2, 0.0), (4e-6, 4e-7)) == (pytest.approx(100.0),
                                                          pytest.approx(5.0))
    assert topological._z({"exponent": 0.5, "exponent_err": 0.03},
                          {"exponent": 0.9, "exponent_err": 0.04}) == pytest.approx(-8.0)
    assert topological.mean_neighbours(1001, 20.0) == pytest.approx(10.0)
    assert topological.matched_k({"n": 1000, "flock_diameter": 20.0}) == 10


def test_the_statistical_tests_of_the_verdicts_on_known_answers():
    t = rd.z_test(1.2, 0.1, 1.0)
    assert t.z == pytest.approx(2.0) and t.p == pytest.approx(0.0455, abs=1e-4)
    assert t.excess == pytest.approx(0.2) and t.relative == pytest.approx(0.2)
    assert rd.z_test(1.0, 0.3, 0.0, 0.4).z == pytest.approx(2.0)
    assert math.isnan(rd.z_test(1.0, 0.0, 1.0).z)
    assert rd.two_proportion_z(0.5, 0.5, 10, 30) == 0.0 and rd.two_proportion_z(0, 0, 5, 5) == 0.0
    assert rd.two_proportion_z(0.75, 0.25, 8, 8) == pytest.approx(2.0)   # pooled p = 1/2
    assert rd.critical_z(1) == pytest.approx(1.95996, abs=1e-5)
    assert rd.critical_z(8) == pytest.approx(2.7344, abs=1e-4)
    h = rd.homogeneity([0.0, 1.0], [0.5, 0.5])
    assert (h.mean, h.chi2, h.dof) == (0.5, pytest.approx(2.0), 1)
    assert h.p == pytest.approx(0.1573, abs=1e-4)
    assert rd.homogeneity([1.0, 1.0, 1.0], [0.1, 0.2, 0.3]).p == pytest.approx(1.0)
    with pytest.raises(AnalysisError, match="errors"):
        rd.homogeneity([1.0, 2.0], [0.1, 0.0])


def test_distributed_response_reductions_and_verdicts_on_synthetic_results():
    """α exactly at mean field → supported; one α 8 % above it at 10 SE → not supported (the
    excess is the effect); a line of ⟨κ⟩ → χ² p large; the lag laws are the engine's."""
    from delay_vicsek_ros.experiments.studies import distributed_response as dr

    assert dr.linearity_p(1.0, 5) == pytest.approx(0.406, abs=1e-3)
    cfg = dict(dr.SIZES["quick"])
    w = dr.lag_weights(cfg, dr.uniform_delays(5, 2))
    assert np.flatnonzero(w).tolist() == [3, 4, 5, 6, 7]
    assert np.allclose(w[3:], 0.2, atol=0.005)
    assert dr.lag_weights(cfg, dr.uniform_delays(5, 0)).tolist() == [0] * 5 + [1.0]
    names = ["uniform w=0", "uniform w=3", "geometric"]
    pred = 1 / (1 + 5 * 999 / 1000)
    lin = {n: {"chi2_reduced": 1.0, "points": 4, "p": 0.4} for n in names}
    var = {"uniform w=0": (5e-5, 1e-6), "uniform w=3": (7e-6, 1e-7), "geometric": (6e-6, 1e-7)}
    res = {"names": names, "prediction": pred, "linearity": lin, "var": var,
           "var_theory": {n: v[0] for n, v in var.items()},
           "alpha": {n: (pred, 0.001) for n in names}}
    rows = dr.claims(cfg, res)
    assert [r.verdict for r in rows] == ["supported"] * 4
    res["alpha"]["uniform w=3"] = (1.08 * pred, 0.008 * pred)
    rows = dr.claims(cfg, res)
    assert rows[0].verdict == "not supported" and rows[1].verdict == "not supported"
    assert rows[0].values["excess"]["uniform w=3"] == pytest.approx(0.08)
    res["var"]["geometric"] = (5e-5, 1e-6)
    assert dr.claims(cfg, res)[3].verdict == "not supported"


def test_topological_verdicts_on_synthetic_fits():
    """Equal β everywhere → supported; a 10-SE difference → not supported; a topological β
    that moves with density → not supported, a metric one alone → supported."""
    from delay_vicsek_ros.experiments.studies import topological as tp

    cfg = dict(tp.SIZES["quick"])

    def fit(b, e=0.005):
        return {"exponent": b, "exponent_err": e, "slope": 0.01, "slope_err": 0.001}

    keys = [(v, t) for v in cfg["speeds"] for t in cfg["delays"]]
    res = {"speeds": list(cfg["speeds"]), "delays": list(cfg["delays"]), "k_matched": 10,
           "n_c": 10.0, "n_c_dilute": 5.1,
           "fits": {(nb, v, t): fit(0.5 + 0.01 * t) for nb in tp.NEIGHBOURS for v, t in keys},
           "windows": {(nb, v, t): [0.5, 0.5] for nb in tp.NEIGHBOURS for v, t in keys},
           "dilute": {(nb, v, t): fit(0.5 + 0.01 * t) for nb in ("metric", "topological")
                      for v, t in cfg["scan"]}}
    rows = tp.claims(cfg, res)
    assert [r.verdict for r in rows[:3]] == ["supported"] * 3
    assert rows[3].verdict == "inconclusive"                      # nothing moves with density
    res["dilute"][("metric", 0.0, 0)] = fit(0.6)
    assert tp.claims(cfg, res)[3].verdict == "supported"
    res["dilute"][("topological", 0.0, 0)] = fit(0.6)
    assert tp.claims(cfg, res)[3].verdict == "not supported"
    res["fits"][("topological", 0.5, 5)] = fit(0.5 + 0.05 + 0.1)   # Δβ = 0.1, z = 14
    rows = tp.claims(cfg, res)
    assert rows[0].verdict == "not supported" and rows[1].verdict == "supported"
    res["fits"][("topological", 0.5, 5)] = fit(0.3)                # falls where metric rises
    assert tp.claims(cfg, res)[2].verdict == "not supported"


def test_hierarchy_verdicts_on_synthetic_results():
    """α growing exactly as the naive estimate, F rising, t_R falling → supported throughout;
    a ratio 10 % above naive at 10 SE → not supported; t_R settle rising → not supported."""
    from delay_vicsek_ros.experiments.studies import hierarchy as hi

    cfg = dict(hi.SIZES["quick"])
    f = 0.05
    ws, taus = list(cfg["weights"]), list(cfg["delays"])
    alpha = {(t, w): (0.2 * hi.naive_ratio(w, f), 1e-3) for t in taus for w in ws}
    var = {(t, w): (1e-5, 1e-7) for t in taus for w in ws}
    t_r = {w: {r: (30.0 - w, 0.3) for r in ("literal", "recovery", "recovery_settle")}
           for w in ws}
    res = {"weights": ws, "delays": taus, "alpha": alpha, "var": var, "t_R": t_r,
           "leader_fraction": f}
    rows = hi.claims(cfg, res)
    assert [r.verdict for r in rows] == ["supported"] * 3 + ["info", "supported"]
    alpha[(5, 10.0)] = (0.2 * 1.1 * hi.naive_ratio(10.0, f), 1e-3)
    t_r[10.0]["recovery_settle"] = (35.0, 0.3)
    rows = hi.claims(cfg, res)
    assert rows[1].verdict == "not supported" and rows[4].verdict == "not supported"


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


# ----------------------------------------------------------------------------- report + CLI
def test_a_study_not_run_is_listed_as_such(tmp_path):
    report = ex.write_outlook(str(tmp_path), str(tmp_path / "OUTLOOK.md"))
    text = open(report, encoding="utf-8").read()
    assert "## Not run yet" in text
    for name in NAMES:
        st = get(name)
        assert (f"- **{st.number}. {st.question}** (`{name}`; {st.source}). Expectation: "
                f"{st.expectation}. Status: not run yet with this output directory.") in text


def test_explore_all_smoke(tmp_path, capsys):
    out = tmp_path / "figures" / "outlook"     # the repository's layout: OUTLOOK.md in it
    rc = main(["explore", "all", "--smoke", "--out", str(out), "--no-cache", "--jobs", "1",
               "--quiet"])
    assert rc == 0
    text = capsys.readouterr().out
    assert all(f"{name:22s} " in text for name in NAMES)          # one line per study
    for name in NAMES:
        doc = json.loads((out / f"{name}.json").read_text())
        assert doc["size"] == "smoke" and doc["claims"]
        identity = get(name).identity()
        assert {k: doc[k] for k in identity} == identity and doc["label"] == name
        assert doc["executor"] == {"executor": "local", "jobs": 1}   # as reproduce's JSON
        assert all(c["criterion"] for c in doc["claims"] if c["verdict"] != "info")
        assert all(c["verdict"] in ("supported", "not supported", "inconclusive", "info")
                   for c in doc["claims"])
        assert (out / f"{name}.png").stat().st_size > 1000
    assert not (tmp_path / "OUTLOOK.md").exists()
    report = (out / "OUTLOOK.md").read_text()
    assert "criterion" in report and "recovery_law" in report and "Not run yet" not in report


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


def test_default_report_is_in_the_output_directory(tmp_path):
    for out in (tmp_path / "figures" / "outlook", tmp_path / "x" / "y"):
        assert ex.default_report(str(out)) == str(out / "OUTLOOK.md")


@pytest.mark.parametrize("command,label", [("explore", "recovery_law"),
                                           ("reproduce", "AnalyticalModel")])
def test_the_committed_results_are_rewritten_only_on_request(command, label, tmp_path,
                                                             monkeypatch, capsys):
    """--quick (and the default) never touch the committed OUTLOOK.md / REPRODUCTION.md and
    figures/: the default output is runs/<command>/ under the working directory;
    --update-committed needs --full and refuses --out."""
    from delay_vicsek_ros.experiments import commands

    monkeypatch.chdir(tmp_path)
    for argv, word in (([], "needs --full"), (["--smoke" if command == "explore" else "--quick"],
                                              "needs --full"),
                       (["--full", "--out", "x"], "cannot be combined with --out")):
        assert main([command, label, "--update-committed", *argv]) == 2
        assert word in capsys.readouterr().err
    args = build_parser().parse_args([command, label, "--quick"])
    report = "OUTLOOK.md" if command == "explore" else "REPRODUCTION.md"
    out, rep = commands.output_paths(args, "quick", "figures", report, ValueError)
    assert out == os.path.join("runs", command) and rep == str(tmp_path / "runs" / command / report)
    args = build_parser().parse_args([command, label, "--full", "--update-committed"])
    out, rep = commands.output_paths(args, "full", "figures", report, ValueError)
    root = Path(__file__).resolve().parent.parent
    assert (out, rep) == (str(root / "figures"), str(root / report))
    assert not os.listdir(tmp_path)
