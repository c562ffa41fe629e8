"""The simulator's flow control (nodes/flow_control.py) without ROS: which acks count, the
window of max_in_flight frames, a silent consumer dropped after ack_timeout and back with its
next ack, what an exit still waits for; a hand-driven clock and a status that keeps the events."""
from __future__ import annotations

import subprocess
import sys

import pytest

from delay_vicsek_ros.nodes.flow_control import FlowControl
from delay_vicsek_ros.nodes.protocol import Ack

from conftest import ROOT

RUN = "aaaa00000001"


class Clock:
    def __init__(self):
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


class Events:
    """The ``event`` / ``throttled`` of events.Status, kept as (name, fields)."""

    def __init__(self):
        self.seen: list[tuple[str, dict]] = []

    def event(self, event, **fields):
        self.seen.append((event, fields))

    def throttled(self, event, count=1, *, key="", period=1.0, **fields):
        self.seen.append((event, dict(fields, key=key)))

    def names(self) -> list[str]:
        return [e for e, _ in self.seen]


def flow(consumers=("/analyzer", "/recorder"), max_in_flight=3, ack_timeout=5.0):
    clock, events = Clock(), Events()
    return FlowControl(consumers, max_in_flight, ack_timeout, events, runs=(RUN,),
                       clock=clock), clock, events


def stamp(k: int) -> int:
    """The stamp of the k-th frame published (from 1), in ns."""
    return 5000 + 10 * k


def publish(f: FlowControl, n: int, run_id: str = RUN) -> None:
    for _ in range(n):
        assert f.may_publish()
        f.frame_published(run_id, stamp(f.published + 1))


def test_no_ros_is_imported():
    code = ("import sys, delay_vicsek_ros.nodes.flow_control; "
            "assert not [m for m in sys.modules if m.startswith(('rclpy', 'rcl_'))]")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT, timeout=60)


def test_without_consumers_every_frame_may_go():
    f, _, events = flow(consumers=())
    publish(f, 100)
    assert f.published == 100 and f.pending(RUN, set()) == [] and events.seen == []


def test_which_acks_count():
    f, clock, events = flow()
    assert not f.take(Ack("/other", RUN, 0, -1))                  # not a consumer
    assert not f.take(Ack("analyzer", RUN, 0, -1))                # a bare name is not one
    assert not f.take(Ack("/analyzer", "bbbb00000002", 0, -1))    # another simulator's run
    assert f.acks == {} and not f.said_hello("/analyzer")
    assert f.take(Ack("/analyzer", "", 0, -1))                    # no run seen yet: counts
    assert f.said_hello("/analyzer") and f.acks["/analyzer"] == (0, clock.t, "")
    f.add_run("cccc00000003")                                     # a reset: a new run counts
    assert f.take(Ack("/recorder", "cccc00000003", 0, -1))
    publish(f, 2)
    assert not f.take(Ack("/analyzer", RUN, 3, 0))                # more than were published
    assert events.seen == [("ack_rejected", {
        "consumer": "/analyzer", "key": "/analyzer",
        "reason": "an ack of 3 frames from /analyzer, but 2 were published; not a consumer's "
                  "(ignored)"})]
    assert f.acks["/analyzer"][0] == 0                            # the forged ack changed nothing
    assert f.take(Ack("/analyzer", RUN, 2, 0)) and f.acks["/analyzer"][0] == 2


def test_the_window_is_max_in_flight_frames_beyond_the_slowest_ack():
    f, _, events = flow(max_in_flight=3)
    f.take(Ack("/analyzer", RUN, 0, -1))
    f.take(Ack("/recorder", RUN, 0, -1))
    publish(f, 3)
    assert not f.may_publish()                     # both 3 behind
    f.take(Ack("/analyzer", RUN, 3, 0))
    assert not f.may_publish()                     # the recorder still is
    f.take(Ack("/recorder", RUN, 1, 0))
    publish(f, 1)
    assert not f.may_publish()                     # recorder: 4 - 1 = 3 behind
    assert f.pending(RUN, set()) == ["/analyzer", "/recorder"]
    assert events.seen == []


@pytest.mark.parametrize("ack_first", [False, True])
def test_a_silent_consumer_is_dropped_and_comes_back(ack_first):
    f, clock, events = flow(consumers=("/analyzer",), max_in_flight=2, ack_timeout=5.0)
    f.take(Ack("/analyzer", RUN, 0, -1))
    publish(f, 2)
    if ack_first:
        clock.t += 10.0                            # silent for long, but blocked only now
    assert not f.may_publish()
    clock.t += 5.0
    assert not f.may_publish()                     # not more than ack_timeout yet
    assert events.seen == []
    clock.t += 0.5
    assert f.may_publish()                         # silent and blocked > 5 s: dropped
    assert events.seen == [("consumer_lost", {
        "consumer": "/analyzer", "acked": 0, "published": 2,
        "reason": "no ack for 5 s; dropped from flow control"})]
    assert f.lost == {"/analyzer"} and f.active() == [] and f.pending(RUN, set()) == []
    publish(f, 5)                                  # no longer holds anything back
    assert f.take(Ack("/analyzer", RUN, 3, 0))
    assert events.names() == ["consumer_lost", "consumer_back"]
    assert events.seen[-1] == ("consumer_back", {"consumer": "/analyzer"})
    assert f.lost == set() and not f.may_publish()     # 7 - 3 >= 2: in the window again


def test_a_fresh_ack_keeps_a_blocked_consumer():
    f, clock, events = flow(consumers=("/analyzer",), max_in_flight=2, ack_timeout=5.0)
    f.take(Ack("/analyzer", RUN, 0, -1))
    publish(f, 2)
    assert not f.may_publish()
    clock.t += 4.0
    f.take(Ack("/analyzer", RUN, 0, -1))           # still behind, but not silent
    clock.t += 4.0
    assert not f.may_publish() and events.seen == []


def test_a_consumer_that_lost_frames_is_placed_by_the_frame_its_ack_names():
    # frames 3 and 4 never reached the analyzer (a keep-last queue under a flood): it has
    # handled 3 frames, the 5th the last
    f, _, events = flow(consumers=("/analyzer",), max_in_flight=3)
    f.take(Ack("/analyzer", RUN, 0, -1))
    publish(f, 2)
    f.take(Ack("/analyzer", RUN, 2, stamp(2)))
    publish(f, 3)
    assert not f.may_publish()
    f.take(Ack("/analyzer", RUN, 3, stamp(5)))
    assert f.acks["/analyzer"][0] == 5
    publish(f, 3)
    assert not f.may_publish()
    f.take(Ack("/analyzer", RUN, 6, stamp(8)))
    assert f.may_publish() and f.pending(RUN, set()) == [] and events.seen == []
    # by its count alone (a stamp not among the recent frames) the two frames it lost hold it
    # back for the rest of the run: blocked one frame sooner
    g, _, _ = flow(consumers=("/analyzer",), max_in_flight=3)
    publish(g, 2)
    g.take(Ack("/analyzer", RUN, 2, stamp(2)))
    publish(g, 3)
    g.take(Ack("/analyzer", RUN, 3, 999))
    publish(g, 1)
    assert not g.may_publish() and g.pending(RUN, set()) == ["/analyzer"]


def test_a_stamp_is_placed_in_its_own_run_and_only_while_recent():
    f, _, _ = flow(consumers=("/analyzer",), max_in_flight=3)
    f.add_run("cccc00000003")
    publish(f, 2)                                             # run RUN: frames 1, 2
    publish(f, 1, run_id="cccc00000003")                      # the next run: frame 3
    assert f.place(Ack("/analyzer", RUN, 0, stamp(2))) == 2
    assert f.place(Ack("/analyzer", "cccc00000003", 0, stamp(3))) == 3
    assert f.place(Ack("/analyzer", "cccc00000003", 0, stamp(2))) == 0   # not that run's
    assert f.place(Ack("/analyzer", RUN, 1, 12345)) == 1                 # unknown: its count
    for _ in range(200):
        f.take(Ack("/analyzer", "cccc00000003", 0, stamp(f.published)))
        publish(f, 1, run_id="cccc00000003")
    assert f.place(Ack("/analyzer", RUN, 0, stamp(2))) == 0              # long gone
    assert len(f.placed) == 64 and f.place(
        Ack("/analyzer", "cccc00000003", 0, stamp(f.published))) == f.published


def test_pending_names_the_run_to_followers_only():
    f, _, _ = flow()
    publish(f, 2)
    f.take(Ack("/analyzer", RUN, 2, 1))
    f.take(Ack("/recorder", "", 2, 1))             # every frame, but no run named
    assert f.pending(RUN, set()) == []
    assert f.pending(RUN, {"/recorder"}) == ["/recorder"]
    assert f.pending("dddd00000004", {"/analyzer"}) == ["/analyzer"]
