"""Metric neighbour part: n_ij = 1 iff |r_i − r_j| < R (minimum image if periodic), j ≠ i.

Two compiled kernels with one contract, ``sums(positions, vectors, ws, out)``:
``out[i] = Σ_{j≠i, |r_i − r_j| < R} vectors[j]``:

* :func:`~.metric_simd.metric_sums_simd` — the fast path (SIMD chunks of W particles, LLVM IR);
* :func:`metric_sums_plain` — its plain-numba twin, written to be read: the same cell list
  (:func:`~.metric_simd.cell_grid`, :func:`~.metric_simd.sort_into_cells`), then for each
  particle the candidates of its band of rows in the three columns around it, in increasing
  memory order. The SIMD kernel visits the band of a whole chunk (a superset: its extra
  candidates add +0.0, which leaves a sum bit for bit unchanged), in the same order, so the two
  agree bit for bit (tests/test_parts.py).
"""
from __future__ import annotations

from numba import njit

from ..brute import adjacency_brute
from ..parts import NEIGHBOURS, NeighbourPart
from ..workspace import kernel_box
from .metric_simd import ROW_SPLIT, coord_cell, sort_into_cells, cell_grid, metric_sums_simd

__all__ = ["metric_sums_plain", "metric_sums_simd"]


@njit(cache=True)
def metric_sums_plain(positions, vectors, ws, out):
    """out[i] = Σ_{j≠i, |r_i − r_j| < R} vectors[j], one particle at a time (see the module)."""
    x0, y0, side, nx, ny = cell_grid(positions, ws.radius, ws.box, ws.periodic, ws.cap)
    sort_into_cells(positions, vectors, x0, y0, side, nx, ny, ws.periodic, ws.box, ws.slot,
                     ws.cur, ws.start, ws.rows)
    P, start = ws.rows, ws.start
    g = ROW_SPLIT
    ey = ny * g + 2 * g                  # rows of an extended column (ghost rows included)
    invx = 1.0 / side
    invy = g / side
    r2 = ws.radius * ws.radius
    for i in range(positions.shape[0]):
        a = ws.slot[i]                   # row of particle i in P
        xa = P[a, 0]
        ya = P[a, 1]
        col = (coord_cell(xa, x0, invx, nx) + 1) * ey
        row = coord_cell(ya, y0, invy, ny * g)
        sx = 0.0
        sy = 0.0
        for c in (col - ey, col, col + ey):                 # left, own, right column
            for b in range(start[c + row], start[c + row + 2 * g + 1]):   # rows ± g
                dx = P[b, 0] - xa
                dy = P[b, 1] - ya
                if b != a and dx * dx + dy * dy < r2:
                    sx += P[b, 2]
                    sy += P[b, 3]
        out[i, 0] = sx
        out[i, 1] = sy


def _build(params, ws):
    def sums(positions, vectors, out):
        metric_sums_simd(positions, vectors, ws, out)
    return sums


def _adjacency(positions, params):
    return adjacency_brute(positions, params.radius, kernel_box(params), params.periodic)


NEIGHBOURS.register(NeighbourPart(
    "metric", "distance < R (Eq. 1)", _build, _adjacency))
