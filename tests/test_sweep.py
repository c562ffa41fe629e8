"""``delay-vicsek sweep``: grid validation before anything runs, tidy and summary
tables checked against independent engine runs and against the linear-response physics, resume
from the cache, CSV and Parquet round trips. Local executor only (the Dask executor: see
tests/test_executors.py). Small N, few steps: the whole file takes a few seconds.
"""
from __future__ import annotations

import math
import os

import numpy as np
import pytest

from delay_vicsek_ros import Simulation, load_config, observables
from delay_vicsek_ros.analysis import relaxation_time
from delay_vicsek_ros.cli import main
from delay_vicsek_ros.experiments.cache import MemoryCache, ResultCache, code_version
from delay_vicsek_ros.experiments.sweep import (SweepSpec, parse_grid, read_table, run_sweep,
                                                write_outputs)

LR = {"n_particles": 200, "n_leaders": 10, "leader_start": 300, "steps": 1000}


def _errors(capsys, tmp_path, *args):
    code = main(["sweep", *args])
    err = capsys.readouterr().err
    return code, err


# ============================================================================ validation
@pytest.mark.parametrize("args, words", [
    (["noise_decay", "--grid", "foo=1,2"], "unknown parameter 'foo'"),
    (["noise_decay", "--grid", "delay="], "empty value"),
    (["noise_decay", "--grid", "delay=1,,2"], "empty value"),
    (["noise_decay"], "the grid is empty"),
    (["noise_decay", "--grid", "delay=1,2", "--grid", "delay=3"], "given twice"),
    (["noise_decay", "--grid", "delay=1,1"], "repeated"),
    (["noise_decay", "--grid", "noise=0,0.0"], "repeated"),
    (["noise_decay", "--grid", "seed=1,2"], "cannot be a grid axis"),
    (["noise_decay", "--grid", "delay=0,-1"], "grid point delay=-1: parameter 'delay' = -1 is out of range"),
    (["noise_decay", "--grid", "noise=0.1,4"], "valid range [0, pi]"),
    (["noise_decay", "--grid", "delay=0,1", "--measure", "polarization,speediness"],
     "unknown measure 'speediness'"),
    (["noise_decay", "--grid", "delay=0,1", "--measure", "alpha"], "needs leader_rule bias"),
    (["linear_response", "--grid", "turn_angle=0,0.02", "--measure", "alpha"],
     "grid point turn_angle=0: measure 'alpha' needs a bias"),
    (["noise_decay", "--grid", "delay=0,1", "--transient", "5000"], "beyond the run's last"),
    (["noise_decay", "--grid", "delay=0,1", "--realizations", "0"], "valid range [1, 1000000]"),
    (["noise_decay", "--grid", "delay=0,1", "--realizations", "two"], "not an integer"),
    (["noise_decay", "--grid", "delay=0,1", "--executor", "spark"], "executor 'spark'"),
])
def test_bad_input_is_one_line_before_anything_runs(tmp_path, capsys, args, words):
    out = tmp_path / "s.csv"
    code = main(["sweep", *args, "--out", str(out), "--no-cache", "--quiet"])
    err = capsys.readouterr().err
    assert code == 2, err
    assert words in err and err.count("\n") == 1 and "Traceback" not in err
    assert os.listdir(tmp_path) == []                  # nothing ran, nothing written


def test_output_format_and_existing_outputs_are_checked(tmp_path, capsys):
    base = ["sweep", "noise_decay", "--grid", "delay=0", "--steps", "20", "--no-cache",
            "--quiet", "--jobs", "1"]
    assert main(base + ["--out", str(tmp_path / "s.txt")]) == 2
    assert "expected one of .parquet, .csv" in capsys.readouterr().err
    (tmp_path / "s.png").write_text("mine")
    assert main(base + ["--out", str(tmp_path / "s.csv")]) == 2
    assert "s.png exists; use --force" in capsys.readouterr().err
    assert (tmp_path / "s.png").read_text() == "mine" and not (tmp_path / "s.csv").exists()
    assert main(base + ["--out", str(tmp_path / "s.csv"), "--force"]) == 0


# ============================================================================ tables
def test_tidy_table_equals_independent_engine_runs(tmp_path):
    """Every cell of the tidy table is recomputed from a fresh Simulation + observables:
    seeds S + r, the grid values, ⟨Φ⟩ after the transient, the final Φ, t_R after the kick."""
    spec = SweepSpec("sudden_turn", parse_grid(["delay=0,3", "noise=0,0.05"]), realizations=2,
                     measures=("polarization", "polarization_final", "relaxation_recovery"),
                     overrides={"steps": 80, "seed": 7}, transient=10)
    res = run_sweep(spec, jobs=1, cache=MemoryCache())
    assert len(res.rows) == 4 * 2
    assert [(r["delay"], r["noise"], r["seed"]) for r in res.rows[:4]] == [
        (0, 0.0, 7), (0, 0.0, 8), (0, 0.05, 7), (0, 0.05, 8)]
    for row in res.rows:
        p = load_config("sudden_turn", {"steps": 80, "delay": row["delay"],
                                        "noise": row["noise"], "seed": row["seed"]})
        traj = Simulation(p).run(p.steps, every=1)
        phi = observables.polarization(traj.headings)
        assert row["polarization"] == pytest.approx(phi[traj.steps >= 10].mean(), rel=1e-12)
        assert row["polarization_final"] == pytest.approx(phi[-1], rel=1e-12)
        t = traj.steps[traj.steps >= p.leader_start] - p.leader_start
        want = relaxation_time(phi[traj.steps >= p.leader_start], t, measure="recovery").time
        assert row["relaxation_recovery"] == pytest.approx(want, rel=1e-9)
        assert row["code_version"] == code_version()
    # the summary is the mean and standard error of the tidy rows, point by point
    for s in res.summary:
        x = np.array([r["polarization"] for r in res.rows if r["point"] == s["point"]])
        assert s["realizations"] == 2 and s["polarization_n"] == 2
        assert s["polarization_mean"] == pytest.approx(x.mean(), rel=1e-15)
        assert s["polarization_sem"] == pytest.approx(x.std(ddof=1) / math.sqrt(2), rel=1e-12)


def test_noiseless_aligned_flock_stays_polarized_at_every_delay():
    """Invariant: η = 0, no leader, aligned start -> Φ = 1 and κ = 0 at every τ."""
    spec = SweepSpec("noise_decay", parse_grid(["delay=0,2,7"]), realizations=2,
                     measures=("polarization", "polarization_final", "kappa", "decay"),
                     overrides={"noise": 0.0, "steps": 60})
    res = run_sweep(spec, jobs=1, cache=MemoryCache())
    for row in res.rows:
        assert abs(row["polarization"] - 1) < 1e-12 and abs(row["polarization_final"] - 1) < 1e-12
        assert abs(row["kappa"]) < 1e-15
        assert math.isnan(row["decay"])                    # Φ never falls to 1/e


def test_linear_response_alpha_follows_mean_field(tmp_path):
    """Sec. VI: α = ⟨κ⟩/σ ≈ 1/(1 + τ (N−1)/N) (fixed seeds; within 15 %, N = 200, 3 runs of
    700 averaging steps — the measured spread is ~5 %); ⟨κ⟩ grows with σ at fixed τ and the
    variance (Δκ)² grows with τ."""
    spec = SweepSpec("linear_response", parse_grid(["delay=0,5", "turn_angle=0.04,0.08"]),
                     realizations=3, measures=("kappa", "alpha", "kappa_var"), overrides=LR)
    res = run_sweep(spec, jobs=2, cache=MemoryCache())
    n = LR["n_particles"]
    by = {(s["delay"], s["turn_angle"]): s for s in res.summary}
    for (tau, phi), s in by.items():
        assert s["alpha_mean"] == pytest.approx(1 / (1 + tau * (n - 1) / n), rel=0.15)
        sigma = phi * LR["n_leaders"] / n
        assert s["kappa_mean"] == pytest.approx(s["alpha_mean"] * sigma, rel=1e-12)
    for tau in (0, 5):
        assert by[(tau, 0.08)]["kappa_mean"] > by[(tau, 0.04)]["kappa_mean"]
    assert by[(5, 0.04)]["kappa_var_mean"] > 5 * by[(0, 0.04)]["kappa_var_mean"]


def test_sweep_resumes_from_the_cache_and_adds_realizations(tmp_path):
    cache = ResultCache(tmp_path / "cache")
    spec2 = SweepSpec("noise_decay", parse_grid(["delay=0,3"]), 2, ("polarization",),
                      {"steps": 40})
    first = run_sweep(spec2, jobs=1, cache=cache)
    assert (first.stats["computed"], first.stats["cached"]) == (4, 0)
    spec3 = SweepSpec("noise_decay", parse_grid(["delay=0,3"]), 3, ("polarization", "kappa"),
                      {"steps": 40})
    more = run_sweep(spec3, jobs=1, cache=cache)
    assert (more.stats["computed"], more.stats["cached"]) == (2, 4)
    old = {(r["delay"], r["seed"]): r["polarization"] for r in first.rows}
    assert all(old[(r["delay"], r["seed"])] == r["polarization"]
               for r in more.rows if r["realization"] < 2)


def test_csv_and_parquet_hold_the_same_tables(tmp_path):
    spec = SweepSpec("noise_decay", parse_grid(["delay=0,2", "boundary=open,periodic"]), 2,
                     ("polarization", "decay"), {"steps": 40, "box_size": 8.0})
    res = run_sweep(spec, jobs=1, cache=MemoryCache())
    pq = write_outputs(res, str(tmp_path / "a.parquet"))
    cs = write_outputs(res, str(tmp_path / "b.csv"), plot=False)
    assert os.path.isfile(pq["plot"]) and "plot" not in cs
    for kind in ("table", "summary"):
        rows_pq, rows_cs = read_table(pq[kind]), read_table(cs[kind])
        assert len(rows_pq) == len(rows_cs) == (8 if kind == "table" else 4)
        for a, b in zip(rows_pq, rows_cs):
            assert list(a) == list(b)
            for k, v in a.items():
                if isinstance(v, float):
                    assert (math.isnan(v) and b[k] == "nan") or float(b[k]) == v
                else:
                    assert str(v) == b[k]
    rows = read_table(pq["table"])
    assert isinstance(rows[0]["delay"], int) and rows[0]["boundary"] == "open"
    import pyarrow.parquet as papq

    meta = papq.read_schema(pq["table"]).metadata[b"delay_vicsek_ros.sweep"]
    assert b'"grid": {"boundary": ["open", "periodic"], "delay": [0, 2]}' in meta


def test_three_axes_write_tables_but_no_plot(tmp_path, capsys):
    out = tmp_path / "s.csv"
    code = main(["sweep", "noise_decay", "--grid", "delay=0", "--grid", "noise=0.1",
                 "--grid", "speed=0.5", "--steps", "20", "--out", str(out), "--no-cache",
                 "--quiet", "--jobs", "1"])
    assert code == 0, capsys.readouterr().err
    assert sorted(os.listdir(tmp_path)) == ["s.csv", "s.json", "s.summary.csv"]
