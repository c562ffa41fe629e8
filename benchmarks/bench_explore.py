"""Benchmark of ``delay-vicsek explore all --quick`` (issue 13: all six studies ≤ 10 min here).

Runs ``explore all --quick`` from an empty cache (a fresh temporary directory) with ``--jobs``
worker processes and records its wall and CPU time and the machine's load average. A study the
schema cannot run (a model variant missing from the code) is not run; the benchmark then
*estimates* its time from its task lists: it builds the study's tasks with the variant keys
dropped (the paper's model with the same N, steps, runs and shared transients), sums the cost
model of the runner (``Unit.cost``, (N + 30) particle-steps per step) and converts it with the CPU
rate measured in this very run and the rate of ``reproduce LinearResp --full`` in
benchmarks/results/reproduce.json (N = 10³), times ``--variant-factor`` (default 2, an
assumption). With every variant in the code, all six studies are run and nothing is estimated.

    python benchmarks/bench_explore.py [--jobs N] [--variant-factor F]

Writes benchmarks/results/explore.json.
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
RESULTS = results_path("explore.json")


def _cpu_seconds() -> float:
    import resource

    own = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def _cost(study, size: str) -> dict:
    from delay_vicsek_ros.experiments.tasks import make_units

    named = study.tasks(dict(study.sizes[size]))
    unique = {t.key: t for t in named.values()}
    units = make_units(unique.values())
    big = sum(u.cost for u in units if u.tasks[0].params.n_particles >= 500)
    small = sum(u.cost for u in units if u.tasks[0].params.n_particles < 500)
    return {"realizations": len(unique), "units": len(units), "cost_small": small,
            "cost_large": big}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--variant-factor", type=float, default=2.0)
    args = ap.parse_args()
    from delay_vicsek_ros.experiments.cache import ResultCache, code_version
    from delay_vicsek_ros.experiments.explore import explore
    from delay_vicsek_ros.experiments.studies import NAMES, get

    load0 = load_average()
    c0, t0 = _cpu_seconds(), time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="bench_explore_") as tmp:
        outs = explore("all", "quick", jobs=args.jobs, out=os.path.join(tmp, "f", "outlook"),
                       cache=ResultCache(os.path.join(tmp, "cache")), quiet=True)
    wall, cpu = time.perf_counter() - t0, _cpu_seconds() - c0
    load1 = load_average()
    ran = {o["label"]: o for o in outs}
    costs = {name: _cost(get(name), "quick") for name in NAMES}
    small_cost = sum(costs[n]["cost_small"] for n in ran)
    rate_small = cpu / small_cost if small_cost else float("nan")     # CPU s per cost unit
    with open(os.path.join(HERE, "results", "reproduce.json"), encoding="utf-8") as fh:
        lr = json.load(fh)["LinearResp_full"]
    rate_large = lr["us_per_particle_step_cpu"] * 1e-6 * 1000 / 1030   # per (N + 30)-step
    est = {}
    for name in NAMES:
        if name in ran:
            continue
        c = costs[name]
        s = args.variant_factor * (c["cost_small"] * rate_small + c["cost_large"] * rate_large)
        est[name] = {"realizations": c["realizations"], "cpu_seconds_estimate": round(s, 1),
                     "wall_seconds_estimate_on_jobs": round(s / args.jobs, 1)}
    total_est = wall + sum(e["wall_seconds_estimate_on_jobs"] for e in est.values())
    doc = {
        "command": f"delay-vicsek explore all --quick --jobs {args.jobs}",
        "seconds": round(wall, 1), "cpu_seconds": round(cpu, 1),
        "projected_seconds_on_idle_cpus": round(cpu / args.jobs, 1),
        "studies_run": {n: {"seconds": round(o["seconds"], 1),
                            "realizations": o["stats"]["realizations"]} for n, o in ran.items()},
        "studies_estimated": est,
        "estimate": {"variant_factor": args.variant_factor,
                     "cpu_seconds_per_cost_unit_small_flocks": rate_small,
                     "cpu_seconds_per_cost_unit_n1000": rate_large,
                     "cost_unit": "(N + 30) particle-steps, shared transients counted once "
                                  "(experiments.tasks.Unit.cost)"},
        "all_six_seconds_estimate": round(total_est, 1),
        "target_seconds": 600, "meets_target_estimate": total_est <= 600,
        "load_average_before": [round(x, 2) for x in load0],
        "load_average_after": [round(x, 2) for x in load1],
        "jobs": args.jobs, "cpus": os.cpu_count(), "python": platform.python_version(),
        "code_version": code_version(), "cache": "empty at the start",
    }
    write_results(os.path.basename(RESULTS), doc)
    print(json.dumps(doc, indent=1, ensure_ascii=False))
    return 0


if __name__ == "__main__":
    sys.exit(main())
