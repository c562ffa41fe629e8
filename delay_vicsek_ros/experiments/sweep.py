"""``delay-vicsek sweep``: the user's own parameter grid × realizations -> tidy tables and a plot.

    delay-vicsek sweep CONFIG --grid delay=0,1,5 --grid turn_angle=0.005,0.01 --realizations 10
                        --measure polarization,kappa,alpha --out sweep.parquet

The grid is the Cartesian product of the ``--grid`` axes (schema keys, values validated as
``--set`` values). Realization r of every point runs with seed ``S + r`` (S: the config's seed or
``--seed``), so the points share their random streams (common random numbers). Every realization
is a task of :mod:`.runner` — cached (the same cache as ``reproduce``), run on the chosen
executor (:mod:`.executors`), resumable. Measures (:mod:`.measures`) are computed here from the
cached summaries.

Outputs, for ``--out sweep.parquet`` (or ``.csv``):

* ``sweep.parquet`` — tidy: one row per (point, realization): ``point``, the grid keys,
  ``realization``, ``seed``, one column per measure, ``code_version``;
* ``sweep.summary.parquet`` — one row per point: the grid keys, ``realizations``, and per measure
  ``<m>_mean``, ``<m>_sem`` (standard error over the realizations with a finite value) and
  ``<m>_n`` (their number);
* ``sweep.png`` (one or two grid axes) and ``sweep.json`` (the sweep's definition, code version,
  executor, run counts and timings).

Bad input (unknown keys or measures, an empty grid or axis, values out of range, a measure that
does not apply to a point, an existing output without ``--force``) raises :class:`SweepError` or
``ParameterError`` before anything runs.
"""
from __future__ import annotations

import csv
import itertools
import json
import math
import os
import platform
import time
from dataclasses import dataclass, field
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from ..errors import UserError
from ..params import SCHEMA, ParameterError, SimParams, load_config, parse_override
from . import measures as measures_mod
from .cache import MemoryCache, ResultCache, code_version
from .executors import Executor
from .runner import RunStats, run_tasks
from .tasks import Task

__all__ = ["SweepError", "Axis", "SweepSpec", "SweepResult", "parse_grid", "parse_measures",
           "plan", "run_sweep", "write_outputs", "output_paths", "FORMATS"]

FORMATS = (".parquet", ".csv")
MAX_REALIZATIONS = 10 ** 6
#: most runs (grid points × realizations) one sweep may have: each is a task held in memory
#: and a cache entry on disk; split a larger study into several sweeps (they share the cache)
MAX_RUNS = 10 ** 5


class SweepError(UserError):
    """A sweep that cannot run as given (names the option, the value and what is valid)."""


@dataclass(frozen=True)
class Axis:
    key: str
    values: tuple


@dataclass(frozen=True)
class SweepSpec:
    """What to sweep: config + overrides, axes, realizations, measures, transient."""

    config: str
    axes: tuple[Axis, ...]
    realizations: int = 1
    measures: tuple[str, ...] = ("polarization",)
    overrides: Mapping[str, Any] = field(default_factory=dict)
    transient: int | None = None


@dataclass(frozen=True)
class Point:
    index: int
    values: tuple                    # one value per axis, as resolved by the schema
    params: SimParams                # seed = the base seed


@dataclass
class SweepResult:
    spec: SweepSpec
    points: list[Point]
    rows: list[dict]                 # tidy
    summary: list[dict]
    stats: dict
    seconds: dict
    executor: dict
    code_version: str


# ------------------------------------------------------------------------------ parsing
def parse_grid(specs: Iterable[str]) -> tuple[Axis, ...]:
    """``["delay=0,1,5", "noise=0.1,0.2"]`` -> axes; values parsed as ``--set`` values."""
    axes: list[Axis] = []
    for text in specs:
        if "=" not in text:
            raise SweepError(f"--grid {text!r} must have the form key=v1,v2,...")
        key, raw = (s.strip() for s in text.split("=", 1))
        if key not in SCHEMA:
            raise SweepError(f"--grid: unknown parameter {key!r}; valid keys: "
                             f"{', '.join(k for k in SCHEMA if k != 'seed')}")
        if key == "seed":
            raise SweepError("--grid: 'seed' cannot be a grid axis: realization r of every "
                             "point runs with seed S + r (set S with --seed)")
        if any(a.key == key for a in axes):
            raise SweepError(f"--grid: parameter {key!r} is given twice")
        items = [v.strip() for v in raw.split(",")]
        if not raw.strip() or any(not v for v in items):
            raise SweepError(f"--grid {text!r}: empty value; give at least one value, "
                             "comma-separated (key=v1,v2,...)")
        values = tuple(parse_override(f"{key}={v}")[1] for v in items)
        if len(set(map(repr, values))) != len(values):
            raise SweepError(f"--grid {text!r}: a value is repeated")
        axes.append(Axis(key, values))
    if not axes:
        raise SweepError("the grid is empty: give at least one --grid key=v1,v2,...")
    return tuple(axes)


def parse_measures(specs: Iterable[str]) -> tuple[str, ...]:
    """``["polarization,kappa", "alpha"]`` -> names, each a key of :data:`~.measures.MEASURES`."""
    names: list[str] = []
    for text in specs:
        for name in (s.strip() for s in text.split(",")):
            if name not in measures_mod.MEASURES:
                raise SweepError(f"--measure: unknown measure {name!r}; valid: "
                                 f"{', '.join(measures_mod.MEASURES)}")
            if name not in names:
                names.append(name)
    if not names:
        raise SweepError("--measure: no measure given; valid: "
                         f"{', '.join(measures_mod.MEASURES)}")
    return tuple(names)


def _point_text(axes: Sequence[Axis], values: Sequence) -> str:
    return ", ".join(f"{a.key}={v!r}" for a, v in zip(axes, values))


def plan(spec: SweepSpec) -> list[Point]:
    """Every grid point's validated parameters; raises before anything runs."""
    if not spec.axes:
        raise SweepError("the grid is empty: give at least one --grid key=v1,v2,...")
    r = spec.realizations
    if isinstance(r, bool) or not isinstance(r, int) or not 1 <= r <= MAX_REALIZATIONS:
        raise SweepError(f"--realizations = {r!r} is out of range: valid range "
                         f"[1, {MAX_REALIZATIONS}]")
    if spec.transient is not None and not (isinstance(spec.transient, int)
                                           and spec.transient >= 0):
        raise SweepError(f"--transient = {spec.transient!r} is out of range: valid range "
                         "[0, steps] (default: leader_start)")
    for name in spec.measures:
        if name not in measures_mod.MEASURES:
            raise SweepError(f"unknown measure {name!r}; valid: "
                             f"{', '.join(measures_mod.MEASURES)}")
    n_points = math.prod(len(a.values) for a in spec.axes)
    if n_points * r > MAX_RUNS:
        shape = " x ".join(f"{len(a.values)} ({a.key})" for a in spec.axes)
        raise SweepError(f"the sweep has {n_points * r} runs ({shape} point(s) x {r} "
                         f"realization(s)), more than the limit of {MAX_RUNS} runs per sweep; "
                         "use fewer grid values or realizations, or split it into several "
                         "sweeps (they share the cache)")
    points = []
    for i, values in enumerate(itertools.product(*(a.values for a in spec.axes))):
        where = _point_text(spec.axes, values)
        try:
            p = load_config(spec.config, dict(spec.overrides) | {
                a.key: v for a, v in zip(spec.axes, values)})
            p.replace(seed=p.seed + r - 1)        # the last realization's seed is valid too
        except ParameterError as exc:
            raise ParameterError(f"grid point {where}: {exc}") from None
        for name in spec.measures:
            why = measures_mod.check(name, p, spec.transient)
            if why:
                raise SweepError(f"grid point {where}: {why}")
        points.append(Point(i, tuple(getattr(p, a.key) for a in spec.axes), p))
    for j, a in enumerate(spec.axes):           # "0" and "0.0" are one value of a float key
        if len({repr(pt.values[j]) for pt in points}) != len(a.values):
            raise SweepError(f"--grid {a.key}={','.join(map(str, a.values))}: a value is "
                             "repeated")
    return points


def _tasks(points: Sequence[Point], r: int) -> dict[tuple[int, int], Task]:
    return {(pt.index, k): Task.of(pt.params.replace(seed=pt.params.seed + k))
            for pt in points for k in range(r)}


# ------------------------------------------------------------------------------ running
def run_sweep(spec: SweepSpec, *, executor: Executor | None = None, jobs: int = 1,
              cache: ResultCache | MemoryCache | None = None, quiet: bool = True
              ) -> SweepResult:
    """Plan, run (cached, on ``executor``), measure; returns the tables (nothing written)."""
    points = plan(spec)
    t0 = time.perf_counter()
    tasks = _tasks(points, spec.realizations)
    stats = RunStats()
    results = run_tasks(tasks.values(), jobs=jobs, cache=cache, quiet=quiet, desc="sweep",
                        stats=stats, executor=executor)
    t1 = time.perf_counter()
    version = code_version()
    rows = []
    for pt in points:
        for k in range(spec.realizations):
            task = tasks[(pt.index, k)]
            summary = results[task.key]
            row: dict[str, Any] = {"point": pt.index}
            row.update({a.key: v for a, v in zip(spec.axes, pt.values)})
            row.update(realization=k, seed=int(task.params.seed))
            for name in spec.measures:
                row[name] = float(measures_mod.compute(name, summary, task.params,
                                                        spec.transient))
            row["code_version"] = version
            rows.append(row)
    summary_rows = summarize_rows(spec, points, rows)
    t2 = time.perf_counter()
    desc = executor.describe() if executor is not None else {"executor": "local", "jobs": jobs}
    return SweepResult(spec, points, rows, summary_rows, stats.as_dict(),
                       {"run": round(t1 - t0, 3), "measure": round(t2 - t1, 3)}, desc, version)


def summarize_rows(spec: SweepSpec, points: Sequence[Point], rows: Sequence[dict]) -> list[dict]:
    """Mean and standard error per point (over the realizations with a finite value)."""
    out = []
    for pt in points:
        mine = [r for r in rows if r["point"] == pt.index]
        row: dict[str, Any] = {"point": pt.index}
        row.update({a.key: v for a, v in zip(spec.axes, pt.values)})
        row["realizations"] = len(mine)
        for name in spec.measures:
            x = np.array([r[name] for r in mine], dtype=np.float64)
            x = x[np.isfinite(x)]
            row[f"{name}_mean"] = float(x.mean()) if x.size else math.nan
            row[f"{name}_sem"] = (float(x.std(ddof=1) / math.sqrt(x.size)) if x.size > 1
                                  else math.nan)
            row[f"{name}_n"] = int(x.size)
        out.append(row)
    return out


# ------------------------------------------------------------------------------ writing
def output_paths(out: str | os.PathLike) -> dict[str, str]:
    """``table``, ``summary``, ``plot``, ``json`` paths of ``--out`` (``.parquet``/``.csv``)."""
    out = os.fspath(out)
    stem, ext = os.path.splitext(out)
    if ext.lower() not in FORMATS:
        raise SweepError(f"--out {out!r}: the table format is taken from the extension; "
                         f"expected one of {', '.join(FORMATS)}")
    return {"table": out, "summary": f"{stem}.summary{ext}", "plot": f"{stem}.png",
            "json": f"{stem}.json"}


def _columns(rows: Sequence[dict]) -> list[str]:
    return list(rows[0]) if rows else []


def _cell(v: Any) -> str:
    if isinstance(v, float):
        return repr(v)          # exact round trip; nan, inf as Python spells them
    return str(v)


def write_csv(rows: Sequence[dict], path: str) -> None:
    cols = _columns(rows)
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(cols)
        for r in rows:
            w.writerow([_cell(r[c]) for c in cols])


def _arrow_type(values: Sequence):
    import pyarrow as pa

    if all(isinstance(v, bool) for v in values):
        return pa.bool_()
    if all(isinstance(v, (int, np.integer)) and not isinstance(v, bool) for v in values):
        return pa.int64()
    if all(isinstance(v, (int, float, np.integer, np.floating)) for v in values):
        return pa.float64()
    return pa.string()


def write_parquet(rows: Sequence[dict], path: str, metadata: Mapping[str, Any]) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    cols = _columns(rows)
    arrays = {}
    for c in cols:
        vals = [r[c] for r in rows]
        typ = _arrow_type(vals)
        arrays[c] = pa.array([str(v) for v in vals] if typ == pa.string() else vals, type=typ)
    table = pa.table(arrays).replace_schema_metadata(
        {"delay_vicsek_ros.sweep": json.dumps(metadata, sort_keys=True)})
    pq.write_table(table, path)


def read_table(path: str | os.PathLike) -> list[dict]:
    """Rows of a table written by :func:`write_outputs` (``.parquet`` or ``.csv``)."""
    path = os.fspath(path)
    if path.lower().endswith(".parquet"):
        import pyarrow.parquet as pq

        return pq.read_table(path).to_pylist()
    with open(path, newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def describe(res: SweepResult) -> dict[str, Any]:
    s = res.spec
    return {"config": s.config, "overrides": dict(s.overrides),
            "grid": {a.key: list(a.values) for a in s.axes},
            "realizations": s.realizations, "measures": list(s.measures),
            "units": {m: measures_mod.MEASURES[m].unit for m in s.measures},
            "transient": s.transient, "base_seed": int(res.points[0].params.seed),
            "code_version": res.code_version}


def write_outputs(res: SweepResult, out: str, *, plot: bool = True) -> dict[str, str]:
    """Write the tidy and summary tables, the JSON and (1-2 axes) the plot; returns paths."""
    paths = output_paths(out)
    os.makedirs(os.path.dirname(os.path.abspath(paths["table"])), exist_ok=True)
    meta = describe(res)
    if paths["table"].lower().endswith(".parquet"):
        write_parquet(res.rows, paths["table"], meta)
        write_parquet(res.summary, paths["summary"], meta)
    else:
        write_csv(res.rows, paths["table"])
        write_csv(res.summary, paths["summary"])
    written = {"table": paths["table"], "summary": paths["summary"]}
    if plot and len(res.spec.axes) <= 2:
        written["plot"] = plot_summary(res, paths["plot"])
    doc = meta | {"executor": res.executor, "runs": res.stats, "seconds": res.seconds,
                  "outputs": written,
                  "machine": {"cpus": os.cpu_count(), "python": platform.python_version(),
                              "load_average": list(os.getloadavg())}}
    with open(paths["json"], "w", encoding="utf-8") as fh:
        json.dump(_jsonable(doc), fh, indent=1, sort_keys=True)
        fh.write("\n")
    written["json"] = paths["json"]
    return written


def _jsonable(x: Any) -> Any:
    if isinstance(x, Mapping):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, (np.integer, np.floating)):
        return x.item()
    return x


def plot_summary(res: SweepResult, path: str) -> str:
    """One panel per measure: mean ± standard error vs the first axis, a curve per value of
    the second (if any)."""
    from .plotting import COLORS, panels, save

    spec = res.spec
    x_axis = spec.axes[0]
    xs = list(dict.fromkeys(r[x_axis.key] for r in res.summary))      # resolved values
    numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in xs)
    pos = {v: (float(v) if numeric else float(i)) for i, v in enumerate(xs)}
    groups = ([None] if len(spec.axes) == 1 else
              list(dict.fromkeys(r[spec.axes[1].key] for r in res.summary)))
    n = len(spec.measures)
    ncols = min(n, 3)
    nrows = int(math.ceil(n / ncols))
    fig, axes = panels(nrows, ncols, width=3.6 * ncols + 0.6, height=3.0 * nrows)
    for ax, name in zip(axes, spec.measures):
        for j, g in enumerate(groups):
            rows = [r for r in res.summary if g is None or r[spec.axes[1].key] == g]
            x = [pos[r[x_axis.key]] for r in rows]
            y = [r[f"{name}_mean"] for r in rows]
            e = [0.0 if math.isnan(r[f"{name}_sem"]) else r[f"{name}_sem"] for r in rows]
            ax.errorbar(x, y, yerr=e, marker="o", ms=4, capsize=3, color=COLORS[j % 10],
                        label=None if g is None else f"{spec.axes[1].key} = {g}")
        unit = measures_mod.MEASURES[name].unit
        ax.set_ylabel(name + ("" if unit == "1" else f" [{unit}]"))
        ax.set_xlabel(x_axis.key)
        if not numeric:
            ax.set_xticks([pos[v] for v in xs], [str(v) for v in xs])
        if g is not None:
            ax.legend(fontsize=7)
    for ax in axes[n:]:
        ax.set_visible(False)
    fig.suptitle(f"{os.path.basename(spec.config)}: {spec.realizations} realization(s) per "
                 "point, mean ± s.e.", fontsize=9)
    return save(fig, path)


# ------------------------------------------------------------------------------ command line
def cmd_sweep(args) -> int:
    from ..cli_args import overrides, positive_int
    from .cache import DEFAULT_CACHE_DIR
    from .executors import from_args

    axes = parse_grid(args.grid or [])
    names = parse_measures(args.measure or ["polarization"])
    r = positive_int(args.realizations, "--realizations", MAX_REALIZATIONS)
    transient = None
    if args.transient is not None:
        try:
            transient = int(args.transient)
        except ValueError:
            raise SweepError(f"--transient = {args.transient!r} is not an integer: valid "
                             "range [0, steps]") from None
    spec = SweepSpec(args.config, axes, r, names, overrides(args), transient)
    points = plan(spec)
    paths = output_paths(args.out)
    if not args.force:
        for p in paths.values():
            if os.path.exists(p):
                raise SweepError(f"output {p} exists; use --force to overwrite it")
    jobs = None if args.jobs is None else positive_int(args.jobs, "--jobs")
    executor = from_args(args, jobs)
    cache = None if args.no_cache else ResultCache(args.cache or DEFAULT_CACHE_DIR)
    n_runs = len(points) * r
    t0 = time.perf_counter()
    try:
        with executor:
            res = run_sweep(spec, executor=executor, cache=cache, quiet=args.quiet)
    except KeyboardInterrupt:
        import sys

        kept = ("the finished realizations are cached: rerun the same command to resume"
                if cache is not None else "nothing was kept (--no-cache)")
        print(f"delay-vicsek: interrupted; {kept}", file=sys.stderr)
        return 130
    try:
        written = write_outputs(res, args.out, plot=not args.no_plot)
    except OSError as exc:
        kept = ("the realizations are cached: rerun the same command to write the tables"
                if cache is not None else "nothing was kept (--no-cache)")
        raise SweepError(f"cannot write the sweep's outputs --out {args.out!r}: "
                         f"{exc.strerror or exc}"
                         f"{f' ({exc.filename})' if exc.filename else ''}; {kept}") from None
    res_s = res.stats
    print(f"sweep {args.config}: {len(points)} point(s) x {r} realization(s) = {n_runs} runs "
          f"({res_s['computed']} computed, {res_s['cached']} cached) on "
          f"{res.executor['executor']} in {time.perf_counter() - t0:.1f} s")
    cols = [a.key for a in axes]
    for row in res.summary:
        vals = "  ".join(f"{c}={row[c]}" for c in cols)
        ms = "  ".join(f"{m}={row[m + '_mean']:.6g}±{row[m + '_sem']:.2g}" for m in names)
        print(f"  {vals}  {ms}")
    for kind, p in written.items():
        print(f"{kind}: {p}")
    return 0


def register(subparsers) -> None:
    from .executors import add_arguments

    p = subparsers.add_parser(
        "sweep", help="run a parameter grid x realizations and tabulate measures",
        description="Run every point of the grid (the product of the --grid axes) with "
                    "--realizations seeds S, S+1, ... (cached, resumable, on the local process "
                    "pool or a Dask cluster) and write a tidy table (one row per point and "
                    "realization), a summary table (mean and standard error per point), "
                    "OUT.json and, for one or two axes, OUT.png. Measures: "
                    + ", ".join(measures_mod.MEASURES) + ".")
    p.add_argument("config", help="YAML file or packaged scenario name (see 'scenarios')")
    p.add_argument("--grid", action="append", metavar="KEY=V1,V2,...",
                   help="a grid axis (repeatable), e.g. --grid delay=0,1,5")
    p.add_argument("--realizations", default="1", metavar="R",
                   help="realizations per point, seeds S..S+R-1 (default: 1)")
    p.add_argument("--measure", action="append", metavar="M1,M2,...",
                   help="measures (repeatable; default: polarization)")
    p.add_argument("--out", required=True, help="tidy table, .parquet or .csv; the summary, "
                                                "plot and JSON go beside it")
    p.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override a parameter at every point (repeatable)")
    p.add_argument("--seed", type=int, help="base seed S (same as --set seed=S)")
    p.add_argument("--steps", type=int, help="number of steps (same as --set steps=T)")
    p.add_argument("--every", type=int, help="record every k-th step (--set record_every=k)")
    p.add_argument("--transient", metavar="STEPS",
                   help="first step of the time averages (default: leader_start)")
    p.add_argument("--jobs", help=f"local worker processes, or workers of --scheduler local "
                                  f"(default: {os.cpu_count()})")
    add_arguments(p)
    p.add_argument("--cache", help="cache directory (default: ./.cache/delay_vicsek_ros)")
    p.add_argument("--no-cache", action="store_true", help="keep realizations in memory only")
    p.add_argument("--force", action="store_true", help="overwrite existing outputs")
    p.add_argument("--no-plot", action="store_true", help="tables only")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_sweep)
