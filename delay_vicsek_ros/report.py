"""Plots for single runs (the CLI's ``run`` and the demo): trajectories and Φ(t).

matplotlib with the Agg canvas only (no pyplot state, no display needed).
"""
from __future__ import annotations

import os

import numpy as np

from .params import SimParams

__all__ = ["plot_run"]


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
