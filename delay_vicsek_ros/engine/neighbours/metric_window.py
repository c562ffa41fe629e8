"""Metric neighbour sums of large flocks: the cell sort, the pair sums and the gather fused over
a window of three columns (numba + the SIMD chunks of :mod:`.metric_simd`; the same sums, bit for
bit).

:func:`.metric_simd.pair_sums` sorts the delayed rows of the whole flock into ``rows`` (x, y,
hx, hy), reads them back column by column into the pair sums ``row_sums``, and
:func:`.metric_simd.gather_sums` reads ``row_sums`` back into particle order: once the flock
outgrows the caches, each is a pass over memory. Here the counting sort scatters only indices
(perm[k] = i, the particle of row k of ``rows``), and ``rows`` and ``row_sums`` are never built.
The rows of each extended column (its ghost rows included; the ghost columns are the copies of
the border columns they are) are pulled from the delayed arrays into one of three column
buffers at the head of ``rows``, just before the pair sums of the column before it need them;
the chunks of column cx read columns cx − 1, cx, cx + 1 from there, write their sums into a
buffer at the head of ``row_sums``, and the column's sums go from there to their particles'
rows of ``sums``. A chunk's candidates are the same rows in the same order as in ``rows``, so
every sum has the same bits. The pulls read the delayed arrays at scattered addresses and would
wait for memory; the lines they need are prefetched while the chunks of the column before
compute (:func:`..simd.prefetch_row`).

:mod:`..cell_order` uses it from WINDOW_MIN_PARTICLES on (docs/large-flocks.md).
"""
from __future__ import annotations

from numba import literally, njit

from ..simd import prefetch_row, prefetch_row_for_write
from .metric_simd import (LANES, MAX_LANES, ROW_SPLIT, block_copy, cell_starts, chunk_sums,
                          coord_cell, gather_sums, pair_sums_lanes, cell_grid, grid_cells)

__all__ = ["neighbour_sums_window", "neighbour_sums_window_host"]


@njit(cache=True, inline="always")
def _pull_column(dpos, dhead, perm, start, P, w0, src, ey, shx, periodic, box):
    """Extended column ``src`` (its real rows in the order of ``perm``, then its ghost rows as
    :func:`.metric_simd.sort_into_cells` makes them) into P[w0:], x shifted by ``shx`` (0, or
    ±L for a ghost column)."""
    g = ROW_SPLIT
    nyr = ey - 2 * g
    base = src * ey
    s0 = start[base] - w0                    # row k of P is row k - s0 of the buffer
    for k in range(start[base + g], start[base + g + nyr]):
        i = perm[k]
        r = k - s0
        P[r, 0] = dpos[i, 0] + shx           # (a real column: + 0.0, which changes no sum)
        P[r, 1] = dpos[i, 1]
        P[r, 2] = dhead[i, 0]
        P[r, 3] = dhead[i, 1]
    if periodic:
        # bottom ghosts: the top g real rows, shifted down; top ghosts: the bottom g, up
        block_copy(P, start[base + nyr] - s0, start[base + nyr + g] - s0, start[base] - s0,
                    0.0, -box)
        block_copy(P, start[base + g] - s0, start[base + 2 * g] - s0,
                    start[base + g + nyr] - s0, 0.0, box)


@njit(cache=True, inline="always")
def fill_column(dpos, dhead, perm, start, P, w0, e, nx, ey, periodic, box):
    """Extended column e (0 … nx + 1) into the buffer at row w0: a real column, or a ghost
    column (periodic: column nx shifted by −L, or column 1 by +L; open: empty)."""
    if 1 <= e <= nx:
        _pull_column(dpos, dhead, perm, start, P, w0, e, ey, 0.0, periodic, box)
    elif periodic:
        if e == 0:
            _pull_column(dpos, dhead, perm, start, P, w0, nx, ey, -box, periodic, box)
        else:
            _pull_column(dpos, dhead, perm, start, P, w0, 1, ey, box, periodic, box)


@njit(cache=True)
def neighbour_sums_window(dpos, dhead, radius, box, periodic, cap, slot, cur, start, P, Q, G,
                          perm, lanes):
    """G[i] = Σ_{j≠i, |dpos_i − dpos_j| < radius} dhead[j]: :func:`.metric_simd.pair_sums`
    then :func:`.metric_simd.gather_sums` (the same ``G``, bit for bit, and the same return value),
    with the rows pulled into a window of three column buffers at the head of ``P`` instead of
    sorted into all of it, and the sums of a column written from a buffer at the head of ``Q``
    straight to its particles' rows of ``G``. ``perm`` (int32, as long as ``P``) is scratch;
    ``slot`` is left holding the cells, not the rows. If a column is too long for the buffers
    (a flock crowded into one column of a small periodic box), or ``perm`` too short, the plain
    sort, sums and gather. ``lanes`` (W) is made a
    compile-time constant here (which costs a Python caller milliseconds a call: call it from
    compiled code)."""
    return _window_w(dpos, dhead, radius, box, periodic, cap, slot, cur, start, P, Q, G, perm,
                     literally(lanes))


@njit(cache=True)
def _window_w(dpos, dhead, radius, box, periodic, cap, slot, cur, start, P, Q, G, perm, lanes):
    x0, y0, side, nx, ny = cell_grid(dpos, radius, box, periodic, cap)
    need = grid_cells(nx, ny)
    if need > start.shape[0] or need > cur.shape[0]:
        return need
    g = ROW_SPLIT
    nyr = ny * g
    ey = nyr + 2 * g
    cell_starts(dpos, x0, y0, side, nx, ny, periodic, slot, cur, start)
    width = 0                                # rows of the longest extended column
    for e in range(nx + 2):
        width = max(width, start[(e + 1) * ey] - start[e * ey])
    span = width + MAX_LANES                 # a chunk's lanes may run W - 1 rows past its column
    if 3 * span > P.shape[0] or span > Q.shape[0] or perm.shape[0] < start[(nx + 2) * ey]:
        pair_sums_lanes(dpos, dhead, radius, box, periodic, cap, slot, cur, start, P, Q, lanes)
        gather_sums(slot, Q, G)
        return 0
    for i in range(dpos.shape[0]):           # the scatter, of indices only
        c = slot[i]
        k = cur[c]
        cur[c] = k + 1
        perm[k] = i
    fill_column(dpos, dhead, perm, start, P, 0, 0, nx, ey, periodic, box)
    fill_column(dpos, dhead, perm, start, P, span, 1, nx, ey, periodic, box)
    invy = g / side
    r2 = radius * radius
    for cx in range(1, nx + 1):
        fill_column(dpos, dhead, perm, start, P, ((cx + 1) % 3) * span, cx + 1, nx, ey, periodic,
                    box)
        col = cx * ey
        left = col - ey
        right = col + ey
        # row k of P (extended column e) is row k + off of the buffer of e; its sum, row
        # k - start[col] of the head of Q
        oc = (cx % 3) * span - start[col]
        ol = ((cx - 1) % 3) * span - start[left]
        orr = ((cx + 1) % 3) * span - start[right]
        a0 = start[col + g]
        a_end = start[col + g + nyr]
        # while the chunks compute (the pulls wait for memory, the chunks do not), the lines of
        # the particles of the column pulled after the next one, and of the rows of G that the
        # next column writes, are brought in: 0.93-0.95x the step at N = 10⁶
        ahead = cx + 2 if cx + 2 <= nx else (1 if periodic and cx + 2 == nx + 1 else 0)
        pk, pend = start[ahead * ey + g], start[ahead * ey + g + nyr]
        if ahead == 0:
            pend = pk
        gk, gend = start[col + ey + g], start[col + ey + g + nyr]
        if cx == nx:
            gend = gk
        a = a0
        while a < a_end:
            for _ in range(lanes):
                if pk < pend:
                    i = perm[pk]
                    prefetch_row(dpos, i)
                    prefetch_row(dhead, i)
                    pk += 1
                if gk < gend:
                    prefetch_row_for_write(G, perm[gk])
                    gk += 1
            last = min(a + lanes, a_end) - 1
            r0 = coord_cell(P[a + oc, 1], y0, invy, nyr)
            r1 = coord_cell(P[last + oc, 1], y0, invy, nyr) + 2 * g + 1
            chunk_sums(P, Q, a + oc, a - start[col],
                        start[left + r0] + ol, start[left + r1] + ol,
                        start[col + r0] + oc, start[col + r1] + oc,
                        start[right + r0] + orr, start[right + r1] + orr, r2, lanes)
            a += lanes
        for k in range(a0, a_end):
            i = perm[k]
            G[i, 0] = Q[k - start[col], 0]
            G[i, 1] = Q[k - start[col], 1]
    return 0


@njit(cache=True)
def neighbour_sums_window_host(dpos, dhead, radius, box, periodic, cap, slot, cur, start, P, Q,
                               G, perm):
    """:func:`neighbour_sums_window` with this machine's lanes, for Python callers (tests,
    benchmarks)."""
    return neighbour_sums_window(dpos, dhead, radius, box, periodic, cap, slot, cur, start, P,
                                 Q, G, perm, LANES)
