"""Periodic-box geometry (ROS-free), in one place: the minimum image of a separation and the
wrap of a position into the box, each in the form numpy code uses and in the scalar form the
compiled kernels inline.

The paper's metric path needs no minimum image (the ghost layer of the cell sort copies the
particles near the edges, ``neighbours/metric_simd.py``); the k-nearest search uses
:func:`nearest_image`, the dynamics :func:`wrap_coordinate`; the numpy oracle (``brute.py``),
the initial conditions, the observables and the run summaries use :func:`min_image` and
:func:`wrap_positions`, their numpy twins.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["min_image", "wrap_positions", "nearest_image", "wrap_coordinate"]


def min_image(d: np.ndarray, box: float) -> np.ndarray:
    """The separations ``d`` (any shape) mapped to their nearest periodic image in a box of side
    ``box``: d − L round(d / L), each component in [−L/2, L/2] (a new array)."""
    return d - box * np.round(d / box)


def wrap_positions(pos: np.ndarray, box: float) -> np.ndarray:
    """Positions mapped into [0, box) (numpy twin of :func:`wrap_coordinate`, bit for bit)."""
    out = pos - box * np.floor(pos / box)
    out = np.where(out < 0.0, out + box, out)
    return np.where(out >= box, out - box, out)


@njit(cache=True, inline="always")
def nearest_image(d, box, half, periodic):
    """A separation ``d`` of two coordinates in [0, L) (so |d| < L) at its nearest image if
    ``periodic``: shifted by one side ``box`` when |d| > ``half`` = L/2 (the compiled scalar
    form of :func:`min_image` for such separations)."""
    if periodic:
        if d > half:
            d -= box
        elif d < -half:
            d += box
    return d


@njit(cache=True, inline="always")
def wrap_coordinate(x, L):
    """x mod L in [0, L), robust to rounding at both ends."""
    x -= L * math.floor(x / L)
    if x < 0.0:
        x += L
    if x >= L:
        x -= L
    return x
