"""What the four nodes share: topic names, QoS profiles, parameters from the one schema, the JSON
formats of leader commands, status events and flow-control acks, environment helpers and the
spin loop. One place for each, so the nodes stay thin.

rclpy is imported here (this module is only for the nodes); the pure helpers (command JSON,
``ros_env``, ``scenario_leaders``) need no running ROS graph.

Topics (see the README, section "ROS 2 nodes", for the full table):

* ``/flock/poses``       geometry_msgs/PoseArray — one message per published frame (CDR from
  ``msg_tools.encode_pose_array``; header.stamp = step * time_step, sim time).
* ``/clock``             rosgraph_msgs/Clock — sim time of the latest published frame.
* ``/flock/provenance``  std_msgs/String, latched — JSON of ``batch.provenance(..., "live")``.
* ``/flock/status``      std_msgs/String, latched depth 100 — JSON events of every node.
* ``/flock/commands``    std_msgs/String, latched depth 100 — leader commands to the simulator.
* ``/flock/ack``         std_msgs/String, latched depth 1 per writer — flow-control acks.
* ``/analysis/*``        geometry_msgs/Vector3Stamped — analyzer outputs (stamp = frame's time).
* ``/leader/*``          live inputs of the leader controller (std_msgs Float64/Empty/String).
"""
from __future__ import annotations

import json
import math
import os
import signal
from typing import Any, Iterable, Mapping

from ..engine import CommandError, LeaderCommand, leader_indices
from ..params import DEFAULTS, SCHEMA, ParameterError, SimParams, make_params

__all__ = [
    "POSES", "CLOCK", "PROVENANCE", "STATUS", "COMMANDS", "ACK", "ORDER", "CURVATURE",
    "RESPONSE", "RELAXATION", "LEADER_TURN_RATE", "LEADER_KICK", "LEADER_HOLD", "LEADER_BIAS",
    "LEADER_RELEASE", "LEADER_COMMAND", "PROJECT_TOPICS", "RECORDED_BY_DEFAULT",
    "ros_env", "ensure_localhost_default", "scenario_leaders", "encode_commands",
    "parse_commands", "command_dict", "split_names", "NodeError",
]

# ---------------------------------------------------------------------------------- topics
POSES = "/flock/poses"
CLOCK = "/clock"
PROVENANCE = "/flock/provenance"
STATUS = "/flock/status"
COMMANDS = "/flock/commands"
ACK = "/flock/ack"
ORDER = "/analysis/order"
CURVATURE = "/analysis/curvature"
RESPONSE = "/analysis/response"
RELAXATION = "/analysis/relaxation"
LEADER_TURN_RATE = "/leader/turn_rate"
LEADER_KICK = "/leader/kick"
LEADER_HOLD = "/leader/hold"
LEADER_BIAS = "/leader/bias"
LEADER_RELEASE = "/leader/release"
LEADER_COMMAND = "/leader/command"

#: topic -> (message type, QoS name of :func:`qos`) for every topic of the project.
PROJECT_TOPICS: dict[str, tuple[str, str]] = {
    POSES: ("geometry_msgs/msg/PoseArray", "frames"),
    CLOCK: ("rosgraph_msgs/msg/Clock", "frames"),
    PROVENANCE: ("std_msgs/msg/String", "latched"),
    STATUS: ("std_msgs/msg/String", "events"),
    COMMANDS: ("std_msgs/msg/String", "events"),
    ACK: ("std_msgs/msg/String", "ack"),
    ORDER: ("geometry_msgs/msg/Vector3Stamped", "metrics"),
    CURVATURE: ("geometry_msgs/msg/Vector3Stamped", "metrics"),
    RESPONSE: ("geometry_msgs/msg/Vector3Stamped", "metrics"),
    RELAXATION: ("geometry_msgs/msg/Vector3Stamped", "metrics"),
    LEADER_TURN_RATE: ("std_msgs/msg/Float64", "input"),
    LEADER_KICK: ("std_msgs/msg/Float64", "input"),
    LEADER_HOLD: ("std_msgs/msg/Float64", "input"),
    LEADER_BIAS: ("std_msgs/msg/Float64", "input"),
    LEADER_RELEASE: ("std_msgs/msg/Empty", "input"),
    LEADER_COMMAND: ("std_msgs/msg/String", "input"),
}

#: The recorder's default topic list: every project topic except the flow-control acks.
RECORDED_BY_DEFAULT: tuple[str, ...] = tuple(t for t in PROJECT_TOPICS if t != ACK)

#: default KEEP_LAST depth of the frame topics (/flock/poses, /clock); a node parameter.
FRAME_DEPTH = 100
METRIC_DEPTH = 1000
EVENT_DEPTH = 100


class NodeError(ValueError):
    """A node cannot start with its parameters (named in the message with the valid range)."""


# -------------------------------------------------------------------------------------- QoS
def qos(kind: str, depth: int | None = None):
    """QoS profile of one topic class.

    * ``frames``  reliable, volatile, keep last ``depth`` (default 100): /flock/poses, /clock.
      Zero loss needs the flow control (``consumers``) or a rate the subscribers keep up with.
    * ``metrics`` reliable, volatile, keep last 1000: the analyzer's outputs.
    * ``latched`` reliable, transient local, keep last 1: /flock/provenance.
    * ``events``  reliable, transient local, keep last 100: /flock/status, /flock/commands — a
      node that starts late still gets the commands (and the events) that concern it.
    * ``ack``     reliable, transient local, keep last 1 (per writer): /flock/ack.
    * ``input``   reliable, volatile, keep last 10: the hand-published /leader/* topics.
    """
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    rel, vol, tl = ReliabilityPolicy.RELIABLE, DurabilityPolicy.VOLATILE, \
        DurabilityPolicy.TRANSIENT_LOCAL
    table = {
        "frames": (FRAME_DEPTH, vol),
        "metrics": (METRIC_DEPTH, vol),
        "latched": (1, tl),
        "events": (EVENT_DEPTH, tl),
        "ack": (1, tl),
        "input": (10, vol),
    }
    if kind not in table:
        raise ValueError(f"unknown QoS kind {kind!r}; valid: {', '.join(table)}")
    d, durability = table[kind]
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=int(depth or d), reliability=rel,
                      durability=durability)


def qos_for_topic(topic: str, depth: int | None = None):
    return qos(PROJECT_TOPICS[topic][1], depth)


class QosMixin:
    """``self._qos(kind, depth)``: the profile of :func:`qos`, unless the node was built with
    ``qos_profiles={kind: QoSProfile}`` (tests and embedding applications pass their own)."""

    _qos_profiles: Mapping[str, Any] = {}

    def _qos(self, kind: str, depth: int | None = None):
        return self._qos_profiles.get(kind) or qos(kind, depth)


def message_class(msgtype: str):
    """The rclpy message class of ``pkg/msg/Type``."""
    import importlib

    parts = msgtype.split("/")
    if len(parts) != 3 or parts[1] != "msg":
        raise NodeError(f"message type {msgtype!r} must look like 'pkg/msg/Type'")
    try:
        return getattr(importlib.import_module(f"{parts[0]}.msg"), parts[2])
    except (ImportError, AttributeError):
        raise NodeError(f"message type {msgtype!r} is not installed (no Python module "
                        f"{parts[0]}.msg with class {parts[2]})") from None


# ------------------------------------------------------------------------------ environment
def ros_env(domain_id: int, base: Mapping[str, str] | None = None) -> dict[str, str]:
    """Environment for a ROS process: loopback-only discovery on domain ``domain_id`` (1..100
    here; ROS allows 0..232)."""
    if isinstance(domain_id, bool) or not isinstance(domain_id, int) or not 0 <= domain_id <= 232:
        raise NodeError(f"ROS domain id {domain_id!r} must be an integer in [0, 232]")
    env = dict(os.environ if base is None else base)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env.pop("ROS_LOCALHOST_ONLY", None)          # deprecated in Jazzy; the range decides
    env.pop("ROS_STATIC_PEERS", None)
    env.setdefault("PYTHONUNBUFFERED", "1")
    return env


def ensure_localhost_default() -> None:
    """Nodes default to loopback-only discovery unless ROS_AUTOMATIC_DISCOVERY_RANGE is set
    (e.g. SUBNET on a robot network): a node started by hand never floods a LAN by accident."""
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")


# --------------------------------------------------------------------------------- leaders
def scenario_leaders(params: SimParams) -> tuple[int, ...]:
    """Leader indices of a scenario, drawn exactly as the batch run draws them (the seed's
    initial-condition and leader streams): the simulator, the leader controller and the batch
    path agree on who leads."""
    return tuple(int(i) for i in leader_indices(params))


# ----------------------------------------------------------------------- command JSON format
def command_dict(cmd: LeaderCommand) -> dict[str, Any]:
    return {"rule": cmd.rule, "angle": float(cmd.angle), "step": int(cmd.step),
            "leaders": [int(i) for i in cmd.leaders]}


def encode_commands(commands: Iterable[LeaderCommand], source: str, node: str) -> str:
    """The JSON of /flock/commands::

        {"source": "script" | "live", "node": "<sender>",
         "commands": [{"rule": "kick", "angle": 1.0, "step": 0, "leaders": [0]}, ...]}

    ``rule`` one of turn, kick, hold, bias, release; ``angle`` rad (per step for turn and bias);
    ``step`` the simulation step at which the command takes effect; ``leaders`` particle indices.
    A "script" message (possibly with no command) tells the simulator the scenario's commands
    are all there (``wait_for_script``).
    """
    if source not in ("script", "live"):
        raise CommandError(f"command source {source!r} must be 'script' or 'live'")
    return json.dumps({"source": source, "node": node,
                       "commands": [command_dict(c) for c in commands]}, sort_keys=True)


def _command_from(obj: Any, default_leaders: tuple[int, ...] | None, where: str,
                  current_step: int | None) -> LeaderCommand:
    if not isinstance(obj, Mapping):
        raise CommandError(f"{where}: a command must be a JSON object, got {obj!r:.80}")
    unknown = sorted(set(obj) - {"rule", "angle", "step", "in", "leaders"})
    if unknown:
        raise CommandError(f"{where}: unknown command keys {unknown}; valid keys: rule, angle, "
                           "step (or in), leaders")
    rule = obj.get("rule")
    if not isinstance(rule, str):
        raise CommandError(f"{where}: 'rule' must be one of turn, kick, hold, bias, release; "
                           f"got {rule!r}")
    angle = obj.get("angle", 0.0)
    if isinstance(angle, bool) or not isinstance(angle, (int, float)):
        raise CommandError(f"{where}: 'angle' must be a number in [-pi, pi] rad, got {angle!r}")
    if "step" in obj and "in" in obj:
        raise CommandError(f"{where}: give either 'step' (absolute) or 'in' (steps from now)")
    if "in" in obj:
        rel = obj["in"]
        if isinstance(rel, bool) or not isinstance(rel, int) or rel < 0:
            raise CommandError(f"{where}: 'in' must be an integer >= 0 (steps), got {rel!r}")
        if current_step is None:
            raise CommandError(f"{where}: 'in' (relative step) is only understood by the "
                               "leader controller; send an absolute 'step' here")
        step = current_step + rel
    else:
        step = obj.get("step")
        if isinstance(step, bool) or not isinstance(step, int) or step < 0:
            raise CommandError(f"{where}: 'step' must be an integer >= 0 (the step at which the "
                               f"command takes effect), got {step!r}")
    leaders = obj.get("leaders", default_leaders)
    if leaders is None:
        raise CommandError(f"{where}: 'leaders' (a list of particle indices) is required")
    if (not isinstance(leaders, (list, tuple)) or not leaders
            or any(isinstance(i, bool) or not isinstance(i, int) for i in leaders)):
        raise CommandError(f"{where}: 'leaders' must be a non-empty list of particle indices, "
                           f"got {leaders!r:.80}")
    return LeaderCommand(rule, float(angle), int(step), tuple(int(i) for i in leaders))


def parse_commands(text: str, *, default_leaders: tuple[int, ...] | None = None,
                   current_step: int | None = None) -> tuple[str, list[LeaderCommand]]:
    """Parse a /flock/commands (or /leader/command) message -> (source, commands).

    Accepts the full form of :func:`encode_commands` or one bare command object
    ``{"rule": ..., "angle": ..., "step": ..., "leaders": [...]}`` (source "live"). The
    commands' values are not range-checked here (``LeaderCommand.validate`` does that against N).
    Raises CommandError naming what is wrong.
    """
    try:
        obj = json.loads(text)
    except (json.JSONDecodeError, TypeError) as exc:
        raise CommandError(f"command is not valid JSON ({exc}): {text!r:.80}") from None
    if isinstance(obj, Mapping) and "commands" in obj:
        source = obj.get("source", "live")
        if source not in ("script", "live"):
            raise CommandError(f"command 'source' must be 'script' or 'live', got {source!r}")
        items = obj["commands"]
        if not isinstance(items, list):
            raise CommandError(f"'commands' must be a list, got {items!r:.80}")
        return source, [_command_from(c, default_leaders, f"command {k}", current_step)
                        for k, c in enumerate(items)]
    return "live", [_command_from(obj, default_leaders, "command", current_step)]


def split_names(text: str) -> list[str]:
    """'a, b,c' -> ['a', 'b', 'c'] (the comma-separated list parameters)."""
    return [s.strip() for s in str(text).split(",") if s.strip()]


# ------------------------------------------------------------------------------- parameters
def _descriptor(key: str, read_only: bool | None = None):
    from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                    ParameterType)

    spec = SCHEMA[key]
    default = DEFAULTS[key]
    sym = f"{spec.symbol}: " if spec.symbol else ""
    unit = f" [{spec.unit}]" if spec.unit else ""
    desc = ParameterDescriptor(
        name=key,
        description=f"{sym}{spec.description}{unit}; valid {spec.range_text()}",
        additional_constraints=spec.range_text(),
        read_only=(not spec.live) if read_only is None else read_only,
    )
    if isinstance(default, bool):  # (no bool in the schema today)
        desc.type = ParameterType.PARAMETER_BOOL
    elif isinstance(default, int):
        desc.type = ParameterType.PARAMETER_INTEGER
        desc.integer_range = [IntegerRange(from_value=int(spec.low), to_value=int(spec.high),
                                           step=1)]
    elif isinstance(default, float):
        desc.type = ParameterType.PARAMETER_DOUBLE
        desc.floating_point_range = [FloatingPointRange(from_value=float(spec.low),
                                                        to_value=float(spec.high), step=0.0)]
    else:
        desc.type = ParameterType.PARAMETER_STRING
    return desc


def _coerce(key: str, value: Any) -> Any:
    """ROS params files write 1 for 1.0: an integral value is accepted for a float parameter
    (and an integral float for an integer one), as make_params accepts it."""
    default = DEFAULTS[key]
    if isinstance(default, float) and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if (isinstance(default, int) and isinstance(value, float) and math.isfinite(value)
            and value == int(value)):
        return int(value)
    return value


def declare_sim_params(node) -> SimParams:
    """Declare every field of :class:`SimParams` on ``node`` (descriptors with symbol, unit and
    range; read-only unless the schema says ``live``) and return the validated SimParams.

    The values (defaults, overridden by ``--params-file`` / ``-p``) are validated through the
    schema *before* declaring, so a bad value ends with the schema's one-line ParameterError
    naming the key, the value and the valid range, not with an rclpy exception.
    """
    overrides = getattr(node, "_parameter_overrides", {})   # rclpy: name -> Parameter
    values = {}
    for key in SCHEMA:
        if key in overrides:
            values[key] = _coerce(key, overrides[key].value)
        else:
            values[key] = DEFAULTS[key]
    params = make_params(values)   # ParameterError on any bad value
    for key in SCHEMA:
        node.declare_parameter(key, getattr(params, key), _descriptor(key), ignore_override=True)
    return params


def coerce_live_parameters(parameters):
    """A pre-set callback: ``ros2 param set /simulator noise 0`` sends an INTEGER; make it the
    DOUBLE the descriptor expects (the schema's own coercion)."""
    from rclpy.parameter import Parameter

    out = []
    for p in parameters:
        if p.name in SCHEMA and p.type_ == Parameter.Type.INTEGER and \
                isinstance(DEFAULTS[p.name], float):
            p = Parameter(p.name, Parameter.Type.DOUBLE, float(p.value))
        out.append(p)
    return out


def validate_live_change(params: SimParams, parameters) -> tuple[SimParams | None, str]:
    """Validate a parameter change through the schema: (new SimParams, "") or (None, reason)."""
    changes = {p.name: p.value for p in parameters if p.name in SCHEMA}
    for name in changes:
        if not SCHEMA[name].live:
            return None, (f"parameter '{name}' is read-only while the simulation runs (only "
                          f"{', '.join(k for k, s in SCHEMA.items() if s.live)} may change)")
    if not changes:
        return params, ""
    try:
        return params.replace(**changes), ""
    except ParameterError as exc:
        return None, str(exc)


def declare_node_param(node, name: str, default: Any, description: str, *,
                       low: float | None = None, high: float | None = None,
                       read_only: bool = True):
    """Declare one node-only parameter (with a range for numbers) and return its value."""
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

    desc = ParameterDescriptor(name=name, description=description, read_only=read_only)
    rng = ""
    if isinstance(default, bool):
        pass
    elif isinstance(default, int) and low is not None:
        desc.integer_range = [IntegerRange(from_value=int(low), to_value=int(high), step=1)]
        rng = f"[{int(low)}, {int(high)}]"
    elif isinstance(default, float) and low is not None:
        desc.floating_point_range = [FloatingPointRange(from_value=float(low),
                                                        to_value=float(high), step=0.0)]
        rng = f"[{low:g}, {high:g}]"
    if rng:
        desc.additional_constraints = rng
    overrides = getattr(node, "_parameter_overrides", {})
    value = default
    if name in overrides:
        value = overrides[name].value
        if isinstance(default, float) and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if type(value) is not type(default):
            raise NodeError(f"parameter '{name}' must be of type {type(default).__name__}, got "
                            f"{value!r}")
        if low is not None and not (low <= value <= high):
            raise NodeError(f"parameter '{name}' = {value!r} is out of range: valid range {rng}")
    node.declare_parameter(name, value, desc, ignore_override=True)
    return value


# --------------------------------------------------------------------------- status / acks
def _node_qos(node, kind: str):
    pick = getattr(node, "_qos", None)
    return pick(kind) if pick is not None else qos(kind)


class Status:
    """Publishes JSON events on /flock/status: {"node": ..., "event": ..., ...fields}; also
    logged (warnings for rejections)."""

    WARN = {"command_rejected", "command_late", "missed_frames", "consumer_lost", "error",
            "frame_rejected", "dropped"}

    def __init__(self, node):
        from std_msgs.msg import String

        self._node = node
        self._pub = node.create_publisher(String, STATUS, _node_qos(node, "events"))

    @property
    def publisher(self):
        return self._pub

    def event(self, event: str, **fields: Any) -> dict:
        import msg_tools

        body = {"node": self._node.get_name(), "event": event, **fields}
        text = json.dumps(body, sort_keys=True, default=_json_default)
        self._pub.publish(msg_tools.encode_string(text))
        log = self._node.get_logger()
        if event in self.WARN:
            log.warning(text)
        else:
            log.info(text)
        return body


def _json_default(obj: Any) -> Any:
    try:
        import numpy as np

        if isinstance(obj, np.generic):
            return obj.item()
        if isinstance(obj, np.ndarray):
            return obj.tolist()
    except ImportError:  # pragma: no cover
        pass
    raise TypeError(f"{type(obj).__name__} is not JSON serialisable")


class FrameAck:
    """Flow-control acks of a frame consumer (analyzer, recorder) on /flock/ack.

    JSON {"node": name, "frames": count of /flock/poses frames fully handled since start,
    "stamp_ns": header stamp of the last one (-1 before the first)}. A "hello" (frames = 0) is
    sent at start (or when the node calls :meth:`hello`); then one ack every ``every`` frames,
    and :meth:`flush` sends a pending one (called from an idle timer so the last frames of a run
    are acked too). Transient-local depth 1: a simulator that starts later still gets each
    consumer's latest ack.
    """

    def __init__(self, node, every: int = 1, *, hello: bool = True):
        from std_msgs.msg import String

        self._node = node
        self._name = node.get_name()
        self._pub = node.create_publisher(String, ACK, _node_qos(node, "ack"))
        self.every = max(1, int(every))
        self.frames = 0
        self.stamp_ns = -1
        self._sent = -1
        self.said_hello = False
        if hello:
            self.hello()

    def hello(self) -> None:
        """Tell the simulator this consumer is ready (frames = 0 until the first frame)."""
        if not self.said_hello:
            self.said_hello = True
            self._send()

    def _send(self) -> None:
        import msg_tools

        self._pub.publish(msg_tools.encode_string(
            f'{{"frames": {self.frames}, "node": "{self._name}", "stamp_ns": {self.stamp_ns}}}'))
        self._sent = self.frames

    def frame(self, stamp_ns: int) -> None:
        self.frames += 1
        self.stamp_ns = int(stamp_ns)
        if self.frames - self._sent >= self.every:
            self._send()

    def flush(self) -> None:
        if self.said_hello and self._sent != self.frames:
            self._send()


def parse_ack(data: bytes) -> tuple[str, int, int]:
    """(node, frames, stamp_ns) of a /flock/ack message (CDR bytes); CommandError if
    malformed."""
    import msg_tools

    try:
        obj = json.loads(msg_tools.decode_string(data))
        return str(obj["node"]), int(obj["frames"]), int(obj["stamp_ns"])
    except (msg_tools.MsgError, ValueError, KeyError, TypeError) as exc:
        raise CommandError(f"malformed /flock/ack message: {exc}") from None


# -------------------------------------------------------------------------------- main loop
def make_executor():
    """rclpy's C++ EventsExecutor (``rclpy.experimental``, shipped with Jazzy): about twice the
    frame rate of the Python SingleThreadedExecutor, whose per-callback cost (rebuilding the wait
    set over every entity) was the bottleneck. ``DELAY_VICSEK_EXECUTOR=single_threaded`` falls
    back to the Python executor."""
    choice = os.environ.get("DELAY_VICSEK_EXECUTOR", "events")
    if choice == "events":
        from rclpy.experimental import EventsExecutor
        return EventsExecutor()
    if choice == "single_threaded":
        from rclpy.executors import SingleThreadedExecutor
        return SingleThreadedExecutor()
    raise NodeError(f"DELAY_VICSEK_EXECUTOR={choice!r} must be 'events' or 'single_threaded'")


def request_exit(node, reason: str = "done") -> None:
    """End :func:`run_node`'s spin from inside the node (e.g. the simulator's exit_on_finish)."""
    node.done = True
    fut = getattr(node, "stop_future", None)
    if fut is not None and not fut.done():
        fut.set_result(reason)


def run_node(factory, args: list[str] | None = None) -> int:
    """The Jazzy main of every node: init, build, spin, clean up.

    SIGINT and SIGTERM end the spin between callbacks (never inside one): rclpy's own signal
    handlers are not installed (they would shut the context down at once), ours completes a
    future the executor spins on. The node then finishes its work in ``shutdown(executor)``
    (the recorder drains and closes its bag, the analyzer waits until its last outputs are
    acknowledged) before ``destroy_node`` and ``rclpy.try_shutdown``. A node calls
    :func:`request_exit` to end by itself. Returns the exit status: 0, or 2 for bad parameters.
    """
    import sys

    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.signals import SignalHandlerOptions
    from rclpy.task import Future

    ensure_localhost_default()
    stop = Future()

    def on_signal(signum, frame):   # noqa: ARG001 - runs between callbacks, in the main thread
        if not stop.done():
            stop.set_result(signal.Signals(signum).name)

    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    old_int = signal.signal(signal.SIGINT, on_signal)
    old_term = signal.signal(signal.SIGTERM, on_signal)
    node = None
    status = 0
    try:
        try:
            node = factory()
            executor = make_executor()
        except (ParameterError, NodeError, CommandError) as exc:
            print(f"error: {exc}", file=sys.stderr, flush=True)
            return 2
        node.stop_future = stop
        # a Python signal handler only runs when the main thread executes Python code: this
        # idle timer gives it the chance while the C++ executor waits
        node.create_timer(0.2, lambda: None)
        executor.add_node(node)
        # (a timeout is needed: the Jazzy EventsExecutor's spin_until_future_complete without
        # one never runs the node's timers)
        while rclpy.ok() and not stop.done() and not getattr(node, "done", False):
            executor.spin_until_future_complete(stop, timeout_sec=1.0)
        if hasattr(node, "shutdown"):
            node.shutdown(executor)
        status = int(getattr(node, "exit_status", 0))
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        signal.signal(signal.SIGINT, old_int)
        signal.signal(signal.SIGTERM, old_term)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return status
