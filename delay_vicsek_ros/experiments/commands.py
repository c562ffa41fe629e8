"""The ``analyze`` and ``reproduce`` sub-commands of ``delay-vicsek`` (registered by cli.py).

    delay-vicsek analyze BAG [BAG ...] [--out DIR] [--window W] [--no-plots]
    delay-vicsek reproduce FIGURE [--quick | --full] [--jobs N] [--executor local|dask]
                                  [--scheduler ADDRESS] [--out DIR | --update-committed]
                                  [--cache DIR | --no-cache] [--report PATH] [--quiet]

Bad input raises ``UserError`` (one line, exit status 2).
"""
from __future__ import annotations

import os
import sys
import time

from ..cli_args import positive_int
from ..errors import UserError

__all__ = ["register", "cmd_analyze", "cmd_reproduce"]


def cmd_analyze(args) -> int:
    from .offline import analyze

    window = None if args.window is None else positive_int(args.window, "--window", 10 ** 9)
    missing = [b for b in args.bags if not os.path.exists(b)]
    if missing:
        raise UserError(f"no bag at '{missing[0]}'")
    analyze(args.bags, args.out, window=window, plots=not args.no_plots)
    return 0


def cmd_reproduce(args) -> int:
    from .cache import DEFAULT_CACHE_DIR, ResultCache
    from .figures import LABELS
    from .executors import from_args
    from .reproduce import ReproduceError, reproduce
    from .runner import default_jobs

    label = args.figure
    if label != "all" and label not in LABELS:
        raise UserError(f"unknown figure {label!r}: expected one of {', '.join(LABELS)} or "
                          "'all'")
    size = "full" if args.full else (args.size or quick_size())
    out, report = output_paths(args, size, "figures", "REPRODUCTION.md", ReproduceError)
    jobs = default_jobs() if args.jobs is None else positive_int(args.jobs, "--jobs")
    executor = from_args(args, jobs)
    cache = None if args.no_cache else ResultCache(args.cache or DEFAULT_CACHE_DIR)
    if args.cache_version:
        from .cache import use_code_version

        use_code_version(args.cache_version)
    t0 = time.perf_counter()
    with executor:
        outs = reproduce(label, size, jobs=jobs, out=out, cache=cache,
                         quiet=args.quiet, report=report, executor=executor)
    for o in outs:
        v = [c.verdict for c in o["claims"]]
        print(f"{o['label']:24s} {o['seconds']:7.1f} s  {o['stats']['realizations']:5d} runs "
              f"({o['stats']['cached']} cached)  agrees {v.count('agrees')}, partly "
              f"{v.count('partly')}, disagrees {v.count('disagrees')}, reading-dependent "
              f"{v.count('reading')}  -> {o['paths'].get('md', '')}")
    if getattr(args, "movies", False):  # scenario figures as short movies (viz/figure_movies)
        from ..viz.figure_movies import MOVIES, figure_movie, movie_labels

        wanted = list(LABELS) if label == "all" else [label]
        if not movie_labels(wanted):
            print(f"--movies: no movie for {label} (movies exist for {', '.join(MOVIES)})")
        for name in movie_labels(wanted):
            figure_movie(name, out)
    print(f"total {time.perf_counter() - t0:.1f} s ({size}, {jobs} job(s)); report: {report}")
    return 0


#: the environment variable that says what ``--quick`` stands for (``quick`` or ``smoke``)
QUICK_SIZE_VARIABLE = "DELAY_VICSEK_QUICK_SIZE"


def quick_size() -> str:
    """The size ``--quick`` (the default size) of ``reproduce`` and ``explore`` runs at:
    ``$DELAY_VICSEK_QUICK_SIZE`` — ``quick`` (unset or empty) or ``smoke`` (seconds: for checking
    that the commands work, as the documentation's test does; its numbers mean nothing)."""
    value = os.environ.get(QUICK_SIZE_VARIABLE, "").strip() or "quick"
    if value not in ("quick", "smoke"):
        raise UserError(f"{QUICK_SIZE_VARIABLE} = {value!r} is not valid: expected quick or "
                        "smoke (or unset)")
    return value


def output_paths(args, size: str, subdir: str, report_name: str, error) -> tuple[str, str]:
    """``(out, report)`` of a ``reproduce``/``explore`` call: ``--out`` (default
    ``runs/<command>``) and ``--report`` (default ``OUT/<report_name>``), or with
    ``--update-committed`` the source checkout's committed ``subdir`` and ``report_name``
    (:func:`~.reproduce.committed_outputs`: ``--full`` only, not with ``--out``/``--report``)."""
    from .reproduce import committed_outputs

    if args.update_committed:
        given = [f for f, v in (("--out", args.out), ("--report", args.report)) if v]
        if given:
            raise UserError(f"--update-committed writes the committed {subdir}/ and "
                            f"{report_name}; it cannot be combined with {given[0]}")
        return committed_outputs(subdir, report_name, size, error=error)
    out = args.out or os.path.join("runs", args.command)
    return out, args.report or os.path.join(os.path.abspath(out), report_name)


def add_output_arguments(p, subdir: str, report_name: str) -> None:
    """``--out``, ``--report`` and ``--update-committed`` of ``reproduce`` and ``explore``."""
    command = p.prog.split()[-1]
    p.add_argument("--out", help=f"output directory (default: ./runs/{command}, ignored by git)")
    p.add_argument("--report", help=f"report path (default: OUT/{report_name})")
    p.add_argument("--update-committed", action="store_true",
                   help=f"rewrite the committed {subdir}/ and {report_name} of this source "
                        "checkout (with --full only: they hold the full statistics)")


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "analyze", help="analyse recorded bags offline (one bag = one realization)",
        description="Read bags through msg_tools (message counts checked against "
                    "metadata.yaml), take the parameters from their provenance, and write "
                    "CSV/JSON tables and PNG plots: Φ(t), κ statistics and P(κ), response, "
                    "relaxation and decay times, signal propagation and dispersion relations.")
    p.add_argument("bags", nargs="+", metavar="BAG", help="bag directories (rosbag2, MCAP)")
    p.add_argument("--out", default="analysis", help="output directory (default: ./analysis)")
    p.add_argument("--window", help="⟨·⟩_nn window (default: the number of runs, as the paper)")
    p.add_argument("--no-plots", action="store_true", help="tables only")
    p.set_defaults(func=cmd_analyze)

    p = subparsers.add_parser(
        "reproduce", help="reproduce a figure of the paper (or 'all') with its results table",
        description="Run the realizations a figure needs (in parallel, cached on disk so an "
                    "interrupted run resumes), analyse them, write FIGURE.png, FIGURE.md and "
                    "FIGURE.json into --out and rebuild OUT/REPRODUCTION.md. Figures: "
                    "trajectories, trajectoriesPol, polarizationvarytau, "
                    "SpatialSignalSpreading2, SpatialSignalSpreading1, ThetaSingle, "
                    "Dispersion, LinearResp, AnalyticalModel, all.")
    p.add_argument("figure", metavar="FIGURE", help="figure label of the paper, or 'all'")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--quick", action="store_true", help="few realizations (default)")
    g.add_argument("--full", action="store_true", help="the paper's statistics")
    g.add_argument("--size", choices=("smoke", "quick", "full"), help=argparse_suppress())
    p.add_argument("--jobs", help=f"worker processes (default: {os.cpu_count()})")
    from .executors import add_arguments as add_executor_arguments

    add_executor_arguments(p)
    add_output_arguments(p, "figures", "REPRODUCTION.md")
    p.add_argument("--cache", help="cache directory (default: ./.cache/delay_vicsek_ros)")
    p.add_argument("--no-cache", action="store_true", help="keep realizations in memory only")
    p.add_argument("--cache-version", metavar="VERSION",
                   help="reuse realizations cached under an earlier code version (see a "
                        "figure's JSON) instead of recomputing after an edit that does not "
                        "change them; recorded in the figure's JSON")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.add_argument("--movies", action="store_true",
                   help="also write short movies of the scenario figures (Figs. 1, 3, 4, 5: "
                        "one realization each) as FIGURE.mp4 next to the PNGs")
    p.set_defaults(func=cmd_reproduce)


def argparse_suppress():
    import argparse

    return argparse.SUPPRESS


if __name__ == "__main__":  # pragma: no cover
    sys.exit("use: delay-vicsek analyze|reproduce ...")
