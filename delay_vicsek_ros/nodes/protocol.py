"""The JSON messages the nodes exchange, and the ONE defensive parser every incoming message
goes through. ROS-free (no rclpy): the formats are tested without a graph.

:func:`load_json` is the single door: a message larger than :data:`MAX_MESSAGE_BYTES`, nested
deeper than :data:`MAX_DEPTH`, with a non-finite number (``1e400``, ``NaN``, ``Infinity``), an
integer beyond 64 bits (a 5000-digit ``step``), a key given twice, invalid UTF-8 or invalid JSON
raises
:class:`ProtocolError` naming what is wrong; no other exception leaves it. The typed readers on
top (commands, acks, provenance, status events) check keys, types and integer ranges, so a
callback catches exactly one exception class and the node keeps running.

Formats (``run_id``: the simulator's id of the current run, see docs/ros-interface.md):

* flock/commands, flock/script: ``{"source": "script" | "live", "node": <sender>, "commands":
  [{"rule", "angle", "step", "leaders"}, ...]}`` or one bare command object.
* flock/ack: ``{"node": <fully qualified name>, "run_id": <id or "">, "frames": n,
  "stamp_ns": t}``.
* flock/status: ``{"node": <name>, "event": <name>, "run_id": ..., ...}``.
* flock/provenance: ``batch.provenance(...)`` + ``run_id``.
"""
from __future__ import annotations

import json
import math
import re
from typing import Any, Iterable, Mapping, NamedTuple

from ..engine import CommandError, LeaderCommand

__all__ = ["ProtocolError", "MAX_MESSAGE_BYTES", "MAX_DEPTH", "INT_LIMIT", "load_json",
           "command_dict", "encode_commands", "parse_commands", "CommandMessage",
           "parse_command_message", "simulator_accepts", "Ack", "encode_ack",
           "parse_ack", "parse_provenance", "parse_status", "split_names", "summarize_indices"]

#: the largest JSON message a node reads (bytes of UTF-8).
MAX_MESSAGE_BYTES = 1 << 20
#: the deepest nesting of JSON arrays/objects a node reads.
MAX_DEPTH = 16
#: integers in messages lie in [-INT_LIMIT, INT_LIMIT] (int64).
INT_LIMIT = 2**63 - 1


class ProtocolError(CommandError):
    """An incoming message is not one the nodes accept (the message names why). A subclass of
    CommandError so command handlers catch one class."""


def _parse_int(text: str) -> int:
    if len(text.lstrip("-")) > 19:
        raise ProtocolError(f"integer {text[:24]}... has {len(text)} digits; integers must lie "
                            f"in [-{INT_LIMIT}, {INT_LIMIT}]")
    value = int(text)
    if abs(value) > INT_LIMIT:
        raise ProtocolError(f"integer {value} out of range [-{INT_LIMIT}, {INT_LIMIT}]")
    return value


def _parse_float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise ProtocolError(f"number {text[:24]!s} is not a finite float (|x| <= 1.8e308)")
    return value


def _parse_constant(text: str):
    raise ProtocolError(f"{text} is not allowed: numbers must be finite")


def _unique_keys(pairs: list) -> dict:
    """A JSON object's pairs -> dict; a key given twice is an error (as in the config files:
    one of the two values would be dropped without a word)."""
    obj = dict(pairs)
    if len(obj) != len(pairs):
        seen: set = set()
        key = next(k for k, _ in pairs if k in seen or seen.add(k))
        raise ProtocolError(f"key {key!r:.40} appears twice; give each key once")
    return obj


def _check_depth(obj: Any) -> None:
    stack = [(obj, 1)]
    while stack:
        item, depth = stack.pop()
        if isinstance(item, (list, dict)):
            if depth > MAX_DEPTH:
                raise ProtocolError(f"JSON nested deeper than {MAX_DEPTH} levels")
            stack.extend((v, depth + 1) for v in (item.values() if isinstance(item, dict)
                                                    else item))


def load_json(data: bytes | str, what: str) -> Any:
    """Parse one incoming JSON message, defensively: ``data`` is the text, or the CDR bytes of a
    std_msgs/String as a raw subscription receives them. ``what`` names the topic in errors."""
    if isinstance(data, (bytes, bytearray, memoryview)):
        import msg_tools

        if len(data) > MAX_MESSAGE_BYTES:
            raise ProtocolError(f"{what}: message of {len(data)} bytes exceeds the limit of "
                                f"{MAX_MESSAGE_BYTES} bytes")
        try:
            data = msg_tools.decode_string(bytes(data))
        except (msg_tools.MsgError, UnicodeDecodeError, ValueError) as exc:
            raise ProtocolError(f"{what}: not a std_msgs/String ({exc})") from None
    if not isinstance(data, str):
        raise ProtocolError(f"{what}: message must be text, got {type(data).__name__}")
    if len(data) > MAX_MESSAGE_BYTES:
        raise ProtocolError(f"{what}: message of {len(data)} characters exceeds the limit of "
                            f"{MAX_MESSAGE_BYTES}")
    try:
        obj = json.loads(data, parse_int=_parse_int, parse_float=_parse_float,
                         parse_constant=_parse_constant, object_pairs_hook=_unique_keys)
    except ProtocolError as exc:
        raise ProtocolError(f"{what}: {exc}") from None
    except RecursionError:
        raise ProtocolError(f"{what}: JSON nested deeper than {MAX_DEPTH} levels") from None
    except (ValueError, TypeError) as exc:
        raise ProtocolError(f"{what}: not valid JSON ({exc}): {data!r:.80}") from None
    try:
        _check_depth(obj)
    except ProtocolError as exc:
        raise ProtocolError(f"{what}: {exc}") from None
    return obj


def _int_in(obj: Mapping, key: str, low: int, high: int, where: str) -> int:
    value = obj.get(key)
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise ProtocolError(f"{where}: '{key}' must be an integer in [{low}, {high}], got "
                            f"{value!r:.40}")
    return value


def _str(obj: Mapping, key: str, where: str, default: str | None = None) -> str:
    value = obj.get(key, default)
    if not isinstance(value, str) or len(value) > 256:
        raise ProtocolError(f"{where}: '{key}' must be a string (at most 256 characters), got "
                            f"{value!r:.40}")
    return value


# ---------------------------------------------------------------------------- commands
def command_dict(cmd: LeaderCommand) -> dict[str, Any]:
    return {"rule": cmd.rule, "angle": float(cmd.angle), "step": int(cmd.step),
            "leaders": [int(i) for i in cmd.leaders]}


def encode_commands(commands: Iterable[LeaderCommand], source: str, node: str,
                    seq: int | None = None) -> str:
    """The JSON of flock/commands and flock/script::

        {"source": "script" | "live", "node": "<sender>", "seq": 7,
         "commands": [{"rule": "kick", "angle": 1.0, "step": 0, "leaders": [0]}, ...]}

    ``rule`` one of turn, kick, hold, bias, release; ``angle`` rad (per step for turn and bias);
    ``step`` the simulation step at which the command takes effect; ``leaders`` particle indices.
    ``seq`` (optional) counts the sender's messages 1, 2, ...: the simulator counts the gaps in
    each sender's sequence as dropped messages. A "script" message (possibly with no command)
    tells the simulator the scenario's commands are all there (``wait_for_script``).
    """
    if source not in ("script", "live"):
        raise CommandError(f"command source {source!r} must be 'script' or 'live'")
    body: dict[str, Any] = {"source": source, "node": node,
                            "commands": [command_dict(c) for c in commands]}
    if seq is not None:
        body["seq"] = int(seq)
    return json.dumps(body, sort_keys=True)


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
                           f"got {rule!r:.40}")
    angle = obj.get("angle", 0.0)
    if isinstance(angle, bool) or not isinstance(angle, (int, float)):
        raise CommandError(f"{where}: 'angle' must be a number in [-pi, pi] rad, got "
                           f"{angle!r:.40}")
    if "step" in obj and "in" in obj:
        raise CommandError(f"{where}: give either 'step' (absolute) or 'in' (steps from now)")
    if "in" in obj:
        rel = obj["in"]
        if isinstance(rel, bool) or not isinstance(rel, int) or not 0 <= rel <= INT_LIMIT:
            raise CommandError(f"{where}: 'in' must be an integer >= 0 (steps), got {rel!r:.40}")
        if current_step is None:
            raise CommandError(f"{where}: 'in' (relative step) is only understood by the "
                               "leader controller; send an absolute 'step' here")
        step = current_step + rel
    else:
        step = obj.get("step")
        if isinstance(step, bool) or not isinstance(step, int) or not 0 <= step <= INT_LIMIT:
            raise CommandError(f"{where}: 'step' must be an integer >= 0 (the step at which the "
                               f"command takes effect), got {step!r:.40}")
    leaders = obj.get("leaders", default_leaders)
    if leaders is None:
        raise CommandError(f"{where}: 'leaders' (a list of particle indices) is required")
    if (not isinstance(leaders, (list, tuple)) or not leaders
            or any(isinstance(i, bool) or not isinstance(i, int) for i in leaders)):
        raise CommandError(f"{where}: 'leaders' must be a non-empty list of particle indices, "
                           f"got {leaders!r:.80}")
    return LeaderCommand(rule, float(angle), int(step), tuple(int(i) for i in leaders))


class CommandMessage(NamedTuple):
    """One flock/commands or flock/script message."""
    source: str                    # "script" or "live"
    node: str | None               # the sender it names (None: not given)
    seq: int | None                # its number in the sender's sequence (None: not given)
    commands: list[LeaderCommand]


def parse_command_message(text: bytes | str, *, default_leaders: tuple[int, ...] | None = None,
                          current_step: int | None = None) -> CommandMessage:
    """Parse a flock/commands, flock/script or leader/command message.

    Accepts the full form of :func:`encode_commands` or one bare command object
    ``{"rule": ..., "angle": ..., "step": ..., "leaders": [...]}`` (source "live"). The
    commands' values are not range-checked here (``LeaderCommand.validate`` does that against N).
    Raises CommandError (ProtocolError for what :func:`load_json` refuses) naming what is wrong.
    """
    try:
        obj = load_json(text, "command")
    except ProtocolError as exc:
        msg = str(exc).replace("command: not valid JSON", "command is not valid JSON")
        raise ProtocolError(msg) from None
    if isinstance(obj, Mapping) and "commands" in obj:
        unknown = sorted(set(obj) - {"source", "node", "seq", "commands"})
        if unknown:
            raise CommandError(f"unknown command message keys {unknown}; valid keys: source, "
                               "node, seq, commands")
        source = obj.get("source", "live")
        if source not in ("script", "live"):
            raise CommandError(f"command 'source' must be 'script' or 'live', got {source!r:.40}")
        node = _str(obj, "node", "command message") if "node" in obj else None
        seq = _int_in(obj, "seq", 1, INT_LIMIT, "command message") if "seq" in obj else None
        items = obj["commands"]
        if not isinstance(items, list):
            raise CommandError(f"'commands' must be a list, got {items!r:.80}")
        return CommandMessage(source, node, seq,
                              [_command_from(c, default_leaders, f"command {k}", current_step)
                               for k, c in enumerate(items)])
    return CommandMessage("live", None, None,
                          [_command_from(obj, default_leaders, "command", current_step)])


def parse_commands(text: bytes | str, *, default_leaders: tuple[int, ...] | None = None,
                   current_step: int | None = None) -> tuple[str, list[LeaderCommand]]:
    """(source, commands) of :func:`parse_command_message`."""
    msg = parse_command_message(text, default_leaders=default_leaders,
                                current_step=current_step)
    return msg.source, msg.commands


def simulator_accepts(data: bytes | str, n_particles: int) -> CommandMessage:
    """What the simulator accepts on flock/commands and flock/script: the message parsed and
    every command validated against ``n_particles`` (CommandError naming the first problem).
    The simulator calls it on every message it receives, the leader_controller on every message
    before it sends it, so a command the controller reports as sent is one the simulator takes."""
    msg = parse_command_message(data)
    for cmd in msg.commands:
        cmd.validate(n_particles)
    return msg


# ---------------------------------------------------------------------------- acks
class Ack(NamedTuple):
    node: str          # fully qualified node name of the consumer
    run_id: str        # the run the consumer follows ("" before it saw a provenance)
    frames: int        # frames fully handled since the consumer started
    stamp_ns: int      # stamp of the last one (-1 before the first)


def encode_ack(ack: Ack) -> str:
    return json.dumps({"frames": ack.frames, "node": ack.node, "run_id": ack.run_id,
                       "stamp_ns": ack.stamp_ns}, sort_keys=True)


_ACK_FAST = re.compile(rb'\{"frames": (\d{1,18}), "node": "([A-Za-z0-9_/]{1,200})", '
                       rb'"run_id": "([0-9a-f]{0,32})", "stamp_ns": (-1|\d{1,18})\}')


def parse_ack(data: bytes | str) -> Ack:
    """An Ack of a flock/ack message; ProtocolError if malformed. (The exact form the nodes
    send, one per frame, is matched directly; anything else goes through :func:`load_json`.)"""
    if isinstance(data, bytes) and data[:4] == b"\x00\x01\x00\x00" and len(data) < 512:
        size = int.from_bytes(data[4:8], "little")          # CDR string length incl. NUL
        m = _ACK_FAST.fullmatch(data, 8, 7 + size) if 0 < size <= len(data) - 8 else None
        if m is not None and data[7 + size:].strip(b"\x00") == b"":
            return Ack(m.group(2).decode(), m.group(3).decode(), int(m.group(1)),
                       int(m.group(4)))
    obj = load_json(data, "flock/ack")
    if not isinstance(obj, Mapping):
        raise ProtocolError(f"malformed flock/ack message: a JSON object is required, got "
                            f"{obj!r:.40}")
    where = "malformed flock/ack message"
    return Ack(_str(obj, "node", where), _str(obj, "run_id", where, ""),
               _int_in(obj, "frames", 0, INT_LIMIT, where),
               _int_in(obj, "stamp_ns", -1, INT_LIMIT, where))


# ---------------------------------------------------------------------------- provenance
def parse_provenance(data: bytes | str) -> dict:
    """The provenance JSON, with the fields the nodes use checked: ``run_id`` (str),
    ``time_step_ns`` >= 1 and ``params`` with integer ``record_every`` >= 1, ``delay`` >= 0,
    ``leader_start`` >= 0, ``n_particles`` >= 1, ``steps`` >= 0 and a ``frame_id`` a message
    header can carry (UTF-8, no NUL); ProtocolError otherwise."""
    obj = load_json(data, "flock/provenance")
    where = "flock/provenance"
    if not isinstance(obj, Mapping) or not isinstance(obj.get("params"), Mapping):
        raise ProtocolError(f"{where}: a JSON object with a 'params' object is required")
    _str(obj, "run_id", where, "")
    _int_in(obj, "time_step_ns", 1, INT_LIMIT, where)
    p = obj["params"]
    for key, low, high in (("record_every", 1, INT_LIMIT), ("delay", 0, INT_LIMIT),
                           ("leader_start", 0, INT_LIMIT), ("n_particles", 1, 0xFFFFFFFF),
                           ("steps", 0, INT_LIMIT)):
        if key != "steps" or key in p:
            _int_in(p, key, low, high, f"{where} params")
    if "frame_id" in p:
        import msg_tools

        fid = _str(p, "frame_id", f"{where} params")
        try:
            msg_tools.encode_string(fid)
        except msg_tools.MsgError as exc:
            raise ProtocolError(f"{where} params: 'frame_id' cannot be a message header's "
                                f"frame_id: {exc}") from None
    return dict(obj)


def parse_status(data: bytes | str) -> dict:
    """A flock/status event: a JSON object with string ``node`` and ``event``."""
    obj = load_json(data, "flock/status")
    if not isinstance(obj, Mapping):
        raise ProtocolError(f"flock/status: a JSON object is required, got {obj!r:.40}")
    _str(obj, "node", "flock/status")
    _str(obj, "event", "flock/status")
    return dict(obj)


# ---------------------------------------------------------------------------- helpers
def split_names(text: str) -> list[str]:
    """'a, b,c' -> ['a', 'b', 'c'] (the comma-separated list parameters)."""
    return [s.strip() for s in str(text).split(",") if s.strip()]


def summarize_indices(indices: Iterable[int], shown: int = 8) -> str:
    """'0, 3, 17' or, for long lists, '50 indices: 0, 3, ... 997' (status lines stay short)."""
    idx = [int(i) for i in indices]
    if len(idx) <= shown:
        return ", ".join(map(str, idx))
    return f"{len(idx)} indices: " + ", ".join(map(str, idx[:shown - 1])) + f", ... {idx[-1]}"
