"""Batched flow-control acks, driven through the simulator's and a consumer's callbacks in one
child process (no graph traffic: the frames a consumer would take are counted directly):
with acks every k frames, some of them lost, the simulator never has more than max_in_flight
frames beyond a consumer's acknowledged count, and a lost batch does not stall the run; a
consumer that loses frames (a keep-last queue under a flood) is placed at the frame its ack
names and does not stall it either."""
from __future__ import annotations

import json
import subprocess
import sys
import textwrap

from conftest import ROOT

SCRIPT = textwrap.dedent(r'''
    import json, sys
    import rclpy
    import msg_tools
    from delay_vicsek_ros.nodes.events import FrameAck
    from delay_vicsek_ros.nodes.simulator import RunState, SimulatorNode

    rclpy.init(args=["acks", "--ros-args", "-p", "n_particles:=20", "-p", "steps:=59",
                     "-p", "consumers:=analyzer", "-p", "max_in_flight:=6"])
    sim = SimulatorNode()
    consumer = rclpy.create_node("analyzer")
    ack = FrameAck(consumer, 3, hello=False)    # the consumers' acks, every 3 frames
    sent = []
    ack._pub.publish = sent.append              # (delivered by hand below, or lost)
    deliver = lambda: sim._on_ack(sent[-1])
    lose_frames = sys.argv[1] == "lost_frames"
    ack.hello()
    deliver()
    sim._begin_run()
    ack.run_id = sim.run_id                     # (the consumer has taken the run's provenance)
    sim._state = RunState.RUNNING
    arrived = 0                                 # frames that reached the consumer or were lost
    worst, rounds, lost = 0, 0, 0
    while sim._state is not RunState.FINISHED and rounds < 1000:
        rounds += 1
        while sim._state is RunState.RUNNING and sim.flow.may_publish():
            sim._publish_frame()
            worst = max(worst, sim.flow.published - sim.flow.acks["/analyzer"][0])
        while arrived < sim.flow.published:    # the consumer takes what was published
            arrived += 1
            if lose_frames and arrived % 5 == 0 and arrived < sim.flow.published:
                lost += 1                       # every 5th frame never reaches it
                continue
            before = len(sent)
            ack.frame((arrived - 1) * 10**9)    # the stamp of step arrived - 1
            if not lose_frames and len(sent) > before and len(sent) % 4 == 0:
                lost += 1                       # every 4th ack message is lost
            elif len(sent) > before:
                deliver()
        if not sim.flow.may_publish() or sim._state is RunState.FINISHED:
            before = len(sent)
            ack.flush()                         # the consumer's idle timer
            if len(sent) > before:
                deliver()
    out = {"published": sim.flow.published, "worst": worst, "lost": lost, "rounds": rounds,
           "state": sim._state.value, "acked": sim.flow.acks["/analyzer"][0],
           "batches": len(sent), "pending": sim._not_done(), "handled": ack.frames}
    sim.destroy_node(); consumer.destroy_node(); rclpy.try_shutdown()
    print(json.dumps(out))
''')


def run_script(tmp_path, mode: str) -> dict:
    from conftest import new_domain_id, ros_env_for

    script = tmp_path / "acks.py"
    script.write_text(SCRIPT)
    proc = subprocess.run([sys.executable, str(script), mode], env=ros_env_for(new_domain_id()),
                          capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-4000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_batched_acks_keep_the_bound_and_a_lost_batch_does_not_stall(tmp_path):
    r = run_script(tmp_path, "lost_acks")
    assert r["state"] == "finished" and r["published"] == 60 and r["acked"] == 60
    assert r["pending"] == []                   # nothing left unacknowledged at the end
    assert r["worst"] <= 6                      # never beyond max_in_flight
    assert r["worst"] == 6                      # ... and the window is used
    assert r["lost"] >= 3                       # acks were lost, and the run went on
    assert r["batches"] < 60 // 3 + 20          # batches, not one ack per frame


def test_a_consumer_that_loses_frames_does_not_stall_the_run(tmp_path):
    # every 5th frame that is not the newest never reaches the consumer (a keep-last queue
    # keeps the newest): its count falls 7 behind, more than max_in_flight (6); placed by its
    # count the run would block for good once 6 behind
    r = run_script(tmp_path, "lost_frames")
    assert r["state"] == "finished" and r["published"] == 60 and r["acked"] == 60, r
    assert r["lost"] == 7 and r["handled"] == 60 - 7
    assert r["pending"] == [] and r["worst"] <= 6
