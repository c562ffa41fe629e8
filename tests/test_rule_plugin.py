"""A leader rule defined in a test module (tests/plugin_rule_zigzag.py), registered at test time
through ``DELAY_VICSEK_PARTS``, driven end to end with no edit of any module of the package
(a new variant is one module, its registration and its tests):

the schema (``delay-vicsek params`` lists its field and the rule), ``--set`` (and its range
check), the simulator over DDS on loopback with a live ``leader/zigzag`` message (the
leader_controller subscribes to it because the rule is registered), the follow-up kicks the rule
schedules itself, the analyzer's relaxation time after each (an impulse rule), the bag provenance, and ``delay-vicsek analyze`` (the generic reduction, said
so). Every process is a child with the plugin on its PYTHONPATH; the pytest process never
registers the rule (its schema is built already).
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import msg_tools
from delay_vicsek_ros.batch import PROVENANCE_KEY

from conftest import ROOT, RosProcesses, new_domain_id, ros_env_for
from test_nodes import write_params

PLUGIN = "plugin_rule_zigzag"
LEAD = 10                  # the controller's lead_steps = the scenario's t_I
SCENARIO = dict(n_particles=30, flock_diameter=4.0, speed=0.4, noise=0.05, delay=1,
                leader_rule="zigzag", turn_angle=0.6, zigzag_period=15, leader_start=LEAD,
                steps=60, seed=5)


def plugin_env(env: dict | None = None) -> dict:
    env = dict(os.environ if env is None else env)
    env["DELAY_VICSEK_PARTS"] = PLUGIN
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), str(ROOT / "tests")] + [
        p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
    return env


def cli(*args, env=None, timeout=300):
    return subprocess.run([sys.executable, "-m", "delay_vicsek_ros.cli", *map(str, args)],
                          capture_output=True, text=True, timeout=timeout, cwd=ROOT,
                          env=env or plugin_env())


def test_a_plugin_rule_is_in_the_schema_and_set_and_checked(tmp_path):
    out = cli("params")
    assert out.returncode == 0, out.stderr
    assert "zigzag_period" in out.stdout and "zigzag" in out.stdout
    # without the plugin the package knows nothing of it: the rule is the plugin's alone
    plain = {k: v for k, v in os.environ.items() if k != "DELAY_VICSEK_PARTS"}
    assert "zigzag" not in cli("params", env=plain).stdout
    bad = cli("run", "sudden_turn", "--out", tmp_path / "bag", "--no-plot",
              "--set", "leader_rule=zigzag", "--set", "zigzag_period=0")
    assert bad.returncode == 2 and "Traceback" not in bad.stderr, bad.stderr
    assert "zigzag_period" in bad.stderr and "0" in bad.stderr
    assert not (tmp_path / "bag").exists()
    missing = cli("params", env=dict(plugin_env(), DELAY_VICSEK_PARTS="no_such_module_x"))
    assert missing.returncode != 0
    assert "DELAY_VICSEK_PARTS" in missing.stderr and "no_such_module_x" in missing.stderr


PROBE = textwrap.dedent('''
    import json, sys, time
    import rclpy
    from rclpy.qos import QoSProfile, DurabilityPolicy
    from std_msgs.msg import Float64, String
    from std_srvs.srv import Trigger
    from delay_vicsek_ros.nodes import interface as I
    topic = "/" + I.LEADER_TOPICS["zigzag"].name       # generated from the registered rule
    assert topic == "/leader/zigzag", topic
    assert I.LEADER_TOPICS["zigzag"].type == "std_msgs/msg/Float64"
    rclpy.init()
    node = rclpy.create_node("probe_zigzag")
    events = []
    node.create_subscription(String, "/flock/status", lambda m: events.append(json.loads(m.data)),
                             QoSProfile(depth=100, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    pub = node.create_publisher(Float64, topic, QoSProfile(depth=10))
    def spin_until(pred, timeout, what):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
            if pred():
                return
        raise SystemExit(f"probe: timed out waiting for {what}; events: {events[-5:]}")
    def ev(name, node_name=None):
        return [e for e in events if e.get("event") == name
                and (node_name is None or e.get("node") == node_name)]
    spin_until(lambda: ev("ready", "simulator") and pub.get_subscription_count() >= 1, 90,
               "the simulator and the controller")
    pub.publish(Float64(data=float(sys.argv[1])))
    spin_until(lambda: ev("command_scheduled", "simulator"), 30, "the zigzag scheduled")
    cli = node.create_client(Trigger, "/simulator/start")
    cli.wait_for_service(timeout_sec=10)
    fut = cli.call_async(Trigger.Request())
    spin_until(fut.done, 10, "start")
    spin_until(lambda: ev("finished", "simulator"), 90, "the end of the run")
    node.destroy_node()
    rclpy.try_shutdown()
''')


def test_a_plugin_rule_runs_live_through_the_nodes_into_the_bag_and_analyze(tmp_path):
    bag, batch = tmp_path / "bag", tmp_path / "batch"
    ros = write_params(tmp_path, SCENARIO, {
        "simulator": {"consumers": "analyzer,recorder", "autostart": False,
                      "exit_on_finish": True},
        "leader_controller": {"script": False, "lead_steps": LEAD},
        "analyzer": {"wait_for_subscribers": 1, "relaxation_window": 10},
        "recorder": {"output": str(bag), "flush_period": 0.2}})
    probe = tmp_path / "probe.py"
    probe.write_text(PROBE)
    procs = RosProcesses(plugin_env(ros_env_for(new_domain_id())), tmp_path / "logs")
    try:
        for name in ("recorder", "analyzer", "leader_controller", "simulator"):
            procs.node(name, *ros)
        procs.script("probe", probe, SCENARIO["turn_angle"])
        assert procs.wait("probe", 150) == 0, (procs.log("probe")
                                               + procs.log("leader_controller")[-2000:])
        assert procs.wait("simulator", 60) == 0, procs.log("simulator")[-3000:]
        assert procs.stop("leader_controller") == 0
        assert procs.stop("analyzer") == 0, procs.log("analyzer")[-2000:]
        assert procs.stop("recorder", 30) == 0, procs.log("recorder")[-2000:]
    finally:
        procs.stop_all()
    # the live bag: the live kick at now (0) + lead_steps and the follow-ups the rule scheduled
    status = [json.loads(msg_tools.decode_string(m.data))
              for m in msg_tools.BagReader(bag).messages("/flock/status")]
    applied = [(e["applied_step"], e["command"]["rule"], e["command"]["angle"])
               for e in status if e["event"] == "command_applied"]
    a = SCENARIO["turn_angle"]
    assert applied == [(10, "zigzag", a), (25, "zigzag", -a), (40, "zigzag", a),
                       (55, "zigzag", -a)]
    # the analyzer measured t_R after each zigzag kick (the rule is an impulse rule; the last
    # window, 55 + 10, is past the end): no rule name is known to it
    assert [e["kick_step"] for e in status if e["event"] == "relaxation"] == [10, 25, 40]
    sent = [e for e in status if e["event"] == "command_sent" and e["source"] == "live"]
    assert len(sent) == 1 and sent[0]["commands"][0]["rule"] == "zigzag"
    prov = json.loads(msg_tools.BagReader(bag).custom_data[PROVENANCE_KEY])
    assert prov["params"]["leader_rule"] == "zigzag"
    assert prov["params"]["zigzag_period"] == 15
    # the batch run of the same scenario (its scripted zigzag at t_I = LEAD): the same frames
    out = cli("run", tmp_path / "scenario.yaml", "--out", batch, "--no-plot", "--quiet")
    assert out.returncode == 0, out.stderr
    live, ref = (list(msg_tools.BagReader(b).messages("/flock/poses")) for b in (bag, batch))
    assert len(live) == len(ref) == SCENARIO["steps"] + 1
    assert [m.data for m in live] == [m.data for m in ref]
    # analyze: no offline analysis is registered for zigzag: the generic one, and it says so
    res = cli("analyze", bag, "--out", tmp_path / "analysis", "--no-plots")
    assert res.returncode == 0, res.stdout + res.stderr
    assert "no offline analysis registered for rule 'zigzag'" in res.stdout
    summary = json.loads((tmp_path / "analysis" / "summary.json").read_text())
    (group,) = [g for g in summary["groups"] if g["rule"] == "zigzag"]
    assert group["runs"] == 1 and "relaxation" not in group
    assert group["generic"]["n_samples"] > 0 and group["generic"]["var"] > 0
