"""Engine benchmark: nanoseconds per particle-step of the compiled cell-list kernel.

Periodic box, ρ0 = 4, τ = 5, η = 0.1, v0 = 0.5, one thread, the homogeneous polarized start of
Sec. VI (uniform positions, all headings along +x). The cost per particle-step is proportional to
the mean number of neighbours, so it is printed too: from *random* headings the delayed flock
clusters within a few hundred steps (mean neighbour count 12.6 -> ~250 at N = 10⁴) and every step
gets ~10x dearer -- that is physics, not the kernel. The brute-force numpy O(N²) reference is timed
at N = 10³ in the same run and reported as a ratio.

This machine's speed drifts by up to 2x between seconds, so each figure is the best of several
rounds (the median is recorded too).

    python benchmarks/bench_engine.py [--quick]

Prints a table and writes benchmarks/results/engine.json.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import time

import numpy as np

from delay_vicsek_ros import Simulation, make_params
from delay_vicsek_ros.engine import neighbour_counts_cells

HERE = os.path.dirname(os.path.abspath(__file__))


def ns_per_particle_step(n: int, steps: int, backend: str = "cells", rounds: int = 7
                         ) -> tuple[float, float, float]:
    """(best, median) ns per particle-step over ``rounds`` rounds of ``steps`` steps, and the
    mean neighbour count."""
    params = make_params(n_particles=n, boundary="periodic", density=4.0, delay=5, noise=0.1,
                         speed=0.5, init="uniform", initial_headings="aligned", seed=1)
    sim = Simulation(params, backend=backend)
    sim.step()  # compile / warm up
    times = []
    for _ in range(rounds):
        t0 = time.perf_counter()
        for _ in range(steps):
            sim.step()
        times.append((time.perf_counter() - t0) / (steps * n) * 1e9)
    nb = neighbour_counts_cells(sim.state.positions, 1.0, params.box_length, True,
                                max(4 * n, 1024)).mean()
    return float(np.min(times)), float(np.median(times)), float(nb)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer steps (smoke run)")
    args = ap.parse_args()
    scale = 0.1 if args.quick else 1.0
    plan = [(1_000, int(300 * scale)), (10_000, int(40 * scale)), (100_000, int(6 * scale))]
    rows, medians, neighbours = {}, {}, {}
    for n, steps in plan:
        rows[n], medians[n], neighbours[n] = ns_per_particle_step(n, max(steps, 2))
        print(f"cells  N={n:>7}: {rows[n]:8.1f} ns / particle-step (median {medians[n]:.1f}; "
              f"{neighbours[n]:.1f} neighbours)", flush=True)
    brute, _, _ = ns_per_particle_step(1_000, max(int(5 * scale), 2), backend="brute", rounds=3)
    print(f"brute  N=   1000: {brute:8.1f} ns / particle-step "
          f"({brute / rows[1000]:.0f}x the cell list at the same N)")
    growth = rows[100_000] / rows[1_000]
    print(f"growth per particle from 1e3 to 1e5: {growth:.2f}x (target <= 1.3x)")
    print(f"N = 1e4: {rows[10_000]:.1f} ns (target <= 60 ns)")
    out = {
        "benchmark": "engine ns per particle-step, periodic, rho0=4, tau=5, eta=0.1, 1 thread",
        "machine": f"{platform.machine()} {os.cpu_count()} cores, {platform.python_version()}",
        "date": time.strftime("%Y-%m-%d"),
        "quick": args.quick,
        "cells_ns_per_particle_step": {str(k): round(v, 2) for k, v in rows.items()},
        "cells_ns_per_particle_step_median": {str(k): round(v, 2) for k, v in medians.items()},
        "mean_neighbours": {str(k): round(v, 2) for k, v in neighbours.items()},
        "brute_ns_per_particle_step_N1000": round(brute, 1),
        "brute_over_cells_N1000": round(brute / rows[1000], 1),
        "growth_1e3_to_1e5": round(growth, 3),
    }
    if not args.quick:
        os.makedirs(os.path.join(HERE, "results"), exist_ok=True)
        with open(os.path.join(HERE, "results", "engine.json"), "w") as fh:
            json.dump(out, fh, indent=2)
            fh.write("\n")
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
