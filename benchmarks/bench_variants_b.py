"""The topological and inertial spin variants at N = 10⁴, periodic, ρ0 = 4, v0 = 0.5, τ = 5, one
thread (targets: topological k = 7 ≤ 300 ns per particle-step; inertial spin ≤ 1.5x the Vicsek
step with the same neighbour search).

1. **Topological step**: ``Simulation.step`` of the Vicsek model with ``neighbours=topological``
   (k = 7, η = 0.1, polarized start), ns per particle-step; and the k-nearest neighbour sums
   alone (``topological_sums_into`` on the run's own delayed state).
2. **Inertial spin vs Vicsek, same neighbour search**: ``Simulation.step`` of
   ``dynamics=inertial_spin`` (T = 0.01, dt = 0.1, χ = J = η_f = 1) and of the Vicsek model on
   the same composed path (``delay_distribution=uniform`` on [5, 5]: the metric SIMD sums into
   the ring of past sums, bit for bit the paper's trajectory), both from the same seed, in
   alternating rounds of one step (300 rounds: on a loaded machine the best rounds are the
   ones that ran undisturbed); the figure is the median of the per-round ratios (and the ratio
   of the best rounds). Also against the paper's fused step (τ = 5), the fastest Vicsek
   step there is. The same comparison with topological neighbours (k = 7) for both dynamics.

The machine is shared: figures are best-of / medians over alternating rounds, and the load
average is recorded.

    python benchmarks/bench_variants_b.py [--quick]

Writes benchmarks/results/variants_b.json (not with --quick).
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import time

import numpy as np

from _record import load_average, write_results

HERE = os.path.dirname(os.path.abspath(__file__))


def _sim(n, **kw):
    from delay_vicsek_ros import Simulation, make_params
    base = dict(n_particles=n, boundary="periodic", init="uniform", density=4.0, speed=0.5,
                noise=0.1, delay=5, seed=1, steps=0)
    return Simulation(make_params(base | kw))


def _neighbours(sim) -> float:
    from delay_vicsek_ros.engine.neighbours.metric_simd import neighbour_counts_cells
    p = sim.params
    n = p.n_particles
    return float(np.mean(neighbour_counts_cells(np.ascontiguousarray(sim.state.positions),
                                                p.radius, p.box_length, True, max(4 * n, 64))))


def alternate(sims: dict, rounds: int, steps: int, warm: int) -> dict:
    """Alternating rounds of ``steps`` steps per simulation: per-round times (s)."""
    for s in sims.values():
        s.advance(warm)
    times = {k: [] for k in sims}
    for _ in range(rounds):
        for k, s in sims.items():
            t0 = time.perf_counter()
            for _ in range(steps):
                s.step()
            times[k].append((time.perf_counter() - t0) / steps)
    return times


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="N = 2000, few rounds, no JSON")
    args = ap.parse_args()
    n = 2000 if args.quick else 10_000
    rounds, steps = (5, 2) if args.quick else (300, 1)
    load0 = load_average()

    sims = {
        "paper_fused": _sim(n),
        "vicsek_metric": _sim(n, delay=0, delay_distribution="uniform", delay_min=5,
                              delay_max=5),
        "ism_metric": _sim(n, noise=0.0, dynamics="inertial_spin", temperature=0.01),
        "vicsek_topological": _sim(n, neighbours="topological", n_nearest=7),
        "ism_topological": _sim(n, noise=0.0, neighbours="topological", n_nearest=7,
                                dynamics="inertial_spin", temperature=0.01),
    }
    times = alternate(sims, rounds, steps, warm=3)
    per = {k: np.asarray(v) / n * 1e9 for k, v in times.items()}   # ns per particle-step

    def ratio(a, b):
        r = per[a] / per[b]
        return {"median_of_round_ratios": float(np.median(r)),
                "best_over_best": float(per[a].min() / per[b].min())}

    # the k-nearest sums alone, on the topological run's own delayed state
    from delay_vicsek_ros.engine.neighbours.topological import (TopologicalWorkspace,
                                                                topological_sums_into)
    st = sims["vicsek_topological"].state
    pos, head = st.delayed(0)
    pos, head = np.ascontiguousarray(pos), np.ascontiguousarray(head)
    L = sims["vicsek_topological"].params.box_length
    work = TopologicalWorkspace.allocate(n, 7)
    out = np.empty((n, 2))
    topological_sums_into(pos, head, 7, L, True, work, out)
    sums = []
    for _ in range(max(rounds // 5, 5)):
        t0 = time.perf_counter()
        topological_sums_into(pos, head, 7, L, True, work, out)
        sums.append((time.perf_counter() - t0) / n * 1e9)

    res = {
        "N": n, "rounds": rounds, "steps_per_round": steps,
        "ns_per_particle_step": {k: {"best": float(v.min()), "median": float(np.median(v))}
                                 for k, v in per.items()},
        "topological_sums_only_ns": {"best": float(min(sums)), "median": float(np.median(sums))},
        "ratios": {
            "ism_metric / vicsek_metric (same composed path and neighbour search)":
                ratio("ism_metric", "vicsek_metric"),
            "ism_metric / paper_fused": ratio("ism_metric", "paper_fused"),
            "ism_topological / vicsek_topological": ratio("ism_topological",
                                                          "vicsek_topological"),
            "vicsek_topological / paper_fused": ratio("vicsek_topological", "paper_fused"),
        },
        "mean_metric_neighbours_at_end": {k: _neighbours(s) for k, s in sims.items()},
        "targets": {"topological k=7 ns per particle-step": 300,
                    "ism / vicsek same neighbour search": 1.5},
        "load_average_before": load0, "load_average_after": load_average(),
        "machine": platform.processor() or platform.machine(), "cpus": os.cpu_count(),
    }
    print(json.dumps(res, indent=1))
    if not args.quick:
        print("wrote", write_results("variants_b.json", res))


if __name__ == "__main__":
    main()
