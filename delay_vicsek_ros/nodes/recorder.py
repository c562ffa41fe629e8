"""recorder: records topics raw into a rosbag2 MCAP bag (msg_tools.BagWriter), sim-time stamped.

* Subscribes raw (CDR bytes are written as received) to ``topics`` (default: every topic of the
  project but the flow-control acks), each with a QoS matched to it: the project's own profile
  for project topics (transient local for the latched ones), for any other topic the offered
  QoS of its publishers (reliable / transient local only if every publisher offers it), as
  ``ros2 bag record`` does. Other topics are found by polling the graph.
* Stamps are sim time, never wall time: the header stamp for messages with a std_msgs/Header
  first (PoseArray, Vector3Stamped, ...), the clock value for /clock, and the latest /clock for
  the rest (0 before the first /clock) and for a message too short to hold a header (recorded
  as received). log_time = publish_time = that stamp; a message whose stamp is negative cannot
  be stored in MCAP and is dropped (status "dropped").
* metadata.yaml version 9 with the publishers' offered QoS and RIHS01 type hashes (msg_tools);
  the latest /flock/provenance is also stored in custom_data (as the batch bags have it).
* Crash safety: a chunk is written and flushed to the OS whenever ``chunk_size`` bytes are
  buffered and every ``flush_period`` wall seconds, so a killed recorder leaves a bag that
  ``msg_tools.BagReader(path, recover=True)`` reads up to its last chunk. SIGINT/SIGTERM: the
  queued messages are drained, then the bag is closed with correct message counts.
* As a flow-control consumer (simulator ``consumers``) it acks each /flock/poses frame after
  writing it.
"""
from __future__ import annotations

import os
import struct
import sys
import time

from rclpy.node import Node

import msg_tools

from ..batch import PROVENANCE_KEY
from . import common as C

_TIME = struct.Struct("<iI")
_INFINITE = {"sec": 9223372036, "nsec": 854775807}


def offered_qos(profile) -> dict:
    """A publisher's offered QoS (rclpy QoSProfile from the graph) in rosbag2's metadata form."""
    def dur(d) -> dict:
        ns = int(getattr(d, "nanoseconds", 0))
        if ns <= 0 or ns >= 2**63 - 1:
            return dict(_INFINITE)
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


class RecorderNode(C.QosMixin, Node):
    def __init__(self, *, node_name: str = "recorder", qos_profiles=None, **kwargs):
        """``qos_profiles``: optional {kind: QoSProfile} replacing common.qos(kind)."""
        super().__init__(node_name, **kwargs)
        self._qos_profiles = dict(qos_profiles or {})
        from rosgraph_msgs.msg import Clock

        P = C.declare_node_param
        self.output = P(self, "output", "bags/live", "bag directory to write (rosbag2 layout)")
        self.overwrite = P(self, "overwrite", False, "replace an existing bag directory")
        topics = P(self, "topics", ",".join(C.RECORDED_BY_DEFAULT),
                   "comma-separated topics to record (default: every project topic but "
                   f"{C.ACK})")
        self.chunk_size = P(self, "chunk_size", 1 << 20, "bytes of messages per MCAP chunk",
                            low=1, high=1 << 40)
        self.flush_period = P(self, "flush_period", 1.0, "also end a chunk every so many wall "
                              "seconds (crash safety); 0 = by size only", low=0.0, high=1e6)
        self.ack_every = P(self, "ack_every", 1, "flow-control ack every so many frames",
                           low=1, high=100000)
        self.queue_depth = P(self, "queue_depth", C.FRAME_DEPTH, "KEEP_LAST depth of the "
                             "/flock/poses and /clock subscriptions", low=1, high=100000)
        self.topics = C.split_names(topics)
        if not self.topics:
            raise C.NodeError("parameter 'topics' is empty: name at least one topic")
        bad = [t for t in self.topics if not t.startswith("/")]
        if bad:
            raise C.NodeError(f"parameter 'topics': {bad} must be absolute topic names like "
                              f"'{C.POSES}'")
        try:
            self.writer = msg_tools.BagWriter(self.output, overwrite=self.overwrite,
                                              chunk_size=self.chunk_size)
        except msg_tools.BagError as exc:
            raise C.NodeError(str(exc)) from None
        self.output = os.fspath(self.writer.path)
        try:
            self._setup()
        except BaseException:
            self.writer.abort()
            raise

    def _setup(self) -> None:
        from rosgraph_msgs.msg import Clock

        self.status = C.Status(self)
        self.clock_ns = 0
        self.counts: dict[str, int] = {}
        self.dropped = 0
        self._types: dict[str, str] = {}
        self._added: set[str] = set()
        self._subscribed: set[str] = set()
        self._dirty = False
        self._closed = False
        self.done = False
        self.ack = C.FrameAck(self, self.ack_every) if C.POSES in self.topics else None
        if C.CLOCK not in self.topics:   # the stamp of unstamped messages, not recorded
            self.create_subscription(Clock, C.CLOCK, self._on_clock_only,
                                     self._qos("frames", 1), raw=True)
        for topic in self.topics:
            if topic in C.PROJECT_TOPICS:
                msgtype, kind = C.PROJECT_TOPICS[topic]
                depth = self.queue_depth if kind == "frames" else None
                self._subscribe(topic, msgtype, self._qos(kind, depth))
        if any(t not in self._subscribed for t in self.topics):
            self.create_timer(0.5, self._discover)
            self._discover()
        if self.flush_period > 0:
            self.create_timer(self.flush_period, self._flush)
        if self.ack is not None:
            self.create_timer(0.05, self.ack.flush)
        self.status.event("recording", output=self.output, topics=self.topics)

    # ------------------------------------------------------------------ subscriptions
    def _subscribe(self, topic: str, msgtype: str, qos) -> None:
        cls = C.message_class(msgtype)
        definition = msg_tools.get_definition(msgtype)
        stamped = definition is not None and definition.text.startswith("std_msgs/Header header")
        mode = "clock" if topic == C.CLOCK else ("header" if stamped else "latest")
        self._types[topic] = msgtype
        self.counts[topic] = 0
        self.create_subscription(cls, topic, self._callback(topic, mode), qos, raw=True)
        self._subscribed.add(topic)

    def _discover(self) -> None:
        """Subscribe to the configured non-project topics once they have publishers."""
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

        names = dict(self.get_topic_names_and_types())
        for topic in self.topics:
            if topic in self._subscribed or topic not in names:
                continue
            infos = self.get_publishers_info_by_topic(topic)
            if not infos:
                continue
            msgtype = names[topic][0]
            reliable = all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE
                           for i in infos)
            latched = all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
                          for i in infos)
            qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=C.METRIC_DEPTH,
                             reliability=ReliabilityPolicy.RELIABLE if reliable
                             else ReliabilityPolicy.BEST_EFFORT,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL if latched
                             else DurabilityPolicy.VOLATILE)
            try:
                self._subscribe(topic, msgtype, qos)
            except C.NodeError as exc:
                self.status.event("error", topic=topic, reason=str(exc))
                self._subscribed.add(topic)   # do not retry
            else:
                self.status.event("subscribed", topic=topic, type=msgtype)

    def _add_topic(self, topic: str) -> None:
        infos = self.get_publishers_info_by_topic(topic)
        if infos:
            profiles = [offered_qos(i.qos_profile) for i in infos]
        else:   # the publisher is already gone: the project's own profile
            kind = C.PROJECT_TOPICS.get(topic, ("", "metrics"))[1]
            latched = kind in ("latched", "events", "ack")
            profiles = "transient_local" if latched else "reliable_volatile"
        self.writer.add_topic(topic, self._types[topic], profiles)
        self._added.add(topic)

    # ------------------------------------------------------------------ messages
    def _on_clock_only(self, data: bytes) -> None:
        try:
            self.clock_ns = msg_tools.decode_clock(data)
        except msg_tools.MsgError:
            pass

    def _callback(self, topic: str, mode: str):
        writer = self.writer
        poses = topic == C.POSES
        provenance = topic == C.PROVENANCE

        def cb(data: bytes) -> None:
            if self._closed:
                return
            try:
                if mode == "header":
                    if len(data) >= 12 and data[1] == 1:
                        sec, nsec = _TIME.unpack_from(data, 4)
                        stamp = sec * 1_000_000_000 + nsec
                    else:   # malformed: recorded as received, at the latest /clock
                        stamp = self.clock_ns
                elif mode == "clock":
                    stamp = self.clock_ns = msg_tools.decode_clock(data)
                else:
                    stamp = self.clock_ns
                if topic not in self._added:
                    self._add_topic(topic)
                writer.write(topic, stamp, data)
            except (msg_tools.MsgError, msg_tools.BagError) as exc:
                self.dropped += 1
                self.status.event("dropped", topic=topic, reason=str(exc), total=self.dropped)
                return
            self.counts[topic] += 1
            self._dirty = True
            if poses and self.ack is not None:
                self.ack.frame(stamp)
            elif provenance:
                try:
                    writer.set_custom_data(PROVENANCE_KEY, msg_tools.decode_string(data))
                except (msg_tools.MsgError, msg_tools.BagError):
                    pass
        return cb

    def _flush(self) -> None:
        if self._dirty and not self._closed:
            self.writer.flush()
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

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self.writer.close()
        counts = {t: n for t, n in self.counts.items() if n}
        self.get_logger().info(f"closed bag {self.output}: {sum(counts.values())} messages "
                               f"{counts}, dropped {self.dropped}")

    def destroy_node(self):
        self.close()
        return super().destroy_node()


def main(args: list[str] | None = None) -> int:
    return C.run_node(RecorderNode, sys.argv if args is None else args)


if __name__ == "__main__":
    sys.exit(main())
