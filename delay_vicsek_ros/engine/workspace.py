"""One typed object for the kernels' scratch arrays and grid settings.

A :class:`Workspace` is a NamedTuple, so numba passes it to compiled functions as one argument
(attribute access compiles to a field load: no cost) instead of the eight scratch arrays and four
settings the kernels took positionally before.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .neighbours.metric_simd import MAX_LANES, ROW_SPLIT

__all__ = ["Workspace", "make_workspace"]


class Workspace(NamedTuple):
    """Grid settings and scratch arrays of the cell-list kernels, allocated once per run.

    radius : R, the interaction radius.      box : L of the periodic box (1.0 if open).
    periodic : minimum-image box or open space.    cap : most grid cells (>= 9).
    slot (N,) int32 : row of particle i in ``P`` after the sort.
    cur, start (cells + 1,) int32 : cursors and row starts of the cells (rows split ROW_SPLIT
    times, ghost layer included).
    P (rows, 4) : sorted (x, y, vx, vy) rows; rows = 4N (each particle and at most three periodic
    copies) + padding for the SIMD lanes.      Q (rows, 2) : pair sums per row of ``P``.
    G (N, 2) : the neighbour term per particle.      C, S (N,) : cos, sin of the rotations.
    """

    radius: float
    box: float
    periodic: bool
    cap: int
    slot: np.ndarray
    cur: np.ndarray
    start: np.ndarray
    P: np.ndarray
    Q: np.ndarray
    G: np.ndarray
    C: np.ndarray
    S: np.ndarray


def make_workspace(n: int, cap: int, radius: float = 1.0, box: float = 1.0,
                   periodic: bool = False) -> Workspace:
    """Zero-filled scratch for n particles and grids of at most ``cap`` cells (padding lanes
    then compute on finite data)."""
    cap = max(int(cap), 9)
    cells = ROW_SPLIT * (3 * cap + 8) + 1   # (nx+2)(ny+2)·g + 1 for nx*ny <= cap
    rows = 4 * n + 2 * MAX_LANES
    return Workspace(float(radius), float(box), bool(periodic), cap,
                     np.zeros(n, np.int32), np.zeros(cells, np.int32), np.zeros(cells, np.int32),
                     np.zeros((rows, 4)), np.zeros((rows, 2)), np.zeros((n, 2)), np.zeros(n),
                     np.zeros(n))
