"""Cost of interrupt-safe batch runs: `batch.record_run` of this tree against a git revision.

This tree holds SIGINT/SIGTERM during every bag write (``msg_tools.signals``: four
``signal.signal`` calls per write) and computes the frames in a worker thread (the kernel
releases the GIL, so Ctrl-C stops even one long kernel call). Both cost a little per frame; this
measures how much, as the ratio of wall times in alternating rounds against REV's code (exported
with ``git archive`` into a temporary directory; each round is a fresh process per tree that runs
the case once to warm up and then times it, best of three). Writes benchmarks/results/batch_signals.json with
the machine's load average.

    python benchmarks/bench_batch_signals.py [--rev 4626fe0] [--rounds 5]
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile

from _record import load_average, write_results

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)

#: (name, overrides): many small frames (the per-write cost shows most) to few large ones
CASES = [
    ("N=30, 5000 frames", {"n_particles": 30, "steps": 5000}),
    ("N=1000, 2000 frames", {"n_particles": 1000, "steps": 2000, "boundary": "periodic",
                             "init": "uniform", "noise": 0.1}),
    ("N=10000, 200 frames", {"n_particles": 10000, "steps": 200, "boundary": "periodic",
                             "init": "uniform", "noise": 0.1}),
    # frames computed in the worker thread (record_every * N^2 >= batch.WORKER_PAIRS)
    ("N=40000, 60 frames", {"n_particles": 40000, "steps": 60, "boundary": "periodic",
                            "init": "uniform", "noise": 0.1}),
]

CHILD = r"""
import json, sys, tempfile, time, os
from delay_vicsek_ros import load_config
from delay_vicsek_ros.batch import record_run
p = load_config("noise_decay", json.loads(sys.argv[1]))
with tempfile.TemporaryDirectory() as tmp:
    record_run(p, os.path.join(tmp, "warm"))
    best = float("inf")
    for k in range(3):
        t0 = time.perf_counter()
        record_run(p, os.path.join(tmp, f"bag{k}"))
        best = min(best, time.perf_counter() - t0)
    print(best)
"""


def _time(tree: str, overrides: dict) -> float:
    env = dict(os.environ, PYTHONPATH=tree)
    out = subprocess.run([sys.executable, "-c", CHILD, json.dumps(overrides)], cwd=tree,
                         env=env, capture_output=True, text=True, check=True, timeout=600)
    return float(out.stdout.split()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rev", default="4626fe0", help="git revision to compare with")
    ap.add_argument("--rounds", type=int, default=5)
    args = ap.parse_args()
    load_before = load_average()
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        old = os.path.join(tmp, "old")
        os.mkdir(old)
        archive = subprocess.run(["git", "archive", args.rev], cwd=ROOT, capture_output=True,
                                 check=True).stdout
        subprocess.run(["tar", "-x", "-C", old], input=archive, check=True)
        for name, overrides in CASES:
            times = {"previous": [], "current": []}
            ratios = []
            for _ in range(args.rounds):
                t_old = _time(old, overrides)
                t_new = _time(ROOT, overrides)
                times["previous"].append(t_old)
                times["current"].append(t_new)
                ratios.append(t_new / t_old)
            row = {"case": name, "overrides": overrides, "seconds": times,
                   "ratio_median": statistics.median(ratios), "ratio_min": min(ratios),
                   "ratio_max": max(ratios),
                   "best_ratio": min(times["current"]) / min(times["previous"])}
            results.append(row)
            print(f"{name:22s} previous best {min(times['previous']):.3f} s, current best "
                  f"{min(times['current']):.3f} s; current/previous per round: median "
                  f"{row['ratio_median']:.3f} (range {row['ratio_min']:.3f}-"
                  f"{row['ratio_max']:.3f}), of the bests {row['best_ratio']:.3f}", flush=True)
    doc = {"benchmark": "record_run with interrupt-safe writes and a worker thread vs "
                        f"{args.rev}", "rounds": args.rounds, "cases": results,
           "loadavg_before": load_before, "loadavg_after": load_average(),
           "cpus": os.cpu_count()}
    write_results("batch_signals.json", doc)
    print(f"load average {load_before} -> {doc['loadavg_after']}; "
          "benchmarks/results/batch_signals.json")


if __name__ == "__main__":
    main()
