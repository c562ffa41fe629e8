"""The simulator's flow control, without ROS: whether the next frame may be published.

Each consumer (a fully qualified node name) acknowledges on flock/ack the frames it has handled
(:class:`.protocol.Ack`: their count and the stamp of the last). :class:`FlowControl` keeps the
latest ack of each, the frames published, the runs whose acks count and the consumers dropped
for silence, and decides:

* a consumer's place is the frame its ack names by run and stamp: the publication count at that
  frame, for the recent frames (a few windows); its count of frames handled where the stamp is
  not one of them (a hello, stamp -1). A consumer that lost frames (a keep-last queue under a
  flood of another publisher's messages) is then not behind for ever by the frames it lost;

* an ack counts when it comes from a consumer and names one of the node's runs (or none yet,
  ``""``); an ack of more frames than were published is refused (``ack_rejected``, throttled:
  it would open the flow control);
* the next frame may go out while every consumer not dropped is fewer than ``max_in_flight``
  frames behind its last ack;
* a consumer that holds publishing back and has sent no ack for ``ack_timeout`` s, while
  publishing has been held back that long, is dropped (``consumer_lost``); its next ack brings
  it back (``consumer_back``).

The events go to ``status``, anything with the ``event(name, **fields)`` and ``throttled(name,
count, *, key, **fields)`` of :class:`.events.Status`; the time comes from ``clock`` (the steady
clock). The node keeps the ROS side: the subscription that parses the acks, the timers that
publish, the graph queries (who is subscribed to what).
"""
from __future__ import annotations

import time
from collections import deque
from typing import Callable, Iterable

__all__ = ["FlowControl"]


class FlowControl:
    """The flow-control state of a simulator: ``consumers`` (fully qualified node names),
    ``acks`` {consumer: (frames acked, clock time of the ack, the run it names)}, ``lost`` (the
    consumers dropped for silence), ``runs`` (the run ids whose acks count) and ``published``
    (frames published since the node started, over all its runs); ``placed`` {(run id, stamp):
    publication count} of the recent frames."""

    def __init__(self, consumers: Iterable[str], max_in_flight: int, ack_timeout: float,
                 status, *, runs: Iterable[str] = (),
                 clock: Callable[[], float] = time.monotonic):
        self.consumers = list(consumers)
        self.max_in_flight = max_in_flight
        self.ack_timeout = ack_timeout
        self.status = status
        self.acks: dict[str, tuple[int, float, str]] = {}
        self.lost: set[str] = set()
        self.runs: set[str] = set(runs)
        self.published = 0
        self.placed: dict[tuple[str, int], int] = {}
        self._recent: deque[tuple[tuple[str, int], int]] = deque()
        self._keep = max(64, 4 * max_in_flight)
        self._clock = clock
        self._blocked_since: float | None = None

    def add_run(self, run_id: str) -> None:
        """Count the acks that name ``run_id`` (a new run of this node)."""
        self.runs.add(run_id)

    def frame_published(self, run_id: str, stamp_ns: int) -> None:
        """One more frame went out: the frame of run ``run_id`` at ``stamp_ns``."""
        self.published += 1
        key = (run_id, stamp_ns)
        self.placed[key] = self.published
        self._recent.append((key, self.published))
        if len(self._recent) > self._keep:
            old, count = self._recent.popleft()
            if self.placed.get(old) == count:      # (not published again since)
                del self.placed[old]

    def place(self, ack) -> int:
        """The frames ``ack`` acknowledges: the publication count at the frame it names, or
        its count of frames handled where that frame is not a recent one (never less)."""
        return max(ack.frames, self.placed.get((ack.run_id, ack.stamp_ns), 0))

    def take(self, ack) -> bool:
        """Record ``ack`` (``node``, ``run_id``, ``frames``); False when it does not count: not a
        consumer's, of another simulator's run, or of more frames than were published."""
        name = ack.node
        if name not in self.consumers or (ack.run_id and ack.run_id not in self.runs):
            return False    # not a consumer of ours, or one of another simulator's runs
        if ack.frames > self.published:
            # a consumer acks the frames it took of this node's runs: never more than were sent
            self.status.throttled("ack_rejected", key=name, consumer=name,
                                  reason=f"an ack of {ack.frames} frames from {name}, but "
                                         f"{self.published} were published; not a "
                                         "consumer's (ignored)")
            return False
        self.acks[name] = (self.place(ack), self._clock(), ack.run_id)
        if name in self.lost:
            self.lost.discard(name)
            self.status.event("consumer_back", consumer=name)
        return True

    def may_publish(self) -> bool:
        """Whether the next frame may go out now; drops (``consumer_lost``) a consumer that
        has held it back, silent, for ``ack_timeout`` s."""
        now = self._clock()
        for name in self.consumers:
            if name in self.lost:
                continue
            frames, t, _ = self.acks.get(name, (0, now, ""))
            if self.published - frames >= self.max_in_flight:
                if now - t > self.ack_timeout and (self._blocked_since is not None and
                                                   now - self._blocked_since > self.ack_timeout):
                    self.lost.add(name)
                    self.status.event("consumer_lost", consumer=name, acked=frames,
                                      published=self.published,
                                      reason=f"no ack for {self.ack_timeout:g} s; dropped from "
                                             "flow control")
                    continue
                if self._blocked_since is None:
                    self._blocked_since = now
                return False
        self._blocked_since = None
        return True

    def said_hello(self, name: str) -> bool:
        """Whether consumer ``name`` has sent an ack (a hello: 0 frames) that counts."""
        return name in self.acks

    def active(self) -> list[str]:
        """The consumers not dropped for silence."""
        return [n for n in self.consumers if n not in self.lost]

    def pending(self, run_id: str, followers: set[str]) -> list[str]:
        """The active consumers that have not acknowledged every frame published, and those
        among ``followers`` (the nodes subscribed to flock/provenance) whose ack does not name
        ``run_id``."""
        out = []
        for name in self.active():
            frames, _, acked_run = self.acks.get(name, (0, 0.0, ""))
            if frames < self.published or (name in followers and acked_run != run_id):
                out.append(name)
        return out
