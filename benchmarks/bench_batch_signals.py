"""Batch runs to bags: wall time of ``batch.record_run`` per case, this tree.

A batch run holds SIGINT/SIGTERM during every bag write (``msg_tools.signals``: four
``signal.signal`` calls per write) and computes the frames in a worker thread where a frame is
large (the kernel releases the GIL, so Ctrl-C stops even one long kernel call); both cost a little
per frame, which shows most with many small frames. Each case is run once to warm up (compiles),
then ``--rounds`` times, the cases alternating; prints the best and median seconds and µs per
frame and writes benchmarks/results/batch_signals.json with the machine.

    python benchmarks/bench_batch_signals.py [--rounds 5]

Against a git revision: ``python benchmarks/compare.py --rev REV bench_batch_signals.py``.
"""
from __future__ import annotations

import argparse
import itertools
import os
import statistics
import tempfile
import time

from _record import write_results

#: (name, overrides): many small frames (the per-write cost shows most) to few large ones
CASES = [
    ("N=30, 5000 frames", {"n_particles": 30, "steps": 5000}),
    ("N=1000, 2000 frames", {"n_particles": 1000, "steps": 2000, "boundary": "periodic",
                             "init": "uniform", "noise": 0.1}),
    ("N=10000, 200 frames", {"n_particles": 10000, "steps": 200, "boundary": "periodic",
                             "init": "uniform", "noise": 0.1}),
    # frames computed in the worker thread (record_every * N^2 >= batch.WORKER_PAIRS)
    ("N=40000, 60 frames", {"n_particles": 40000, "steps": 60, "boundary": "periodic",
                            "init": "uniform", "noise": 0.1}),
]

def main() -> None:
    from delay_vicsek_ros import load_config
    from delay_vicsek_ros.batch import record_run

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=5)
    args = ap.parse_args()
    params = {name: load_config("noise_decay", overrides) for name, overrides in CASES}
    times: dict[str, list[float]] = {name: [] for name in params}
    bags = itertools.count()
    with tempfile.TemporaryDirectory() as tmp:
        for p in params.values():
            record_run(p, os.path.join(tmp, f"bag{next(bags)}"))
        for _ in range(args.rounds):
            for name, p in params.items():
                t0 = time.perf_counter()
                record_run(p, os.path.join(tmp, f"bag{next(bags)}"))
                times[name].append(time.perf_counter() - t0)
    results = []
    for name, overrides in CASES:
        t = times[name]
        frames = params[name].steps // params[name].record_every + 1
        row = {"case": name, "overrides": overrides, "best_s": round(min(t), 4),
               "median_s": round(statistics.median(t), 4),
               "best_us_per_frame": round(min(t) / frames * 1e6, 1)}
        results.append(row)
        print(f"{name:22s} best {row['best_s']:.3f} s (median {row['median_s']:.3f} s), "
              f"{row['best_us_per_frame']} µs per frame", flush=True)
    doc = {"benchmark": "batch.record_run wall time per case (interrupt-safe writes, worker "
                        "thread for large frames)", "date": time.strftime("%Y-%m-%d %H:%M"),
           "rounds": args.rounds, "cases": results}
    print("wrote", write_results("batch_signals.json", doc))


if __name__ == "__main__":
    main()
