"""Benchmark of ``delay-vicsek explore all --quick``: every study, from an empty cache.

Runs the studies one after the other as ``explore all --quick`` does (one cache shared by all,
so realizations two studies share are computed once), each from a fresh temporary directory,
with ``--jobs`` worker processes, and records per study its wall time, its CPU time (this
process and its workers) and its realizations, the total against the targets (≤ 10 min for
the whole ``--quick`` set; ≤ 5 min for each of transition, memory and superspreaders), the
CPU model and vector width, and the machine's load average.

It also *estimates* each study's ``--full`` wall time on this machine from the runner's cost
model (``experiments.tasks.Unit.cost``: (N + 30) particle-steps per step, shared transients
counted once): the study's CPU seconds per cost unit at ``--quick`` times its cost at
``--full``, over ``--jobs``. It errs low: the cost model counts particle-steps, not what a
step costs, and the full sizes reach dearer steps (longer delays, clustered flocks, more
neighbours); measured on 2 cores, the full runs took 1.2–3.4× their estimates. Read it as a
lower bound.

    python benchmarks/bench_explore.py [--jobs N] [--only STUDY,...] [--no-write]

Writes benchmarks/results/explore.json.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import sys
import tempfile
import time

from _record import load_average, machine, results_path, write_results

RESULTS = results_path("explore.json")
TOTAL_TARGET_S = 600
STUDY_TARGET_S = {"transition": 300, "memory": 300, "superspreaders": 300}


def _cpu_seconds() -> float:
    own = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def _cost(study, size: str) -> float:
    """The study's cost at ``size``: Σ Unit.cost over its distinct realizations."""
    from delay_vicsek_ros.experiments.tasks import make_units

    named = study.tasks(dict(study.sizes[size]))
    unique = {t.key: t for t in named.values()}
    return float(sum(u.cost for u in make_units(unique.values())))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--only", help="comma-separated studies (default: all)")
    ap.add_argument("--no-write", action="store_true", help="print only")
    args = ap.parse_args()
    from delay_vicsek_ros.experiments.cache import ResultCache, code_version
    from delay_vicsek_ros.experiments.explore import explore_study, write_outlook
    from delay_vicsek_ros.experiments.studies import NAMES, get

    names = list(NAMES) if not args.only else args.only.split(",")
    load0 = load_average()
    rows = {}
    c_all, t_all = _cpu_seconds(), time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="bench_explore_") as tmp:
        cache = ResultCache(os.path.join(tmp, "cache"))
        out = os.path.join(tmp, "f", "outlook")
        for name in names:
            c0, t0 = _cpu_seconds(), time.perf_counter()
            o = explore_study(name, "quick", jobs=args.jobs, out=out, cache=cache, quiet=True)
            wall, cpu = time.perf_counter() - t0, _cpu_seconds() - c0
            rows[name] = {"seconds": round(wall, 1), "cpu_seconds": round(cpu, 1),
                          "realizations": o["stats"]["realizations"],
                          "computed": o["stats"]["computed"],
                          "target_seconds": STUDY_TARGET_S.get(name)}
            print(f"{name:22s} {wall:7.1f} s wall {cpu:7.1f} s CPU  "
                  f"{o['stats']['realizations']:6d} realizations", flush=True)
        write_outlook(out, None)
        wall, cpu = time.perf_counter() - t_all, _cpu_seconds() - c_all
    load1 = load_average()
    for name, row in rows.items():       # (building the --full task lists is not timed)
        study = get(name)
        quick, full = _cost(study, "quick"), _cost(study, "full")
        est = row["cpu_seconds"] / quick * full / args.jobs if quick else float("nan")
        row.update(cost_quick=quick, cost_full=full, full_wall_seconds_estimate=round(est))
        print(f"{name:22s} --full ≈ {est / 3600:.2f} h wall on {args.jobs} jobs (estimate)")
    doc = {
        "command": f"delay-vicsek explore all --quick --jobs {args.jobs} (empty cache)",
        "seconds": round(wall, 1), "cpu_seconds": round(cpu, 1),
        "target_seconds": TOTAL_TARGET_S, "meets_target": wall <= TOTAL_TARGET_S,
        "studies": rows,
        "studies_over_target": [n for n, r in rows.items()
                                if r["target_seconds"] and r["seconds"] > r["target_seconds"]],
        "full_estimate_note": "CPU per cost unit at --quick x cost at --full / jobs (a lower "
                              "bound: the cost model counts particle-steps, and full sizes "
                              "reach dearer steps; measured full runs took 1.2-3.4x it)",
        "load_average_before": [round(x, 2) for x in load0],
        "load_average_after": [round(x, 2) for x in load1],
        "machine": machine(), "jobs": args.jobs, "python": platform.python_version(),
        "code_version": code_version(),
    }
    print(f"all: {wall:.1f} s wall ({'meets' if doc['meets_target'] else 'misses'} the "
          f"{TOTAL_TARGET_S} s target), {cpu:.1f} s CPU; load {load0} -> {load1}")
    if not args.no_write:
        write_results(os.path.basename(RESULTS), doc)
    else:
        print(json.dumps(doc, indent=1, ensure_ascii=False))
    return 0


if __name__ == "__main__":
    sys.exit(main())
