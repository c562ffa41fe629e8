"""A run bound to its simulator: what the frame consumers (analyzer, recorder) take as their
run, and what they report as foreign.

Plain ROS 2 does not authenticate publishers, and the nodes' executor (rclpy's EventsExecutor)
does not tell a callback which publisher sent a message. A consumer therefore binds its run to
what it can check, once, for its whole life:

* **the run id.** The first provenance of a run that a simulator announced on flock/status
  (``ready``, ``started``, ``finished``) binds the node to that run. A later provenance is taken
  only if it is the successor that the bound run's simulator announced with its ``reset``, and
  only by a node that follows runs (the analyzer does; the recorder with ``follow_runs``). A
  provenance of any other run is foreign, and so is another simulator's announcement.
* **every frame.** A frame of the run is laid out as a PoseArray of the run's N poses in its
  frame_id (``msg_tools.pose_array_layout``: a length and a 20-byte comparison), is stamped on
  the run's frame grid (a multiple of record_every x time_step, at most steps x time_step) and
  later than the run's last frame — while another writer is matched on flock/poses, exactly
  the next frame. Anything else on flock/poses is foreign.
* **the clock** (the recorder): a clock value on the run's frame grid and after the last clock
  value taken (the simulator publishes its clock in increasing order, and a reliable topic keeps
  one writer's order; the clock and the frames are two topics, which the executor may take in
  either order, so a clock value may come after later frames) — while another writer is matched
  on the clock topic, exactly the next clock value.
* **the writers.** flock/poses, flock/provenance (and clock) have one publisher, the
  simulator: a second writer matched to the node's subscription (another simulator,
  ``ros2 topic pub``, a spoofer) is a conflict even if each of its messages is refused.

A foreign message never enters the run: it is not analysed, not written to the run's topic, not
acknowledged (flow control counts the run's frames only), and never rolls a bag or restarts an
analysis. Each conflict is counted and reported as a ``conflict`` event on flock/status (which
the recorder records: at most one event a second per kind, carrying the running count); the
node's closing event carries the counts, and the node exits with :data:`CONFLICT_STATUS` and
one line naming them.
"""
from __future__ import annotations

import re
import struct
from collections import Counter
from typing import Any

import msg_tools

__all__ = ["CONFLICT_STATUS", "Foreign", "NotFollowed", "RunBinding", "RUN_ID"]

#: exit status of a consumer that saw conflicting publishers on its topics
CONFLICT_STATUS = 3
#: the form of a run id (the simulator's: 12 hex digits)
RUN_ID = re.compile(r"[0-9a-f]{1,32}")
#: seconds between two ``conflict`` events of one kind (each is counted)
REPORT_PERIOD = 1.0

_TIME = struct.Struct("<iI")
_ANNOUNCING = ("ready", "started", "finished")


class Foreign(Exception):
    """A message that is not part of the bound run (the message says why)."""


class NotFollowed(Foreign):
    """A frame of the bound simulator's next run, which this node does not follow."""


class RunBinding:
    """The run a consumer follows. ``status`` is the node's :class:`events.Status`; ``follow``:
    take the successor of the bound run that its simulator announced with ``reset``."""

    def __init__(self, node, status, *, follow: bool):
        self._node = node
        self.status = status
        self.follow = bool(follow)
        self.run_id: str | None = None       # the bound run (None before the first provenance)
        self.runs: list[str] = []            # every run taken (the bound one, its successors)
        self.successor: str | None = None    # announced by the bound run's reset
        self.announced: set[str] = set()
        self._pending: dict[str, Any] = {}   # provenance of runs not (yet) announced
        self._payload: bytes | None = None   # the bound run's provenance
        self.conflicts: Counter[str] = Counter()
        self._foreign_runs: set[str] = set()
        self.writers: dict[str, int] = {}
        self._layout = None
        self._grid = 1
        self._end = None
        self.last_ns: int | None = None
        self.new_run = False                 # the last accepted frame began the successor run
        self._shared = False                 # more than one writer on the frame topic now
        self._clock_shared = False           # more than one writer on the clock topic now
        self._before: int | None = None
        self._last_clock: int | None = None  # the last clock value taken

    # ------------------------------------------------------------------ conflicts
    def conflict(self, kind: str, reason: str, **fields: Any) -> None:
        """Count one conflict of ``kind``; report it (at most once a second per kind, with the
        running ``total``)."""
        self.conflicts[kind] += 1
        self.status.throttled("conflict", key=kind, period=REPORT_PERIOD, kind=kind,
                              reason=reason, **fields)

    def summary(self) -> str | None:
        """One line naming the conflicts, None without any."""
        if not self.conflicts:
            return None
        parts = ", ".join(f"{kind} {n}" for kind, n in sorted(self.conflicts.items()))
        run = self.run_id or "none"
        return (f"conflict: messages of another publisher on this node's topics were refused "
                f"(run {run}; {parts}); see the 'conflict' events on flock/status")

    # ------------------------------------------------------------------ announcements
    def on_status(self, ev: dict) -> Any:
        """Learn the runs simulators announce. Returns the provenance payload of a run that
        was waiting for its announcement (the caller applies it), else None."""
        event, rid = ev["event"], ev.get("run_id")
        if event == "reset":
            nxt = ev.get("next_run_id")
            if not (isinstance(nxt, str) and RUN_ID.fullmatch(nxt)):
                return None
            if self.run_id is not None and rid == self.run_id:
                self.successor = nxt
            elif self.run_id is not None:
                self._foreign_run(rid, f"a simulator of run {rid!s:.40} was reset")
                return None
            return self._announce(nxt)
        if event not in _ANNOUNCING or not (isinstance(rid, str) and RUN_ID.fullmatch(rid)):
            return None
        if self.run_id is not None and rid not in self.runs and rid != self.successor:
            self._foreign_run(rid, f"another simulator announced run {rid} ('{event}'); this "
                                   f"node follows run {self.run_id}")
            return None
        return self._announce(rid)

    def _foreign_run(self, rid: Any, reason: str) -> None:
        key = str(rid)[:40]          # (any JSON value: what a stray publisher sent)
        if key not in self._foreign_runs and len(self._foreign_runs) < 1000:
            self._foreign_runs.add(key)
            self.conflict("simulator", reason, run_id_seen=key)

    def _announce(self, rid: str) -> Any:
        if rid in self.announced:
            return None
        if len(self.announced) < 1000:
            self.announced.add(rid)
        return self._pending.pop(rid, None)

    # ------------------------------------------------------------------ provenance
    def provenance(self, rid: str, payload: bytes) -> str:
        """Decide on a provenance of run ``rid`` (``payload``: its bytes): "bind" (the first
        run), "next" (the announced successor, followed), "first" (the provenance of a run its
        frames began), "same" (the run's provenance again, byte for byte), "pending" (not
        announced yet: kept, returned by :meth:`on_status` once announced) or "unfollowed"
        (the successor, not followed). Raises :class:`Foreign` for a provenance of any other
        run, or a second, different one of the bound run."""
        if not RUN_ID.fullmatch(rid):
            raise Foreign(f"run id {rid!r:.40} is not a run id (1 to 32 hex digits)")
        if rid == self.run_id:
            if self._payload is None:
                self._payload = bytes(payload)
                return "first"
            if bytes(payload) == self._payload:
                return "same"
            raise Foreign(f"a second provenance of run {rid} that differs from the first")
        if self.run_id is not None and rid != self.successor:
            raise Foreign(f"a provenance of run {rid}; this node follows run {self.run_id}")
        if rid not in self.announced:
            if self.run_id is None and len(self._pending) < 16:
                self._pending[rid] = payload
            return "pending"
        if self.run_id is not None and not self.follow:
            return "unfollowed"
        decision = "bind" if self.run_id is None else "next"
        self._take(rid)
        self._payload = bytes(payload)
        return decision

    def _take(self, rid: str) -> None:
        if self.run_id is not None:
            self.last_ns = None          # the successor's frames start again from step 0
            self._last_clock = None
        self.run_id = rid
        self.runs.append(rid)
        self.successor = None
        self._pending.clear()
        self._payload = None

    # ------------------------------------------------------------------ frames
    def expect(self, n_particles: int, frame_id: str, time_step_ns: int, record_every: int,
               steps: int) -> None:
        """The frames of the run: ``n_particles`` poses in ``frame_id``, a frame every
        ``record_every`` steps of ``time_step_ns`` up to step ``steps``. MsgError for a
        frame_id no PoseArray can carry."""
        self._layout = msg_tools.pose_array_layout(int(n_particles), frame_id)
        self._grid = int(time_step_ns) * int(record_every)
        self._end = int(time_step_ns) * int(steps)
        self._shape = (int(n_particles), frame_id)

    def frame(self, data) -> int:
        """The stamp of a frame of the run; :class:`Foreign` for anything else. Once the bound
        run's simulator announced a successor, a frame at or before the last one begins that
        run if this node follows runs (:attr:`new_run` is then true); a node that does not gets
        :class:`NotFollowed` for every frame from then on."""
        self.new_run = False
        if len(data) < 12:
            raise Foreign(f"{len(data)} bytes are not a PoseArray")
        sec, nsec = _TIME.unpack_from(data, 4)
        stamp = sec * 1_000_000_000 + nsec
        layout = self._layout
        if layout is None:
            return stamp            # no run known yet (the recorder before the provenance)
        if not layout.matches(data):
            n, fid = self._shape
            raise Foreign(f"not a frame of the run: {n} poses in frame {fid!r:.40} expected "
                          f"({len(data)} bytes)")
        if stamp % self._grid or not 0 <= stamp <= self._end:
            raise Foreign(f"stamp {stamp} ns is not on the run's frame grid (multiples of "
                          f"{self._grid} ns up to {self._end} ns)")
        if self.successor is not None and not self.follow:
            # (the bound run ended with its simulator's reset: what follows is the next run)
            raise NotFollowed(f"a frame of run {self.successor}, which this node does not "
                              "follow")
        last = self.last_ns
        if last is not None and stamp <= last:
            if self.successor is None:
                raise Foreign(f"stamp {stamp} ns is not after the run's last frame ({last} ns)")
            self._take(self.successor)
            self.new_run = True
        elif last is not None and self._shared and stamp != last + self._grid:
            # (frames may be lost, but while another writer is on the topic a gap is more
            # likely its frame than a loss: only the run's next frame is taken)
            raise Foreign(f"stamp {stamp} ns is not the run's next frame ({last + self._grid} "
                          "ns) while another publisher is on the topic")
        self._before, self.last_ns = self.last_ns, stamp
        return stamp

    def undo_frame(self) -> None:
        """The frame :meth:`frame` just took was not usable after all (it does not decode):
        the run's last frame is the one before it again."""
        self.last_ns = self._before

    def clock(self, stamp: int) -> None:
        """Check a clock value: the sim time of a frame of the run, on its frame grid and after
        the last clock value taken — while another writer is on the clock topic, the next one
        (:class:`Foreign` otherwise; :class:`NotFollowed` once the next run, not followed,
        began). Not compared with the frames: the executor takes the clock and the frames, two
        topics, in either order."""
        if self._layout is None:
            return
        if self.successor is not None and not self.follow:
            raise NotFollowed(f"the clock of run {self.successor}, not followed")
        if stamp % self._grid or not 0 <= stamp <= self._end:
            raise Foreign(f"clock {stamp} ns is not on the run's frame grid (multiples of "
                          f"{self._grid} ns up to {self._end} ns)")
        last = self._last_clock
        if last is not None and self.successor is None:
            if stamp <= last:
                # (the simulator publishes each frame time once, in order; a copy's bytes are
                # the same)
                raise Foreign(f"clock {stamp} ns is not after the run's last clock ({last} ns)")
            if self._clock_shared and stamp != last + self._grid:
                raise Foreign(f"clock {stamp} ns is not the run's next clock ({last + self._grid}"
                              " ns) while another publisher is on the topic")
        self._last_clock = stamp

    # ------------------------------------------------------------------ writers
    def matched(self, topic: str, info, *, frames: bool = False, clock: bool = False) -> None:
        """A subscription's ``matched`` event on a simulator-only topic (``frames``: the frame
        topic, ``clock``: the clock): a writer beyond the first is a conflict, and while there
        is more than one on the frame (clock) topic only the run's next frame (clock value) is
        taken (no gap)."""
        if frames:
            self._shared = int(info.current_count) > 1
        if clock:
            self._clock_shared = int(info.current_count) > 1
        total = int(info.total_count)
        if total <= max(1, self.writers.get(topic, 1)):
            return
        self.writers[topic] = total
        try:
            names = sorted({f"{i.node_namespace.rstrip('/')}/{i.node_name}" for i in
                            self._node.get_publishers_info_by_topic(topic)})
        except Exception:   # noqa: BLE001 - the graph is shutting down: the count suffices
            names = []
        self.conflict("publisher", f"{total} publishers have matched {topic} (one expected: "
                                   "the simulator)", topic=topic, publishers=names[:8])
