"""Micro-benchmark: msg_tools' numpy CDR codec for PoseArray vs rclpy's serialization.

    python benchmarks/bench_msg_tools.py [--sizes 1000 10000] [--out NAME]

For each N it times, as the best of several repeats (µs per call):

- encode, numpy: ``msg_tools.encode_pose_array(positions, headings, stamp, frame)``;
- encode, rclpy: ``serialize_message(msg)`` of a prebuilt PoseArray, and the path a node
  publishing numpy arrays takes, building the PoseArray from the arrays and serializing it;
- decode, numpy: ``msg_tools.decode_pose_array(data)`` (positions, headings, yaw);
- decode, rclpy: ``deserialize_message(data, PoseArray)``, and that plus pulling positions and
  headings out as arrays.

Prints a table with the rclpy/numpy ratios and writes them to benchmarks/results/msg_tools.json.
rclpy's serialization needs no rclpy.init(), so no ROS graph is touched.
"""

from __future__ import annotations

import argparse
import platform
import timeit

import numpy as np

import msg_tools
from _record import write_results


def best_us(func, min_time: float = 0.2, repeat: int = 7) -> float:
    """Best time per call in µs, each repeat running for at least ``min_time`` seconds."""
    timer = timeit.Timer(func)
    number, _ = timer.autorange()
    number = max(1, int(number * min_time / 0.2))
    return min(timer.repeat(repeat=repeat, number=number)) / number * 1e6


def pose_array_from_arrays(positions: np.ndarray, headings: np.ndarray, stamp_ns: int,
                           frame_id: str):
    from geometry_msgs.msg import Point, Pose, PoseArray, Quaternion
    from std_msgs.msg import Header
    from builtin_interfaces.msg import Time

    half = 0.5 * np.arctan2(headings[:, 1], headings[:, 0])
    z, w = np.sin(half), np.cos(half)
    msg = PoseArray(header=Header(stamp=Time(sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9),
                                  frame_id=frame_id))
    msg.poses = [Pose(position=Point(x=x, y=y, z=0.0), orientation=Quaternion(z=qz, w=qw))
                 for x, y, qz, qw in zip(positions[:, 0].tolist(), positions[:, 1].tolist(),
                                         z.tolist(), w.tolist())]
    return msg


def arrays_from_pose_array(msg) -> tuple[np.ndarray, np.ndarray]:
    values = np.array([(p.position.x, p.position.y, p.orientation.z, p.orientation.w)
                       for p in msg.poses], dtype=np.float64).reshape(-1, 4)
    z, w = values[:, 2], values[:, 3]
    norm = w * w + z * z
    return values[:, :2], np.column_stack(((w * w - z * z) / norm, 2 * w * z / norm))


def bench(n: int) -> dict:
    from geometry_msgs.msg import PoseArray
    from rclpy.serialization import deserialize_message, serialize_message

    rng = np.random.default_rng(n)
    positions = rng.uniform(0.0, 100.0, (n, 2))
    theta = rng.uniform(-np.pi, np.pi, n)
    headings = np.column_stack((np.cos(theta), np.sin(theta)))
    stamp, frame = 123 * 10**9, "world"
    data = msg_tools.encode_pose_array(positions, headings, stamp, frame)
    msg = pose_array_from_arrays(positions, headings, stamp, frame)
    assert len(serialize_message(msg)) == len(data)

    result = {
        "encode_numpy_us": best_us(lambda: msg_tools.encode_pose_array(positions, headings,
                                                                       stamp, frame)),
        "encode_rclpy_serialize_us": best_us(lambda: serialize_message(msg)),
        "encode_rclpy_build_and_serialize_us": best_us(
            lambda: serialize_message(pose_array_from_arrays(positions, headings, stamp, frame))),
        "decode_numpy_us": best_us(lambda: msg_tools.decode_pose_array(data)),
        "decode_rclpy_deserialize_us": best_us(lambda: deserialize_message(data, PoseArray)),
        "decode_rclpy_deserialize_and_extract_us": best_us(
            lambda: arrays_from_pose_array(deserialize_message(data, PoseArray))),
    }
    result["ratio_encode_serialize"] = (result["encode_rclpy_serialize_us"]
                                        / result["encode_numpy_us"])
    result["ratio_encode_build_and_serialize"] = (result["encode_rclpy_build_and_serialize_us"]
                                                  / result["encode_numpy_us"])
    result["ratio_decode_deserialize"] = (result["decode_rclpy_deserialize_us"]
                                          / result["decode_numpy_us"])
    result["ratio_decode_deserialize_and_extract"] = (
        result["decode_rclpy_deserialize_and_extract_us"] / result["decode_numpy_us"])
    result["message_bytes"] = len(data)
    return result


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[1000, 10000])
    parser.add_argument("--out", default="msg_tools.json", help="file name in benchmarks/results")
    args = parser.parse_args(argv)

    results = {str(n): bench(n) for n in args.sizes}
    header = (f"{'N':>6} | {'encode µs numpy':>15} {'rclpy ser':>10} {'build+ser':>10} "
              f"{'x ser':>6} {'x b+s':>6} | {'decode µs numpy':>15} {'rclpy des':>10} "
              f"{'des+arr':>10} {'x des':>6} {'x d+a':>6}")
    print(header)
    print("-" * len(header))
    for n, r in results.items():
        print(f"{n:>6} | {r['encode_numpy_us']:15.1f} {r['encode_rclpy_serialize_us']:10.1f} "
              f"{r['encode_rclpy_build_and_serialize_us']:10.1f} "
              f"{r['ratio_encode_serialize']:6.1f} {r['ratio_encode_build_and_serialize']:6.1f} | "
              f"{r['decode_numpy_us']:15.1f} {r['decode_rclpy_deserialize_us']:10.1f} "
              f"{r['decode_rclpy_deserialize_and_extract_us']:10.1f} "
              f"{r['ratio_decode_deserialize']:6.1f} "
              f"{r['ratio_decode_deserialize_and_extract']:6.1f}")
    print("x = rclpy time / numpy time (higher: numpy faster)")

    report = {
        "benchmark": "PoseArray CDR: msg_tools (numpy) vs rclpy.serialization",
        "units": "microseconds per call, best of 7 repeats",
        "python": platform.python_version(), "numpy": np.__version__,
        "results": results,
    }
    print("wrote", write_results(args.out, report))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
