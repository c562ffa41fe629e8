"""The ``animate`` and ``view`` sub-commands of ``delay-vicsek`` (registered by cli.py).

    delay-vicsek animate BAG --out flock.mp4|.webm|.gif [--color heading|rate] [--glyph arrow|dot]
        [--trail K] [--follow leaders|none|all|I,J,..] [--camera box|flock|follow|fixed]
        [--stride K] [--fps F] [--size WxH] [--dpi D] [--window FIRST:LAST] [--rate-max X]
        [--no-strip] [--force] [--quiet]
    delay-vicsek view [--namespace /flockA] [--headless --out movie.mp4 [--frames K]] ...

Bad input raises ``UserError`` (one line, exit status 2); no partial movie is left behind.
"""
from __future__ import annotations

import os

from ..cli_args import number, phase_progress
from ..errors import UserError

__all__ = ["register", "cmd_animate", "cmd_view"]


def cmd_animate(args) -> int:
    import msg_tools

    from .animate import AnimateOptions, animate, parse_window, style_options

    if not os.path.exists(args.bag):
        raise UserError(f"no bag at '{args.bag}'")
    update, close = phase_progress(args.quiet)
    try:
        opts = AnimateOptions(stride=number(args.stride, "--stride", int),
                              window=parse_window(args.window), camera=args.camera,
                              **style_options(args))
        res = animate(args.bag, args.out, opts, overwrite=args.force, progress=update)
    except msg_tools.MsgError as exc:
        raise UserError(f"bag '{args.bag}': {exc}") from None
    finally:
        close()
    span = f"steps {res.steps[0]}..{res.steps[-1]}" if res.frames else "no frame"
    print(f"movie: {res.path} ({res.frames} frames, {span}, {res.width}x{res.height} px, "
          f"{res.frames / opts.fps:.1f} s at {opts.fps:g} fps; rendered in {res.seconds:.1f} s)")
    return 0


def cmd_view(args) -> int:
    from .view import run_view

    return run_view(args)


def _style_arguments(p) -> None:
    p.add_argument("--color", default="heading", choices=("heading", "rate"),
                   help="colour particles by heading θ_i or by turning rate θ̇_i (Sec. V's "
                        "signal) [heading]")
    p.add_argument("--glyph", default="arrow", choices=("arrow", "dot"),
                   help="draw particles as arrows along their heading or as dots [arrow]")
    p.add_argument("--trail", default="0", metavar="K",
                   help="trail of the last K frames behind each followed particle [0]")
    p.add_argument("--follow", default="leaders", metavar="WHO",
                   help="particles to mark and trail: leaders, none, all or indices 0,5,17 "
                        "[leaders]")
    p.add_argument("--fps", default="30", help="frames per second of the movie [30]")
    p.add_argument("--size", default="8x4.5", metavar="WxH",
                   help="frame size in inches [8x4.5]")
    p.add_argument("--dpi", default="100", help="pixels per inch [100: 800x450 px]")
    p.add_argument("--rate-max", metavar="X",
                   help="colour range of θ̇_i in rad/step for --color rate [auto]")
    p.add_argument("--no-strip", action="store_true", help="no Φ(t)/κ(t) strip")


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "animate", help="render a bag as a movie (.mp4, .webm or .gif)",
        description="Draw the flock of a bag frame by frame (arrows or dots coloured by "
                    "heading or turning rate, leaders in green, trails, the periodic box) "
                    "beside Φ(t) and κ(t) up to the current frame, and encode it with PyAV. "
                    "The movie is written to a temporary file and renamed when complete.")
    p.add_argument("bag", metavar="BAG", help="bag directory (rosbag2, MCAP)")
    p.add_argument("--out", required=True, help="movie path: .mp4 (H.264), .webm (VP9), .gif")
    _style_arguments(p)
    p.add_argument("--stride", default="1", metavar="K",
                   help="draw every K-th frame of the bag [1]")
    p.add_argument("--window", metavar="FIRST:LAST",
                   help="only steps FIRST..LAST (inclusive; either may be empty) [all]")
    p.add_argument("--camera", choices=("box", "flock", "follow", "fixed"),
                   help="box: the periodic box (periodic runs); flock: centred on the centre "
                        "of mass; follow: on the followed particles; fixed: limits holding "
                        "every position [box if periodic, else flock]")
    p.add_argument("--force", action="store_true", help="overwrite an existing movie")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_animate)

    p = subparsers.add_parser(
        "view", help="watch a running simulator live (window, or --headless --out movie)",
        description="Subscribe to FLOCK/flock/poses (raw CDR, decoded with msg_tools) and the "
                    "analysis topics of a running simulator in the namespace --namespace, and "
                    "show the flock with Φ(t) and κ(t) in a matplotlib window, or with "
                    "--headless write the same frames to a movie. Φ and κ are computed from "
                    "the poses themselves when no analyzer publishes them.")
    p.add_argument("--namespace", default="/", help="namespace of the flock's topics [/]")
    p.add_argument("--headless", action="store_true",
                   help="no window: write the frames to --out")
    p.add_argument("--out", help="movie path for --headless (.mp4, .webm, .gif)")
    p.add_argument("--frames", default="0", metavar="K",
                   help="stop after K frames (0: at the simulator's 'finished' event or "
                        "Ctrl-C) [0]")
    p.add_argument("--stride", default="1", metavar="K",
                   help="draw every K-th received frame [1]")
    p.add_argument("--timeout", default="30", metavar="S",
                   help="give up when no frame arrives for S seconds of wall time [30]")
    p.add_argument("--force", action="store_true", help="overwrite an existing movie")
    _style_arguments(p)
    p.set_defaults(func=cmd_view)
