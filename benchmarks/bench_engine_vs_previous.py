"""The step kernel against the previous one (half shell, scalar; commit 1a87ae5), same run.

Loads the previous ``engine/kernel.py`` from git history (``git show REV:...``) as a separate,
uncached module (the current kernel is the package's, whose parts live in several modules), and
advances the same periodic flock (ρ0 = 4, τ = 5, η = 0.1, v0 = 0.5, polarized
start, same noise draws) with both kernels in alternating rounds. Prints best and median ns per
particle-step, the per-round ratio, and how far the two trajectories drift apart (summation order
only), and writes benchmarks/results/engine_vs_previous.json.

    python benchmarks/bench_engine_vs_previous.py [--rev 1a87ae5] [--quick]
"""
from __future__ import annotations

import argparse
import os
import tempfile
import time

import numpy as np
from _previous import git_source, load_module, straight_ring
from _record import write_results

HERE = os.path.dirname(os.path.abspath(__file__))
KERNEL = "delay_vicsek_ros/engine/kernel.py"


def compare(old, new, n: int, rounds: int) -> dict:
    tau, depth, L = 5, 6, (n / 4.0) ** 0.5
    cap = max(4 * n, 1024)

    def state():                     # straight motion along +x before t = 0
        return straight_ring(n, tau, L)

    from delay_vicsek_ros.engine.workspace import make_workspace

    runs = {"previous": dict(st=state(), t=tau, rng=np.random.default_rng(2),
                             w=old.workspace(n, cap), sums=np.empty((n, 2))),
            "current": dict(st=state(), t=tau, rng=np.random.default_rng(2),
                            w=make_workspace(n, cap, 1.0, L, True))}
    driven, rotation, u = np.zeros(n, bool), np.zeros(n), np.empty(n)

    def steps(name: str, m: int) -> None:
        d = runs[name]
        rp, rh = d["st"]
        for _ in range(m):
            t = d["t"]
            cur, o = t % depth, (t + 1) % depth
            d["rng"].random(out=u)
            if name == "previous":     # it takes the noise angles themselves
                old.step_cells(rp[cur], rh[cur], rp[o], rh[o], (-1.0 + 2.0 * u) * 0.1, driven,
                               rotation, 0.5, 1.0, L, True, cap, rp[o], rh[o], d["sums"],
                               *d["w"])
            else:
                new.step_cells(rp[cur], rh[cur], rp[o], rh[o], u, 0.1, driven, rotation, 0.5,
                               rp[o], rh[o], d["w"])
            d["t"] = t + 1

    for name in runs:
        steps(name, 2)               # compile
    m = max(3, 100_000 // n)
    times = {name: [] for name in runs}
    for _ in range(rounds):
        for name in runs:
            t0 = time.perf_counter()
            steps(name, m)
            times[name].append((time.perf_counter() - t0) / (m * n) * 1e9)
    a, b = np.array(times["previous"]), np.array(times["current"])
    drift = float(np.abs(runs["previous"]["st"][1] - runs["current"]["st"][1]).max())
    return {"previous_best": round(float(a.min()), 1),
            "previous_median": round(float(np.median(a)), 1),
            "current_best": round(float(b.min()), 1),
            "current_median": round(float(np.median(b)), 1),
            "previous_over_current_median_of_round_ratios": round(float(np.median(a / b)), 2),
            "steps": 2 + rounds * m, "max_heading_difference": drift}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rev", default="1a87ae5", help="git revision of the previous kernel")
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    old_src = git_source(args.rev, KERNEL)
    from delay_vicsek_ros.engine import kernel as new   # (the package's, with its parts)
    out = {"benchmark": "step kernel vs the previous one, ns per particle-step, periodic, "
                        "rho0=4, tau=5, eta=0.1, 1 thread, alternating rounds",
           "previous_rev": args.rev, "date": time.strftime("%Y-%m-%d"), "results": {}}
    with tempfile.TemporaryDirectory() as tmp:
        old = load_module(old_src, "kernel_previous", tmp)
        for n in (1_000, 10_000):
            r = compare(old, new, n, 4 if args.quick else 16)
            out["results"][str(n)] = r
            print(f"N = {n:>6}: previous {r['previous_best']} ns (median {r['previous_median']}), "
                  f"current {r['current_best']} ns (median {r['current_median']}): "
                  f"{r['previous_over_current_median_of_round_ratios']}x; after {r['steps']} "
                  f"steps the headings differ by {r['max_heading_difference']:.1e}", flush=True)
    if not args.quick:
        write_results("engine_vs_previous.json", out)


if __name__ == "__main__":
    main()
