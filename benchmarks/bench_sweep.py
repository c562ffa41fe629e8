"""Benchmark of ``delay-vicsek sweep`` on the two executors:

a 2 × 3 grid (τ = 0, 5 × φ = 0.005, 0.01, 0.02 per leader) × 4 realizations of the linear-response
scenario (N = 10³ periodic, ρ0 = 4, η = 0.1, N_L = 50 bias leaders from t_I = 2000, 5000 steps;
measures ⟨Φ⟩, ⟨κ⟩, α = ⟨κ⟩/σ, (Δκ)²) — 24 realizations, 8 units (the three biases of one
(τ, realization) share the unbiased transient) — run as the command a user types:

* ``--executor local --jobs 2`` (this machine's process pool), and
* ``--executor dask --scheduler ADDRESS`` on a ``LocalCluster`` of 2 single-threaded worker
  processes started here on 127.0.0.1 (its start-up time is recorded separately),

in alternating rounds, each from no cache (``--no-cache``). Every round's tidy and summary CSVs
must be byte-identical across executors and rounds (the benchmark fails otherwise). Recorded per
round: the command's wall time (process start included) and the sweep's own run time (from its
JSON), the dask/local ratio of the same round, and the load average (the machine is shared: compare
ratios, not absolute seconds).

    python benchmarks/bench_sweep.py [--rounds 3]

Writes benchmarks/results/sweep.json.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time

from _record import load_average, results_path, write_results

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
RESULTS = results_path("sweep.json")

SWEEP = ["sweep", "linear_response", "--set", "n_particles=1000", "--set", "n_leaders=50",
         "--set", "leader_start=2000", "--steps", "5000", "--grid", "delay=0,5",
         "--grid", "turn_angle=0.005,0.01,0.02", "--realizations", "4",
         "--measure", "polarization,kappa,alpha,kappa_var", "--no-cache", "--quiet",
         "--no-plot"]
WARMUP = ["sweep", "linear_response", "--set", "n_particles=100", "--set", "n_leaders=5",
          "--set", "leader_start=20", "--steps", "50", "--grid", "delay=0,5",
          "--realizations", "2", "--measure", "kappa", "--no-cache", "--quiet", "--no-plot"]


def _sweep(args: list[str], out: str, executor: list[str]) -> dict:
    load = load_average()
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, "-m", "delay_vicsek_ros.cli", *args, "--out", out,
                        *executor], cwd=ROOT, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        raise SystemExit(f"sweep failed ({' '.join(executor)}): {p.stderr.strip()}")
    with open(os.path.splitext(out)[0] + ".json", encoding="utf-8") as fh:
        doc = json.load(fh)
    digest = {}
    for suffix in ("", ".summary"):
        path = os.path.splitext(out)[0] + suffix + ".csv"
        with open(path, "rb") as fh:
            digest[suffix or "table"] = hashlib.sha256(fh.read()).hexdigest()
    return {"wall_s": round(wall, 2), "run_s": doc["seconds"]["run"],
            "load_average": [round(x, 2) for x in load], "sha256": digest,
            "executor": doc["executor"], "runs": doc["runs"]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args(argv)
    from distributed import LocalCluster

    from delay_vicsek_ros.experiments.cache import code_version

    load0 = load_average()
    t0 = time.perf_counter()
    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                           dashboard_address=None)
    startup = time.perf_counter() - t0
    executors = {"local": ["--executor", "local", "--jobs", "2"],
                 "dask": ["--executor", "dask", "--scheduler", cluster.scheduler_address]}
    rounds = []
    try:
        with tempfile.TemporaryDirectory(prefix="bench_sweep_") as tmp:
            for name, ex in executors.items():      # warm-up: numba kernels loaded everywhere
                _sweep(WARMUP, os.path.join(tmp, f"warmup_{name}.csv"), ex)
            for k in range(args.rounds):
                order = list(executors) if k % 2 == 0 else list(executors)[::-1]
                r = {}
                for name in order:
                    r[name] = _sweep(SWEEP, os.path.join(tmp, f"r{k}_{name}.csv"),
                                     executors[name])
                    print(f"round {k}: {name:5s} wall {r[name]['wall_s']:6.2f} s, run "
                          f"{r[name]['run_s']:6.2f} s, load {r[name]['load_average'][0]}",
                          flush=True)
                r["order"] = order
                r["ratio_run_dask_over_local"] = round(r["dask"]["run_s"] / r["local"]["run_s"],
                                                       3)
                r["ratio_wall_dask_over_local"] = round(
                    r["dask"]["wall_s"] / r["local"]["wall_s"], 3)
                rounds.append(r)
    finally:
        cluster.close()
    hashes = {json.dumps(r[n]["sha256"], sort_keys=True) for r in rounds for n in executors}
    identical = len(hashes) == 1
    summary = {
        name: {"run_s_best": min(r[name]["run_s"] for r in rounds),
               "run_s_median": statistics.median(r[name]["run_s"] for r in rounds),
               "wall_s_best": min(r[name]["wall_s"] for r in rounds),
               "wall_s_median": statistics.median(r[name]["wall_s"] for r in rounds)}
        for name in executors}
    doc = {
        "what": "delay-vicsek sweep, 2 x 3 grid x 4 realizations (24 runs, 8 units), N = 1000 "
                "periodic, t_I = 2000, 5000 steps, on the local executor (--jobs 2) and on a "
                "2-worker dask LocalCluster, alternating rounds, no cache",
        "command": " ".join(["delay-vicsek", *SWEEP, "--out", "OUT.csv",
                             "--executor", "local|dask", "..."]),
        "note": "the local executor forks its 2 worker processes afresh for each command and "
                "each loads the compiled kernels from numba's cache on its first run; the dask "
                "workers are long-lived and were warmed up (one tiny sweep) before the rounds, "
                "as the workers of a running cluster are. run_s: the sweep's own time to "
                "compute all realizations (from its JSON); wall_s: the whole command, "
                "interpreter start and imports included",
        "tables_identical": identical,
        "table_sha256": rounds[0]["local"]["sha256"],
        "cluster_startup_s": round(startup, 2),
        "summary": summary,
        "ratio_run_dask_over_local_median": statistics.median(
            r["ratio_run_dask_over_local"] for r in rounds),
        "ratio_wall_dask_over_local_median": statistics.median(
            r["ratio_wall_dask_over_local"] for r in rounds),
        "rounds": rounds,
        "load_average_before": [round(x, 2) for x in load0],
        "load_average_after": load_average(),
        "cpus": os.cpu_count(), "python": platform.python_version(),
        "code_version": code_version(),
    }
    write_results(os.path.basename(RESULTS), doc)
    print(f"tables identical across executors and rounds: {identical}")
    print(f"run time best: local {summary['local']['run_s_best']} s, dask "
          f"{summary['dask']['run_s_best']} s; median ratio dask/local "
          f"{doc['ratio_run_dask_over_local_median']}; cluster start-up {doc['cluster_startup_s']} s")
    return 0 if identical else 1


if __name__ == "__main__":
    sys.exit(main())
