"""Benchmark of ``delay-vicsek animate``: wall time to render a 4000-frame bag of
N = 10³ particles (``config/demo.yaml``: periodic box, ρ0 = 4, τ = 2, η = 0.1, 50 bias leaders,
4000 steps, every step recorded) to an 800x450 MP4 with the default options (arrows coloured by
heading, leaders marked, Φ/κ strip); target ≤ 2 min on this machine.

The bag is made once by a batch run in a temporary directory. Each variant is rendered
``--rounds`` times (best and median recorded); the CPU time of the process and the machine's load
average before and after are recorded, since other users of a shared machine slow the wall time
down (CPU time is what the render costs on an idle core, the encoder's own threads included).

    python benchmarks/bench_animate.py [--rounds R] [--frames T] [--variants default,rate,dot,gif]

Writes benchmarks/results/animate.json (entries of variants not run this time are kept).
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import statistics
import sys
import tempfile
import time

from _record import load_average, results_path, write_results

HERE = os.path.dirname(os.path.abspath(__file__))
RESULTS = results_path("animate.json")
sys.path.insert(0, os.path.dirname(HERE))

VARIANTS = {
    "default": ({}, ".mp4"),
    "rate": ({"color": "rate", "trail": 20}, ".mp4"),
    "dot": ({"glyph": "dot"}, ".mp4"),
    "webm": ({}, ".webm"),
    "gif": ({"stride": 10}, ".gif"),
}


def _cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=1)
    ap.add_argument("--frames", type=int, default=4000, help="steps of the bag (frames - 1)")
    ap.add_argument("--variants", default="default,rate")
    args = ap.parse_args()

    from delay_vicsek_ros import load_config
    from delay_vicsek_ros.batch import record_run
    from delay_vicsek_ros.viz.animate import AnimateOptions, animate

    names = [v for v in args.variants.split(",") if v]
    bad = [v for v in names if v not in VARIANTS]
    if bad:
        sys.exit(f"unknown variant {bad[0]!r}: expected some of {', '.join(VARIANTS)}")
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        params = load_config("demo", {"steps": args.frames})
        bag = os.path.join(tmp, "demo")
        t = time.perf_counter()
        record_run(params, bag)
        print(f"bag: N = {params.n_particles}, {args.frames + 1} frames "
              f"({time.perf_counter() - t:.1f} s to simulate and write)")
        for name in names:
            extra, suffix = VARIANTS[name]
            walls, cpus = [], []
            load_before = load_average()
            for _ in range(args.rounds):
                out = os.path.join(tmp, f"{name}{suffix}")
                c0 = _cpu()
                res = animate(bag, out, AnimateOptions(**extra), overwrite=True)
                cpus.append(_cpu() - c0)
                walls.append(res.seconds)
                size = os.path.getsize(out)
                print(f"{name:8s} {res.frames} frames {res.width}x{res.height}: "
                      f"{res.seconds:6.1f} s wall ({res.frames / res.seconds:5.1f} frames/s), "
                      f"{cpus[-1]:6.1f} s CPU, {size / 1e6:.1f} MB", flush=True)
            results[name] = {
                "options": extra, "format": suffix, "frames": res.frames,
                "size_px": [res.width, res.height],
                "seconds_best": round(min(walls), 1),
                "seconds_median": round(statistics.median(walls), 1),
                "frames_per_second_best": round(res.frames / min(walls), 1),
                "cpu_seconds_best": round(min(cpus), 1),
                "movie_megabytes": round(size / 1e6, 1),
                "load_average_before": [round(x, 2) for x in load_before],
                "load_average_after": load_average(),
            }
    # keep the entries of variants not measured in this call
    if os.path.exists(RESULTS):
        with open(RESULTS, encoding="utf-8") as fh:
            old = json.load(fh).get("variants", {})
        results = {**{k: v for k, v in old.items() if k not in results}, **results}
    default = results.get("default")
    doc = {
        "benchmark": "delay-vicsek animate: 4000-frame N = 1000 bag (config/demo.yaml)",
        "command": "python benchmarks/bench_animate.py " + " ".join(sys.argv[1:]),
        "rounds": args.rounds,
        "bag_frames": args.frames + 1,
        "n_particles": 1000,
        "variants": results,
        "target_seconds": 120,
        "meets_target": None if default is None else default["seconds_best"] <= 120,
        # the CPU time of the render (drawing + the encoder's threads): the wall time it would
        # take on one idle core; on two idle cores drawing and encoding overlap (less)
        "meets_target_on_idle_cpu": None if default is None
        else default["cpu_seconds_best"] <= 120,
        "cpus": os.cpu_count(),
        "python": platform.python_version(),
        "note": "shared 2-core VM: other sessions' load slows the wall time; see the load "
                "averages and the CPU time",
    }
    print(f"results: {write_results(os.path.basename(RESULTS), doc)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
