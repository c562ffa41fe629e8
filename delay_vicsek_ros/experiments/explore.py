"""``explore``: the paper's open questions as studies; writes ``<out>/`` and its OUTLOOK.md.

For every study (:mod:`.studies`): ``<out>/<study>.png`` (the figure), ``<study>.md`` (question,
expectation, measurements, verdicts with their criteria), ``<study>.json`` (the same,
machine-readable, with the configuration, run counts, timings and code version).
``<out>/OUTLOOK.md`` is rebuilt from every ``<study>.json`` in ``<out>`` after each call; a study
that has not run is listed as such. ``out`` defaults to ``runs/explore`` (ignored by git); the
committed, full-statistics ``figures/outlook/`` and ``OUTLOOK.md`` of a source checkout are
rewritten only with ``--update-committed`` (and ``--full``).

The driver and the writer are the ones ``reproduce`` uses (:func:`~.reproduce.run_definition`,
:func:`~.reproduce.write_outputs`): same cache, same process pool, same resumability, the same
fields in the JSON (the executor included).
"""
from __future__ import annotations

import json
import os
import sys
import time
from typing import Iterable

from ..errors import UserError
from .claims import Claim, render_markdown
from .studies import NAMES, SIZES, get

__all__ = ["explore", "explore_study", "write_outlook", "ExploreError", "StudyOutput",
           "register"]


class ExploreError(UserError):
    """Bad study name, size or job count."""


class StudyOutput(dict):
    """What :func:`explore_study` returns: label, config, result, claims, paths, run counts,
    timings."""


def _check(labels: Iterable[str], size: str, jobs: int) -> list[str]:
    from .reproduce import check_request

    return check_request(labels, size, jobs, known=NAMES, sizes=SIZES, error=ExploreError,
                         what="study")


def explore_study(label: str, size: str = "quick", *, jobs: int = 1, out: str | None = None,
                  cache=None, quiet: bool = True, plot: bool = True,
                  overrides=None, executor=None) -> StudyOutput:
    """Run one study: tasks -> cached realizations -> result -> claims with verdicts
    (+ PNG/MD/JSON in ``out``)."""
    _check([label], size, jobs)
    study = get(label)
    from .reproduce import run_definition, write_outputs

    done = run_definition(study, size, jobs=jobs, cache=cache, quiet=quiet,
                          overrides=overrides, desc=label, executor=executor)
    paths = {} if out is None else write_outputs(
        study, label, size, done, out, plot=plot, jobs=jobs, executor=executor,
        markdown=_study_markdown)
    return StudyOutput(label=label, config=done.config, result=done.result, claims=done.claims,
                       paths=paths, stats=done.stats.as_dict(),
                       seconds=time.perf_counter() - done.t0)


def explore(labels: Iterable[str] | str, size: str = "quick", *, jobs: int = 1,
            out: str | None = os.path.join("runs", "explore"), cache=None,
            quiet: bool = True, report: str | None = None, executor=None) -> list[StudyOutput]:
    """Run several studies (``"all"``: every one) one after the other, then rebuild OUTLOOK.md
    (default: :func:`default_report`). ``executor``: where realizations run
    (:mod:`.executors`; default the local process pool of ``jobs`` workers)."""
    if isinstance(labels, str):
        labels = list(NAMES) if labels == "all" else [labels]
    labels = _check(labels, size, jobs)
    from .reproduce import result_store

    store = result_store(cache)
    outs = [explore_study(x, size, jobs=jobs, out=out, cache=store, quiet=quiet,
                          executor=executor) for x in labels]
    if out is not None:
        write_outlook(out, report)
    return outs


# ------------------------------------------------------------------------- Markdown
def _study_markdown(doc, image: str | None, level: str = "##", image_prefix: str = "") -> str:
    lines = [f"{level} {doc['number']}. {doc['question']} (`{doc['label']}`)", "",
             f"**Expectation** ({doc['source']}): {doc['expectation']}", ""]
    if doc.get("method"):
        lines += [f"**Method.** {doc['method']}", ""]
    if image:
        lines += [f"![{doc['label']}]({image_prefix}{image})", ""]
    runs, secs = doc["runs"], doc["seconds"]
    lines.append(f"Size **{doc['size']}**; {runs['realizations']} realizations "
                 f"({runs['computed']} computed, {runs['cached']} from the cache), "
                 f"{secs['total']} s with {doc['jobs']} job(s); code {doc['code_version']}.")
    if doc["size"] != "full":
        lines += ["", f"**Provisional** — a `--{doc['size']}` run: the numbers are a first "
                  "look and the verdicts are pending the `--full` run; the criteria are fixed "
                  "in the study's code."]
    if doc.get("readings"):
        lines += ["", "Readings: " + " ".join(doc["readings"])]
    lines += ["", render_markdown((Claim(**c) for c in doc["claims"]), criterion=True), ""]
    return "\n".join(lines)


def default_report(out: str) -> str:
    """Where OUTLOOK.md goes for the output directory ``out``: ``out/OUTLOOK.md`` (the
    committed ``OUTLOOK.md`` is written only when asked for: ``--update-committed``)."""
    return os.path.join(os.path.abspath(out), "OUTLOOK.md")


def write_outlook(out: str, report: str | None = None) -> str:
    """Rebuild OUTLOOK.md from the ``<study>.json`` files in ``out``."""
    out_abs = os.path.abspath(out)
    report = report or default_report(out)
    prefix = os.path.relpath(out_abs, os.path.dirname(os.path.abspath(report)))
    prefix = "" if prefix == "." else prefix.replace(os.sep, "/") + "/"
    docs, pending = [], []
    for label in NAMES:
        path = os.path.join(out, f"{label}.json")
        if os.path.isfile(path):
            with open(path, encoding="utf-8") as fh:
                docs.append(json.load(fh))
        else:
            pending.append(label)
    lines = ["# Outlook: the paper's open questions, measured", "",
             "Written by `delay-vicsek explore` from the tables in "
             f"`{prefix or './'}` (every call rebuilds it from whatever studies are there). "
             "Each study takes a question the paper leaves open, quotes what the paper (or the "
             "work it cites) expects, measures it with error bars from independent "
             "realizations, and gives a verdict — supported, not supported or inconclusive — "
             "by a criterion that is written in the study's code before any number exists and "
             "is printed beside the verdict. Companion of REPRODUCTION.md (the paper's own "
             "claims).", "",
             "```bash",
             "delay-vicsek explore all --quick             # every study that can run, minutes "
             "-> runs/explore/",
             "delay-vicsek explore recovery_law --full     # one study at a referee's statistics",
             "delay-vicsek explore recovery_law --full --update-committed   # rewrite this file "
             "and figures/outlook/",
             "```", "",
             "| # | study | question | size | realizations | supported | not supported | "
             "inconclusive |", "|---|---|---|---|---|---|---|---|"]
    for d in sorted(docs, key=lambda x: x["number"]):
        v = [c["verdict"] for c in d["claims"]]
        lines.append(f"| {d['number']} | [{d['label']}](#{d['label'].replace('_', '-')}) | "
                     f"{d['question']} | {d['size']} | {d['runs']['realizations']} | "
                     f"{v.count('supported')} | {v.count('not supported')} | "
                     f"{v.count('inconclusive')} |")
    lines.append("")
    small = [d["label"] for d in sorted(docs, key=lambda x: x["number"]) if d["size"] != "full"]
    if small:
        lines += [f"Not at size full: {', '.join(f'`{x}`' for x in small)} — their verdicts await "
                  "a `--full` rerun (the criteria are fixed; the numbers are a first look).", ""]
    if pending:
        lines += ["## Not run yet", ""]
        for label in pending:
            st = get(label)
            lines.append(f"- **{st.number}. {st.question}** (`{label}`; {st.source}). "
                         f"Expectation: {st.expectation}. Status: not run yet with this output "
                         "directory.")
        lines.append("")
    for d in sorted(docs, key=lambda x: x["number"]):
        lines.append(f'<a id="{d["label"].replace("_", "-")}"></a>')
        lines.append("")
        lines.append(_study_markdown(d, f"{d['label']}.png", image_prefix=prefix))
    os.makedirs(os.path.dirname(os.path.abspath(report)), exist_ok=True)
    with open(report, "w", encoding="utf-8") as fh:
        fh.write("\n".join(lines))
    return report


# ------------------------------------------------------------------------- command line
def cmd_explore(args) -> int:
    from ..cli_args import positive_int
    from .cache import DEFAULT_CACHE_DIR, ResultCache
    from .runner import default_jobs

    label = args.study
    if label != "all" and label not in NAMES:
        raise UserError(f"unknown study {label!r}: expected one of {', '.join(NAMES)} or 'all'")
    from .commands import output_paths, quick_size

    size = "full" if args.full else ("smoke" if args.smoke else quick_size())
    out, report = output_paths(args, size, os.path.join("figures", "outlook"), "OUTLOOK.md",
                               ExploreError)
    jobs = default_jobs() if args.jobs is None else positive_int(args.jobs, "--jobs")
    from .executors import from_args

    executor = from_args(args, jobs)
    cache = None if args.no_cache else ResultCache(args.cache or DEFAULT_CACHE_DIR)
    t0 = time.perf_counter()
    with executor:
        outs = explore(label, size, jobs=jobs, out=out, cache=cache, quiet=args.quiet,
                       report=report, executor=executor)
    for o in outs:
        v = [c.verdict for c in o["claims"]]
        print(f"{o['label']:22s} {o['seconds']:7.1f} s  {o['stats']['realizations']:5d} runs "
              f"({o['stats']['cached']} cached)  supported {v.count('supported')}, not supported "
              f"{v.count('not supported')}, inconclusive {v.count('inconclusive')}  -> "
              f"{o['paths'].get('md', '')}")
    print(f"total {time.perf_counter() - t0:.1f} s ({size}, {jobs} job(s)); report: {report}")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "explore", help="measure the paper's open questions (studies), write OUTLOOK.md",
        description="Run the realizations a study needs (in parallel, cached on disk so an "
                    "interrupted run resumes), analyse them, write STUDY.png, STUDY.md and "
                    "STUDY.json into --out and rebuild OUT/OUTLOOK.md. Studies: "
                    + ", ".join(NAMES) + ", all.")
    p.add_argument("study", metavar="STUDY", help="study name, or 'all'")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--quick", action="store_true", help="a look in minutes (default)")
    g.add_argument("--full", action="store_true", help="a referee's statistics")
    g.add_argument("--smoke", action="store_true", help="seconds (tests)")
    p.add_argument("--jobs", help=f"worker processes (default: {os.cpu_count()})")
    from .commands import add_output_arguments

    add_output_arguments(p, "figures/outlook", "OUTLOOK.md")
    p.add_argument("--cache", help="cache directory (default: ./.cache/delay_vicsek_ros)")
    p.add_argument("--no-cache", action="store_true", help="keep realizations in memory only")
    from .executors import add_arguments as add_executor_arguments

    add_executor_arguments(p)
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=cmd_explore)


if __name__ == "__main__":  # pragma: no cover
    sys.exit("use: delay-vicsek explore STUDY|all ...")
