"""Benchmark of the reproduction commands: wall time of

* ``reproduce LinearResp --full`` — N = 10³, 3·10⁴ steps, 10 realizations, 4 delays, 6 biases
  (240 runs; the 6 biases of one (τ, realization) share the unbiased transient t_I = 10⁴, so
  4·10 · (10⁴ + 6 · 2·10⁴) = 5.2·10⁶ steps are simulated instead of 7.2·10⁶); target ≤ 10 min;
* ``reproduce all --quick``; target ≤ 5 min,

each from an empty cache (a fresh temporary directory), with ``--jobs`` worker processes
(default: all CPUs). The machine's load average before and after is recorded: other users of a
shared machine slow the wall time down, so the CPU time of this process and its workers is
recorded too, and CPU time / jobs is the wall time the run would take on idle CPUs.

    python benchmarks/bench_reproduce.py [--jobs N] [--only full|quick] [--out DIR]

Writes benchmarks/results/reproduce.json (existing entries for the other benchmark are kept).
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time

from _record import load_average, results_path, write_results

HERE = os.path.dirname(os.path.abspath(__file__))
RESULTS = results_path("reproduce.json")


def _cpu_seconds() -> float:
    """User + system CPU time of this process and its finished children (the workers)."""
    import resource

    own = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def _steps_linear_resp(cfg) -> dict:
    n_units = len(cfg["delays"]) * cfg["realizations"]
    shared = n_units * (cfg["t_i"] + len(cfg["sigmas"]) * (cfg["steps"] - cfg["t_i"]))
    naive = n_units * len(cfg["sigmas"]) * cfg["steps"]
    return {"runs": n_units * len(cfg["sigmas"]), "steps_simulated": shared,
            "steps_without_shared_transient": naive,
            "particle_steps": shared * cfg["n"]}


def bench(label: str, size: str, jobs: int, out: str | None, cache_dir: str | None = None
          ) -> dict:
    from delay_vicsek_ros.experiments.cache import ResultCache, code_version
    from delay_vicsek_ros.experiments.reproduce import reproduce

    load0 = load_average()
    with tempfile.TemporaryDirectory(prefix="bench_reproduce_") as tmp:
        if cache_dir is not None and os.path.exists(cache_dir) and os.listdir(cache_dir):
            raise SystemExit(f"--cache {cache_dir} is not empty: the benchmark needs an empty "
                             "cache")
        cache = ResultCache(cache_dir or os.path.join(tmp, "cache"))
        dest = out or os.path.join(tmp, "figures")
        report = os.path.join(tmp, "REPRODUCTION.md") if out is None else None
        cpu0 = _cpu_seconds()
        t0 = time.perf_counter()
        outs = reproduce(label, size, jobs=jobs, out=dest, cache=cache, quiet=True,
                         report=report)
        wall = time.perf_counter() - t0
        cpu = _cpu_seconds() - cpu0
    entry = {
        "command": f"delay-vicsek reproduce {label} --{size} --jobs {jobs}",
        "seconds": round(wall, 1), "minutes": round(wall / 60, 2), "jobs": jobs,
        "cpu_seconds": round(cpu, 1),
        "projected_seconds_on_idle_cpus": round(cpu / min(jobs, os.cpu_count() or 1), 1),
        "figures": {o["label"]: {"seconds": round(o["seconds"], 1),
                                 "realizations": o["stats"]["realizations"],
                                 "computed": o["stats"]["computed"]} for o in outs},
        "load_average_before": [round(x, 2) for x in load0],
        "load_average_after": load_average(),
        "cpus": os.cpu_count(), "python": platform.python_version(),
        "code_version": code_version(), "cache": "empty at the start",
    }
    if label == "LinearResp":
        from delay_vicsek_ros.experiments.figures import get

        cfg = get("LinearResp").sizes[size]
        entry["work"] = _steps_linear_resp(cfg)
        entry["us_per_particle_step_cpu"] = round(
            cpu / entry["work"]["particle_steps"] * 1e6, 4)
        entry["target_seconds"] = 600
    else:
        entry["target_seconds"] = 300
    entry["meets_target"] = wall <= entry["target_seconds"]
    entry["meets_target_on_idle_cpus"] = (entry["projected_seconds_on_idle_cpus"]
                                          <= entry["target_seconds"])
    return entry


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--only", choices=("full", "quick"), help="run one of the two benchmarks")
    ap.add_argument("--out", help="also keep the figures in this directory (default: discard)")
    ap.add_argument("--cache", help="an empty directory to keep the realizations in (default: "
                    "a temporary one, deleted)")
    args = ap.parse_args(argv)
    try:
        with open(RESULTS, encoding="utf-8") as fh:
            results = json.load(fh)
    except (OSError, ValueError):
        results = {}
    plan = [("LinearResp", "full"), ("all", "quick")]
    if args.only:
        plan = [p for p in plan if p[1] == args.only]
    for label, size in plan:
        print(f"reproduce {label} --{size} --jobs {args.jobs} ...", flush=True)
        cache = None if args.cache is None else os.path.join(args.cache, f"{label}_{size}")
        entry = bench(label, size, args.jobs, args.out, cache)
        key = f"{label}_{size}"
        results[key] = entry
        print(f"  {entry['seconds']} s ({entry['minutes']} min), target "
              f"{entry['target_seconds']} s: {'met' if entry['meets_target'] else 'NOT met'}; "
              f"load {entry['load_average_before']} -> {entry['load_average_after']}",
              flush=True)
        write_results(os.path.basename(RESULTS), results)
    return 0


if __name__ == "__main__":
    sys.exit(main())
