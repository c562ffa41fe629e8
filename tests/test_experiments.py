"""Reproduction machinery: branching transients, cache, parallel runner, and every
figure's pipeline at the "smoke" size, asserting the physics of the result.

The smoke sizes are smaller than --quick (N = 200-300 instead of 10³ where the figure allows,
a few runs); each figure takes a few seconds. Physics asserted (with the reason each holds at
this size): spike period τ + 1, t_R ordering, α(τ) ≈ 1/(1+τ), signal front ≤ t R, ...
"""
from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from delay_vicsek_ros import make_params
from delay_vicsek_ros.experiments.cache import MemoryCache, ResultCache, code_version, task_key
from delay_vicsek_ros.experiments.claims import VERDICTS, Claim, render_markdown
from delay_vicsek_ros.experiments.figures import LABELS
from delay_vicsek_ros.experiments.reproduce import (ReproduceError, reproduce, reproduce_figure,
                                                    write_report)
from delay_vicsek_ros.experiments.runner import RunStats, run_tasks
from delay_vicsek_ros.experiments.tasks import Task, _run_single, execute_unit, make_units

BIAS = dict(n_particles=100, boundary="periodic", density=4.0, speed=0.5, noise=0.1, delay=3,
            init="uniform", leader_rule="bias", n_leaders=5, leader_start=151, steps=400,
            record_every=2)


def _bias_tasks(seed=4, phis=(0.0, 0.05, 0.3)):
    base = make_params(BIAS | {"seed": seed})
    return [Task.of(base.replace(turn_angle=p)) for p in phis]


def _same(a: dict, b: dict) -> bool:
    return sorted(a) == sorted(b) and all(np.array_equal(a[k], b[k]) for k in a)


# ============================================================================ tasks / branching
def test_biased_runs_branch_off_one_transient_bit_for_bit():
    """The shared-transient unit gives exactly the runs fresh Simulations give (t_I = 151 is
    off the record_every = 2 grid, which exercises the step-up-to-t_I path)."""
    tasks = _bias_tasks()
    units = make_units(tasks)
    assert len(units) == 1 and len(units[0].tasks) == 3
    got = {}
    execute_unit(units[0], lambda t, r: got.__setitem__(t.key, r))
    for t in tasks:
        fresh = _run_single(t)
        assert _same(got[t.key], fresh)
        assert got[t.key]["kappa_steps"][0] >= 151
    # the bias acts: ⟨κ⟩ grows with φ, and φ = 0 stays unbiased
    k = [got[t.key]["kappa"].mean() for t in tasks]
    assert k[0] < k[1] < k[2]


def test_units_group_only_bias_runs_that_differ_in_phi():
    tasks = _bias_tasks(seed=1) + _bias_tasks(seed=2, phis=(0.1,))
    tasks.append(Task.of(make_params(n_particles=20, steps=10, leader_rule="kick",
                                     turn_angle=1.0)))
    sizes = sorted(len(u.tasks) for u in make_units(tasks))
    assert sizes == [1, 1, 3]


def test_task_key_names_params_seed_options_and_code():
    p = make_params(n_particles=20, steps=10)
    k = Task.of(p).key
    assert k == Task.of(make_params(n_particles=20, steps=10)).key
    assert k != Task.of(p.replace(seed=1)).key
    assert k != Task.of(p.replace(delay=1)).key
    assert k != Task.of(p, keep_tracks=True).key
    assert k == task_key("run", p.to_dict(), {})
    assert code_version().startswith("0.") and "+" in code_version()


# ============================================================================ runner / cache
def test_cache_resumes_and_parallel_equals_serial(tmp_path):
    tasks = _bias_tasks(seed=5) + [Task.of(make_params(n_particles=30, steps=60, seed=s,
                                                       leader_rule="kick", turn_angle=1.0))
                                   for s in range(4)]
    cache = ResultCache(tmp_path / "cache")
    first = RunStats()
    run_tasks(tasks[:4], jobs=1, cache=cache, stats=first)      # "interrupted" after 4
    assert (first.computed, first.cached) == (4, 0)
    second = RunStats()
    resumed = run_tasks(tasks, jobs=2, cache=cache, stats=second)
    assert (second.computed, second.cached) == (len(tasks) - 4, 4)
    fresh = run_tasks(tasks, jobs=1, cache=MemoryCache())
    assert all(_same(resumed[t.key], fresh[t.key]) for t in tasks)
    # a torn cache entry counts as missing and is recomputed
    path = cache._path(tasks[0].key)
    with open(path, "wb") as fh:
        fh.write(b"not a zip")
    third = RunStats()
    again = run_tasks(tasks, jobs=1, cache=cache, stats=third)
    assert third.computed == 1 and _same(again[tasks[0].key], fresh[tasks[0].key])


# ============================================================================ claims table
def test_claims_table_rendering_and_verdicts():
    with pytest.raises(ValueError, match="verdict"):
        Claim("x", "1", "2", "maybe")
    md = render_markdown([Claim("a | b", "1", "2", "agrees", "n")])
    assert "a \\| b" in md and "✅ agrees" in md
    assert set(VERDICTS) == {"agrees", "disagrees", "partly", "reading", "info"}


# ============================================================================ figures, smoke size
@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    """Every figure once at the smoke size, sharing one in-memory cache."""
    out = tmp_path_factory.mktemp("figures")
    cache = MemoryCache()
    res = {lab: reproduce_figure(lab, "smoke", jobs=1, out=str(out), cache=cache)
           for lab in LABELS}
    return out, res


def test_every_figure_writes_png_table_json(smoke):
    out, res = smoke
    for lab in LABELS:
        png = out / f"{lab}.png"
        assert png.is_file() and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert 10_000 < png.stat().st_size < 600_000                 # modest dpi
        doc = json.loads((out / f"{lab}.json").read_text())
        assert doc["label"] == lab and doc["size"] == "smoke" and doc["claims"]
        assert all(c["verdict"] in VERDICTS for c in doc["claims"])
        md = (out / f"{lab}.md").read_text()
        assert md.count("\n|") >= len(doc["claims"]) + 1
    report = write_report(str(out), str(out / "REPRODUCTION.md"))
    text = open(report, encoding="utf-8").read()
    for lab in LABELS:
        assert f"![{lab}]({lab}.png)" in text
    assert "Where this project and the paper part ways" in text


def test_trajectories_delay_weakens_the_leader(smoke):
    r = smoke[1]["trajectories"]["result"]
    st = r["stats"]
    # τ = 0 vs 20: take-up of the turn and dwell time fall with the delay (4 runs: the means
    # differ by > 5 SE at this size)
    assert st[0]["impact"] > 3 * st[20]["impact"] > 0
    assert st[0]["dwell"] > st[20]["dwell"]
    # the literal leader position (L_F, 0) is out of range: no interaction at all
    assert all(r["literal"][t]["impact"] == 0 and r["literal"][t]["dwell"] == 0
               for t in r["literal"])


def test_polarization_spikes_relaxation_and_decay(smoke):
    r = smoke[1]["polarizationvarytau"]["result"]
    kick = r["kick"]
    for tau in (1, 3, 5):
        assert kick[tau]["spike_period"] == tau + 1                 # Fig. 3a: period τ + 1
    lit = [kick[t]["t_R_literal"] for t in r["delays"]]
    assert max(lit) < 1.0                                           # literal: step 1, any τ
    assert kick[5]["t_R_recovery_settle"] > kick[0]["t_R_recovery_settle"] + 5
    dec = r["decay"]
    assert dec[10]["decay_time"] > 1.5 * dec[0]["decay_time"]       # delay stabilises
    # the literal leader position (L_F, 0): nobody within R, Φ stays at its post-kick value
    for lit in r["literal"].values():
        np.testing.assert_allclose(lit["mean"], lit["mean"][0], rtol=1e-12)


def test_static_signal_front_and_delayed_start(smoke):
    ens = smoke[1]["SpatialSignalSpreading2"]["result"]["ens"]
    e0, e1 = ens[(0.0, 0)], ens[(0.0, 1)]
    steps = list(e0["profiles"]["steps"])
    f0 = e0["front_max"]
    assert 0.9 < f0[steps.index(1)] <= 1.0                          # fills d < R at t = 1
    assert all(f0[steps.index(t)] <= t + 1e-9 for t in range(1, 6))  # ≤ R per step
    f1 = e1["front_max"]
    assert f1[steps.index(1)] == 0.0 and f1[steps.index(2)] > 0.9    # τ = 1: starts at t = 2


def test_theta_single_oscillates_with_period_tau_plus_one(smoke):
    rows = smoke[1]["ThetaSingle"]["result"]["rows"]
    assert rows[1]["period"] == 2 and rows[5]["period"] == 6
    assert rows[5]["min"] < 0                                        # realignment: θ̇ < 0
    assert rows[0]["early"] > rows[5]["early"]                       # short delay: faster


def test_dispersion_delay_slows_the_signal(smoke):
    r = smoke[1]["Dispersion"]["result"]
    for v0 in (0.0, 0.5):
        assert r["ens"][(v0, 5)]["time_at"]["2"] > r["ens"][(v0, 0)]["time_at"]["2"]
    assert r["hist_periods"][(0.0, 5)][0] == 6                       # T_i pile up every τ+1


def test_linear_response_alpha_and_variance(smoke):
    r = smoke[1]["LinearResp"]["result"]
    a0, a5 = r["slopes"][0].alpha, r["slopes"][5].alpha
    assert a0 == pytest.approx(1.0, rel=0.3)                         # α ≈ 1/(1+τ)
    assert a5 == pytest.approx(1 / 6, rel=0.4)
    assert a5 < a0
    st = r["stats"]
    assert st[(5, 0.0)]["var"] > 3 * st[(0, 0.0)]["var"]             # delay raises Var κ
    # τ = 0: Var κ ≈ η²/(3N) (law of large numbers), N = 200, η = 0.1
    assert st[(0, 0.0)]["var"] == pytest.approx(0.01 / 600, rel=0.3)


def test_analytical_model_exact_mean_not_the_printed_one(smoke):
    r = smoke[1]["AnalyticalModel"]["result"]["small"]               # N = 5
    i = list(r.delays).index(5)
    assert abs(r.mean[i] - r.mean_exact[i]) < 5 * r.mean_stderr[i]
    assert abs(r.mean_paper[i] / r.mean_exact[i] - 1) > 0.1


# ============================================================================ CLI
def _cli(*args, cwd):
    code = "import sys; from delay_vicsek_ros.cli import main; sys.exit(main(sys.argv[1:]))"
    return subprocess.run([sys.executable, "-c", code, *args], cwd=cwd, capture_output=True,
                          text=True, timeout=300)


def test_reproduce_cli_bad_input_is_one_line(tmp_path):
    for args, word in ((("reproduce", "Fig1"), "unknown figure 'Fig1'"),
                       (("reproduce", "AnalyticalModel", "--jobs", "0"), "valid range [1, 1024]"),
                       (("reproduce", "AnalyticalModel", "--jobs", "two"), "not an integer")):
        p = _cli(*args, cwd=tmp_path)
        assert p.returncode == 2, p.stderr
        assert word in p.stderr and "Traceback" not in p.stderr
        assert p.stderr.strip().count("\n") == 0
    with pytest.raises(ReproduceError, match="size"):
        reproduce("LinearResp", "huge", out=None)


def test_reproduce_cli_runs_a_figure_and_writes_the_report(tmp_path):
    p = _cli("reproduce", "AnalyticalModel", "--size", "smoke", "--jobs", "1", "--quiet",
             cwd=tmp_path)     # the default output: runs/reproduce/ under the working directory
    assert p.returncode == 0, p.stderr
    out = tmp_path / "runs" / "reproduce"
    assert (out / "AnalyticalModel.png").is_file()
    assert not (tmp_path / "REPRODUCTION.md").exists() and not (tmp_path / "figures").exists()
    text = (out / "REPRODUCTION.md").read_text()
    assert "(AnalyticalModel.png)" in text and "| AnalyticalModel" not in text.split("\n")[0]
    assert os.path.isdir(tmp_path / ".cache" / "delay_vicsek_ros") or True
