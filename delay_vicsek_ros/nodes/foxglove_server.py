"""foxglove_server: the running flock live in the Foxglove app, without foxglove_bridge.

The Foxglove SDK for Python (PyPI ``foxglove-sdk``) runs the Foxglove WebSocket server inside
this node (``host``:``port``, loopback by default; subprotocol ``foxglove.sdk.v1``). Open
``https://app.foxglove.dev/?ds=foxglove-websocket&ds.url=ws://127.0.0.1:8765`` (or the desktop
app: *Open connection* -> *Foxglove WebSocket*) and the layout ``config/foxglove/flock_live.json``
(docs/watching.md). Channels (names resolved in the node's namespace, like its ROS topics):

* ``flock/scene`` (``foxglove.SceneUpdate``, protobuf): the latest frame, at most
  ``scene_rate_hz`` times per second: arrows coloured by heading, leaders marked, the periodic
  box (:mod:`..viz.foxglove_scene`); ``flock/scene_tf`` (``foxglove.FrameTransforms``): the frame
  ``flock_centre`` at the flock's centre, for a 3D panel that follows it.
* the ROS topics of :data:`FORWARDED`, their CDR bytes as received (schema: the ``ros2msg``
  definition, so the app decodes them as it decodes a bag): ``flock/poses`` (at the scene's rate),
  ``flock/status`` and the analyzer's ``analysis/stamped/*`` (Φ, κ, ⟨κ⟩, Var κ, ⟨κ⟩/σ, σ, ...:
  the plots of the layout, by header stamp).

Every message is logged with its sim time as log time, and the server broadcasts the sim time of
the latest frame (capability ``time``).

**It never slows the simulator.** It is not a flow-controlled consumer (no acks; the simulator
does not wait for it) and subscribes *best effort*, keep last 1 to flock/poses and keep last 50
to the metrics (a best-effort reader never makes the reliable writer wait or resend), raw bytes,
and only while a client is subscribed to a channel that needs the topic: with no client watching
it costs the graph nothing. A frame is decoded (``msg_tools.decode_pose_array``) only when the
scene is due; the ones in between are dropped (receiving them is what a subscription to
flock/poses costs: about 0.5 ms a frame at N = 1000). A slow client loses the oldest data messages
(the SDK's per-client backlog, ``client_backlog``), never the graph's.

**Client publish.** A client (Foxglove's Publish or Teleop panel) may advertise a channel on a
leader input — ``leader/<rule topic>`` (std_msgs/Float64 ``{"data": φ}`` or std_msgs/Empty
``{}``), ``leader/command`` (std_msgs/String ``{"data": "<command JSON>"}``), ``leader/cmd_vel``
(geometry_msgs/Twist) — with encoding ``json``. Each message is read through
``protocol.load_json`` (size, depth, finite numbers), its fields checked against the message type,
and published on that ROS topic, where the leader_controller validates it like every input
(``LeaderCommand.validate``) and turns it into a command; a bad one comes back as
``command_rejected`` on flock/status. A message for an input nobody subscribes to (no
leader_controller) is not sent. A channel on any other topic or encoding, a message larger
than ``max_input_bytes`` or one that is not the type's JSON is refused: ``message_rejected`` on
flock/status (at most ``REJECT_EVENTS_PER_S`` a second; the rest are counted) and a warning to
the clients. Client messages wait in a bounded inbox (:data:`INBOX`); a flood beyond it is dropped
and counted (``dropped``, at most once a second). The SDK itself answers protocol errors
(invalid JSON, unknown opcodes or channels) with a status to the client, and disconnects a
client whose control queue (``client_backlog``) overflows.
"""
from __future__ import annotations

import collections
import sys
import threading
import time

import msg_tools

from . import interface
from .base import FlockNode
from .events import Status
from .parameters import declare_node_param
from .protocol import ProtocolError, load_json, parse_provenance, parse_status
from .runtime import run_node
from ..viz.foxglove_scene import SCENE, SCENE_TF

__all__ = ["FoxgloveServerNode", "FORWARDED", "INPUTS", "SCENE", "SCENE_TF", "INBOX",
           "input_fields", "SUBPROTOCOL"]

#: the WebSocket subprotocol the pinned SDK speaks
SUBPROTOCOL = "foxglove.sdk.v1"
#: ROS topics forwarded as they are: topic -> QoS of the subscription ("frames": best effort,
#: keep last 1; "metrics": best effort, keep last 50; "events": reliable, transient local)
FORWARDED: dict[str, str] = {interface.POSES: "frames", interface.STATUS: "events",
                             interface.ORDER: "metrics", interface.CURVATURE: "metrics",
                             interface.RESPONSE_STAMPED: "metrics",
                             interface.RELAXATION: "metrics"}
#: the leader inputs a client may publish on: topic -> message type
INPUTS: dict[str, str] = {t.name: t.type for t in interface.INTERFACE
                          if t.name.startswith("leader/")}
#: client messages waiting for the node's thread, at most
INBOX = 256
REJECT_EVENTS_PER_S = 10


def _number(obj, key: str, where: str) -> float:
    value = obj.get(key, 0.0)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ProtocolError(f"{where}: '{key}' must be a number, got {value!r:.40}")
    return float(value)


def _keys(obj, allowed: set[str], where: str) -> None:
    if not isinstance(obj, dict):
        raise ProtocolError(f"{where}: a JSON object is required, got {obj!r:.40}")
    unknown = sorted(set(obj) - allowed)
    if unknown:
        raise ProtocolError(f"{where}: unknown fields {unknown}; valid: "
                            f"{', '.join(sorted(allowed)) or 'none'}")


def input_fields(msgtype: str, data: bytes, where: str) -> dict:
    """The fields of one client message (JSON bytes) for ``msgtype``, checked: ``{"data": x}``
    (Float64: a number; String: a string), ``{}`` (Empty), ``{"linear": {"x", "y", "z"},
    "angular": {...}}`` (Twist: numbers, each optional). ProtocolError naming what is wrong."""
    try:
        text = bytes(data).decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ProtocolError(f"{where}: not UTF-8 JSON ({exc})") from None
    obj = load_json(text, where)
    if msgtype == "std_msgs/msg/Float64":
        _keys(obj, {"data"}, where)
        if "data" not in obj:
            raise ProtocolError(f"{where}: 'data' (rad) is required")
        return {"data": _number(obj, "data", where)}
    if msgtype == "std_msgs/msg/Empty":
        _keys(obj, set(), where)
        return {}
    if msgtype == "std_msgs/msg/String":
        _keys(obj, {"data"}, where)
        if not isinstance(obj.get("data"), str):
            raise ProtocolError(f"{where}: 'data' must be a string (the command JSON)")
        return {"data": obj["data"]}
    if msgtype == "geometry_msgs/msg/Twist":
        _keys(obj, {"linear", "angular"}, where)
        out = {}
        for part in ("linear", "angular"):
            vec = obj.get(part, {})
            _keys(vec, {"x", "y", "z"}, f"{where} {part}")
            out[part] = {k: _number(vec, k, f"{where} {part}") for k in "xyz"}
        return out
    raise ProtocolError(f"{where}: message type {msgtype} is not a leader input")


def _best_effort(depth: int):
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.VOLATILE)


def _listener(node: "FoxgloveServerNode"):
    """The SDK's server listener (a ``foxglove.websocket.ServerListener``, whose other callbacks
    do nothing). Its callbacks run on the SDK's threads: they only record what happened (no
    rclpy); the node's timers act on it."""
    from foxglove.websocket import ServerListener

    class Listener(_ListenerMethods, ServerListener):
        pass

    listener = Listener()
    listener.node = node
    return listener


class _ListenerMethods:
    node: "FoxgloveServerNode"

    def on_client_advertise(self, client, channel) -> None:
        self.node._client_advertised(client.id, channel.id, channel.topic, channel.encoding,
                                     channel.schema_name)

    def on_client_unadvertise(self, client, client_channel_id: int) -> None:
        self.node._client_channels.pop((client.id, client_channel_id), None)

    def on_message_data(self, client, client_channel_id: int, data: bytes) -> None:
        self.node._client_message(client.id, client_channel_id, data)


class FoxgloveServerNode(FlockNode):
    def __init__(self, *, node_name: str = "foxglove_server", qos_profiles=None, **kwargs):
        """``qos_profiles``: optional {kind: QoSProfile} replacing interface.qos(kind)."""
        super().__init__(node_name, qos_profiles=qos_profiles, **kwargs)
        import foxglove
        from foxglove.channels import FrameTransformsChannel
        from foxglove.messages import SceneUpdate
        from foxglove.websocket import Capability
        from geometry_msgs.msg import Twist
        from std_msgs.msg import Empty, Float64, String

        param = declare_node_param
        self.host = param(self, "host", "127.0.0.1", "address the WebSocket server listens on "
                          "(0.0.0.0: every interface)")
        self.port = param(self, "port", 8765, "TCP port of the WebSocket server; 0 = any free port "
                          "(the one taken is in the 'ready' event and the log)", low=0, high=65535)
        self.scene_rate_hz = param(self, "scene_rate_hz", 20.0, "scene (and flock/poses) updates "
                                   "per second of wall time, at most", low=0.1, high=120.0)
        self.max_arrows = param(self, "max_arrows", 2000, "particles drawn as arrows, at most "
                                "(beyond: every k-th, leaders always)", low=1, high=10**6)
        self.arrow_length = param(self, "arrow_length", 0.6, "arrow length in R (the interaction "
                                  "radius)", low=1e-3, high=1e3)
        self.max_input_bytes = param(self, "max_input_bytes", 65536, "largest client message "
                                     "accepted on a leader input (bytes)", low=16, high=1 << 20)
        self.client_backlog = param(self, "client_backlog", 256, "messages buffered per client; a "
                                    "slow client loses the oldest", low=16, high=100000)
        if not self.host.strip():
            raise interface.NodeError("parameter 'host' must be an address (e.g. 127.0.0.1)")
        self.status = Status(self)
        self._types = {"std_msgs/msg/Float64": Float64, "std_msgs/msg/Empty": Empty,
                       "std_msgs/msg/String": String, "geometry_msgs/msg/Twist": Twist}
        self._pubs = {t: self.create_publisher(self._types[m], t, self._qos("input"))
                      for t, m in INPUTS.items()}
        self._names = {self.resolve_topic_name(t): t for t in INPUTS}   # absolute -> relative

        self.ctx = foxglove.Context()
        # (the scene is encoded by viz.foxglove_scene: a plain channel with the schema of a
        # SceneUpdateChannel)
        self._scene = foxglove.Channel(self.resolve_topic_name(SCENE), context=self.ctx,
                                       message_encoding="protobuf",
                                       schema=SceneUpdate.get_schema())
        self._scene_tf = FrameTransformsChannel(self.resolve_topic_name(SCENE_TF),
                                                context=self.ctx)
        self._forward = {t: foxglove.Channel(
            self.resolve_topic_name(t), message_encoding="cdr", context=self.ctx,
            schema=foxglove.Schema(name=interface.TOPICS[t].type, encoding="ros2msg",
                                   data=msg_tools.get_definition(interface.TOPICS[t].type)
                                   .text.encode())) for t in FORWARDED}
        self._subs: dict[str, object] = {}
        self._msg_class = {t: interface.message_class(interface.TOPICS[t].type) for t in FORWARDED}

        # what the listener threads record (dict and deque operations are atomic in CPython)
        self._client_channels: dict[tuple[int, int], tuple[str | None, str]] = {}
        self._inbox: collections.deque = collections.deque()
        self._lock = threading.Lock()
        self._notices: collections.deque = collections.deque(maxlen=INBOX)
        self.dropped = 0              # client messages beyond the inbox (listener side)
        self._dropped = 0             # ... not yet reported
        self._last_drop_report = 0.0
        self.forwarded: collections.Counter[str] = collections.Counter()
        self.rejected = 0
        self._reject_budget = float(REJECT_EVENTS_PER_S)
        self._suppressed = 0
        self._last_refill = time.monotonic()

        # the flock, from flock/provenance and flock/status
        self.run_id = ""
        self.box_length: float | None = None
        self.leaders: set[int] = set()
        self._frame: bytes | None = None
        self._frame_new = False
        self.stamp_ns = 0
        self.scenes = 0
        self.create_subscription(String, interface.PROVENANCE, self._on_provenance,
                                 self._qos("latched"), raw=True)
        self.create_subscription(String, interface.STATUS, self._on_status, self._qos("events"),
                                 raw=True)
        try:
            self.server = foxglove.start_server(
                name=f"delay_vicsek_ros {self.get_fully_qualified_name()}", host=self.host,
                port=self.port, capabilities=[Capability.ClientPublish, Capability.Time],
                server_listener=_listener(self), supported_encodings=["json"],
                context=self.ctx, message_backlog_size=self.client_backlog)
        except Exception as exc:   # noqa: BLE001 - the SDK's FoxgloveError (bind, TLS ...)
            raise interface.NodeError(
                f"parameter 'port' = {self.port} (host {self.host!r}): cannot "
                f"listen: {str(exc).strip().splitlines()[0]}") from None
        self.url = f"ws://{self.host}:{self.server.port}"
        self.steady_timer(1.0 / self.scene_rate_hz, self._draw)
        self.steady_timer(0.05, self._housekeeping)
        self.get_logger().info(f"listening on {self.url} (subprotocol {SUBPROTOCOL}); open "
                               f"{self.server.app_url()}")
        self.status.event("ready", url=self.url, port=self.server.port,
                          subprotocol=SUBPROTOCOL, app_url=self.server.app_url())

    # ------------------------------------------------------------------ listener side
    def _client_advertised(self, client: int, channel: int, topic: str, encoding: str,
                           schema_name: str) -> None:
        rel = self._names.get(topic) or (topic if topic in INPUTS else None)
        reason = ""
        if rel is None:
            reason = (f"client channel on {topic!r:.80}: not a leader input; valid: "
                      f"{', '.join(sorted(self._names))}")
        elif encoding != "json":
            reason = f"client channel on {topic}: encoding {encoding!r:.40} (valid: json)"
        elif schema_name and schema_name.replace("/msg/", "/") != \
                INPUTS[rel].replace("/msg/", "/"):
            reason = (f"client channel on {topic}: schema {schema_name!r:.80}, but the topic "
                      f"takes {INPUTS[rel]}")
        self._client_channels[(client, channel)] = (None if reason else rel, reason)
        if reason:
            self._notices.append((client, reason))

    def _client_message(self, client: int, channel: int, data: bytes) -> None:
        if len(data) > self.max_input_bytes:
            self._notices.append((client, f"client message of {len(data)} bytes exceeds "
                                          f"max_input_bytes = {self.max_input_bytes}"))
            return
        with self._lock:
            if len(self._inbox) >= INBOX:
                self.dropped += 1
                return
            self._inbox.append((client, channel, data))

    # ------------------------------------------------------------------ node side
    def _housekeeping(self) -> None:
        now = time.monotonic()
        self._reject_budget = min(float(REJECT_EVENTS_PER_S), self._reject_budget +
                                  (now - self._last_refill) * REJECT_EVENTS_PER_S)
        self._last_refill = now
        while self._notices:
            self._reject(*self._notices.popleft())
        with self._lock:
            inbox, self._inbox = self._inbox, collections.deque()
            self._dropped += self.dropped
            self.dropped = 0
        for client, channel, data in inbox:
            self._input(client, channel, data)
        if (self._dropped or self._suppressed) and now - self._last_drop_report >= 1.0:
            self._last_drop_report = now          # (one summary a second at most)
            self.status.event("dropped", client_messages=self._dropped,
                              rejections_not_reported=self._suppressed,
                              reason=f"more than {INBOX} client messages waiting, or more "
                                     f"than {REJECT_EVENTS_PER_S} rejections a second")
            self._suppressed = self._dropped = 0
        self._subscribe_watched()

    def _reject(self, client: int | None, reason: str) -> None:
        """Report a refused client message (``client``) or frame (None), rate-limited."""
        from foxglove import StatusLevel

        self.rejected += 1
        if self._reject_budget < 1:
            self._suppressed += 1
            return
        self._reject_budget -= 1
        if client is None:
            self.status.event("frame_rejected", topic=interface.POSES, reason=reason)
            return
        self.status.event("message_rejected", topic="client publish", client=client,
                          reason=reason)
        self.server.publish_status(reason, StatusLevel.Warning)

    def _input(self, client: int, channel: int, data: bytes) -> None:
        rel, reason = self._client_channels.get((client, channel), (None, ""))
        if rel is None:
            # (the advertisement's refusal was reported once; a channel never advertised: here)
            if not reason:
                self._reject(client, f"client message on channel {channel}, which the client "
                                     "did not advertise")
            return
        try:
            fields = input_fields(INPUTS[rel], data, rel)
        except ProtocolError as exc:
            self._reject(client, str(exc))
            return
        if self._pubs[rel].get_subscription_count() == 0:
            self._reject(client, f"{rel}: nobody subscribes to it here (is a leader_controller "
                                 f"running in namespace {self.get_namespace()}?); not sent")
            return
        msg = self._types[INPUTS[rel]]()
        for key, value in fields.items():
            if isinstance(value, dict):
                for k, v in value.items():
                    setattr(getattr(msg, key), k, v)
            else:
                setattr(msg, key, value)
        self._pubs[rel].publish(msg)
        self.forwarded[rel] += 1

    def _subscribe_watched(self) -> None:
        """A ROS subscription for each forwarded topic while a client watches it (flock/poses:
        also while the scene or its frame is watched); flock/status always (the leaders)."""
        scene = self._scene.has_sinks() or self._scene_tf.has_sinks()
        for topic, kind in FORWARDED.items():
            if topic == interface.STATUS:
                continue
            want = self._forward[topic].has_sinks() or (topic == interface.POSES and scene)
            sub = self._subs.get(topic)
            if want and sub is None:
                qos = _best_effort(1 if kind == "frames" else 50)
                cb = self._on_frame if topic == interface.POSES else self._forwarder(topic)
                self._subs[topic] = self.create_subscription(self._msg_class[topic], topic, cb,
                                                             qos, raw=True)
            elif not want and sub is not None:
                self.destroy_subscription(self._subs.pop(topic))

    def _forwarder(self, topic: str):
        channel = self._forward[topic]

        def cb(data: bytes) -> None:
            try:
                stamp = msg_tools.decode_vector3_stamped(data).stamp_ns
            except msg_tools.MsgError:
                stamp = self.stamp_ns
            channel.log(data, log_time=max(int(stamp), 0))
        return cb

    def _on_provenance(self, data: bytes) -> None:
        try:
            prov = parse_provenance(data)
            p = prov["params"]
            leaders = prov.get("leaders", [])
            if not isinstance(leaders, list) or not all(
                    isinstance(i, int) and not isinstance(i, bool) for i in leaders):
                raise ProtocolError("flock/provenance: 'leaders' must be a list of indices")
            box = p.get("box_length") if p.get("periodic") is True else None
            if box is not None and (isinstance(box, bool) or not isinstance(box, (int, float))
                                    or not box > 0):
                raise ProtocolError(f"flock/provenance: 'box_length' {box!r:.40} must be > 0")
        except ProtocolError as exc:
            self.status.event("message_rejected", topic=interface.PROVENANCE, reason=str(exc))
            return
        self.run_id = prov.get("run_id", "")
        self.status.run_id = self.run_id
        self.box_length = None if box is None else float(box)
        self.leaders = set(leaders)

    def _on_status(self, data: bytes) -> None:
        channel = self._forward[interface.STATUS]
        if channel.has_sinks():
            channel.log(data, log_time=self.stamp_ns)
        try:
            ev = parse_status(data)
        except ProtocolError:
            return        # (not ours to report: the analyzer and the recorder do)
        if ev["event"] != "command_applied" or (self.run_id and ev.get("run_id") != self.run_id):
            return
        cmd = ev.get("command")
        leaders = cmd.get("leaders") if isinstance(cmd, dict) else None
        if not isinstance(leaders, list) or not all(isinstance(i, int) for i in leaders):
            return
        if cmd.get("rule") == "release":
            self.leaders -= set(leaders)
        else:
            self.leaders |= set(leaders)

    def _on_frame(self, data: bytes) -> None:
        self._frame = data          # decoded when the scene is due (_draw)
        self._frame_new = True

    def _draw(self) -> None:
        if not self._frame_new:
            return
        self._frame_new = False
        data = self._frame
        try:
            frame = msg_tools.decode_pose_array(data)
        except msg_tools.MsgError as exc:
            self._reject(None, str(exc))
            return
        from ..viz import foxglove_scene

        self.stamp_ns = stamp = frame.stamp_ns
        if self._scene.has_sinks():
            self._scene.log(foxglove_scene.scene_update(
                frame.positions, frame.yaw, stamp, frame.frame_id, leaders=self.leaders,
                max_arrows=self.max_arrows, arrow_length=self.arrow_length,
                box_length=self.box_length), log_time=stamp)
            self.scenes += 1
        if self._scene_tf.has_sinks():
            self._scene_tf.log(foxglove_scene.centre_transform(
                frame.positions, stamp, frame.frame_id, self.box_length), log_time=stamp)
        if self._forward[interface.POSES].has_sinks():
            self._forward[interface.POSES].log(data, log_time=stamp)
        self.server.broadcast_time(stamp)

    # ------------------------------------------------------------------ end
    def shutdown(self, executor) -> None:
        self.status.event("summary", scenes=self.scenes, forwarded=dict(self.forwarded),
                          rejected=self.rejected, warnings=self.status.warnings())
        self.stop_server()

    def stop_server(self) -> None:
        server = getattr(self, "server", None)
        if server is not None:
            server.stop()
            self.server = None

    def destroy_node(self):
        self.stop_server()
        return super().destroy_node()


def main(args: list[str] | None = None) -> int:
    return run_node(FoxgloveServerNode, sys.argv if args is None else args)


if __name__ == "__main__":
    sys.exit(main())
