"""The nodes' callbacks fed hostile and stray messages directly, in one child process (the
pytest process never initialises rclpy): each case ends in a status event and changes nothing it
should not."""
from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import pytest

from conftest import ROOT

SCRIPT = textwrap.dedent(r'''
    import json, math, sys
    import numpy as np
    import rclpy
    import msg_tools
    from delay_vicsek_ros.nodes.simulator import SimulatorNode
    from delay_vicsek_ros.nodes.analyzer import AnalyzerNode
    from delay_vicsek_ros.nodes.recorder import RecorderNode
    from delay_vicsek_ros.nodes.leader_controller import LeaderControllerNode

    S = msg_tools.encode_string
    rclpy.init(args=["cb", "--ros-args", "-p", f"output:={sys.argv[1]}", "-p", "n_particles:=20",
                     "-p", "consumers:=analyzer,/other/recorder", "-p", "compression:=none"])
    out = {}
    events = []

    def capture(node):
        orig = node.status.event
        def event(name, **fields):
            body = orig(name, **fields)
            events.append(body)
            return body
        node.status.event = event

    NINES = "9" * 400
    hostile = ['{"rule":"kick","angle":%s,"step":1,"leaders":[0]}' % NINES,
               '{"rule":"kick","angle":1,"step":%s,"leaders":[0]}' % ("1" * 5000),
               "[" * 100000, '"1"', '{"node":"analyzer","frames":1e400,"stamp_ns":0}',
               "\xff\xfe", "null", "{}"]

    # ---------------------------------------------------------------- simulator
    sim = SimulatorNode()
    capture(sim)
    out["consumers"] = sim.consumers
    for text in hostile:
        sim._on_commands(S(text))
        sim._on_ack(S(text))
    sim._on_commands(b"\x00\x01\x00\x00garbage")
    sim._on_ack(b"\x00\x01")
    # a stale analyzer of another run / another simulator: ignored; its own run and a consumer
    # that has not seen a provenance yet ("") count; names are fully qualified
    ack = lambda node, run, frames: S(json.dumps({"node": node, "run_id": run,
                                                  "frames": frames, "stamp_ns": 0}))
    sim._on_ack(ack("/analyzer", "0123456789ab", 10**6))
    out["stale_ignored"] = "/analyzer" not in sim._acks
    sim._on_ack(ack("analyzer", "", 5))                  # bare name: not a consumer
    out["bare_name_ignored"] = "analyzer" not in sim._acks and "/analyzer" not in sim._acks
    sim._on_ack(ack("/analyzer", "", 3))
    sim._on_ack(ack("/other/recorder", sim.run_id, 4))
    out["acks"] = {k: v[0] for k, v in sim._acks.items()}
    out["sim_rejections"] = sorted({e["event"] for e in events})
    events.clear()

    # ---------------------------------------------------------------- analyzer
    an = AnalyzerNode()
    capture(an)
    prov = {"run_id": "r1", "time_step_ns": 10**9,
            "params": {"record_every": 1, "delay": 2, "leader_start": 0, "n_particles": 20}}
    an._on_provenance(S(json.dumps(prov)))
    for text in hostile + [json.dumps(dict(prov, time_step_ns=0)),
                           json.dumps({"params": {}, "time_step_ns": 0})]:
        an._on_provenance(S(text))
        an._on_status(S(text))
    out["analyzer_time_step"] = an.time_step_ns
    applied = lambda cmd, run="r1", step=0: S(json.dumps({
        "node": "simulator", "event": "command_applied", "run_id": run, "applied_step": step,
        "command": cmd}))
    bias = {"rule": "bias", "angle": 0.1, "step": 0, "leaders": [0, 1]}
    for bad in (dict(bias, angle=100.0), dict(bias, leaders=[99]), dict(bias, rule="spin"),
                dict(bias, angle="nan")):
        an._on_status(applied(bad))
    an._on_status(S(json.dumps({"node": "simulator", "event": "command_applied",
                                "run_id": "r1", "applied_step": 0,
                                "command": {"rule": "bias", "angle": 1e999, "step": 0,
                                            "leaders": [0]}}).replace("Infinity", "1e999")))
    an._on_status(applied(dict(bias, angle=0.3), run="another-run"))
    an._on_status(applied(bias))                             # the real one
    rng = np.random.default_rng(0)
    a = rng.random(20)
    head = np.stack([np.cos(a), np.sin(a)], axis=1)
    pos = rng.random((20, 2))
    for step in range(3):
        an._on_frame(msg_tools.encode_pose_array(pos, head, step * 10**9, "world"))
    bad = bytearray(msg_tools.encode_pose_array(pos, head, 3 * 10**9, "world"))
    bad[-8:] = np.float64(np.nan).tobytes()                  # a NaN quaternion component
    an._on_frame(bytes(bad))
    an._on_frame(b"\x00\x01\x00\x00" + bytes(rng.integers(0, 256, 64, dtype=np.uint8)))
    out["analyzer_sigma"] = an.stream.sigma
    out["analyzer_frames"] = an.frames
    out["analyzer_acked"] = an.ack.frames
    out["analyzer_events"] = sorted({e["event"] for e in events})
    out["analyzer_rejected"] = len([e for e in events if e["event"] in
                                    ("message_rejected", "frame_rejected")])
    events.clear()

    # ---------------------------------------------------------------- leader_controller
    lc = LeaderControllerNode()
    capture(lc)
    sent = []
    lc._send = lambda cmds, source: sent.append(cmds)
    for text in hostile:
        lc._on_command(S(text))
    lc._on_clock(b"\x00\x01\x00\x00\x01")
    from std_msgs.msg import Float64
    for value in (math.nan, math.inf, 1e308, -4.0):
        lc._rule_cb("kick", True)(Float64(data=value))
    out["lc_sent"] = len(sent)
    out["lc_events"] = sorted({e["event"] for e in events})
    events.clear()

    # ---------------------------------------------------------------- recorder
    rec = RecorderNode()
    capture(rec)
    rec._learn_runs({"node": "simulator", "event": "ready", "run_id": "real"})
    stray = S(json.dumps(dict(prov, run_id="stray")))
    real = S(json.dumps(dict(prov, run_id="real")))
    out["stray_accepted"] = rec._provenance(stray)
    out["real_accepted"] = rec._provenance(real)
    out["custom_run"] = json.loads(rec.writer._custom_data["delay_vicsek_ros.provenance"])["run_id"]
    # a run whose only announcement the recorder heard is its "finished" (matched late)
    out["late_accepted_early"] = rec._provenance(S(json.dumps(dict(prov, run_id="late"))))
    rec._learn_runs({"node": "simulator", "event": "finished", "run_id": "late"})
    out["late_custom_run"] = json.loads(
        rec.writer._custom_data["delay_vicsek_ros.provenance"])["run_id"]
    out["rec_events"] = sorted({e["event"] for e in events})
    rec.close()
    for node in (sim, an, lc, rec):
        node.destroy_node()
    rclpy.try_shutdown()
    print(json.dumps(out))
''')


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    from conftest import new_domain_id, ros_env_for

    tmp = tmp_path_factory.mktemp("callbacks")
    script = tmp / "cb.py"
    script.write_text(SCRIPT)
    proc = subprocess.run([sys.executable, str(script), str(tmp / "bag")],
                          env=ros_env_for(new_domain_id()), capture_output=True, text=True,
                          timeout=120, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-4000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_simulator_survives_hostile_commands_and_acks_and_ignores_stale_acks(results):
    r = results
    assert r["consumers"] == ["/analyzer", "/other/recorder"]     # fully qualified
    assert r["sim_rejections"] == ["command_rejected", "message_rejected"]
    assert r["stale_ignored"] and r["bare_name_ignored"]
    assert r["acks"] == {"/analyzer": 3, "/other/recorder": 4}


def test_analyzer_validates_commands_as_the_simulator_and_survives_garbage(results):
    r = results
    assert r["analyzer_time_step"] == 10**9          # a provenance with 0 was refused
    # only the valid bias of its own run counts: σ = 0.1 · 2 / 20
    assert r["analyzer_sigma"] == pytest.approx(0.01, rel=1e-15)
    assert r["analyzer_frames"] == 3                  # the NaN frame and the garbage rejected
    assert r["analyzer_acked"] == 5                   # ... but acknowledged (flow control)
    assert "message_rejected" in r["analyzer_events"] and "frame_rejected" in r["analyzer_events"]
    assert r["analyzer_rejected"] >= 20


def test_leader_controller_rejects_what_the_simulator_would(results):
    assert results["lc_sent"] == 0
    assert results["lc_events"] == ["command_rejected", "message_rejected"]


def test_recorder_keeps_the_announced_runs_provenance_not_a_strays(results):
    r = results
    assert r["stray_accepted"] is False and r["real_accepted"] is True
    assert r["custom_run"] == "real" and "ignored" in r["rec_events"]
    assert r["late_accepted_early"] is False and r["late_custom_run"] == "late"
