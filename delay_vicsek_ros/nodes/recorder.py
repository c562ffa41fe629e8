"""recorder: records topics raw into a rosbag2 MCAP bag (msg_tools.BagWriter), sim-time stamped.

* Subscribes raw (CDR bytes are written as received) to ``topics`` (default: the topics marked
  recorded in ``interface.INTERFACE``: frames, clock, provenance, status, commands, script and
  the stamped analysis outputs — not the acks, the hand-published leader/* inputs or the
  unstamped Float64 outputs), each with a QoS matched to it: the project's own profile
  for project topics (transient local for the latched ones), for any other topic the offered
  QoS of its publishers (reliable / transient local only if every publisher offers it), as
  ``ros2 bag record`` does. Other topics are found by polling the graph.
* Topic names: relative names resolve in the recorder's namespace; in the bag a topic is
  stored under its name *relative to that namespace* (``/flockA/flock/poses`` is stored as
  ``/flock/poses``), so the bag of a namespaced flock reads like any other (``delay-vicsek
  analyze``); the namespace is in custom_data ``delay_vicsek_ros.namespace``.
* Stamps are sim time, never wall time: the header stamp for messages with a std_msgs/Header
  first (PoseArray, Vector3Stamped, ...), the clock value for clock, and the latest clock for
  the rest (0 before the first clock) and for a message too short to hold a header (recorded
  as received). log_time = publish_time = that stamp, raised to the previous message's log time
  if it is earlier (messages of different topics arrive slightly out of order), so the file is
  in log-time order; a message whose stamp is negative cannot be stored in MCAP and is dropped
  (status "dropped").
* One run, one simulator (:mod:`.identity`): the first provenance of a run a simulator
  announced on flock/status binds the recorder to that run for its whole life. Frames, clock
  messages and provenances that are not the run's (another simulator, a stray or spoofing
  publisher: a PoseArray of another N or frame_id, a stamp off the run's frame grid or going
  back, a provenance of another run) are not written to the run's topics and not acknowledged:
  each is counted and reported as a ``conflict`` event (recorded on flock/status), and the
  recorder exits with status 3 and one line naming them. A provenance whose run id no simulator
  announced (before the run is bound) is not recorded (status "ignored").
* One run per bag: the recorder records the run it was started for. With ``follow_runs`` true
  it also follows that simulator's next runs (after ``~/reset``: the successor the bound run's
  ``reset`` event announced): the bag is closed and the next one opened at ``<output>_run2``,
  ``_run3``, ... (status "bag_rolled"); without it, the next run is not recorded (status
  "run_not_followed"; its frames are acknowledged, so the simulator is not held up).
* Each bag ends with the recorder's ``bag_closed`` event on flock/status (written into the bag
  itself): its message counts, drops, warnings and conflicts.
* Write errors (full disk, file size limit): status "recording_failed", the bag is closed as
  it is (metadata.yaml counts what was flushed; ``BagReader(path, recover=True)`` reads it),
  and the node exits with status 1.
* metadata.yaml version 9 with the publishers' offered QoS and RIHS01 type hashes (msg_tools);
  the latest /flock/provenance is also stored in custom_data (as the batch bags have it).
* Crash safety: a chunk is written and flushed to the OS whenever ``chunk_size`` bytes are
  buffered and every ``flush_period`` seconds of the steady clock, so a killed recorder leaves a bag that
  ``msg_tools.BagReader(path, recover=True)`` reads up to its last chunk. SIGINT/SIGTERM: the
  queued messages are drained, then the bag is closed with correct message counts.
* As a flow-control consumer (simulator ``consumers``) it acks each /flock/poses frame after
  writing it.
"""
from __future__ import annotations

import json
import os
import struct
import sys
import time
from collections import Counter
from functools import partial

import msg_tools
from msg_tools.qos import INFINITE_DURATION

from ..batch import PROVENANCE_KEY
from . import interface
from .base import FlockNode
from .events import FrameAck, Status
from .identity import CONFLICT_STATUS, Foreign, NotFollowed, RunBinding
from .parameters import declare_node_param
from .protocol import ProtocolError, parse_provenance, parse_status, split_names
from .runtime import request_exit, run_node

NAMESPACE_KEY = "delay_vicsek_ros.namespace"
COMPRESSION = ("none", "lz4", "zstd")

_TIME = struct.Struct("<iI")


def offered_qos(profile) -> dict:
    """A publisher's offered QoS (rclpy QoSProfile from the graph) in rosbag2's metadata form."""
    def dur(d) -> dict:
        ns = int(getattr(d, "nanoseconds", 0))
        if ns <= 0 or ns >= 2**63 - 1:
            return dict(INFINITE_DURATION)
        return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}

    def name(policy, valid) -> str:
        text = getattr(policy, "name", str(policy)).lower()
        return text if text in valid else "unknown"

    return {
        "history": "unknown",
        "depth": 0,
        "reliability": name(profile.reliability, ("reliable", "best_effort", "system_default")),
        "durability": name(profile.durability, ("volatile", "transient_local",
                                                "system_default")),
        "deadline": dur(profile.deadline),
        "lifespan": dur(profile.lifespan),
        "liveliness": name(profile.liveliness, ("automatic", "manual_by_topic",
                                                "system_default")),
        "liveliness_lease_duration": dur(profile.liveliness_lease_duration),
        "avoid_ros_namespace_conventions": bool(profile.avoid_ros_namespace_conventions),
    }


def _resolve(topic: str, namespace: str) -> tuple[str, str]:
    """(name to subscribe, name in the bag) of a configured topic: relative names resolve in
    ``namespace``; the bag stores names relative to it (as absolute names)."""
    ns = namespace.rstrip("/")
    full = topic if topic.startswith("/") else f"{ns}/{topic}"
    stored = full[len(ns):] if ns and full.startswith(ns + "/") else full
    return full, stored


class RecorderNode(FlockNode):
    def __init__(self, *, node_name: str = "recorder", qos_profiles=None, **kwargs):
        """``qos_profiles``: optional {kind: QoSProfile} replacing interface.qos(kind)."""
        super().__init__(node_name, qos_profiles=qos_profiles, **kwargs)

        param = declare_node_param
        self.output = param(self, "output", "bags/live", "bag directory to write (rosbag2 layout); "
                            "with follow_runs, later runs of the simulator (after ~/reset) go to "
                            "<output>_run2, ...")
        self.follow_runs = param(self, "follow_runs", False, "also record the next runs of the "
                                 "bound simulator (after its ~/reset), each in a bag of its own; "
                                 "false: record only the run the recorder was started for")
        self.overwrite = param(self, "overwrite", False, "replace an existing bag directory")
        topics = param(self, "topics", ",".join(interface.RECORDED_BY_DEFAULT),
                       "comma-separated topics to record, relative to the node's namespace or "
                       "absolute (default: the project topics marked recorded in the interface "
                       "table)")
        self.chunk_size = param(self, "chunk_size", 1 << 20, "bytes of messages per MCAP chunk",
                                low=1, high=1 << 40)
        self.compression = param(self, "compression", "lz4", "MCAP chunk compression: 'lz4' "
                                 "(0.63 of the size for ~0.07 ms of CPU per N = 1000 frame), "
                                 "'zstd' "
                                 "(0.55, ~0.35 ms) or 'none' (rosbag2's default); all read by "
                                 "rosbags, mcap and msg_tools")
        if self.compression not in COMPRESSION:
            raise interface.NodeError(
                f"parameter 'compression' = {self.compression!r} must be one of "
                f"{', '.join(COMPRESSION)}")
        self.flush_period = param(self, "flush_period", 1.0, "also end a chunk every so many "
                                  "seconds (steady clock; crash safety); 0 = by size only",
                                  low=0.0, high=1e6)
        self.ack_every = param(self, "ack_every", interface.ACK_EVERY,
                               "flow-control ack every so many frames", low=1, high=100000)
        self.queue_depth = param(self, "queue_depth", interface.FRAME_DEPTH, "KEEP_LAST depth "
                                 "of the flock/poses and clock subscriptions", low=1,
                                 high=100000)
        self.topics = split_names(topics)
        if not self.topics:
            raise interface.NodeError("parameter 'topics' is empty: name at least one topic")
        bad = [t for t in self.topics if t.startswith("~") or "//" in t or t.endswith("/")]
        if bad:
            raise interface.NodeError(
                f"parameter 'topics': {bad} are not topic names (use names like "
                f"'{interface.POSES}' or '/{interface.POSES}')")
        self.namespace = self.get_namespace()
        self._resolved = {t: _resolve(t, self.namespace) for t in self.topics}
        self._base_output = self.output
        self.run_index = 1
        self.writer = self._open_writer(self.output)
        self.output = os.fspath(self.writer.path)
        self.outputs = [self.output]
        try:
            self._setup()
        except BaseException:
            self.writer.abort()
            raise

    def _open_writer(self, path: str):
        try:
            writer = msg_tools.BagWriter(path, overwrite=self.overwrite,
                                         chunk_size=self.chunk_size,
                                         compression=self.compression)
        except msg_tools.BagError as exc:
            raise interface.NodeError(str(exc)) from None
        if self.namespace not in ("", "/"):
            writer.set_custom_data(NAMESPACE_KEY, self.namespace)
        return writer

    def _setup(self) -> None:
        from rosgraph_msgs.msg import Clock
        from std_msgs.msg import String

        self.status = Status(self)
        self.clock_ns = 0
        self.counts: dict[str, int] = {}
        self.dropped = 0
        self.exit_status = 0
        self._types: dict[str, str] = {}
        self._added: set[str] = set()
        self._subscribed: set[str] = set()
        self._dirty = False
        self._closed = False
        self._last_log = 0              # log time of the latest message written
        self.binding = RunBinding(self, self.status, follow=self.follow_runs)
        self._prov_cb = None
        self._unfollowed: set[str] = set()
        self.not_followed = 0           # frames of the simulator's next runs, not recorded
        self._conflicts_before: Counter[str] = Counter()   # conflicts before this bag
        self.done = False
        full_poses = _resolve(interface.POSES, self.namespace)[0]
        self._poses_topic = next((t for t, (f, _) in self._resolved.items() if f == full_poses),
                                 None)
        self._prov_topic = _resolve(interface.PROVENANCE, self.namespace)[0]
        self._clock_topic = _resolve(interface.CLOCK, self.namespace)[0]
        self._status_topic = _resolve(interface.STATUS, self.namespace)[0]
        self._poses_full = _resolve(interface.POSES, self.namespace)[0]
        self._simulator_topics = {self._prov_topic, self._clock_topic,
                                  self._poses_full}
        self.ack = FrameAck(self, self.ack_every) if self._poses_topic else None
        if not any(f == self._clock_topic for f, _ in self._resolved.values()):
            # the stamp of unstamped messages, not recorded
            self.create_subscription(Clock, interface.CLOCK, self._on_clock_only,
                                     self._qos("frames", 1), raw=True)
        if not any(f == _resolve(interface.STATUS, self.namespace)[0]
                   for f, _ in self._resolved.values()):
            self.create_subscription(String, interface.STATUS, self._on_status_only,
                                     self._qos("events"), raw=True)
        project = {_resolve(t, self.namespace)[0]: t for t in interface.PROJECT_TOPICS}
        for topic in self.topics:
            name = project.get(self._resolved[topic][0])   # (given relative or absolute)
            if name is not None:
                msgtype, kind = interface.PROJECT_TOPICS[name]
                depth = self.queue_depth if kind == "frames" else None
                self._subscribe(topic, msgtype, self._qos(kind, depth))
        if any(t not in self._subscribed for t in self.topics):
            self.steady_timer(0.5, self._discover)
            self._discover()
        if self.flush_period > 0:
            self.steady_timer(self.flush_period, self._flush)
        if self.ack is not None:
            self.steady_timer(0.05, self.ack.flush)
        self.status.event("recording", output=self.output, topics=self.topics,
                          compression=self.compression)

    # ------------------------------------------------------------------ subscriptions
    def _subscribe(self, topic: str, msgtype: str, qos) -> None:
        from rclpy.event_handler import SubscriptionEventCallbacks

        cls = interface.message_class(msgtype)
        full, stored = self._resolved[topic]
        definition = msg_tools.get_definition(msgtype)
        stamped = definition is not None and definition.text.startswith("std_msgs/Header header")
        mode = "clock" if full == self._clock_topic else ("header" if stamped else "latest")
        self._types[stored] = msgtype
        self.counts[stored] = 0
        events = None
        if full in self._simulator_topics:          # one writer: the simulator
            events = SubscriptionEventCallbacks(matched=partial(
                self.binding.matched, full, frames=full == self._poses_full,
                clock=full == self._clock_topic))
        self.create_subscription(cls, full, self._callback(stored, full, mode), qos, raw=True,
                                 event_callbacks=events)
        self._subscribed.add(topic)

    def _discover(self) -> None:
        """Subscribe to the configured non-project topics once they have publishers."""
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

        names = dict(self.get_topic_names_and_types())
        for topic in self.topics:
            full = self._resolved[topic][0]
            if topic in self._subscribed or full not in names:
                continue
            infos = self.get_publishers_info_by_topic(full)
            if not infos:
                continue
            msgtype = names[full][0]
            reliable = all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE
                           for i in infos)
            latched = all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
                          for i in infos)
            qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=interface.METRIC_DEPTH,
                             reliability=ReliabilityPolicy.RELIABLE if reliable
                             else ReliabilityPolicy.BEST_EFFORT,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL if latched
                             else DurabilityPolicy.VOLATILE)
            try:
                self._subscribe(topic, msgtype, qos)
            except interface.NodeError as exc:
                self.status.event("error", topic=topic, reason=str(exc))
                self._subscribed.add(topic)   # do not retry
            else:
                self.status.event("subscribed", topic=topic, type=msgtype)

    def _add_topic(self, stored: str, full: str) -> None:
        infos = self.get_publishers_info_by_topic(full)
        if infos:
            profiles = [offered_qos(i.qos_profile) for i in infos]
        else:   # the publisher is already gone: the project's own profile
            kind = interface.PROJECT_TOPICS.get(stored.lstrip("/"), ("", "metrics"))[1]
            latched = interface.QOS_KINDS[kind][1] == "transient_local"
            profiles = "transient_local" if latched else "reliable_volatile"
        self.writer.add_topic(stored, self._types[stored], profiles)
        self._added.add(stored)

    # ------------------------------------------------------------------ messages
    def _on_clock_only(self, data: bytes) -> None:
        try:
            self.clock_ns = msg_tools.decode_clock(data)
        except msg_tools.MsgError:
            pass

    def _on_status_only(self, data: bytes) -> None:
        try:
            self._learn_runs(parse_status(data))
        except ProtocolError:
            pass

    def _learn_runs(self, ev: dict) -> None:
        """The runs simulators announce (:meth:`RunBinding.on_status`); a provenance that waited
        for its announcement is recorded and used now."""
        pending = self.binding.on_status(ev)
        if pending is not None and self._prov_cb is not None:
            self._prov_cb(pending)

    def _provenance(self, data: bytes) -> bool:
        """Whether to record a provenance: that of the bound run (or, following runs, of its
        successor: the bag rolls over). Any other is a conflict or ignored."""
        try:
            prov = parse_provenance(data)
            rid = prov.get("run_id", "")
            decision = self.binding.provenance(rid, data)
        except ProtocolError as exc:
            self.status.event("ignored", topic=interface.PROVENANCE, reason=str(exc))
            return False
        except Foreign as exc:
            self.binding.conflict("provenance", str(exc), run_id_seen=str(rid)[:40])
            return False
        if decision == "pending":
            self.status.event("ignored", topic=interface.PROVENANCE, run_id_seen=rid,
                              reason="no simulator announced this run id on flock/status")
            return False
        if decision == "unfollowed":
            if rid not in self._unfollowed:
                self._unfollowed.add(rid)
                self.status.event("run_not_followed", run_id_seen=rid,
                                  reason="the simulator's next run; follow_runs is false")
            return False
        if decision == "next":
            self._roll_over(f"new run {rid}")
        elif decision == "same":
            return False            # (the run's own provenance again: in the bag already)
        p = prov["params"]
        try:
            self.binding.expect(p["n_particles"], p.get("frame_id", ""), prov["time_step_ns"],
                                p["record_every"], p.get("steps", 2**62))
        except msg_tools.MsgError as exc:
            self.status.event("ignored", topic=interface.PROVENANCE, reason=str(exc))
            return False
        self.status.run_id = rid
        if self.ack is not None:
            self.ack.run_id = rid
        self.writer.set_custom_data(PROVENANCE_KEY, msg_tools.decode_string(data))
        return True

    def _roll_over(self, reason: str) -> None:
        """Close this bag, open the next one (one run per bag)."""
        old = self.output
        self._close_writer()
        self.run_index += 1
        self.writer = self._open_writer(f"{self._base_output}_run{self.run_index}")
        self.output = os.fspath(self.writer.path)
        self.outputs.append(self.output)
        self._added = set()
        self.counts = {t: 0 for t in self.counts}
        self._last_log = 0
        self.clock_ns = 0          # the new run's clock starts at step 0
        self.status.event("bag_rolled", closed=old, output=self.output, reason=reason)

    def _callback(self, stored: str, full: str, mode: str):
        poses = full == _resolve(interface.POSES, self.namespace)[0]
        provenance = full == self._prov_topic
        status = full == self._status_topic
        clock = full == self._clock_topic
        binding = self.binding

        prof = self.prof

        def cb(data: bytes) -> None:
            if self._closed:
                return
            prof.start()
            try:
                if poses:
                    try:
                        stamp = binding.frame(data)
                    except NotFollowed:
                        self.not_followed += 1      # the simulator's next run: not recorded,
                        if self.ack is not None:     # but handled (flow control goes on)
                            self.ack.frame(self.clock_ns)
                        return
                    except Foreign as exc:
                        binding.conflict("frame", str(exc))
                        return      # not the run's: not recorded, not acknowledged
                    if binding.new_run:      # the successor run of the bound simulator
                        self._roll_over(f"frame stamp {stamp} ns of the next run "
                                        f"{binding.run_id}")
                elif mode == "header":
                    if len(data) >= 12 and data[1] == 1:
                        sec, nsec = _TIME.unpack_from(data, 4)
                        stamp = sec * 1_000_000_000 + nsec
                    else:   # malformed: recorded as received, at the latest clock
                        stamp = self.clock_ns
                elif clock:
                    stamp = msg_tools.decode_clock(data)
                    try:
                        binding.clock(stamp)
                    except NotFollowed:
                        return
                    except Foreign as exc:
                        binding.conflict("clock", str(exc))
                        return
                    self.clock_ns = stamp
                else:
                    stamp = self.clock_ns
                if provenance:
                    if not self._provenance(data):
                        return
                    stamp = self.clock_ns     # (a roll-over to a new run restarts the clock)
                elif status:
                    try:
                        ev = parse_status(data)
                    except ProtocolError:
                        ev = None
                    if ev is not None:
                        if ev["event"] == "bag_closed" and ev["node"] == self.get_name():
                            return      # (written into the bag it closed)
                        self._learn_runs(ev)
                if stored not in self._added:
                    self._add_topic(stored, full)
                stamp = max(stamp, self._last_log) if stamp >= 0 else stamp
                prof.mark("identity_stamp" if poses or clock else "other_topics")
                self.writer.write(stored, stamp, data)
                prof.mark("bag_write" if poses else "bag_write_other_topics")
                self._last_log = stamp
            except msg_tools.MsgError as exc:
                self._drop(stored, exc)
                return
            except msg_tools.BagError as exc:
                if self.writer.failed:
                    self._failed(exc)
                else:
                    self._drop(stored, exc)
                return
            except interface.NodeError as exc:      # the next bag of a roll-over cannot be created
                self._failed(exc)
                return
            self.counts[stored] += 1
            self._dirty = True
            if poses and self.ack is not None:
                self.ack.frame(stamp)
                prof.mark("acks")
                prof.frame()
        if provenance:
            self._prov_cb = cb
        return cb

    def _drop(self, topic: str, exc: Exception) -> None:
        self.dropped += 1
        self.status.event("dropped", topic=topic, reason=str(exc), total=self.dropped)

    def _failed(self, exc: Exception) -> None:
        """A write error: keep what was flushed readable, report, exit 1."""
        if self._closed:
            return
        self._closed = True
        counts = self.writer.close_incomplete() if self.writer.failed else {}
        self.exit_status = 1
        self.status.event("recording_failed", output=self.output, reason=str(exc),
                          readable_messages=sum(counts.values()))
        request_exit(self, "recording_failed")

    def _flush(self) -> None:
        if self._dirty and not self._closed:
            try:
                self.writer.flush()
            except msg_tools.BagError as exc:
                self._failed(exc)
                return
            self._dirty = False

    # ------------------------------------------------------------------ end
    def shutdown(self, executor) -> None:
        """Drain what is queued (until nothing arrives for 0.3 s, at most 5 s), then close."""
        t_end = time.monotonic() + 5.0
        quiet_since = time.monotonic()
        last = sum(self.counts.values())
        while time.monotonic() < t_end and time.monotonic() - quiet_since < 0.3:
            executor.spin_once(timeout_sec=0.05)
            total = sum(self.counts.values())
            if total != last:
                last = total
                quiet_since = time.monotonic()
        if self.ack is not None:
            self.ack.flush()
        self.close()

    def _close_writer(self) -> None:
        counts = {t: n for t, n in self.counts.items() if n}
        body = self.status.event("bag_closed", output=self.output, messages=counts,
                                 dropped=self.dropped, not_followed=self.not_followed,
                                 warnings=self.status.warnings(),
                                 conflicts=dict(sorted((self.binding.conflicts
                                                        - self._conflicts_before).items())))
        self._conflicts_before = Counter(self.binding.conflicts)    # (the next bag's start)
        stored = _resolve(interface.STATUS, self.namespace)[1]
        try:
            if stored in self._types and not self.writer.failed:
                # (written here: the bag is closed before the event could come back)
                if stored not in self._added:
                    self._add_topic(stored, self._status_topic)
                self.writer.write(stored, self._last_log, msg_tools.encode_string(
                    json.dumps(body, sort_keys=True)))
                self.counts[stored] += 1
            self.writer.close()
        except msg_tools.BagError as exc:
            self._failed(exc)
            return
        counts = {t: n for t, n in self.counts.items() if n}
        self.get_logger().info(f"closed bag {self.output}: {sum(counts.values())} messages "
                               f"{counts}, dropped {self.dropped}")

    def close(self) -> None:
        if self._closed:
            return
        self._close_writer()
        self._closed = True
        line = self.binding.summary()
        if line is not None:
            if self.exit_status == 0:
                self.exit_status = CONFLICT_STATUS
            print(line, file=sys.stderr, flush=True)

    def destroy_node(self):
        self.close()
        return super().destroy_node()


def main(args: list[str] | None = None) -> int:
    return run_node(RecorderNode, sys.argv if args is None else args)


if __name__ == "__main__":
    sys.exit(main())
