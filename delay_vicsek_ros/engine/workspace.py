"""One typed object for the kernels' scratch arrays and grid settings.

A :class:`Workspace` is a NamedTuple, so numba passes it to compiled functions as one argument
(attribute access compiles to a field load: no cost) instead of the eight scratch arrays and four
settings the kernels took positionally before.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .neighbours.metric_simd import MAX_LANES, ROW_SPLIT

__all__ = ["Workspace", "make_workspace", "cells_bound", "grow_cells", "aligned_zeros"]


class Workspace(NamedTuple):
    """Grid settings and scratch arrays of the cell-list kernels, allocated once per run.

    radius : R, the interaction radius.      box : L of the periodic box (1.0 if open).
    periodic : minimum-image box or open space.    cap : most grid cells (>= 9).
    slot (N,) int32 : row of particle i in ``P`` after the sort.
    cur, start (cells + 1,) int32 : cursors and row starts of the cells (rows split ROW_SPLIT
    times, ghost layer included); the simulation sizes them from its actual grid (a periodic
    box's grid is fixed, an open flock's grows: :func:`grow_cells`), not for the worst grid.
    P (rows, 4) : sorted (x, y, vx, vy) rows; rows = 4N (each particle and at most three periodic
    copies) + padding for the SIMD lanes; 64-byte aligned.
    Q (rows, 2) : pair sums per row of ``P``.      G (N, 2) : the neighbour term per particle
    (64-byte aligned).      C, S (N,) : cos, sin of the rotations.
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


def cells_bound(cap: int) -> int:
    """Length of ``cur``/``start`` that holds any grid of at most ``cap`` cells (the worst case:
    an open grid of cap × 1 cells): ROW_SPLIT (3 cap + 8) + 1."""
    return ROW_SPLIT * (3 * max(int(cap), 9) + 8) + 1


def make_workspace(n: int, cap: int, radius: float = 1.0, box: float = 1.0,
                   periodic: bool = False, cells: int | None = None) -> Workspace:
    """Zero-filled scratch for n particles and grids of at most ``cap`` cells (padding lanes
    then compute on finite data).

    ``cells``: length of the ``cur``/``start`` arrays; default :func:`cells_bound` (any grid
    fits). A shorter workspace serves the grids that fit (:func:`..neighbours.metric_simd.
    grid_cells`); the fast step reports a grid that does not, and :func:`grow_cells` makes room.
    """
    cap = max(int(cap), 9)
    cells = cells_bound(cap) if cells is None else min(max(int(cells), 1), cells_bound(cap))
    rows = 4 * n + 2 * MAX_LANES
    return Workspace(float(radius), float(box), bool(periodic), cap,
                     np.zeros(n, np.int32), np.zeros(cells, np.int32), np.zeros(cells, np.int32),
                     aligned_zeros((rows, 4)), np.zeros((rows, 2)), aligned_zeros((n, 2)),
                     np.zeros(n), np.zeros(n))


def aligned_zeros(shape: tuple[int, int], align: int = 64) -> np.ndarray:
    """A zero-filled float64 array whose data starts at a multiple of ``align`` bytes (rows of
    ``P`` are then whole halves of cache lines: the streaming stores of large flocks)."""
    size = shape[0] * shape[1]
    buf = np.zeros(size + align // 8, np.float64)
    skip = (-buf.ctypes.data % align) // 8
    return buf[skip:skip + size].reshape(shape)


def grow_cells(ws: Workspace, need: int) -> Workspace:
    """``ws`` with ``cur``/``start`` of length >= ``need`` (at least doubled: amortised O(1) per
    step for a spreading open flock; at most :func:`cells_bound`). The other arrays are kept."""
    size = min(max(int(need), 2 * len(ws.start)), cells_bound(ws.cap))
    if size < need:
        raise ValueError(f"grid of {need} cell entries exceeds the bound {cells_bound(ws.cap)}")
    return ws._replace(cur=np.zeros(size, np.int32), start=np.zeros(size, np.int32))
