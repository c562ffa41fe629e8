"""The k-nearest neighbour sums (topological, k = 7) against the previous kernel, same run.

Loads the previous ``engine/neighbours/topological.py`` from git (``git show REV:...``; default
``4ca749d``, the code before this kernel) as a separate, uncached module, records a trajectory
of consecutive states of a periodic Vicsek run with topological neighbours (N = 10⁴, ρ0 = 4, v0 = 0.5, τ = 5, η = 0.1,
polarized start: the setting of ``bench_variants_b.py``), and computes the neighbour sums of
every state with both kernels in alternating rounds, each with its own workspace called step
after step as a run calls it. Checks that both give the same neighbour lists and bit-identical
sums in every round, and prints best and median ns per particle and the per-round ratio. In
the same alternating rounds it times one step of the topological run (the current code) and
one step of the paper's fused metric step (the issue's yardstick: ≤ 6 x, a ratio that
survives load).

    python benchmarks/bench_topological.py [--rev 4ca749d] [--rounds 200] [--noise 0.1] [--quick]

Writes benchmarks/results/topological.json (with --noise η other than 0.1:
topological_noise<η>.json; nothing with --quick). Exits with status 1 if any round differs.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
import time

import numpy as np
from _previous import git_source, load_module
from _record import load_average, write_results

HERE = os.path.dirname(os.path.abspath(__file__))
MODULE = "delay_vicsek_ros/engine/neighbours/topological.py"


def load_previous(rev: str, tmp: str):
    """The kernel part of ``MODULE`` at ``rev`` (its registration and package imports cut)."""
    src = git_source(rev, MODULE).split("# " + "-" * 75 + " registration")[0]
    lines = [ln for ln in src.splitlines() if not ln.startswith("from ..")]
    return load_module("\n".join(lines), "topological_previous", tmp)


def _sim(n, noise, **kw):
    from delay_vicsek_ros import Simulation, make_params
    base = dict(n_particles=n, boundary="periodic", init="uniform", density=4.0, speed=0.5,
                noise=noise, delay=5, seed=1, steps=0)
    return Simulation(make_params(base | kw))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rev", default="4ca749d", help="git revision of the previous kernel")
    ap.add_argument("--rounds", type=int, default=200)
    ap.add_argument("--noise", type=float, default=0.1, help="η of the recorded run")
    ap.add_argument("--quick", action="store_true", help="N = 2000, 10 rounds, no JSON")
    args = ap.parse_args()
    n, rounds = (2000, 10) if args.quick else (10_000, args.rounds)
    k = 7
    load0 = load_average()
    from delay_vicsek_ros.engine.neighbours import topological as new

    with tempfile.TemporaryDirectory() as tmp:
        old = load_previous(args.rev, tmp)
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
        works = {"previous": old.TopologicalWorkspace.allocate(n, k),
                 "current": new.TopologicalWorkspace.allocate(n, k)}
        funcs = {"previous": old.topological_sums_into, "current": new.topological_sums_into}
        outs = {name: np.empty((n, 2)) for name in works}
        for name in works:                            # compile, and the first (unhinted) call
            funcs[name](*states[0], k, L, True, works[name], outs[name])
        times = {name: [] for name in ("previous", "current", "topological_step",
                                       "paper_fused_step")}
        mismatches = 0
        for r in range(1, rounds + 1):
            names = ["previous", "current"] if r % 2 else ["current", "previous"]
            for name in names:
                t0 = time.perf_counter()
                funcs[name](*states[r], k, L, True, works[name], outs[name])
                times[name].append((time.perf_counter() - t0) / n * 1e9)
            same = (np.array_equal(works["previous"].neighbours, works["current"].neighbours)
                    and np.array_equal(outs["previous"], outs["current"]))
            mismatches += 0 if same else 1
            for name, sim in (("topological_step", topo), ("paper_fused_step", paper)):
                t0 = time.perf_counter()
                sim.step()
                times[name].append((time.perf_counter() - t0) / n * 1e9)

    per = {name: np.asarray(v) for name, v in times.items()}

    def ratio(a, b):
        q = per[a] / per[b]
        return {"median_of_round_ratios": float(np.median(q)),
                "best_over_best": float(per[a].min() / per[b].min())}

    res = {
        "N": n, "k": k, "rounds": rounds, "noise": args.noise, "previous_rev": args.rev,
        "ns_per_particle": {name: {"best": float(v.min()), "median": float(np.median(v))}
                            for name, v in per.items()},
        "ratios": {"sums previous / current": ratio("previous", "current"),
                   "topological step / paper fused step": ratio("topological_step",
                                                                "paper_fused_step")},
        "rounds_with_different_results": mismatches,
        "targets": {"topological k=7 ns per particle-step": 300,
                    "quiet-machine aim ns per particle-step": 200,
                    "topological step / paper fused step": 6.0},
        "load_average_before": load0, "load_average_after": load_average(),
        "machine": platform.processor() or platform.machine(), "cpus": os.cpu_count(),
    }
    print(json.dumps(res, indent=1))
    if mismatches:
        raise SystemExit(f"{mismatches} rounds gave different neighbours or sums")
    if not args.quick:
        name = "topological.json" if args.noise == 0.1 else f"topological_noise{args.noise}.json"
        print("wrote", write_results(name, res))


if __name__ == "__main__":
    main()
