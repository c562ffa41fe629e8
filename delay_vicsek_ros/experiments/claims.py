"""The results table: each quantitative statement of the paper beside the value measured here.

A :class:`Claim` row holds the statement (short quote or paraphrase), the paper's value, the
measured value with its error bar (from independent realizations), a verdict and a note saying
which reading of an ambiguous definition was used. Verdicts:

* ``agrees`` — within the stated tolerance (and within 2 error bars where a number is compared);
* ``disagrees`` — outside it; the note says by how much;
* ``partly`` — holds for some of the cases the statement covers, not all (the note says which);
* ``reading`` — the answer depends on how an ambiguous definition is read: both are shown;
* ``info`` — a number the paper does not state, reported for completeness.

The studies of the paper's open questions (``explore``) use their own three verdicts,
:data:`STUDY_VERDICTS` — ``supported``, ``not supported``, ``inconclusive`` — each given by the
``criterion`` the study's code states before any run.
"""
from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from typing import Any, Iterable, Sequence

import numpy as np

__all__ = ["Claim", "STUDY_VERDICTS", "fmt", "pm", "close", "verdict_close", "verdict_bool",
           "render_markdown", "to_jsonable"]

VERDICTS = ("agrees", "disagrees", "partly", "reading", "info")
#: the verdicts of an open question (``explore``): its criterion is fixed in the study's code
STUDY_VERDICTS = ("supported", "not supported", "inconclusive")


@dataclass
class Claim:
    claim: str
    paper: str
    measured: str
    verdict: str
    note: str = ""
    values: dict = field(default_factory=dict)
    criterion: str = ""     # studies: the rule that gives the verdict, written before the runs

    def __post_init__(self) -> None:
        if self.verdict not in VERDICTS + STUDY_VERDICTS:
            raise ValueError(f"verdict {self.verdict!r} is not one of "
                             f"{VERDICTS + STUDY_VERDICTS}")


def fmt(x: Any, digits: int = 3) -> str:
    """Compact number: 3 significant digits, scientific for very small/large values."""
    try:
        x = float(x)
    except (TypeError, ValueError):
        return str(x)
    if math.isnan(x):
        return "n/a"
    if math.isinf(x):
        return "∞" if x > 0 else "−∞"
    if x == 0:
        return "0"
    a = abs(x)
    if a < 1e-3 or a >= 1e5:
        m, e = f"{x:.{digits - 1}e}".split("e")
        return f"{m}·10^{int(e)}"
    return f"{x:.{digits}g}"


def pm(value: Any, error: Any, digits: int = 3) -> str:
    """'v ± e' (or just 'v' when the error is NaN/None)."""
    try:
        e = float(error)
    except (TypeError, ValueError):
        e = math.nan
    if math.isnan(e):
        return fmt(value, digits)
    return f"{fmt(value, digits)} ± {fmt(e, 2)}"


def close(measured: float, expected: float, error: float = math.nan, rel: float = 0.1,
          abs_tol: float = 0.0) -> bool:
    """|m − e| ≤ max(rel·|e|, abs_tol, 2·error)."""
    if not (math.isfinite(measured) and math.isfinite(expected)):
        return False
    tol = max(rel * abs(expected), abs_tol, 2 * error if math.isfinite(error) else 0.0)
    return abs(measured - expected) <= tol


def verdict_close(measured: float, expected: float, error: float = math.nan, rel: float = 0.1,
                  abs_tol: float = 0.0) -> str:
    return "agrees" if close(measured, expected, error, rel, abs_tol) else "disagrees"


def verdict_bool(flags: Sequence[bool] | bool) -> str:
    """All true: agrees; none: disagrees; some: partly."""
    f = [bool(x) for x in (flags if isinstance(flags, (list, tuple, np.ndarray)) else [flags])]
    if all(f):
        return "agrees"
    return "partly" if any(f) else "disagrees"


def _cell(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


_MARKS = {"agrees": "✅ agrees", "disagrees": "❌ disagrees", "partly": "⚠️ partly",
          "reading": "🔀 reading-dependent", "info": "ℹ️ info", "supported": "✅ supported",
          "not supported": "❌ not supported", "inconclusive": "❔ inconclusive"}


def render_markdown(claims: Iterable[Claim], *, criterion: bool = False) -> str:
    """The claims table; ``criterion=True`` (studies) adds the verdict's criterion column and
    calls the columns question / expectation."""
    if criterion:
        rows = ["| # | question | expectation (quoted) | measured here | verdict | criterion "
                "(fixed before the runs) | note |", "|---|---|---|---|---|---|---|"]
        for i, c in enumerate(claims, 1):
            rows.append(f"| {i} | {_cell(c.claim)} | {_cell(c.paper)} | {_cell(c.measured)} | "
                        f"{_MARKS[c.verdict]} | {_cell(c.criterion)} | {_cell(c.note)} |")
        return "\n".join(rows)
    rows = ["| # | paper says | paper value | measured here | verdict | reading / note |",
            "|---|---|---|---|---|---|"]
    for i, c in enumerate(claims, 1):
        rows.append(f"| {i} | {_cell(c.claim)} | {_cell(c.paper)} | {_cell(c.measured)} | "
                    f"{_MARKS[c.verdict]} | {_cell(c.note)} |")
    return "\n".join(rows)


def to_jsonable(obj: Any) -> Any:
    """numpy -> plain Python (NaN -> None), recursively."""
    if isinstance(obj, Claim):
        return to_jsonable(asdict(obj))
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        x = float(obj)
        return x if math.isfinite(x) else None
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    return obj


def dumps(obj: Any) -> str:
    return json.dumps(to_jsonable(obj), indent=1, ensure_ascii=False)
