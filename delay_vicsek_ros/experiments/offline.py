"""``delay-vicsek analyze``: offline analysis of recorded bags (no ROS graph).

Each bag is one realization. Bags are opened through ``msg_tools`` (message counts checked against
``metadata.yaml``), their parameters come from the provenance JSON, and each is reduced by the
same :class:`~.summaries.RunSummarizer` the experiments use. Bags whose parameters agree except
for the seed form an ensemble (a *group*):

* every group: Φ(t) averaged over runs (``phi.csv``, ``polarization.png``), decay time Φ = 1/e;
* then the offline analysis registered for the group's leader rule
  (:mod:`.rule_analyses`: kick, bias, hold, turn in :mod:`.rule_analyses.paper`, pulse in
  :mod:`.rule_analyses.pulse`), or, for a rule without one, the generic κ(t) statistics
  (``generic.json``; the report line says so).

Across groups: the registered cross-group tables (⟨κ⟩ vs σ per delay with the response slope α,
``response.csv``; t_R vs τ, ``relaxation.csv``). ``summary.json`` collects everything; a short
text summary goes to stdout.
"""
from __future__ import annotations

import math
import os
from typing import Any, Sequence

from ..errors import UserError
from .claims import dumps, pm
from .ensemble import EnsembleError, decay_analysis, polarization_curve
from .rule_analyses import (GroupContext, analysis_for, cross_tables, describe_generic,
                            generic_analysis, write_csv)
from .summaries import (BagRun, RunSummarizer, Segment, bag_frames, read_bag_run,
                        run_segments, summarize)

__all__ = ["analyze", "AnalyzeError", "group_key"]


class AnalyzeError(UserError):
    """Bags that cannot be analysed together (e.g. none given, mixed N in one group)."""


def group_key(params) -> tuple:
    d = params.to_dict()
    d.pop("seed")
    return tuple(sorted(d.items()))


def _group_name(p) -> str:
    parts = [p.leader_rule, f"N{p.n_particles}", f"tau{p.delay}", f"v{p.speed:g}",
             f"eta{p.noise:g}"]
    if p.leader_rule != "none":
        parts.append(f"phi{p.turn_angle:g}")
    from ..engine.composed import PAPER_PATH   # a model variant names its parts

    parts += [f"{getattr(p, k)}" for k, v in PAPER_PATH.items() if getattr(p, k) != v]
    return "_".join(parts)


def analyze(bags: Sequence[str], out: str | None = None, *, window: int | None = None,
            plots: bool = True, log=print) -> dict:
    """Analyse bags (each a realization); write tables/plots to ``out`` (None: nothing written).

    ``window``: the ⟨·⟩_nn window (default N_runs of the group, the paper's choice).
    Returns the summary dict (what ``summary.json`` holds).
    """
    if not bags:
        raise AnalyzeError("no bag given")
    if out is not None and os.path.exists(out) and not os.path.isdir(out):
        raise AnalyzeError(f"output directory --out {out!r} exists and is not a directory; "
                           "choose another path")
    try:
        return _analyze(bags, out, window, plots, log)
    except OSError as exc:
        if out is None:
            raise
        where = f" ({exc.filename})" if exc.filename else ""
        raise AnalyzeError(f"cannot write the analysis into --out {out!r}: "
                           f"{exc.strerror or exc}{where}; the bags are unchanged") from None


def _change_text(seg: Segment, previous: Segment) -> str:
    return ", ".join(f"{c.key} {getattr(previous.params, c.key):g} -> {c.value:g}"
                     for c in seg.changes)


def _bag_segments(path: str, log) -> tuple[BagRun, list[tuple[Segment, dict]]]:
    """The bag's segments of constant parameters with their summaries (a run without live
    changes: one segment, the whole run). Every frame goes to the segment holding its step."""
    import bisect

    run = read_bag_run(path)
    segments = run_segments(run)
    if len(segments) == 1:
        return run, [(segments[0], summarize(run.params, run.leaders, bag_frames(run)))]
    starts = [s.first_step for s in segments]
    parts = [RunSummarizer(s.params, run.leaders, partial=True) for s in segments]
    fed = [0] * len(segments)
    for step, pos, head in bag_frames(run):
        k = bisect.bisect_right(starts, step) - 1
        parts[k].add(step, pos, head)
        fed[k] += 1
    texts = [f"{_change_text(s, segments[s.index - 1])} from step {s.first_step}"
             for s in segments[1:]]
    log(f"note: bag '{path}' records live parameter changes ({'; '.join(texts)}; flock/status "
        f"events): analysed as {len(segments)} segments of constant parameters, each labelled "
        "by its own values; no statistic pools across a change")
    out = []
    for seg, summ, n in zip(segments, parts, fed):
        if n == 0:
            log(f"note: bag '{path}': no frame after the change at step {seg.first_step} "
                f"({_change_text(seg, segments[seg.index - 1])}): nothing to analyse there")
            continue
        out.append((seg, summ.result()))
    return run, out


def _analyze(bags, out, window, plots, log) -> dict:
    groups: dict[tuple, dict] = {}
    for path in bags:
        run, pieces = _bag_segments(path, log)
        segmented = len(pieces) > 1 or pieces[0][0].changes
        for seg, summ in pieces:
            first, last = seg.first_step, int(summ["steps"][-1])
            span = (first, last) if segmented else None
            g = groups.setdefault(group_key(seg.params) + (("segment", span),),
                                  {"params": seg.params, "runs": [], "bags": [], "seeds": [],
                                   "segment": span})
            if seg.params.seed in g["seeds"]:
                raise AnalyzeError(f"bag '{path}' repeats seed {seg.params.seed} of bag "
                                   f"'{g['bags'][g['seeds'].index(seg.params.seed)]}': the "
                                   "runs of an ensemble must be independent realizations")
            g["runs"].append(summ)
            g["bags"].append(os.fspath(path))
            g["seeds"].append(seg.params.seed)
        if run.provenance.get("interrupted_at_step") is not None:
            log(f"note: bag '{path}' was interrupted at step "
                f"{run.provenance['interrupted_at_step']}")
    names: dict[str, int] = {}
    report: dict[str, Any] = {"groups": []}
    for g in groups.values():
        name = _group_name(g["params"])
        if g["segment"] is not None:
            name += f"_steps{g['segment'][0]}-{g['segment'][1]}"
        names[name] = names.get(name, 0) + 1
        if names[name] > 1:
            name += f"_{names[name]}"
        gdir = os.path.join(out, name) if out is not None else None
        if gdir is not None:
            os.makedirs(gdir, exist_ok=True)
        res = _analyze_group(g, gdir, window, plots)
        res["name"] = name
        report["groups"].append(res)
        log(_describe(res))
    tables = cross_tables()
    for t in tables:
        report[t.name] = t.collect([g for g in report["groups"] if g.get("not_analysed") is None])
    if out is not None:
        os.makedirs(out, exist_ok=True)
        for t in tables:
            if report[t.name]:
                t.write(out, report[t.name])
        with open(os.path.join(out, "summary.json"), "w", encoding="utf-8") as fh:
            fh.write(dumps(report))
        log(f"tables and plots: {os.path.abspath(out)}")
    return report


def _too_short(p, runs: list) -> str | None:
    """Why the leader rule's analysis cannot run on these runs (None: it can): a segment whose
    summary could not hold the rule's part (:func:`_bag_segments`), a bias run with fewer than
    2 κ samples after t_I."""
    for r in runs:
        if "not_analysed" in r:
            return r["not_analysed"]
    if p.leader_rule == "bias" and min(len(r["kappa"]) for r in runs) < 2:
        last = min(int(r["steps"][-1]) for r in runs)
        return (f"κ statistics: fewer than 2 frames after t_I = {p.leader_start} (the run ends "
                f"at step {last})")
    return None


def _analyze_group(g: dict, gdir: str | None, window: int | None, plots: bool) -> dict:
    p, runs = g["params"], g["runs"]
    res: dict[str, Any] = {"params": p.to_dict(), "seeds": g["seeds"], "bags": g["bags"],
                           "runs": len(runs), "rule": p.leader_rule}
    if g.get("segment") is not None:
        res["segment"] = {"first_step": g["segment"][0], "last_step": g["segment"][1]}
    try:
        curve = polarization_curve(runs)
    except EnsembleError as exc:
        raise AnalyzeError(f"bags {g['bags']}: {exc}") from None
    res["phi_final"] = float(curve["mean"][-1])
    res["phi_final_err"] = float(curve["sem"][-1])
    dec = decay_analysis(runs, n_boot=100)
    res["decay_time"], res["decay_time_err"] = dec["decay_time"], dec["decay_time_err"]
    if gdir is not None:
        write_csv(os.path.join(gdir, "phi.csv"), ["step", "phi_mean", "phi_sem", "runs"],
                  ((int(s), m, e, len(runs)) for s, m, e in
                   zip(curve["steps"], curve["mean"], curve["sem"])))
        if plots:
            _plot_phi(curve, os.path.join(gdir, "polarization.png"), p)
    if p.leader_rule != "none":
        why = _too_short(p, runs)
        if why is not None:
            res["not_analysed"] = why
            return res
        ctx = GroupContext(runs, p, window, gdir, plots)
        entry = analysis_for(p.leader_rule)
        if entry is not None:
            res[entry.key] = entry.analyse(ctx)
        else:
            res["generic"] = generic_analysis(ctx)
    return res


def _describe(res: dict) -> str:
    p = res["params"]
    head = (f"{res['name']}: {res['runs']} run(s), seeds {res['seeds'][:5]}"
            f"{'...' if len(res['seeds']) > 5 else ''}; Φ(end) = "
            f"{pm(res['phi_final'], res['phi_final_err'])}")
    entry = analysis_for(res["rule"])
    if res.get("not_analysed"):
        head += f"; {res['not_analysed']}: Φ and the decay time only"
    elif entry is not None:
        head += entry.describe(res[entry.key], p)
    elif "generic" in res:
        head += describe_generic(res["generic"], p)
    if math.isfinite(res["decay_time"]):
        head += f"; decay time (Φ = 1/e) {pm(res['decay_time'], res['decay_time_err'])}"
    return head


# ------------------------------------------------------------------------- plots
def _plot_phi(curve, path, p) -> None:
    from .plotting import panels, save

    fig, (ax,) = panels(1, 1, width=5, height=3.4)
    ax.plot(curve["steps"], curve["mean"], lw=1.1)
    if curve["runs"].shape[0] > 1:
        ax.fill_between(curve["steps"], curve["mean"] - curve["sem"],
                        curve["mean"] + curve["sem"], alpha=0.3)
    ax.set_xlabel("step")
    ax.set_ylabel("Φ(t)")
    ax.set_title(f"{p.leader_rule}, τ = {p.delay}, {curve['runs'].shape[0]} run(s)", fontsize=9)
    save(fig, path)
