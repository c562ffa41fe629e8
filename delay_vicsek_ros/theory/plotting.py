"""Figures of the theory package (matplotlib, Agg canvas; no pyplot, no global backend change)."""
from __future__ import annotations

import os

import numpy as np

from .analytical_model import AnalyticalModelResult
from .dispersion import DispersionCurves
from .saturation import saturation_model

__all__ = ["plot_analytical_model", "plot_dispersion"]


def _figure(width: float, height: float):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def plot_analytical_model(result: AnalyticalModelResult, path: str | os.PathLike) -> str:
    """Fig. 9: (a) ⟨κ⟩ vs τ, (b) Var κ vs τ — simulation (symbols, ±1 SE), exact theory,
    the paper's printed formulas and the fit a τ/(τ+b). Writes a PNG; returns the path."""
    if not isinstance(result, AnalyticalModelResult):
        raise TypeError(f"result must be an AnalyticalModelResult, got {type(result).__name__}")
    r = result
    t = r.delays.astype(float)
    tt = np.linspace(t.min(), t.max(), 400)
    fig = _figure(9.0, 3.8)
    ax1, ax2 = fig.subplots(1, 2)
    ax1.errorbar(t, r.mean, yerr=r.mean_stderr, fmt="o", ms=4, label="iteration of (A1)-(A2)")
    ax1.plot(t, r.mean_exact, "-", label=r"exact $\varphi/(N+\tau(N-1))$")
    ax1.plot(t, r.mean_paper, "--", label=r"paper $\sigma/((N-1)/N+\tau)$")
    ax1.set_xlabel(r"delay $\tau$")
    ax1.set_ylabel(r"$\langle\kappa\rangle$")
    ax1.set_title(f"a) mean, N = {r.n_particles}, φ = {r.turn_angle:g}")
    ax1.legend(fontsize=8)
    a, b = r.fit_exact.a, r.fit_exact.b
    ax2.errorbar(t, r.variance, yerr=r.variance_stderr, fmt="o", ms=4,
                 label="iteration of (A1)-(A2)")
    ax2.plot(t, r.variance_exact, "-", label="exact")
    ax2.plot(tt, saturation_model(tt, a, b), "--",
             label=rf"fit $a\tau/(\tau+b)$: a={a:.3g}, b={b:.3g}")
    ax2.plot(t, r.variance_paper, ":", label=r"paper $R_{11}$ formula")
    ax2.set_xlabel(r"delay $\tau$")
    ax2.set_ylabel(r"$(\Delta\kappa)^2$")
    ax2.set_title(f"b) variance, η = {r.noise:g}")
    ax2.set_ylim(0, 1.15 * max(np.nanmax(r.variance_exact), np.nanmax(r.variance)))
    ax2.legend(fontsize=8)
    path = os.fspath(path)
    fig.savefig(path, dpi=120, format="png")
    return path


def plot_dispersion(curves: DispersionCurves, path: str | os.PathLike) -> str:
    """Re ω and Im ω of the spin-wave branches vs k. Writes a PNG; returns the path."""
    if not isinstance(curves, DispersionCurves):
        raise TypeError(f"curves must be DispersionCurves, got {type(curves).__name__}")
    fig = _figure(9.0, 3.8)
    ax1, ax2 = fig.subplots(1, 2)
    for i, n in enumerate(curves.branches):
        ax1.plot(curves.k, curves.real[i], label=f"n = {n}")
        ax2.plot(curves.k, curves.imag[i], label=f"n = {n}")
    p = curves.params
    ax1.set_title(f"Re ω (J̃ = {p.reduced_coupling:g}, τ = {p.delay:g})")
    ax2.set_title("Im ω (damping < 0)")
    for ax in (ax1, ax2):
        ax.set_xlabel("k")
        ax.axhline(0, color="k", lw=0.5)
        ax.legend(fontsize=8)
    path = os.fspath(path)
    fig.savefig(path, dpi=120, format="png")
    return path
