"""One picture of the flock per frame, drawn with matplotlib's Agg canvas (no display needed).

:class:`FlockCanvas` lays out the flock panel (particles as arrows or dots coloured by heading θ_i
or by turning rate θ̇_i, leaders marked, trails of followed particles, the periodic box) beside a
strip with Φ(t) and κ(t) up to the current frame. Everything static (axes, ticks, labels, box,
colour bar) is drawn once; each frame restores that background and draws only the artists that
change (``set_offsets`` / ``set_UVC`` / ``set_data``), then hands out the RGB pixels. ``animate``
(frames from a bag) and ``view`` (frames from a live simulator) both draw through it, so a movie
and the live window show the same picture.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["FlockCanvas", "Style", "LEADER_RGB", "COLOR_MODES", "GLYPHS", "heading_cmap", "rate_cmap", "envelope"]

#: RGB of the leader marker: a green that neither colour map (heading_cmap, rate_cmap) contains, so a
#: leader can be found in a frame by its colour (the tests do).
LEADER_RGB = (0, 170, 0)
COLOR_MODES = ("heading", "rate")
GLYPHS = ("arrow", "dot")


@dataclass
class Style:
    """How the flock is drawn.

    color: ``heading`` (θ_i = atan2(h_y, h_x), cyclic map, rad) or ``rate`` (θ̇_i, rad/step,
        diverging map on [−rate_max, rate_max]).
    glyph: ``arrow`` (one arrow per particle along its heading) or ``dot``.
    size: figure size (width, height) in inches; dpi: pixels per inch (both rounded so that the
        frame has an even number of pixels each way, as H.264/VP9 need).
    strip: draw the Φ(t) / κ(t) strip.
    """

    color: str = "heading"
    glyph: str = "arrow"
    size: tuple[float, float] = (8.0, 4.5)
    dpi: float = 100.0
    rate_max: float = 0.05
    strip: bool = True
    title: str = ""
    x_label: str = "x / R"
    y_label: str = "y / R"


def heading_cmap():
    """A cyclic colour map of the heading θ ∈ [−π, π]: red along +x (θ = 0), orange at π/2,
    blue at ±π, purple at −π/2. It holds no green, so the leader marker stays unique."""
    from matplotlib.colors import LinearSegmentedColormap

    stops = [(0.0, "#2b3f99"), (0.25, "#8e3fae"), (0.5, "#c8302a"), (0.75, "#e8871e"),
             (1.0, "#2b3f99")]
    return LinearSegmentedColormap.from_list("delay_vicsek_heading", stops, N=512)


def envelope(x: np.ndarray, y: np.ndarray, bins: int) -> tuple[np.ndarray, np.ndarray]:
    """A line of more than 2·``bins`` points reduced to its minimum and maximum in each of
    ``bins`` equal runs of points (in order), so that drawing it costs O(bins) and looks the
    same at one bin per pixel column."""
    x = np.asarray(x, np.float64)
    y = np.asarray(y, np.float64)
    n = len(x)
    if bins < 1 or n <= 2 * bins:
        return x, y
    edges = np.linspace(0, n, bins + 1).astype(np.int64)[:-1]
    yy = np.where(np.isfinite(y), y, np.nan)
    lo = np.fmin.reduceat(yy, edges)
    hi = np.fmax.reduceat(yy, edges)
    xs = x[edges]
    out_x = np.repeat(xs, 2)
    out_y = np.column_stack([lo, hi]).ravel()
    return out_x, out_y


def rate_cmap():
    """A diverging map of the turning rate θ̇: blue (clockwise) - grey (0) - red
    (anticlockwise); grey rather than white at 0 so that resting particles stay visible."""
    from matplotlib.colors import LinearSegmentedColormap

    stops = [(0.0, "#1f4e9c"), (0.5, "#9d9d9d"), (1.0, "#b5161f")]
    return LinearSegmentedColormap.from_list("delay_vicsek_rate", stops, N=512)


class _Darts:
    """Factory of a collection of one dart (arrow) path drawn N times, each with its own
    rotation: the per-item affine transforms are set directly, so Agg's path-collection
    renderer draws all N in one C call (``quiver`` rebuilds N Path objects per frame, 4x
    slower)."""

    def __new__(cls, ax, n: int, *, cmap, vmin, vmax):
        from matplotlib.collections import Collection
        from matplotlib.path import Path
        from matplotlib.transforms import IdentityTransform

        dart = Path([(1.0, 0.0), (-0.8, 0.55), (-0.4, 0.0), (-0.8, -0.55), (1.0, 0.0)],
                    [Path.MOVETO, Path.LINETO, Path.LINETO, Path.LINETO, Path.CLOSEPOLY])

        class Darts(Collection):
            def get_paths(self):
                return [dart]

            def set_headings(self, headings: np.ndarray, half_length_px: float) -> None:
                h = np.asarray(headings, np.float64) * half_length_px
                t = np.zeros((len(h), 3, 3))
                t[:, 0, 0] = h[:, 0]
                t[:, 0, 1] = -h[:, 1]
                t[:, 1, 0] = h[:, 1]
                t[:, 1, 1] = h[:, 0]
                t[:, 2, 2] = 1.0
                self._transforms = t
                self.stale = True

        coll = Darts(offsets=np.zeros((n, 2)), offset_transform=ax.transData, cmap=cmap,
                     edgecolors="none", linewidths=0.0)
        coll.set_transform(IdentityTransform())
        coll.set_clim(vmin, vmax)
        coll.set_array(np.zeros(n))
        coll.set_headings(np.tile([1.0, 0.0], (n, 1)), 1.0)
        ax.add_collection(coll, autolim=False)
        return coll


class FlockCanvas:
    """A figure with the flock panel and the Φ/κ strip, drawn frame by frame.

    limits: ((x0, x1), (y0, y1)) of the flock panel in R (equal aspect; positions are drawn
        minus the frame's ``origin``). box: the periodic box side L (drawn as a square from
        (0, 0)) or None. leaders, followed: particle indices. steps_range: (t0, t1) of the strip's
        time axis; phi_range, kappa_range: its y ranges (None: [0, 1.02] and ±1e-3).
    """

    def __init__(self, n: int, style: Style, limits, *, box: float | None = None,
                 leaders=(), followed=(), steps_range=(0, 1), phi_range=None,
                 kappa_range=None, arrow_length: float | None = None):
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
        from matplotlib.patches import Rectangle

        self.n = int(n)
        self.style = style
        w_in, h_in = style.size
        self.width = 2 * max(8, int(round(w_in * style.dpi / 2)))
        self.height = 2 * max(8, int(round(h_in * style.dpi / 2)))
        fig = Figure(figsize=(self.width / style.dpi, self.height / style.dpi), dpi=style.dpi)
        self.canvas = FigureCanvasAgg(fig)
        self.figure = fig
        (x0, x1), (y0, y1) = limits
        aspect = self.width / self.height
        flock_h = 0.84
        flock_w = flock_h / aspect * (x1 - x0) / (y1 - y0)
        if not style.strip:
            flock_w = min(flock_w, 0.8)
        left = 0.075 if style.strip else max(0.075, (0.92 - flock_w) / 2)
        ax = fig.add_axes((left, 0.1, flock_w, flock_h))
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlabel(style.x_label, fontsize=8, labelpad=1)
        ax.set_ylabel(style.y_label, fontsize=8, labelpad=1)
        ax.tick_params(labelsize=7, pad=1.5)
        if style.title:
            ax.set_title(style.title, fontsize=7, loc="right", pad=3)
        self.ax = ax
        if box is not None:
            ax.add_patch(Rectangle((0.0, 0.0), box, box, fill=False, lw=1.0, ec="0.3"))

        if style.color == "rate":
            cmap, vmin, vmax = rate_cmap(), -style.rate_max, style.rate_max
            clabel = "turning rate θ̇ᵢ [rad/step]"
        else:
            cmap, vmin, vmax = heading_cmap(), -math.pi, math.pi
            clabel = "heading θᵢ [rad]"
        zeros = np.zeros(self.n)
        span = max(x1 - x0, y1 - y0)
        if style.glyph == "arrow":
            self._arrow_length = arrow_length if arrow_length is not None else span / 45.0
            self.particles = _Darts(ax, self.n, cmap=cmap, vmin=vmin, vmax=vmax)
        else:
            size = max(1.5, min(12.0, 2000.0 / max(self.n, 1)))
            self.particles = ax.scatter(zeros, zeros, c=zeros, s=size, cmap=cmap, vmin=vmin,
                                        vmax=vmax, linewidths=0)
        pos = ax.get_position()
        cax = fig.add_axes((pos.x1 + 0.006, pos.y0, 0.012, pos.height))
        cb = fig.colorbar(self.particles, cax=cax)
        cb.ax.tick_params(labelsize=6, pad=1)
        cb.set_label(clabel, fontsize=7, labelpad=2)
        if style.color == "heading":
            cb.set_ticks([-math.pi, -math.pi / 2, 0, math.pi / 2, math.pi],
                         labels=["−π", "−π/2", "0", "π/2", "π"])

        self.leaders = np.asarray(leaders, np.int64)
        self.followed = np.asarray(followed, np.int64)
        self.trail = ax.plot([], [], "-", lw=0.9, color="k", alpha=0.55)[0]
        self.rings = ax.scatter(np.zeros(len(self.followed)), np.zeros(len(self.followed)),
                                s=46, facecolors="none", edgecolors="k", linewidths=0.9)
        leader_rgb = tuple(c / 255 for c in LEADER_RGB)
        self.leader_marks = ax.scatter(np.zeros(len(self.leaders)),
                                       np.zeros(len(self.leaders)), s=64, color=leader_rgb,
                                       edgecolors="none", zorder=5, label="leader")
        # above the panel, so that it never hides a particle
        self.clock = ax.text(0.0, 1.0 + 6.0 / (flock_h * self.height), "",
                             transform=ax.transAxes, ha="left", va="bottom", fontsize=8)
        dynamic = [self.trail, self.particles, self.rings, self.leader_marks, self.clock]

        self.phi_line = self.kappa_line = self.readout = None
        if style.strip:
            # room for the colour bar and its labels: 1.2 in, less in a narrow frame
            sx = pos.x1 + min(1.2 * style.dpi / self.width, max(0.06, 0.865 - pos.x1))
            sw = 0.985 - sx
            bx = fig.add_axes((sx, 0.57, sw, 0.37))
            kx = fig.add_axes((sx, 0.1, sw, 0.37), sharex=bx)
            t0, t1 = steps_range
            bx.set_xlim(t0, max(t1, t0 + 1))
            bx.set_ylim(*(phi_range or (0.0, 1.02)))
            kx.set_ylim(*(kappa_range or (-1e-3, 1e-3)))
            bx.set_ylabel("Φ(t)", fontsize=8, labelpad=1)
            kx.set_ylabel("κ(t)", fontsize=8, labelpad=1)
            kx.set_xlabel("step t", fontsize=8, labelpad=1)
            for a in (bx, kx):
                a.tick_params(labelsize=7, pad=1.5)
                a.grid(alpha=0.3)
                a.ticklabel_format(axis="y", style="sci", scilimits=(-3, 4))
                a.yaxis.get_offset_text().set_fontsize(6)
            bx.tick_params(labelbottom=False)
            kx.axhline(0.0, color="0.5", lw=0.6)
            self.phi_line = bx.plot([], [], lw=1.1, color="tab:blue")[0]
            self.kappa_line = kx.plot([], [], lw=0.8, color="tab:purple")[0]
            self.readout = kx.text(0.02, 0.96, "", transform=kx.transAxes, ha="left",
                                   va="top", fontsize=6.5, family="monospace",
                                   bbox=dict(fc="white", ec="none", alpha=0.75, pad=1.0))
            dynamic += [self.phi_line, self.kappa_line, self.readout]
            self.strip_axes = (bx, kx)
        for a in dynamic:
            a.set_animated(True)
        self._dynamic = dynamic
        self._background = None

    # ------------------------------------------------------------------------------ drawing
    def _ensure_background(self) -> None:
        if self._background is None:
            self.canvas.draw()
            self._background = self.canvas.copy_from_bbox(self.figure.bbox)
            a, b = self.ax.transData.transform([[0.0, 0.0], [1.0, 0.0]])
            self._pixels_per_unit = float(b[0] - a[0])

    def pixel_of(self, xy) -> np.ndarray:
        """Pixel (column, row) of panel coordinates ``xy`` (…, 2) (already minus the origin),
        row 0 at the top of the frame."""
        d = self.ax.transData.transform(np.asarray(xy, np.float64).reshape(-1, 2))
        return np.column_stack([d[:, 0], self.height - d[:, 1]]).reshape(np.shape(xy))

    def render(self, step: int, positions: np.ndarray, headings: np.ndarray, *,
               rates: np.ndarray | None = None, origin=(0.0, 0.0), trail: np.ndarray | None = None,
               phi: tuple[np.ndarray, np.ndarray] | None = None,
               kappa: tuple[np.ndarray, np.ndarray] | None = None, readout: str = "",
               time_step: float | None = None) -> np.ndarray:
        """Draw one frame and return its pixels, (H, W, 4) uint8 RGBA (a view of the canvas
        buffer, valid until the next call).

        positions, headings: (N, 2); rates: (N,) θ̇_i for ``color = rate``; trail: (K, F, 2)
        positions of the followed particles over the last K frames (NaN breaks a line);
        phi, kappa: (steps, values) up to this frame.
        """
        self._ensure_background()
        ox, oy = origin
        pos = np.asarray(positions, np.float64)
        x = pos[:, 0] - ox
        y = pos[:, 1] - oy
        head = np.asarray(headings, np.float64)
        if self.style.color == "rate":
            values = np.zeros(self.n) if rates is None else np.asarray(rates, np.float64)
        else:
            values = np.arctan2(head[:, 1], head[:, 0])
        xy = np.column_stack([x, y])
        self.particles.set_offsets(xy)
        self.particles.set_array(values)
        if self.style.glyph == "arrow":
            self.particles.set_headings(head, self._arrow_length / 2 * self._pixels_per_unit)
        if len(self.leaders):
            self.leader_marks.set_offsets(xy[self.leaders])
        if len(self.followed):
            self.rings.set_offsets(xy[self.followed])
        if trail is not None and len(trail):
            tr = np.asarray(trail, np.float64)  # (K, F, 2)
            k, f = tr.shape[:2]
            lines = np.full((f, k + 1, 2), np.nan)
            lines[:, :k] = np.swapaxes(tr, 0, 1)
            lines[:, :k, 0] -= ox
            lines[:, :k, 1] -= oy
            lines = lines.reshape(-1, 2)
            self.trail.set_data(lines[:, 0], lines[:, 1])
        else:
            self.trail.set_data([], [])
        label = f"t = {int(step)} steps"
        if time_step is not None and time_step != 1.0:
            label += f" ({int(step) * time_step:g} s)"
        self.clock.set_text(label)
        if self.phi_line is not None:
            width_px = int(self.strip_axes[0].bbox.width)
            if phi is not None:
                self.phi_line.set_data(*envelope(*phi, width_px))
            if kappa is not None:
                self.kappa_line.set_data(*envelope(*kappa, width_px))
            self.readout.set_text(readout)
            self.readout.set_visible(bool(readout))
        self.canvas.restore_region(self._background)
        for artist in self._dynamic:
            self.figure.draw_artist(artist)
        return np.asarray(self.canvas.buffer_rgba())

    def redraw_background(self) -> None:
        """Forget the cached background (after changing limits or labels)."""
        self._background = None
