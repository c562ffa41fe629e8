"""The inertial spin step against the previous one (commit 4ca749d), same run (issue 10: the
inertial spin model ≤ 1.5x the Vicsek step with the same neighbour search).

Loads the previous ``engine/dynamics/inertial_spin.py`` from git history (``git show
REV:...``, without its registration, uncached) as a sibling module of the current one, and
times, in alternating rounds on the same arrays (N = 10⁴ and 10³, periodic, ρ0 = 4, v0 = 0.5,
τ = 5, T = 0.01, dt = 0.1, χ = J = η_f = 1, one thread):

1. **update**: ``inertial_spin_update`` alone, previous vs current, and the Vicsek update
   (``vicsek_update``) on the same arrays;
2. **draw**: the dynamics part's N normals, previous (numpy's ``standard_normal``) vs current,
   and the Vicsek part's N uniforms;
3. **step**: ``Simulation.step`` with the previous and the current dynamics part (the same
   seed; the two trajectories are compared bit for bit at the end) and of the Vicsek model on
   the same composed path (``delay_distribution=uniform`` on [5, 5], as bench_variants_b.py).

Figures are ns per particle, best and median of the rounds, and the median of the per-round
ratios (on a loaded machine the rounds that ran undisturbed are the best ones). The load average
is recorded.

    python benchmarks/bench_ism_vs_previous.py [--rev 4ca749d] [--quick]

Writes benchmarks/results/ism_vs_previous.json (not with --quick).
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
MODULE = "delay_vicsek_ros/engine/dynamics/inertial_spin.py"


def load_previous(rev: str, tmp: str):
    """The module at ``rev`` as ``delay_vicsek_ros.engine.dynamics._ism_previous`` (its relative
    imports resolve in the package), without the registration and numba's cache."""
    src = git_source(rev, MODULE)
    import delay_vicsek_ros.engine.dynamics  # noqa: F401  (the parent package)

    return load_module(src[:src.index("\nDYNAMICS.register(")],
                       "delay_vicsek_ros.engine.dynamics._ism_previous", tmp)


def _params(n, **kw):
    from delay_vicsek_ros import make_params
    base = dict(n_particles=n, boundary="periodic", init="uniform", density=4.0, speed=0.5,
                noise=0.1, delay=5, seed=1, steps=0)
    return make_params(base | kw)


def _sims(n, old):
    from delay_vicsek_ros import Simulation
    ism = _params(n, noise=0.0, dynamics="inertial_spin", temperature=0.01)
    sims = {"ism_previous": Simulation(ism), "ism_current": Simulation(ism),
            "vicsek": Simulation(_params(n, delay=0, delay_distribution="uniform", delay_min=5,
                                         delay_max=5))}
    sims["ism_previous"].model.dynamics = old.InertialSpinDynamics(ism, n)   # spins 0 at t = 0
    return sims


def _rounds(fns: dict, rounds: int, reps: int) -> dict:
    """Alternating rounds of ``reps`` calls of each function: per-round seconds per call."""
    for f in fns.values():
        f()
    times = {k: [] for k in fns}
    for _ in range(rounds):
        for k, f in fns.items():
            t0 = time.perf_counter()
            for _ in range(reps):
                f()
            times[k].append((time.perf_counter() - t0) / reps)
    return times


def _summary(times: dict, n: int, pairs) -> dict:
    per = {k: np.asarray(v) / n * 1e9 for k, v in times.items()}
    out = {k: {"best": round(float(v.min()), 2), "median": round(float(np.median(v)), 2)}
           for k, v in per.items()}
    for a, b in pairs:
        r = per[a] / per[b]
        out[f"{a} / {b}"] = {"median_of_round_ratios": round(float(np.median(r)), 3),
                             "best_over_best": round(float(per[a].min() / per[b].min()), 3)}
    return out


def compare(old, n: int, rounds: int) -> dict:
    from delay_vicsek_ros.engine.dynamics import inertial_spin as new
    from delay_vicsek_ros.engine.dynamics.vicsek_kernel import vicsek_update

    sims = _sims(n, old)
    for s in sims.values():
        s.advance(3)
    # 1. the updates alone, on the ISM run's own state and neighbour term
    sim = sims["ism_current"]
    st, dyn = sim.state, sim.model.dynamics
    cur = st.step % st.depth
    cp = np.ascontiguousarray(st.positions_history[cur])
    ch = np.ascontiguousarray(st.headings_history[cur])
    sums = sim.model.neighbour_term(st.step, cp, ch).copy()
    z = np.random.default_rng(5).standard_normal(n)
    u = np.random.default_rng(6).random(n)
    driven, rotation = np.zeros(n, bool), np.zeros(n)
    spins0 = dyn.spins.copy()
    spin = np.empty(n)
    C, S = np.empty(n), np.empty(n)
    op, oh = np.empty_like(cp), np.empty_like(ch)
    args = (dyn.speed, dyn.dt, dyn.inertia, dyn.coupling, dyn.decay, dyn.gain, dyn.noise_sd,
            dyn.box, dyn.periodic, C, S, op, oh)

    def update(mod):
        def f():
            spin[:] = spins0
            mod.inertial_spin_update(cp, ch, spin, sums, z, driven, rotation, *args)
        return f

    def vicsek():
        spin[:] = spins0           # (the same copy as the ISM rounds)
        vicsek_update(cp, ch, sums, u, 0.1, driven, rotation, dyn.speed, dyn.box, True, C, S,
                      op, oh)

    reps = max(1, 20_000 // n)
    upd = _rounds({"previous": update(old), "current": update(new), "vicsek": vicsek},
                  rounds, reps)
    # 2. the draws
    ism = _params(n, noise=0.0, dynamics="inertial_spin", temperature=0.01)
    d_old, d_new = old.InertialSpinDynamics(ism, n), new.InertialSpinDynamics(ism, n)
    rng = np.random.default_rng(7)
    ubuf = np.empty(n)
    drw = _rounds({"previous": lambda: d_old.draw(rng, n), "current": lambda: d_new.draw(rng, n),
                   "vicsek": lambda: rng.random(out=ubuf)}, rounds, reps)
    # 3. whole steps
    stp = _rounds({k: s.step for k, s in sims.items()}, rounds, 1)
    a, b = sims["ism_previous"], sims["ism_current"]
    same = bool(np.array_equal(a.state.positions_history, b.state.positions_history)
                and np.array_equal(a.state.headings_history, b.state.headings_history)
                and np.array_equal(a.model.dynamics.spins, b.model.dynamics.spins))
    pairs = [("previous", "current"), ("current", "vicsek"), ("previous", "vicsek")]
    return {
        "update": _summary(upd, n, pairs),
        "draw": _summary(drw, n, pairs),
        "step": _summary(stp, n, [("ism_previous", "ism_current"), ("ism_current", "vicsek"),
                                  ("ism_previous", "vicsek")]),
        "steps_compared": int(b.state.step),
        "trajectories_bit_for_bit": same,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rev", default="4ca749d", help="git revision of the previous module")
    ap.add_argument("--quick", action="store_true", help="few rounds, no JSON")
    args = ap.parse_args()
    rounds = 10 if args.quick else 200
    out = {"benchmark": "inertial spin update, draw and step vs the previous module, ns per "
                        "particle, periodic, rho0=4, tau=5, T=0.01, dt=0.1, 1 thread, "
                        "alternating rounds",
           "previous_rev": args.rev, "date": time.strftime("%Y-%m-%d"), "rounds": rounds,
           "load_average_before": load_average(), "results": {}}
    with tempfile.TemporaryDirectory() as tmp:
        old = load_previous(args.rev, tmp)
        for n in (1_000, 10_000):
            r = compare(old, n, rounds)
            out["results"][str(n)] = r
            s, u, d = r["step"], r["update"], r["draw"]
            print(f"N = {n:>6}: step ISM previous {s['ism_previous']['best']} / current "
                  f"{s['ism_current']['best']} / Vicsek {s['vicsek']['best']} ns (best); "
                  f"ISM/Vicsek {s['ism_current / vicsek']['median_of_round_ratios']} (was "
                  f"{s['ism_previous / vicsek']['median_of_round_ratios']}); update "
                  f"{u['previous']['best']} -> {u['current']['best']} ns (Vicsek "
                  f"{u['vicsek']['best']}); draw {d['previous']['best']} -> "
                  f"{d['current']['best']} ns (uniforms {d['vicsek']['best']}); "
                  f"bit for bit: {r['trajectories_bit_for_bit']}", flush=True)
    out["load_average_after"] = load_average()
    out["machine"] = platform.processor() or platform.machine()
    out["cpus"] = os.cpu_count()
    print(json.dumps(out, indent=1))
    if not args.quick:
        print("wrote", write_results("ism_vs_previous.json", out))


if __name__ == "__main__":
    main()
