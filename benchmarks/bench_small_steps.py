"""Per-call cost of small flocks: one step at a time through `Simulation`.

A flock of N = 30 (and 300) costs a few µs a step, much of it Python around the compiled kernel
(the State of every step, the noise draw, the accessors), so the per-step paths of the public
API are what shows it: ``iterate(steps)`` (every = 1, the nodes' and recorders' loop: one
``advance(1)`` and the ``positions``/``headings`` accessors per step) and ``step()``. After a
warm-up (compiles) each round times min(STEPS, 2·10⁶ / N) steps (at least 200) per case and
size, the cases alternating; prints ns per step (best and median over the rounds) and writes
benchmarks/results/small_steps.json (or ``--out``) with the machine.

    python benchmarks/bench_small_steps.py [--rounds 7] [--sizes 30,300]

Against a git revision: ``python benchmarks/compare.py --rev REV bench_small_steps.py``.
"""
from __future__ import annotations

import argparse
import statistics
import time

from _record import write_results

STEPS = 20_000


def _steps(n: int) -> int:
    return min(STEPS, max(200, 2_000_000 // n))


def _time(sim, case: str, steps: int) -> float:
    """ns per step of ``steps`` steps of ``case`` (iterate or step) on ``sim``."""
    t0 = time.perf_counter()
    if case == "iterate":
        for _ in sim.iterate(steps, include_initial=False):
            pass
    else:
        for _ in range(steps):
            sim.step()
    return (time.perf_counter() - t0) / steps * 1e9


def main() -> None:
    from delay_vicsek_ros import Simulation, make_params

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--sizes", default="30,300", help="comma-separated N")
    ap.add_argument("--out", default="small_steps.json", help="file name in benchmarks/results")
    args = ap.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]
    sims = {}
    for n in sizes:
        p = make_params(n_particles=n, delay=5, noise=0.1, seed=1)
        for case in ("iterate", "step"):
            sims[n, case] = sim = Simulation(p)
            for _ in sim.iterate(200):
                pass
    times = {key: [] for key in sims}
    for _ in range(args.rounds):
        for (n, case), sim in sims.items():
            times[n, case].append(_time(sim, case, _steps(n)))
    doc = {"benchmark": f"ns per step through Simulation.iterate (every=1) and step(), "
                        f"min({STEPS}, 2e6/N) steps per round, alternating",
           "date": time.strftime("%Y-%m-%d %H:%M"), "rounds": args.rounds, "results": {}}
    for (n, case), t in times.items():
        row = {"steps": _steps(n), "best": round(min(t)), "median": round(statistics.median(t))}
        doc["results"][f"N={n} {case}"] = row
        print(f"N = {n:4d} {case:8s}: {row['best']} ns/step (median {row['median']})", flush=True)
    print("wrote", write_results(args.out, doc))


if __name__ == "__main__":
    main()
