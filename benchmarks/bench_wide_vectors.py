"""The update loops with 512-bit vectors (engine/simd.py) against the same loops without the hint.

Both versions are compiled in this process from the same source
(:func:`delay_vicsek_ros.engine.simd.compiled_copy` with ``wide`` true and false) and timed in
alternating rounds on the same arrays (a periodic box at ρ0 = 4, random headings and neighbour
terms, η = 0.1, v0 = 0.5): the paper's path (``step_rotations`` then ``update_rotated``), the
large flocks' fused ``rotate_update``, and the inertial spin update (T = 0.01, dt = 0.1, χ = J = η_f = 1).
Their outputs are checked equal bit for bit first. Prints ns per particle (median of the rounds)
and the median of the per-round ratios wide / narrow, and writes
benchmarks/results/wide_vectors.json (not with --quick) with the load average.

    python benchmarks/bench_wide_vectors.py [--quick]
"""
from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np

from _record import load_average, write_results

HERE = os.path.dirname(os.path.abspath(__file__))


def _arrays(n: int, seed: int = 1) -> dict:
    rng = np.random.default_rng(seed)
    L = (n / 4.0) ** 0.5
    a = rng.random(n) * 2 * np.pi
    return {"L": L, "pos": rng.random((n, 2)) * L, "head": np.stack([np.cos(a), np.sin(a)], 1),
            "G": rng.normal(size=(n, 2)) * 2, "u": rng.random(n), "normal": rng.normal(size=n),
            "driven": np.zeros(n, np.bool_), "rotation": np.zeros(n), "spin": np.zeros(n),
            "C": np.empty(n), "S": np.empty(n), "op": np.empty((n, 2)), "oh": np.empty((n, 2))}


def _cases(build):
    """name -> callable(arrays) running that loop once, for the functions of ``build``."""
    rot, upd, fused, spin = build

    def paper(a):
        rot(a["u"], 0.1, a["driven"], a["rotation"], a["C"], a["S"])
        upd(a["pos"], a["head"], a["driven"], 0.5, a["L"], True, a["op"], a["oh"], a["G"],
            a["C"], a["S"])

    def large(a):
        fused(a["pos"], a["head"], a["u"], 0.1, a["driven"], a["rotation"], 0.5, a["L"], True,
              a["op"], a["oh"], a["G"])

    def ism(a):
        spin(a["pos"], a["head"], a["spin"], a["G"], a["normal"], a["driven"], a["rotation"],
             0.5, 0.1, 1.0, 1.0, 0.9, 0.1, 0.01, a["L"], True, a["C"], a["S"], a["op"],
             a["oh"])

    return {"rotations + update (paper path)": paper, "rotate_update (large flocks)": large,
            "inertial spin update": ism}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="N <= 10^4, few rounds, no JSON")
    args = ap.parse_args()
    from delay_vicsek_ros.engine import simd
    from delay_vicsek_ros.engine.dynamics import inertial_spin, vicsek_kernel as vk

    parts = (vk.step_rotations, vk.update_rotated, vk.rotate_update,
             inertial_spin.inertial_spin_update)
    cases = {wide: _cases([simd.compiled_copy(f, wide) for f in parts]) for wide in (True, False)}
    doc = {"benchmark": "update loops, 512-bit vectors (engine.simd hint) vs without, same "
                        "process, alternating rounds; ns per particle",
           "date": time.strftime("%Y-%m-%d %H:%M"), "load_average_before": load_average(),
           "results": {}}
    sizes = (1_000, 10_000) if args.quick else (1_000, 10_000, 1_000_000)
    for n in sizes:
        rounds = 5 if args.quick else (20 if n >= 1_000_000 else 200)
        arrays = {wide: _arrays(n) for wide in (True, False)}
        for name in cases[True]:
            runs = {wide: cases[wide][name] for wide in (True, False)}
            for wide in (True, False):          # compile, and the same bits
                runs[wide](arrays[wide])
            if not (np.array_equal(arrays[True]["op"], arrays[False]["op"])
                    and np.array_equal(arrays[True]["oh"], arrays[False]["oh"])):
                raise RuntimeError(f"{name} at N = {n}: the two builds differ")
            times = {True: [], False: []}
            for _ in range(rounds):
                for wide in (True, False):
                    t0 = time.perf_counter()
                    runs[wide](arrays[wide])
                    times[wide].append((time.perf_counter() - t0) / n * 1e9)
            ratio = statistics.median(w / s for w, s in zip(times[True], times[False]))
            row = {"wide_median": round(statistics.median(times[True]), 2),
                   "narrow_median": round(statistics.median(times[False]), 2),
                   "wide_over_narrow_median_of_round_ratios": round(ratio, 3),
                   "rounds": rounds}
            doc["results"].setdefault(str(n), {})[name] = row
            print(f"N = {n:>7} {name:32s}: {row['wide_median']:6.2f} vs "
                  f"{row['narrow_median']:6.2f} ns per particle, {ratio:.3f}x", flush=True)
    doc["load_average_after"] = load_average()
    if not args.quick:
        write_results("wide_vectors.json", doc)


if __name__ == "__main__":
    main()
