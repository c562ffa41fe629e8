"""``delay-vicsek animate BAG --out flock.mp4``: a movie of a recorded flock.

The bag is read twice through ``msg_tools`` (with the offline analysis's
:func:`~delay_vicsek_ros.experiments.summaries.read_bag_run`: message counts checked, parameters
and leaders from the provenance): a first pass computes Φ(t) and κ(t) (``observables``) for every
frame of the time window, the trails of the followed particles, the camera and the colour range;
the second pass draws every ``stride``-th frame with :class:`~.render.FlockCanvas` and encodes it
with :class:`~.movie.MovieWriter` (a temporary file renamed at the end: no partial movie).
Memory stays O(N + frames).
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Callable, NamedTuple, Sequence

import numpy as np

from ..errors import UserError
from .. import observables
from .movie import MovieError, MovieWriter, check_writable
from .render import COLOR_MODES, GLYPHS, FlockCanvas, Style

__all__ = ["AnimateError", "AnimateOptions", "AnimateResult", "animate", "parse_window",
           "style_options",
           "parse_follow", "parse_size", "CAMERAS"]

#: camera modes: ``box`` the periodic box (the only one for periodic runs); ``flock`` centred on
#: the centre of mass of the frame; ``follow`` centred on the mean of the followed particles;
#: ``fixed`` limits that hold every position of the window.
CAMERAS = ("box", "flock", "follow", "fixed")


class AnimateError(UserError):
    """Bad animate options or a bag that cannot be animated (one line for the CLI)."""


@dataclass
class AnimateOptions:
    """Options of :func:`animate` (the CLI flags of the same names).

    color: ``heading`` | ``rate`` (θ̇_i in rad/step); glyph: ``arrow`` | ``dot``;
    trail: frames of trail behind each followed particle (0 = none); follow: ``leaders``,
    ``none``, ``all`` or particle indices; stride: draw every k-th frame of the bag; fps: frames
    per second of the movie; size: (width, height) in inches; dpi: pixels per inch;
    window: (first step, last step) inclusive, None for an open end; camera: see
    :data:`CAMERAS` (None: ``box`` for a periodic run, else ``flock``); rate_max: colour range
    of θ̇_i in rad/step (None: the median over the drawn frames of the per-frame 99 % quantile
    of |θ̇_i|, so that a spreading signal stays visible as it weakens; larger rates saturate);
    strip: draw the Φ(t)/κ(t) strip.
    """

    color: str = "heading"
    glyph: str = "arrow"
    trail: int = 0
    follow: str | Sequence[int] = "leaders"
    stride: int = 1
    fps: float = 30.0
    size: tuple[float, float] = (8.0, 4.5)
    dpi: float = 100.0
    window: tuple[int | None, int | None] = (None, None)
    camera: str | None = None
    rate_max: float | None = None
    strip: bool = True


class AnimateResult(NamedTuple):
    path: str
    frames: int               # frames written
    steps: np.ndarray         # the step of each frame written
    width: int
    height: int
    leaders: np.ndarray
    seconds: float


# ------------------------------------------------------------------------------ parsing
def parse_window(text: str | None) -> tuple[int | None, int | None]:
    """``"A:B"`` (steps, inclusive; either side may be empty) -> (A or None, B or None)."""
    if text is None or text == "":
        return None, None
    lo, sep, hi = text.partition(":")
    try:
        a = int(lo) if lo.strip() else None
        b = int(hi) if hi.strip() else None
    except ValueError:
        a = b = -1
    if not sep or (a is not None and a < 0) or (b is not None and b < 0) or \
            (a is not None and b is not None and b < a):
        raise AnimateError(f"--window = {text!r} is not valid: expected FIRST:LAST steps with "
                           "0 <= FIRST <= LAST (either may be empty)")
    return a, b


def parse_follow(text: str) -> str | list[int]:
    """``leaders`` | ``none`` | ``all`` | comma-separated particle indices."""
    t = text.strip()
    if t in ("leaders", "none", "all"):
        return t
    try:
        idx = [int(x) for x in t.split(",") if x.strip()]
    except ValueError:
        idx = []
    if not idx or min(idx) < 0:
        raise AnimateError(f"--follow = {text!r} is not valid: expected leaders, none, all or "
                           "comma-separated particle indices >= 0")
    return idx


def parse_size(text: str) -> tuple[float, float]:
    """``WxH`` in inches, each in [1, 40]."""
    try:
        w, h = (float(v) for v in text.lower().split("x"))
    except ValueError:
        w = h = -1.0
    if not (1.0 <= w <= 40.0 and 1.0 <= h <= 40.0):
        raise AnimateError(f"--size = {text!r} is not valid: expected WIDTHxHEIGHT in inches, "
                           "each in [1, 40] (e.g. 8x4.5)")
    return w, h


def style_options(args) -> dict:
    """The drawing options of ``animate`` and ``view`` from their parsed command line (checked
    by :class:`AnimateOptions`)."""
    from ..cli_args import number

    return dict(color=args.color, glyph=args.glyph, trail=number(args.trail, "--trail", int),
                follow=parse_follow(args.follow), fps=number(args.fps, "--fps"),
                size=parse_size(args.size), dpi=number(args.dpi, "--dpi"),
                rate_max=None if args.rate_max is None else number(args.rate_max, "--rate-max"),
                strip=not args.no_strip)


def check_options(opts: AnimateOptions) -> None:
    """AnimateError naming the option and its valid values for a style option out of range."""
    if opts.color not in COLOR_MODES:
        raise AnimateError(f"--color = {opts.color!r} is not valid: expected one of "
                           f"{', '.join(COLOR_MODES)}")
    if opts.glyph not in GLYPHS:
        raise AnimateError(f"--glyph = {opts.glyph!r} is not valid: expected one of "
                           f"{', '.join(GLYPHS)}")
    if opts.camera is not None and opts.camera not in CAMERAS:
        raise AnimateError(f"--camera = {opts.camera!r} is not valid: expected one of "
                           f"{', '.join(CAMERAS)}")
    for name, value, lo, hi in (("--stride", opts.stride, 1, 10 ** 9),
                                ("--trail", opts.trail, 0, 10 ** 6)):
        if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
            raise AnimateError(f"{name} = {value!r} is out of range: valid range [{lo}, {hi}]")
    if not (isinstance(opts.fps, (int, float)) and 0.1 <= opts.fps <= 240):
        raise AnimateError(f"--fps = {opts.fps!r} is out of range: valid range [0.1, 240]")
    if not (isinstance(opts.dpi, (int, float)) and 20 <= opts.dpi <= 600):
        raise AnimateError(f"--dpi = {opts.dpi!r} is out of range: valid range [20, 600]")
    if opts.rate_max is not None and not (math.isfinite(opts.rate_max) and opts.rate_max > 0):
        raise AnimateError(f"--rate-max = {opts.rate_max!r} is out of range: valid range "
                           "(0, inf)")


# ------------------------------------------------------------------------------ helpers
def _rates(prev_head: np.ndarray, head: np.ndarray, gap: int) -> np.ndarray:
    """θ̇_i in rad per step between two frames ``gap`` steps apart (observables' θ_i and
    θ̇_i: unwrapped angle difference)."""
    pair = np.stack([prev_head, head])
    return observables.turning_rates(observables.heading_angles(pair))[0] / max(gap, 1)


def break_wraps(track: np.ndarray, box: float | None) -> np.ndarray:
    """(K, F, 2) positions -> the same with NaN rows where a particle jumps across the periodic
    box (so a trail is not drawn through the box)."""
    if box is None or len(track) < 2:
        return track
    jump = np.abs(np.diff(track, axis=0)).max(axis=2) > box / 2  # (K-1, F)
    if not jump.any():
        return track
    out = np.array(track, dtype=np.float64)
    k, f = np.nonzero(jump)
    out[k, f] = np.nan  # drop the point before the jump: the line breaks there
    return out


class _Pass1(NamedTuple):
    steps: np.ndarray          # (T,) every frame in the window
    phi: np.ndarray            # (T,)
    kappa: np.ndarray          # (T,) κ between frame t-1 and t (NaN at the first frame)
    centres: np.ndarray        # (T, 2) camera centre per frame
    followed_xy: np.ndarray    # (T, F, 2)
    extent: tuple              # ((x0, x1), (y0, y1)) in panel coordinates
    rate_max: float
    rendered: np.ndarray       # (R,) indices into steps of the frames to draw


def _first_pass(run, opts: AnimateOptions, followed: np.ndarray, camera: str,
                progress: Callable[[int], None] | None) -> _Pass1:
    from ..experiments.summaries import bag_frames

    lo, hi = opts.window
    steps, means, centres, fxy = [], [], [], []
    lo_xy = np.full(2, np.inf)
    hi_xy = np.full(2, -np.inf)
    radius = 0.0
    quantiles: list[float] = []
    prev = None
    count = 0
    want_rates = opts.color == "rate" and opts.rate_max is None
    for step, pos, head in bag_frames(run):
        if lo is not None and step < lo:
            prev = (step, head.copy()) if want_rates else None
            continue
        if hi is not None and step > hi:
            break
        steps.append(step)
        means.append(head.mean(axis=0))
        if camera == "flock":
            centre = pos.mean(axis=0)
        elif camera == "follow":
            centre = pos[followed].mean(axis=0)
        else:
            centre = np.zeros(2)
        centres.append(centre)
        fxy.append(pos[followed].copy())
        if camera in ("flock", "follow"):
            radius = max(radius, float(np.abs(pos - centre).max()))
        elif camera == "fixed":
            np.minimum(lo_xy, pos.min(axis=0), out=lo_xy)
            np.maximum(hi_xy, pos.max(axis=0), out=hi_xy)
        if want_rates and (count % opts.stride == 0) and prev is not None:
            r = np.abs(_rates(prev[1], head, step - prev[0]))
            quantiles.append(float(np.quantile(r, 0.99)))
        if want_rates:
            prev = (step, head.copy())
        count += 1
        if progress is not None:
            progress(count)
    if not steps:
        raise AnimateError(f"bag '{run.path}' has no frame in --window "
                           f"{'' if lo is None else lo}:{'' if hi is None else hi} (its "
                           "/flock/poses frames cover other steps)")
    steps_a = np.asarray(steps, np.int64)
    mean = np.asarray(means)
    phi = np.hypot(mean[:, 0], mean[:, 1])
    kappa = np.full(len(steps_a), np.nan)
    if len(steps_a) > 1:
        kappa[1:] = observables.curvature(mean)
    p = run.params
    if camera == "box":
        L = p.box_length
        m = 0.02 * L
        extent = ((-m, L + m), (-m, L + m))
    elif camera == "fixed":
        c = (lo_xy + hi_xy) / 2
        half = max(float((hi_xy - lo_xy).max()) / 2 * 1.05, 2.0 * p.radius)
        extent = ((c[0] - half, c[0] + half), (c[1] - half, c[1] + half))
    else:
        half = max(radius * 1.08, 2.0 * p.radius)
        extent = ((-half, half), (-half, half))
    rate_max = float(np.median(quantiles)) if quantiles else 0.0
    if opts.rate_max is not None:
        rate_max = opts.rate_max
    elif not rate_max > 0:
        rate_max = max(abs(p.turn_angle), 1e-6)
    rendered = np.arange(0, len(steps_a), opts.stride)
    return _Pass1(steps_a, phi, kappa, np.asarray(centres), np.asarray(fxy), extent,
                  rate_max, rendered)


def _strip_range(values: np.ndarray, floor: tuple[float, float] | None = None) -> tuple:
    v = values[np.isfinite(values)]
    if not len(v):
        return floor or (-1.0, 1.0)
    a, b = float(v.min()), float(v.max())
    pad = max((b - a) * 0.08, 1e-9 + 1e-3 * max(abs(a), abs(b)))
    return a - pad, b + pad


# ------------------------------------------------------------------------------ animate
def animate(bag: str | os.PathLike, out: str | os.PathLike, options: AnimateOptions | None = None,
            *, overwrite: bool = False, progress: Callable[[str, int, int], None] | None = None
            ) -> AnimateResult:
    """Render the bag ``bag`` as the movie ``out`` (.mp4, .webm or .gif).

    Raises :class:`AnimateError` (bad options, no frame in the window, existing output without
    ``overwrite``), :class:`~.movie.MovieError` (unwritable output), ``msg_tools.BagError`` or
    ``SummaryError`` (a bag that cannot be read). ``progress(phase, done, total)`` is called as
    frames are read (phase ``read``) and drawn (``draw``).
    """
    import time

    from ..experiments.summaries import bag_frames, read_bag_run

    opts = options or AnimateOptions()
    check_options(opts)
    out = os.path.abspath(os.fspath(out))
    check_writable(out)
    if os.path.exists(out) and not overwrite:
        raise AnimateError(f"output {out} exists; use --force to overwrite it")
    t_start = time.perf_counter()
    run = read_bag_run(bag)
    p = run.params
    n = p.n_particles
    leaders = run.leaders[(run.leaders >= 0) & (run.leaders < n)]
    if isinstance(opts.follow, str):
        followed = {"leaders": leaders, "none": np.zeros(0, np.int64),
                    "all": np.arange(n)}[opts.follow]
    else:
        followed = np.asarray(opts.follow, np.int64)
        if followed.max() >= n:
            raise AnimateError(f"--follow index {int(followed.max())} is out of range: the bag "
                               f"has N = {n} particles (valid range [0, {n - 1}])")
    camera = opts.camera or ("box" if p.periodic else "flock")
    if p.periodic and camera != "box":
        raise AnimateError(f"--camera = {camera!r} is not valid for a periodic run: only 'box'")
    if not p.periodic and camera == "box":
        raise AnimateError("--camera = 'box' needs a periodic run (this bag's boundary is open):"
                           " use flock, follow or fixed")
    if camera == "follow" and not len(followed):
        raise AnimateError("--camera = 'follow' needs particles to follow (--follow)")
    total = int(run.counts.get("/flock/poses", 0))

    def report(phase, count):
        return None if progress is None else (lambda k: progress(phase, k, count))

    first = _first_pass(run, opts, followed, camera, report("read", total))
    relative = camera in ("flock", "follow")
    what = "centre of mass" if camera == "flock" else "followed particles"
    style = Style(color=opts.color, glyph=opts.glyph, size=opts.size, dpi=opts.dpi,
                  rate_max=first.rate_max, strip=opts.strip,
                  title=(f"N = {n}, τ = {p.delay}, η = {p.noise:g}, v0 = {p.speed:g}, "
                         f"{p.leader_rule}" + (f" φ = {p.turn_angle:g}"
                                               if p.leader_rule != "none" else "")),
                  x_label=f"x − X(t) / R  ({what})" if relative else "x / R",
                  y_label="y − Y(t) / R" if relative else "y / R")
    canvas = FlockCanvas(n, style, first.extent, box=p.box_length if p.periodic else None,
                         leaders=leaders, followed=followed,
                         steps_range=(int(first.steps[0]), int(first.steps[-1])),
                         phi_range=_strip_range(first.phi), kappa_range=_strip_range(first.kappa),
                         arrow_length=min(0.5 * p.radius,
                                          (first.extent[0][1] - first.extent[0][0]) / 30))
    box = p.box_length if p.periodic else None
    trail_all = None
    if opts.trail:  # comoving trails when the camera moves: r(t') - centre(t')
        trail_all = break_wraps(first.followed_xy, box)
        if relative:
            trail_all = trail_all - first.centres[:, None, :]
    render_set = set(int(i) for i in first.rendered)
    index_of = {int(s): i for i, s in enumerate(first.steps)}
    dt = p.time_step
    written_steps = []
    draw_report = report("draw", len(first.rendered))
    with MovieWriter(out, canvas.width, canvas.height, opts.fps) as movie:
        prev = None
        for step, pos, head in bag_frames(run):
            i = index_of.get(int(step))
            if i is None:
                if opts.window[1] is not None and step > opts.window[1]:
                    break
                prev = (step, head) if opts.color == "rate" else None
                continue
            if i in render_set:
                rates = None
                if opts.color == "rate" and prev is not None:
                    rates = _rates(prev[1], head, step - prev[0])
                trail = None
                if trail_all is not None:
                    trail = trail_all[max(0, i - opts.trail):i + 1]
                    if relative:  # render() subtracts the current origin again
                        trail = trail + first.centres[i]
                k = i + 1
                rgba = canvas.render(step, pos, head, rates=rates,
                                     origin=first.centres[i] if relative else (0.0, 0.0),
                                     trail=trail, phi=(first.steps[:k], first.phi[:k]),
                                     kappa=(first.steps[:k], first.kappa[:k]),
                                     time_step=dt)
                movie.write(rgba)
                written_steps.append(int(step))
                if draw_report is not None:
                    draw_report(len(written_steps))
            if opts.color == "rate":
                prev = (step, head.copy())
    return AnimateResult(out, len(written_steps), np.asarray(written_steps, np.int64),
                         canvas.width, canvas.height, leaders, time.perf_counter() - t_start)


__all__ += ["MovieError"]
