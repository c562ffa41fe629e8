"""Model parts benchmark: the paper's path against main's kernel, and the variants' step against
the uniform-delay step, at N = 10⁴, periodic, ρ0 = 4, η = 0.1, v0 = 0.5, one thread.

1. **Paper path vs main**: main's ``engine/kernel.py`` is read from git (``git show REV:...``,
   default the ``main`` branch) as a separate, uncached module, and advances the same flock
   (τ = 5, polarized start, same noise draws) as the current fused step (now composed of the
   parts' modules and taking one Workspace) in alternating rounds of one step (the load of this
   shared machine changes within milliseconds: fine alternation keeps the ratios fair). The trajectories must agree
   bit for bit; the ratio is the median of the per-round ratios.
2. **Variants vs the uniform delay**: ``Simulation.step`` of the paper's model (τ = 5) and of the
   variants (per-particle delays uniform on [0, 10] and on [5, 5], memory kernels of mean 5,
   leader weights), all from the same seed, in alternating rounds of one step; each variant's
   figure is the median over rounds of its time / the paper path's time in that round (and the
   ratio of the best rounds). [5, 5] gives the paper path's trajectory bit for bit, so its ratio
   is the composed step's overhead alone; the others move differently, and the cost of a step
   grows with the mean number of neighbours (printed), which is physics, not the kernel.

Load is recorded (load_average) since the machine is shared.

    python benchmarks/bench_parts.py [--rev main] [--quick]

Writes benchmarks/results/parts.json (not with --quick).
"""
from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time

import numpy as np
from _previous import git_source, load_module, short_rev, straight_ring
from _record import load_average, write_results

HERE = os.path.dirname(os.path.abspath(__file__))
KERNEL = "delay_vicsek_ros/engine/kernel.py"


def paper_vs_main(old, n: int, rounds: int, steps: int) -> dict:
    from delay_vicsek_ros.engine import kernel as new
    from delay_vicsek_ros.engine.workspace import make_workspace

    tau, depth, L = 5, 6, (n / 4.0) ** 0.5
    cap = max(4 * n, 64)

    def state():                     # straight motion along +x before t = 0
        return straight_ring(n, tau, L)

    runs = {"main": dict(st=state(), t=tau, rng=np.random.default_rng(2), w=old.workspace(n, cap)),
            "current": dict(st=state(), t=tau, rng=np.random.default_rng(2),
                            w=make_workspace(n, cap, 1.0, L, True))}
    driven, rotation, u = np.zeros(n, bool), np.zeros(n), np.empty(n)

    def advance(name: str, m: int) -> None:
        d = runs[name]
        rp, rh = d["st"]
        for _ in range(m):
            t = d["t"]
            cur, o = t % depth, (t + 1) % depth
            d["rng"].random(out=u)
            if name == "main":
                old.step_cells(rp[cur], rh[cur], rp[o], rh[o], u, 0.1, driven, rotation, 0.5,
                               1.0, L, True, cap, rp[o], rh[o], *d["w"])
            else:
                new.step_cells(rp[cur], rh[cur], rp[o], rh[o], u, 0.1, driven, rotation, 0.5,
                               rp[o], rh[o], d["w"])
            d["t"] = t + 1

    for name in runs:
        advance(name, 2)             # compile
    for name in runs:
        advance(name, steps)         # warm caches and pages alike
    times = {name: [] for name in runs}
    for r in range(rounds):
        order = list(runs) if r % 2 == 0 else list(runs)[::-1]
        for name in order:
            t0 = time.perf_counter()
            advance(name, steps)
            times[name].append((time.perf_counter() - t0) / (steps * n) * 1e9)
    a, b = np.array(times["main"]), np.array(times["current"])
    same = all(np.array_equal(runs["main"]["st"][k], runs["current"]["st"][k]) for k in (0, 1))
    return {"main_best_ns": round(float(a.min()), 1), "main_median_ns": round(float(np.median(a)), 1),
            "current_best_ns": round(float(b.min()), 1),
            "current_median_ns": round(float(np.median(b)), 1),
            "current_over_main_median_of_round_ratios": round(float(np.median(b / a)), 3),
            "bit_identical_trajectories": bool(same), "steps": 2 + (rounds + 1) * steps}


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
    ap.add_argument("--rev", default="main", help="git revision of main's kernel")
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    old_src, rev = git_source(args.rev, KERNEL), short_rev(args.rev)
    n = 10_000
    rounds = 20 if args.quick else 300
    load0 = load_average()
    with tempfile.TemporaryDirectory() as tmp:
        old = load_module(old_src, "kernel_main", tmp)
        paper = paper_vs_main(old, n, rounds, 1)
    print(f"paper path at N = 1e4: main {paper['main_best_ns']} ns (median "
          f"{paper['main_median_ns']}), current {paper['current_best_ns']} ns (median "
          f"{paper['current_median_ns']}); current / main = "
          f"{paper['current_over_main_median_of_round_ratios']} (median of round ratios); "
          f"bit-identical: {paper['bit_identical_trajectories']}", flush=True)
    var = variants_vs_uniform(n, rounds, 1)
    for name, r in var.items():
        print(f"{name:48s} {r['best_ns']:7.1f} ns (median {r['median_ns']:7.1f}); "
              f"x{r['over_paper_path_median_of_round_ratios']} of the paper path (median of "
              f"round ratios; best/best x{r['over_paper_path_best_over_best']}); "
              f"{r['mean_neighbours_at_the_end']} neighbours", flush=True)
    out = {"benchmark": "model parts, N=1e4, periodic, rho0=4, eta=0.1, v0=0.5, 1 thread, "
                        "alternating rounds",
           "machine": f"{platform.machine()} {os.cpu_count()} cores, {platform.python_version()}",
           "date": time.strftime("%Y-%m-%d %H:%M"), "main_rev": rev, "rounds": rounds,
           "load_average_before": [round(x, 2) for x in load0],
           "load_average_after": load_average(),
           "paper_path_vs_main": paper, "variants": var,
           "targets": {"paper path no slower than main": "current/main <= 1",
                       "per-particle delays": "<= 1.5x the uniform-delay step"}}
    if not args.quick:
        write_results("parts.json", out)


if __name__ == "__main__":
    main()
