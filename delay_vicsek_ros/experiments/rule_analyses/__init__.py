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

Every module of this package is imported on first use and registers its entries in the
registries of :mod:`.registry` (:data:`~.registry.ANALYSES`, :data:`~.registry.CROSS_TABLES`,
each an :class:`~..registry.Registry`, the mechanism of the figures and studies): the paper's
rules in :mod:`.paper`, ``pulse`` in :mod:`.pulse`. The engine stays free of analysis code: a
rule (``engine/rules/<name>.py``) and its offline analysis (``experiments/rule_analyses/
<name>.py``) are two modules, the second optional.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from ..claims import pm
from .registry import ANALYSES, CROSS_TABLES, CrossTable, GroupContext, RuleAnalysis, write_csv

__all__ = ["GroupContext", "ANALYSES", "CROSS_TABLES", "analysis_for", "cross_tables",
           "generic_analysis", "describe_generic", "write_csv"]


def analysis_for(rule: str) -> RuleAnalysis | None:
    """The registered reduction of ``rule`` (None: the generic one applies)."""
    return ANALYSES.get(rule, None)


def cross_tables() -> tuple[CrossTable, ...]:
    return CROSS_TABLES.values()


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
