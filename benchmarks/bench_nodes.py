"""Node throughput: simulator -> analyzer + recorder over DDS (loopback), with zero lost frames.

For N = 10³, 10⁴ and 10⁵ (the linear-response setup of Sec. VI: periodic box, ρ0 = 4,
η = 0.1, τ = 5, uniform positions, aligned headings) the simulator runs as fast as the flow
control lets it (``consumers: analyzer,recorder``, the nodes' defaults ``max_in_flight`` 32
and ``ack_every`` 8 unless ``--window`` and ``--ack-every`` say otherwise), and we
report the sustained frames/s (the simulator's own "finished" event: frames / wall time of
the run), the frames the recorder wrote and the analyzer analysed (both must equal the frames
published, with no gap), and the analyzer lag: a probe process subscribed to /clock and
/analysis/order notes, whenever the analyzer's output for frame k arrives, the latest step on
/clock (published by the simulator with each frame): lag = that step − k, in frames (it is at
most ``max_in_flight`` by construction). For comparison the engine alone (no ROS, same config
and steps, in this process) is timed too. ``--profile``: each node also records its CPU time
per frame by section (``nodes/profile.py``; CPU time, which a loaded machine distorts far less
than frames/s), written into the results.

``--headings random`` starts disordered instead: the flock then coarsens into dense clusters
and the engine step at N = 10⁴ slows from ~2 ms to ~15 ms within a few hundred steps, so that
case measures the engine, not the nodes.

    python benchmarks/bench_nodes.py [--quick] [--window W]
    python benchmarks/bench_nodes.py --only 10000 --repeats 3 --compression lz4,none
    python benchmarks/compare.py --rev main --rounds 3 bench_nodes.py --only 1000

``--compression LIST`` runs each of the recorder's chunk compressions (zstd, lz4, none) in
alternating order, ``--repeats`` times per N (default: the recorder's default, once); the
best run per N and compression is reported, every run's frames/s kept. Against a git
revision: ``benchmarks/compare.py`` (the node processes import the package from this
process's environment, which the harness sets to the revision's tree).

Every process runs with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and a ROS_DOMAIN_ID of its own.
Prints a table and writes benchmarks/results/nodes.json.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import signal
import subprocess
import sys
import tempfile
import time

from _record import load_average, write_results

HERE = os.path.dirname(os.path.abspath(__file__))
TARGETS = {1000: 1000.0, 10000: 300.0, 100000: 30.0}


# ------------------------------------------------------------------------------ the probe
def probe_main(out_path: str, seconds: float) -> None:
    """Record (arrival order) the steps of /clock and /analysis/order; write lags as JSON."""
    import rclpy
    from geometry_msgs.msg import Vector3Stamped
    from rclpy.experimental import EventsExecutor
    from rclpy.executors import ExternalShutdownException
    from rosgraph_msgs.msg import Clock
    from rclpy.qos import QoSProfile, ReliabilityPolicy, HistoryPolicy

    import msg_tools
    try:        # the probe runs in the environment of the tree measured (benchmarks/compare.py)
        from delay_vicsek_ros.nodes.interface import ORDER
    except ImportError:           # a revision before the interface table
        ORDER = "/analysis/order"

    rclpy.init()
    node = rclpy.create_node("bench_probe")
    seen = {"clock": -1, "lags": [], "last": time.monotonic()}

    def on_clock(data):
        seen["clock"] = max(seen["clock"], msg_tools.decode_clock(data) // 1_000_000_000)
        seen["last"] = time.monotonic()

    def on_order(data):
        k = msg_tools.decode_vector3_stamped(data).stamp_ns // 1_000_000_000
        seen["lags"].append(seen["clock"] - int(k))
        seen["last"] = time.monotonic()

    q = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                   reliability=ReliabilityPolicy.RELIABLE)
    node.create_subscription(Clock, "/clock", on_clock, q, raw=True)
    # this tree's name, and the name before the interface table (a revision's, compare.py)
    for topic in {"/" + ORDER.lstrip("/"), "/analysis/order"}:
        node.create_subscription(Vector3Stamped, topic, on_order, q, raw=True)
    ex = EventsExecutor()   # the C++ executor: the probe should cost the nodes little CPU
    ex.add_node(node)
    t_end = time.monotonic() + seconds
    try:
        while time.monotonic() < t_end:
            ex.spin_once(timeout_sec=0.2)
            if seen["lags"] and time.monotonic() - seen["last"] > 3.0:
                break
    except (KeyboardInterrupt, ExternalShutdownException):   # SIGINT from the harness
        pass
    with open(out_path, "w") as fh:
        json.dump({"clock": seen["clock"], "lags": seen["lags"]}, fh)
    node.destroy_node()
    rclpy.try_shutdown()


# ------------------------------------------------------------------------------ one run
def _env(domain: int) -> dict:
    """The environment of the node processes: this process's (``benchmarks/compare.py`` puts
    a revision's package first on PYTHONPATH) with a domain of their own."""
    from delay_vicsek_ros.nodes.runtime import ros_env
    return ros_env(domain)


def _exited(proc: subprocess.Popen) -> bool:
    """Has ``proc`` exited? (without reaping it, so that _wait can still read its rusage)"""
    if proc.returncode is not None:
        return True
    try:
        info = os.waitid(os.P_PID, proc.pid, os.WEXITED | os.WNOHANG | os.WNOWAIT)
    except ChildProcessError:
        return True
    return info is not None


def _wait(proc: subprocess.Popen, timeout: float) -> tuple[int | None, float]:
    """Wait for ``proc`` and return (exit status, CPU seconds user + system) from wait4."""
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        try:
            pid, status, usage = os.wait4(proc.pid, os.WNOHANG)
        except ChildProcessError:          # already reaped
            return proc.wait(1), float("nan")
        if pid:
            proc.returncode = os.waitstatus_to_exitcode(status)
            return proc.returncode, usage.ru_utime + usage.ru_stime
        time.sleep(0.02)
    return None, float("nan")


def bench_params(n: int, frames: int, headings: str):
    from delay_vicsek_ros import make_params

    return make_params(n_particles=n, boundary="periodic", density=4.0, delay=5, noise=0.1,
                       speed=0.5, init="uniform", initial_headings=headings, seed=1,
                       steps=frames - 1)


def engine_only(params) -> float:
    """Steps per second of the engine alone (plus msg_tools encoding) over the same steps."""
    import msg_tools
    from delay_vicsek_ros import Simulation

    sim = Simulation(params)
    sim.step()                      # load the compiled kernel
    sim.reset()
    t0 = time.perf_counter()
    for step, pos, head in sim.iterate(params.steps, 1):
        msg_tools.encode_pose_array(pos, head, params.stamp_ns(step), params.frame_id)
    return (params.steps + 1) / (time.perf_counter() - t0)


def run_case(n: int, frames: int, window: int, ack_every: int, domain: int,
             workdir: str, tag: str = "", headings: str = "aligned",
             compression: str | None = None, profile: bool = False) -> dict:
    import yaml

    import msg_tools
    import numpy as np

    params = bench_params(n, frames, headings)
    case = os.path.join(workdir, f"n{n}{tag}")
    os.makedirs(case, exist_ok=True)
    bag = os.path.join(case, "bag")
    scen = os.path.join(case, "scenario.yaml")
    nodes_file = os.path.join(case, "nodes.yaml")
    with open(scen, "w") as fh:
        yaml.safe_dump({"/**": {"ros__parameters": params.to_dict()}}, fh)
    with open(nodes_file, "w") as fh:
        yaml.safe_dump({
            "/simulator": {"ros__parameters": {"consumers": "analyzer,recorder",
                                               "exit_on_finish": True,
                                               "max_in_flight": window}},
            "/analyzer": {"ros__parameters": {"wait_for_subscribers": 1,
                                              "ack_every": ack_every}},
            "/recorder": {"ros__parameters": dict(
                {"output": bag, "chunk_size": 4 << 20, "ack_every": ack_every},
                **({"compression": compression} if compression else {}))},
        }, fh)
    env = _env(domain)
    prof_dir = os.path.join(case, "profile")
    if profile:     # each node writes its per-frame CPU breakdown (nodes/profile.py)
        env["DELAY_VICSEK_PROFILE"] = prof_dir
    logs = {}
    procs = {}

    def start(name, argv):
        logs[name] = open(os.path.join(case, f"{name}.log"), "wb")
        procs[name] = subprocess.Popen(argv, env=env, stdout=logs[name],
                                       stderr=subprocess.STDOUT, cwd=case)

    ros = ["--ros-args", "--params-file", scen, "--params-file", nodes_file]
    probe_out = os.path.join(case, "probe.json")
    try:
        start("probe", [sys.executable, __file__, "--probe", probe_out, "--seconds", "600"])
        start("recorder", [sys.executable, "-m", "delay_vicsek_ros.nodes.recorder", *ros])
        start("analyzer", [sys.executable, "-m", "delay_vicsek_ros.nodes.analyzer", *ros])
        start("simulator", [sys.executable, "-m", "delay_vicsek_ros.nodes.simulator", *ros])
        cpu = {}
        t_end = time.monotonic() + 120 + frames * 0.05
        while not _exited(procs["simulator"]) and time.monotonic() < t_end:
            dead = [k for k in ("recorder", "analyzer") if _exited(procs[k])]
            if dead:
                raise RuntimeError(f"{dead[0]} exited early; see {case}/{dead[0]}.log")
            time.sleep(0.1)
        rc, cpu["simulator"] = _wait(procs["simulator"], 1.0)
        if rc != 0:
            raise RuntimeError(f"simulator exited with {rc}; see {case}/simulator.log")
        for name in ("analyzer", "probe", "recorder"):
            if not _exited(procs[name]):     # (send_signal reaps an exited process: no rusage)
                procs[name].send_signal(signal.SIGINT)
            _, cpu[name] = _wait(procs[name], 60)
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()
                p.wait()
        for f in logs.values():
            f.close()

    reader = msg_tools.BagReader(bag)
    counts = reader.check_counts()
    status = [json.loads(msg_tools.decode_string(m.data))
              for m in reader.messages("/flock/status")]
    fin = next(e for e in status if e["node"] == "simulator" and e["event"] == "finished")
    summ = next((e for e in status if e["node"] == "analyzer" and e["event"] == "summary"),
                None)
    series = msg_tools.read_pose_frames(bag)
    steps = series.stamps_ns // params.time_step_ns
    gaps = int(np.setdiff1d(np.arange(frames), steps).size)
    with open(probe_out) as fh:
        probe = json.load(fh)
    lags = np.asarray(probe["lags"], dtype=float)
    breakdown = {}
    if profile:
        for name in ("simulator", "analyzer", "recorder"):
            path = os.path.join(prof_dir, f"{name}.json")
            if os.path.exists(path):
                with open(path) as fh:
                    breakdown[name] = json.load(fh)
    return {
        "n_particles": n,
        "frames_published": fin["frames"],
        "fps": fin["fps"],
        "wall_s": fin["wall_s"],
        "target_fps": TARGETS[n],
        "meets_target": fin["fps"] >= TARGETS[n],
        "recorder_frames": counts.get("/flock/poses", 0),
        "recorder_missing_steps": gaps,
        "analyzer_frames": summ["frames"] if summ else None,
        "analyzer_missed": summ["missed"] if summ else None,
        "analyzer_lag_frames": {"max": float(lags.max()) if lags.size else None,
                                "p99": float(np.percentile(lags, 99)) if lags.size else None,
                                "mean": float(lags.mean()) if lags.size else None,
                                "samples": int(lags.size)},
        "bag_messages": sum(counts.values()),
        "max_in_flight": window,
        "ack_every": ack_every,
        "cpu_s_per_process_whole_run_incl_startup": {k: round(v, 2) for k, v in cpu.items()},
        "frame_bytes": 32 + 56 * n,
        "bag_bytes": sum(os.path.getsize(os.path.join(bag, f)) for f in os.listdir(bag)),
        **({"profile_cpu_per_frame": breakdown} if profile else {}),
    }


def _domain(offset: int) -> int:
    """A ROS domain id: in DELAY_VICSEK_TEST_DOMAINS=LO-HI if set (shared machines), else
    1..100 from the process id."""
    lo, hi = 1, 100
    spec = os.environ.get("DELAY_VICSEK_TEST_DOMAINS", "").strip()
    if spec:
        a, _, b = spec.partition("-")
        lo, hi = int(a), int(b or a)
    return lo + (os.getpid() + offset) % (hi - lo + 1)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer frames (smoke run)")
    ap.add_argument("--window", type=int, default=32,
                    help="simulator max_in_flight (default 32, the node's: analyzer lag <= 32 "
                         "by construction)")
    ap.add_argument("--repeats", type=int, default=1,
                    help="runs per N; the best (highest frames/s) is reported, all are kept")
    ap.add_argument("--ack-every", type=int, default=8,
                    help="consumers' ack_every (default 8, the nodes')")
    ap.add_argument("--headings", choices=("aligned", "random"), default="aligned",
                    help="initial headings (random: the engine-bound coarsening case)")
    ap.add_argument("--only", type=int, help="run only this N")
    ap.add_argument("--no-write", action="store_true", help="do not write the JSON")
    ap.add_argument("--compression", metavar="LIST",
                    help="the recorder's chunk compression: zstd, lz4 or none, or a "
                    "comma-separated list run in alternating order (default: the recorder's "
                    "default)")
    ap.add_argument("--profile", action="store_true",
                    help="each node records its CPU per frame by section (thread CPU clock; "
                    "DELAY_VICSEK_PROFILE); written into the results (nodes_profile.json)")
    ap.add_argument("--out", help="results file name (default nodes.json, with --profile "
                    "nodes_profile.json)")
    ap.add_argument("--probe", help=argparse.SUPPRESS)
    ap.add_argument("--seconds", type=float, default=600, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.probe:
        probe_main(args.probe, args.seconds)
        return
    scale = 0.2 if args.quick else 1.0
    plan = [(1000, int(5000 * scale)), (10000, int(1000 * scale)), (100000, int(200 * scale))]
    if args.only:
        plan = [(n, f) for n, f in plan if n == args.only]
    work = tempfile.mkdtemp(prefix="bench_nodes_")
    ok = False
    rows = []
    load_start = load_average()[0]
    variants = args.compression.split(",") if args.compression else [None]
    try:
        for k, (n, frames) in enumerate(plan):
            runs = {v: [] for v in variants}
            for r in range(args.repeats):
                # the compression variants in alternating order: none is always first
                order = variants[r % len(variants):] + variants[:r % len(variants)]
                for comp in order:
                    v = variants.index(comp)
                    row = run_case(n, frames, args.window, args.ack_every,
                                   _domain(37 * k + 11 * r + 5 * v), work, f"_{r}_{v}",
                                   args.headings, compression=comp, profile=args.profile)
                    row["load_average_1min_after"] = load_average()[0]
                    row["compression"] = comp or "recorder default"
                    runs[comp].append(row)
                    _print_row(n, row)
            eng = engine_only(bench_params(n, frames, args.headings))
            print(f"N={n:>6}: engine alone (+ encoding), same steps: {eng:7.1f} steps/s",
                  flush=True)
            for comp, rs in runs.items():
                best = max(rs, key=lambda x: x["fps"])
                rows.append(dict(best, all_fps=[x["fps"] for x in rs],
                                 engine_only_steps_per_s=round(eng, 1)))
        ok = True
    finally:
        if ok:
            shutil.rmtree(work, ignore_errors=True)
        else:
            print(f"logs kept in {work}", file=sys.stderr)
    out = {
        "benchmark": "simulator -> analyzer + recorder over DDS (loopback), flow control, "
                     f"periodic rho0=4, eta=0.1, tau=5, uniform, {args.headings} headings",
        "python": platform.python_version(),
        "load_average_1min_at_start": round(load_start, 2),
        "note": "best of --repeats per N and compression (all_fps: every repeat)",
        "lag_note": "analyzer lag = latest /clock step seen by the probe minus the step of the "
                    "analyzer output just received; <= max_in_flight by construction; a "
                    "negative mean means the probe's own /clock queue lagged",
        "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
        "quick": args.quick,
        "results": rows,
    }
    if not args.no_write:
        name = args.out or ("nodes_profile.json" if args.profile else "nodes.json")
        print(f"wrote {write_results(name, out)}")


def _print_row(n: int, row: dict) -> None:
    lag = row["analyzer_lag_frames"]
    print(f"N={n:>6} ({row['compression']}): {row['fps']:7.1f} frames/s (target "
          f"{row['target_fps']:.0f}) over {row['frames_published']} frames; recorder "
          f"{row['recorder_frames']} (missing {row['recorder_missing_steps']}), analyzer "
          f"{row['analyzer_frames']} (missed {row['analyzer_missed']}); analyzer lag max "
          f"{lag['max']:.0f}, p99 {lag['p99']:.1f}, mean {lag['mean']:.2f} frames; CPU s "
          f"{row['cpu_s_per_process_whole_run_incl_startup']}; load "
          f"{row['load_average_1min_after']}", flush=True)
    for name, prof in row.get("profile_cpu_per_frame", {}).items():
        print(f"    {name}: {prof['cpu_ms_per_frame_total']} ms CPU/frame "
              f"{prof['cpu_ms_per_frame']}", flush=True)


if __name__ == "__main__":
    main()
