"""Per-call cost of small flocks: one step at a time through `Simulation`, this tree vs a revision.

A flock of N = 30 (and 300) costs a few µs a step, much of it Python around the compiled kernel
(the State of every step, the noise draw, the accessors), so the per-step paths of the public
API are what shows it: ``iterate(steps)`` (every = 1, the nodes' and recorders' loop: one
``advance(1)`` and the ``positions``/``headings`` accessors per step) and ``step()``. Each round
runs one fresh process per tree (REV's code exported with ``git archive`` into a temporary
directory), alternating; a process warms up (compiles) and then reports the best of five runs
of min(STEPS, 2·10⁶ / N) steps (at least 200) per case. Prints ns per step (best and median over
the rounds) and the median of the per-round ratios, and writes benchmarks/results/small_steps.json
(or ``--out``) with the load average.

    python benchmarks/bench_small_steps.py [--rev 4626fe0] [--rounds 7] [--sizes 30,300]
    python benchmarks/bench_small_steps.py --rev main --sizes 1000,10000 --out small_steps_vs_main.json
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

from _previous import export_tree
from _record import load_average, write_results

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
STEPS = 20_000

CHILD = r"""
import json, sys, time
from delay_vicsek_ros import Simulation, make_params
n, steps = int(sys.argv[1]), int(sys.argv[2])
p = make_params(n_particles=n, delay=5, noise=0.1, seed=1)
out = {}
for case in ("iterate", "step"):
    sim = Simulation(p)
    for _ in sim.iterate(200):
        pass
    best = float("inf")
    for _ in range(5):
        t0 = time.perf_counter()
        if case == "iterate":
            for s, pos, head in sim.iterate(steps, include_initial=False):
                pass
        else:
            for _ in range(steps):
                sim.step()
        best = min(best, time.perf_counter() - t0)
    out[case] = best / steps * 1e9
print(json.dumps(out))
"""


def _steps(n: int) -> int:
    return min(STEPS, max(200, 2_000_000 // n))


def _time(tree: str, n: int) -> dict:
    env = dict(os.environ, PYTHONPATH=tree)
    res = subprocess.run([sys.executable, "-c", CHILD, str(n), str(_steps(n))], cwd=tree, env=env,
                         capture_output=True, text=True, check=True, timeout=900)
    return json.loads(res.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rev", default="4626fe0", help="git revision to compare with")
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--sizes", default="30,300", help="comma-separated N")
    ap.add_argument("--out", default="small_steps.json", help="file name in benchmarks/results")
    args = ap.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]
    doc = {"benchmark": f"ns per step through Simulation.iterate (every=1) and step(), this tree "
                        f"vs {args.rev}, fresh process per tree and round (best of 5 x "
                        f"min({STEPS}, 2e6/N) steps), alternating rounds",
           "date": time.strftime("%Y-%m-%d %H:%M"), "rev": args.rev, "rounds": args.rounds,
           "load_average_before": load_average(), "results": {}}
    with tempfile.TemporaryDirectory() as tmp:
        old = export_tree(args.rev, os.path.join(tmp, "old"))
        for n in sizes:
            rounds = {"previous": [], "current": []}
            for _ in range(args.rounds):
                rounds["previous"].append(_time(old, n))
                rounds["current"].append(_time(ROOT, n))
            for case in ("iterate", "step"):
                a = [r[case] for r in rounds["previous"]]
                b = [r[case] for r in rounds["current"]]
                ratio = statistics.median(y / x for x, y in zip(a, b))
                row = {"steps": _steps(n), "previous_best": round(min(a)), "previous_median": round(statistics.median(a)),
                       "current_best": round(min(b)), "current_median": round(statistics.median(b)),
                       "current_over_previous_median_of_round_ratios": round(ratio, 3),
                       "rounds_previous": [round(x) for x in a],
                       "rounds_current": [round(x) for x in b]}
                doc["results"][f"N={n} {case}"] = row
                print(f"N = {n:4d} {case:8s}: {args.rev} {row['previous_best']} ns/step (median "
                      f"{row['previous_median']}), this tree {row['current_best']} (median "
                      f"{row['current_median']}); this/{args.rev} per round: median {ratio:.3f}",
                      flush=True)
    doc["load_average_after"] = load_average()
    write_results(args.out, doc)
    print(f"load average {doc['load_average_before']} -> {doc['load_average_after']}; "
          f"benchmarks/results/{args.out}")


if __name__ == "__main__":
    main()
