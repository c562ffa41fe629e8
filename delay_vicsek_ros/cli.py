"""``delay-vicsek``: the project's command line (one entry, sub-commands).

Bad input (unknown keys, wrong types, out-of-range values, unreadable or empty YAML, an existing
output without ``--force``) ends with a one-line error naming the key, the value and the valid
range, exit status 2, and no Python traceback.
"""
from __future__ import annotations

import argparse
import errno
import os
import signal
import sys

from .errors import UserError

EXIT_USAGE = 2


def cmd_run(args) -> int:
    from .batch import POSES_TOPIC, record_run
    from .cli_args import check_output_bag, overrides, step_progress
    from .engine import leader_indices
    from .engine.memory import check_run_memory
    from .params import load_config

    params = load_config(args.config, overrides(args))
    out = os.path.abspath(args.out)
    check_output_bag(out, args.force)
    check_run_memory(params, record=True)
    if args.plot and not args.no_plot:
        _check_image_format(args.plot)
    update, close = step_progress(params.steps, "simulating", args.quiet)
    # keep the tracks of at most 200 particles (leaders first) at most 2000 times, for the plot
    import numpy as np

    track = np.unique(np.concatenate([
        np.asarray(leader_indices(params), np.int64),
        np.arange(min(params.n_particles, 200))]))[:200]
    frames = params.steps // params.record_every + 1
    stride = max(1, frames // 2000)
    tracks: list = []
    track_steps: list = []

    def on_frame(step, pos, head):
        if (step // params.record_every) % stride == 0:
            tracks.append(pos[track].copy())
            track_steps.append(step)
        if update is not None:
            update(step)

    try:
        res = record_run(params, out, overwrite=args.force, on_frame=on_frame)
    finally:
        close()
    print(f"scenario {args.config}: N={params.n_particles} tau={params.delay} "
          f"eta={params.noise:g} v0={params.speed:g} rule={params.leader_rule} "
          f"phi={params.turn_angle:g} seed={params.seed}")
    from .engine.composed import PAPER_PATH, is_paper_path

    if not is_paper_path(params):
        print("model variant: " + " ".join(f"{k}={getattr(params, k)}" for k in PAPER_PATH))
    _print_polarization(res.steps, res.polarization)
    print(f"bag: {res.bag_path} ({len(res.steps)} frames on /flock/poses)")
    if res.interrupted:
        print(f"interrupted ({signal.Signals(res.signal).name}) at step "
              f"{res.steps[-1] if len(res.steps) else 0}: the bag holds every frame recorded "
              "so far", file=sys.stderr)
    if not args.no_plot:
        from .report import plot_run

        png = args.plot or out.rstrip(os.sep) + ".png"
        try:
            plot_run(params, np.asarray(track_steps), np.asarray(tracks), track, res.steps,
                     res.polarization, res.leaders, png)
        except OSError as exc:
            raise UserError(f"cannot write the plot {png}: {exc.strerror or exc}; the bag {out} "
                           f"is complete and fine ({len(res.steps)} frames on {POSES_TOPIC})"
                           ) from None
        print(f"plot: {png}")
    return 128 + res.signal if res.interrupted else 0


def _check_image_format(path: str) -> None:
    """--plot must end in an image format matplotlib writes (checked before the run)."""
    from matplotlib.backend_bases import FigureCanvasBase

    formats = FigureCanvasBase.get_supported_filetypes()
    ext = os.path.splitext(path)[1].lstrip(".").lower()
    if ext not in formats:
        raise UserError(f"--plot {path!r}: {ext or 'no extension'!r} is not an image format "
                       f"matplotlib writes; use one of {', '.join(sorted(formats))}")


def _print_polarization(steps, phi, rows: int = 11) -> None:
    import numpy as np

    if len(steps) == 0:
        return
    idx = np.unique(np.linspace(0, len(steps) - 1, rows).round().astype(int))
    print("   step   polarization")
    for i in idx:
        print(f"{steps[i]:7d}   {phi[i]:.6f}")


def cmd_params(args) -> int:
    """Print the parameter table (Markdown) that docs/parameters.md quotes."""
    from .params import DEFAULTS, SCHEMA

    print("| name | symbol | meaning | unit | default | valid range | live |")
    print("|---|---|---|---|---|---|---|")
    for key, spec in SCHEMA.items():
        d = DEFAULTS[key]
        print(f"| `{key}` | {spec.symbol} | {spec.description} | {spec.unit} | `{d}` | "
              f"{spec.range_text()} | {'yes' if spec.live else ''} |")
    return 0


def scenario_description(name: str) -> str:
    """The leading comment block of a packaged scenario's YAML, as one paragraph (its lines
    joined, without the ROS params-file boilerplate line)."""
    from .params import config_path

    lines = []
    with open(config_path(name), encoding="utf-8") as fh:
        for line in fh:
            if not line.startswith("#"):
                break
            text = line.lstrip("#").strip()
            if text.startswith("ROS params-file layout"):
                continue
            lines.append(text)
    return " ".join(x for x in lines if x)


def cmd_scenarios(args) -> int:
    """Each packaged scenario with its whole description, wrapped under its name."""
    import textwrap

    from .params import list_configs

    for name in list_configs():
        text = textwrap.fill(scenario_description(name), width=100, initial_indent=" " * 22,
                             subsequent_indent=" " * 22)
        print(f"{name:21s} {text[22:]}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="delay-vicsek", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("run", help="run a scenario without ROS and record it to an MCAP bag")
    p.add_argument("config", help="YAML file or packaged scenario name (see 'scenarios')")
    p.add_argument("--out", required=True, help="output bag directory (rosbag2 layout)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override a parameter (repeatable), e.g. --set delay=5")
    p.add_argument("--seed", type=int, help="seed (same as --set seed=S)")
    p.add_argument("--steps", type=int, help="number of steps (same as --set steps=T)")
    p.add_argument("--every", type=int, help="record every k-th step (--set record_every=k)")
    p.add_argument("--threads", type=int, help="threads for the flock (--set threads=k; the "
                   "same bag for every k)")
    p.add_argument("--force", action="store_true", help="overwrite an existing bag")
    p.add_argument("--plot", help="PNG path (default: OUT.png)")
    p.add_argument("--no-plot", action="store_true", help="skip the plot")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_run)

    # the sub-commands of the other layers: each module defines ``register(subparsers)``
    from .experiments import commands as experiment_commands, explore, sweep
    from .nodes import demo
    from .viz import commands as viz_commands

    for module in (demo, experiment_commands, sweep, explore, viz_commands):
        module.register(sub)

    p = sub.add_parser("params", help="print the parameter table")
    p.set_defaults(func=cmd_params)
    p = sub.add_parser("scenarios", help="list the packaged scenario configs")
    p.set_defaults(func=cmd_scenarios)
    return ap


#: write errors of the machine, not of the program (a full disk, a quota, a file size limit, a
#: read-only file system): one line, whichever sub-command meets them
_OUTPUT_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EROFS})


def main(argv: list[str] | None = None) -> int:
    """The command: bad input is one line and exit status 2; Ctrl-C (also while the package's
    modules are still loading, which takes a second or two) is one line and 128 + the signal;
    a reader of stdout that goes away (``delay-vicsek params | head``) ends it quietly."""
    try:
        import msg_tools

        try:
            ap = build_parser()
            args, extra = ap.parse_known_args(argv)
            if extra:
                # `--set delay 5`: the value went to --set alone, its value is left over
                bare = [v for v in getattr(args, "set", None) or [] if "=" not in v]
                if bare:
                    print(f"delay-vicsek: error: --set {bare[0]} {extra[0]}: an override is one "
                          f"word, --set KEY=VALUE: write --set {bare[0]}={extra[0]}",
                          file=sys.stderr)
                    return EXIT_USAGE
                ap.error(f"unrecognized arguments: {' '.join(extra)}")
            code = args.func(args)
            sys.stdout.flush()
            return code
        except BrokenPipeError:
            # keep Python from reporting the failed flush of stdout at exit
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            return 0
        except (UserError, msg_tools.BagError, msg_tools.MsgError) as exc:
            print(f"delay-vicsek: error: {exc}", file=sys.stderr)
            return EXIT_USAGE
        except OSError as exc:
            if exc.errno not in _OUTPUT_ERRNOS:
                raise
            where = f" ({exc.filename})" if exc.filename else ""
            print(f"delay-vicsek: error: cannot write an output: {exc.strerror}{where}",
                  file=sys.stderr)
            return EXIT_USAGE
    except KeyboardInterrupt as exc:
        print("delay-vicsek: interrupted", file=sys.stderr)
        return 128 + getattr(exc, "signum", signal.SIGINT)


if __name__ == "__main__":
    sys.exit(main())
