"""The k-nearest neighbour sums (topological, k = 7) and the topological step against the paper's.

Records a trajectory of consecutive states of a periodic Vicsek run with topological neighbours
(N = 10⁴, ρ0 = 4, v0 = 0.5, τ = 5, η = 0.1, polarized start: the setting of
``bench_variants_b.py``) and times the neighbour sums of every state with one workspace called
step after step as a run calls it; in the same rounds, alternating, one step of the topological
run and one step of the paper's fused metric step (a ratio that survives load; target ≤ 6 x).
Prints best and median ns per particle.

    python benchmarks/bench_topological.py [--rounds 200] [--noise 0.1] [--quick]

Writes benchmarks/results/topological.json (with --noise η other than 0.1:
topological_noise<η>.json; nothing with --quick). Against a git revision:
``python benchmarks/compare.py --rev REV bench_topological.py``.
"""
from __future__ import annotations

import argparse
import json
import time

import numpy as np
from _record import load_average, write_results


def _sim(n, noise, **kw):
    from delay_vicsek_ros import Simulation, make_params
    base = dict(n_particles=n, boundary="periodic", init="uniform", density=4.0, speed=0.5,
                noise=noise, delay=5, seed=1, steps=0)
    return Simulation(make_params(base | kw))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rounds", type=int, default=200)
    ap.add_argument("--noise", type=float, default=0.1, help="η of the recorded run")
    ap.add_argument("--quick", action="store_true", help="N = 2000, 10 rounds, no JSON")
    args = ap.parse_args()
    n, rounds = (2000, 10) if args.quick else (10_000, args.rounds)
    k = 7
    load0 = load_average()
    from delay_vicsek_ros.engine.neighbours import topological as new

    topo = _sim(n, args.noise, neighbours="topological", n_nearest=k)
    paper = _sim(n, args.noise)
    L = topo.params.box_length
    topo.advance(20)
    paper.advance(20)
    rec = _sim(n, args.noise, neighbours="topological", n_nearest=k)
    rec.advance(20)
    states = []
    for _ in range(rounds + 1):
        rec.step()
        states.append((np.ascontiguousarray(rec.state.positions),
                       np.ascontiguousarray(rec.state.headings)))
    work = new.TopologicalWorkspace.allocate(n, k)
    out = np.empty((n, 2))
    new.topological_sums_into(*states[0], k, L, True, work, out)   # compile, first call
    times = {name: [] for name in ("sums", "topological_step", "paper_fused_step")}
    for r in range(1, rounds + 1):
        t0 = time.perf_counter()
        new.topological_sums_into(*states[r], k, L, True, work, out)
        times["sums"].append((time.perf_counter() - t0) / n * 1e9)
        steps = [("topological_step", topo), ("paper_fused_step", paper)]
        for name, sim in (steps if r % 2 else steps[::-1]):
            t0 = time.perf_counter()
            sim.step()
            times[name].append((time.perf_counter() - t0) / n * 1e9)

    per = {name: np.asarray(v) for name, v in times.items()}

    def ratio(a, b):
        q = per[a] / per[b]
        return {"median_of_round_ratios": float(np.median(q)),
                "best_over_best": float(per[a].min() / per[b].min())}

    res = {
        "N": n, "k": k, "rounds": rounds, "noise": args.noise,
        "ns_per_particle": {name: {"best": float(v.min()), "median": float(np.median(v))}
                            for name, v in per.items()},
        "ratios": {"topological step / paper fused step": ratio("topological_step",
                                                                "paper_fused_step")},
        "targets": {"topological k=7 ns per particle-step": 300,
                    "quiet-machine aim ns per particle-step": 200,
                    "topological step / paper fused step": 6.0},
        "load_average_before": load0, "load_average_after": load_average(),
    }
    print(json.dumps(res, indent=1))
    if not args.quick:
        name = "topological.json" if args.noise == 0.1 else f"topological_noise{args.noise}.json"
        print("wrote", write_results(name, res))


if __name__ == "__main__":
    main()
