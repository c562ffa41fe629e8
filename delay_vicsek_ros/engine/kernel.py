"""Compiled step kernel of the delay Vicsek model (numba, single thread, cell lists, O(N)).

One call advances every particle from step t to t+1 (Geiss, Kroy & Holubec, Eqs. 1-3 and 15):

    s_i       = h_i(t) + sum_{j != i, |r_i(t-τ) - r_j(t-τ)| < R} h_j(t-τ)
    h_i(t+1)  = T_{b_i} R_{ξ_i}[ s_i / |s_i| ]        (free particles and bias leaders)
    h_i(t+1)  = T_{b_i} h_i(t)                        (driven leaders: turn, hold)
    r_i(t+1)  = r_i(t) + v0 h_i(t+1)

with headings h = v / v0 (unit vectors, so v0 = 0 works), ξ_i uniform on [-η, η] (drawn by the
caller from a numpy Generator), and b_i the per-particle extra rotation (φ for bias and turn
leaders, 0 otherwise). If s_i = 0 exactly (perfectly cancelling neighbours) the particle keeps its
own heading before noise. Positions in a periodic box are wrapped into [0, L).

The neighbour search is a cell list on the delayed positions with cells of side >= R, visited as a
half shell (each unordered pair once, contributions added to both partners); in a periodic box
distances use the minimum image. The cell list is rebuilt every step: cost O(N).

Nothing here is parallel: a ``parallel=True`` numba function spins OpenMP threads merely by being
loaded, which slows concurrent single-thread processes on small machines.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, uint64

__all__ = ["step_cells", "neighbour_counts_cells", "cell_grid", "workspace"]


@njit(cache=True, inline="always")
def _wrap(x, L):
    """x mod L in [0, L), robust to rounding at both ends."""
    x -= L * math.floor(x / L)
    if x < 0.0:
        x += L
    if x >= L:
        x -= L
    return x


@njit(cache=True)
def cell_grid(pos, radius, box, periodic, cap):
    """Return (x0, y0, cell_side, nx, ny) of a grid with cells of side >= radius.

    Periodic: nx = ny = floor(L / R) cells of side L / nx (halved while there would be more than
    ``cap`` cells). Open: a grid over the bounding box of ``pos``; the cell side doubles until the
    grid has at most ``cap`` cells (still correct, since a larger cell never hides a neighbour).
    ``cap`` must be >= 9 (the smallest periodic grid); the caller's ``start`` array holds cap + 1.
    """
    if periodic:
        # floor(L / R) cells per side (>= 3: the box is at least 3R); fewer, larger cells if
        # that grid would exceed ``cap`` cells (a dilute box) -- never fewer than 3 per side
        n = int(math.floor(box / radius))
        while n * n > cap and n > 3:
            n = max(3, n // 2)
        return 0.0, 0.0, box / n, n, n
    x0 = pos[0, 0]
    x1 = pos[0, 0]
    y0 = pos[0, 1]
    y1 = pos[0, 1]
    for i in range(pos.shape[0]):
        x = pos[i, 0]
        y = pos[i, 1]
        if x < x0:
            x0 = x
        if x > x1:
            x1 = x
        if y < y0:
            y0 = y
        if y > y1:
            y1 = y
    side = radius
    while True:
        nx = int((x1 - x0) / side) + 1
        ny = int((y1 - y0) / side) + 1
        if nx * ny <= cap:
            return x0, y0, side, nx, ny
        side *= 2.0


@njit(cache=True)
def _sort_into_cells(pos, x0, y0, side, nx, ny, cell, order, start):
    """Counting sort of particles by cell (x-major, y-minor) into the workspace arrays.

    On return ``order[k]`` is the k-th particle in cell order and the particles of cell c are
    ``order[start[c]:start[c+1]]``.
    """
    n = pos.shape[0]
    ncell = nx * ny
    for c in range(ncell + 1):
        start[c] = 0
    for i in range(n):
        cx = int((pos[i, 0] - x0) / side)
        cy = int((pos[i, 1] - y0) / side)
        if cx >= nx:
            cx = nx - 1
        elif cx < 0:
            cx = 0
        if cy >= ny:
            cy = ny - 1
        elif cy < 0:
            cy = 0
        c = cx * ny + cy
        cell[i] = c
        start[c + 1] += 1
    for c in range(ncell):
        start[c + 1] += start[c]
    # fill positions: reuse start shifted by one slot, then restore
    for i in range(n):
        c = cell[i]
        order[start[c]] = i
        start[c] += 1
    for c in range(ncell, 0, -1):
        start[c] = start[c - 1]
    start[0] = 0


@njit(cache=True, inline="always")
def _pair_range(P, A, b0, b1, xa, ya, hxa, hya, r2):
    """Pairs (a, b) for b in [b0, b1): add h_b to a (returned) and h_a to every b (in place).

    ``P[b] = (x, y, hx, hy)`` in cell order, ``A[b]`` the accumulated neighbour headings. ``xa,
    ya`` are a's coordinates already shifted by the periodic image of b's cells. Indices are
    unsigned so that numba emits no negative-index wrap-around code in this innermost loop, and
    the neighbour test is a mask (no branch to mispredict).
    """
    sax = 0.0
    say = 0.0
    for b in range(b0, b1):
        dx = P[b, 0] - xa
        dy = P[b, 1] - ya
        w = 1.0 if dx * dx + dy * dy < r2 else 0.0
        sax += w * P[b, 2]
        say += w * P[b, 3]
        A[b, 0] += w * hxa
        A[b, 1] += w * hya
    return sax, say


def workspace(n: int, cap: int) -> tuple:
    """Scratch arrays of the kernel for n particles and at most ``cap`` cells (allocated once):
    cell (n,), order (n,), start (cap+1,), P (n,4) and A (n,2)."""
    return (np.empty(n, np.int64), np.empty(n, np.int64), np.empty(cap + 1, np.int64),
            np.empty((n, 4)), np.empty((n, 2)))


@njit(cache=True)
def _neighbour_sums(dpos, dhead, radius, box, periodic, cap, sums, cell, order, start, P, A):
    """sums[i] += Σ_{j≠i, |dpos_i − dpos_j| < radius} dhead[j]   (in place; O(N)).

    Particles are counting-sorted into cells (x-major, y-minor), so that the cells (cx, cy..cy+k)
    of one column are contiguous in memory. Each unordered pair is visited once (half shell): for a
    particle in cell (cx, cy) the candidates are the rest of its own cell plus cell (cx, cy+1)
    (one contiguous range) and the cells (cx+1, cy-1..cy+1) (another contiguous range). In a
    periodic box a range that wraps is split and the far images are reached by shifting the
    particle's coordinates by ±L, so no per-pair minimum-image arithmetic is needed.
    """
    x0, y0, side, nx, ny = cell_grid(dpos, radius, box, periodic, cap)
    _sort_into_cells(dpos, x0, y0, side, nx, ny, cell, order, start)
    n = dpos.shape[0]
    for k in range(n):
        i = order[k]
        P[k, 0] = dpos[i, 0]
        P[k, 1] = dpos[i, 1]
        P[k, 2] = dhead[i, 0]
        P[k, 3] = dhead[i, 1]
        A[k, 0] = 0.0
        A[k, 1] = 0.0
    r2 = radius * radius
    one = uint64(1)
    for cx in range(nx):
        # the next column, and the x-shift that brings its particles next to this column
        cxn = cx + 1
        sxn = 0.0
        has_next = True
        if cxn == nx:
            if periodic:
                cxn = 0
                sxn = box
            else:
                has_next = False
        base = uint64(cxn * ny)
        own = uint64(cx * ny)
        for cy in range(ny):
            c = own + uint64(cy)
            a1 = uint64(start[c + one])
            for a in range(uint64(start[c]), a1):
                xa = P[a, 0]
                ya = P[a, 1]
                hxa = P[a, 2]
                hya = P[a, 3]
                # own column: rest of own cell, then cell cy+1 (wrapping to row 0)
                if cy + 1 < ny:
                    tx, ty = _pair_range(P, A, a + one, uint64(start[c + uint64(2)]),
                                         xa, ya, hxa, hya, r2)
                else:
                    tx, ty = _pair_range(P, A, a + one, a1, xa, ya, hxa, hya, r2)
                    if periodic:
                        s1, s2 = _pair_range(P, A, uint64(start[own]), uint64(start[own + one]),
                                             xa, ya - box, hxa, hya, r2)
                        tx += s1
                        ty += s2
                # next column: cells cy-1 .. cy+1
                if has_next:
                    xs = xa - sxn
                    lo = cy - 1
                    hi = cy + 1
                    if lo < 0:
                        if periodic:
                            s1, s2 = _pair_range(P, A, uint64(start[base + uint64(ny - 1)]),
                                                 uint64(start[base + uint64(ny)]),
                                                 xs, ya + box, hxa, hya, r2)
                            tx += s1
                            ty += s2
                        lo = 0
                    if hi >= ny:
                        if periodic:
                            s1, s2 = _pair_range(P, A, uint64(start[base]),
                                                 uint64(start[base + one]),
                                                 xs, ya - box, hxa, hya, r2)
                            tx += s1
                            ty += s2
                        hi = ny - 1
                    s1, s2 = _pair_range(P, A, uint64(start[base + uint64(lo)]),
                                         uint64(start[base + uint64(hi + 1)]),
                                         xs, ya, hxa, hya, r2)
                    tx += s1
                    ty += s2
                A[a, 0] += tx
                A[a, 1] += ty
    for k in range(n):
        i = order[k]
        sums[i, 0] += A[k, 0]
        sums[i, 1] += A[k, 1]


@njit(cache=True)
def neighbour_counts_cells(pos, radius, box, periodic, cap):
    """Number of neighbours (|r_i - r_j| < R, j != i) of every particle, via the cell list."""
    n = pos.shape[0]
    ones = np.zeros((n, 2))
    ones[:, 0] = 1.0
    sums = np.zeros((n, 2))
    cap = max(cap, 9)
    _neighbour_sums(pos, ones, radius, box, periodic, cap, sums, np.empty(n, np.int64),
                    np.empty(n, np.int64), np.empty(cap + 1, np.int64), np.empty((n, 4)),
                    np.empty((n, 2)))
    out = np.empty(n, np.int64)
    for i in range(n):
        out[i] = int(sums[i, 0] + 0.5)
    return out


@njit(cache=True)
def step_cells(cur_pos, cur_head, del_pos, del_head, noise, driven, rotation,
               speed, radius, box, periodic, cap, out_pos, out_head, sums,
               cell, order, start, P, A):
    """Advance one step; writes ``out_pos`` (N,2) and ``out_head`` (N,2).

    cur_pos, cur_head : (N,2) r(t), h(t).    del_pos, del_head : (N,2) r(t-τ), h(t-τ).
    noise : (N,) ξ_i in [-η, η].   driven : (N,) bool.   rotation : (N,) b_i in rad.
    ``out_*`` may alias the delayed arrays (they are read before being written) but not cur_*.
    ``sums`` (N,2) and the rest are scratch arrays from :func:`workspace` (no allocation here).
    """
    n = cur_pos.shape[0]
    for i in range(n):
        sums[i, 0] = cur_head[i, 0]
        sums[i, 1] = cur_head[i, 1]
    _neighbour_sums(del_pos, del_head, radius, box, periodic, cap, sums,
                    cell, order, start, P, A)
    for i in range(n):
        if driven[i]:
            hx = cur_head[i, 0]
            hy = cur_head[i, 1]
            ang = rotation[i]
        else:
            sx = sums[i, 0]
            sy = sums[i, 1]
            norm = math.sqrt(sx * sx + sy * sy)
            if norm > 0.0:
                hx = sx / norm
                hy = sy / norm
            else:
                hx = cur_head[i, 0]
                hy = cur_head[i, 1]
            ang = noise[i] + rotation[i]
        if ang != 0.0:
            c = math.cos(ang)
            s = math.sin(ang)
            nhx = c * hx - s * hy
            nhy = s * hx + c * hy
            hx = nhx
            hy = nhy
        out_head[i, 0] = hx
        out_head[i, 1] = hy
        x = cur_pos[i, 0] + speed * hx
        y = cur_pos[i, 1] + speed * hy
        if periodic:
            x = _wrap(x, box)
            y = _wrap(y, box)
        out_pos[i, 0] = x
        out_pos[i, 1] = y
