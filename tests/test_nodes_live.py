"""Issue 8 and 9, end to end: real node processes over DDS on loopback (conftest: own domain).

* two flocks in namespaces /flockA and /flockB on one domain, each with its own four nodes and
  recorder; flock A runs entirely on use_sim_time (its nodes' ROS time from /flockA/clock),
  flock B's simulator is switched to use_sim_time while it runs: both finish, each bag holds
  exactly its own run, byte for byte the batch frames of its seed;
* user inputs: a default-QoS ``ros2 topic pub`` on flock/commands and the documented
  ``ros2 topic pub --once /leader/kick`` (an rclpy publisher that behaves like the CLI: publish
  as soon as one subscription matches, then exit), several times: every one takes effect;
  then ``~/reset`` during the recording: one run per bag, and ``delay-vicsek analyze`` reads both;
* the fuzz: a few thousand generated payloads at every subscribed topic of every node while a
  run goes on: all nodes survive, the bag holds every frame, the analyzer's response is intact;
* one run, one simulator: a demo with forged acks, a forged run announcement and provenance,
  foreign frames and a second real simulator on its topics: the bag and the analysis hold
  exactly the demo's run, and the conflicts are named;
* the recorder on a full disk (a file-size limit): ``recording_failed``, exit 1, a readable bag.
"""
from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import yaml

import msg_tools
from delay_vicsek_ros import Simulation, make_params, observables
from delay_vicsek_ros.batch import PROVENANCE_KEY
from delay_vicsek_ros.nodes import interface as I

from conftest import ROOT, RosProcesses, new_domain_id, ros_env_for, wait_until

FLOCK = dict(n_particles=80, flock_diameter=5.0, speed=0.5, noise=0.1, delay=2,
             leader_rule="kick", turn_angle=1.0, leader_start=0, steps=200)
PIPELINE = {"simulator": {"consumers": "analyzer,recorder", "wait_for_script": True,
                          "exit_on_finish": True},
            "analyzer": {"wait_for_subscribers": 1}}


def B(topic: str) -> str:
    return "/" + topic


def params_files(path: Path, scenario: dict, nodes: dict) -> list[str]:
    path.mkdir(parents=True, exist_ok=True)
    scen, nf = path / "scenario.yaml", path / "nodes.yaml"
    scen.write_text(yaml.safe_dump({"/**": {"ros__parameters": scenario}}))
    nf.write_text(yaml.safe_dump({k: {"ros__parameters": v} for k, v in nodes.items()}))
    return ["--params-file", str(scen), "--params-file", str(nf)]


def reference_frames(params, commands=None) -> list[bytes]:
    sim = Simulation(params, commands=commands)
    return [msg_tools.encode_pose_array(pos, head, params.stamp_ns(s), params.frame_id)
            for s, pos, head in sim.iterate(params.steps, params.record_every)]


def statuses(bag) -> list[dict]:
    """The status events in a bag (what is not one, e.g. a fuzzer's, left out)."""
    from delay_vicsek_ros.nodes.protocol import ProtocolError, parse_status

    out = []
    for m in msg_tools.BagReader(bag).messages(B(I.STATUS)):
        try:
            out.append(parse_status(m.data))
        except ProtocolError:
            pass
    return out


def chunk_count(bag: Path) -> int:
    from mcap.reader import make_reader

    with open(bag / f"{bag.name}_0.mcap", "rb") as fh:
        return len(make_reader(fh).get_summary().chunk_indexes)


def stop_pipeline(procs: RosProcesses, names) -> dict:
    codes = {n: procs.stop(n) for n in names if "recorder" not in n}
    codes.update({n: procs.stop(n, 30) for n in names if "recorder" in n})
    return codes


# ======================================================= two namespaced flocks, sim time
PROBE_S = textwrap.dedent('''
    import json, sys, time
    import rclpy
    from rclpy.parameter import Parameter
    from rcl_interfaces.srv import SetParameters
    from rosgraph_msgs.msg import Clock
    import msg_tools
    rclpy.init()
    node = rclpy.create_node("probe_s")
    state = {"step": -1}
    def on_clock(data):
        state["step"] = msg_tools.decode_clock(data) // 10**9
    node.create_subscription(Clock, "/flockB/clock", on_clock, 10, raw=True)
    def spin_until(pred, timeout, what):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
            if pred():
                return
        raise SystemExit(f"probe: timed out waiting for {what}")
    spin_until(lambda: state["step"] >= 30, 60, "flock B at step 30")
    cli = node.create_client(SetParameters, "/flockB/simulator/set_parameters")
    cli.wait_for_service(timeout_sec=10)
    fut = cli.call_async(SetParameters.Request(parameters=[
        Parameter("use_sim_time", Parameter.Type.BOOL, True).to_parameter_msg()]))
    spin_until(fut.done, 10, "set_parameters")
    at = state["step"]
    spin_until(lambda: state["step"] >= at + 20, 20, "flock B going on on sim time")
    json.dump({"ok": fut.result().results[0].successful, "at": at, "later": state["step"]},
              open(sys.argv[1], "w"))
    node.destroy_node()
    rclpy.try_shutdown()
''')


def test_two_namespaced_flocks_share_a_domain_one_on_sim_time(tmp_path):
    seeds = {"flockA": 11, "flockB": 12}
    procs = RosProcesses(ros_env_for(new_domain_id()), tmp_path / "logs")
    bags = {ns: tmp_path / f"bag_{ns}" for ns in seeds}
    names = []
    try:
        for ns, seed in seeds.items():
            nodes = {f"/{ns}/{k}": v for k, v in PIPELINE.items()}
            nodes[f"/{ns}/recorder"] = {"output": str(bags[ns]), "flush_period": 1.0}
            nodes[f"/{ns}/simulator"] = dict(nodes[f"/{ns}/simulator"], rate_hz=60.0)
            ros = params_files(tmp_path / ns, dict(FLOCK, seed=seed), nodes)
            extra = ["-r", f"__ns:=/{ns}"]
            if ns == "flockA":        # every node of flock A on sim time, from its own clock
                extra += ["-p", "use_sim_time:=true", "-r", f"/clock:=/{ns}/clock"]
            for name in ("recorder", "analyzer", "leader_controller", "simulator"):
                procs.node(name, *ros, *extra, name=f"{ns}_{name}")
                names.append(f"{ns}_{name}")
        probe = tmp_path / "probe_s.py"
        probe.write_text(PROBE_S)
        procs.script("probe", probe, tmp_path / "probe.json")
        for ns in seeds:
            rc = procs.wait(f"{ns}_simulator", 120)
            assert rc == 0, procs.log(f"{ns}_simulator")[-3000:]
        assert procs.wait("probe", 30) == 0, procs.log("probe")
        codes = stop_pipeline(procs, [n for n in names if not n.endswith("simulator")])
        assert set(codes.values()) == {0}, {n: procs.log(n)[-1500:] for n in codes}
    finally:
        procs.stop_all()
    probe = json.loads((tmp_path / "probe.json").read_text())
    assert probe["ok"] and probe["later"] >= probe["at"] + 20     # not frozen by sim time
    runs = {}
    for ns, seed in seeds.items():
        bag = bags[ns]
        p = make_params(dict(FLOCK, seed=seed))
        reader = msg_tools.BagReader(bag)
        frames = [m.data for m in reader.messages(B(I.POSES))]
        assert frames == reference_frames(p), ns          # its own run, byte for byte
        prov = json.loads(reader.custom_data[PROVENANCE_KEY])
        assert reader.custom_data["delay_vicsek_ros.namespace"] == f"/{ns}"
        assert prov["seed"] == seed
        runs[ns] = prov["run_id"]
        ev = statuses(bag)
        assert {e["run_id"] for e in ev if e["node"] == "simulator"} == {prov["run_id"]}
        assert len(list(reader.messages(B(I.ORDER)))) == p.steps + 1
        relax = list(reader.messages(B(I.RELAXATION)))
        assert len(relax) == 1                  # the analyzer saw the kick (command_applied)
        # flush_period on the steady clock: not a chunk per frame on sim time
        assert chunk_count(bag) < 20, (ns, chunk_count(bag))
    assert runs["flockA"] != runs["flockB"]


# ============================================= user inputs, reset during recording, analyze
ONCE = textwrap.dedent('''
    # what `ros2 topic pub --once --keep-alive 1 TOPIC std_msgs/msg/Float64 "{data: X}"` does:
    # default QoS (reliable, volatile, depth 10), publish as soon as one subscription matches,
    # linger 1 s (the CLI's default 0.1 s can end the process before the writer delivered on a
    # loaded machine: docs/ros-interface.md)
    import sys, time
    import rclpy
    from std_msgs.msg import Float64
    rclpy.init()
    node = rclpy.create_node("_ros2cli_pub_once")
    pub = node.create_publisher(Float64, sys.argv[1], 10)
    end = time.monotonic() + 30
    while pub.get_subscription_count() < 1 and time.monotonic() < end:
        time.sleep(0.01)
    pub.publish(Float64(data=float(sys.argv[2])))
    time.sleep(1.0)
    node.destroy_node()
    rclpy.try_shutdown()
''')

PROBE_K = textwrap.dedent('''
    import json, subprocess, sys, time
    import rclpy
    from rclpy.qos import DurabilityPolicy, QoSProfile
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import String
    from std_srvs.srv import Trigger
    import msg_tools
    once, out_path = sys.argv[1], sys.argv[2]
    rclpy.init()
    node = rclpy.create_node("probe_k")
    st = {"step": -1, "events": []}
    node.create_subscription(Clock, "/clock", lambda d: st.__setitem__(
        "step", msg_tools.decode_clock(d) // 10**9), 10, raw=True)
    node.create_subscription(String, "/flock/status",
                             lambda m: st["events"].append(json.loads(m.data)),
                             QoSProfile(depth=100, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    # the default QoS of `ros2 topic pub`: reliable, volatile, keep last 10
    cmds = node.create_publisher(String, "/flock/commands", QoSProfile(depth=10))
    def spin_until(pred, timeout, what):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
            if pred():
                return
        raise SystemExit(f"probe: timed out waiting for {what}")
    def ev(name):
        return [e for e in st["events"] if e.get("event") == name]
    # (and a clock of its own: "now" below is the probe's latest step)
    spin_until(lambda: ev("clock_received") and cmds.get_subscription_count() >= 1
               and st["step"] >= 0, 60, "the controller's clock, the simulator and a clock")
    def call(name):
        cli = node.create_client(Trigger, name)
        cli.wait_for_service(timeout_sec=10)
        fut = cli.call_async(Trigger.Request())
        spin_until(fut.done, 10, name)
        return fut.result().success
    # paused while the --once publishers start (each is a new process: seconds on a loaded
    # machine), so the run cannot end before they are heard; "now" stays put meanwhile
    assert call("/simulator/pause")
    for k, angle in enumerate((0.5, -0.4, 0.3)):
        subprocess.run([sys.executable, once, "/leader/kick", str(angle)], check=True,
                       timeout=60)
        spin_until(lambda: len([e for e in ev("command_sent") if e["source"] == "live"]) > k,
                   20, f"kick {k} at the controller")
    step = st["step"] + 60          # after the kicks (now + lead_steps 30)
    cmds.publish(String(data=json.dumps({"rule": "hold", "angle": 0.2, "step": step,
                                         "leaders": [1]})))
    spin_until(lambda: len(ev("command_scheduled")) >= 4, 30, "4 commands scheduled")
    assert call("/simulator/start")
    spin_until(lambda: len(ev("command_applied")) >= 4, 30, "4 commands applied")
    spin_until(lambda: ev("finished"), 60, "the end of run 1")
    res = {"reset": call("/simulator/reset"), "start": call("/simulator/start")}
    spin_until(lambda: len(ev("finished")) >= 2, 60, "the end of run 2")
    json.dump(res, open(out_path, "w"))
    node.destroy_node()
    rclpy.try_shutdown()
''')


def test_user_commands_always_arrive_and_a_reset_leaves_bags_analyze_reads(tmp_path):
    p = make_params(dict(FLOCK, leader_rule="none", steps=400, seed=4))
    bag = tmp_path / "bag"
    ros = params_files(tmp_path, p.to_dict(), {
        "/simulator": {"consumers": "recorder", "rate_hz": 60.0},
        "/leader_controller": {"lead_steps": 30},
        "/recorder": {"output": str(bag), "compression": "lz4", "follow_runs": True}})
    once, probe = tmp_path / "once.py", tmp_path / "probe_k.py"
    once.write_text(ONCE)
    probe.write_text(PROBE_K)
    procs = RosProcesses(ros_env_for(new_domain_id()), tmp_path / "logs")
    try:
        for name in ("recorder", "leader_controller", "simulator"):
            procs.node(name, *ros)
        procs.script("probe", probe, once, tmp_path / "probe.json")
        assert procs.wait("probe", 150) == 0, procs.log("probe") + procs.log("simulator")[-3000:]
        codes = stop_pipeline(procs, ["leader_controller", "simulator", "recorder"])
        assert set(codes.values()) == {0}, {n: procs.log(n)[-1500:] for n in codes}
    finally:
        procs.stop_all()
    assert json.loads((tmp_path / "probe.json").read_text()) == {"reset": True, "start": True}
    first, second = bag, tmp_path / "bag_run2"
    ev = statuses(first)
    applied = [e for e in ev if e["event"] == "command_applied"]
    assert [e["command"]["rule"] for e in applied] == ["kick", "kick", "kick", "hold"]
    assert [e["command"]["angle"] for e in applied[:3]] == [0.5, -0.4, 0.3]
    # run 1: the frames of the engine with exactly those commands; run 2 (after the reset,
    # live commands dropped): the free run. One run per bag, stamps from 0 in each.
    from delay_vicsek_ros.engine import LeaderCommand
    cmds = [LeaderCommand(e["command"]["rule"], e["command"]["angle"], e["applied_step"],
                          tuple(e["command"]["leaders"])) for e in applied]
    for path, ref in ((first, reference_frames(p, cmds)), (second, reference_frames(p, []))):
        got = list(msg_tools.BagReader(path).messages(B(I.POSES)))
        assert [m.data for m in got] == ref, path
        assert [m.log_time_ns for m in got] == [p.stamp_ns(s) for s in range(p.steps + 1)]
    prov = [json.loads(msg_tools.BagReader(b).custom_data[PROVENANCE_KEY]) for b in (first,
                                                                                       second)]
    assert prov[0]["run_id"] != prov[1]["run_id"]
    assert all(e["run_id"] == prov[1]["run_id"] for e in statuses(second)
               if e["node"] == "simulator")
    # lz4 chunks read by rosbags too
    from rosbags.rosbag2 import Reader
    with Reader(first) as rb:
        assert sum(1 for c, _, _ in rb.messages() if c.topic == B(I.POSES)) == p.steps + 1
    # every message of each file in log-time order (mcap doctor --strict-message-order)
    for path in (first, second):
        times = [m.log_time_ns for m in msg_tools.BagReader(path).messages()]
        assert times == sorted(times)
    for path in (first, second):      # (one run each: the same seed is not an ensemble)
        proc = subprocess.run([sys.executable, "-m", "delay_vicsek_ros.cli", "analyze",
                               str(path), "--out", str(tmp_path / f"analysis_{path.name}"),
                               "--no-plots"],
                              capture_output=True, text=True, timeout=120, cwd=ROOT)
        assert proc.returncode == 0, proc.stdout + proc.stderr
    # the Go `mcap` CLI, if built (go install github.com/foxglove/mcap/go/cli/mcap@latest; then
    # DELAY_VICSEK_MCAP_CLI=<its path>): its strict check too
    mcap = Path(os.environ.get("DELAY_VICSEK_MCAP_CLI", "/nonexistent"))
    if mcap.is_file():
        for path in (first, second):
            doctor = subprocess.run([str(mcap), "doctor", "--strict-message-order",
                                     str(path / f"{path.name}_0.mcap")],
                                    capture_output=True, text=True, timeout=60)
            assert doctor.returncode == 0, doctor.stdout + doctor.stderr


# ===================================================================== one run, one simulator
HOSTILE = textwrap.dedent(r'''
    # What makes a bag or an analysis lie if a node mixes it into the run, against a demo:
    # forged acks of 2**62 frames, a forged "ready" + provenance of a new run, a provenance of
    # the real run whose frame_id no header can carry, foreign 5-pose frames, and then a second
    # real simulator (another N) in the same namespace.
    import json, subprocess, sys, time
    import numpy as np
    import rclpy
    from rclpy.qos import DurabilityPolicy, QoSProfile
    from geometry_msgs.msg import PoseArray
    from std_msgs.msg import String
    import msg_tools
    second_params, out_path = sys.argv[1], sys.argv[2]
    rclpy.init()
    node = rclpy.create_node("hostile")
    tl = QoSProfile(depth=100, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    run = {}
    def on_prov(m):
        obj = json.loads(m.data)
        if not run and obj.get("package"):
            run.update(obj)
    node.create_subscription(String, "/flock/provenance", on_prov, QoSProfile(
        depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    bound = {}
    def on_ack(m):
        a = json.loads(m.data)
        bound[a["node"]] = a["run_id"]
    node.create_subscription(String, "/flock/ack", on_ack, QoSProfile(
        depth=10, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    status = node.create_publisher(String, "/flock/status", tl)
    prov = node.create_publisher(String, "/flock/provenance", tl)
    acks = node.create_publisher(String, "/flock/ack", QoSProfile(
        depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    poses = node.create_publisher(PoseArray, "/flock/poses", QoSProfile(depth=10))
    # the run is on, the analyzer and the recorder have taken it (their acks name it), and
    # every writer of ours is matched by both
    end = time.monotonic() + 60
    while time.monotonic() < end and not (
            run and all(bound.get(n) == run["run_id"] for n in ("/analyzer", "/recorder"))
            and min(p.get_subscription_count() for p in (status, prov, poses)) >= 2):
        rclpy.spin_once(node, timeout_sec=0.05)
    rid, forged = run["run_id"], "f0f0f0f0f0f0"
    status.publish(String(data=json.dumps({"node": "simulator", "event": "ready",
                                           "run_id": forged})))
    time.sleep(0.1)
    prov.publish(String(data=json.dumps(dict(run, run_id=forged))))
    time.sleep(0.1)
    bad = dict(run, params=dict(run["params"], frame_id="\ud800"))
    prov.publish(String(data=json.dumps(bad)))
    a = np.linspace(0, 6, 5)
    for k in range(5):
        poses.publish(msg_tools.encode_pose_array(np.zeros((5, 2)), np.stack(
            [np.cos(a), np.sin(a)], axis=1), k * 10**9, "world"))
    for k in range(3000):
        for name in ("/analyzer", "/recorder"):
            acks.publish(String(data=json.dumps({"node": name, "run_id": rid,
                                                 "frames": 2**62, "stamp_ns": 0})))
    sim = subprocess.run([sys.executable, "-m", "delay_vicsek_ros.nodes.simulator",
                          "--ros-args", "--params-file", second_params], timeout=60,
                         capture_output=True, text=True)
    json.dump({"run_id": rid, "second": sim.returncode}, open(out_path, "w"))
    node.destroy_node()
    rclpy.try_shutdown()
''')


def test_a_second_simulator_and_forged_messages_never_enter_the_run(tmp_path):
    """A bag and an analysis hold exactly their own run however many other publishers are on
    the topics; the conflicts are named (demo and node exit status, closing events, analyze)."""
    env = ros_env_for(new_domain_id())
    out = tmp_path / "demo"
    second = tmp_path / "second.yaml"
    second.write_text(yaml.safe_dump({"/**": {"ros__parameters": {
        "n_particles": 30, "steps": 60, "seed": 5, "exit_on_finish": True}}}))
    hostile = tmp_path / "hostile.py"
    hostile.write_text(HOSTILE)
    procs = RosProcesses(env, tmp_path / "logs")
    try:
        procs.script("hostile", hostile, second, tmp_path / "hostile.json")
        demo = subprocess.run(
            [sys.executable, "-m", "delay_vicsek_ros.cli", "demo", "--out", str(out), "--quiet",
             "--no-plot", "--set", "n_particles=60", "--set", "n_leaders=6",
             "--set", "leader_start=50", "--steps", "300", "--rate", "40",
             "--domain-id", env["ROS_DOMAIN_ID"]],
            env=env, capture_output=True, text=True, timeout=150, cwd=ROOT)
        assert procs.wait("hostile", 60) == 0, procs.log("hostile")[-3000:]
    finally:
        procs.stop_all()
    hostile_out = json.loads((tmp_path / "hostile.json").read_text())
    assert hostile_out["second"] == 0           # the second simulator ran its run to the end
    # the demo analysed its run (no nan), then failed with one line naming the conflict
    assert demo.returncode == 1, demo.stdout + demo.stderr
    assert "missing 0" in demo.stdout and "<κ>/σ      = nan" not in demo.stdout, demo.stdout
    err = demo.stderr.strip().splitlines()
    assert len(err) == 1 and "another publisher" in err[0] and "analyzer and recorder" in err[0]
    p = make_params(yaml.safe_load((tmp_path / "demo.logs" / "scenario.yaml").read_text())
                    ["/**"]["ros__parameters"])
    reader = msg_tools.BagReader(out)
    assert [m.data for m in reader.messages(B(I.POSES))] == reference_frames(p)
    clock = [msg_tools.decode_clock(m.data) for m in reader.messages(B(I.CLOCK))]
    assert clock == [p.stamp_ns(s) for s in range(p.steps + 1)]      # no step lost
    assert json.loads(reader.custom_data[PROVENANCE_KEY])["run_id"] == hostile_out["run_id"]
    assert [json.loads(msg_tools.decode_string(m.data))["run_id"]
            for m in reader.messages(B(I.PROVENANCE))] == [hostile_out["run_id"]]
    ev = statuses(out)
    summary = [e for e in ev if e["node"] == "analyzer" and e["event"] == "summary"][-1]
    assert summary["runs"] == [hostile_out["run_id"]] and summary["frames"] == p.steps + 1
    assert summary["missed"] == 0
    assert {"frame", "provenance", "simulator", "publisher"} <= set(summary["conflicts"])
    closed = [e for e in ev if e["node"] == "recorder" and e["event"] == "bag_closed"][-1]
    assert {"frame", "provenance", "simulator", "publisher"} <= set(closed["conflicts"])
    finished = [e for e in ev if e["node"] == "simulator" and e["event"] == "finished"
                and e["run_id"] == hostile_out["run_id"]]
    # (the simulator's ack queue is keep-last: of a flood it reads some, and refuses each)
    assert finished and finished[0]["warnings"]["ack_rejected"] >= 1
    assert not [e for e in ev if e["event"] in ("bag_rolled", "restart", "consumer_lost")]
    for name in ("analyzer", "recorder"):
        log = (tmp_path / "demo.logs" / f"{name}.log").read_text()
        assert "\nconflict: " in log and "Traceback" not in log
    proc = subprocess.run([sys.executable, "-m", "delay_vicsek_ros.cli", "analyze", str(out),
                           "--out", str(tmp_path / "analysis"), "--no-plots"],
                          capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    assert "conflict: bag" in proc.stdout and "recorder refused" in proc.stdout, proc.stdout
    report = json.loads((tmp_path / "analysis" / "summary.json").read_text())
    assert len(report["conflicts"]) == 1 and "frame" in report["conflicts"][0]


# ============================================================================== the fuzz
FUZZ = textwrap.dedent(r'''
    import json, math, random, sys, time
    import numpy as np
    import rclpy
    from rclpy.qos import QoSProfile, DurabilityPolicy
    from geometry_msgs.msg import PoseArray
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Float64, String
    import msg_tools
    count, out_path, expect = int(sys.argv[1]), sys.argv[2], json.loads(sys.argv[3])
    rng = random.Random(8)
    rclpy.init()
    node = rclpy.create_node("fuzz")
    tl = QoSProfile(depth=100, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    vol = QoSProfile(depth=100)
    string_topics = ["/flock/commands", "/flock/script", "/flock/ack", "/flock/status",
                     "/flock/provenance", "/leader/command"]
    pubs = {t: node.create_publisher(String, t, tl if t in ("/flock/script", "/flock/status",
            "/flock/provenance", "/flock/ack") else vol) for t in string_topics}
    raw = {"/flock/poses": node.create_publisher(PoseArray, "/flock/poses", vol),
           "/clock": node.create_publisher(Clock, "/clock", vol)}
    floats = {t: node.create_publisher(Float64, t, vol) for t in
              ("/leader/kick", "/leader/turn_rate", "/leader/hold", "/leader/bias")}
    # (leader/release is not fuzzed: an Empty has no content, and every release is a valid
    # command that changes the run)
    run = {"id": None}
    def on_provenance(m):          # the simulator's (before the fuzz starts), not ours
        try:
            obj = json.loads(m.data)
        except (ValueError, RecursionError):
            return
        if run["id"] is None and isinstance(obj, dict) and obj.get("package"):
            run["id"] = obj.get("run_id")
            run["provenance"] = obj
    node.create_subscription(String, "/flock/provenance", on_provenance,
                             QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    LIMITS = [0, -1, 2**63 - 1, -2**63, 2**63, 2**64 + 1, 10**30, "9" * 400, "1" * 5000,
              1.7976931348623157e308, 5e-324, -0.0, "1e400", "-1e400", "NaN", "Infinity",
              3.141592653589794, 100.0, 1e-300]
    KEYS = ["rule", "angle", "step", "in", "leaders", "node", "frames", "stamp_ns", "run_id",
            "event", "command", "applied_step", "params", "time_step_ns", "source", "commands",
            "record_every", "delay", "leader_start", "n_particles", "frame_id"]
    def number():
        v = rng.choice(LIMITS)
        return v if isinstance(v, str) else json.dumps(v)
    def text():
        n = rng.randrange(0, 12)
        return json.dumps("".join(char() if rng.random() < 0.2 else
                                  rng.choice("ab\"\\/\n\t{}[]") for _ in range(n)),
                          ensure_ascii=rng.random() < 0.5)
    def char():                      # any code point but the surrogates (not UTF-8)
        c = rng.randrange(0, 0x10FFFF - 0x800)
        return chr(c if c < 0xD800 else c + 0x800)
    def value(depth):
        r = rng.random()
        if depth > 5 or r < 0.3:
            return number()
        if r < 0.45:
            return text()
        if r < 0.5:
            return rng.choice(["true", "false", "null"])
        if r < 0.7:
            return "[" + ", ".join(value(depth + 1) for _ in range(rng.randrange(0, 5))) + "]"
        keys = rng.sample(KEYS, rng.randrange(0, 6))
        body = []
        for k in keys:
            if k == "rule":          # never a valid rule: a valid command would change the run
                body.append('"rule": ' + json.dumps(rng.choice(["spin", "", "KICK", "kick "])))
            else:
                body.append(json.dumps(k) + ": " + value(depth + 1))
        return "{" + ", ".join(body) + "}"
    def payload():
        r = rng.random()
        if r < 0.06:
            return "[" * rng.choice([17, 1000, 100000]) + "]" * rng.choice([0, 17])
        if r < 0.12:
            return "".join(chr(rng.randrange(32, 0xD7FF)) for _ in range(rng.randrange(1, 200)))
        if r < 0.15:
            return '"1"'
        return value(0)
    # -- the decoded fields: well-formed messages of every topic whose values are hostile
    # (and never a valid command of the run's steps, a plausible next frame, or a forged reset
    # of the real run: what no subscriber can tell from the simulator's own, see
    # docs/errors-and-limits.md)
    HEX = "0123456789abcdef"
    TEXTS = ["\ud800", "a\u0000b", "", "world", "x" * 300, "\U0010ffff", "map"]
    def run_id():
        return rng.choice(["", "ZZ", "\ud800", "".join(rng.choice(HEX) for _ in range(12))])
    def big():
        return rng.choice([0, -1, 1, 2**31, 2**32 - 1, 2**62, 2**63 - 1, 7, 10**12])
    def field_message():
        r = rng.random()
        if r < 0.2:                  # a well-formed PoseArray that is not the run's frame
            n = rng.choice([0, 1, 5, 100, 101])
            fid = rng.choice(["world", "map", "", "\U0010ffff"])
            stamp = rng.choice([0, -10**9, 10**9 + 1, 401 * 10**9, (2**31 - 1) * 10**9])
            if n == 100 and fid == "world" and stamp in (401 * 10**9,):
                stamp = 0            # (beyond the end; 0 is behind the run)
            pos = np.full((n, 2), rng.choice([0.0, 1e308, -1e308, 5e-324]))
            a = np.linspace(0, 6, n)
            head = np.stack([np.cos(a), np.sin(a)], axis=1)
            return raw["/flock/poses"], msg_tools.encode_pose_array(pos, head, stamp, fid)
        if r < 0.3:
            stamp = rng.choice([-10**9, 1, 10**9 + 7, (2**31 - 1) * 10**9, 0])
            return raw["/clock"], msg_tools.encode_clock(stamp)
        if r < 0.5:
            params = {"record_every": big() or 1, "delay": big(), "leader_start": big(),
                      "n_particles": rng.choice([1, 5, 100, 2**32 - 1, 2**32]),
                      "frame_id": rng.choice(TEXTS), "steps": big()}
            body = {"run_id": rng.choice([run_id(), run["id"]]), "time_step_ns": big() or 1,
                    "params": params, "package": "forged"}
            return pubs["/flock/provenance"], String(data=json.dumps(body))
        if r < 0.7:
            rid = rng.choice([run_id(), run["id"]])
            event = rng.choice(["ready", "started", "finished", "reset", "command_applied",
                                "summary", "bag_closed", "conflict"])
            body = {"node": rng.choice(["simulator", "analyzer", "recorder", "\ud800"]),
                    "event": event, "run_id": rid,
                    "next_run_id": run_id(), "applied_step": big(),
                    "conflicts": {"frame": big()}, "kind": "frame", "total": big(),
                    "command": {"rule": "bias", "angle": rng.choice([100.0, -4.0]),
                                "step": big(), "leaders": [0]}}
            if event == "reset" and rid == run["id"]:
                body["run_id"] = run_id()          # (a forged reset of the real run: see above)
            return pubs["/flock/status"], String(data=json.dumps(body))
        if r < 0.85:
            body = {"node": rng.choice(["/analyzer", "/recorder", "/\ud800"]),
                    "run_id": rng.choice([run["id"], "", run_id()]),
                    "frames": rng.choice([2**62, 2**63 - 1, 10**12]),
                    "stamp_ns": big()}
            return pubs["/flock/ack"], String(data=json.dumps(body))
        topic = rng.choice(["/flock/commands", "/flock/script", "/leader/command"])
        cmd = rng.choice([
            {"rule": "kick", "angle": 0.5, "in": 2**63 - 1},      # beyond int64 at the sim
            {"rule": "kick", "angle": 9.0, "step": 50, "leaders": [0]},
            {"rule": "bias", "angle": 0.1, "step": 50, "leaders": [100]},
            {"rule": "kick", "angle": 0.5, "step": 10**15, "leaders": [0]},  # never reached
        ])
        if rng.random() < 0.5:
            cmd = {"source": rng.choice(["live", "script"]), "node": rng.choice(TEXTS),
                   "seq": rng.choice([1, 2**63 - 1, 3]), "commands": [cmd]}
        text = json.dumps(cmd)
        if rng.random() < 0.2:                     # a key given twice
            text = text[:-1] + ', "angle": 0.1}'
        return pubs[topic], String(data=text)
    applied = []
    def on_status(m):
        try:
            e = json.loads(m.data)
        except (ValueError, RecursionError):
            return
        if isinstance(e, dict) and e.get("node") == "simulator" and \
                e.get("event") == "command_applied":
            applied.append(e)
    node.create_subscription(String, "/flock/status", on_status,
                             QoSProfile(depth=100, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    def wait_run():
        # the run has started and its bias is on: then the flood (a keep-last queue under a
        # flood drops the oldest events, and the analyzer learns sigma from one of them)
        end = time.monotonic() + 60
        while (run["id"] is None or not applied) and time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
    wait_run()
    def wait_matched():
        # the nodes' subscriptions to each fuzzed topic matched (a volatile message published
        # before its subscriber discovered this process is lost to it); our own subscriptions
        # to flock/status and flock/provenance count too
        own = {"/flock/status": 1, "/flock/provenance": 1}
        writers = {**pubs, **raw, **floats}
        end = time.monotonic() + 30
        while time.monotonic() < end:
            short = {t: writers[t].get_subscription_count() for t, n in expect.items()
                     if writers[t].get_subscription_count() < n + own.get(t, 0)}
            if not short:
                return {}
            rclpy.spin_once(node, timeout_sec=0.05)
        return short
    unmatched = wait_matched()
    sent = 0
    garbage = {"poses": 0}
    named = [  # hostile input, at the topics it once killed
        ("/flock/commands", '{"rule":"kick","angle":%s,"step":5,"leaders":[0]}' % ("9" * 400)),
        ("/flock/commands", '{"rule":"kick","angle":1,"step":%s,"leaders":[0]}' % ("1" * 5000)),
        ("/leader/command", "[" * 100000),
        ("/flock/ack", '{"node":"/analyzer","frames":1e400,"stamp_ns":0}'),
        ("/flock/status", '"1"'),
        ("/flock/provenance", '{"params":{},"time_step_ns":0}'),
        ("/flock/status", json.dumps({"node": "simulator", "event": "command_applied",
                                      "run_id": run["id"], "applied_step": 100,
                                      "command": {"rule": "bias", "angle": 100.0, "step": 100,
                                                  "leaders": [0]}})),
        ("/flock/status", json.dumps({"node": "simulator", "event": "command_applied",
                                      "run_id": run["id"], "applied_step": 100,
                                      "command": {"rule": "bias", "angle": 1e999, "step": 100,
                                                  "leaders": [0]}}).replace("Infinity", "NaN")),
    ]
    for topic, data in named:
        pubs[topic].publish(String(data=data)); sent += 1
    t0 = time.monotonic()
    while sent < count:
        r = rng.random()
        if r < 0.4:
            pub, data = field_message()
            if pub is raw["/flock/poses"]:
                garbage["poses"] += 1
                if garbage["poses"] > 40:
                    continue
            pub.publish(data)
        elif r < 0.66:
            pubs[rng.choice(string_topics)].publish(String(data=payload()))
        elif r < 0.7:                # a String of random bytes (invalid UTF-8, bad lengths)
            n = rng.randrange(0, 200)
            pubs[rng.choice(string_topics)].publish(
                bytes([0, 1, 0, 0]) + bytes(rng.randrange(256) for _ in range(n)))
        elif r < 0.82:
            topic = rng.choice(list(raw))
            if topic == "/flock/poses":
                # a keep-last queue under a flood drops the oldest messages, the run's frames
                # among them: keep the foreign ones on flock/poses (of both kinds) well below
                # queue_depth - max_in_flight, so that the bag has every frame
                garbage["poses"] += 1
                if garbage["poses"] > 40:
                    topic = "/clock"
            # (a Clock is 8 bytes: DDS refuses a longer payload for it)
            n = rng.randrange(0, 300 if topic == "/flock/poses" else 9)
            data = bytes([0, 1, 0, 0]) + bytes(rng.randrange(256) for _ in range(n))
            raw[topic].publish(data)
        else:
            v = rng.choice([math.nan, math.inf, -math.inf, 1e308, -7.0, 4.0])
            floats[rng.choice(list(floats))].publish(Float64(data=v))
        sent += 1
        if sent % 50 == 0:
            rclpy.spin_once(node, timeout_sec=0.001)
    # after the flood, a well-formed provenance of another run: the flood's random ones seldom
    # are, and the provenance subscriptions (keep-last, depth 1) may drop the few that are
    time.sleep(0.5)
    pubs["/flock/provenance"].publish(String(data=json.dumps(
        dict(run["provenance"], run_id="0123456789ab"))))
    sent += 1
    json.dump({"sent": sent, "seconds": time.monotonic() - t0, "run_id": run["id"],
               "unmatched": unmatched}, open(out_path, "w"))
    time.sleep(0.5)
    node.destroy_node()
    rclpy.try_shutdown()
''')


#: the topics FUZZ publishes to (relative names)
FUZZED = ("flock/commands", "flock/script", "flock/ack", "flock/status", "flock/provenance",
          "leader/command", "flock/poses", "clock", "leader/kick", "leader/turn_rate",
          "leader/hold", "leader/bias")


def test_fuzz_every_subscribed_topic_of_every_node(tmp_path):
    scenario = dict(n_particles=100, boundary="periodic", init="uniform", noise=0.1, delay=2,
                    leader_rule="bias", n_leaders=5, turn_angle=0.2, leader_start=20,
                    steps=400, seed=9)
    p = make_params(scenario)
    bag = tmp_path / "bag"
    ros = params_files(tmp_path, scenario, {
        "/simulator": dict(PIPELINE["simulator"], rate_hz=50.0, ack_timeout=30.0),
        "/analyzer": PIPELINE["analyzer"],
        "/recorder": {"output": str(bag), "topics": ",".join(
            t for t in I.RECORDED_BY_DEFAULT if t != I.POSES) + ",flock/poses"}})
    fuzz = tmp_path / "fuzz.py"
    fuzz.write_text(FUZZ)
    procs = RosProcesses(ros_env_for(new_domain_id()), tmp_path / "logs")
    nodes = ("recorder", "analyzer", "leader_controller", "simulator")
    try:
        for name in nodes:
            procs.node(name, *ros)
        recorded = set(t for t in I.RECORDED_BY_DEFAULT if t != I.POSES) | {I.POSES}
        expect = {f"/{t.name}": len(set(t.subscribers) - {"user"}
                                    | ({"recorder"} if t.name in recorded else set()))
                  for t in I.INTERFACE if t.name in FUZZED}
        procs.script("fuzz", fuzz, 2500, tmp_path / "fuzz.json", json.dumps(expect))
        assert procs.wait("fuzz", 120) == 0, procs.log("fuzz")[-3000:]
        for name in nodes[:3]:
            assert procs.running(name), f"{name} died:\n{procs.log(name)[-3000:]}"
        assert procs.wait("simulator", 120) == 0, procs.log("simulator")[-3000:]
        codes = stop_pipeline(procs, ["leader_controller", "analyzer", "recorder"])
        # the frame consumers met another publisher's messages: status 3 and one line
        assert codes == {"leader_controller": 0, "analyzer": 3, "recorder": 3}, \
            {n: procs.log(n)[-1500:] for n in codes}
        for name in ("analyzer", "recorder"):
            assert "\nconflict: " in procs.log(name) and "Traceback" not in procs.log(name)
    finally:
        procs.stop_all()
    fz = json.loads((tmp_path / "fuzz.json").read_text())
    assert fz["sent"] >= 2500
    assert fz["unmatched"] == {}, fz["unmatched"]    # every node heard the flood
    reader = msg_tools.BagReader(bag)
    ref = reference_frames(p)
    frames = [m.data for m in reader.messages(B(I.POSES))]
    assert frames == ref                 # exactly the run's frames: nothing foreign mixed in
    prov = json.loads(reader.custom_data[PROVENANCE_KEY])
    assert prov["run_id"] == fz["run_id"] and prov["seed"] == p.seed
    ev = statuses(bag)
    summary = [e for e in ev if e["node"] == "analyzer" and e["event"] == "summary"][-1]
    assert summary["frames"] >= p.steps + 1
    # σ never moved by the fuzz: the analyzer's response = the offline one from the bag
    heads = np.stack([msg_tools.decode_pose_array(f).headings for f in ref])
    kappa = observables.curvature(observables.mean_heading(heads))
    offline = kappa[np.arange(1, p.steps + 1) >= p.leader_start].mean() / p.bias_strength
    resp = [msg_tools.decode_vector3_stamped(m.data) for m in
            reader.messages(B(I.RESPONSE_STAMPED))]
    last = max(resp, key=lambda v: v.stamp_ns)
    assert last.stamp_ns == p.stamp_ns(p.steps)
    assert last.xyz[1] == pytest.approx(p.bias_strength, rel=1e-12)
    assert last.xyz[0] == pytest.approx(offline, rel=1e-9)
    # the rejections: flock/status is keep-last, so a recorder behind the flood may drop some
    # of them (on a loaded machine all); the closing events count every one, as the logs do
    finished = [e for e in ev if e["node"] == "simulator" and e["event"] == "finished"][-1]
    for node, event, closing in (("analyzer", "message_rejected", summary),
                                 ("simulator", "command_rejected", finished)):
        counted = closing["warnings"].get(event, 0)
        recorded = sum(e["event"] == event for e in ev if e["node"] == node)
        assert counted >= 1 and recorded <= counted, (node, event, counted, recorded)
    log = (tmp_path / "logs" / "analyzer.log").read_text(errors="replace")
    logged = log.count('"event": "message_rejected"')
    assert summary["warnings"]["message_rejected"] == logged
    # foreign frames, provenances and announcements never entered the run, and are named
    assert summary["runs"] == [fz["run_id"]] and summary["frames"] == p.steps + 1
    assert {"frame", "provenance", "simulator", "publisher"} <= set(summary["conflicts"])
    closed = [e for e in ev if e["node"] == "recorder" and e["event"] == "bag_closed"][-1]
    assert closed["messages"]["/flock/poses"] == p.steps + 1
    assert {"frame", "provenance", "clock", "publisher"} <= set(closed["conflicts"])
    from delay_vicsek_ros.experiments.conflicts import bag_conflicts
    (named,) = bag_conflicts(bag)
    assert "frame" in named and "provenance" in named, named


# ========================================================================= recorder failure
LIMITED = textwrap.dedent('''
    import resource, sys
    limit = int(sys.argv[1])
    resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))   # "the disk is full" at limit
    from delay_vicsek_ros.nodes.recorder import main
    sys.exit(main(["recorder"] + sys.argv[2:]))
''')


def test_a_full_disk_ends_the_recorder_cleanly_with_a_readable_bag(tmp_path, ros_env):
    p = make_params(dict(FLOCK, seed=3, steps=400))
    bag = tmp_path / "bag"
    ros = params_files(tmp_path, p.to_dict(), {
        "/simulator": {"rate_hz": 200.0, "min_subscribers": 1},
        "/recorder": {"output": str(bag), "compression": "none", "chunk_size": 20_000}})
    script = tmp_path / "limited.py"
    script.write_text(LIMITED)
    procs = RosProcesses(ros_env, tmp_path / "logs")
    try:
        procs.script("recorder", script, 150_000, "--ros-args", *ros)
        procs.node("simulator", *ros)
        rc = procs.wait("recorder", 60)
        log = procs.log("recorder")
    finally:
        procs.stop_all()
    assert rc == 1, log[-3000:]
    assert '"event": "recording_failed"' in log and "File too large" in log
    assert "Traceback" not in log
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    reader = msg_tools.BagReader(bag, recover=True)
    frames = list(reader.messages(B(I.POSES)))
    counted = {t["topic_metadata"]["name"]: t["message_count"]
               for t in meta["topics_with_message_count"]}
    assert 0 < len(frames) == counted[B(I.POSES)]          # what was flushed, all readable
    ref = reference_frames(p, [])          # (no leader_controller: no command)
    assert [m.data for m in frames] == ref[:len(frames)]


def test_an_output_path_that_cannot_be_created_is_one_line(ros_env, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    proc = subprocess.run([sys.executable, "-m", "delay_vicsek_ros.nodes.recorder", "--ros-args",
                           "-p", f"output:={blocker / 'bag'}"], env=ros_env,
                          capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert proc.returncode == 2, proc.stderr
    assert "cannot create bag directory" in proc.stderr and "Traceback" not in proc.stderr
    proc = subprocess.run([sys.executable, "-m", "delay_vicsek_ros.nodes.analyzer", "--ros-args",
                           "--params-file", str(tmp_path / "missing.yaml")], env=ros_env,
                          capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.strip().splitlines() == [
        f"error: --params-file {tmp_path / 'missing.yaml'}: no such readable file"]
