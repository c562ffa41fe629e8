"""Topological neighbours: the k nearest particles (Ballerini et al., PNAS 105, 1232 (2008)).

n_ij = 1 iff j is one of the k nearest particles of i (j ≠ i) at the positions of one step — in
the delay model the delayed positions r(t−τ) — with ties in distance broken by the smaller index,
and minimum-image distances in a periodic L x L box. The neighbour part of the step is then

    S_i = Σ_j n_ij v_j          (v_j = w_j h_j, the summed vectors; nearest neighbour first)

which the dynamics consume exactly as the metric sums (see ``docs/model-variants.md``).
n_ij is not symmetric: j may count i among its k nearest without i counting j.

Algorithm (plain numba, O(N k) per call for a roughly uniform density; no allocation after
:class:`TopologicalWorkspace`):

1. Counting sort of the positions into a grid of square cells of side a chosen so that a cell
   holds about ``OCCUPANCY`` particles on average (periodic: the box cut into n x n cells;
   open: a grid over the bounding box of the positions), x-major, so that the cells
   (u, v−1), (u, v), (u, v+1) are consecutive sorted rows. Queries are taken cell by cell.
2. Fast path (open space, or a periodic grid of at least 4 x 4 cells): the 3 x 3 cells around
   a cell, read in place as runs of sorted rows with the image shift of a wrapped cell (then
   the block's image is the minimum image, as |Δx| < 2a ≤ L/2). For each particle i a
   threshold t is set: ``hint_factor`` (1.15) x i's k-th d² of the previous call when the
   workspace holds one (a run calls it step after step, and particles move little between
   steps), else 1.3 x the previous query's. One branch-free pass over the block compacts the
   candidates with d² ≤ t, skipping the cells whose nearest point lies beyond √t; t grows by
   1.5 until at least k are found (about k + 1 of them); they are sorted by (d², j) with a
   branch-free 8-input sorting network (insertion beyond 8 candidates or for k > 8) and the
   first k taken. **Exact whatever t**: everything left out has d² > t ≥ the k-th d² among
   the block, so t only decides how many candidates are sorted, never which k are taken (the
   cell skip uses a margin far above the rounding of cell indices). Every particle outside
   the block is at least a + (distance of i to the edge of its own cell) away, so the block's
   answer is the answer when the k-th d² lies below that reach (strictly: a tie at the reach
   is resolved by the general path); at ρ0 = 4, k = 7 this holds for > 99 % of the queries.
3. General path (any k, any density): Chebyshev rings r = 0, 1, 2, ... of cells around i, the
   k best candidates kept sorted by (d², j), cells whose nearest point is farther than the
   current k-th skipped; it stops after ring r once k are known and the k-th has d² below
   (r a + edge)². A ring that would wrap onto cells already searched (periodic box,
   2r + 1 > n) is replaced by one pass over every cell not yet searched; an open grid stops
   when the block covers the whole grid. Either way the answer is exact, whatever the density.
4. S_i is summed over the k neighbours in the order nearest first.

The cost per query grows with the number of particles in the 3 x 3 block: in a flock that
clusters far above the mean density it grows like the local density (as the metric kernel's).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit

from ...spec import Field, ParameterError, Spec
from ..brute import topological_adjacency_brute
from ..geometry import nearest_image
from ..workspace import kernel_box
from ..parts import NEIGHBOURS, NeighbourPart

__all__ = ["HINT_FACTOR", "OCCUPANCY", "KnnArrays", "TopologicalWorkspace", "topological_grid",
           "topological_neighbours", "topological_sums", "topological_sums_into"]

#: Mean number of particles per grid cell the grid is sized for (any value gives the same
#: neighbours; at k = 7, ρ0 = 4 the cost is flat from 5 to 16 with the cell skip of the fast
#: path, 4 is 10 % slower: benchmarks/bench_topological.py).
OCCUPANCY = 6.0

#: The fast path's first threshold, in units of the particle's k-th d² of the previous call
#: (the default of :attr:`TopologicalWorkspace.hint_factor`; a speed-up only: any value > 0
#: gives the same neighbours; chosen with benchmarks/bench_topological.py).
HINT_FACTOR = 1.15

_BIG = np.iinfo(np.int64).max
_U = np.uintp     # unsigned row indices in the hot loop (no negative-index wraparound)


class KnnArrays(NamedTuple):
    """A :class:`TopologicalWorkspace` as a kernel takes it (its fields, the grid's
    ``occupancy`` besides): a NamedTuple, one argument in compiled code. The per-step entries
    called from Python take its fields (``*work.arrays()``: typing a tuple costs ≈ 1 µs a call)."""

    max_cells: int
    occupancy: float
    cell: np.ndarray
    start: np.ndarray
    order: np.ndarray
    sorted_xy: np.ndarray
    neighbours: np.ndarray
    last_d2: np.ndarray
    hint: np.ndarray
    hint_factor: float
    best_d2: np.ndarray
    pick_d2: np.ndarray
    pick_j: np.ndarray


@dataclass
class TopologicalWorkspace:
    """Scratch arrays of the k-nearest search for ``n`` particles, allocated once.

    cell (n,) int64 cell of each particle; start (max_cells + 1,) int64 first sorted row of
    every cell; order (n,) int64 particle of each sorted row; sorted_xy (2, n) x and y in
    sorted order; neighbours (n, k) int64 the result (row i: the k nearest of i, nearest first)
    and last_d2 (n,) the k-th d² of each i; hint (1,) int64 nonzero once they hold a previous
    call's result (the next call's thresholds start from last_d2: a speed-up only, see
    :func:`knn_columns`); best_d2 (k,) the distances of the ring search's candidates; pick_d2,
    pick_j (max(n, 8),) the candidates of the 3 x 3 fast path (d², index);
    hint_factor the first threshold in units of last_d2 (any value > 0 gives the same result).
    """

    n: int
    k: int
    max_cells: int
    cell: np.ndarray
    start: np.ndarray
    order: np.ndarray
    sorted_xy: np.ndarray
    neighbours: np.ndarray
    last_d2: np.ndarray
    hint: np.ndarray
    best_d2: np.ndarray
    pick_d2: np.ndarray
    pick_j: np.ndarray
    hint_factor: float = HINT_FACTOR

    def arrays(self) -> "KnnArrays":
        """The arrays and settings for a kernel (the grid sized for OCCUPANCY)."""
        return KnnArrays(self.max_cells, OCCUPANCY, self.cell, self.start, self.order,
                         self.sorted_xy, self.neighbours, self.last_d2, self.hint,
                         float(self.hint_factor), self.best_d2, self.pick_d2, self.pick_j)

    @classmethod
    def allocate(cls, n: int, k: int, max_cells: int | None = None) -> "TopologicalWorkspace":
        if not 1 <= k <= n - 1:
            raise ValueError(f"n_nearest k = {k} must be in [1, N - 1] = [1, {n - 1}]")
        cells = max(int(max_cells if max_cells is not None else 2 * n), 1)
        m = max(n, 8)
        return cls(n, k, cells, np.zeros(n, np.int64), np.zeros(cells + 1, np.int64),
                   np.zeros(n, np.int64), np.zeros((2, n)), np.zeros((n, k), np.int64),
                   np.zeros(n), np.zeros(1, np.int64), np.zeros(k), np.zeros(m),
                   np.zeros(m, np.int64))


@njit(cache=True)
def topological_grid(pos, box, periodic, max_cells, occupancy):
    """(x0, y0, side, nx, ny) of the cell grid: about ``occupancy`` particles per cell, at most
    ``max_cells`` cells. Periodic: n x n cells of side L / n covering [0, L)²; open: a grid over
    the bounding box of ``pos`` (at least one cell)."""
    n = pos.shape[0]
    if periodic:
        m = int(math.sqrt(n / occupancy))
        m = max(1, m)
        while m * m > max_cells and m > 1:
            m -= 1
        return 0.0, 0.0, box / m, m, m
    x0 = pos[0, 0]
    x1 = pos[0, 0]
    y0 = pos[0, 1]
    y1 = pos[0, 1]
    for i in range(n):
        x0 = min(x0, pos[i, 0])
        x1 = max(x1, pos[i, 0])
        y0 = min(y0, pos[i, 1])
        y1 = max(y1, pos[i, 1])
    w = max(x1 - x0, 1e-300)
    h = max(y1 - y0, 1e-300)
    side = math.sqrt(w * h * occupancy / n)
    side = max(side, max(w, h) / max_cells, 1e-300)   # a degenerate (line) flock: few cells
    while True:
        nx = int(w / side) + 1
        ny = int(h / side) + 1
        if nx * ny <= max_cells:
            return x0, y0, side, nx, ny
        side *= 1.25


@njit(cache=True, inline="always")
def _cell_index(v, v0, side, m):
    c = int((v - v0) / side)
    if c < 0:
        c = 0
    elif c >= m:
        c = m - 1
    return c


@njit(cache=True)
def sort_into_grid(pos, x0, y0, side, nx, ny, cell, start, order, sorted_xy):
    """Counting sort of ``pos`` into the nx*ny cells (x-major); a cell's particles keep
    increasing index order."""
    n = pos.shape[0]
    ncell = nx * ny
    for c in range(ncell + 1):
        start[c] = 0
    for i in range(n):
        c = _cell_index(pos[i, 0], x0, side, nx) * ny + _cell_index(pos[i, 1], y0, side, ny)
        cell[i] = c
        start[c + 1] += 1
    for c in range(ncell):
        start[c + 1] += start[c]
    for i in range(n):            # stable fill; start[c] serves as the cursor of cell c
        c = cell[i]
        k = start[c]
        start[c] = k + 1
        order[k] = i
        sorted_xy[0, k] = pos[i, 0]
        sorted_xy[1, k] = pos[i, 1]
    for c in range(ncell, 0, -1):  # start[c] now holds the end of cell c: shift back
        start[c] = start[c - 1]
    start[0] = 0


@njit(cache=True, inline="always")
def _insert(d, j, p, da, ja):
    """Put the key (da, ja) into the (d², index)-sorted d[:p+1], j[:p+1] whose slot p is free:
    larger keys move one place down (ties broken by index)."""
    while p > 0 and (d[p - 1] > da or (d[p - 1] == da and j[p - 1] > ja)):
        d[p] = d[p - 1]
        j[p] = j[p - 1]
        p -= 1
    d[p] = da
    j[p] = ja


@njit(cache=True, inline="always")
def _scan_cell(i, xi, yi, c, start, order, sorted_xy, box, periodic, nb, best_d2, count, k):
    """Offer the particles of cell ``c`` to the sorted candidate list of particle i (row ``nb``
    of the neighbours array); returns the new candidate count."""
    half = 0.5 * box
    for row in range(start[c], start[c + 1]):
        j = order[row]
        if j == i:
            continue
        dx = nearest_image(sorted_xy[0, row] - xi, box, half, periodic)
        dy = nearest_image(sorted_xy[1, row] - yi, box, half, periodic)
        d2 = dx * dx + dy * dy
        if count == k:
            worst = best_d2[k - 1]
            if d2 > worst or (d2 == worst and j > nb[k - 1]):
                continue
            pos = k - 1
        else:
            pos = count
            count += 1
        _insert(best_d2, nb, pos, d2, j)
    return count


@njit(cache=True, inline="always")
def _cell_gap(u, xi, x0, side, box, half, periodic):
    """Lower bound of |x - xi| (minimum image if periodic) over the cell column/row u."""
    c = nearest_image(x0 + (u + 0.5) * side - xi, box, half, periodic)
    return max(0.0, abs(c) - 0.5 * side)


@njit(cache=True)
def _query_rings(i, xi, yi, cx, cy, edge, k, box, periodic, grid, cells, nb, best_d2):
    """The general search of particle i at (xi, yi) in cell (cx, cy) of ``grid`` (x0, y0, side,
    nx, ny), ``edge`` from the cell's border (any k, any density): rings r = 0, 1, 2, ... of the
    sorted ``cells`` (start, order, sorted_xy) with the sorted candidate list ``nb``,
    ``best_d2``, cells that cannot hold a closer particle skipped."""
    x0, y0, side, nx, ny = grid
    start, order, sorted_xy = cells
    half = 0.5 * box
    count = 0
    r = 0
    while True:
        if periodic and (2 * r + 1 > nx or 2 * r + 1 > ny):
            # the ring would wrap onto searched cells: every cell not searched yet, once
            rs = r - 1
            for u in range(nx):
                ox = (u - cx) % nx
                inx = ox <= rs or ox >= nx - rs
                for v in range(ny):
                    oy = (v - cy) % ny
                    if inx and (oy <= rs or oy >= ny - rs):
                        continue
                    count = _scan_cell(i, xi, yi, u * ny + v, start, order, sorted_xy, box,
                                       periodic, nb, best_d2, count, k)
            return
        for dy in range(-r, r + 1):
            v = cy + dy
            if periodic:    # |dy| <= r < ny: one wrap at most
                v = v + ny if v < 0 else (v - ny if v >= ny else v)
            elif v < 0 or v >= ny:
                continue
            gy = _cell_gap(v, yi, y0, side, box, half, periodic)
            step = 1 if (dy == -r or dy == r) else 2 * r   # edge rows: every cell
            dx = -r
            while dx <= r:
                u = cx + dx
                dx += step
                if periodic:
                    u = u + nx if u < 0 else (u - nx if u >= nx else u)
                elif u < 0 or u >= nx:
                    continue
                if count == k:   # skip a cell that cannot hold a closer particle
                    gx = _cell_gap(u, xi, x0, side, box, half, periodic)
                    if gx * gx + gy * gy > best_d2[k - 1] * (1.0 + 1e-12):
                        continue
                count = _scan_cell(i, xi, yi, u * ny + v, start, order, sorted_xy, box,
                                   periodic, nb, best_d2, count, k)
        bound = (r * side + edge) * (1.0 - 1e-12)   # margin: rounding of the cell index
        if count == k and best_d2[k - 1] < bound * bound:
            return
        if not periodic and cx - r <= 0 and cy - r <= 0 and cx + r >= nx - 1 \
                and cy + r >= ny - 1:
            return   # the whole grid has been searched
        r += 1


@njit(cache=True, inline="always")
def _block_cells(cx, cy, box, periodic, nx, ny, start, lo, hi, col_sx, col_ok, cell_sy):
    """The 3 x 3 cells around cell (cx, cy) as runs of sorted rows: cell (u, v) of column
    u = cx − 1 + a, row v = cy − 1 + q has rows lo[a, q]..hi[a, q]−1. Cells (u, v−1..v+1) are
    consecutive in the x-major sort, so a column is one run unless it wraps in y. The image
    shift (col_sx[a], cell_sy[q]) ∈ {−L, 0, L}² brings a cell next to (cx, cy) (0 in open
    space); col_ok[a] is False for a column outside an open grid, a row outside it is an empty
    run. Returns whether the columns wrap in y (then only each cell is a run by itself) and
    the number of particles in the block."""
    wrap = False
    for q in range(3):
        cell_sy[q] = 0.0
    if periodic and cy == 0:
        cell_sy[0] = -box
        wrap = True
    if periodic and cy == ny - 1:
        cell_sy[2] = box
        wrap = True
    m = 0
    for a in range(3):
        u = cx - 1 + a
        sx = 0.0
        if periodic:
            if u < 0:
                u += nx
                sx = -box
            elif u >= nx:
                u -= nx
                sx = box
        col_ok[a] = periodic or 0 <= u < nx
        col_sx[a] = sx
        if not col_ok[a]:
            continue
        base = u * ny
        for q in range(3):
            v = cy - 1 + q
            if periodic:
                v = v + ny if v < 0 else (v - ny if v >= ny else v)
            if v < 0:               # below an open grid: an empty run before row v = 0
                lo[a, q] = hi[a, q] = start[base]
            elif v >= ny:           # above it: an empty run after row v = ny − 1
                lo[a, q] = hi[a, q] = start[base + ny]
            else:
                lo[a, q] = start[base + v]
                hi[a, q] = start[base + v + 1]
            m += hi[a, q] - lo[a, q]
    return wrap, m


@njit(cache=True, inline="always")
def _compact_rows(lo, hi, xi, yi, sx, sy, t, xs, ys, order, pick_d2, pick_j, c):
    """Append the particles of sorted rows lo..hi−1 with d² ≤ t to (pick_d2, pick_j) from slot c
    on (branch-free: every row is written, the slot advances only for a candidate); d² is the
    minimum-image distance computed as the oracle does, (x_j − x_i) + s. Unsigned indices:
    no negative-index wraparound in the hot loop."""
    for r in range(lo, hi):
        ur = _U(r)
        dx = (xs[ur] - xi) + sx
        dy = (ys[ur] - yi) + sy
        d2 = dx * dx + dy * dy
        uc = _U(c)
        pick_d2[uc] = d2
        pick_j[uc] = order[ur]
        c += 1 if d2 <= t else 0
    return c


@njit(cache=True, inline="always")
def _compact(lo, hi, me, xi, yi, sx, sy, t, xs, ys, order, pick_d2, pick_j, c):
    """:func:`_compact_rows` of rows lo..hi−1 but row ``me`` (the particle itself)."""
    if lo <= me < hi:
        c = _compact_rows(lo, me, xi, yi, sx, sy, t, xs, ys, order, pick_d2, pick_j, c)
        lo = me + 1
    return _compact_rows(lo, hi, xi, yi, sx, sy, t, xs, ys, order, pick_d2, pick_j, c)


@njit(cache=True, inline="always")
def _ce(da, ja, db, jb):
    """Compare-exchange of two (d², j) keys, the smaller first, without a branch: min/max for
    d² (equal d² may go either way), the index pair swapped by arithmetic on the comparison."""
    swap = np.int64((db < da) | ((db == da) & (jb < ja)))
    dj = (jb - ja) * swap
    return min(da, db), ja + dj, max(da, db), jb - dj


@njit(cache=True, inline="always")
def _sort8(c, d, j):
    """Sort the c ≤ 8 keys (d[:c], j[:c]) by (d², j) in place: Batcher's 19-comparator network
    for 8 inputs, slots c..7 padded with (+inf, int64 max), which sort last."""
    for a in range(c, 8):
        d[a] = np.inf
        j[a] = _BIG
    d0, d1, d2, d3, d4, d5, d6, d7 = d[0], d[1], d[2], d[3], d[4], d[5], d[6], d[7]
    j0, j1, j2, j3, j4, j5, j6, j7 = j[0], j[1], j[2], j[3], j[4], j[5], j[6], j[7]
    d0, j0, d2, j2 = _ce(d0, j0, d2, j2)
    d1, j1, d3, j3 = _ce(d1, j1, d3, j3)
    d4, j4, d6, j6 = _ce(d4, j4, d6, j6)
    d5, j5, d7, j7 = _ce(d5, j5, d7, j7)
    d0, j0, d4, j4 = _ce(d0, j0, d4, j4)
    d1, j1, d5, j5 = _ce(d1, j1, d5, j5)
    d2, j2, d6, j6 = _ce(d2, j2, d6, j6)
    d3, j3, d7, j7 = _ce(d3, j3, d7, j7)
    d0, j0, d1, j1 = _ce(d0, j0, d1, j1)
    d2, j2, d3, j3 = _ce(d2, j2, d3, j3)
    d4, j4, d5, j5 = _ce(d4, j4, d5, j5)
    d6, j6, d7, j7 = _ce(d6, j6, d7, j7)
    d2, j2, d4, j4 = _ce(d2, j2, d4, j4)
    d3, j3, d5, j5 = _ce(d3, j3, d5, j5)
    d1, j1, d4, j4 = _ce(d1, j1, d4, j4)
    d3, j3, d6, j6 = _ce(d3, j3, d6, j6)
    d1, j1, d2, j2 = _ce(d1, j1, d2, j2)
    d3, j3, d4, j4 = _ce(d3, j3, d4, j4)
    d5, j5, d6, j6 = _ce(d5, j5, d6, j6)
    d[0], d[1], d[2], d[3], d[4], d[5], d[6], d[7] = d0, d1, d2, d3, d4, d5, d6, d7
    j[0], j[1], j[2], j[3], j[4], j[5], j[6], j[7] = j0, j1, j2, j3, j4, j5, j6, j7


@njit(cache=True, inline="always")
def _sort_keys(c, k, d, j):
    """The k smallest of the c keys (d[:c], j[:c]) by (d², j), sorted, into d[:k], j[:k].
    k ≤ 8: the network on the first min(c, 8), then each further key inserted into the sorted
    eight if it beats the eighth (rare: the threshold keeps c close to k); else insertion."""
    if k <= 8 and d.shape[0] >= 8:
        _sort8(min(c, 8), d, j)
        for a in range(8, c):
            da = d[a]
            ja = j[a]
            if da > d[7] or (da == d[7] and ja > j[7]):
                continue
            _insert(d, j, 7, da, ja)
        return
    for a in range(1, c):
        _insert(d, j, a, d[a], j[a])


@njit(cache=True, inline="always")
def _query_block(row, at, k, side, margin, wrap, block, rows, picks, t, floor):
    """The fast path of the particle of sorted row ``row`` at ``at`` = (xi, yi, fx, fy), its
    position and the offset (fx, fy) inside its cell: the k nearest among the other particles
    of the 3 x 3 block around its cell (``block`` = (lo, hi, col_sx, col_ok, cell_sy), the rows
    and image shifts :func:`_block_cells` found, shared by all particles of the cell; ``wrap``
    its answer), of the sorted ``rows`` (xs, ys, order), with scratch ``picks`` (pick_d2,
    pick_j).

    The candidates with d² ≤ t are compacted in one pass over the block (t grown by 1.5 and
    the pass repeated until at least k are found), then sorted by (d², j): any threshold gives
    the same first k, the block's k nearest (what is left out is farther than all k taken).
    A cell of the block whose nearest point is farther than √t (by ``margin``, against the
    rounding of the cell index) holds no candidate and is not scanned. Returns the k-th d²
    (the result in ``pick_j[:k]``). The caller checks that the block holds at least k others
    and the block's reach.
    """
    xi, yi, fx, fy = at
    lo, hi, col_sx, col_ok, cell_sy = block
    xs, ys, order = rows
    pick_d2, pick_j = picks
    t = max(t, floor)                 # > 0, so that growing it terminates
    gl = max(fx - margin, 0.0)        # gaps to the neighbouring columns and rows
    gr = max(side - fx - margin, 0.0)
    gb = max(fy - margin, 0.0)
    gt = max(side - fy - margin, 0.0)
    while True:
        tt = t * (1.0 + 1e-9)
        c = 0
        for a in range(3):
            if not col_ok[a]:
                continue
            gx = gl if a == 0 else (gr if a == 2 else 0.0)
            gx2 = gx * gx
            if gx2 > tt:
                continue
            qa = 0 if gx2 + gb * gb <= tt else 1
            qb = 2 if gx2 + gt * gt <= tt else 1
            sx = col_sx[a]
            if not wrap:
                c = _compact(lo[a, qa], hi[a, qb], row, xi, yi, sx, 0.0, t, xs, ys, order,
                             pick_d2, pick_j, c)
            else:
                for q in range(qa, qb + 1):
                    c = _compact(lo[a, q], hi[a, q], row, xi, yi, sx, cell_sy[q], t, xs, ys,
                                 order, pick_d2, pick_j, c)
        if c >= k:
            break
        t *= 1.5
    _sort_keys(c, k, pick_d2, pick_j)
    return pick_d2[k - 1]


@njit(cache=True)
def knn_columns(k, box, periodic, grid, cells, out, hinted, hint_factor, scratch, cx0, cx1):
    """neighbours[i] = the k nearest of every particle i of the cell columns cx0 … cx1 − 1 of
    ``grid`` (x0, y0, side, nx, ny; :func:`topological_grid`), last_d2[i] its k-th d², where
    ``out`` = (neighbours, last_d2) and ``cells`` = (start, order, sorted_xy) the particles
    sorted into the grid (:func:`sort_into_grid`); queries taken cell by cell (the particles of
    a cell share their 3 x 3 block). Any split of the columns gives the same answers (threads:
    one split each, with ``scratch`` (best_d2, pick_d2, pick_j) of its own).

    The fast path's threshold t is, if ``hinted`` (``last_d2`` holds the previous call's k-th
    d², e.g. of the previous step, in which particles moved a little), ``hint_factor`` x
    last_d2[i]; otherwise 1.3 x the previous query's k-th d² (close for a nearby particle).
    t only decides how many candidates are sorted (it grows until there are k), never which k
    are taken: the answer is exact whatever the hint.
    """
    x0, y0, side, nx, ny = grid
    start, order, sorted_xy = cells
    neighbours, last_d2 = out
    best_d2, pick_d2, pick_j = scratch
    # the block's unwrapped image is the minimum image only if |Δx| < 2a ≤ L/2
    fast = (not periodic) or (nx >= 4 and ny >= 4)
    lo = np.zeros((3, 3), np.int64)
    hi = np.zeros((3, 3), np.int64)
    col_sx = np.zeros(3)
    col_ok = np.zeros(3, np.bool_)
    cell_sy = np.zeros(3)
    xs = sorted_xy[0]
    ys = sorted_xy[1]
    block = (lo, hi, col_sx, col_ok, cell_sy)
    rows = (xs, ys, order)
    picks = (pick_d2, pick_j)
    # rounding of coordinates and cell indices, far above it and far below any cell
    margin = 1e-12 * (abs(x0) + abs(y0) + (nx + ny) * side + (box if periodic else 0.0))
    guess = side * side
    floor = 1e-6 * side * side
    for cx in range(cx0, cx1):
        for cy in range(ny):
            c0 = cx * ny + cy
            if start[c0] == start[c0 + 1]:
                continue
            m = 0
            wrap = False
            if fast:
                wrap, m = _block_cells(cx, cy, box, periodic, nx, ny, start, lo, hi, col_sx,
                                       col_ok, cell_sy)
            for row in range(start[c0], start[c0 + 1]):
                i = order[row]
                xi = xs[row]
                yi = ys[row]
                fx = xi - (x0 + cx * side)
                fy = yi - (y0 + cy * side)
                edge = max(0.0, min(min(fx, side - fx), min(fy, side - fy)))
                if fast and m - 1 >= k:
                    t = hint_factor * last_d2[i] if hinted else 1.3 * guess
                    kth = _query_block(row, (xi, yi, fx, fy), k, side, margin, wrap, block,
                                       rows, picks, t, floor)
                    reach = (side + edge) * (1.0 - 1e-12)   # margin: cell-index rounding
                    if kth < reach * reach:
                        for a in range(k):
                            neighbours[i, a] = pick_j[a]
                        last_d2[i] = kth
                        guess = kth
                        continue
                _query_rings(i, xi, yi, cx, cy, edge, k, box, periodic, grid, cells,
                             neighbours[i], best_d2)
                last_d2[i] = best_d2[k - 1]
                guess = best_d2[k - 1]


@njit(cache=True)
def _neighbours_kernel(pos, k, box, periodic, max_cells, occupancy, cell, start, order,
                       sorted_xy, neighbours, last_d2, hint, hint_factor, best_d2, pick_d2,
                       pick_j):
    grid = topological_grid(pos, box, periodic, max_cells, occupancy)
    x0, y0, side, nx, ny = grid
    sort_into_grid(pos, x0, y0, side, nx, ny, cell, start, order, sorted_xy)
    knn_columns(k, box, periodic, grid, (start, order, sorted_xy), (neighbours, last_d2),
                hint[0] != 0, hint_factor, (best_d2, pick_d2, pick_j), 0, nx)
    hint[0] = 1


@njit(cache=True)
def sum_over_neighbours(neighbours, vectors, sums):
    """sums[i] = Σ_m vectors[neighbours[i, m]], m = 0 (nearest) .. k-1."""
    n, k = neighbours.shape
    for i in range(n):
        sx = 0.0
        sy = 0.0
        for m in range(k):
            j = neighbours[i, m]
            sx += vectors[j, 0]
            sy += vectors[j, 1]
        sums[i, 0] = sx
        sums[i, 1] = sy


@njit(cache=True)
def _sums_kernel(pos, vectors, k, box, periodic, max_cells, occupancy, cell, start, order,
                 sorted_xy, neighbours, last_d2, hint, hint_factor, best_d2, pick_d2, pick_j,
                 sums):
    _neighbours_kernel(pos, k, box, periodic, max_cells, occupancy, cell, start, order,
                       sorted_xy, neighbours, last_d2, hint, hint_factor, best_d2, pick_d2,
                       pick_j)
    sum_over_neighbours(neighbours, vectors, sums)


def _check(pos, k, box, periodic):
    pos = np.ascontiguousarray(pos, dtype=np.float64)
    n = pos.shape[0]
    if pos.ndim != 2 or pos.shape[1] != 2:
        raise ValueError(f"positions must have shape (N, 2), got {pos.shape}")
    if not 1 <= int(k) <= n - 1:
        raise ValueError(f"n_nearest k = {k} must be in [1, N - 1] = [1, {n - 1}]")
    if periodic and not (math.isfinite(box) and box > 0):
        raise ValueError(f"periodic box side L = {box!r} must be finite and > 0")
    return pos, int(k), float(box) if periodic else 1.0


def topological_sums_into(pos, vectors, k, box, periodic, work: TopologicalWorkspace, sums):
    """sums (N, 2) = Σ_{j among the k nearest of i} vectors[j], in place, with the scratch
    arrays of ``work`` (its ``neighbours`` then hold the lists, and the next call starts its
    search from them: fastest when called step after step). ``pos`` and ``vectors`` (N, 2)
    C-contiguous float64; positions of a periodic box in [0, L). No checks (the hot path)."""
    _sums_kernel(pos, vectors, k, box, periodic, *work.arrays(), sums)


def topological_neighbours(pos, k, box=math.inf, periodic=False) -> np.ndarray:
    """(N, k) int64: row i lists the k nearest j ≠ i of particle i, nearest first, ties by the
    smaller index; minimum image in a periodic box of side ``box`` (positions in [0, L))."""
    pos, k, box = _check(pos, k, box, periodic)
    work = TopologicalWorkspace.allocate(pos.shape[0], k)
    _neighbours_kernel(pos, k, box, bool(periodic), *work.arrays())
    return work.neighbours


def topological_sums(pos, vectors, k, box=math.inf, periodic=False) -> np.ndarray:
    """(N, 2): S_i = Σ_{j among the k nearest of i} vectors[j] (allocating; tests, analysis)."""
    pos, k, box = _check(pos, k, box, periodic)
    vectors = np.ascontiguousarray(vectors, dtype=np.float64)
    if vectors.shape != pos.shape:
        raise ValueError(f"vectors must have shape {pos.shape}, got {vectors.shape}")
    work = TopologicalWorkspace.allocate(pos.shape[0], k)
    sums = np.empty_like(vectors)
    topological_sums_into(pos, vectors, k, box, bool(periodic), work, sums)
    return sums


# --------------------------------------------------------------------------- registration
NAME = "topological"
N_NEAREST = Field("n_nearest", 7, Spec("k", "number of nearest neighbours for neighbours = "
                                            "topological (Ballerini et al. 2008: 7)",
                                       low=1, high=10_000_000))


def _check_params(p) -> None:
    if p.neighbours != NAME:
        if p.n_nearest != N_NEAREST.default:
            raise ParameterError(f"parameter 'n_nearest' = {p.n_nearest} is set but neighbours "
                                 f"= {p.neighbours!r}: it applies to neighbours = '{NAME}' only "
                                 f"(default {N_NEAREST.default})")
        return
    if p.n_nearest >= p.n_particles:
        raise ParameterError(f"parameter 'n_nearest' = {p.n_nearest} with n_particles = "
                             f"{p.n_particles}: a particle has only N - 1 others, valid range "
                             f"[1, {p.n_particles - 1}]")


def _build(params, ws):
    n, k = params.n_particles, params.n_nearest
    work = TopologicalWorkspace.allocate(n, k)
    box, periodic = float(ws.box), bool(ws.periodic)

    def sums(positions, vectors, out):
        topological_sums_into(positions, vectors, k, box, periodic, work, out)
    return sums


def _adjacency(positions, params):
    return topological_adjacency_brute(positions, params.n_nearest, kernel_box(params),
                                       params.periodic)


NEIGHBOURS.register(NeighbourPart(
    NAME, "the n_nearest closest particles, ties by index (Ballerini et al. 2008)", _build,
    _adjacency, fields=(N_NEAREST,), check=_check_params,
    memory=lambda p: p.n_particles * p.n_nearest * 8 + 16 * p.n_particles * 8))  # lists, scratch
