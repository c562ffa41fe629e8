"""Large flocks: ns per particle-step with the cell-order re-sort on vs off, and peak memory.

The paper's fast path on a periodic box (ρ0 = 4, τ = 5, η = 0.1, v0 = 0.5, uniform positions,
polarized start) at N = 10³ … 10⁶: Simulations of the same seed, one with
``resort_every = 0`` (storage = public order, as before), one with ``resort_every = 50`` (a
re-sort at every check) and, from N = 10⁵ on, one as a ``Simulation`` chooses (checks every 50
steps, re-sorting only where the storage lost the order of the columns), are
advanced in alternating rounds (every size and both modes in each round, so that ratios between
sizes are also measured under the same load) of 50 steps, the same steps at every size (every
round of the re-sorted run pays its re-sort; below 10⁶ a round's steps are repeated from forks of
the flock, :func:`compare`). Prints best and median ns per particle-step, the median of the
per-round ratios, the growth from N = 10⁴ to 10⁶, and the peak RSS (and virtual size) of a fresh
process
building and stepping each N (and N = 10⁷, re-sort on, a few steps), with the workspace sized from
the grid and, at N <= 10⁶, sized for the worst grid as before (``--full-workspace``), and where a
step's time goes at N = 10⁴ and 10⁶ (:func:`phases`). Records the load average. Writes
benchmarks/results/large.json.

    python benchmarks/bench_large.py [--quick] [--no-1e7] [--rounds 7] [--out large.json]
    python benchmarks/bench_large.py --phases        (only the per-phase breakdown, printed)
    python benchmarks/bench_large.py --memory N [--full-workspace]   (one child: prints RSS)
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time

import numpy as np

from _record import load_average, write_results
from _stretch import timed_stretch

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
EVERY = 50


def _params(n: int, steps: int = 1):
    from delay_vicsek_ros import make_params

    return make_params(n_particles=n, delay=5, noise=0.1, speed=0.5, boundary="periodic",
                       density=4.0, init="uniform", initial_headings="aligned", seed=1,
                       steps=steps)


def compare(sizes, rounds: int) -> dict:
    """Every (N, off/on) pair advanced once per round, all in the same rounds (the load of the
    machine changes by the minute: the growth ratios are taken per round too).

    Every size is timed over the same steps: round k steps the flock from step 50 + 50k to
    100 + 50k. (The cost of a step depends on the state: from the uniform start the flock
    clusters, and at the same step the mean number of neighbours is the same at every N —
    12.8 at step 50, 14.5 at step 250 — while 1850 steps of a small flock take it to 18.) Below
    10⁶ particles the round's stretch is stepped ``reps`` = min(100, 10⁶/N) times, each from a
    fork of the flock at the stretch's start, and timed as one (5·10⁶ particle-steps at 10³,
    5·10⁷ from 10⁴ on: about as long as the stretch of 10⁶)."""
    from delay_vicsek_ros import Simulation
    from delay_vicsek_ros.engine.cell_order import RESORT_MIN_PARTICLES

    sims, reps = {}, {}
    for n in sizes:
        p = _params(n)
        reps[n] = min(100, max(1, 1_000_000 // n))
        modes = (("off", 0), ("on", EVERY)) + ((("default", None),)
                                               if n >= RESORT_MIN_PARTICLES else ())
        for mode, every in modes:
            sims[n, mode] = sim = Simulation(p, resort_every=every)
            sim.advance(EVERY)                                       # compile, first re-sort
    times = {key: [] for key in sims}
    steps = {n: EVERY for n in sizes}
    for _ in range(rounds):
        for (n, mode), sim in sims.items():
            total, sims[n, mode] = timed_stretch(sim, EVERY, reps[n])
            times[n, mode].append(total / (reps[n] * EVERY * n) * 1e9)
    out = {}
    for n in sizes:
        a, b = np.array(times[n, "off"]), np.array(times[n, "on"])
        dh = float(np.abs(sims[n, "off"].state.headings - sims[n, "on"].state.headings).max())
        out[str(n)] = {
            "off_best": round(float(a.min()), 1), "off_median": round(float(np.median(a)), 1),
            "on_best": round(float(b.min()), 1), "on_median": round(float(np.median(b)), 1),
            "off_over_on_median_of_round_ratios": round(float(np.median(a / b)), 2),
            "steps": EVERY + rounds * steps[n], "steps_per_round": steps[n],
            "repetitions_per_round": reps[n],
            "max_heading_difference_on_vs_off": dh, "rounds_off": [round(x, 1) for x in a],
            "rounds_on": [round(x, 1) for x in b]}
        if (n, "default") in times:       # the re-sort skipped where the storage kept its order
            d = np.array(times[n, "default"])
            out[str(n)].update({
                "default_best": round(float(d.min()), 1),
                "default_median": round(float(np.median(d)), 1),
                "default_over_on_median_of_round_ratios": round(float(np.median(d / b)), 3),
                "rounds_default": [round(x, 1) for x in d]})
    return out, times


#: (N, re-sort every, steps) of the per-phase breakdown (the same steps at both sizes: the cost
#: of a step depends on how far the flock has clustered, :func:`compare`)
PHASE_RUNS = ((10_000, 0, 100), (10_000, EVERY, 100), (1_000_000, None, 100))
PHASES = ("noise draw", "re-sort (amortised)", "cell sort", "pair sums", "rotations", "gather",
          "window (sort + pair sums + gather)", "update")


def _mode(every) -> str:
    return "default" if every is None else ("on" if every else "off")


def phases(n: int, every: int | None, steps: int) -> dict:
    """Where a step's time goes: the fast path's steps replayed phase by phase from Python (the
    package's own compiled parts, each timed on its own; the pair sums redo the cell sort, whose
    time measured just before on the same data is subtracted), on the real ring progression of a
    Simulation (re-sorted every ``every`` steps, or not if 0). Checked: the replayed ring equals
    that of a Simulation advanced by the same steps, bit for bit. Returns ns per particle-step
    per phase (the median over the steps: other processes' bursts; the re-sort, once every
    ``every`` steps, as its mean) and their total.

    The two pipelines: storage = public order (``every`` = 0): numpy's draws, the pair sums into
    ``Q``, the rotations, the gather, the update (:func:`..kernel.step_cells`). Cell order: the
    draws computed in storage order (:mod:`..engine.pcg64`), from N = 10⁵ on the sort, pair sums
    and gather fused over a window of columns (:mod:`..neighbours.metric_window`: one phase,
    "window"), and the rotations inside the update (:func:`..cell_order._step`): "rotations" is
    0 there, "update" is the fused pass."""
    from delay_vicsek_ros import Simulation
    from delay_vicsek_ros.engine import cell_order as co
    from delay_vicsek_ros.engine import pcg64
    from delay_vicsek_ros.engine.dynamics.vicsek_kernel import (rotate_update, step_rotations,
                                                                update_rotated)
    from delay_vicsek_ros.engine.kernel import cell_grid
    from delay_vicsek_ros.engine.neighbours.metric_simd import (gather_sums, pair_sums_host,
                                                                sort_into_cells)
    from delay_vicsek_ros.engine.neighbours.metric_window import neighbour_sums_window_host

    p = _params(n)
    sim, ref = Simulation(p, resort_every=every), Simulation(p, resort_every=every)
    every = sim.resort_every          # (None: the default's checks)
    for s in (sim, ref):
        s.advance(EVERY)
    st, ws, o = sim.state, sim._work, sim._order
    rp, rh, depth = st.positions_history, st.headings_history, st.depth
    ctl = sim.controls
    u = np.empty(n)
    window = n >= co.WINDOW_MIN_PARTICLES
    spent = {k: [] for k in PHASES}

    def timed(name, fn, *args):
        t0 = time.perf_counter()
        fn(*args)
        dt = time.perf_counter() - t0
        spent[name].append(dt)
        return dt

    t0, warm = st.step, 10          # (the first calls load the compiled parts: not timed)
    for t in range(t0, t0 + warm + steps):
        if t == t0 + warm:
            spent = {k: [] for k in PHASES}
        c, d = t % depth, (t + 1) % depth
        dp, dh = rp[d], rh[d]
        x0, y0, side, nx, ny = cell_grid(dp, ws.radius, ws.box, ws.periodic, ws.cap)
        if o is None:
            timed("noise draw", sim._noise_rng.random, None, np.float64, u)
            sort = timed("cell sort", sort_into_cells, dp, dh, x0, y0, side, nx, ny,
                         ws.periodic, ws.box, ws.slot, ws.cur, ws.start, ws.rows)
            timed("pair sums", pair_sums_host, dp, dh, ws.radius, ws.box, ws.periodic,
                  ws.cap, ws.slot, ws.cur, ws.start, ws.rows, ws.row_sums)
            spent["pair sums"][-1] -= sort
            timed("rotations", step_rotations, u, sim.noise_amplitude, ctl.driven, ctl.rotation,
                  ws.cos, ws.sin)
            timed("gather", gather_sums, ws.slot, ws.row_sums, ws.sums)
            timed("update", update_rotated, rp[c], rh[c], ctl.driven, p.speed, ws.box, ws.periodic,
                  dp, dh, ws.sums, ws.cos, ws.sin)
            continue
        if t % every == 0:
            done = []
            timed("re-sort (amortised)", lambda: done.append(
                co.resort_storage(rp, rh, c, ws, o.order, o.perm, o.tmp, o.far)))
            if done[0] == 0:             # (-1: skipped, the storage kept the columns' order)
                co.controls_to_storage(o.order, ctl.driven, ctl.rotation, o.driven, o.rotation)
            x0, y0, side, nx, ny = cell_grid(dp, ws.radius, ws.box, ws.periodic, ws.cap)
        s_int, j = pcg64.state_of(sim._noise_rng)[0], o.jumps
        timed("noise draw", pcg64.draws, o.order, j.low, j.high, j.bases,
              np.uint64(s_int & 0xFFFFFFFFFFFFFFFF), np.uint64(s_int >> 64), o.noise)
        sim._noise_rng.bit_generator.advance(n)
        spent["rotations"].append(0.0)
        if window:
            timed("window (sort + pair sums + gather)", neighbour_sums_window_host, dp, dh,
                  ws.radius, ws.box, ws.periodic, ws.cap, ws.slot, ws.cur, ws.start, ws.rows,
                  ws.row_sums, ws.sums, o.perm)
        else:
            sort = timed("cell sort", sort_into_cells, dp, dh, x0, y0, side, nx, ny,
                         ws.periodic, ws.box, ws.slot, ws.cur, ws.start, ws.rows)
            timed("pair sums", pair_sums_host, dp, dh, ws.radius, ws.box, ws.periodic, ws.cap,
                  ws.slot, ws.cur, ws.start, ws.rows, ws.row_sums)
            spent["pair sums"][-1] -= sort
            timed("gather", gather_sums, ws.slot, ws.row_sums, ws.sums)
        timed("update", rotate_update, rp[c], rh[c], o.noise, sim.noise_amplitude, o.driven,
              o.rotation, p.speed, ws.box, ws.periodic, dp, dh, ws.sums)
    ref.advance(warm + steps)
    if not (np.array_equal(ref.state.positions_history, rp)
            and np.array_equal(ref.state.headings_history, rh)):
        raise RuntimeError(f"phase replay at N = {n} differs from Simulation.advance")
    per = {k: (sum(v) / steps if k.startswith("re-sort") else float(np.median(v)) if v else 0.0)
           / n * 1e9 for k, v in spent.items()}
    out = {k: round(v, 2) for k, v in per.items()}
    out["total"] = round(sum(per.values()), 2)
    return out


def _status_mib(key: str) -> float:
    """VmHWM (peak resident) or VmPeak (peak virtual) of this process, MiB (ru_maxrss would
    include the parent's peak, inherited by fork)."""
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith(key + ":"):
                return int(line.split()[1]) / 1024.0
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def memory_child(n: int, full: bool, steps: int) -> None:
    """Build and step one flock; print the peak RSS (MiB) as JSON."""
    from delay_vicsek_ros import Simulation
    from delay_vicsek_ros.engine.workspace import make_workspace

    sim = Simulation(_params(n))
    if full:   # the workspace as it was: cur/start for the worst grid of 4N cells
        p = sim.params
        sim._work = make_workspace(n, sim._cap, p.radius, p.box_length, True)
    t0 = time.perf_counter()
    sim.advance(steps)
    dt = time.perf_counter() - t0
    rss = _status_mib("VmHWM")
    print(json.dumps({"n": n, "peak_rss_mib": round(rss, 1),
                      "peak_virtual_mib": round(_status_mib("VmPeak"), 1),
                      "resort_every": sim.resort_every,
                      "workspace_cells": len(sim._work.start), "steps": steps,
                      "seconds_per_step": round(dt / steps, 2)}))


def memory(n: int, full: bool = False, steps: int = 3) -> dict:
    cmd = [sys.executable, os.path.abspath(__file__), "--memory", str(n), "--steps", str(steps)]
    if full:
        cmd.append("--full-workspace")
    res = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    if res.returncode != 0:
        return {"n": n, "error": res.stderr.strip().splitlines()[-1:]}
    return json.loads(res.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer rounds, no N = 10^6, no record")
    ap.add_argument("--no-1e7", action="store_true", help="skip the N = 10^7 memory run")
    ap.add_argument("--rounds", type=int, default=7,
                    help="rounds of the comparison (default 7; --quick: 3)")
    ap.add_argument("--out", default="large.json", help="file in benchmarks/results")
    ap.add_argument("--phases", action="store_true",
                    help="only the per-phase breakdown at N = 10^4 and 10^6 (printed, no record)")
    ap.add_argument("--memory", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--full-workspace", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--steps", type=int, default=3, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.memory:
        memory_child(args.memory, args.full_workspace, args.steps)
        return
    if args.phases:
        for n, every, steps in PHASE_RUNS:
            print(n, _mode(every), json.dumps(phases(n, every, steps)), flush=True)
        return
    sizes = (1_000, 10_000, 100_000) if args.quick else (1_000, 10_000, 100_000, 1_000_000)
    out = {"benchmark": "periodic, rho0=4, tau=5, eta=0.1, v0=0.5, polarized start, 1 thread; "
                        "ns per particle-step, cell-order re-sort off vs on (every "
                        f"{EVERY} steps), alternating rounds; peak RSS of a fresh process",
           "date": time.strftime("%Y-%m-%d %H:%M"), "load_average_before": load_average(),
           "results": {}, "memory": {}}
    if args.rounds < 1:
        ap.error(f"--rounds {args.rounds}: must be at least 1")
    out["results"], times = compare(sizes, 3 if args.quick else args.rounds)
    for n in sizes:
        r = out["results"][str(n)]
        print(f"N = {n:>8}: off {r['off_best']} ns (median {r['off_median']}), on "
              f"{r['on_best']} ns (median {r['on_median']}): off/on "
              f"{r['off_over_on_median_of_round_ratios']}x; max |dh| on vs off after "
              f"{r['steps']} steps {r['max_heading_difference_on_vs_off']:.1e}", flush=True)
    res = out["results"]
    if "1000000" in res:
        # off / on: both sizes so (on: a re-sort at every check); default: as a Simulation
        # chooses (off at 10^4; at 10^6 checks every 50 steps, re-sorting where needed)
        for k, lo, hi in (("off", "off", "off"), ("on", "on", "on"),
                          ("default", "off", "default")):
            g = res["1000000"][f"{hi}_median"] / res["10000"][f"{lo}_median"]
            gb = res["1000000"][f"{hi}_best"] / res["10000"][f"{lo}_best"]
            gr = float(np.median(np.array(times[1_000_000, hi]) / np.array(times[10_000, lo])))
            out[f"growth_1e4_to_1e6_{k}"] = {"of_medians": round(g, 2), "of_bests": round(gb, 2),
                                             "median_of_round_ratios": round(gr, 2)}
            print(f"growth per particle 10^4 -> 10^6, re-sort {k}: {g:.2f}x (medians), "
                  f"{gb:.2f}x (bests), {gr:.2f}x (median of the per-round ratios)")
    if not args.quick:
        out["phases"] = {}
        for n, every, steps in PHASE_RUNS:
            ph = out["phases"][f"{n} {_mode(every)}"] = phases(n, every, steps)
            print(f"phases N = {n:>8} re-sort {_mode(every)}: "
                  + ", ".join(f"{k} {v}" for k, v in ph.items()), flush=True)
    for n in sizes + (() if args.no_1e7 or args.quick else (10_000_000,)):
        m = memory(n)
        out["memory"][str(n)] = m
        line = (f"peak RSS N = {n:>8}: {m.get('peak_rss_mib')} MiB (virtual "
                f"{m.get('peak_virtual_mib')} MiB)")
        if n <= 1_000_000:
            f = memory(n, full=True)
            out["memory"][f"{n}_full_workspace"] = f
            line += (f"; worst-grid workspace as before: {f.get('peak_rss_mib')} MiB (virtual "
                     f"{f.get('peak_virtual_mib')} MiB)")
        print(line, flush=True)
    out["load_average_after"] = load_average()
    if not args.quick:
        write_results(args.out, out)


if __name__ == "__main__":
    main()
