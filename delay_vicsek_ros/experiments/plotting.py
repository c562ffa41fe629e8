"""Matplotlib helpers for the reproduction figures: Agg canvas, no pyplot, modest dpi."""
from __future__ import annotations

import os

import numpy as np

__all__ = ["panels", "save", "label_panels", "COLORS"]

COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown",
          "tab:pink", "tab:gray", "tab:olive", "tab:cyan")


def panels(nrows: int, ncols: int, width: float = 10.0, height: float | None = None):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    height = height if height is not None else 3.2 * nrows
    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    axes = np.atleast_1d(fig.subplots(nrows, ncols, squeeze=False)).ravel()
    return fig, axes


def label_panels(axes, letters: str = "abcdefghij") -> None:
    for ax, ch in zip(axes, letters):
        ax.text(0.01, 0.99, f"{ch})", transform=ax.transAxes, ha="left", va="top",
                fontweight="bold", fontsize=10)


def save(fig, path: str, dpi: int = 90) -> str:
    path = os.fspath(path)
    parent = os.path.dirname(os.path.abspath(path))
    os.makedirs(parent, exist_ok=True)
    fig.savefig(path, dpi=dpi, format="png")
    return path
