"""The offline analysis of each leader rule, one registered object per rule
(``delay-vicsek analyze``, :mod:`..offline`; docs/reproduction.md).

:mod:`..offline` groups bags into ensembles and gives every group the generic reduction (Φ(t)
averaged over runs, ``phi.csv``, ``polarization.png``, the decay time Φ = 1/e). What follows
depends on the group's ``leader_rule`` and is looked up here:

* a :class:`RuleAnalysis` registered for the rule: its ``analyse`` computes the group's result
  from the runs' summaries (:class:`~..summaries.RunSummarizer` output) and writes its files;
  the result goes into ``summary.json`` under ``key``; ``describe`` gives the tail of the
  group's line of the text report;
* no reduction registered (and the rule is not ``none``): :func:`generic_analysis` — κ(t) of
  the mean heading after t_I, under the key ``generic`` — and the report says so.

A :class:`CrossTable` reduces the results of all groups into one table of the whole analysis
(``response.csv``: ⟨κ⟩ vs σ; ``relaxation.csv``: t_R vs τ); its value goes into ``summary.json``
under its ``name`` (in registration order).

Every module of this package is imported on first use and registers its entries: the paper's
rules in :mod:`.paper`, ``pulse`` in :mod:`.pulse`. The engine stays free of analysis code: a
rule (``engine/rules/<name>.py``) and its offline analysis (``experiments/rule_analyses/
<name>.py``) are two modules, the second optional.
"""
from __future__ import annotations

import csv
import importlib
import os
import pkgutil
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Sequence

import numpy as np

from ..claims import dumps, pm

__all__ = ["RuleAnalysis", "CrossTable", "GroupContext", "ANALYSES", "CROSS_TABLES",
           "register", "register_cross", "analysis_for", "cross_tables", "generic_analysis",
           "describe_generic", "write_csv", "dump_json"]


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


ANALYSES: dict[str, RuleAnalysis] = {}
CROSS_TABLES: dict[str, CrossTable] = {}
_LOADED: list[bool] = []


def register(entry: RuleAnalysis) -> RuleAnalysis:
    if entry.rule in ANALYSES:
        raise ValueError(f"an offline analysis of leader rule {entry.rule!r} is registered twice")
    if entry.key in {e.key for e in ANALYSES.values()} | {"generic"}:
        raise ValueError(f"offline analysis of {entry.rule!r}: result key {entry.key!r} is "
                         "taken")
    ANALYSES[entry.rule] = entry
    return entry


def register_cross(table: CrossTable) -> CrossTable:
    if table.name in CROSS_TABLES or table.name == "groups":
        raise ValueError(f"cross-group table {table.name!r} is registered twice")
    CROSS_TABLES[table.name] = table
    return table


def _load() -> None:
    if _LOADED:
        return
    _LOADED.append(True)
    for name in sorted(m.name for m in pkgutil.iter_modules(__path__)):
        importlib.import_module(f"{__name__}.{name}")


def analysis_for(rule: str) -> RuleAnalysis | None:
    """The registered reduction of ``rule`` (None: the generic one applies)."""
    _load()
    return ANALYSES.get(rule)


def cross_tables() -> tuple[CrossTable, ...]:
    _load()
    return tuple(CROSS_TABLES.values())


# ----------------------------------------------------------------- the generic reduction
def generic_analysis(ctx: GroupContext) -> dict:
    """κ(t) = Φ̄(t−1) × Φ̄(t) (Eq. 16) of every run at frames after t_I (``leader_start``),
    from the summaries' mean headings: ⟨κ⟩ ± SEM over runs (batch means for one run) and
    Var κ (``analysis.curvature_stats``). Written to ``generic.json``."""
    from ...analysis import AnalysisError, curvature_stats
    from ..ensemble import stack

    start = int(ctx.params.leader_start)
    out: dict[str, Any] = {"rule": ctx.params.leader_rule, "transient": start}
    nan = float("nan")
    try:
        ms = stack(ctx.runs, "mean_steps")[0]
        mh = stack(ctx.runs, "mean_heading")                      # (R, T, 2)
        kappa = mh[:, :-1, 0] * mh[:, 1:, 1] - mh[:, :-1, 1] * mh[:, 1:, 0]
        keep = np.diff(ms) > 0
        cs = curvature_stats(kappa[:, keep], transient=start, steps=ms[1:][keep])
        out.update(mean=cs.mean, mean_err=cs.mean_error, var=cs.var, var_err=cs.var_error,
                   n_samples=cs.n)
    except (AnalysisError, KeyError, ValueError) as exc:    # too few frames after t_I
        out.update(mean=nan, mean_err=nan, var=nan, var_err=nan, n_samples=0,
                   reason=str(exc))
    ctx.dump("generic.json", out)
    return out


def describe_generic(res: dict, params: dict) -> str:
    return (f"; no offline analysis registered for rule {res['rule']!r}: the generic one, "
            f"⟨κ⟩ = {pm(res['mean'], res['mean_err'])}, Var κ = "
            f"{pm(res['var'], res['var_err'])} (t ≥ t_I = {res['transient']})")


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
