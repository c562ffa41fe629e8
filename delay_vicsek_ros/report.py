"""Plots for single runs: the CLI's ``run`` (:func:`plot_run`: trajectories and Φ(t)) and
``delay-vicsek demo`` (:func:`plot_analysis`: Φ(t) and κ(t) of the recorded bag).

matplotlib with the Agg canvas only (no pyplot state, no display needed).
"""
from __future__ import annotations

import os

import numpy as np

from .params import SimParams

__all__ = ["plot_run", "plot_analysis", "analysis_figure"]


def _unwrap_tracks(tracks: np.ndarray, box: float | None) -> np.ndarray:
    """Undo periodic wrapping along time so tracks are drawn as continuous lines."""
    if box is None or len(tracks) < 2:
        return tracks
    jumps = np.diff(tracks, axis=0)
    jumps -= box * np.round(jumps / box)
    return np.concatenate([tracks[:1], tracks[:1] + np.cumsum(jumps, axis=0)])


def plot_run(params: SimParams, track_steps: np.ndarray, tracks: np.ndarray,
             track_index: np.ndarray, steps: np.ndarray, phi: np.ndarray,
             leaders: np.ndarray, path: str | os.PathLike) -> str:
    """Two panels: particle tracks (leaders in bold red, as in Fig. 1) and Φ(t)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 4.6), dpi=110)
    FigureCanvasAgg(fig)
    ax, bx = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1.1, 1]})
    if len(tracks):
        tr = _unwrap_tracks(np.asarray(tracks), params.box_length if params.periodic else None)
        lead = set(int(i) for i in leaders)
        for k, idx in enumerate(track_index):
            if int(idx) in lead:
                continue
            ax.plot(tr[:, k, 0], tr[:, k, 1], lw=0.5, color="0.45", alpha=0.7)
        for k, idx in enumerate(track_index):
            if int(idx) in lead:
                ax.plot(tr[:, k, 0], tr[:, k, 1], lw=2.0, color="tab:red",
                        label="leader" if idx == min(lead) else None)
        ax.plot(tr[0, :, 0], tr[0, :, 1], ".", ms=3, color="tab:blue", label="t = 0")
        ax.plot(tr[-1, :, 0], tr[-1, :, 1], ".", ms=3, color="k",
                label=f"t = {int(track_steps[-1])}")
        ax.set_aspect("equal", adjustable="datalim")
        ax.legend(loc="best", fontsize=8)
    ax.set_xlabel("x / R")
    ax.set_ylabel("y / R")
    ax.set_title(f"tracks (N = {params.n_particles}, τ = {params.delay}, η = {params.noise:g}, "
                 f"v0 = {params.speed:g})", fontsize=9)
    bx.plot(steps, phi, lw=1.2)
    bx.set_xlabel("step t")
    bx.set_ylabel("polarization Φ(t)")
    bx.set_title(f"leader rule: {params.leader_rule}, φ = {params.turn_angle:g}", fontsize=9)
    bx.grid(alpha=0.3)
    fig.tight_layout()
    path = os.fspath(path)
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fig.savefig(path)
    return path


def plot_analysis(r: dict, params, path: str) -> str:
    """The demo's analysis of its bag (the dict of ``nodes.demo_report.analyse_bag``) as a PNG
    at ``path`` (:func:`analysis_figure`)."""
    fig = analysis_figure(r, params)
    path = os.fspath(path)
    if os.path.dirname(path):
        os.makedirs(os.path.dirname(path), exist_ok=True)
    fig.savefig(path, format="png")
    return path


def analysis_figure(r: dict, params):
    """Φ(t) (left) and κ(t) (right: its moving average, the running ⟨κ⟩ after t_I, the
    mean-field level), t_I marked and labelled in both, the κ axis holding every curve."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    steps, phi, kappa = r["steps"], r["phi"], r["kappa"]
    fig = Figure(figsize=(10, 4.2), dpi=110, layout="constrained")
    FigureCanvasAgg(fig)
    ax, bx = fig.subplots(1, 2)
    ax.plot(steps, phi, lw=0.8)
    ax.set_xlabel("t [steps]")
    ax.set_ylabel(r"$\Phi(t)$")
    ax.set_title(f"polarization, N={params.n_particles}, τ={params.delay}, η={params.noise:g}")
    t_i = params.leader_start
    if len(kappa):
        ks = steps[1:]
        w = max(1, min(100, len(kappa) // 20))
        smooth = np.convolve(kappa, np.ones(w) / w, mode="valid")
        bx.plot(ks[w - 1:], smooth, lw=0.8, color="C0",
                label=rf"$\kappa(t)$, {w}-step moving average")
        shown = [smooth, [0.0]]
        keep = ks >= t_i
        if keep.sum() >= w:
            # the running mean over its first frames is the noise of one frame (tens of times
            # the mean): drawn, like the moving average, once it averages w frames
            run = (np.cumsum(kappa[keep]) / np.arange(1, keep.sum() + 1))[w - 1:]
            bx.plot(ks[keep][w - 1:], run, lw=1.8, color="C1",
                    label=rf"running $\langle\kappa\rangle$ since $t_I$ (from {w} frames)")
            shown.append(run)
        if r["sigma"]:
            level = r["alpha_mean_field"] * r["sigma"]
            bx.axhline(level, color="C3", ls="--", lw=1,
                       label=r"mean field $\sigma/(1+\tau(N-1)/N)$")
            shown.append([level])
        bx.axhline(0.0, color="k", lw=0.5)
        lo = min(float(np.min(v)) for v in shown)
        hi = max(float(np.max(v)) for v in shown)
        pad = 0.08 * (hi - lo) or 1e-6
        bx.set_ylim(lo - pad, hi + pad)          # every curve whole, nothing clipped
    if 0 < t_i <= params.steps:
        for a in (ax, bx):
            a.axvline(t_i, color="k", ls=":", lw=0.8, label=rf"$t_I$ = {t_i}: leaders start")
        ax.legend(fontsize="small", loc="best")
    bx.set_xlabel("t [steps]")
    bx.set_ylabel(r"$\kappa(t)$")
    bx.set_title(r"curvature; bias from $t_I$" if r["sigma"] else "curvature")
    bx.legend(fontsize="small", loc="best")
    return fig
