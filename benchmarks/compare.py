"""Any benchmark of this tree against a git revision: alternating rounds, fresh processes.

    python benchmarks/compare.py --rev REV [--rounds K] [--out NAME] BENCH.py [BENCH ARGS ...]

REV's tree is exported with ``git archive`` into a temporary directory. Each round runs the
benchmark script of *this* tree (``benchmarks/BENCH.py``) twice, in fresh processes, once with
this tree's package on ``PYTHONPATH`` and once with REV's, in alternating order (the first of a
round alternates too, so a machine that gets busier during a run favours neither). The benchmark
writes its document through ``_record.write_results``, which ``DELAY_VICSEK_BENCH_OUT`` sends to
a file of this run; the harness reads every number of the two documents (nested keys joined by
``/``) and reports, per number, the median over the rounds of each tree and the median of the
per-round ratios this / REV (below 1: this tree's figure is smaller — faster, for a time).

The script must exist in this tree and use only the package API that REV has too; its own
figures (not this harness) say what a number means. Writes ``benchmarks/results/NAME``
(default ``compare_BENCH.json``: one file per benchmark, the latest comparison) with the machine
(CPU model, vector width, load), both revisions and every figure.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

from _record import OUT_ENV, machine, write_results

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)


def git(*args: str) -> str:
    try:
        return subprocess.run(["git", "-C", ROOT, *args], check=True, capture_output=True,
                              text=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError) as exc:
        sys.exit(f"compare: git {' '.join(args)} failed: {getattr(exc, 'stderr', '') or exc}")


def export_tree(rev: str, dest: str) -> None:
    """Write the tree of ``rev`` into the directory ``dest`` (``git archive``)."""
    archive = subprocess.run(["git", "-C", ROOT, "archive", rev], capture_output=True, check=True)
    subprocess.run(["tar", "-x", "-C", dest], input=archive.stdout, check=True)


def numbers(doc, prefix: str = "") -> dict[str, float]:
    """Every number of a JSON document (bools excluded) by its key path ``a/b/0/c``; the
    ``machine`` entry is left out (it describes the run, it is no figure)."""
    out: dict[str, float] = {}
    if isinstance(doc, dict):
        items = ((k, v) for k, v in doc.items() if not (prefix == "" and k == "machine"))
    elif isinstance(doc, list):
        items = enumerate(doc)
    else:
        if isinstance(doc, (int, float)) and not isinstance(doc, bool):
            out[prefix.rstrip("/")] = float(doc)
        return out
    for k, v in items:
        out.update(numbers(v, f"{prefix}{k}/"))
    return out


def run_once(script: str, args: list[str], tree: str, out: str) -> dict:
    """Run ``script`` once with ``tree`` first on the path; its document (``out``)."""
    if os.path.exists(out):
        os.remove(out)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [tree, HERE] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]))
    env[OUT_ENV] = out
    proc = subprocess.run([sys.executable, script, *args], env=env, cwd=tree,
                          capture_output=True, text=True)
    if proc.returncode != 0:
        tail = "\n".join(proc.stderr.strip().splitlines()[-5:])
        sys.exit(f"compare: {os.path.basename(script)} failed on {tree} (exit "
                 f"{proc.returncode}):\n{tail}")
    if not os.path.exists(out):
        sys.exit(f"compare: {os.path.basename(script)} wrote no document (does it call "
                 "_record.write_results with these arguments? --quick often skips it)")
    with open(out, encoding="utf-8") as fh:
        return json.load(fh)


def compare(rounds: list[tuple[dict, dict]]) -> dict:
    """Per number: medians of both trees and the median of the per-round ratios."""
    keys = set.intersection(*(set(numbers(a)) & set(numbers(b)) for a, b in rounds))
    table = {}
    for key in sorted(keys):
        here = [numbers(a)[key] for a, _ in rounds]
        there = [numbers(b)[key] for _, b in rounds]
        ratios = [x / y for x, y in zip(here, there) if y != 0]
        table[key] = {"this_median": statistics.median(here),
                      "rev_median": statistics.median(there),
                      "this_over_rev_median_of_round_ratios":
                          round(statistics.median(ratios), 4) if ratios else None}
    return table


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rev", required=True, help="git revision to compare with")
    ap.add_argument("--rounds", type=int, default=5, help="alternating rounds [5]")
    ap.add_argument("--out", help="file name in benchmarks/results [compare_BENCH.json]")
    ap.add_argument("--show", default="", help="only print keys containing this text")
    ap.add_argument("bench", help="benchmark script of this tree, e.g. bench_engine.py")
    ap.add_argument("args", nargs=argparse.REMAINDER, help="the benchmark's own arguments")
    a = ap.parse_args(argv)
    if a.rounds < 1:
        ap.error("--rounds must be >= 1")
    script = os.path.join(HERE, os.path.basename(a.bench))
    if not os.path.isfile(script):
        ap.error(f"no benchmark {a.bench!r} in {HERE}")
    this_rev, rev = git("rev-parse", "--short", "HEAD"), git("rev-parse", "--short", a.rev)
    dirty = bool(git("status", "--porcelain", "--untracked-files=no"))
    rounds = []
    with tempfile.TemporaryDirectory(prefix="bench_compare_") as tmp:
        tree = os.path.join(tmp, "rev")
        os.mkdir(tree)
        export_tree(a.rev, tree)
        out = os.path.join(tmp, "doc.json")
        for k in range(a.rounds):
            order = [("this", ROOT), ("rev", tree)]
            if k % 2:
                order.reverse()
            docs = {}
            for name, path in order:
                t0 = time.perf_counter()
                docs[name] = run_once(script, a.args, path, out)
                print(f"round {k + 1}/{a.rounds} {name:4s} ({path if name == 'rev' else 'this tree'})"
                      f": {time.perf_counter() - t0:.1f} s", file=sys.stderr, flush=True)
            rounds.append((docs["this"], docs["rev"]))
    table = compare(rounds)
    for key, row in table.items():
        if a.show in key:
            print(f"{key:70s} this {row['this_median']:12.4g}  {rev} {row['rev_median']:12.4g}"
                  f"  ratio {row['this_over_rev_median_of_round_ratios']}")
    doc = {"benchmark": os.path.basename(script), "arguments": a.args,
           "this": this_rev + ("+uncommitted" if dirty else ""), "rev": rev,
           "rounds": a.rounds, "date": time.strftime("%Y-%m-%d %H:%M"),
           "figures": table}
    name = a.out or f"compare_{os.path.splitext(os.path.basename(script))[0]}.json"
    os.environ.pop(OUT_ENV, None)
    print("wrote", write_results(name, doc))
    print(json.dumps(machine()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
