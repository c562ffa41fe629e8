"""The ROS 2 nodes as separate processes over real DDS on loopback (conftest: own domain id).

* run A — a scripted kick through simulator + leader_controller + analyzer + recorder, as fast
  as the flow control allows: /flock/poses in the bag equal, byte for byte, the batch run of the
  same config and seed; the analyzer's Φ, Φ̄, κ and relaxation time equal the offline values from
  the bag; the bag reads back with rosbags and with mcap + mcap_ros2, counts = metadata.yaml,
  every stamp is sim time.
* run B — live commands from a separate rclpy process (via the leader_controller's /leader/kick,
  directly on /flock/commands with an explicit step, and one for a step already past) take
  effect at the step they name (bytes equal to the engine with those commands), the late one
  at the next step and reported; bad commands are reported on /flock/status and the simulator
  keeps running; services start/reset/step; a bad live η is rejected with the range.
* run C — the analyzer detects missed frames and refuses a malformed one; a SIGKILLed recorder
  leaves a bag readable up to its last chunk.
* bad parameters end a node with a one-line error; ``delay-vicsek demo`` end to end.
"""
from __future__ import annotations

import json
import math
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

import msg_tools
from delay_vicsek_ros import Simulation, make_params, observables
from delay_vicsek_ros.analysis import relaxation_time
from delay_vicsek_ros.batch import record_run
from delay_vicsek_ros.engine import LeaderCommand
from delay_vicsek_ros.nodes import interface as I

from conftest import ROOT, RosProcesses, new_domain_id, ros_env_for, wait_until

KICK = dict(n_particles=100, flock_diameter=6.0, speed=0.5, noise=0.05, delay=3,
            leader_rule="kick", turn_angle=1.0, leader_start=0, steps=300, seed=7)


#: the live-command run: long enough that the probe's commands (the kick now + lead_steps, the
#: hold 60 steps later) fall inside it on a loaded machine (the probe takes ~150 steps to get
#: there, at 60 frames/s)
LIVE = dict(KICK, steps=600)


def B(topic: str) -> str:
    """A topic's name in a bag (the recorder stores names relative to its namespace)."""
    return "/" + topic


def write_params(path: Path, scenario: dict, nodes: dict | None = None) -> list[str]:
    """Scenario as a /** params file (+ a node file); returns the --ros-args for the nodes."""
    scen = path / "scenario.yaml"
    scen.write_text(yaml.safe_dump({"/**": {"ros__parameters": scenario}}))
    args = ["--params-file", str(scen)]
    if nodes:
        nf = path / "nodes.yaml"
        nf.write_text(yaml.safe_dump({f"/{k}": {"ros__parameters": v}
                                      for k, v in nodes.items()}))
        args += ["--params-file", str(nf)]
    return args


def bag_status(bag: Path) -> list[dict]:
    reader = msg_tools.BagReader(bag)
    return [json.loads(msg_tools.decode_string(m.data)) for m in reader.messages(B(I.STATUS))]


def reference_frames(params, commands=None) -> list[bytes]:
    sim = Simulation(params, commands=commands)
    return [msg_tools.encode_pose_array(pos, head, params.stamp_ns(s), params.frame_id)
            for s, pos, head in sim.iterate(params.steps, params.record_every)]


def vectors(reader, topic):
    out = [msg_tools.decode_vector3_stamped(m.data) for m in reader.messages(topic)]
    return (np.array([v.stamp_ns for v in out], dtype=np.int64),
            np.array([v.xyz for v in out]).reshape(-1, 3))


# ==================================================================================== run A
@pytest.fixture(scope="module")
def run_a(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("run_a")
    bag = tmp / "bag"
    ros = write_params(tmp, KICK, {
        "simulator": {"consumers": "analyzer,recorder", "wait_for_script": True,
                      "exit_on_finish": True},
        "analyzer": {"wait_for_subscribers": 1, "wait_for_script": True,
                     "relaxation_window": 150},
        "recorder": {"output": str(bag), "flush_period": 0.2, "compression": "zstd"}})
    procs = RosProcesses(ros_env_for(new_domain_id()), tmp / "logs")
    try:
        for name in ("recorder", "analyzer", "leader_controller", "simulator"):
            procs.node(name, *ros)
        rc = procs.wait("simulator", 90)
        assert rc == 0, procs.log("simulator")[-3000:]
        codes = {n: procs.stop(n) for n in ("leader_controller", "analyzer")}
        codes["recorder"] = procs.stop("recorder", 30)
        assert codes == {"leader_controller": 0, "analyzer": 0, "recorder": 0}, \
            {n: procs.log(n)[-2000:] for n in codes}
    finally:
        procs.stop_all()
    batch = tmp / "batch"
    record_run(make_params(KICK), batch)
    return bag, batch


def test_scripted_kick_through_the_nodes_equals_the_batch_run_bit_for_bit(run_a):
    bag, batch = run_a
    live = [m for m in msg_tools.BagReader(bag).messages(B(I.POSES))]
    ref = [m for m in msg_tools.BagReader(batch).messages(B(I.POSES))]
    assert len(live) == len(ref) == KICK["steps"] + 1
    assert [m.log_time_ns for m in live] == [m.log_time_ns for m in ref]
    for k, (a, b) in enumerate(zip(live, ref)):
        assert a.data == b.data, f"frame {k} differs"
    # the kick happened at step 0: the leader's heading in frame 0 is rotated by 1 rad
    f0 = msg_tools.decode_pose_array(live[0].data)
    assert f0.yaw[0] == pytest.approx(1.0, abs=1e-12)
    status = bag_status(bag)
    applied = [e for e in status if e["event"] == "command_applied"]
    assert [e["applied_step"] for e in applied] == [0]
    assert not [e for e in status if e["event"] in ("command_late", "missed_frames",
                                                       "dropped")]


def test_provenance_is_the_batch_provenance_with_source_live(run_a):
    bag, batch = run_a
    live = json.loads(msg_tools.BagReader(bag).custom_data["delay_vicsek_ros.provenance"])
    ref = json.loads(msg_tools.BagReader(batch).custom_data["delay_vicsek_ros.provenance"])
    assert live["source"] == "live" and ref["source"] == "batch"
    for key in ("params", "seed", "leaders", "commands", "time_step_ns"):
        assert live[key] == ref[key], key


def test_analyzer_outputs_equal_the_offline_values_from_the_bag(run_a):
    bag, _ = run_a
    reader = msg_tools.BagReader(bag)
    series = msg_tools.read_pose_frames(bag)
    mean = observables.mean_heading(series.headings)
    phi = observables.polarization(series.headings)
    kappa = observables.curvature(mean)
    stamps, order = vectors(reader, B(I.ORDER))
    assert np.array_equal(stamps, series.stamps_ns)
    assert np.array_equal(order[:, :2], mean)          # exactly the same floats
    assert np.array_equal(order[:, 2], phi)
    stamps, curv = vectors(reader, B(I.CURVATURE))
    assert np.array_equal(stamps, series.stamps_ns[1:])
    assert np.array_equal(curv[:, 0], kappa)
    # running statistics over every frame (transient = leader_start = 0)
    assert curv[-1, 1] == pytest.approx(kappa.mean(), rel=1e-9, abs=1e-15)
    assert curv[-1, 2] == pytest.approx(kappa.var(), rel=1e-9, abs=1e-18)
    # relaxation time after the kick at step 0, window 150 steps
    stamps, relax = vectors(reader, B(I.RELAXATION))
    assert len(relax) == 1 and stamps[0] == 150 * 10**9
    steps = series.stamps_ns // 10**9
    keep = steps <= 150
    res = relaxation_time(phi[keep], steps[keep].astype(float), 0.99)
    assert np.array_equal(relax[0], [res.time, 0.0, res.plateau], equal_nan=True)


def test_bag_reads_back_with_rosbags_and_mcap_ros2_counts_equal_metadata(run_a):
    bag, _ = run_a
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap"
    expected = {t["topic_metadata"]["name"]: t["message_count"]
                for t in meta["topics_with_message_count"]}
    assert expected[B(I.POSES)] == expected[B(I.CLOCK)] == expected[B(I.ORDER)] == KICK["steps"] + 1
    assert expected[B(I.CURVATURE)] == KICK["steps"]
    assert sum(expected.values()) == meta["message_count"]
    for t in meta["topics_with_message_count"]:
        assert t["topic_metadata"]["type_description_hash"].startswith("RIHS01_")
        assert t["topic_metadata"]["offered_qos_profiles"], t
    latched = {t["topic_metadata"]["name"]: t["topic_metadata"]["offered_qos_profiles"][0]
               ["durability"] for t in meta["topics_with_message_count"]}
    assert latched[B(I.PROVENANCE)] == "transient_local" and latched[B(I.POSES)] == "volatile"
    assert msg_tools.BagReader(bag).check_counts() == expected

    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    counts: dict[str, int] = {}
    with Reader(bag) as reader:
        for conn, t, raw in reader.messages():
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
            msg = store.deserialize_cdr(raw, conn.msgtype)
            if conn.topic == B(I.POSES):
                assert len(msg.poses) == KICK["n_particles"]
                assert msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec == t
    assert counts == expected

    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    counts = {}
    clock = []
    with open(bag / f"{bag.name}_0.mcap", "rb") as fh:
        for _, channel, message, decoded in make_reader(
                fh, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            # sim time, never wall time: every stamp lies within [0, steps] s
            assert 0 <= message.log_time <= KICK["steps"] * 10**9
            if channel.topic == B(I.CLOCK):
                clock.append(decoded.clock.sec)
    assert counts == expected
    assert clock == list(range(KICK["steps"] + 1))


# ==================================================================================== run B
PROBE_B = textwrap.dedent('''
    import json, math, sys, time
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from rcl_interfaces.srv import SetParameters
    from std_msgs.msg import Float64, String
    from std_srvs.srv import Trigger
    import msg_tools
    from delay_vicsek_ros.nodes import interface as I

    out_path = sys.argv[1]
    rclpy.init()
    node = rclpy.create_node("probe_b")
    ex = SingleThreadedExecutor(); ex.add_node(node)
    state = {"step": -1, "events": []}
    def on_clock(data):
        state["step"] = msg_tools.decode_clock(data) // 10**9
    def on_status(msg):
        state["events"].append(json.loads(msg.data))
    node.create_subscription(String, I.STATUS, on_status, I.qos("events"))
    from rosgraph_msgs.msg import Clock
    node.create_subscription(Clock, I.CLOCK, on_clock, I.qos("frames"), raw=True)
    kick = node.create_publisher(Float64, I.LEADER_KICK, I.qos("input"))
    cmds = node.create_publisher(String, I.COMMANDS, I.qos("commands"))
    result = {}

    def spin_until(pred, timeout, what):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
            if pred():
                return
        raise SystemExit(f"probe: timed out waiting for {what}")

    def sim_events(name):
        return [e for e in state["events"] if e.get("node") == "simulator"
                and e.get("event") == name]

    spin_until(lambda: state["step"] >= 20 and kick.get_subscription_count() >= 1
               and cmds.get_subscription_count() >= 1, 30, "step 20 and matched publishers")
    # (the controller stamps live commands from the clock: wait until it has one)
    spin_until(lambda: [e for e in state["events"] if e.get("node") == "leader_controller"
                        and e.get("event") == "clock_received"], 30, "the controller's clock")
    for bad in ("this is not json", json.dumps({"rule": "spin", "angle": 1.0, "step": 500,
                                                "leaders": [0]}),
                json.dumps({"rule": "kick", "angle": 0.5, "step": 500, "leaders": [9999]}),
                json.dumps({"rule": "kick", "angle": 7.0, "step": 500, "leaders": [0]})):
        cmds.publish(String(data=bad))
    spin_until(lambda: len(sim_events("command_rejected")) >= 4, 10, "4 rejections")
    result["rejected"] = [e["reason"] for e in sim_events("command_rejected")]
    result["step_at_kick"] = state["step"]
    kick.publish(Float64(data=0.8))               # via the leader_controller: now + lead_steps
    spin_until(lambda: sim_events("command_applied"), 10, "the kick applied")
    s1 = sim_events("command_applied")[0]["applied_step"]
    result["kick_applied"] = s1
    cmds.publish(String(data=json.dumps({"rule": "hold", "angle": 0.3, "step": s1 + 60,
                                         "leaders": [0]})))
    spin_until(lambda: len(sim_events("command_applied")) >= 2, 10, "the hold applied")
    cmds.publish(String(data=json.dumps({"rule": "release", "angle": 0.0, "step": 5,
                                         "leaders": [0]})))
    spin_until(lambda: sim_events("command_late"), 10, "the late report")
    spin_until(lambda: sim_events("finished"), 30, "finished")

    def call(name, srv_type, req, timeout=10):
        cli = node.create_client(srv_type, name)
        if not cli.wait_for_service(timeout_sec=timeout):
            raise SystemExit(f"probe: no service {name}")
        fut = cli.call_async(req)
        spin_until(fut.done, timeout, name)
        return fut.result()

    r = call("/simulator/start", Trigger, Trigger.Request())
    result["start_after_finish"] = [r.success, r.message]
    r = call("/simulator/reset", Trigger, Trigger.Request())
    result["reset"] = [r.success, r.message]
    result["steps"] = []
    for _ in range(2):
        r = call("/simulator/step", Trigger, Trigger.Request())
        result["steps"].append([r.success, r.message])

    def set_param(p):
        r = call("/simulator/set_parameters", SetParameters,
                 SetParameters.Request(parameters=[p.to_parameter_msg()]))
        return [r.results[0].successful, r.results[0].reason]
    result["eta_5"] = set_param(Parameter("noise", Parameter.Type.DOUBLE, 5.0))
    result["eta_nan"] = set_param(Parameter("noise", Parameter.Type.DOUBLE, math.nan))
    result["delay"] = set_param(Parameter("delay", Parameter.Type.INTEGER, 4))
    result["eta_int"] = set_param(Parameter("noise", Parameter.Type.INTEGER, 0))
    result["eta_ok"] = set_param(Parameter("noise", Parameter.Type.DOUBLE, 0.2))
    spin_until(lambda: any(e["noise"] == 0.2 for e in sim_events("noise_changed")), 5,
               "noise_changed")
    result["noise_changed"] = sim_events("noise_changed")[-1]
    with open(out_path, "w") as fh:
        json.dump(result, fh)
    node.destroy_node()
    rclpy.try_shutdown()
''')


@pytest.fixture(scope="module")
def run_b(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("run_b")
    bag = tmp / "bag"
    ros = write_params(tmp, LIVE, {
        "simulator": {"consumers": "recorder", "rate_hz": 60.0},
        "leader_controller": {"script": False, "lead_steps": 80},
        "recorder": {"output": str(bag), "follow_runs": True}})
    probe = tmp / "probe_b.py"
    probe.write_text(PROBE_B)
    out = tmp / "probe_b.json"
    procs = RosProcesses(ros_env_for(new_domain_id()), tmp / "logs")
    try:
        procs.node("recorder", *ros)
        procs.node("leader_controller", *ros)
        procs.script("probe", probe, out)
        procs.node("simulator", *ros)
        rc = procs.wait("probe", 90)
        assert rc == 0, procs.log("probe")[-3000:] + procs.log("simulator")[-3000:]
        assert procs.running("simulator"), "a bad command or parameter stopped the simulator"
        codes = {n: procs.stop(n) for n in ("leader_controller", "simulator")}
        codes["recorder"] = procs.stop("recorder", 30)
        assert codes == {"leader_controller": 0, "simulator": 0, "recorder": 0}, \
            {n: procs.log(n)[-2000:] for n in codes}
    finally:
        procs.stop_all()
    return bag, json.loads(out.read_text())


def test_live_commands_take_effect_at_the_step_they_name(run_b):
    bag, res = run_b
    p = make_params(LIVE)
    status = bag_status(bag)
    applied = [e for e in status if e["node"] == "simulator" and e["event"] == "command_applied"]
    assert [e["command"]["rule"] for e in applied] == ["kick", "hold", "release"]
    kick, hold, release = applied
    # the controller stamped the kick now + lead_steps (80); the hold named its own step
    assert kick["applied_step"] == kick["command"]["step"] >= res["step_at_kick"] + 70
    assert hold["applied_step"] == hold["command"]["step"] == kick["applied_step"] + 60
    late = [e for e in status if e["node"] == "simulator" and e["event"] == "command_late"]
    assert len(late) == 1 and late[0]["requested_step"] == 5
    assert release["applied_step"] == late[0]["applied_step"] > hold["applied_step"]
    commands = [LeaderCommand(e["command"]["rule"], e["command"]["angle"], e["applied_step"],
                              tuple(e["command"]["leaders"])) for e in applied]
    assert commands[0].angle == 0.8
    ref = reference_frames(p, commands)
    ref_none = reference_frames(p, [])
    by_stamp: dict[int, list[bytes]] = {}
    for m in msg_tools.BagReader(bag).messages(B(I.POSES)):
        by_stamp.setdefault(m.log_time_ns, []).append(m.data)
    assert sorted(by_stamp) == [p.stamp_ns(s) for s in range(p.steps + 1)]
    s1 = kick["applied_step"]
    # after ~/reset two ~/step calls published steps 0 and 1 again, identical: one run per bag,
    # so they are in the second bag
    second = [m for m in msg_tools.BagReader(str(bag) + "_run2").messages(B(I.POSES))]
    assert [m.log_time_ns for m in second] == [p.stamp_ns(0), p.stamp_ns(1)]
    assert [m.data for m in second] == ref[:2]
    for step in range(p.steps + 1):
        frames = by_stamp[p.stamp_ns(step)]
        assert len(frames) == 1
        assert all(f == ref[step] for f in frames), f"step {step}"
        # nothing changed before the kick's step, everything from it on
        assert (ref[step] == ref_none[step]) == (step < s1), step
    y_before = msg_tools.decode_pose_array(ref[s1 - 1]).yaw[0]
    y_at = msg_tools.decode_pose_array(ref[s1]).yaw[0]
    y_free = msg_tools.decode_pose_array(ref_none[s1]).yaw[0]
    assert math.remainder(y_at - y_free, 2 * math.pi) == pytest.approx(0.8, abs=1e-9)
    assert y_before == msg_tools.decode_pose_array(ref_none[s1 - 1]).yaw[0]


def test_bad_commands_are_reported_and_the_simulator_keeps_running(run_b):
    _, res = run_b
    reasons = res["rejected"]
    assert len(reasons) == 4
    assert "not valid JSON" in reasons[0]
    assert "'spin' is not one of" in reasons[1]
    assert "[9999] out of range [0, 99]" in reasons[2]
    assert "angle 7.0 must be finite, in [-pi, pi]" in reasons[3]
    # ... and afterwards the kick, hold and release were applied and the run finished


def test_services_start_reset_step(run_b):
    _, res = run_b
    assert res["start_after_finish"][0] is False and "reset" in res["start_after_finish"][1]
    assert res["reset"][0] is True
    assert res["steps"] == [[True, "published step 0"], [True, "published step 1"]]


def test_bad_live_eta_is_rejected_with_the_range(run_b):
    _, res = run_b
    ok, reason = res["eta_5"]
    assert not ok and "noise" in reason and "out of range" in reason and "3.14159" in reason
    ok, reason = res["eta_nan"]
    assert not ok and "noise" in reason
    ok, reason = res["delay"]
    assert not ok and "read-only" in reason
    assert res["eta_int"] == [True, ""]          # 0 (an integer) is taken as 0.0
    assert res["eta_ok"] == [True, ""]
    assert res["noise_changed"]["noise"] == 0.2


# ==================================================================================== run C
PROBE_C = textwrap.dedent('''
    import json, sys, time
    import numpy as np
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from geometry_msgs.msg import PoseArray
    from std_msgs.msg import String
    import msg_tools
    from delay_vicsek_ros.nodes import interface as I

    out_path = sys.argv[1]
    rclpy.init()
    node = rclpy.create_node("probe_c")
    ex = SingleThreadedExecutor(); ex.add_node(node)
    events, acks = [], {}
    node.create_subscription(String, I.STATUS, lambda m: events.append(json.loads(m.data)),
                             I.qos("events"))
    def on_ack(m):
        a = json.loads(m.data)
        acks[a["node"].lstrip("/")] = a["frames"]
    node.create_subscription(String, I.ACK, on_ack, I.qos("ack", 10))
    pub = node.create_publisher(PoseArray, I.POSES, I.qos("frames"))
    def spin_until(pred, timeout, what):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
            if pred():
                return
        raise SystemExit(f"probe: timed out waiting for {what}; acks {acks}")
    spin_until(lambda: pub.get_subscription_count() >= 2 and "analyzer" in acks
               and "recorder" in acks, 30, "analyzer and recorder")
    rng = np.random.default_rng(3)
    pos = rng.random((50, 2))
    sent = 0
    for step in (0, 1, 2, 5, 6, "bad", 10, 11):
        if step == "bad":
            pub.publish(b"\\x00\\x01\\x00\\x00garbage")
        else:
            a = rng.random(50) * 6.0
            head = np.stack([np.cos(a), np.sin(a)], axis=1)
            pub.publish(msg_tools.encode_pose_array(pos, head, step * 10**9, "world"))
        sent += 1
        spin_until(lambda: acks.get("recorder", 0) >= sent, 10, f"recorder ack {sent}")
    spin_until(lambda: acks.get("analyzer", 0) >= 7, 10, "analyzer acks")
    spin_until(lambda: len([e for e in events if e.get("event") == "missed_frames"]) >= 2, 10,
               "missed-frame reports")
    with open(out_path, "w") as fh:
        json.dump({"events": events, "sent": sent}, fh)
    time.sleep(0.8)                          # > the recorder's flush_period
    node.destroy_node()
    rclpy.try_shutdown()
''')


def test_missed_frames_are_detected_and_a_killed_recorder_leaves_a_readable_bag(
        ros_procs, tmp_path):
    bag = tmp_path / "bag"
    ros = write_params(tmp_path, {"n_particles": 50}, {
        "recorder": {"output": str(bag), "flush_period": 0.3, "topics": I.POSES}})
    probe = tmp_path / "probe_c.py"
    probe.write_text(PROBE_C)
    out = tmp_path / "probe_c.json"
    ros_procs.node("recorder", *ros)
    ros_procs.node("analyzer", *ros)
    ros_procs.script("probe", probe, out)
    assert ros_procs.wait("probe", 60) == 0, ros_procs.log("probe") + ros_procs.log("analyzer")
    assert ros_procs.running("analyzer") and ros_procs.running("recorder")
    res = json.loads(out.read_text())
    missed = [e for e in res["events"] if e["event"] == "missed_frames"]
    assert [(e["first_missing"], e["last_missing"], e["count"]) for e in missed] == \
        [(3, 4, 2), (7, 9, 3)]
    assert missed[-1]["total"] == 5
    # the malformed one is not a frame of any run: refused as another publisher's
    rejected = [e for e in res["events"] if e["event"] == "conflict"]
    assert len(rejected) == 1 and "not a frame of the run" in rejected[0]["reason"]
    ros_procs.kill("recorder")                       # SIGKILL: no chance to close the bag
    with pytest.raises(msg_tools.BagError, match="recover=True"):
        msg_tools.BagReader(bag)
    reader = msg_tools.BagReader(bag, recover=True)
    assert not reader.recovery.complete
    data = [m.data for m in reader.messages(B(I.POSES))]
    assert len(data) == res["sent"]                  # everything up to the last flush
    # recorded as received (DDS pads the payload to 4 bytes and notes it in the options)
    assert [d[4:11] for d in data if len(d) < 16] == [b"garbage"]
    # the analyzer (still running) summarises on SIGINT, and names the conflict (status 3)
    assert ros_procs.stop("analyzer") == 3
    log = ros_procs.log("analyzer")
    assert '"missed": 5' in log and "\nconflict: " in log and "frame 1" in log


# ========================================================== exit_on_finish follows the run
PROBE_D = textwrap.dedent('''
    import json, sys, time
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from geometry_msgs.msg import PoseArray
    from std_msgs.msg import String
    from delay_vicsek_ros.nodes import interface as I
    from delay_vicsek_ros.nodes.protocol import Ack, encode_ack

    marker, n_frames = sys.argv[1], int(sys.argv[2])
    rclpy.init()
    node = rclpy.create_node("probe")
    ex = SingleThreadedExecutor(); ex.add_node(node)
    seen = {"frames": 0, "run_id": None}
    def on_prov(m):
        seen["run_id"] = json.loads(m.data)["run_id"]
    def on_frame(data):
        seen["frames"] += 1
    node.create_subscription(PoseArray, I.POSES, on_frame, I.qos("frames"), raw=True)
    node.create_subscription(String, I.STATUS, lambda m: None, I.qos("events"))
    node.create_subscription(String, I.PROVENANCE, on_prov, I.qos("latched"))
    pub = node.create_publisher(String, I.ACK, I.qos("ack"))
    def ack(frames, run_id):
        pub.publish(String(data=encode_ack(Ack("/probe", run_id, frames, 0))))
    def spin(seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.02)
    ack(0, "")                                   # hello
    acked = 0
    end = time.monotonic() + 60
    while acked < n_frames and time.monotonic() < end:
        spin(0.05)
        if seen["frames"] > acked:               # every frame, but not naming the run
            acked = seen["frames"]
            ack(acked, "")
    open(marker, "w").write(json.dumps(seen))
    spin(5.0)                                    # the simulator must still be there
    ack(acked, seen["run_id"])                   # now naming the run
    spin(3.0)
    node.destroy_node()
    rclpy.try_shutdown()
''')


def test_exit_on_finish_waits_until_a_consumer_names_the_run(ros_procs, tmp_path):
    """A consumer that follows flock/provenance has taken the run's provenance (the recorder:
    into the bag) once its ack names the run: a simulator with exit_on_finish waits for that,
    not only for the acks of the frames (it was a race: a recorder whose provenance and status
    subscriptions matched late lost the bag's provenance to a simulator already gone)."""
    ros = write_params(tmp_path, {"n_particles": 20, "steps": 30}, {
        "simulator": {"consumers": "probe", "exit_on_finish": True, "ack_timeout": 60.0}})
    probe = tmp_path / "probe_d.py"
    probe.write_text(PROBE_D)
    marker = tmp_path / "acked_all"
    ros_procs.script("probe", probe, marker, 31)
    ros_procs.node("simulator", *ros)
    wait_until(marker.exists, 60, "the probe's acks of every frame")
    seen = json.loads(marker.read_text())
    assert seen["frames"] == 31 and seen["run_id"]
    time.sleep(1.0)               # the old rule exited within 0.05 s here; the ack comes at 5 s
    assert ros_procs.running("simulator"), ros_procs.log("simulator")[-2000:]
    assert ros_procs.wait("simulator", 30) == 0, ros_procs.log("simulator")[-2000:]
    assert "consumer_lost" not in ros_procs.log("simulator")


# ============================================================================ bad parameters
@pytest.mark.parametrize("node, arg, message", [
    ("simulator", "noise:=5.0", "parameter 'noise' = 5.0 is out of range: valid range [0, pi]"),
    ("simulator", "rate_hz:=-1.0", "parameter 'rate_hz' = -1.0 is out of range"),
    ("analyzer", "n_leaders:=100", "parameter 'n_leaders' = 100 exceeds n_particles = 30"),
    ("recorder", "topics:=~/poses", "are not topic names"),
])
def test_bad_parameters_end_a_node_with_one_line(ros_env, tmp_path, node, arg, message):
    proc = subprocess.run([sys.executable, "-m", f"delay_vicsek_ros.nodes.{node}", "--ros-args",
                           "-p", arg, "-p", f"output:={tmp_path / 'bag'}"],
                          env=ros_env, capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert proc.returncode == 2, proc.stderr
    assert message in proc.stderr
    assert "Traceback" not in proc.stderr
    assert not (tmp_path / "bag").exists()


def test_scenario_file_with_keys_a_node_does_not_declare_loads_everywhere(ros_env, tmp_path):
    """The /** scenario files hold engine keys the recorder does not declare: ignored."""
    bag = tmp_path / "bag"
    ros = write_params(tmp_path, make_params(KICK).to_dict(), {"recorder": {"output": str(bag)}})
    procs = RosProcesses(ros_env, tmp_path / "logs")
    try:
        procs.node("recorder", *ros)
        wait_until(lambda: '"event": "recording"' in procs.log("recorder"), 30, "the recorder")
        assert procs.stop("recorder") == 0, procs.log("recorder")
    finally:
        procs.stop_all()
    counts = msg_tools.BagReader(bag).check_counts()   # closed cleanly, counts consistent
    assert set(counts) <= {B(t) for t in I.RECORDED_BY_DEFAULT}


# ==================================================================================== demo
def test_demo_end_to_end(tmp_path):
    out = tmp_path / "demo"
    env = ros_env_for(new_domain_id())
    proc = subprocess.run(
        [sys.executable, "-m", "delay_vicsek_ros.cli", "demo", "--out", str(out), "--quiet",
         "--set", "n_particles=200", "--set", "n_leaders=10", "--set", "leader_start=100",
         "--steps", "400", "--domain-id", env["ROS_DOMAIN_ID"]],
        env=env, capture_output=True, text=True, timeout=150, cwd=ROOT)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    text = proc.stdout
    assert "missing 0" in text and "<κ>/σ" in text and "mean field" in text
    assert (tmp_path / "demo.png").stat().st_size > 10_000
    sim_log = (tmp_path / "demo.logs" / "simulator.log").read_text()
    assert "step=-1/" not in sim_log             # progress lines only once a frame is out
    # status lines do not list all leader indices (10 here; more than 8 are summarised)
    assert '"leaders": "10 indices: ' in sim_log and '"leaders": [' not in sim_log
    p = make_params(yaml.safe_load((tmp_path / "demo.logs" / "scenario.yaml").read_text())
                    ["/**"]["ros__parameters"])
    assert (p.n_particles, p.steps, p.leader_start, p.n_leaders) == (200, 400, 100, 10)
    series = msg_tools.read_pose_frames(out)
    kappa = observables.curvature(observables.mean_heading(series.headings))
    steps = series.stamps_ns[1:] // p.time_step_ns
    offline = kappa[steps >= p.leader_start].mean() / p.bias_strength
    reader = msg_tools.BagReader(out)
    _, resp = vectors(reader, B(I.RESPONSE_STAMPED))
    assert resp[-1, 0] == pytest.approx(offline, rel=1e-9)
    assert resp[-1, 1] == p.bias_strength
    assert resp[-1, 2] == pytest.approx(1 / (1 + p.delay * (p.n_particles - 1) / p.n_particles))
    assert [m.data for m in reader.messages(B(I.POSES))] == reference_frames(p)


def test_demo_rejects_bad_input_before_starting_anything(ros_env, tmp_path):
    proc = subprocess.run([sys.executable, "-m", "delay_vicsek_ros.cli", "demo", "--out",
                           str(tmp_path / "d"), "--set", "noise=5"],
                          env=ros_env, capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        "delay-vicsek: error: parameter 'noise' = 5.0 is out of range: valid range [0, pi]"]
    assert not (tmp_path / "d").exists() and not (tmp_path / "d.logs").exists()


# ======================================================================= nodes in one process
BUILD = textwrap.dedent('''
    import json, sys
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from delay_vicsek_ros.params import SCHEMA
    from delay_vicsek_ros.nodes.simulator import SimulatorNode
    from delay_vicsek_ros.nodes.leader_controller import LeaderControllerNode
    from delay_vicsek_ros.nodes.analyzer import AnalyzerNode
    from delay_vicsek_ros.nodes.recorder import RecorderNode

    rclpy.init(args=["build", "--ros-args", "-p", f"output:={sys.argv[1]}", "-p", "noise:=0.25"])
    best_effort = QoSProfile(depth=7, reliability=ReliabilityPolicy.BEST_EFFORT)
    out = {}
    for cls in (SimulatorNode, LeaderControllerNode, AnalyzerNode, RecorderNode):
        node = cls(qos_profiles={"frames": best_effort})
        info = {}
        for name in node._parameters:
            d = node.describe_parameter(name)
            fr = [(r.from_value, r.to_value) for r in d.floating_point_range]
            ir = [(r.from_value, r.to_value) for r in d.integer_range]
            info[name] = {"read_only": d.read_only, "range": fr or ir,
                          "value": node.get_parameter(name).value}
        pubs = {t: [i.qos_profile.reliability.name for i in
                    node.get_publishers_info_by_topic(t)] for t in ("/flock/poses",)}
        out[node.get_name()] = {"params": info, "pubs": pubs}
        if hasattr(node, "close"):
            node.close()
        node.destroy_node()
    rclpy.try_shutdown()
    print(json.dumps(out))
''')


def test_nodes_build_in_one_process_with_injected_qos_and_schema_descriptors(ros_env, tmp_path):
    script = tmp_path / "build.py"
    script.write_text(BUILD)
    proc = subprocess.run([sys.executable, str(script), str(tmp_path / "bag")], env=ros_env,
                          capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert set(out) == {"simulator", "leader_controller", "analyzer", "recorder"}
    from delay_vicsek_ros.params import SCHEMA
    for node in ("simulator", "leader_controller", "analyzer"):
        params = out[node]["params"]
        for key, spec in SCHEMA.items():
            # live model parameters only where they act: in the simulator
            assert params[key]["read_only"] == (node != "simulator" or not spec.live), (node, key)
            if spec.low is not None:
                assert params[key]["range"] == [[spec.low, spec.high]], (node, key)
        assert params["noise"]["value"] == 0.25         # the -p override, validated
    assert "noise" not in out["recorder"]["params"]      # the recorder needs no model params
    assert out["simulator"]["pubs"]["/flock/poses"] == ["BEST_EFFORT"]   # injected QoS
