"""``reproduce``: run, analyse, plot and tabulate figures of the paper; write REPRODUCTION.md.

For every figure: ``<out>/<label>.png`` (the figure), ``<label>.md`` (the table of claims),
``<label>.json`` (the same, machine-readable, with the configuration, run counts and timings).
``<out>/REPRODUCTION.md`` is rebuilt from every ``<label>.json`` found in ``<out>`` after each
call, so it always shows what is on disk (and says which size each figure was run at).

``out`` defaults to ``runs/reproduce`` under the working directory (ignored by git). The
committed, full-statistics ``figures/`` and ``REPRODUCTION.md`` of a source checkout are
rewritten only on request (:func:`committed_outputs`, ``--update-committed``).
"""
from __future__ import annotations

import json
import os
import platform
import time
from dataclasses import dataclass
from typing import Any, Iterable, Mapping

from ..errors import UserError
from .cache import (DEFAULT_CACHE_DIR, MemoryCache, ResultCache, code_version,
                    current_code_version)
from .claims import Claim, dumps, render_markdown, to_jsonable
from .figures import LABELS, SIZES, get
from .executors import Executor
from .registry import Definition
from .runner import RunStats, run_tasks

__all__ = ["reproduce", "reproduce_figure", "run_definition", "write_outputs", "write_report",
           "ReproduceError", "FigureOutput", "DefinitionRun", "DEFAULT_OUT", "default_report",
           "committed_outputs"]

#: where ``reproduce`` writes by default (under the working directory; ``/runs/`` is ignored)
DEFAULT_OUT = os.path.join("runs", "reproduce")


class ReproduceError(UserError):
    """Bad figure label, size or job count."""


class FigureOutput(dict):
    """What :func:`reproduce_figure` returns: label, result, claims, paths, timings."""


@dataclass(frozen=True)
class DefinitionRun:
    """What :func:`run_definition` returns: the size configuration used (with the overrides and
    ``_jobs``), the result of ``compute``, the claims, the run counts, the seconds spent
    simulating and analysing, and ``t0`` (``time.perf_counter()`` at the start)."""

    config: dict
    result: Any
    claims: list[Claim]
    stats: RunStats
    simulate: float
    analyse: float
    t0: float


def check_request(labels: Iterable[str], size: str, jobs: int, *, known: Iterable[str],
                  sizes: Iterable[str], error: type[ValueError], what: str) -> list[str]:
    """The labels of a ``reproduce``/``explore`` request, after checking the size, the job count
    and every label against ``known`` (raising ``error`` naming the bad value)."""
    labels, known, sizes = list(labels), tuple(known), tuple(sizes)
    if size not in sizes:
        raise error(f"size {size!r} is not valid: expected one of {', '.join(sizes)}")
    if isinstance(jobs, bool) or not isinstance(jobs, int) or not 1 <= jobs <= 1024:
        raise error(f"jobs = {jobs!r} is out of range: valid range [1, 1024]")
    bad = [x for x in labels if x not in known]
    if bad:
        raise error(f"unknown {what} {bad[0]!r}: expected one of {', '.join(known)} or 'all'")
    return labels


def default_report(out: str) -> str:
    """Where the report of the output directory ``out`` goes: ``out/REPRODUCTION.md``."""
    return os.path.join(os.path.abspath(out), "REPRODUCTION.md")


def committed_outputs(subdir: str, report: str, size: str, *,
                      error: type[ValueError]) -> tuple[str, str]:
    """``(ROOT/subdir, ROOT/report)`` of the source checkout this package runs from: the
    committed results that only ``--update-committed`` rewrites, and only at ``--full`` (they
    hold the full statistics). Raises ``error`` for another size or an install that is not a
    source checkout."""
    if size != "full":
        raise error(f"--update-committed rewrites the committed full-statistics {report} and "
                    f"{subdir}/: it needs --full (got the size {size!r}); without "
                    "--update-committed the results go to --out")
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    if not (os.path.isfile(os.path.join(root, report))
            and os.path.isdir(os.path.join(root, subdir))):
        raise error(f"--update-committed needs a source checkout (a git clone, installed "
                    f"editable): there is no {report} beside the package in {root}")
    return os.path.join(root, subdir), os.path.join(root, report)


def _check(labels: Iterable[str], size: str, jobs: int) -> list[str]:
    return check_request(labels, size, jobs, known=LABELS, sizes=SIZES, error=ReproduceError,
                         what="figure")


def result_store(cache) -> ResultCache | MemoryCache:
    """The store realizations go to: ``cache`` itself, a :class:`ResultCache` at a path, or a
    :class:`MemoryCache` for None/False."""
    if cache is None or cache is False:
        return MemoryCache()
    if isinstance(cache, (ResultCache, MemoryCache)):
        return cache
    return ResultCache(cache if cache is not True else DEFAULT_CACHE_DIR)


def _check_memory(tasks: list, jobs: int) -> None:
    """Refuse (one line, before anything runs) when ``jobs`` workers running the largest task
    at once would need more memory than the machine has available."""
    from ..engine.memory import check_run_memory, estimate_run_memory

    if tasks:
        big = max(tasks, key=lambda t: estimate_run_memory(t.params, record=False).total)
        check_run_memory(big.params, record=False, copies=min(jobs, len(tasks)))


def run_definition(defn: Definition, size: str, *, jobs: int = 1, cache=None, quiet: bool = True,
                   overrides: Mapping | None = None, desc: str | None = None,
                   executor: Executor | None = None) -> DefinitionRun:
    """The driver shared by ``reproduce`` and ``explore``: tasks -> (cached) realizations ->
    result -> claims, for any :class:`~.registry.Definition` (a :class:`~.figures.FigureDef`
    or a :class:`~.studies.StudyDef`).

    This is the one place that calls :func:`~.runner.run_tasks` for both commands, and so the
    one place the executor is passed on.
    """
    cfg = dict(defn.sizes[size]) | dict(overrides or {}) | {"_jobs": jobs}
    store = result_store(cache)
    stats = RunStats()
    t0 = time.perf_counter()
    named = defn.tasks(cfg)
    _check_memory(list(named.values()), jobs)
    results = run_tasks(named.values(), jobs=jobs, cache=store, quiet=quiet,
                        desc=desc or getattr(defn, "label", "runs"), stats=stats,
                        executor=executor)
    runs = {name: results[task.key] for name, task in named.items()}
    t1 = time.perf_counter()
    result = defn.compute(cfg, runs)
    claims: list[Claim] = defn.claims(cfg, result)
    t2 = time.perf_counter()
    return DefinitionRun(cfg, result, claims, stats, t1 - t0, t2 - t1, t0)


def reproduce_figure(label: str, size: str = "quick", *, jobs: int = 1, out: str | None = None,
                     cache=None, quiet: bool = True, plot: bool = True,
                     overrides: Mapping | None = None,
                     executor: Executor | None = None) -> FigureOutput:
    """Run one figure: tasks -> (cached) realizations -> result -> claims (+ PNG/MD/JSON).

    ``out`` None: nothing is written. ``cache``: a directory, ``ResultCache``/``MemoryCache``
    object, or None (in memory). ``overrides``: replace entries of the size configuration.
    ``executor``: where the realizations run (:mod:`.executors`; default ``jobs`` local
    processes).
    """
    _check([label], size, jobs)
    fig = get(label)
    done = run_definition(fig, size, jobs=jobs, cache=cache, quiet=quiet, overrides=overrides,
                          desc=label, executor=executor)
    paths = {} if out is None else write_outputs(
        fig, label, size, done, out, plot=plot, jobs=jobs, executor=executor,
        markdown=_figure_markdown)
    return FigureOutput(label=label, config=done.config, result=done.result,
                        claims=done.claims, paths=paths, stats=done.stats.as_dict(),
                        seconds=time.perf_counter() - done.t0)


def write_outputs(defn: Definition, label: str, size: str, done: DefinitionRun, out: str, *,
                  plot: bool, jobs: int, executor: Executor | None, markdown) -> dict:
    """The files of a finished :func:`run_definition` (a figure or a study) in ``out``:
    ``<label>.png`` (``defn.plot``, if ``plot``), ``<label>.json`` (``defn.identity()`` — what
    the definition is — then the size, configuration, readings, claims, run counts, timings, code
    version, executor and machine) and ``<label>.md`` (``markdown(doc, image)``). Returns
    their paths by extension."""
    cfg, result, claims, stats = done.config, done.result, done.claims, done.stats
    t0 = done.t0
    t2 = t0 + done.simulate + done.analyse
    os.makedirs(out, exist_ok=True)
    paths = {}
    if plot:
        paths["png"] = defn.plot(cfg, result, os.path.join(out, f"{label}.png"))
    t3 = time.perf_counter()
    doc = to_jsonable({
        "label": label, **defn.identity(), "size": size,
        "config": {k: v for k, v in cfg.items() if not k.startswith("_")},
        "readings": list(defn.readings), "claims": claims, "runs": stats.as_dict(),
        "seconds": {"simulate": round(done.simulate, 2), "analyse": round(done.analyse, 2),
                    "plot": round(t3 - t2, 2), "total": round(t3 - t0, 2)},
        "jobs": jobs, "code_version": code_version(),
        "executor": (executor.describe() if executor is not None
                     else {"executor": "local", "jobs": jobs}),
        "code_version_now": current_code_version(),
        "machine": {"cpus": os.cpu_count(), "python": platform.python_version()},
    })
    for ext, text in (("json", dumps(doc)),
                      ("md", markdown(doc, f"{label}.png" if plot else None))):
        paths[ext] = os.path.join(out, f"{label}.{ext}")
        with open(paths[ext], "w", encoding="utf-8") as fh:
            fh.write(text)
    return paths


def reproduce(labels: Iterable[str] | str, size: str = "quick", *, jobs: int = 1,
              out: str | None = DEFAULT_OUT, cache=None, quiet: bool = True,
              report: str | None = None, executor: Executor | None = None
              ) -> list[FigureOutput]:
    """Reproduce several figures (``"all"``: every label) one after the other, then rebuild the
    report (default ``out/REPRODUCTION.md``). Realizations shared between figures are computed
    once (same cache)."""
    if isinstance(labels, str):
        labels = list(LABELS) if labels == "all" else [labels]
    labels = _check(labels, size, jobs)
    store = result_store(cache)
    outs = [reproduce_figure(x, size, jobs=jobs, out=out, cache=store, quiet=quiet,
                             executor=executor) for x in labels]
    if out is not None:
        write_report(out, report)
    return outs


# ------------------------------------------------------------------------- Markdown
_VERDICT_ORDER = ("disagrees", "partly", "reading", "agrees", "info")


def _figure_markdown(doc: Mapping, image: str | None, level: str = "##",
                     image_prefix: str = "") -> str:
    lines = [f"{level} {doc['label']} — {doc['paper']}: {doc['title']}", ""]
    if image:
        lines += [f"![{doc['label']}]({image_prefix}{image})", ""]
    runs, secs = doc["runs"], doc["seconds"]
    lines.append(f"Size **{doc['size']}**; {runs['realizations']} realizations "
                 f"({runs['computed']} computed, {runs['cached']} from the cache), "
                 f"{secs['total']} s with {doc['jobs']} job(s); realizations of code "
                 f"{doc['code_version']}"
                 + (f" (re-analysed with code {doc['code_version_now']})"
                    if doc.get("code_version_now", doc["code_version"]) != doc["code_version"]
                    else "") + ".")
    if doc.get("readings"):
        lines += ["", "Readings used: " + " ".join(doc["readings"])]
    lines += ["", render_markdown(Claim(**c) for c in doc["claims"]), ""]
    return "\n".join(lines)


def write_report(out: str, report: str | None = None) -> str:
    """Rebuild the report (default ``out/REPRODUCTION.md``) from the ``<label>.json`` files in
    ``out``."""
    report = report or default_report(out)
    prefix = os.path.relpath(os.path.abspath(out), os.path.dirname(os.path.abspath(report)))
    prefix = "" if prefix == "." else prefix.replace(os.sep, "/") + "/"
    docs = []
    for label in LABELS:
        path = os.path.join(out, f"{label}.json")
        if os.path.isfile(path):
            with open(path, encoding="utf-8") as fh:
                docs.append(json.load(fh))
    lines = ["# Reproduction of Geiß, Kroy & Holubec, *Signal propagation and linear response in "
             "the delay Vicsek model*", "",
             "This file is written by `delay-vicsek reproduce` from the tables in "
             f"`{prefix or './'}` (every call rebuilds it from whatever figures are there). Each "
             "table puts every quantitative statement of the paper about a figure beside the "
             "value measured with this package. Error bars are standard errors over independent "
             "realizations (a bootstrap over runs for quantities defined on run averages: t_R, "
             "decay time, dispersion slopes).", "",
             "```bash",
             "delay-vicsek reproduce all --quick            # every figure, minutes -> "
             "runs/reproduce/",
             "delay-vicsek reproduce LinearResp --full      # the paper's statistics",
             "delay-vicsek reproduce Dispersion --full --update-committed   # rewrite this file "
             "and figures/",
             "```", "",
             "Sizes: `--quick` (few realizations, for a look) and `--full` (the paper's "
             "statistics: 10 realizations for LinearResp, 10² / 10³ runs elsewhere). Runs go to "
             "worker processes (`--jobs`, default all CPUs); every finished realization is cached "
             "(`--cache`, default `.cache/delay_vicsek_ros`, keyed by parameters, seed and code "
             "version), so an interrupted run resumes and figures that share runs compute them "
             "once. The *size* column says how each figure below was produced.", ""]
    lines += ["| figure | paper | size | realizations | last call [s] | agrees | partly | "
              "disagrees | reading-dependent |", "|---|---|---|---|---|---|---|---|---|"]
    for d in docs:
        v = [c["verdict"] for c in d["claims"]]
        lines.append(f"| [{d['label']}](#{_anchor(d['label'])}) | {d['paper']} | {d['size']} | "
                     f"{d['runs']['realizations']} | {d['seconds']['total']} | "
                     f"{v.count('agrees')} | {v.count('partly')} | {v.count('disagrees')} | "
                     f"{v.count('reading')} |")
    lines.append("")
    bad = [(d["label"], c) for d in docs for c in d["claims"]
           if c["verdict"] in ("disagrees", "partly", "reading")]
    if bad:
        lines += ["## Where this project and the paper part ways", ""]
        for label, c in sorted(bad, key=lambda x: _VERDICT_ORDER.index(x[1]["verdict"])):
            lines.append(f"- **{label}** ({c['verdict']}): {c['claim']} Paper: {c['paper']}. "
                         f"Here: {c['measured']}" + (f" — {c['note']}" if c["note"] else ""))
        lines.append("")
    lines += _conventions()
    for d in docs:
        lines += [f'<a id="{_anchor(d["label"])}"></a>', ""]
        lines.append(_figure_markdown(d, image=f"{d['label']}.png", image_prefix=prefix))
    os.makedirs(os.path.dirname(os.path.abspath(report)), exist_ok=True)
    with open(report, "w", encoding="utf-8") as fh:
        fh.write("\n".join(lines))
    return report


def _anchor(label: str) -> str:
    """The anchor of a figure's section in the report (an ``<a id>`` before its heading)."""
    return label.lower()


def _conventions() -> list[str]:
    return ["## Conventions and readings (everywhere)", "",
            "- Noise: rotation uniform on [−η, η]; Φ = |Σ v_i|/(N v0); headings are unit "
            "vectors; the particle's own velocity is undelayed, the neighbours' positions and "
            "velocities are those of τ steps ago (Eq. 1). History for t < 0: straight motion "
            "along the initial headings.",
            "- Kick and hold act on the heading of step 0; the neighbours see them in their "
            "update τ → τ + 1 (so with τ = 1 information spreads from t = 2, as in Fig. 4).",
            "- Relaxation time t_R (Sec. IV): shown under three readings — *literal* "
            "Φ(t_R) = 0.99 Φ(∞), *recovery* (99 % of the dip recovered, first crossing) and "
            "*recovery_settle* (stays recovered).",
            "- d_i is the distance to the leader at t = 0 (Sec. V), T_i = argmax_t θ̇_i(t); "
            "⟨·⟩_nn is the sliding average over N_runs neighbouring points of the pooled, "
            "distance-sorted data; dispersion slopes and exponents are fitted on "
            "2 R ≤ ⟨d⟩_nn ≤ 8 R (the rim at L_F/2 = 10 R flattens the curves).",
            "- κ(t) = Φ̄(t−1) × Φ̄(t) (Eq. 16) averaged over t ∈ [t_I, t_I + 2·10⁴] (full size); "
            "bias leaders drawn at random from the seed; the biased runs branch off the "
            "unbiased transient (identical to fresh runs).", ""]
