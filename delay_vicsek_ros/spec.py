"""Parameter metadata shared by the schema (:mod:`delay_vicsek_ros.params`) and the model parts.

A model part (``engine/neighbours``, ``engine/delays``, ``engine/dynamics``, ``engine/rules``)
declares its own schema fields as :class:`Field` objects next to its code; ``params.py`` collects
them into the one frozen :class:`~delay_vicsek_ros.params.SimParams`. This module imports only
the leaf :mod:`.errors`, so a part can import it without an import cycle.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

from .errors import ParameterError

__all__ = ["ParameterError", "Spec", "Field", "parse_list", "format_list"]


def _fmt(x: float) -> str:
    if x == math.pi:
        return "pi"
    if x == -math.pi:
        return "-pi"
    return f"{x:g}"


@dataclass(frozen=True)
class Spec:
    """Metadata of one parameter: what the README table, the CLI and the ROS descriptors show.

    ``items`` ("int" or "float") marks a *list* parameter: its value is a string of
    comma-separated numbers (``"3,5,5"``; YAML lists and ``[3, 5, 5]`` are accepted and
    normalised to that string, so a ROS node declares it as a plain string parameter);
    ``item_low`` / ``item_high`` bound every item (``low`` / ``high`` stay None: the parameter
    itself is a string).
    """

    symbol: str
    description: str
    unit: str = ""
    low: float | None = None          # inclusive lower bound (numbers)
    high: float | None = None         # inclusive upper bound (numbers)
    choices: tuple[str, ...] = ()     # valid values (strings)
    live: bool = False                # may change while a simulation runs (ROS on-set callback)
    low_open: bool = False            # lower bound exclusive
    items: str = ""                   # "int" | "float": a comma-separated list of numbers
    item_low: float | None = None     # inclusive bounds of every item of a list parameter
    item_high: float | None = None

    def range_text(self) -> str:
        if self.choices:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        if self.items:
            kind = "integers" if self.items == "int" else "numbers"
            return (f"comma-separated {kind} in {self.item_spec().range_text()} "
                    "(empty: unset)")
        if self.low is None and self.high is None:
            return "any"
        lo = "-inf" if self.low is None else _fmt(self.low)
        hi = "inf" if self.high is None else _fmt(self.high)
        return f"{'(' if self.low_open else '['}{lo}, {hi}]"

    def item_spec(self) -> "Spec":
        """The spec of one item of a list parameter (its bounds as a number's)."""
        return Spec(self.symbol, self.description, self.unit, low=self.item_low,
                    high=self.item_high)


@dataclass(frozen=True)
class Field:
    """One schema field declared by a model part: ``name``, its ``default`` (whose type is the
    field's type: int, float or str) and its :class:`Spec`."""

    name: str
    default: Any
    spec: Spec


def parse_list(key: str, text: str, items: str) -> tuple:
    """The numbers of a list parameter's string (``"1, 2,3"`` or ``"[1, 2, 3]"``)."""
    body = text.strip()
    if body.startswith("[") and body.endswith("]"):
        body = body[1:-1]
    out = []
    for part in (s.strip() for s in body.split(",")):
        if not part:
            continue
        try:
            v = float(part)
        except ValueError:
            raise ParameterError(f"parameter '{key}' item {part!r} is not a number") from None
        if items == "int":
            if not math.isfinite(v) or v != int(v):
                raise ParameterError(f"parameter '{key}' item {part!r} is not an integer")
            v = int(v)
        out.append(v)
    return tuple(out)


def format_list(values, items: str) -> str:
    """Canonical string of a list parameter (what SimParams stores and the provenance shows)."""
    conv: Callable[[Any], str] = (lambda v: str(int(v))) if items == "int" else \
        (lambda v: repr(float(v)))
    return ",".join(conv(v) for v in values)
