"""Growth of the cost per particle from N = 10⁴ to 10⁶: this tree against a revision, same rounds.

The setup of benchmarks/bench_large.py (periodic, ρ0 = 4, τ = 5, η = 0.1, v0 = 0.5, uniform
positions, polarized start, as a ``Simulation`` chooses: storage in public order at 10⁴, cell
order at 10⁶), in fresh processes (REV's code exported with ``git archive``): a process builds
one flock, advances it by 50 steps (compiles, first re-sort), then times ``ROUNDS`` stretches
of 50 steps, from step 50 to 50 + 50·ROUNDS, at both sizes. The cost of a step depends on the
state: from the uniform start the flock clusters (at 10⁴ the mean number of neighbours grows from
12.8 at step 50 to 14.5 at step 250 and 18 at step 1850; at 10⁶ it is the same at the same step),
so both sizes are timed over the same steps. At 10⁴ each stretch is stepped 100 times from a
fork of the flock at its start (the same 5·10⁷ particle-steps, ≈ 1.5–2 s, as one stretch at
10⁶: the same statistic; advances of 60 ms against 2 s would fall into the machine's quiet
moments more often). Each process reports the median and the best of its stretches; each round
runs, per tree, a process at
10⁴ then one at 10⁶ (one size per process: a flock of 10⁶ stepped in the same process slows the
small one's next steps), the order of the trees alternating from round to round, and its growth
is their ratio. The shared machine's speed changes by
the minute, more than the change measured, so what counts are the ratios inside a round (growth;
this tree / REV). Also the growth of the best advances (the least disturbed of all processes
at each size). Prints them and writes benchmarks/results/large_vs_previous.json (or ``--out``,
a file name in benchmarks/results).

    python benchmarks/bench_large_vs_previous.py [--rev 8b4b13b] [--rounds 5]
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

from _previous import export_tree, short_rev
from _record import load_average, write_results

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
ROUNDS = 9

CHILD = r"""
import json, sys
import numpy as np
from delay_vicsek_ros import Simulation, make_params
n, rounds = int(sys.argv[1]), int(sys.argv[2])
sys.path.insert(0, sys.argv[3])             # this tree's benchmarks/, whatever the tree timed
from _stretch import timed_stretch
p = make_params(n_particles=n, delay=5, noise=0.1, speed=0.5, boundary="periodic", density=4.0,
                init="uniform", initial_headings="aligned", seed=1)
sim = Simulation(p)
sim.advance(50)
steps, reps = 50, max(1, 1_000_000 // n)   # each stretch 5e7 particle-steps at every size
times = []
for _ in range(rounds):
    total, sim = timed_stretch(sim, steps, reps)
    times.append(total / (reps * steps * n) * 1e9)
print(json.dumps({"ns": float(np.median(times)), "best": float(np.min(times)),
                  "resort_every": sim.resort_every}))
"""


def _run(tree: str, n: int) -> dict:
    """ns per particle-step of one fresh process: the median and the best of its advances."""
    env = dict(os.environ, PYTHONPATH=tree)
    res = subprocess.run([sys.executable, "-c", CHILD, str(n), str(ROUNDS), HERE], cwd=tree,
                         env=env, capture_output=True, text=True, check=True, timeout=1800)
    return json.loads(res.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rev", default="8b4b13b", help="git revision to compare with")
    ap.add_argument("--rounds", type=int, default=5, help="process pairs")
    ap.add_argument("--out", default="large_vs_previous.json", help="file in benchmarks/results")
    args = ap.parse_args()
    rev = short_rev(args.rev)
    doc = {"benchmark": "ns per particle-step at N = 1e4 and 1e6 (periodic, rho0=4, tau=5, "
                        "eta=0.1, v0=0.5, polarized start, as a Simulation chooses), this tree "
                        f"vs {rev}: per round and tree a fresh process at 1e4 then one at 1e6 "
                        f"(median of {ROUNDS} stretches of 50 steps from step 50 on, 5e7 "
                        "particle-steps each); growth = their ratio",
           "date": time.strftime("%Y-%m-%d %H:%M"), "rev": rev, "rounds": args.rounds,
           "load_average_before": load_average()}
    rows = {"previous": [], "current": []}
    with tempfile.TemporaryDirectory() as tmp:
        old = export_tree(args.rev, os.path.join(tmp, "old"))
        trees = (("previous", old), ("current", ROOT))
        for k in range(args.rounds):
            # the order of the trees alternates: a process right after a flock of 10⁶ exits
            # can be slowed (the kernel reclaims and compacts its memory)
            for name, tree in trees[::1 - 2 * (k % 2)]:
                small, large = _run(tree, 10_000), _run(tree, 1_000_000)
                r = {"1e4": small["ns"], "1e6": large["ns"], "best_1e4": small["best"],
                     "best_1e6": large["best"]}
                r["growth"] = r["1e6"] / r["1e4"]
                rows[name].append(r)
                print(f"round {k + 1} {name:8s}: 1e4 {r['1e4']:.1f} ns, 1e6 {r['1e6']:.1f} ns, "
                      f"growth {r['growth']:.3f}x", flush=True)
    for name, rs in rows.items():
        doc[name] = {"growth_median": round(statistics.median(r["growth"] for r in rs), 3),
                     "growth_rounds": [round(r["growth"], 3) for r in rs],
                     "ns_1e4_rounds": [round(r["1e4"], 1) for r in rs],
                     "ns_1e6_rounds": [round(r["1e6"], 1) for r in rs],
                     # the best advance of all processes at each size: the cost with the least
                     # disturbance from other processes on the shared machine
                     "best_1e4": round(min(r["best_1e4"] for r in rs), 1),
                     "best_1e6": round(min(r["best_1e6"] for r in rs), 1)}
        doc[name]["growth_of_bests"] = round(doc[name]["best_1e6"] / doc[name]["best_1e4"], 3)
    ratio = statistics.median(c["1e6"] / p["1e6"] for p, c in zip(rows["previous"],
                                                                 rows["current"]))
    ratio4 = statistics.median(c["1e4"] / p["1e4"] for p, c in zip(rows["previous"],
                                                                  rows["current"]))
    doc["current_over_previous_1e6_median"] = round(ratio, 3)
    doc["current_over_previous_1e4_median"] = round(ratio4, 3)
    doc["load_average_after"] = load_average()
    print(f"growth 1e4 -> 1e6: {rev} {doc['previous']['growth_median']}x, this tree "
          f"{doc['current']['growth_median']}x (medians over {args.rounds} processes each); "
          f"this tree / {rev}: 1e6 {ratio:.3f}x, 1e4 {ratio4:.3f}x (medians of the round pairs); "
          f"growth of the best advances: {rev} {doc['previous']['growth_of_bests']}x "
          f"({doc['previous']['best_1e4']} -> {doc['previous']['best_1e6']} ns), this tree "
          f"{doc['current']['growth_of_bests']}x ({doc['current']['best_1e4']} -> "
          f"{doc['current']['best_1e6']} ns); "
          f"load "
          f"{doc['load_average_before']} -> {doc['load_average_after']}")
    write_results(args.out, doc)


if __name__ == "__main__":
    main()
