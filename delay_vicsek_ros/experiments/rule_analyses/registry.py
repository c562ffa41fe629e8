"""The definitions of the rule analyses (:class:`RuleAnalysis` per leader rule, :class:`CrossTable`
over all groups), what a reduction gets (:class:`GroupContext`) and their two registries; every
module of :mod:`delay_vicsek_ros.experiments.rule_analyses` registers its entries here at import."""
from __future__ import annotations

import csv
import os
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Sequence

import numpy as np

from ..claims import dumps
from ..registry import Registry

__all__ = ["RuleAnalysis", "CrossTable", "GroupContext", "ANALYSES", "CROSS_TABLES",
           "register", "register_cross", "write_csv", "dump_json"]

@dataclass(frozen=True)
class GroupContext:
    """What a reduction gets for one group (bags whose parameters agree but for the seed).

    ``runs``: the runs' summaries (dicts of arrays, :class:`~..summaries.RunSummarizer`);
    ``params``: the group's :class:`~delay_vicsek_ros.params.SimParams`; ``window``: the
    ⟨·⟩_nn window asked for (None: the paper's choice); ``gdir``: the group's output directory
    (None: write nothing); ``plots``: write PNGs too."""

    runs: Sequence[dict]
    params: Any
    window: int | None
    gdir: str | None
    plots: bool

    def dump(self, name: str, obj: Any) -> None:
        dump_json(self.gdir, name, obj)

    def csv(self, name: str, header: Sequence[str], rows: Iterable[Sequence[Any]]) -> None:
        if self.gdir is not None:
            write_csv(os.path.join(self.gdir, name), header, rows)

    def path(self, name: str) -> str | None:
        return None if self.gdir is None else os.path.join(self.gdir, name)


@dataclass(frozen=True)
class RuleAnalysis:
    """The offline reduction of the groups of one leader rule.

    ``analyse(ctx: GroupContext) -> dict``: the result (stored in the group's entry of
    ``summary.json`` under ``key``), writing its own files into ``ctx.gdir``;
    ``describe(result, params_dict) -> str``: the tail of the group's report line (starting
    with ``"; "``)."""

    rule: str
    key: str
    analyse: Callable[[GroupContext], dict]
    describe: Callable[[dict, dict], str]
    doc: str = ""


@dataclass(frozen=True)
class CrossTable:
    """A table over all groups: ``collect(groups) -> value`` (``groups``: the groups' entries of
    ``summary.json``; an empty value when no group contributes) and ``write(out, value)`` (the
    file(s) in the analysis directory, called only for a non-empty value)."""

    name: str
    collect: Callable[[list], Any]
    write: Callable[[str, Any], None]
    doc: str = ""


#: the reduction of each leader rule, by rule name
ANALYSES: Registry[RuleAnalysis] = Registry(__package__, key="rule")
#: the tables over all groups, by name (in registration order)
CROSS_TABLES: Registry[CrossTable] = Registry(__package__, key="name")


def register(entry: RuleAnalysis) -> RuleAnalysis:
    """Register the reduction of ``entry.rule``; its result key must be free (and not
    ``generic``)."""
    if entry.key in {e.key for e in ANALYSES.registered()} | {"generic"}:
        raise ValueError(f"offline analysis of {entry.rule!r}: result key {entry.key!r} is "
                         "taken")
    return ANALYSES.register(entry)


def register_cross(table: CrossTable) -> CrossTable:
    """Register a table over all groups (its name must not be ``groups``)."""
    if table.name == "groups":
        raise ValueError("cross-group table 'groups': the name is taken (summary.json)")
    return CROSS_TABLES.register(table)


# ----------------------------------------------------------------- files
def write_csv(path: str, header: Sequence[str], rows: Iterable[Sequence[Any]]) -> None:
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for r in rows:
            w.writerow([f"{x:.10g}" if isinstance(x, (float, np.floating)) else x for x in r])


def dump_json(gdir: str | None, name: str, obj: Any) -> None:
    if gdir is not None:
        with open(os.path.join(gdir, name), "w", encoding="utf-8") as fh:
            fh.write(dumps(obj))
