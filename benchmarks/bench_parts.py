"""Model parts benchmark: the variants' step against the uniform-delay step, at N = 10⁴,
periodic, ρ0 = 4, η = 0.1, v0 = 0.5, one thread.

**Variants vs the uniform delay**: ``Simulation.step`` of the paper's model (τ = 5) and of the
   variants (per-particle delays uniform on [0, 10] and on [5, 5], memory kernels of mean 5,
   leader weights), all from the same seed, in alternating rounds of one step; each variant's
   figure is the median over rounds of its time / the paper path's time in that round (and the
   ratio of the best rounds). [5, 5] gives the paper path's trajectory bit for bit, so its ratio
   is the composed step's overhead alone; the others move differently, and the cost of a step
   grows with the mean number of neighbours (printed), which is physics, not the kernel.

Load is recorded (load_average) since the machine is shared.

    python benchmarks/bench_parts.py [--quick]

Writes benchmarks/results/parts.json (not with --quick). The paper's path against a git
revision: ``python benchmarks/compare.py --rev REV bench_engine.py``.
"""
from __future__ import annotations

import argparse
import os
import time

import numpy as np
from _record import load_average, write_results

HERE = os.path.dirname(os.path.abspath(__file__))


VARIANTS = {
    "paper path, uniform delay 5": {},
    "per-particle delays uniform [0, 10]": dict(delay=0, delay_distribution="uniform",
                                                delay_min=0, delay_max=10),
    "per-particle delays uniform [5, 5]": dict(delay=0, delay_distribution="uniform",
                                               delay_min=5, delay_max=5),
    "memory kernel gamma, mean 5, shape 2": dict(delay=0, memory_kernel="gamma",
                                                 kernel_mean=5.0, kernel_shape=2.0),
    "memory kernel exponential, mean 5 (recursion)": dict(delay=0, memory_kernel="exponential",
                                                          kernel_mean=5.0),
    "memory kernel erlang, mean 5, 2 stages (recursion)": dict(delay=0, memory_kernel="erlang",
                                                               kernel_mean=5.0,
                                                               kernel_shape=2.0),
    "leader weights w_L = 5, 100 bias leaders": dict(weights="leaders", leader_weight=5.0,
                                                     leader_rule="bias", n_leaders=100,
                                                     turn_angle=0.01),
}


def variants_vs_uniform(n: int, rounds: int, steps: int) -> dict:
    from delay_vicsek_ros import Simulation, make_params

    base = dict(n_particles=n, boundary="periodic", density=4.0, delay=5, noise=0.1, speed=0.5,
                init="uniform", initial_headings="aligned", seed=1)
    sims = {name: Simulation(make_params(**(base | kw))) for name, kw in VARIANTS.items()}
    for sim in sims.values():
        sim.step()                   # compile / warm up
    times = {name: [] for name in sims}
    for r in range(rounds):
        names = list(sims) if r % 2 == 0 else list(sims)[::-1]
        for name in names:
            sim = sims[name]
            t0 = time.perf_counter()
            for _ in range(steps):
                sim.step()
            times[name].append((time.perf_counter() - t0) / (steps * n) * 1e9)
    from delay_vicsek_ros.engine import neighbour_counts_cells

    ref = np.array(times["paper path, uniform delay 5"])
    out = {}
    for name, t in times.items():
        t = np.array(t)
        p = sims[name].params
        nb = neighbour_counts_cells(sims[name].state.positions, 1.0, p.box_length, True, 4 * n)
        out[name] = {"best_ns": round(float(t.min()), 1),
                     "median_ns": round(float(np.median(t)), 1),
                     "over_paper_path_median_of_round_ratios": round(float(np.median(t / ref)),
                                                                     3),
                     "over_paper_path_best_over_best": round(float(t.min() / ref.min()), 3),
                     "mean_neighbours_at_the_end": round(float(nb.mean()), 2)}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    n = 10_000
    rounds = 20 if args.quick else 300
    load0 = load_average()
    var = variants_vs_uniform(n, rounds, 1)
    for name, r in var.items():
        print(f"{name:48s} {r['best_ns']:7.1f} ns (median {r['median_ns']:7.1f}); "
              f"x{r['over_paper_path_median_of_round_ratios']} of the paper path (median of "
              f"round ratios; best/best x{r['over_paper_path_best_over_best']}); "
              f"{r['mean_neighbours_at_the_end']} neighbours", flush=True)
    out = {"benchmark": "model parts, N=1e4, periodic, rho0=4, eta=0.1, v0=0.5, 1 thread, "
                        "alternating rounds",
           "date": time.strftime("%Y-%m-%d %H:%M"), "rounds": rounds,
           "load_average_before": [round(x, 2) for x in load0],
           "load_average_after": load_average(),
           "variants": var,
           "targets": {"per-particle delays": "<= 1.5x the uniform-delay step"}}
    if not args.quick:
        write_results("parts.json", out)


if __name__ == "__main__":
    main()
