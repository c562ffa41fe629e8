"""The nodes' callbacks fed hostile, stray and foreign messages directly, in one child process
(the pytest process never initialises rclpy): each case (a forged ack, a second simulator's run,
a foreign frame, a provenance whose frame_id no header can carry, a command with a key given
twice, ...) ends in a status event and changes nothing it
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
    out["consumers"] = sim.flow.consumers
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
    out["stale_ignored"] = "/analyzer" not in sim.flow.acks
    sim._on_ack(ack("analyzer", "", 5))                  # bare name: not a consumer
    out["bare_name_ignored"] = ("analyzer" not in sim.flow.acks
                                and "/analyzer" not in sim.flow.acks)
    sim.flow.published = 10                              # (frames sent so far)
    sim._on_ack(ack("/analyzer", "", 3))
    sim._on_ack(ack("/other/recorder", sim.run_id, 4))
    for _ in range(1000):            # forged: more frames than were sent (flow control intact)
        sim._on_ack(ack("/analyzer", sim.run_id, 2**62))
    out["acks"] = {k: v[0] for k, v in sim.flow.acks.items()}
    out["acks_rejected"] = sim.status.counts["ack_rejected"]
    # a key given twice, an unknown message key: refused; a numbered sender's gaps: dropped
    before = sim.command_messages["rejected"]
    sim._on_commands(S('{"rule": "kick", "angle": 0.1, "angle": 3.0, "step": 5, "leaders": [0]}'))
    sim._on_commands(S('{"source": "live", "sauce": 1, "commands": []}'))
    out["dup_rejected"] = sim.command_messages["rejected"] - before
    for seq in (1, 2, 7, 8, 6):
        sim._on_commands(S(json.dumps({"source": "live", "node": "flooder", "seq": seq,
                                       "commands": []})))
    out["commands_dropped"] = sim.command_messages["dropped"]
    out["drop_events"] = sim.status.counts["commands_dropped"]
    # a sender's numbering that jumps by more than any flood drops (a forger's seq 2**63 - 1,
    # twice): reported, not counted, and the closing event stays readable
    for seq in (1, 2**63 - 1, 3, 2**63 - 1, 4):
        sim._on_commands(S(json.dumps({"source": "live", "node": "forger", "seq": seq,
                                       "commands": []})))
    out["dropped_after_jumps"] = sim.command_messages["dropped"]
    out["jumps"] = sim.status.counts["seq_jump"]
    out["largest_count"] = max(max(sim.status.warnings().values()),
                               max(sim.command_messages.values()))
    out["sim_rejections"] = sorted({e["event"] for e in events})
    events.clear()

    # ---------------------------------------------------------------- analyzer
    an = AnalyzerNode()
    capture(an)
    R1, R2 = "aaaa00000001", "bbbb00000002"
    ready = lambda run: S(json.dumps({"node": "simulator", "event": "ready", "run_id": run}))
    an._on_status(ready(R1))
    prov = {"run_id": R1, "time_step_ns": 10**9,
            "params": {"record_every": 1, "delay": 2, "leader_start": 0, "n_particles": 20,
                       "frame_id": "world", "steps": 100}}
    # a frame_id no header can carry (a lone surrogate, a NUL): refused, never published
    for fid in ("\ud800", "a\u0000b"):
        an._on_provenance(S(json.dumps(dict(prov, params=dict(prov["params"], frame_id=fid)))))
    out["bad_frame_id_bound"] = an.binding.run_id
    an._on_provenance(S(json.dumps(prov)))
    for text in hostile + [json.dumps(dict(prov, time_step_ns=0)),
                           json.dumps({"params": {}, "time_step_ns": 0})]:
        an._on_provenance(S(text))
        an._on_status(S(text))
    # a second simulator (or a spoofer): its announcement and provenance of another run
    an._on_status(ready(R2))
    an._on_status(S(json.dumps({"node": "simulator", "event": "reset", "run_id": [R2],
                                "next_run_id": R2})))        # a malformed run id: counted
    an._on_provenance(S(json.dumps(dict(prov, run_id=R2, time_step_ns=5, params=dict(
        prov["params"], n_particles=5)))))
    out["analyzer_time_step"] = an.time_step_ns
    out["analyzer_run"] = an.run_id
    applied = lambda cmd, run=R1, step=0: S(json.dumps({
        "node": "simulator", "event": "command_applied", "run_id": run, "applied_step": step,
        "command": cmd}))
    bias = {"rule": "bias", "angle": 0.1, "step": 0, "leaders": [0, 1]}
    for bad in (dict(bias, angle=100.0), dict(bias, leaders=[99]), dict(bias, rule="spin"),
                dict(bias, angle="nan")):
        an._on_status(applied(bad))
    an._on_status(S(json.dumps({"node": "simulator", "event": "command_applied",
                                "run_id": R1, "applied_step": 0,
                                "command": {"rule": "bias", "angle": 1e999, "step": 0,
                                            "leaders": [0]}}).replace("Infinity", "1e999")))
    an._on_status(applied(dict(bias, angle=0.3), run=R2))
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
    # foreign frames: 5 poses, another frame_id, a stamp going back, one off the grid
    an._on_frame(msg_tools.encode_pose_array(pos[:5], head[:5], 3 * 10**9, "world"))
    an._on_frame(msg_tools.encode_pose_array(pos, head, 3 * 10**9, "map"))
    an._on_frame(msg_tools.encode_pose_array(pos, head, 1 * 10**9, "world"))
    an._on_frame(msg_tools.encode_pose_array(pos, head, 3 * 10**9 + 1, "world"))
    # a second writer on flock/poses (a second simulator of the same N): while it is there,
    # a gap is not taken for a loss
    from types import SimpleNamespace as NS
    an.binding.matched("/flock/poses", NS(total_count=2, current_count=2), frames=True)
    an._on_frame(msg_tools.encode_pose_array(pos, head, 5 * 10**9, "world"))   # refused
    an._on_frame(msg_tools.encode_pose_array(pos, head, 3 * 10**9, "world"))   # the next
    an.binding.matched("/flock/poses", NS(total_count=2, current_count=1), frames=True)
    an._on_frame(msg_tools.encode_pose_array(pos, head, 6 * 10**9, "world"))   # a loss
    out["analyzer_missed"] = an.stream.missed_total
    out["analyzer_sigma"] = an.stream.sigma
    out["analyzer_frames"] = an.frames
    out["analyzer_last_step"] = an.stream.last_step
    out["analyzer_acked"] = an.ack.frames
    out["analyzer_events"] = sorted({e["event"] for e in events})
    out["analyzer_rejected"] = len([e for e in events if e["event"] in
                                    ("message_rejected", "frame_rejected")])
    out["analyzer_conflicts"] = dict(an.binding.conflicts)
    out["analyzer_line"] = an.binding.summary()
    events.clear()

    # ---------------------------------------------------------------- leader_controller
    lc = LeaderControllerNode()
    capture(lc)
    sent = []
    lc._pub.publish = lambda data: sent.append(json.loads(msg_tools.decode_string(data)))
    for text in hostile:
        lc._on_command(S(text))
    lc._on_clock(b"\x00\x01\x00\x00\x01")
    from std_msgs.msg import Float64
    for value in (math.nan, math.inf, 1e308, -4.0):
        lc._rule_cb("kick", True)(Float64(data=value))
    lc.now_step = 5
    # a step the simulator refuses (beyond int64), a key given twice: not sent
    lc._on_command(S(json.dumps({"rule": "kick", "angle": 0.1, "in": 2**63 - 1})))
    lc._on_command(S('{"rule": "kick", "angle": 0.1, "angle": 0.2, "in": 1}'))
    out["lc_sent"] = len(sent)
    lc._on_command(S(json.dumps({"rule": "kick", "angle": 0.1, "in": 1})))
    lc._on_command(S(json.dumps({"rule": "kick", "angle": 0.2, "in": 2})))
    out["lc_seq"] = [m["seq"] for m in sent]
    out["lc_events"] = sorted({e["event"] for e in events})
    events.clear()

    # ---------------------------------------------------------------- recorder
    rec = RecorderNode()
    capture(rec)
    REAL, STRAY, LATE = "cccc00000003", "dddd00000004", "eeee00000005"
    prov = dict(prov)
    rec._learn_runs({"node": "simulator", "event": "ready", "run_id": REAL})
    stray = S(json.dumps(dict(prov, run_id=STRAY)))
    real = S(json.dumps(dict(prov, run_id=REAL)))
    out["stray_accepted"] = rec._provenance(stray)
    out["real_accepted"] = rec._provenance(real)
    custom = lambda: json.loads(rec.writer._custom_data["delay_vicsek_ros.provenance"])["run_id"]
    out["custom_run"] = custom()
    # another run: announced later (a second simulator, or a forged "ready") -> refused
    out["late_accepted_early"] = rec._provenance(S(json.dumps(dict(prov, run_id=LATE))))
    rec._learn_runs({"node": "simulator", "event": "finished", "run_id": LATE})
    out["late_accepted"] = rec._provenance(S(json.dumps(dict(prov, run_id=LATE))))
    cb = rec._callback("/flock/poses", "/flock/poses", "header")
    for step in range(2):
        cb(msg_tools.encode_pose_array(pos, head, step * 10**9, "world"))
    cb(msg_tools.encode_pose_array(pos[:5], head[:5], 2 * 10**9, "world"))   # foreign
    cb(msg_tools.encode_pose_array(pos, head, 0, "world"))                   # going back
    # the bound simulator's own next run: not followed (follow_runs false), no second bag;
    # its frames are not recorded but acknowledged (the simulator is not held up), no conflict
    rec._learn_runs({"node": "simulator", "event": "reset", "run_id": REAL,
                     "next_run_id": "ffff00000006"})
    out["next_accepted"] = rec._provenance(S(json.dumps(dict(prov, run_id="ffff00000006"))))
    out["late_custom_run"] = custom()
    cb(msg_tools.encode_pose_array(pos, head, 0, "world"))
    out["rec_frames"] = rec.counts["/flock/poses"]
    out["rec_acked"] = rec.ack.frames
    out["rec_not_followed"] = rec.not_followed
    out["rec_outputs"] = len(rec.outputs)
    out["rec_conflicts"] = dict(rec.binding.conflicts)
    out["rec_events"] = sorted({e["event"] for e in events})
    rec.close()
    out["rec_exit"] = rec.exit_status
    from delay_vicsek_ros.experiments.conflicts import bag_conflicts
    out["bag_conflicts"] = bag_conflicts(sys.argv[1])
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
    # 1000 forged acks of 2**62 frames: refused (only 10 were sent), counted
    assert r["acks"] == {"/analyzer": 3, "/other/recorder": 4}
    assert r["acks_rejected"] == 1000


def test_commands_with_a_key_twice_are_refused_and_gaps_are_counted_as_dropped(results):
    assert results["dup_rejected"] == 2
    # seq 1, 2, 7, 8, 6: 3..6 never arrived before 7 (6 came late: still counted once)
    assert results["commands_dropped"] == 4 and results["drop_events"] == 4
    # 1, 2**63 - 1 (a jump), 3 (one lost: 2), 2**63 - 1 (a jump), 4
    assert results["dropped_after_jumps"] == 4 + 1 and results["jumps"] == 2
    assert results["largest_count"] < 2**63          # (the closing event parses: int64)


def test_analyzer_validates_commands_as_the_simulator_and_survives_garbage(results):
    r = results
    assert r["bad_frame_id_bound"] is None           # both refused before binding
    assert r["analyzer_time_step"] == 10**9          # a provenance with 0 was refused
    # only the valid bias of its own run counts: σ = 0.1 · 2 / 20
    assert r["analyzer_sigma"] == pytest.approx(0.01, rel=1e-15)
    assert r["analyzer_frames"] == 5                  # the NaN frame and the garbage rejected
    assert r["analyzer_acked"] == 5                   # ... and not acknowledged
    assert "message_rejected" in r["analyzer_events"] and "frame_rejected" in r["analyzer_events"]
    assert r["analyzer_rejected"] >= 20


def test_analyzer_stays_bound_to_its_run_and_names_the_conflicts(results):
    r = results
    assert r["analyzer_run"] == "aaaa00000001"       # the second simulator's run never taken
    assert r["analyzer_last_step"] == 6               # no foreign frame analysed, no restart
    assert r["analyzer_missed"] == 2                  # 4, 5: lost while it was alone
    # the garbage, the 5-pose, 'map', going-back and off-grid frames, the gap while another
    # writer was there; the other run's announcement and a reset naming a malformed run;
    # the other provenance; that writer
    assert r["analyzer_conflicts"] == {"frame": 6, "simulator": 2, "provenance": 1,
                                       "publisher": 1}
    assert r["analyzer_line"].startswith("conflict: ") and "frame 6" in r["analyzer_line"]


def test_leader_controller_rejects_what_the_simulator_would(results):
    assert results["lc_sent"] == 0
    assert results["lc_seq"] == [1, 2]
    assert results["lc_events"] == ["command_rejected", "command_sent", "message_rejected"]


def test_recorder_keeps_its_run_and_records_foreign_messages_as_conflicts(results):
    r = results
    assert r["stray_accepted"] is False and r["real_accepted"] is True
    assert r["custom_run"] == "cccc00000003" and "ignored" in r["rec_events"]
    assert r["late_accepted_early"] is False and r["late_accepted"] is False
    assert r["next_accepted"] is False and "run_not_followed" in r["rec_events"]
    assert r["late_custom_run"] == "cccc00000003" and r["rec_outputs"] == 1   # never rolled
    assert r["rec_frames"] == 2 and r["rec_acked"] == 3 and r["rec_not_followed"] == 1
    assert r["rec_conflicts"] == {"provenance": 2, "simulator": 1, "frame": 2}
    assert r["rec_exit"] == 3
    # the offline analysis names them (from the bag's closing event)
    (line,) = r["bag_conflicts"]
    assert "recorder refused" in line and "frame 2, provenance 2, simulator 1" in line
