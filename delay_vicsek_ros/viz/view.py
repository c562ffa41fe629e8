"""``delay-vicsek view``: watch a running simulator live, in a window or as a movie.

A small rclpy node in the flock's namespace subscribes to the topics of :data:`TOPICS` (names
relative to the namespace, so ``--namespace /flockA`` reads ``/flockA/flock/poses``). Frames
arrive as raw CDR bytes and are decoded with ``msg_tools`` (no rclpy message objects on the hot
path); Φ(t) and κ(t) are computed from the poses with ``observables``, so the view works with no
analyzer running. The analyzer's quantities, when they are published, are shown as a read-out.
The provenance (latched) gives N, the box, the leaders and the run length; without it the view
falls back to what the frames show (open space, no leaders marked).

Frames are drawn with the same :class:`~.render.FlockCanvas` as ``animate``: a window shows them
(matplotlib), ``--headless --out movie.mp4`` encodes every received (``--stride``-th) frame.
"""
from __future__ import annotations

import json
import math
import os
import signal
import sys
import time
from collections import deque

import numpy as np

from ..errors import UserError
from .. import observables
from ..nodes import interface
from .render import FlockCanvas, Style

__all__ = ["TOPICS", "ANALYSIS_LABELS", "ViewError", "run_view", "LiveFlock"]

#: role -> (topic name relative to the flock's namespace, message type, QoS kind of the view's
#: subscription). Names and types come from the nodes' one interface table
#: (:mod:`..nodes.interface`); the QoS kinds are the view's own (see :func:`_qos`).
_ROLES = {"poses": (interface.POSES, "frames"), "provenance": (interface.PROVENANCE, "latched"),
          "status": (interface.STATUS, "events"),
          "polarization": (interface.POLARIZATION, "metrics"),
          "kappa": (interface.KAPPA, "metrics"), "kappa_mean": (interface.KAPPA_MEAN, "metrics"),
          "kappa_var": (interface.KAPPA_VAR, "metrics"),
          "response": (interface.RESPONSE, "metrics"),
          "relaxation_time": (interface.RELAXATION_TIME, "metrics")}
TOPICS: dict[str, tuple[str, str, str]] = {
    role: (name, interface.TOPICS[name].type, kind) for role, (name, kind) in _ROLES.items()}

#: analysis role -> label of the read-out line (roles absent here are not shown)
ANALYSIS_LABELS = {"kappa_mean": "⟨κ⟩", "kappa_var": "Var κ", "response": "⟨κ⟩/σ",
                   "relaxation_time": "t_R"}


class ViewError(UserError):
    """The view cannot start or got nothing to show (one line for the CLI)."""


def _qos(kind: str, depth: int):
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    if kind == "frames":  # reliable like the simulator's, deep enough to ride out a slow draw
        return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
    if kind in ("latched", "events"):
        return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)
    # analysis read-outs: best effort matches reliable and best-effort publishers alike
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                      reliability=ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.VOLATILE)


def _message_class(msgtype: str):
    import importlib

    pkg, _, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


class LiveFlock:
    """What the view has received: frames (decoded), the provenance, the analysis values and
    whether the simulator said ``finished``. Filled by subscription callbacks (raw bytes)."""

    def __init__(self, node, depth: int = 1000):
        import msg_tools

        self._msg_tools = msg_tools
        self.node = node
        self.frames: deque = deque()        # (stamp_ns, positions, headings), oldest first
        self.received = 0
        self.provenance: dict | None = None
        self.analysis: dict[str, float] = {}
        self.finished_step: int | None = None
        self.rejected = 0
        self.callbacks = 0                  # messages handled, of every topic
        self.topics = {}
        for role, (name, msgtype, kind) in TOPICS.items():
            handler = getattr(self, f"_on_{role}", None) or (
                lambda data, r=role: self._on_value(r, data))

            def cb(data, handler=handler):
                self.callbacks += 1
                handler(data)

            sub = node.create_subscription(_message_class(msgtype), name, cb, _qos(kind, depth),
                                           raw=True)
            self.topics[role] = sub.topic_name

    def _on_poses(self, data: bytes) -> None:
        try:
            frame = self._msg_tools.decode_pose_array(data)
        except self._msg_tools.MsgError as exc:
            self.rejected += 1
            self.node.get_logger().warning(f"frame rejected: {exc}")
            return
        self.frames.append((frame.stamp_ns, np.array(frame.positions), frame.headings))
        self.received += 1

    def _on_provenance(self, data: bytes) -> None:
        try:
            self.provenance = json.loads(self._msg_tools.decode_string(data))
        except (ValueError, self._msg_tools.MsgError):
            self.node.get_logger().warning("provenance is not JSON; ignored")

    def _on_status(self, data: bytes) -> None:
        try:
            event = json.loads(self._msg_tools.decode_string(data))
        except (ValueError, self._msg_tools.MsgError):
            return
        if isinstance(event, dict) and event.get("event") == "finished" and \
                isinstance(event.get("step"), int):
            self.finished_step = event["step"]

    def _on_value(self, role: str, data: bytes) -> None:
        try:
            self.analysis[role] = self._msg_tools.decode_float64(data)
        except self._msg_tools.MsgError:
            pass

    def readout(self) -> str:
        parts = [f"{label} = {self.analysis[role]:.4g}" for role, label in
                 ANALYSIS_LABELS.items() if role in self.analysis and
                 math.isfinite(self.analysis[role])]
        return "  ".join(parts)


class _Picture:
    """The canvas for the live frames: built from the provenance (or the first frame) and
    rebuilt, same pixel size, when the flock outgrows the panel or κ the strip."""

    def __init__(self, style: Style, n: int, provenance: dict | None, first_positions,
                 followed_spec, dt_ns: int):
        from ..params import make_params

        self.style = style
        self.n = n
        self.params = None
        leaders = np.zeros(0, np.int64)
        if provenance is not None:
            try:
                self.params = make_params(provenance["params"])
                leaders = np.asarray(provenance.get("leaders", []), np.int64)
            except (KeyError, TypeError, ValueError):
                self.params = None
        if self.params is not None and self.params.n_particles != n:
            self.params = None  # the provenance of another run
        self.leaders = leaders[(leaders >= 0) & (leaders < n)]
        if isinstance(followed_spec, str):
            self.followed = {"leaders": self.leaders, "none": np.zeros(0, np.int64),
                             "all": np.arange(n)}[followed_spec]
        else:
            self.followed = np.asarray([i for i in followed_spec if i < n], np.int64)
        p = self.params
        self.box = p.box_length if p is not None and p.periodic else None
        self.steps_end = p.steps if p is not None else 1000
        self.dt_ns = p.time_step_ns if p is not None else dt_ns
        c = np.asarray(first_positions).mean(axis=0)
        self.half = max(2.0, 1.5 * float(np.abs(np.asarray(first_positions) - c).max()))
        self.kappa_max = 1e-3
        self.canvas = None
        self._build()

    def _build(self) -> None:
        if self.box is not None:
            m = 0.02 * self.box
            limits = ((-m, self.box + m), (-m, self.box + m))
            labels = ("x / R", "y / R")
        else:
            limits = ((-self.half, self.half), (-self.half, self.half))
            labels = ("x − X(t) / R  (centre of mass)", "y − Y(t) / R")
        p = self.params
        title = "live" if p is None else (
            f"live: N = {p.n_particles}, τ = {p.delay}, η = {p.noise:g}, v0 = {p.speed:g}, "
            f"{p.leader_rule}")
        style = Style(**{**self.style.__dict__, "title": title, "x_label": labels[0],
                         "y_label": labels[1]})
        self.canvas = FlockCanvas(self.n, style, limits, box=self.box, leaders=self.leaders,
                                  followed=self.followed, steps_range=(0, self.steps_end),
                                  kappa_range=(-self.kappa_max, self.kappa_max),
                                  arrow_length=min(0.5, (limits[0][1] - limits[0][0]) / 30))

    def fit(self, positions: np.ndarray, step: int, kappa: float) -> np.ndarray:
        """Grow the panel, the time axis or the κ range if this frame needs it; returns the
        camera origin."""
        rebuild = False
        if self.box is None:
            origin = positions.mean(axis=0)
            spread = float(np.abs(positions - origin).max())
            if spread > self.half:
                self.half = spread * 1.5
                rebuild = True
        else:
            origin = np.zeros(2)
        if step > self.steps_end:
            self.steps_end = max(2 * self.steps_end, step)
            rebuild = True
        if math.isfinite(kappa) and abs(kappa) > self.kappa_max:
            self.kappa_max = abs(kappa) * 2
            rebuild = True
        if rebuild:
            self._build()
        return origin


def _parse(text, kind=int) -> float:
    """The number in ``text``, or -1 (out of every range) if it is none."""
    try:
        value = kind(text)
    except (TypeError, ValueError):
        return -1
    return value if math.isfinite(value) else -1


def run_view(args) -> int:
    """The ``view`` sub-command (see :mod:`.commands` for the flags)."""
    from .animate import AnimateError, AnimateOptions, check_options, style_options
    from .movie import MovieError, MovieWriter, check_writable

    try:
        style_kw = style_options(args)
        frames_max = _parse(args.frames)
        stride = _parse(args.stride)
        timeout = _parse(args.timeout, float)
        check_options(AnimateOptions(stride=max(stride, 1), **style_kw))
    except AnimateError as exc:
        raise ViewError(str(exc)) from None
    if frames_max < 0 or frames_max > 10 ** 9:
        raise ViewError(f"--frames = {args.frames!r} is out of range: valid range [0, 1e9]")
    if stride < 1 or stride > 10 ** 6:
        raise ViewError(f"--stride = {args.stride!r} is out of range: valid range [1, 1e6]")
    if not 0.1 <= timeout <= 1e6:
        raise ViewError(f"--timeout = {args.timeout!r} is out of range: valid range [0.1, 1e6]")
    ns = args.namespace or "/"
    if not ns.startswith("/"):
        ns = "/" + ns
    if args.headless and not args.out:
        raise ViewError("--headless needs --out MOVIE (.mp4, .webm or .gif)")
    if args.out:
        try:
            check_writable(args.out)
        except MovieError as exc:
            raise ViewError(str(exc)) from None
        if os.path.exists(args.out) and not args.force:
            raise ViewError(f"output {os.path.abspath(args.out)} exists; use --force to "
                            "overwrite it")
    window = None
    if not args.headless:
        window = _Window()

    style = Style(color=style_kw["color"], glyph=style_kw["glyph"], size=style_kw["size"],
                  dpi=style_kw["dpi"], rate_max=style_kw["rate_max"] or 0.05,
                  strip=style_kw["strip"])
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    stop = {"why": None}

    def on_signal(signum, frame):  # noqa: ARG001
        stop["why"] = signal.Signals(signum).name

    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    old_int = signal.signal(signal.SIGINT, on_signal)
    old_term = signal.signal(signal.SIGTERM, on_signal)
    movie = None
    node = None
    try:
        try:
            node = rclpy.create_node(f"viewer_{os.getpid()}", namespace=ns)
        except Exception as exc:  # rclpy's InvalidNamespaceException and friends
            raise ViewError(f"--namespace = {args.namespace!r} is not a valid ROS namespace: "
                            f"{exc}") from None
        live = LiveFlock(node)
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        print(f"view: waiting for frames on {live.topics['poses']}", file=sys.stderr,
              flush=True)
        picture = None
        history_steps: list[int] = []
        history_mean: list[np.ndarray] = []
        kappas: list[float] = []
        trail: deque = deque(maxlen=max(style_kw["trail"], 0) + 1)
        prev = None
        drawn = 0
        last_frame_wall = time.monotonic()
        first_wall = None
        while stop["why"] is None:
            # take everything that has arrived (one callback per spin_once), then draw
            executor.spin_once(timeout_sec=0.02)
            for _ in range(1000):
                before = live.callbacks
                executor.spin_once(timeout_sec=0.0)
                if live.callbacks == before:
                    break
            now = time.monotonic()
            if live.frames:
                last_frame_wall = now
                if first_wall is None:
                    first_wall = now
            if picture is None and live.frames and (live.provenance is not None or
                                                    now - first_wall > 2.0):
                stamp, pos0, _ = live.frames[0]
                picture = _Picture(style, pos0.shape[0], live.provenance, pos0,
                                   style_kw["follow"], 1_000_000_000)
                if args.out:
                    movie = MovieWriter(args.out, picture.canvas.width, picture.canvas.height,
                                        style_kw["fps"])
            if picture is not None:
                # headless: draw every frame; window: catch up by drawing only the newest
                while live.frames:
                    stamp, pos, head = live.frames.popleft()
                    step = int(round(stamp / picture.dt_ns))
                    mean = head.mean(axis=0)
                    kappa = float("nan")
                    if history_mean:
                        kappa = float(observables.curvature(np.stack([history_mean[-1],
                                                                      mean]))[0])
                    history_steps.append(step)
                    history_mean.append(mean)
                    kappas.append(kappa)
                    rates = None
                    if style.color == "rate" and prev is not None:
                        pair = np.stack([prev[1], head])
                        rates = observables.turning_rates(observables.heading_angles(pair))[0]
                        rates = rates / max(step - prev[0], 1)
                    prev = (step, head)
                    if len(picture.followed):
                        trail.append(pos[picture.followed].copy())
                    index = len(history_steps) - 1
                    if index % stride:
                        continue
                    if window is not None and movie is None and live.frames:
                        continue  # behind: skip to the newest frame
                    origin = picture.fit(pos, step, kappa)
                    means = np.asarray(history_mean)
                    phi = np.hypot(means[:, 0], means[:, 1])
                    tr = None
                    if style_kw["trail"] and len(trail) > 1:
                        tr = np.asarray(trail)
                        if picture.box is not None:
                            from .animate import break_wraps

                            tr = break_wraps(tr, picture.box)
                    rgba = picture.canvas.render(
                        step, pos, head, rates=rates, origin=origin, trail=tr,
                        phi=(np.asarray(history_steps), phi),
                        kappa=(np.asarray(history_steps), np.asarray(kappas)),
                        readout=live.readout())
                    if movie is not None:
                        movie.write(rgba)
                    if window is not None:
                        window.show(rgba)
                    drawn += 1
                    if frames_max and drawn >= frames_max:
                        stop["why"] = "frames"
                        break
            if window is not None:
                if not window.alive():
                    stop["why"] = "window closed"
                window.idle()
            if live.finished_step is not None and not live.frames and history_steps and \
                    history_steps[-1] >= live.finished_step and picture is not None:
                stop["why"] = "finished"
            if now - last_frame_wall > timeout:
                if not history_steps:
                    raise ViewError(f"no frame on {live.topics['poses']} within {timeout:g} s "
                                    "(is a simulator running in this namespace and ROS "
                                    "domain?)")
                stop["why"] = "timeout"
        if movie is not None:
            path = movie.close()
            movie = None
            print(f"movie: {path} ({drawn} frames of {live.received} received; steps "
                  f"{history_steps[0]}..{history_steps[-1]}; stopped: {stop['why']})")
        else:
            print(f"view: {drawn} frames drawn of {live.received} received; stopped: "
                  f"{stop['why']}")
        return 0
    finally:
        if movie is not None:
            movie._discard()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        signal.signal(signal.SIGINT, old_int)
        signal.signal(signal.SIGTERM, old_term)


class _Window:
    """A matplotlib window showing the rendered frames (an interactive backend is needed)."""

    def __init__(self):
        import matplotlib

        try:
            import matplotlib.pyplot as plt
        except ImportError as exc:
            raise ViewError(f"no matplotlib window available ({exc}): use --headless --out "
                            "movie.mp4") from None
        backend = matplotlib.get_backend().lower()
        if backend in ("agg", "pdf", "ps", "svg", "cairo", "template") or \
                backend.startswith("module://matplotlib_inline"):
            raise ViewError(f"no display for a window (matplotlib backend {backend!r}; "
                            "DISPLAY unset?): use --headless --out movie.mp4")
        self.plt = plt
        self.fig = None
        self.image = None

    def show(self, rgba: np.ndarray) -> None:
        plt = self.plt
        if self.fig is None:
            h, w = rgba.shape[:2]
            self.fig = plt.figure(figsize=(w / 100, h / 100), dpi=100)
            self.fig.canvas.manager.set_window_title("delay-vicsek view")
            ax = self.fig.add_axes((0, 0, 1, 1))
            ax.set_axis_off()
            self.image = ax.imshow(np.array(rgba), interpolation="nearest")
            plt.show(block=False)
        else:
            self.image.set_data(np.array(rgba))
        self.fig.canvas.draw_idle()

    def idle(self) -> None:
        if self.fig is not None:
            self.fig.canvas.flush_events()

    def alive(self) -> bool:
        return self.fig is None or self.plt.fignum_exists(self.fig.number)
