"""leader/cmd_vel live: a geometry_msgs/Twist stream at 20 Hz (a teleop node's rate) drives the
leader through real node processes (conftest: own domain, loopback).

The stream holds ω = 0.05 rad/s, carries one NaN, switches to ω = -0.03 rad/s and stops. What
must follow: one ``turn`` per rate (held, not one per message) of ω × time_step rad per step, the
NaN rejected at the controller without touching the held rate, a ``release`` after
``cmd_vel_timeout`` (1 s here: a loaded machine cannot stall the stream that long); in the bag,
those commands as ``command_applied`` events, the frames byte for byte the engine's with exactly
those commands, and the leader's heading turning by exactly ω × time_step per step while each
turn holds.
"""
from __future__ import annotations

import json
import math
import textwrap

import numpy as np

import msg_tools
from delay_vicsek_ros import make_params
from delay_vicsek_ros.engine import LeaderCommand
from delay_vicsek_ros.nodes import interface as I

from conftest import RosProcesses, new_domain_id, ros_env_for
from test_nodes_live import B, params_files, reference_frames, statuses, stop_pipeline

TELEOP = textwrap.dedent('''
    import json, math, sys, time
    import rclpy
    from geometry_msgs.msg import Twist
    from rclpy.qos import DurabilityPolicy, QoSProfile
    from std_msgs.msg import String
    out_path = sys.argv[1]
    rclpy.init()
    node = rclpy.create_node("teleop")
    events = []
    node.create_subscription(String, "/flock/status", lambda m: events.append(json.loads(m.data)),
                             QoSProfile(depth=100, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    pub = node.create_publisher(Twist, "/leader/cmd_vel", 10)   # teleop's default QoS
    def ev(name, node_name="leader_controller"):
        return [e for e in events if e.get("event") == name and e.get("node") == node_name]
    def spin_until(pred, timeout, what):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.02)
            if pred():
                return
        raise SystemExit(f"teleop: timed out waiting for {what}")
    spin_until(lambda: ev("clock_received") and pub.get_subscription_count() >= 1, 60,
               "the controller's clock")
    sent = 0
    for k, wz in enumerate([0.05] * 12 + [math.nan] + [0.05] * 3 + [-0.03] * 12):
        msg = Twist()
        msg.linear.x = 0.7                   # ignored: the speed is the model's
        msg.angular.z = wz
        pub.publish(msg)
        sent += 1
        end = time.monotonic() + 0.05        # 20 Hz
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.01)
    spin_until(lambda: ev("command_applied", "simulator") and
               ev("command_applied", "simulator")[-1]["command"]["rule"] == "release", 30,
               "the release applied")
    json.dump({"sent": sent, "released": ev("cmd_vel_released"),
               "rejected": ev("command_rejected")}, open(out_path, "w"))
    node.destroy_node()
    rclpy.try_shutdown()
''')


def test_a_twist_stream_turns_the_leader_holds_and_releases(tmp_path):
    p = make_params(dict(n_particles=30, flock_diameter=4.0, speed=0.5, noise=0.1, delay=2,
                         leader_rule="none", steps=3000, seed=6, time_step=0.5))
    bag = tmp_path / "bag"
    ros = params_files(tmp_path, p.to_dict(), {
        "/simulator": {"consumers": "recorder", "rate_hz": 100.0},
        "/leader_controller": {"lead_steps": 5, "live_leaders": "3", "cmd_vel_timeout": 1.0},
        "/recorder": {"output": str(bag)}})
    probe = tmp_path / "teleop.py"
    probe.write_text(TELEOP)
    procs = RosProcesses(ros_env_for(new_domain_id()), tmp_path / "logs")
    try:
        for name in ("recorder", "leader_controller", "simulator"):
            procs.node(name, *ros)
        procs.script("teleop", probe, tmp_path / "teleop.json")
        assert procs.wait("teleop", 120) == 0, procs.log("teleop") + \
            procs.log("leader_controller")[-3000:]
        codes = stop_pipeline(procs, ["leader_controller", "simulator", "recorder"])
        assert set(codes.values()) == {0}, {n: procs.log(n)[-1500:] for n in codes}
    finally:
        procs.stop_all()
    out = json.loads((tmp_path / "teleop.json").read_text())
    assert out["sent"] == 28
    # the NaN: rejected at the controller, named by its input, the held rate kept
    assert [r["input"] for r in out["rejected"]] == [I.LEADER_CMD_VEL]
    assert "finite" in out["rejected"][0]["reason"]
    assert len(out["released"]) == 1 and out["released"][0]["idle_s"] > 1.0

    ev = statuses(bag)
    sent = [c for e in ev if e["event"] == "command_sent" and e["source"] == "live"
            for c in e["commands"]]
    applied = [e for e in ev if e["event"] == "command_applied"]
    want = [("turn", 0.05 * p.time_step), ("turn", -0.03 * p.time_step), ("release", 0.0)]
    assert [(c["rule"], c["angle"]) for c in sent] == want      # one per rate, not per message
    assert [(e["command"]["rule"], e["command"]["angle"]) for e in applied] == want
    assert all(e["command"]["leaders"] == [3] for e in applied)
    cmds = [LeaderCommand(e["command"]["rule"], e["command"]["angle"], e["applied_step"],
                          tuple(e["command"]["leaders"])) for e in applied]
    got = [m.data for m in msg_tools.BagReader(bag).messages(B(I.POSES))]
    release_step = cmds[2].step
    assert len(got) > release_step + 10, "the run was stopped before the release"
    assert got == reference_frames(p, cmds)[:len(got)]
    # the physics: the leader turns by exactly ω Δt per step while each turn holds
    theta = np.array([math.atan2(*msg_tools.decode_pose_array(d).headings[3][::-1])
                      for d in got])
    for (rule, angle), start, end in ((want[0], cmds[0].step, cmds[1].step),
                                      (want[1], cmds[1].step, cmds[2].step)):
        dtheta = np.angle(np.exp(1j * np.diff(theta[start:end + 1])))
        np.testing.assert_allclose(dtheta, angle, atol=1e-12)
    # after the release the leader is free again: noise, no fixed rate
    free = np.angle(np.exp(1j * np.diff(theta[release_step + 1:release_step + 12])))
    assert np.ptp(free) > 1e-3
