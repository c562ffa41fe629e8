"""Metric neighbour part, fast path: the SIMD cell-list kernel (numba + LLVM vector IR, O(N)).

For every i it computes ``Σ_{j≠i, |r_i − r_j| < R} v_j`` (minimum image if periodic) from the
positions r and summed vectors v of one step (Geiss, Kroy & Holubec, Eq. 1: v = h(t−τ)).

* The positions are counting-sorted into columns of width >= (1 + 1e-7) R, each cut into
  rows ROW_SPLIT times finer (x-major, y-minor), so that any band of rows of one column is one
  contiguous range of the sorted array ``P`` (x, y, vx, vy). A periodic box gets a *ghost layer*:
  the border rows and columns are copied, shifted by ±L, around the grid, so every range is
  contiguous and no minimum-image arithmetic is needed. (An open grid has an empty ghost layer.)
* The particles of one column are taken in *chunks* of W consecutive particles (SIMD lanes). A
  chunk spans rows r0..r1; its candidates are rows r0 - ROW_SPLIT .. r1 + ROW_SPLIT of the
  columns cx-1, cx, cx+1 (three contiguous ranges). One vector instruction tests one candidate
  against the W particles of the chunk at once (:func:`chunk_sums`, LLVM vector IR: numba does
  not vectorize such short loops by itself).
* Every pair is visited from both sides (full shell): no scattered writes, and each lane adds its
  neighbours' vectors *in increasing memory order whatever W is* (extra candidates add +0.0),
  so the sums are bit-for-bit the same for W = 4 (AVX2), 8 (AVX-512) or any other lane count:
  trajectories do not depend on the machine's vector width.

:mod:`.metric` holds the plain-numba twin of this kernel (same sort, one particle at a time,
no IR), tested bit for bit against it, and registers the metric part; :mod:`.metric_window` the
large flocks' version (the same sums over a window of columns, without the sorted array).
"""
from __future__ import annotations

import math

import numpy as np
from llvmlite import binding as _llvm
from llvmlite import ir
from numba import literally, njit, types
from numba.core.errors import TypingError
from numba.extending import intrinsic

from ..grid import MAX_LANES, ROW_SPLIT

__all__ = ["cell_grid", "cell_key_grid", "cell_key", "grid_cells", "neighbour_sums",
           "neighbour_counts_cells", "LANES",
           "MAX_LANES", "ROW_SPLIT", "CELL_MARGIN", "metric_sums_simd"]


def _host_lanes() -> int:
    try:
        features = _llvm.get_host_cpu_features()
        return 8 if features.get("avx512f", False) else 4
    except RuntimeError:  # pragma: no cover - llvmlite could not read the host's features
        return 4


#: SIMD lanes (particles per chunk) used on this machine; the results do not depend on it.
LANES = _host_lanes()


# --------------------------------------------------------------------------- SIMD chunk kernel
@intrinsic
def chunk_sums(typingctx, P, Q, a0, q0, lo0, hi0, lo1, hi1, lo2, hi2, r2, lanes):
    """Q[q0+l, :] = Σ_b w(a0+l, b) (P[b,2], P[b,3]) for the lanes l < W, over
    b in [lo0, hi0) ∪ [lo1, hi1) ∪ [lo2, hi2) in that order, where w = 1 if b != a0+l and
    |P[b,:2] − P[a0+l,:2]|² < r2, else 0. ``P`` (M, 4) holds (x, y, hx, hy) rows; q0 = a0
    unless ``P`` is a window onto the rows (:mod:`.metric_window`).

    All W lanes are computed and stored (the caller pads the arrays by W); one candidate b is
    broadcast against the W particles per iteration, so every lane adds its terms in increasing b
    -- the same order, hence the same bits, whatever W.
    """
    if not isinstance(lanes, types.IntegerLiteral):
        return None
    for arr, cols in ((P, 4), (Q, 2)):   # the address arithmetic below assumes these layouts
        if not (isinstance(arr, types.Array) and arr.ndim == 2 and arr.layout == "C"
                and arr.dtype == types.float64):
            raise TypingError(f"chunk_sums needs C-contiguous float64 (rows, {cols}) arrays, "
                              f"got {arr}")
    W = int(lanes.literal_value)
    if not 1 <= W <= MAX_LANES:
        raise TypingError(f"lanes must be in [1, {MAX_LANES}] (the workspace padding), got {W}")
    i8 = types.int64
    sig = types.void(P, Q, i8, i8, i8, i8, i8, i8, i8, i8, types.float64, lanes)

    def codegen(context, builder, signature, args):
        pP, pQ = (context.make_array(signature.args[k])(context, builder, args[k]).data
                  for k in range(2))
        a0, q0, lo0, hi0, lo1, hi1, lo2, hi2, r2 = args[2:11]
        f64, i64, i32 = ir.DoubleType(), ir.IntType(64), ir.IntType(32)
        vd, vi = ir.VectorType(f64, W), ir.VectorType(i64, W)
        undef_d, undef_i = ir.Constant(vd, ir.Undefined), ir.Constant(vi, ir.Undefined)
        zeros_i32 = ir.Constant(ir.VectorType(i32, W), [0] * W)

        def splat(value, undef):
            v = builder.insert_element(undef, value, ir.Constant(i32, 0))
            return builder.shuffle_vector(v, undef, zeros_i32)

        def elem(index, comp):       # &P[index, comp]
            k = builder.add(builder.mul(index, ir.Constant(i64, 4)), ir.Constant(i64, comp))
            return builder.gep(pP, [k])

        xa, ya = undef_d, undef_d
        for lane in range(W):
            idx = builder.add(a0, ir.Constant(i64, lane))
            xa = builder.insert_element(xa, builder.load(elem(idx, 0)), ir.Constant(i32, lane))
            ya = builder.insert_element(ya, builder.load(elem(idx, 1)), ir.Constant(i32, lane))
        rv = splat(r2, undef_d)
        ia = builder.add(splat(a0, undef_i), ir.Constant(vi, list(range(W))))
        zero = ir.Constant(vd, [0.0] * W)
        ax, ay = zero, zero
        for lo, hi in ((lo0, hi0), (lo1, hi1), (lo2, hi2)):
            entry = builder.block
            head = builder.append_basic_block("chunk.head")
            body = builder.append_basic_block("chunk.body")
            done = builder.append_basic_block("chunk.done")
            builder.branch(head)
            builder.position_at_end(head)
            b = builder.phi(i64)
            px = builder.phi(vd)
            py = builder.phi(vd)
            b.add_incoming(lo, entry)
            px.add_incoming(ax, entry)
            py.add_incoming(ay, entry)
            builder.cbranch(builder.icmp_signed("<", b, hi), body, done)
            builder.position_at_end(body)
            xb, yb, hxb, hyb = (splat(builder.load(elem(b, c)), undef_d) for c in range(4))
            dx = builder.fsub(xb, xa)
            dy = builder.fsub(yb, ya)
            d2 = builder.fadd(builder.fmul(dx, dx), builder.fmul(dy, dy))
            near = builder.and_(builder.fcmp_ordered("<", d2, rv),
                                builder.icmp_signed("!=", splat(b, undef_i), ia))
            nx_ = builder.fadd(px, builder.select(near, hxb, zero))
            ny_ = builder.fadd(py, builder.select(near, hyb, zero))
            tail = builder.block
            b.add_incoming(builder.add(b, ir.Constant(i64, 1)), tail)
            px.add_incoming(nx_, tail)
            py.add_incoming(ny_, tail)
            builder.branch(head)
            builder.position_at_end(done)
            ax, ay = px, py
        # interleave (x0, y0, x1, y1, ...) and store rows q0 .. q0+W-1 of Q at once
        both = builder.shuffle_vector(ax, ay, ir.Constant(ir.VectorType(i32, 2 * W),
                                                          [v for l in range(W)
                                                           for v in (l, W + l)]))
        dst = builder.gep(pQ, [builder.mul(q0, ir.Constant(i64, 2))])
        builder.store(both, builder.bitcast(dst, ir.VectorType(f64, 2 * W).as_pointer()),
                      align=8)
        return context.get_dummy_value()

    return sig, codegen




# --------------------------------------------------------------------------- cell grid and sort
#: Cells are at least (1 + CELL_MARGIN) R wide, so that rounding in the cell index of a coordinate
#: (|u| < 1e8 cells: error < 1e-8 cell) can never put two particles closer than R two cells apart.
CELL_MARGIN = 1e-7


@njit(cache=True)
def cell_grid(pos, radius, box, periodic, cap):
    """Return (x0, y0, cell_side, nx, ny) of a grid with cells of side >= (1 + CELL_MARGIN) R.

    Periodic: nx = ny = the largest n with L / n >= (1 + CELL_MARGIN) R (halved while there would
    be more than ``cap`` cells; never fewer than 3). Open: a grid over the bounding box of
    ``pos``; the cell side doubles until the grid has at most ``cap`` cells (still correct, since
    a larger cell never hides a neighbour). ``cap`` must be >= 9 (the smallest periodic grid).
    """
    wide = radius * (1.0 + CELL_MARGIN)
    if periodic:
        # (>= 3: the box is at least 3R); fewer, larger cells if that grid would exceed ``cap``
        # cells (a dilute box) -- never fewer than 3 per side
        n = max(3, int(math.floor(box / wide)))
        while n > 3 and box / n < wide:
            n -= 1
        while n * n > cap and n > 3:
            n = max(3, n // 2)
        return 0.0, 0.0, box / n, n, n
    x0, x1, y0, y1 = bounds(pos, 0, pos.shape[0])
    return open_grid(x0, x1, y0, y1, radius, cap)


@njit(cache=True, inline="always")
def bounds(pos, lo, hi):
    """(x min, x max, y min, y max) of the rows lo .. hi−1 (lo < hi) of ``pos``."""
    x0 = pos[lo, 0]
    x1 = pos[lo, 0]
    y0 = pos[lo, 1]
    y1 = pos[lo, 1]
    for i in range(lo, hi):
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
    return x0, x1, y0, y1


@njit(cache=True, inline="always")
def open_grid(x0, x1, y0, y1, radius, cap):
    """The open grid of :func:`cell_grid` over the bounding box [x0, x1] x [y0, y1]."""
    wide = radius * (1.0 + CELL_MARGIN)
    side = wide
    while True:
        nx = int((x1 - x0) / side) + 1
        ny = int((y1 - y0) / side) + 1
        if nx * ny <= cap:
            return x0, y0, side, nx, ny
        side *= 2.0


@njit(cache=True, inline="always")
def coord_cell(v, v0, inv_side, n):
    """Cell index (0..n-1) of coordinate v on a grid starting at v0 (clamped: rounding)."""
    c = int((v - v0) * inv_side)
    if c >= n:
        c = n - 1
    elif c < 0:
        c = 0
    return c




@njit(cache=True)
def block_copy(P, src0, src1, dst, shx, shy):
    """Rows P[src0:src1] copied to P[dst:] shifted by (shx, shy)."""
    k = dst
    for s in range(src0, src1):
        P[k, 0] = P[s, 0] + shx
        P[k, 1] = P[s, 1] + shy
        P[k, 2] = P[s, 2]
        P[k, 3] = P[s, 3]
        k += 1


@njit(cache=True, inline="always")
def _cell_of(x, y, x0, y0, invx, invy, nx, nyr, ey, g):
    return (coord_cell(x, x0, invx, nx) + 1) * ey + coord_cell(y, y0, invy, nyr) + g


@njit(cache=True, inline="always")
def cell_key_grid(x0, y0, side, nx, ny):
    """The grid arguments (x0, y0, invx, invy, nx, nyr, ey, g) of :func:`cell_key` for a grid
    of :func:`cell_grid`: the cell key of :func:`sort_into_cells`."""
    g = ROW_SPLIT
    nyr = ny * g
    return x0, y0, 1.0 / side, g / side, nx, nyr, nyr + 2 * g, g


@njit(cache=True, inline="always")
def cell_key(x, y, grid):
    """The cell of (x, y) on ``grid`` (:func:`cell_key_grid`)."""
    return _cell_of(x, y, grid[0], grid[1], grid[2], grid[3], grid[4], grid[5], grid[6],
                    grid[7])


@njit(cache=True, inline="always")
def cell_starts(dpos, x0, y0, side, nx, ny, periodic, slot, cur, start):
    """The counting pass of :func:`sort_into_cells`: slot[i] = the cell of particle i,
    start[c] = the first row of cell c (ghost cells counted as the cells they copy;
    start[ncell] = rows in all), cur = start."""
    n = dpos.shape[0]
    g = ROW_SPLIT
    nyr = ny * g
    ey = nyr + 2 * g
    ncell = (nx + 2) * ey
    grid = cell_key_grid(x0, y0, side, nx, ny)
    for c in range(ncell + 1):
        start[c] = 0
    flat = dpos.reshape(2 * n)
    for i in range(n):            # vectorized: the cells, kept in slot until the scatter
        slot[i] = cell_key(flat[2 * i], flat[2 * i + 1], grid)
    for i in range(n):
        start[slot[i] + 1] += 1
    if periodic:
        # ghost rows of every real column, then the two ghost columns (with their ghost rows)
        for cx in range(1, nx + 1):
            base = cx * ey
            for j in range(g):
                start[base + j + 1] = start[base + nyr + j + 1]
                start[base + g + nyr + j + 1] = start[base + g + j + 1]
        for j in range(ey):
            start[j + 1] = start[nx * ey + j + 1]
            start[(nx + 1) * ey + j + 1] = start[ey + j + 1]
    for c in range(ncell):
        start[c + 1] += start[c]
        cur[c] = start[c]


@njit(cache=True)
def sort_into_cells(dpos, dhead, x0, y0, side, nx, ny, periodic, box, slot, cur, start, P):
    """Counting sort of the delayed particles into columns of width ``side`` cut into rows of
    height side / ROW_SPLIT, with a ghost layer: one column on each side and g = ROW_SPLIT rows
    at both ends of every column.

    With ey = ny·g + 2g rows per extended column, real row ry of real column cx is cell
    (cx+1)·ey + ry + g; on return its particles are rows ``start[c]:start[c+1]`` of ``P``
    (x, y, hx, hy), and particle i is row ``slot[i]``. A column's cells are contiguous.
    Periodic: the ghost cells hold the opposite border cells shifted by ±L, the corners shifted
    twice; open: they are empty. Returns the number of rows of ``P`` used. (Large flocks do not
    build ``P``: :mod:`.metric_window`.)
    """
    n = dpos.shape[0]
    g = ROW_SPLIT
    nyr = ny * g
    ey = nyr + 2 * g
    ncell = (nx + 2) * ey
    cell_starts(dpos, x0, y0, side, nx, ny, periodic, slot, cur, start)
    for i in range(n):
        c = slot[i]
        k = cur[c]
        cur[c] = k + 1
        slot[i] = k
        P[k, 0] = dpos[i, 0]
        P[k, 1] = dpos[i, 1]
        P[k, 2] = dhead[i, 0]
        P[k, 3] = dhead[i, 1]
    if periodic:
        for cx in range(1, nx + 1):
            base = cx * ey
            # bottom ghosts: the top g real rows, shifted down; top ghosts: the bottom g, up
            block_copy(P, start[base + nyr], start[base + nyr + g], start[base], 0.0, -box)
            block_copy(P, start[base + g], start[base + 2 * g], start[base + g + nyr], 0.0, box)
        block_copy(P, start[nx * ey], start[(nx + 1) * ey], start[0], -box, 0.0)
        block_copy(P, start[ey], start[2 * ey], start[(nx + 1) * ey], box, 0.0)
    return start[ncell]



# --------------------------------------------------------------------------- neighbour sums
@njit(cache=True, inline="always")
def grid_cells(nx, ny):
    """Length of the ``cur``/``start`` arrays a grid of nx × ny cells needs (ghost layer and
    row split included): ROW_SPLIT (nx + 2)(ny + 2) + 1."""
    return ROW_SPLIT * (nx + 2) * (ny + 2) + 1


@njit(cache=True)
def pair_sums(dpos, dhead, radius, box, periodic, cap, slot, cur, start, P, Q, lanes):
    """Q[slot[i]] = Σ_{j≠i, |dpos_i − dpos_j| < radius} dhead[j]; O(N). Returns 0, or, if the
    grid needs longer ``cur``/``start`` arrays than given, that length (nothing is written then).

    ``lanes`` (W) must be a compile-time constant (it is made literal here).
    """
    return pair_sums_lanes(dpos, dhead, radius, box, periodic, cap, slot, cur, start, P, Q,
                        literally(lanes))


@njit(cache=True)
def pair_sums_lanes(dpos, dhead, radius, box, periodic, cap, slot, cur, start, P, Q, lanes):
    x0, y0, side, nx, ny = cell_grid(dpos, radius, box, periodic, cap)
    need = grid_cells(nx, ny)
    if need > start.shape[0] or need > cur.shape[0]:
        return need
    sort_into_cells(dpos, dhead, x0, y0, side, nx, ny, periodic, box, slot, cur, start, P)
    g = ROW_SPLIT
    nyr = ny * g
    ey = nyr + 2 * g
    invy = g / side
    r2 = radius * radius
    for cx in range(1, nx + 1):
        col = cx * ey
        a = start[col + g]
        a_end = start[col + g + nyr]
        while a < a_end:
            last = min(a + lanes, a_end) - 1
            # rows of the chunk's ends; anything within R lies within g rows of them
            r0 = coord_cell(P[a, 1], y0, invy, nyr)
            r1 = coord_cell(P[last, 1], y0, invy, nyr) + 2 * g + 1
            left = col - ey
            right = col + ey
            chunk_sums(P, Q, a, a,
                        start[left + r0], start[left + r1],
                        start[col + r0], start[col + r1],
                        start[right + r0], start[right + r1], r2, lanes)
            a += lanes
    return 0


@njit(cache=True)
def _neighbour_sums(dpos, dhead, radius, box, periodic, cap, sums, slot, cur, start, P, Q, G, C,
                    S, lanes):
    """sums[i] += Σ_{j≠i, |dpos_i − dpos_j| < radius} dhead[j]   (in place; O(N))."""
    pair_sums(dpos, dhead, radius, box, periodic, cap, slot, cur, start, P, Q, lanes)
    for i in range(dpos.shape[0]):
        k = slot[i]
        sums[i, 0] += Q[k, 0]
        sums[i, 1] += Q[k, 1]


@njit(cache=True)
def pair_sums_host(dpos, dhead, radius, box, periodic, cap, slot, cur, start, P, Q):
    """:func:`pair_sums` with this machine's lanes (callable from Python: benchmarks)."""
    pair_sums(dpos, dhead, radius, box, periodic, cap, slot, cur, start, P, Q, LANES)


@njit(cache=True)
def _neighbour_sums_host(dpos, dhead, radius, box, periodic, cap, sums, slot, cur, start, P,
                         Q, G, C, S):
    _neighbour_sums(dpos, dhead, radius, box, periodic, cap, sums, slot, cur, start, P, Q, G, C,
                    S, LANES)


def neighbour_sums(dpos, dhead, radius, box, periodic, cap, lanes=None):
    """Σ_{j≠i, |r_i − r_j| < R} h_j for every i, (N, 2) (allocating; for tests and analysis).

    ``lanes``: SIMD lane count (default: this machine's :data:`LANES`); any value gives the same
    bits. A value other than LANES is compiled on first use and dispatched slowly (tests only).
    """
    dpos = np.ascontiguousarray(dpos, dtype=np.float64)
    dhead = np.ascontiguousarray(dhead, dtype=np.float64)
    n = dpos.shape[0]
    cap = max(int(cap), 9)
    if lanes is not None and not 1 <= int(lanes) <= MAX_LANES:
        raise ValueError(f"lanes must be in [1, {MAX_LANES}], got {lanes}")
    sums = np.zeros((n, 2))
    if n:
        from ..workspace import make_workspace

        args = (dpos, dhead, float(radius), float(box), bool(periodic), cap, sums,
                *make_workspace(n, cap)[4:])
        if lanes is None or int(lanes) == LANES:
            _neighbour_sums_host(*args)
        else:
            _neighbour_sums(*args, int(lanes))
    return sums


def neighbour_counts_cells(pos, radius, box, periodic, cap):
    """Number of neighbours (|r_i - r_j| < R, j != i) of every particle, via the cell list."""
    ones = np.zeros((len(pos), 2))
    ones[:, 0] = 1.0
    return np.rint(neighbour_sums(pos, ones, radius, box, periodic, cap)[:, 0]).astype(np.int64)




@njit(cache=True)
def gather_sums(slot, Q, G):
    """G[i] = Q[slot[i]]: the neighbour sums back in particle order."""
    for i in range(slot.shape[0]):
        k = slot[i]
        G[i, 0] = Q[k, 0]
        G[i, 1] = Q[k, 1]


@njit(cache=True)
def metric_sums_simd(positions, vectors, ws, out):
    """out[i] = Σ_{j≠i, |r_i − r_j| < R} vectors[j] (the neighbour-part contract, SIMD path)."""
    pair_sums(positions, vectors, ws.radius, ws.box, ws.periodic, ws.cap, ws.slot, ws.cur,
               ws.start, ws.rows, ws.row_sums, LANES)
    gather_sums(ws.slot, ws.row_sums, out)
