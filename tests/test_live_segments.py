"""The documented live change (``ros2 param set /simulator noise ...``) with real nodes: the
bag records it (the simulator's ``noise_changed`` event), its frames are the engine's with η
changed at the event's ``from_step``, ``delay-vicsek analyze`` of the bag, offline, reports
two segments of constant parameters, each labelled and analysed with its own η, and the live
analyzer restarts its κ statistics at the change: its last ⟨κ⟩ and Var κ are the offline
second segment's."""
from __future__ import annotations

import json
import math
import textwrap
from pathlib import Path

import numpy as np
import yaml

import msg_tools
from delay_vicsek_ros import Simulation, make_params
from delay_vicsek_ros.analysis import curvature_stats
from delay_vicsek_ros.engine import LeaderCommand
from delay_vicsek_ros.experiments.offline import analyze

from conftest import RosProcesses, new_domain_id, ros_env_for

SCENARIO = dict(n_particles=60, boundary="periodic", density=4.0, speed=0.5, noise=0.1, delay=2,
                init="uniform", leader_rule="bias", n_leaders=3, turn_angle=0.1,
                leader_start=20, steps=300, seed=5)
NEW_NOISE = 0.4

PROBE = textwrap.dedent('''
    import json, sys, time
    import rclpy
    from rclpy.parameter import Parameter
    from rcl_interfaces.srv import SetParameters
    from rosgraph_msgs.msg import Clock
    import msg_tools
    rclpy.init()
    node = rclpy.create_node("probe_noise")
    st = {"step": -1}
    node.create_subscription(Clock, "/clock", lambda d: st.__setitem__(
        "step", msg_tools.decode_clock(d) // 10**9), 10, raw=True)
    def spin_until(pred, timeout, what):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.02)
            if pred():
                return
        raise SystemExit(f"probe: timed out waiting for {what}")
    spin_until(lambda: st["step"] >= 80, 90, "step 80")
    cli = node.create_client(SetParameters, "/simulator/set_parameters")
    cli.wait_for_service(timeout_sec=10)
    fut = cli.call_async(SetParameters.Request(parameters=[
        Parameter("noise", Parameter.Type.DOUBLE, float(sys.argv[1])).to_parameter_msg()]))
    spin_until(fut.done, 10, "set_parameters")
    json.dump({"ok": fut.result().results[0].successful}, open(sys.argv[2], "w"))
    node.destroy_node()
    rclpy.try_shutdown()
''')


def _frames_with_change(params, commands, from_step: int, noise: float) -> list[bytes]:
    """The engine's frames with the commands the simulator applied and η changed for the
    update into ``from_step``."""
    sim = Simulation(params, commands=commands)
    out = []
    for t in range(params.steps + 1):
        if t == from_step:
            sim.set_noise(noise)
        if t:
            sim.step()
        s = sim.state
        out.append(msg_tools.encode_pose_array(s.positions, s.headings, params.stamp_ns(t),
                                               params.frame_id))
    return out


def test_a_live_noise_change_is_recorded_and_analysed_as_two_segments(tmp_path):
    p = make_params(SCENARIO)
    bag = tmp_path / "bag"
    scen, nodes = tmp_path / "scenario.yaml", tmp_path / "nodes.yaml"
    scen.write_text(yaml.safe_dump({"/**": {"ros__parameters": p.to_dict()}}))
    nodes.write_text(yaml.safe_dump({
        "/simulator": {"ros__parameters": {"consumers": "recorder,analyzer", "rate_hz": 100.0,
                                           "exit_on_finish": True, "schedule_scenario": True}},
        "/analyzer": {"ros__parameters": {"wait_for_subscribers": 1}},
        "/recorder": {"ros__parameters": {"output": str(bag)}}}))
    ros = ["--params-file", str(scen), "--params-file", str(nodes)]
    probe = tmp_path / "probe.py"
    probe.write_text(PROBE)
    procs = RosProcesses(ros_env_for(new_domain_id()), tmp_path / "logs")
    try:
        for name in ("recorder", "analyzer", "simulator"):
            procs.node(name, *ros)
        procs.script("probe", probe, NEW_NOISE, tmp_path / "probe.json")
        assert procs.wait("probe", 120) == 0, procs.log("probe") + procs.log("simulator")[-2000:]
        assert procs.wait("simulator", 60) == 0, procs.log("simulator")[-2000:]
        assert procs.stop("analyzer") == 0, procs.log("analyzer")[-2000:]
        assert procs.stop("recorder", 30) == 0, procs.log("recorder")[-2000:]
    finally:
        procs.stop_all()
    assert json.loads((tmp_path / "probe.json").read_text()) == {"ok": True}
    reader = msg_tools.BagReader(bag)
    events = [json.loads(msg_tools.decode_string(m.data))
              for m in reader.messages("/flock/status")]
    (event,) = [e for e in events if e["event"] == "noise_changed"]
    applied = [e for e in events if e["event"] == "command_applied"]
    assert [(e["command"]["rule"], e["applied_step"]) for e in applied] == [("bias", 20)]
    cmds = [LeaderCommand(e["command"]["rule"], e["command"]["angle"], e["applied_step"],
                          tuple(e["command"]["leaders"])) for e in applied]
    change = event["from_step"]
    assert 80 < change < p.steps and event["noise"] == NEW_NOISE
    # the bag's frames are the engine's with η changed for the update into from_step
    frames = [m.data for m in reader.messages("/flock/poses")]
    assert frames == _frames_with_change(p, cmds, change, NEW_NOISE)
    # offline (no ROS): two segments, each with its own η, never pooled
    lines: list[str] = []
    rep = analyze([str(bag)], str(tmp_path / "analysis"), plots=False, log=lines.append)
    assert [g["name"] for g in rep["groups"]] == [
        f"bias_N60_tau2_v0.5_eta0.1_phi0.1_steps0-{change - 1}",
        f"bias_N60_tau2_v0.5_eta0.4_phi0.1_steps{change}-{p.steps}"]
    assert f"noise 0.1 -> 0.4 from step {change}" in lines[0]
    heads = [msg_tools.decode_pose_array(f).headings.mean(axis=0) for f in frames]
    for g, (lo, hi) in zip(rep["groups"], ((0, change), (change, p.steps + 1))):
        m = np.array(heads[lo:hi])
        steps = np.arange(lo + 1, hi)
        ref = curvature_stats(m[:-1, 0] * m[1:, 1] - m[:-1, 1] * m[1:, 0], transient=20,
                              steps=steps)
        assert math.isclose(g["kappa"]["var"], ref.var, rel_tol=1e-9), g["name"]
    assert rep["groups"][1]["kappa"]["var"] > 5 * rep["groups"][0]["kappa"]["var"]
    # live: the analyzer starts a segment at the change, and its κ statistics are that
    # segment's (the frames at steps >= change + 1: both frames of each κ after the change)
    (seg,) = [e for e in events if e["event"] == "segment_started"]
    assert (seg["node"], seg["from_step"], seg["noise"], seg["segment"]) == \
        ("analyzer", change, NEW_NOISE, 1) and "late" not in seg
    (summary,) = [e for e in events if e["event"] == "summary" and e["node"] == "analyzer"]
    assert summary["segments"] == [{"from_step": 0, "noise": 0.1},
                                   {"from_step": change, "noise": NEW_NOISE}]
    last = msg_tools.decode_vector3_stamped(
        list(reader.messages("/analysis/stamped/curvature"))[-1].data)
    assert last.stamp_ns == p.stamp_ns(p.steps)
    m = np.array(heads[change:])
    kappa = m[:-1, 0] * m[1:, 1] - m[:-1, 1] * m[1:, 0]
    assert math.isclose(last.xyz[1], kappa.mean(), rel_tol=1e-9, abs_tol=1e-15)
    assert math.isclose(last.xyz[2], kappa.var(), rel_tol=1e-9)
    assert math.isclose(last.xyz[2], rep["groups"][1]["kappa"]["var"], rel_tol=1e-9)
    assert Path(tmp_path / "analysis" / "summary.json").is_file()
