"""The conflicts a live bag records: messages of another publisher that the recorder refused
while it recorded the run (``nodes.identity``: a second simulator, a forged provenance or
announcement, a foreign frame or clock, a second writer on a simulator-only topic).

None of them is in the run's frames or provenance, but a bag that met one was recorded next to
something else on its topics, and its analysis says so. The counts come from the recorder's own
closing event, ``bag_closed``, which it writes into the bag as the last message on
flock/status (any other event in a bag may be a stray publisher's, so none is trusted here).
"""
from __future__ import annotations

import json

__all__ = ["bag_conflicts"]

_STATUS = "/flock/status"


def bag_conflicts(path) -> list[str]:
    """A line naming the conflicts the recorder of the bag at ``path`` counted (empty: none,
    or not a bag of the recorder node)."""
    import msg_tools

    reader = msg_tools.BagReader(path)
    if _STATUS not in reader.topics():
        return []
    last = None
    for msg in reader.messages(_STATUS):
        last = msg
    try:
        ev = json.loads(msg_tools.decode_string(last.data))
    except (msg_tools.MsgError, ValueError, RecursionError):
        return []
    if not (isinstance(ev, dict) and ev.get("event") == "bag_closed"
            and isinstance(ev.get("conflicts"), dict)):
        return []
    counts = {k: v for k, v in ev["conflicts"].items()
              if isinstance(k, str) and isinstance(v, int) and not isinstance(v, bool) and v > 0}
    if not counts:
        return []
    parts = ", ".join(f"{kind} {n}" for kind, n in sorted(counts.items()))
    return [f"the recorder refused messages of another publisher on the run's topics ({parts}; "
            "its 'conflict' events on /flock/status say what they were); the run's frames and "
            "provenance are its simulator's"]
