"""Small plotting helpers for the reproduction figures (PNG files, Agg backend).

Kept apart from the array code: nothing else in :mod:`delay_vicsek_ros.analysis` imports this
module (or matplotlib). Figures are built on ``matplotlib.figure.Figure`` with an Agg canvas — no
pyplot, no global backend switch, no GUI — and every helper saves one PNG and returns its path.

Each ``curves`` argument is a mapping ``label -> data`` (insertion order = legend order).
"""
from __future__ import annotations

import os
from typing import Any, Mapping, Sequence

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

__all__ = [
    "plot_polarization", "plot_curvature_distribution", "plot_response", "plot_saturation",
    "plot_dispersion", "plot_profiles",
]


def _new(figsize: tuple[float, float] = (5.0, 3.6)) -> tuple[Figure, Any]:
    fig = Figure(figsize=figsize, layout="constrained")
    FigureCanvasAgg(fig)
    return fig, fig.add_subplot()


def _save(fig: Figure, path: str | os.PathLike, dpi: int) -> str:
    path = os.fspath(path)
    if not path.lower().endswith(".png"):
        path += ".png"
    parent = os.path.dirname(path)
    if parent:
        os.makedirs(parent, exist_ok=True)
    fig.savefig(path, dpi=dpi, format="png")
    return path


def _xy(data: Any) -> tuple[np.ndarray, np.ndarray]:
    """(x, y) from a pair / NamedTuple of two arrays, or y alone (x = arange)."""
    if isinstance(data, tuple) and len(data) >= 2:
        return np.asarray(data[0], dtype=float), np.asarray(data[1], dtype=float)
    y = np.asarray(data, dtype=float)
    return np.arange(y.shape[0], dtype=float), y


def plot_polarization(curves: Mapping[str, Any], path: str | os.PathLike, *,
                      marks: Mapping[str, float] | None = None, ylabel: str = r"$\Phi(t)$",
                      xlabel: str = "t [steps]", title: str | None = None, logy: bool = False,
                      dpi: int = 120) -> str:
    """Φ(t) curves (Fig. 2a,b). ``curves``: label -> phi (T,) or (steps, phi). ``marks``:
    label -> time drawn as a dotted vertical line (e.g. t_R) in the curve's colour."""
    fig, ax = _new()
    for label, data in curves.items():
        x, y = _xy(data)
        (line,) = ax.plot(x, y, lw=1.2, label=label)
        if marks and label in marks and np.isfinite(marks[label]):
            ax.axvline(marks[label], color=line.get_color(), ls=":", lw=1)
    if logy:
        ax.set_yscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title)
    ax.legend(fontsize="small")
    return _save(fig, path, dpi)


def plot_curvature_distribution(fit: Any, path: str | os.PathLike, *, label: str = r"$\kappa$",
                                title: str | None = None, dpi: int = 120) -> str:
    """P(κ) histogram with its Gaussian fit (Fig. 6a); ``fit`` is a ``GaussianFit``."""
    fig, ax = _new()
    widths = np.diff(fit.bin_edges)
    ax.bar(fit.bin_centers, fit.density, width=widths, alpha=0.5, label="simulation")
    x = np.linspace(fit.bin_edges[0], fit.bin_edges[-1], 400)
    pdf = np.exp(-0.5 * ((x - fit.mean) / fit.std) ** 2) / (fit.std * np.sqrt(2 * np.pi))
    ax.plot(x, pdf, "k-", lw=1.2,
            label=f"Gaussian, mean {fit.mean:.2g}, std {fit.std:.2g}")
    ax.set_xlabel(label)
    ax.set_ylabel(f"P({label})")
    if title:
        ax.set_title(title)
    ax.legend(fontsize="small")
    return _save(fig, path, dpi)


def plot_response(curves: Mapping[str, Any], path: str | os.PathLike, *,
                  slopes: Mapping[str, float] | None = None, ylabel: str = r"$\langle\kappa\rangle$",
                  xlabel: str = r"$\sigma$", title: str | None = None, dpi: int = 120) -> str:
    """⟨κ⟩ (or Var κ) vs σ (Fig. 6b,c). ``curves``: label -> (sigmas, values[, errors]).
    ``slopes``: label -> α, drawn as the line α σ."""
    fig, ax = _new()
    for label, data in curves.items():
        s, y = np.asarray(data[0], float), np.asarray(data[1], float)
        err = np.asarray(data[2], float) if len(data) > 2 and data[2] is not None else None
        cont = ax.errorbar(s, y, yerr=err, fmt="o", ms=3, capsize=2, label=label)
        if slopes and label in slopes:
            xs = np.linspace(0, s.max(), 50)
            ax.plot(xs, slopes[label] * xs, "-", lw=1, color=cont.lines[0].get_color())
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title)
    ax.legend(fontsize="small")
    return _save(fig, path, dpi)


def plot_saturation(taus: Sequence[float], variances: Sequence[float], path: str | os.PathLike,
                    *, errors: Sequence[float] | None = None, fit: Any = None,
                    title: str | None = None, dpi: int = 120) -> str:
    """(Δκ)² vs τ with the fit a τ/(τ + b) (Fig. 6d); ``fit`` is a ``theory.SaturationFit``."""
    fig, ax = _new()
    t = np.asarray(taus, float)
    ax.errorbar(t, variances, yerr=errors, fmt="o", ms=3, capsize=2, label="simulation")
    if fit is not None:
        xs = np.linspace(0, t.max(), 200)
        ax.plot(xs, fit.a * xs / (xs + fit.b), "k-", lw=1,
                label=f"a τ/(τ+b), a={fit.a:.3g}, b={fit.b:.3g}")
    ax.set_xlabel(r"$\tau$ [steps]")
    ax.set_ylabel(r"$(\Delta\kappa)^2$")
    if title:
        ax.set_title(title)
    ax.legend(fontsize="small")
    return _save(fig, path, dpi)


def plot_dispersion(curves: Mapping[str, Any], path: str | os.PathLike, *,
                    loglog: bool = False, guides: Mapping[str, Any] | None = None,
                    title: str | None = None, dpi: int = 120) -> str:
    """⟨d⟩_nn vs ⟨T⟩_nn (Fig. 7). ``curves``: label -> ``Dispersion`` or (times, distances).
    ``guides``: label -> callable T -> d (e.g. a fitted line or √(D T)), drawn dashed."""
    fig, ax = _new()
    tmax = 0.0
    for label, data in curves.items():
        t, d = _xy(data)
        tmax = max(tmax, float(np.max(t)))
        ax.plot(t, d, lw=1.2, label=label)
    for label, fn in (guides or {}).items():
        xs = np.linspace(max(tmax * 1e-3, 1e-9) if loglog else 0.0, tmax, 200)
        ax.plot(xs, fn(xs), "--", lw=1, label=label)
    if loglog:
        ax.set_xscale("log")
        ax.set_yscale("log")
    ax.set_xlabel(r"$\langle T_i\rangle_{nn}$ [steps]")
    ax.set_ylabel(r"$\langle d_i\rangle_{nn}$ [R]")
    if title:
        ax.set_title(title)
    ax.legend(fontsize="small")
    return _save(fig, path, dpi)


def plot_profiles(profile: Any, path: str | os.PathLike, *, ylabel: str = r"$\theta_i(t)$",
                  title: str | None = None, dpi: int = 120) -> str:
    """⟨q_i(t)⟩_nn vs ⟨d_i⟩_nn, one line per step (Figs. 4-5); ``profile`` is a ``Profile``."""
    fig, ax = _new()
    vals = np.asarray(profile.values, float)
    if vals.ndim == 1:
        ax.plot(profile.distances, vals, lw=1.2)
    else:
        labels = profile.steps if profile.steps is not None else range(vals.shape[1])
        for j, s in enumerate(labels):
            ax.plot(profile.distances, vals[:, j], lw=1.2, label=f"t = {s}")
        ax.legend(fontsize="small")
    ax.set_xlabel(r"$\langle d_i\rangle_{nn}$ [R]")
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title)
    return _save(fig, path, dpi)
