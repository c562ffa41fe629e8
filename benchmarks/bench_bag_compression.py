"""MCAP chunk compression of the recorder's bags: bytes and CPU time per frame at N = 1000.

The frames are the demo's (config/demo.yaml: N = 1000, periodic box, τ = 2, η = 0.1; steps
1000.. of one run, encoded as the simulator publishes them). Each codec writes the same frames
through ``msg_tools.BagWriter`` (the recorder's writer: 1 MiB chunks, the recorder's default),
``--rounds`` times; CPU time is ``time.process_time`` around the writes (less sensitive to the
shared machine than wall time); the cost of a codec is its CPU per frame minus that of 'none'.
The live target (docs/performance.md) is >= 1000 frames/s at N = 1000, i.e. < ~0.3 ms of
recorder work per frame. Records benchmarks/results/bag_compression.json (with the machine:
CPU model, vector width, load).

    python benchmarks/bench_bag_compression.py [--frames 400] [--rounds 5]
"""
from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time

import msg_tools
from delay_vicsek_ros import Simulation, load_config
from delay_vicsek_ros.batch import POSES_TOPIC
from _record import load_average, write_results

CODECS = ("none", "lz4", "zstd")


def frames(n: int, skip: int = 1000) -> list[tuple[int, bytes]]:
    p = load_config("demo", {"steps": skip + n})
    sim = Simulation(p)
    sim.advance(skip)
    out = []
    for _ in range(n):
        sim.advance(1)
        st = sim.state
        out.append((sim.step_index * p.time_step_ns, msg_tools.encode_pose_array(
            st.positions, st.headings, sim.step_index * p.time_step_ns, p.frame_id)))
    return out


def write(path: str, codec: str, data) -> tuple[float, int]:
    """CPU seconds to write ``data`` with ``codec``, and the MCAP file's size."""
    t0 = time.process_time()
    with msg_tools.BagWriter(path, overwrite=True, compression=codec) as w:
        w.add_topic(POSES_TOPIC, "geometry_msgs/msg/PoseArray")
        for stamp, cdr in data:
            w.write(POSES_TOPIC, stamp, cdr)
    cpu = time.process_time() - t0
    (mcap,) = [f for f in os.listdir(path) if f.endswith(".mcap")]
    return cpu, os.path.getsize(os.path.join(path, mcap))


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=400)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--no-record", action="store_true")
    args = ap.parse_args(argv)
    load_before = load_average()
    data = frames(args.frames)
    raw = sum(len(c) for _, c in data) / len(data)
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        for codec in CODECS:
            write(os.path.join(tmp, codec), codec, data[:20])    # imports, first chunk
        for codec in CODECS:
            cpus, size = [], 0
            for _ in range(args.rounds):
                cpu, size = write(os.path.join(tmp, codec), codec, data)
                cpus.append(cpu / len(data))
            rows[codec] = {"bytes_per_frame": round(size / len(data)),
                           "cpu_ms_per_frame_best": round(1e3 * min(cpus), 4),
                           "cpu_ms_per_frame_median": round(1e3 * sorted(cpus)[len(cpus) // 2],
                                                            4)}
    base = rows["none"]["cpu_ms_per_frame_best"]
    for codec, row in rows.items():
        row["ratio_to_none"] = round(row["bytes_per_frame"] / rows["none"]["bytes_per_frame"], 4)
        row["compression_cpu_ms_per_frame"] = round(row["cpu_ms_per_frame_best"] - base, 4)
        print(f"{codec:5s} {row['bytes_per_frame']:7d} B/frame ({row['ratio_to_none']:.3f} of "
              f"none)  writer CPU {row['cpu_ms_per_frame_best']:.4f} ms/frame best, "
              f"{row['cpu_ms_per_frame_median']:.4f} median; compression "
              f"{row['compression_cpu_ms_per_frame']:.4f} ms/frame")
    doc = {
        "what": "MCAP chunk compression of /flock/poses at N = 1000 (demo frames, 1 MiB "
                "chunks, msg_tools.BagWriter as the recorder uses it)",
        "frames": args.frames, "rounds": args.rounds, "cdr_bytes_per_frame": round(raw),
        "codecs": rows,
        "live_budget_ms_per_frame": 0.3,
        "versions": {"lz4": __import__("lz4").__version__,
                     "zstandard": __import__("zstandard").__version__},
        "python": platform.python_version(),
        "load_average_before": load_before, "load_average_after": load_average(),
    }
    if not args.no_record:
        print("recorded:", write_results("bag_compression.json", doc))


if __name__ == "__main__":
    main()
