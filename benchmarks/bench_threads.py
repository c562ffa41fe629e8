"""One flock on 2 threads against 1 (the ``threads`` parameter), ratios measured in one run.

For each case two simulations from the same seed, ``threads=1`` and ``threads=2``, are warmed
up and then stepped in alternating rounds (``advance(steps)`` each); a round's ratio is the
one-thread time over the two-thread time, the figure the median of the round ratios (and the
ratio of the best rounds). At the end the two states are compared byte for byte.

Cases (periodic box, ρ0 = 4, v0 = 0.5, τ = 5, polarized start):

* ``paper``: the paper's fused path in the public order (``resort_every=0``), N = 10⁴, 10⁵, 10⁶;
* ``large``: the large-flock path as a ``Simulation`` chooses it (cell-order storage, the
  window of columns), N = 10⁵, 10⁶;
* ``topological``: k = 7 nearest neighbours (η = 0.1), N = 10⁴;
* ``inertial_spin``: the inertial spin model (T = 0.01, dt = 0.1) with the metric sums,
  N = 10⁶ (a variant with metric neighbours runs on one thread per 10⁵ particles:
  ``threaded.MIN_PARTICLES_PER_THREAD_METRIC_VARIANT``);
* ``particle_delays``: per-particle delays uniform on [0, 10], N = 10⁶.

Then, for each case, the **ceiling** the machine itself sets (``--no-ceiling`` skips it): three
worker processes, each with a one-thread flock of the case's parameters (same density) — one of N
particles, two of N/2 — and in alternating rounds the whole flock is stepped alone, then the two
halves at once (released together, timed until both are done). The halves are a perfect split:
half the particles on each core, no barrier, no shared work, nothing the partition adds; their
speed-up, t(N alone) / t(two halves at once), is what the two cores give one flock's work on this
machine at this moment (memory bandwidth, caches and the VM's scheduling included), the bound a
threaded step is measured against.

Then the **idle effect**: a process that loaded the engine and stepped a flock on 2 threads
sleeps for 2 s; its CPU time over the sleep is recorded (a spinning pool would use ≈ 1 s per
worker per second), and a one-thread process's step rate is measured with that idle process
beside it and without, in alternating rounds.

The targets (2 cores, nothing else running): ≥ 1.8× at 10⁵ and 10⁶ (paper and large), ≥ 1.6×
topological and inertial spin, ≥ 1.5× at 10⁴. The machine's load is recorded with the figures.

    python benchmarks/bench_threads.py [--rounds R] [--quick] [--cases LIST] [--no-ceiling]
                                       [--out F]

Writes benchmarks/results/threads.json, with the machine (CPU model, vector width) and the
load (``--quick``: fewer rounds, nothing written).
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import time

import numpy as np

from _record import load_average, machine, write_results

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)

#: (name, N, steps per round, extra parameters, Simulation options)
CASES = [
    ("paper", 10_000, 40, {}, {"resort_every": 0}),
    ("paper", 100_000, 6, {}, {"resort_every": 0}),
    ("paper", 1_000_000, 1, {}, {"resort_every": 0}),
    ("large", 100_000, 6, {}, {}),
    ("large", 1_000_000, 1, {}, {}),
    ("topological", 10_000, 8, {"neighbours": "topological"}, {}),
    ("inertial_spin", 1_000_000, 1, {"dynamics": "inertial_spin", "noise": 0.0,
                                     "temperature": 0.01}, {}),
    ("particle_delays", 1_000_000, 1, {"delay_distribution": "uniform", "delay": 0,
                                       "delay_min": 0, "delay_max": 10}, {}),
]


#: the parameters every case shares (with n_particles, seed, threads and the case's own)
BASE = dict(boundary="periodic", init="uniform", density=4.0, speed=0.5, noise=0.1, delay=5,
            steps=0)


def _sim(n, threads, extra, opts):
    from delay_vicsek_ros import Simulation, make_params
    return Simulation(make_params(BASE | dict(n_particles=n, seed=1, threads=threads) | extra),
                      **opts)


def _state_bytes(sim) -> bytes:
    st = sim.state
    parts = [st.positions_history, st.headings_history]
    if sim.model is not None and hasattr(sim.model.dynamics, "spins"):
        parts.append(sim.model.dynamics.spins)
    return b"".join(np.ascontiguousarray(a).tobytes() for a in parts)


def _cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def measure(name, n, steps, extra, opts, rounds, warm):
    one, two = _sim(n, 1, extra, opts), _sim(n, 2, extra, opts)
    for s in (one, two):
        s.advance(warm)
    t1, t2, c1, c2 = [], [], [], []
    for r in range(rounds):
        order = (one, two) if r % 2 == 0 else (two, one)
        for s in order:
            c = _cpu()
            t = time.perf_counter()
            s.advance(steps)
            (t1 if s is one else t2).append(time.perf_counter() - t)
            (c1 if s is one else c2).append(_cpu() - c)
    ratios = [a / b for a, b in zip(t1, t2)]
    same = _state_bytes(one) == _state_bytes(two)
    out = {"case": name, "n": n, "threads_used": two.threads if two.model is None
           else (two.model.team.size if two.model.team else 1),
           "steps_per_round": steps, "rounds": rounds,
           "ns_per_particle_step_1": round(min(t1) / steps / n * 1e9, 2),
           "ns_per_particle_step_2": round(min(t2) / steps / n * 1e9, 2),
           "speedup_median_of_rounds": round(statistics.median(ratios), 3),
           "speedup_best_over_best": round(min(t1) / min(t2), 3),
           # CPU time of the process (both threads) per step, 2 threads over 1: the work the
           # split adds (the partition, the redundant sums, the barriers' system calls); a
           # loaded machine inflates the wall times, much less this
           "cpu_2_over_1": round(sum(c2) / sum(c1), 3),
           "identical_states": same}
    print(f"{name:14s} N = {n:>8d}: 1 thread {out['ns_per_particle_step_1']:7.2f} ns, "
          f"2 threads {out['ns_per_particle_step_2']:7.2f} ns (best); speed-up "
          f"{out['speedup_median_of_rounds']:.2f}x median of rounds, "
          f"{out['speedup_best_over_best']:.2f}x best/best; CPU 2/1 {out['cpu_2_over_1']:.3f}; "
          f"same bits: {same}", flush=True)
    del one, two
    return out


_IDLE = r"""
import resource, sys, time
from delay_vicsek_ros import Simulation, make_params
sim = Simulation(make_params(n_particles=20000, boundary="periodic", init="uniform",
                             noise=0.1, delay=5, threads=2))
sim.advance(20)
print("ready", sim.threads, flush=True)
r0 = resource.getrusage(resource.RUSAGE_SELF)
time.sleep(float(sys.argv[1]))
r1 = resource.getrusage(resource.RUSAGE_SELF)
print((r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime), flush=True)
sys.stdin.read()
"""


def _idle_process(sleep: float):
    env = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.Popen([sys.executable, "-c", _IDLE, str(sleep)], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True, env=env)
    threads = int(proc.stdout.readline().split()[1])
    cpu = float(proc.stdout.readline())
    return proc, threads, cpu


_WORKER = r"""
import json, sys, time
from delay_vicsek_ros import Simulation, make_params
steps = int(sys.argv[2])
sim = Simulation(make_params(json.loads(sys.argv[1])), **json.loads(sys.argv[3]))
sim.advance(int(sys.argv[4]))
print("ready", flush=True)
for _ in sys.stdin:
    t = time.perf_counter()
    sim.advance(steps)
    print(time.perf_counter() - t, flush=True)
"""


def ceiling(name, n, steps, extra, opts, rounds, warm) -> dict:
    """t(N alone) / t(two flocks of N/2 at once), each a one-thread process: the speed-up of a
    perfect split on this machine (see the module's docstring), in alternating rounds."""
    env = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))

    def spawn(size, seed):
        params = BASE | dict(n_particles=size, seed=seed, threads=1) | extra
        p = subprocess.Popen([sys.executable, "-c", _WORKER, json.dumps(params), str(steps),
                              json.dumps(opts), str(warm)],
                             stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=env)
        if p.stdout.readline().strip() != "ready":
            raise RuntimeError(f"ceiling worker for {name} N = {size} did not start")
        return p

    def release(procs) -> float:
        t = time.perf_counter()
        for p in procs:
            p.stdin.write("\n")
            p.stdin.flush()
        for p in procs:
            float(p.stdout.readline())
        return time.perf_counter() - t

    whole = [spawn(n, 1)]
    halves = [spawn(n // 2, 2), spawn(n - n // 2, 3)]
    alone, both = [], []
    try:
        for _ in range(rounds):
            alone.append(release(whole))
            both.append(release(halves))
    finally:
        for p in whole + halves:
            p.stdin.close()
            p.wait(timeout=60)
    ratios = [a / b for a, b in zip(alone, both)]
    out = {"ceiling_median_of_rounds": round(statistics.median(ratios), 3),
           "ceiling_best_over_best": round(min(alone) / min(both), 3)}
    print(f"{'':14s} ceiling (two N/2 flocks at once vs N alone, one thread each): "
          f"{out['ceiling_median_of_rounds']:.2f}x median of rounds, "
          f"{out['ceiling_best_over_best']:.2f}x best/best", flush=True)
    return out


def idle_effect(rounds: int) -> dict:
    """The idle process's CPU over a sleep, and a busy one-thread flock beside such a process
    (started anew for every round, waiting on its stdin) or alone, alternating."""
    busy = _sim(10_000, 1, {}, {"resort_every": 0})
    busy.advance(50)
    beside, alone, cpu, threads = [], [], None, 0
    for r in range(rounds):
        proc, threads, used = _idle_process(2.0 if r == 0 else 0.0)
        cpu = used if cpu is None else cpu
        try:
            t = time.perf_counter()
            busy.advance(200)
            beside.append(time.perf_counter() - t)
        finally:
            proc.stdin.close()
            proc.wait(timeout=30)
        t = time.perf_counter()
        busy.advance(200)
        alone.append(time.perf_counter() - t)
    ratios = [a / b for a, b in zip(beside, alone)]
    out = {"idle_process_threads": threads, "idle_cpu_seconds_over_2s_sleep": round(cpu, 4),
           "busy_beside_idle_over_alone_median_of_rounds": round(statistics.median(ratios), 3),
           "busy_beside_idle_over_alone_best": round(min(beside) / min(alone), 3),
           "rounds": rounds}
    print(f"idle: a {threads}-thread process used {cpu:.4f} s CPU in a 2 s sleep; a busy "
          f"one-thread flock beside it / alone: "
          f"{out['busy_beside_idle_over_alone_median_of_rounds']:.3f} (median of rounds), "
          f"{out['busy_beside_idle_over_alone_best']:.3f} (bests)", flush=True)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=12)
    ap.add_argument("--quick", action="store_true", help="4 rounds, nothing written")
    ap.add_argument("--out", default="threads.json")
    ap.add_argument("--cases", default="", help="comma-separated case names (default: all)")
    ap.add_argument("--no-ceiling", action="store_true",
                    help="skip the two half flocks in two processes (the machine's ceiling)")
    args = ap.parse_args()
    rounds = 4 if args.quick else args.rounds
    sys.path.insert(0, ROOT)
    from delay_vicsek_ros.engine.threaded import MIN_PARTICLES_PER_THREAD
    load_before = load_average()
    want = set(filter(None, args.cases.split(",")))
    rows = []
    for name, n, steps, extra, opts in CASES:
        if want and name not in want:
            continue
        row = measure(name, n, steps, extra, opts, rounds, warm=max(2, steps))
        if not args.no_ceiling:
            row |= ceiling(name, n, steps, extra, opts, rounds, warm=max(2, steps))
            row["speedup_over_ceiling"] = round(row["speedup_median_of_rounds"]
                                                / row["ceiling_median_of_rounds"], 3)
        rows.append(row)
    idle = idle_effect(max(3, rounds // 2))
    doc = {"load_before": load_before, "load_after": load_average(),
           "date": time.strftime("%Y-%m-%d %H:%M"), "rounds": rounds,
           "min_particles_per_thread": MIN_PARTICLES_PER_THREAD, "cases": rows, "idle": idle,
           "command": "python benchmarks/bench_threads.py " + " ".join(sys.argv[1:])}
    print(f"load {load_before} -> {doc['load_after']}; {machine()}")
    if not args.quick:
        print("wrote", write_results(args.out, doc))
    return 0 if all(r["identical_states"] for r in rows) else 1


if __name__ == "__main__":
    raise SystemExit(main())
