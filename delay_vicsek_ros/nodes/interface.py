"""The ROS interface of the nodes in ONE table: every topic with its (relative) name, message
type, QoS class, the nodes that publish and subscribe it, and whether the recorder records it by
default. The nodes, the recorder's default list and the documentation (docs/ros-interface.md,
checked by ``tests/test_nodes_protocol.py``) all read this table. Its ``leader/*`` input rows
are generated from the registered leader rules (:data:`LEADER_TOPICS`): each rule names its
topic and whether it carries an angle (``engine.parts.Rule``); two more inputs take any rule
(``leader/command``) and a teleop Twist (``leader/cmd_vel``).

Names are *relative* (ROS 2 naming conventions): they resolve in the node's namespace, so
``-r __ns:=/flockA`` moves every topic of a flock to ``/flockA/...`` (services are private,
``~/start`` ...). ``clock`` is relative too: in the root namespace it is the standard ``/clock``;
in a namespace it is ``/<ns>/clock`` and two flocks in one domain do not fight over one clock
(a node of a namespaced flock on ``use_sim_time`` needs ``-r /clock:=/<ns>/clock``).

rclpy is imported lazily (in :func:`qos` and :func:`message_class`): the table itself is plain
Python, read by ROS-free code (the docs test, ``delay-vicsek demo``).
"""
from __future__ import annotations

import re
from typing import Any, Mapping, NamedTuple

from ..errors import UserError

__all__ = ["Topic", "INTERFACE", "TOPICS", "POSES", "CLOCK", "PROVENANCE", "STATUS", "COMMANDS",
           "SCRIPT", "ACK", "ORDER", "CURVATURE", "RESPONSE_STAMPED", "RELAXATION",
           "POLARIZATION", "KAPPA", "KAPPA_MEAN", "KAPPA_VAR", "RESPONSE", "RELAXATION_TIME",
           "SIGMA", "ALPHA_MEAN_FIELD", "LIVE_ANALYSIS", "STAMPED_FIELDS", "LEADER_TURN_RATE", "LEADER_KICK",
           "LEADER_HOLD", "LEADER_BIAS", "LEADER_RELEASE", "LEADER_COMMAND", "LEADER_CMD_VEL",
           "LEADER_TOPICS",
           "ARGUMENT_TYPES", "PROJECT_TOPICS",
           "RECORDED_BY_DEFAULT", "QOS_KINDS", "qos", "qos_for_topic", "QosMixin",
           "message_class", "FRAME_DEPTH", "METRIC_DEPTH", "EVENT_DEPTH", "NodeError"]


class NodeError(UserError):
    """A node cannot start with its parameters (named in the message with the valid range)."""


class Topic(NamedTuple):
    name: str                      # relative to the node's namespace
    type: str                      # pkg/msg/Type
    qos: str                       # a kind of :func:`qos`
    publishers: tuple[str, ...]
    subscribers: tuple[str, ...]
    recorded: bool                 # in the recorder's default ``topics``
    doc: str


#: the nodes (and the user) that publish or subscribe a topic
SIMULATOR, LEADER_CONTROLLER, ANALYZER, RECORDER, USER = (
    "simulator", "leader_controller", "analyzer", "recorder", "user")

_FIXED: tuple[Topic, ...] = (
    Topic("flock/poses", "geometry_msgs/msg/PoseArray", "frames",
          (SIMULATOR,), (ANALYZER, RECORDER), True,
          "one message per published frame; header.stamp = step x time_step (sim time)"),
    Topic("clock", "rosgraph_msgs/msg/Clock", "frames",
          (SIMULATOR,), (LEADER_CONTROLLER, RECORDER), True,
          "sim time of the latest frame (the source of ROS time for nodes on use_sim_time)"),
    Topic("flock/provenance", "std_msgs/msg/String", "latched",
          (SIMULATOR,), (ANALYZER, RECORDER), True,
          "JSON of batch.provenance(..., 'live') plus run_id, at the start of each run (one "
          "publisher: the simulator; see nodes.identity)"),
    Topic("flock/status", "std_msgs/msg/String", "events",
          (SIMULATOR, LEADER_CONTROLLER, ANALYZER, RECORDER), (ANALYZER, RECORDER), True,
          "JSON events {node, event, run_id, ...} of every node"),
    Topic("flock/commands", "std_msgs/msg/String", "commands",
          (LEADER_CONTROLLER, USER), (SIMULATOR,), True,
          "live leader commands (JSON, optionally numbered: seq); the default QoS of `ros2 topic "
          "pub` matches"),
    Topic("flock/script", "std_msgs/msg/String", "latched",
          (LEADER_CONTROLLER,), (SIMULATOR,), True,
          "the scenario's scripted commands (JSON), latched for a simulator that starts later"),
    Topic("flock/ack", "std_msgs/msg/String", "ack",
          (ANALYZER, RECORDER), (SIMULATOR,), False,
          "flow-control acks {node (fully qualified), run_id, frames, stamp_ns}"),
    Topic("analysis/stamped/order", "geometry_msgs/msg/Vector3Stamped", "metrics",
          (ANALYZER,), (RECORDER,), True,
          "(mean heading x, y, polarization); stamp = the frame's sim time"),
    Topic("analysis/stamped/curvature", "geometry_msgs/msg/Vector3Stamped", "metrics",
          (ANALYZER,), (RECORDER,), True,
          "(kappa, running mean, running variance); stamp = the frame's sim time"),
    Topic("analysis/stamped/response", "geometry_msgs/msg/Vector3Stamped", "metrics",
          (ANALYZER,), (RECORDER,), True,
          "(mean kappa / sigma, sigma, alpha_MF) while a bias is on"),
    Topic("analysis/stamped/relaxation", "geometry_msgs/msg/Vector3Stamped", "metrics",
          (ANALYZER,), (RECORDER,), True,
          "(t_R - t_kick, t_kick, Phi(inf)) once per kick (impulse rule: kick, pulse)"),
    Topic("analysis/polarization", "std_msgs/msg/Float64", "metrics",
          (ANALYZER,), (USER,), False,
          "polarization Phi of the latest frame"),
    Topic("analysis/kappa", "std_msgs/msg/Float64", "metrics",
          (ANALYZER,), (USER,), False,
          "curvature kappa(t) = mean(t-1) x mean(t) [rad per frame]"),
    Topic("analysis/kappa_mean", "std_msgs/msg/Float64", "metrics",
          (ANALYZER,), (USER,), False,
          "running mean of kappa over frames at steps >= transient"),
    Topic("analysis/kappa_var", "std_msgs/msg/Float64", "metrics",
          (ANALYZER,), (USER,), False,
          "running (population) variance of kappa"),
    Topic("analysis/response", "std_msgs/msg/Float64", "metrics",
          (ANALYZER,), (USER,), False,
          "linear response <kappa>/sigma since sigma last changed (bias on)"),
    Topic("analysis/sigma", "std_msgs/msg/Float64", "metrics",
          (ANALYZER,), (USER,), False,
          "bias strength sigma = phi N_L / N learnt from the simulator's command_applied events"),
    Topic("analysis/alpha_mean_field", "std_msgs/msg/Float64", "metrics",
          (ANALYZER,), (USER,), False,
          "mean-field slope 1/(1 + tau (N-1)/N) (theory.mean_field)"),
    Topic("analysis/relaxation_time", "std_msgs/msg/Float64", "metrics",
          (ANALYZER,), (USER,), False,
          "t_R - t_kick [steps], once per kick (or pulse)"),
)
_COMMAND = Topic("leader/command", "std_msgs/msg/String", "input",
                 (USER,), (LEADER_CONTROLLER,), False,
                 "JSON {rule, angle, step (absolute) or in (steps from now), leaders (optional)}")
_CMD_VEL = Topic("leader/cmd_vel", "geometry_msgs/msg/Twist", "input",
                 (USER,), (LEADER_CONTROLLER,), False,
                 "teleop: turn at angular.z x time_step rad per step, held until the next "
                 "message; released after cmd_vel_timeout s without one")

#: a rule's ``argument`` (engine.parts.Rule) -> the message type of its ``leader/*`` topic
ARGUMENT_TYPES = {"angle": "std_msgs/msg/Float64", "none": "std_msgs/msg/Empty"}
#: ``leader/<name>`` topics that are not a rule's (``leader/command`` takes JSON for any rule,
#: ``leader/cmd_vel`` a teleop Twist)
RESERVED_TOPICS = ("command", "cmd_vel")


def _leader_topics() -> dict[str, Topic]:
    """rule name -> its ``leader/<rule.topic>`` input, from the registered rules
    (``engine.parts.RULES``, in registration order): a new rule gets its live topic here."""
    from ..engine.parts import RULES

    out: dict[str, Topic] = {}
    seen: dict[str, str] = {}
    for rule in RULES:
        if not re.fullmatch(r"[a-z][a-z0-9_]*", rule.topic) or rule.topic in RESERVED_TOPICS:
            raise NodeError(f"leader rule {rule.name!r}: topic {rule.topic!r} must be a "
                            "lower-case ROS name token [a-z][a-z0-9_]* other than "
                            f"{', '.join(RESERVED_TOPICS)}")
        name = f"leader/{rule.topic}"
        if name in seen:
            raise NodeError(f"leader rules {seen[name]!r} and {rule.name!r} both take topic "
                            f"{name!r}; give one of them another 'topic'")
        seen[name] = rule.name
        out[rule.name] = Topic(name, ARGUMENT_TYPES[rule.argument], "input", (USER,),
                               (LEADER_CONTROLLER,), False, rule.topic_doc)
    return out


#: rule name -> the hand-published input topic that drives it live (a generated row each)
LEADER_TOPICS: dict[str, Topic] = _leader_topics()

#: every topic: the fixed ones, one leader/* input per registered rule, leader/command,
#: leader/cmd_vel
INTERFACE: tuple[Topic, ...] = _FIXED + tuple(LEADER_TOPICS.values()) + (_COMMAND, _CMD_VEL)

TOPICS: dict[str, Topic] = {t.name: t for t in INTERFACE}

(POSES, CLOCK, PROVENANCE, STATUS, COMMANDS, SCRIPT, ACK, ORDER, CURVATURE, RESPONSE_STAMPED,
 RELAXATION, POLARIZATION, KAPPA, KAPPA_MEAN, KAPPA_VAR, RESPONSE, SIGMA, ALPHA_MEAN_FIELD,
 RELAXATION_TIME) = (t.name for t in _FIXED)
LEADER_COMMAND = _COMMAND.name
LEADER_CMD_VEL = _CMD_VEL.name
#: the paper's rules' topics by name (users' scripts and the README use these names)
LEADER_TURN_RATE, LEADER_KICK, LEADER_HOLD, LEADER_BIAS, LEADER_RELEASE = (
    LEADER_TOPICS[r].name for r in ("turn", "kick", "hold", "bias", "release"))

#: what the x, y, z of each stamped analysis topic hold (the analyzer packs them in this order;
#: the Foxglove layout plots them under these names). The stamped topics are the recorded ones:
#: their header stamp ties each value to its frame.
STAMPED_FIELDS: dict[str, tuple[str, str, str]] = {
    ORDER: ("mean_heading_x", "mean_heading_y", "polarization"),
    CURVATURE: ("kappa", "kappa_mean", "kappa_var"),
    RESPONSE_STAMPED: ("response", "sigma", "alpha_mean_field"),
    RELAXATION: ("relaxation_time", "kick_step", "plateau"),
}

#: the analyzer's unstamped std_msgs/Float64 outputs (live, published while subscribed).
LIVE_ANALYSIS = (POLARIZATION, KAPPA, KAPPA_MEAN, KAPPA_VAR, RESPONSE, SIGMA, ALPHA_MEAN_FIELD,
                 RELAXATION_TIME)

#: topic -> (message type, QoS kind), the form the recorder uses.
PROJECT_TOPICS: dict[str, tuple[str, str]] = {t.name: (t.type, t.qos) for t in INTERFACE}

#: The recorder's default topic list.
RECORDED_BY_DEFAULT: tuple[str, ...] = tuple(t.name for t in INTERFACE if t.recorded)

#: default KEEP_LAST depth of the frame topics (flock/poses, clock); a node parameter.
FRAME_DEPTH = 100
#: the flow control's defaults: the simulator's window (frames a consumer may be behind its last
#: ack, <= FRAME_DEPTH) and the consumers' acks, one every ACK_EVERY frames (<= MAX_IN_FLIGHT / 2,
#: so that an ack arrives before the window closes); node parameters (docs/ros-interface.md)
MAX_IN_FLIGHT = 32
ACK_EVERY = 8
METRIC_DEPTH = 1000
EVENT_DEPTH = 100

#: kind -> (depth, durability, description): every QoS class of the project, reliable.
QOS_KINDS: dict[str, tuple[int, str, str]] = {
    "frames": (FRAME_DEPTH, "volatile", "flock/poses, clock; zero loss needs the flow control"),
    "metrics": (METRIC_DEPTH, "volatile", "the analyzer's outputs"),
    "latched": (1, "transient_local", "flock/provenance, flock/script"),
    "events": (EVENT_DEPTH, "transient_local", "flock/status: a late node still gets the events"),
    "commands": (EVENT_DEPTH, "volatile", "flock/commands: matches a default `ros2 topic pub`"),
    "ack": (1, "transient_local", "flock/ack: the latest ack of each consumer"),
    "input": (10, "volatile", "the hand-published leader/* topics (`ros2 topic pub` default)"),
}


def qos(kind: str, depth: int | None = None):
    """The rclpy QoSProfile of one QoS class of :data:`QOS_KINDS` (all reliable, keep last)."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    if kind not in QOS_KINDS:
        raise ValueError(f"unknown QoS kind {kind!r}; valid: {', '.join(QOS_KINDS)}")
    d, durability, _ = QOS_KINDS[kind]
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=int(depth or d),
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=(DurabilityPolicy.TRANSIENT_LOCAL
                                  if durability == "transient_local"
                                  else DurabilityPolicy.VOLATILE))


def qos_for_topic(topic: str, depth: int | None = None):
    return qos(TOPICS[topic].qos, depth)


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
