"""Engine benchmark: nanoseconds per particle-step of the compiled cell-list kernel.

Periodic box, ρ0 = 4, τ = 5, η = 0.1, v0 = 0.5, one thread, the homogeneous polarized start of
Sec. VI (uniform positions, all headings along +x). At N = 10⁴ the step is also broken down
into its parts (the counting sort, the SIMD pair sums, the rotations' sin/cos, the update), each
timed on the run's own delayed state of that step (fresh data every call: a kernel timed on the
same input over and over lets the branch predictor learn it and reads ~30 % fast). The cost per
particle-step is proportional to the mean number of neighbours, so it is printed too: from
*random* headings the delayed flock clusters within a few hundred steps (mean neighbour count
12.6 -> ~250 at N = 10⁴) and every step gets ~10x dearer -- that is physics, not the kernel. The brute-force numpy O(N²) reference is timed
at N = 10³ in the same run and reported as a ratio.

This machine's speed drifts by up to 1.5x between seconds, so each figure is the best of several
rounds (the median is recorded too); the rounds of the three N alternate, and the growth 10³ → 10⁵
is also given as the median of the ratios within a round.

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
from _record import write_results

HERE = os.path.dirname(os.path.abspath(__file__))


def _sim(n: int, backend: str = "cells") -> Simulation:
    params = make_params(n_particles=n, boundary="periodic", density=4.0, delay=5, noise=0.1,
                         speed=0.5, init="uniform", initial_headings="aligned", seed=1)
    sim = Simulation(params, backend=backend)
    sim.step()  # compile / warm up
    return sim


def interleaved(plan: dict[int, int], rounds: int, backend: str = "cells") -> dict[int, list]:
    """ns per particle-step of every round for each N; the rounds of the different N alternate,
    so that the machine's slow and fast phases (seconds long here) hit all N alike."""
    sims = {n: _sim(n, backend) for n in plan}
    times: dict[int, list] = {n: [] for n in plan}
    for _ in range(rounds):
        for n, steps in plan.items():
            sim = sims[n]
            t0 = time.perf_counter()
            for _ in range(steps):
                sim.step()
            times[n].append((time.perf_counter() - t0) / (steps * n) * 1e9)
    for n, sim in sims.items():
        p = sim.params
        times[n] = (times[n], float(neighbour_counts_cells(sim.state.positions, 1.0,
                                                           p.box_length, True,
                                                           max(4 * n, 1024)).mean()))
    return times


def breakdown(n: int, steps: int) -> dict:
    """ns per particle-step of the kernel's parts, each the minimum over ``steps`` steps of the
    run. The delayed state is cold in the cache when a step starts; the first sort of it is timed
    as such ("sort, cold input"), everything after it on the then warm input, the full step
    included, so that the parts add up: rest = step − sort − pair sums − rotations − update."""
    from delay_vicsek_ros.engine import kernel as k

    params = make_params(n_particles=n, boundary="periodic", density=4.0, delay=5, noise=0.1,
                         speed=0.5, init="uniform", initial_headings="aligned", seed=1)
    sim = Simulation(params)
    for _ in range(10):
        sim.step()
    L, cap = params.box_length, sim._cap
    workspace = k.make_workspace(n, cap, 1.0, L, True)[4:]   # the scratch arrays
    slot, cur, start, P, Q, G, C, S = workspace
    out_p, out_h = np.empty((n, 2)), np.empty((n, 2))
    u = np.random.default_rng(0).random(n)
    keys = ("sort, cold input", "sort", "pair sums", "rotations", "update", "step")
    parts = {key: [] for key in keys}
    for _ in range(steps):
        dpos, dhead = sim.state.delayed(params.delay)
        x0, y0, side, nx, ny = k.cell_grid(dpos, 1.0, L, True, cap)
        t = [time.perf_counter()]
        for _ in range(2):
            k.sort_into_cells(dpos, dhead, x0, y0, side, nx, ny, True, L, slot, cur, start, P)
            t.append(time.perf_counter())
        k.pair_sums_host(dpos, dhead, 1.0, L, True, cap, *workspace[:5])   # sort + pairs
        t.append(time.perf_counter())
        k.step_rotations(u, 0.1, sim.controls.driven, sim.controls.rotation, C, S)
        t.append(time.perf_counter())
        cpos, chead = sim.state.positions, sim.state.headings
        k.gather_sums(slot, Q, G)
        k.update_rotated(cpos, chead, sim.controls.driven, 0.5, L, True, out_p, out_h, G, C, S)
        t.append(time.perf_counter())
        sim.step()
        t.append(time.perf_counter())
        d = np.diff(t)
        for key, v in zip(keys, (d[0], d[1], d[2] - d[1], d[3], d[4], d[5])):
            parts[key].append(v)
    out = {key: float(np.min(v)) / n * 1e9 for key, v in parts.items()}
    out["rest: noise draw, Python"] = (out["step"] - out["sort"] - out["pair sums"]
                                       - out["rotations"] - out["update"])
    return {key: round(v, 1) for key, v in out.items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer steps (smoke run)")
    args = ap.parse_args()
    scale = 0.1 if args.quick else 1.0
    plan = {1_000: 10, 10_000: 10, 100_000: 4}     # 250, 250 and 100 steps: alike clustering
    rounds = 6 if args.quick else 25
    runs = interleaved(plan, rounds)
    rows, medians, neighbours = {}, {}, {}
    for n, (times, nb) in runs.items():
        rows[n], medians[n], neighbours[n] = float(np.min(times)), float(np.median(times)), nb
        print(f"cells  N={n:>7}: {rows[n]:8.1f} ns / particle-step (median {medians[n]:.1f}; "
              f"{nb:.1f} neighbours at the end)", flush=True)
    ratios = np.array(runs[100_000][0]) / np.array(runs[1_000][0])
    brute_times, _ = interleaved({1_000: 2}, 3, backend="brute")[1_000]
    brute = float(np.min(brute_times))
    print(f"brute  N=   1000: {brute:8.1f} ns / particle-step "
          f"({brute / rows[1000]:.0f}x the cell list at the same N)")
    from delay_vicsek_ros.engine.kernel import LANES
    parts = breakdown(10_000, max(int(40 * scale), 5))
    print(f"N = 1e4 breakdown ({LANES} SIMD lanes), ns / particle-step: "
          + "; ".join(f"{key} {v}" for key, v in parts.items()))
    growth = rows[100_000] / rows[1_000]
    print(f"growth per particle from 1e3 to 1e5: {growth:.2f}x of the best rounds, "
          f"{np.median(ratios):.2f}x median of the ratios within a round (target <= 1.3x)")
    print(f"N = 1e4: {rows[10_000]:.1f} ns (target <= 60 ns)")
    out = {
        "benchmark": "engine ns per particle-step, periodic, rho0=4, tau=5, eta=0.1, 1 thread",
        "machine": f"{platform.machine()} {os.cpu_count()} cores, {platform.python_version()}",
        "date": time.strftime("%Y-%m-%d"),
        "quick": args.quick,
        "cells_ns_per_particle_step": {str(k): round(v, 2) for k, v in rows.items()},
        "cells_ns_per_particle_step_median": {str(k): round(v, 2) for k, v in medians.items()},
        "mean_neighbours": {str(k): round(v, 2) for k, v in neighbours.items()},
        "simd_lanes": LANES,
        "breakdown_N10000_ns_per_particle_step": parts,
        "brute_ns_per_particle_step_N1000": round(brute, 1),
        "brute_over_cells_N1000": round(brute / rows[1000], 1),
        "growth_1e3_to_1e5": round(growth, 3),
        "growth_1e3_to_1e5_median_within_rounds": round(float(np.median(ratios)), 3),
        "rounds": rounds,
        "steps_per_round": {str(k): v for k, v in plan.items()},
    }
    if not args.quick:
        write_results("engine.json", out)
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
