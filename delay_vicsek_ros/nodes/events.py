"""What the nodes say about themselves: status events on ``flock/status`` and the flow-control
acks of the frame consumers on ``flock/ack`` (formats in :mod:`.protocol`)."""
from __future__ import annotations

import json
from collections import Counter
from typing import Any

from .interface import ACK, STATUS, qos
from .protocol import Ack, encode_ack, summarize_indices

__all__ = ["Status", "FrameAck"]


def _node_qos(node, kind: str):
    pick = getattr(node, "_qos", None)
    return pick(kind) if pick is not None else qos(kind)


def _json_default(obj: Any) -> Any:
    import numpy as np

    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise TypeError(f"{type(obj).__name__} is not JSON serialisable")


def _short(obj: Any) -> Any:
    """The logged form of an event: lists of more than 8 numbers (leader indices) shortened."""
    if isinstance(obj, dict):
        return {k: _short(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        if len(obj) > 8 and all(isinstance(v, int) for v in obj):
            return summarize_indices(obj)
        return [_short(v) for v in obj]
    return obj


class Status:
    """Publishes JSON events on flock/status: {"node": ..., "event": ..., "run_id": ...,
    ...fields}; also logged (warnings for rejections). ``run_id`` is the run the node follows
    ("" before it knows one); set :attr:`run_id` to change it.

    Every event is also counted: :meth:`warnings` gives the counts of the warning events since
    the node started, which the nodes' closing events (the simulator's ``finished``, the
    analyzer's ``summary``) carry. flock/status is keep-last: a subscriber flooded with events
    (a recorder behind a hostile publisher) may drop some, but the closing event's counts
    are complete, and every event is in the node's log."""

    WARN = {"command_rejected", "command_late", "missed_frames", "consumer_lost", "error",
            "frame_rejected", "dropped", "message_rejected", "ignored", "recording_failed",
            "conflict", "commands_dropped", "seq_jump", "ack_rejected"}

    def __init__(self, node):
        from std_msgs.msg import String

        self._node = node
        self.run_id = ""
        self.counts: Counter[str] = Counter()
        self._pub = node.create_publisher(String, STATUS, _node_qos(node, "events"))
        self._throttle: dict[tuple[str, str], tuple[float, int]] = {}

    @property
    def publisher(self):
        return self._pub

    def event(self, event: str, **fields: Any) -> dict:
        self.counts[event] += 1
        return self._publish(event, fields)

    def throttled(self, event: str, count: int = 1, *, key: str = "", period: float = 1.0,
                  **fields: Any) -> dict | None:
        """Count ``count`` occurrences of ``event`` but publish it at most once per ``period``
        seconds (steady clock) for each ``key``, with ``total`` = the count of that key so far:
        a flood of foreign messages does not become a flood of this node's events. Returns the
        event published, or None."""
        import time

        self.counts[event] += count
        last, total = self._throttle.get((event, key), (-1e18, 0))
        total += count
        now = time.monotonic()
        if now - last < period:
            self._throttle[(event, key)] = (last, total)
            return None
        self._throttle[(event, key)] = (now, total)
        return self._publish(event, dict(fields, total=total))

    def _publish(self, event: str, fields: dict) -> dict:
        import msg_tools

        body = {"node": self._node.get_name(), "event": event, "run_id": self.run_id, **fields}
        text = json.dumps(body, sort_keys=True, default=_json_default)
        try:
            self._pub.publish(msg_tools.encode_string(text))
        except Exception:   # noqa: BLE001 - the context is shutting down: still log it
            pass
        log = self._node.get_logger()
        if any(isinstance(v, (list, dict)) for v in fields.values()):
            text = json.dumps(_short(body), sort_keys=True, default=_json_default)
        if event in self.WARN:
            log.warning(text)
        else:
            log.info(text)
        return body

    def warnings(self) -> dict[str, int]:
        """{warning event: how many times this node published it} (sorted by name)."""
        return {e: n for e, n in sorted(self.counts.items()) if e in self.WARN}


class FrameAck:
    """Flow-control acks of a frame consumer (analyzer, recorder) on flock/ack.

    The ack names the consumer by its fully qualified node name (so renamed and namespaced
    consumers work) and the run it follows (:attr:`run_id`, from flock/provenance): "frames" =
    count of flock/poses frames fully handled since start, "stamp_ns" = header stamp of the last
    one (-1 before the first). A "hello" (frames = 0) is sent at start (or when the node calls
    :meth:`hello`); then one ack every ``every`` frames, and :meth:`flush` sends a pending one
    (called from an idle timer so the last frames of a run are acked too). Transient-local
    depth 1: a simulator that starts later still gets each consumer's latest ack.
    """

    def __init__(self, node, every: int = 1, *, hello: bool = True):
        from std_msgs.msg import String

        self._node = node
        self.name = node.get_fully_qualified_name()
        self._pub = node.create_publisher(String, ACK, _node_qos(node, "ack"))
        self.every = max(1, int(every))
        self.frames = 0
        self.stamp_ns = -1
        self.run_id = ""
        self._sent = (-1, "")
        self._middle = (None, "")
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

        if self._middle[0] != self.run_id:     # (one ack per frame: format only the numbers)
            text = encode_ack(Ack(self.name, self.run_id, 0, 0))     # {"frames": 0, ... 0}
            self._middle = (self.run_id, text[len('{"frames": 0'):-2])
        self._pub.publish(msg_tools.encode_string(
            f'{{"frames": {self.frames}{self._middle[1]}{self.stamp_ns}}}'))
        self._sent = (self.frames, self.run_id)

    def frame(self, stamp_ns: int) -> None:
        self.frames += 1
        self.stamp_ns = int(stamp_ns)
        if self.frames - self._sent[0] >= self.every:
            self._send()

    def flush(self) -> None:
        if self.said_hello and self._sent != (self.frames, self.run_id):
            self._send()
