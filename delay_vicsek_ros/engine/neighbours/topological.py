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
   open: a grid over the bounding box of the positions). Queries are taken cell by cell.
2. Fast path (open space, or a periodic grid of at least 4 x 4 cells): the particles of the
   3 x 3 cells around a cell are gathered once for all its particles, with the image shift of a
   wrapped cell (then the block's image is the minimum image, as |Δx| < 2a ≤ L/2). For each
   particle i the d² of the whole block are computed in one branch-free loop, the candidates
   below a threshold t (1.3 × the previous query's k-th d², grown until k are found: about
   k + 3 of them) are compacted and insertion-sorted by (d², j), and the first k taken. Every
   particle outside the block is at least a + (distance of i to the edge of its own cell) away,
   so the answer is exact when the k-th d² lies below that reach (strictly: a tie at the reach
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

import numpy as np
from numba import njit

from ...spec import Field, ParameterError, Spec
from ..brute import topological_adjacency_brute
from ..parts import NEIGHBOURS, NeighbourPart

__all__ = ["OCCUPANCY", "TopologicalWorkspace", "topological_grid", "topological_neighbours",
           "topological_sums", "topological_sums_into"]

#: Mean number of particles per grid cell the grid is sized for (measured best at k = 7,
#: ρ0 = 4 by benchmarks/bench_variants_b.py; any value gives the same neighbours).
OCCUPANCY = 4.0


@dataclass
class TopologicalWorkspace:
    """Scratch arrays of the k-nearest search for ``n`` particles, allocated once.

    cell (n,) int64 cell of each particle; start (max_cells + 1,) int64 first sorted row of
    every cell; order (n,) int64 particle of each sorted row; sorted_pos (n, 2) positions in
    sorted order; neighbours (n, k) int64 the result (row i: the k nearest of i, nearest first);
    best_d2 (k,) float64 the distances of the current candidates; cand_d2, cand_j, pick_d2,
    pick_j (n,) and block (4, n) the candidate buffers of the 3 x 3 fast path.
    """

    n: int
    k: int
    max_cells: int
    cell: np.ndarray
    start: np.ndarray
    order: np.ndarray
    sorted_pos: np.ndarray
    neighbours: np.ndarray
    best_d2: np.ndarray
    cand_d2: np.ndarray
    cand_j: np.ndarray
    pick_d2: np.ndarray
    pick_j: np.ndarray
    block: np.ndarray

    @classmethod
    def allocate(cls, n: int, k: int, max_cells: int | None = None) -> "TopologicalWorkspace":
        if not 1 <= k <= n - 1:
            raise ValueError(f"n_nearest k = {k} must be in [1, N - 1] = [1, {n - 1}]")
        cells = max(int(max_cells if max_cells is not None else 2 * n), 1)
        return cls(n, k, cells, np.zeros(n, np.int64), np.zeros(cells + 1, np.int64),
                   np.zeros(n, np.int64), np.zeros((n, 2)), np.zeros((n, k), np.int64),
                   np.zeros(k), np.zeros(n), np.zeros(n, np.int64), np.zeros(n),
                   np.zeros(n, np.int64), np.zeros((4, n)))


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
def _sort(pos, x0, y0, side, nx, ny, cell, start, order, sorted_pos):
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
        sorted_pos[k, 0] = pos[i, 0]
        sorted_pos[k, 1] = pos[i, 1]
    for c in range(ncell, 0, -1):  # start[c] now holds the end of cell c: shift back
        start[c] = start[c - 1]
    start[0] = 0


@njit(cache=True, inline="always")
def _min_image(d, box, half, periodic):
    if periodic:
        if d > half:
            d -= box
        elif d < -half:
            d += box
    return d


@njit(cache=True, inline="always")
def _scan_cell(i, xi, yi, c, start, order, sorted_pos, box, periodic, nb, best_d2, count, k):
    """Offer the particles of cell ``c`` to the sorted candidate list of particle i (row ``nb``
    of the neighbours array); returns the new candidate count."""
    half = 0.5 * box
    for row in range(start[c], start[c + 1]):
        j = order[row]
        if j == i:
            continue
        dx = _min_image(sorted_pos[row, 0] - xi, box, half, periodic)
        dy = _min_image(sorted_pos[row, 1] - yi, box, half, periodic)
        d2 = dx * dx + dy * dy
        if count == k:
            worst = best_d2[k - 1]
            if d2 > worst or (d2 == worst and j > nb[k - 1]):
                continue
            pos = k - 1
        else:
            pos = count
            count += 1
        # insertion: move larger (d², j) one place down
        while pos > 0 and (best_d2[pos - 1] > d2 or (best_d2[pos - 1] == d2 and nb[pos - 1] > j)):
            best_d2[pos] = best_d2[pos - 1]
            nb[pos] = nb[pos - 1]
            pos -= 1
        best_d2[pos] = d2
        nb[pos] = j
    return count


@njit(cache=True, inline="always")
def _cell_gap(u, xi, x0, side, box, half, periodic):
    """Lower bound of |x - xi| (minimum image if periodic) over the cell column/row u."""
    c = _min_image(x0 + (u + 0.5) * side - xi, box, half, periodic)
    return max(0.0, abs(c) - 0.5 * side)


@njit(cache=True)
def _query_rings(i, xi, yi, cx, cy, edge, k, box, periodic, x0, y0, side, nx, ny, start, order,
                 sorted_pos, nb, best_d2):
    """The general search of particle i (any k, any density): rings r = 0, 1, 2, ... with the
    sorted candidate list, cells that cannot hold a closer particle skipped."""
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
                    count = _scan_cell(i, xi, yi, u * ny + v, start, order, sorted_pos, box,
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
                count = _scan_cell(i, xi, yi, u * ny + v, start, order, sorted_pos, box,
                                   periodic, nb, best_d2, count, k)
        bound = (r * side + edge) * (1.0 - 1e-12)   # margin: rounding of the cell index
        if count == k and best_d2[k - 1] < bound * bound:
            return
        if not periodic and cx - r <= 0 and cy - r <= 0 and cx + r >= nx - 1 \
                and cy + r >= ny - 1:
            return   # the whole grid has been searched
        r += 1


@njit(cache=True)
def _gather_block(cx, cy, box, periodic, nx, ny, start, order, sorted_pos, block, block_j):
    """The particles of the 3 x 3 cells around cell (cx, cy) into the columns of ``block``
    (rows x, y, sx, sy) and ``block_j`` (their indices); (sx, sy) ∈ {−L, 0, L}² is the image shift that brings a
    wrapped cell next to (cx, cy) (0 in open space). Returns their number m."""
    m = 0
    for dx in range(-1, 2):
        u = cx + dx
        sx = 0.0
        if periodic:
            if u < 0:
                u += nx
                sx = -box
            elif u >= nx:
                u -= nx
                sx = box
        elif u < 0 or u >= nx:
            continue
        for dy in range(-1, 2):
            v = cy + dy
            sy = 0.0
            if periodic:
                if v < 0:
                    v += ny
                    sy = -box
                elif v >= ny:
                    v -= ny
                    sy = box
            elif v < 0 or v >= ny:
                continue
            c = u * ny + v
            for row in range(start[c], start[c + 1]):
                block[0, m] = sorted_pos[row, 0]
                block[1, m] = sorted_pos[row, 1]
                block[2, m] = sx
                block[3, m] = sy
                block_j[m] = order[row]
                m += 1
    return m


@njit(cache=True)
def _query_block(i, xi, yi, k, m, block, block_j, cand_d2, pick_d2, pick_j, guess, floor):
    """The fast path of particle i: the k nearest among the m particles of the 3 x 3 block
    around its cell (:func:`_gather_block`, shared by all particles of the cell).

    The d² of all candidates go to a buffer (a branch-free loop; the image shift
    makes it the minimum-image distance, computed as the oracle does: (x_j − x_i) + s); the
    candidates with d² ≤ t are compacted, t = 1.3 × ``guess`` (the previous query's k-th d²,
    close for a nearby particle) grown until they are at least k (about k + 3 of them), and
    insertion-sorted by (d², j). Returns the k-th d² (the result in ``pick_j[:k]``), or −1.0 if
    the block holds fewer than k others. The caller checks the block's reach.
    """
    if m - 1 < k:
        return -1.0
    bx, by, sx, sy = block[0], block[1], block[2], block[3]
    for a in range(m):
        dx = (bx[a] - xi) + sx[a]
        dy = (by[a] - yi) + sy[a]
        d2 = dx * dx + dy * dy
        cand_d2[a] = d2 if block_j[a] != i else np.inf
    t = max(1.3 * guess, floor)       # > 0, so that growing it terminates
    while True:                       # branch-free compaction of the candidates within t,
        c = 0                         # t grown until at least k of them are
        for a in range(m):
            pick_d2[c] = cand_d2[a]
            pick_j[c] = block_j[a]
            c += 1 if cand_d2[a] <= t else 0
        if c >= k:
            break
        t *= 1.5
    for a in range(1, c):             # insertion sort by (d², j)
        d2 = pick_d2[a]
        j = pick_j[a]
        p = a
        while p > 0 and (pick_d2[p - 1] > d2 or (pick_d2[p - 1] == d2 and pick_j[p - 1] > j)):
            pick_d2[p] = pick_d2[p - 1]
            pick_j[p] = pick_j[p - 1]
            p -= 1
        pick_d2[p] = d2
        pick_j[p] = j
    return pick_d2[k - 1]


@njit(cache=True)
def _knn(k, box, periodic, x0, y0, side, nx, ny, start, order, sorted_pos, neighbours, best_d2,
         cand_d2, cand_j, pick_d2, pick_j, block):
    """neighbours[i] = the k nearest of every particle i; queries taken cell by cell (the
    particles of a cell share their 3 x 3 block; nearby queries give a good threshold guess)."""
    # the block's unwrapped image is the minimum image only if |Δx| < 2a ≤ L/2
    fast = (not periodic) or (nx >= 4 and ny >= 4)
    guess = side * side
    floor = 1e-6 * side * side
    for cx in range(nx):
        for cy in range(ny):
            c0 = cx * ny + cy
            if start[c0] == start[c0 + 1]:
                continue
            m = 0
            if fast:
                m = _gather_block(cx, cy, box, periodic, nx, ny, start, order, sorted_pos,
                                  block, cand_j)
            for row in range(start[c0], start[c0 + 1]):
                i = order[row]
                xi = sorted_pos[row, 0]
                yi = sorted_pos[row, 1]
                fx = xi - (x0 + cx * side)
                fy = yi - (y0 + cy * side)
                edge = max(0.0, min(min(fx, side - fx), min(fy, side - fy)))
                nb = neighbours[i]
                if fast:
                    kth = _query_block(i, xi, yi, k, m, block, cand_j, cand_d2, pick_d2,
                                       pick_j, guess, floor)
                    reach = (side + edge) * (1.0 - 1e-12)   # margin: cell-index rounding
                    if kth >= 0.0 and kth < reach * reach:
                        for a in range(k):
                            nb[a] = pick_j[a]
                        guess = kth
                        continue
                _query_rings(i, xi, yi, cx, cy, edge, k, box, periodic, x0, y0, side, nx, ny,
                             start, order, sorted_pos, nb, best_d2)
                guess = best_d2[k - 1]


@njit(cache=True)
def _neighbours_kernel(pos, k, box, periodic, max_cells, occupancy, cell, start, order,
                       sorted_pos, neighbours, best_d2, cand_d2, cand_j, pick_d2, pick_j,
                       block):
    x0, y0, side, nx, ny = topological_grid(pos, box, periodic, max_cells, occupancy)
    _sort(pos, x0, y0, side, nx, ny, cell, start, order, sorted_pos)
    _knn(k, box, periodic, x0, y0, side, nx, ny, start, order, sorted_pos, neighbours, best_d2,
         cand_d2, cand_j, pick_d2, pick_j, block)


@njit(cache=True)
def _sum_over(neighbours, vectors, sums):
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
                 sorted_pos, neighbours, best_d2, cand_d2, cand_j, pick_d2, pick_j, block,
                 sums):
    _neighbours_kernel(pos, k, box, periodic, max_cells, occupancy, cell, start, order,
                       sorted_pos, neighbours, best_d2, cand_d2, cand_j, pick_d2, pick_j,
                       block)
    _sum_over(neighbours, vectors, sums)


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
    arrays of ``work`` (its ``neighbours`` then hold the lists). ``pos`` and ``vectors`` (N, 2)
    C-contiguous float64; positions of a periodic box in [0, L). No checks (the hot path)."""
    _sums_kernel(pos, vectors, k, box, periodic, work.max_cells, OCCUPANCY, work.cell,
                 work.start, work.order, work.sorted_pos, work.neighbours, work.best_d2,
                 work.cand_d2, work.cand_j, work.pick_d2, work.pick_j, work.block, sums)


def topological_neighbours(pos, k, box=math.inf, periodic=False) -> np.ndarray:
    """(N, k) int64: row i lists the k nearest j ≠ i of particle i, nearest first, ties by the
    smaller index; minimum image in a periodic box of side ``box`` (positions in [0, L))."""
    pos, k, box = _check(pos, k, box, periodic)
    work = TopologicalWorkspace.allocate(pos.shape[0], k)
    _neighbours_kernel(pos, k, box, bool(periodic), work.max_cells, OCCUPANCY, work.cell,
                       work.start, work.order, work.sorted_pos, work.neighbours, work.best_d2,
                       work.cand_d2, work.cand_j, work.pick_d2, work.pick_j, work.block)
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
    box = params.box_length if params.periodic else 1.0
    return topological_adjacency_brute(positions, params.n_nearest, box, params.periodic)


NEIGHBOURS.register(NeighbourPart(
    NAME, "the n_nearest closest particles, ties by index (Ballerini et al. 2008)", _build,
    _adjacency, fields=(N_NEAREST,), check=_check_params))
