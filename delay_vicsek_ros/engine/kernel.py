"""Compiled step kernel of the delay Vicsek model (numba, single thread, cell lists, O(N)).

One call advances every particle from step t to t+1 (Geiss, Kroy & Holubec, Eqs. 1-3 and 15):

    s_i       = h_i(t) + sum_{j != i, |r_i(t-τ) - r_j(t-τ)| < R} h_j(t-τ)
    h_i(t+1)  = T_{b_i} R_{ξ_i}[ s_i / |s_i| ]        (free particles and bias leaders)
    h_i(t+1)  = T_{b_i} h_i(t)                        (driven leaders: turn, hold)
    r_i(t+1)  = r_i(t) + v0 h_i(t+1)

with headings h = v / v0 (unit vectors, so v0 = 0 works), ξ_i = η (2 u_i − 1) uniform on
[-η, η] (u_i drawn by the caller from a numpy Generator), and b_i the per-particle extra rotation
(φ for bias and turn leaders, 0 otherwise). If s_i = 0 exactly (perfectly cancelling neighbours) the particle keeps its
own heading before noise. Positions in a periodic box are wrapped into [0, L).

Neighbour search (rebuilt every step, O(N)):

* The delayed positions are counting-sorted into columns of width >= (1 + 1e-7) R, each cut into
  rows ROW_SPLIT times finer (x-major, y-minor), so that any band of rows of one column is one
  contiguous range of the sorted array ``P`` (x, y, hx, hy). A periodic box gets a *ghost layer*:
  the border rows and columns are copied, shifted by ±L, around the grid, so every range is
  contiguous and no minimum-image arithmetic is needed. (An open grid has an empty ghost layer.)
* The particles of one column are taken in *chunks* of W consecutive particles (SIMD lanes). A
  chunk spans rows r0..r1; its candidates are rows r0 - ROW_SPLIT .. r1 + ROW_SPLIT of the
  columns cx-1, cx, cx+1 (three contiguous ranges). One vector instruction tests one candidate
  against the W particles of the chunk at once (:func:`_chunk_sums`, LLVM vector IR: numba does
  not vectorize such short loops by itself).
* Every pair is visited from both sides (full shell): no scattered writes, and each lane adds its
  neighbours' headings *in increasing memory order whatever W is* (extra candidates add +0.0),
  so the sums are bit-for-bit the same for W = 4 (AVX2), 8 (AVX-512) or any other lane count:
  trajectories do not depend on the machine's vector width.

The rotation by ξ_i + b_i uses a branch-free, vectorized sin/cos (:func:`fast_sincos`, < 1 ulp),
and the update is branch-free over flat views so that it vectorizes too. Per particle-step at
N = 10⁴, ρ0 = 4 (benchmarks/bench_engine.py): the pair sums ≈ 19 ns, the sort ≈ 8-12 ns, the
rotations ≈ 4 ns, the update ≈ 6 ns.

Nothing here is parallel: a ``parallel=True`` numba function spins OpenMP threads merely by being
loaded, which slows concurrent single-thread processes on small machines.
"""
from __future__ import annotations

import math

import numpy as np
from llvmlite import binding as _llvm
from llvmlite import ir
from numba import literally, njit, types
from numba.core.errors import TypingError
from numba.extending import intrinsic

__all__ = ["step_cells", "run_cells", "neighbour_counts_cells", "neighbour_sums", "cell_grid",
           "workspace", "LANES", "fast_sincos"]


def _host_lanes() -> int:
    try:
        features = _llvm.get_host_cpu_features()
        return 8 if features.get("avx512f", False) else 4
    except RuntimeError:  # pragma: no cover - llvmlite could not read the host's features
        return 4


#: SIMD lanes (particles per chunk) used on this machine; the results do not depend on it.
LANES = _host_lanes()
#: The largest lane count :func:`workspace` pads for.
MAX_LANES = 16


# --------------------------------------------------------------------------- SIMD chunk kernel
@intrinsic
def _chunk_sums(typingctx, P, Q, a0, lo0, hi0, lo1, hi1, lo2, hi2, r2, lanes):
    """Q[a0+l, :] = Σ_b w(a0+l, b) (P[b,2], P[b,3]) for the lanes l < W, over
    b in [lo0, hi0) ∪ [lo1, hi1) ∪ [lo2, hi2) in that order, where w = 1 if b != a0+l and
    |P[b,:2] − P[a0+l,:2]|² < r2, else 0. ``P`` (M, 4) holds (x, y, hx, hy) rows.

    All W lanes are computed and stored (the caller pads the arrays by W); one candidate b is
    broadcast against the W particles per iteration, so every lane adds its terms in increasing b
    -- the same order, hence the same bits, whatever W.
    """
    if not isinstance(lanes, types.IntegerLiteral):
        return None
    for arr, cols in ((P, 4), (Q, 2)):   # the address arithmetic below assumes these layouts
        if not (isinstance(arr, types.Array) and arr.ndim == 2 and arr.layout == "C"
                and arr.dtype == types.float64):
            raise TypingError(f"_chunk_sums needs C-contiguous float64 (rows, {cols}) arrays, "
                              f"got {arr}")
    W = int(lanes.literal_value)
    if not 1 <= W <= MAX_LANES:
        raise TypingError(f"lanes must be in [1, {MAX_LANES}] (the workspace padding), got {W}")
    i8 = types.int64
    sig = types.void(P, Q, i8, i8, i8, i8, i8, i8, i8, types.float64, lanes)

    def codegen(context, builder, signature, args):
        pP, pQ = (context.make_array(signature.args[k])(context, builder, args[k]).data
                  for k in range(2))
        a0, lo0, hi0, lo1, hi1, lo2, hi2, r2 = args[2:10]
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
        # interleave (x0, y0, x1, y1, ...) and store rows a0 .. a0+W-1 of Q at once
        both = builder.shuffle_vector(ax, ay, ir.Constant(ir.VectorType(i32, 2 * W),
                                                          [v for l in range(W)
                                                           for v in (l, W + l)]))
        dst = builder.gep(pQ, [builder.mul(a0, ir.Constant(i64, 2))])
        builder.store(both, builder.bitcast(dst, ir.VectorType(f64, 2 * W).as_pointer()),
                      align=8)
        return context.get_dummy_value()

    return sig, codegen


# --------------------------------------------------------------------------- cell grid and sort
@njit(cache=True, inline="always")
def _wrap(x, L):
    """x mod L in [0, L), robust to rounding at both ends."""
    x -= L * math.floor(x / L)
    if x < 0.0:
        x += L
    if x >= L:
        x -= L
    return x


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
    side = wide
    while True:
        nx = int((x1 - x0) / side) + 1
        ny = int((y1 - y0) / side) + 1
        if nx * ny <= cap:
            return x0, y0, side, nx, ny
        side *= 2.0


@njit(cache=True, inline="always")
def _coord_cell(v, v0, inv_side, n):
    """Cell index (0..n-1) of coordinate v on a grid starting at v0 (clamped: rounding)."""
    c = int((v - v0) * inv_side)
    if c >= n:
        c = n - 1
    elif c < 0:
        c = 0
    return c


#: Rows of a column are ROW_SPLIT times finer than the columns are wide: a chunk's candidates are
#: then rows r0 - ROW_SPLIT .. r1 + ROW_SPLIT, a band only ~R/ROW_SPLIT taller than needed.
ROW_SPLIT = 4


@njit(cache=True)
def _block_copy(P, src0, src1, dst, shx, shy):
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
    return (_coord_cell(x, x0, invx, nx) + 1) * ey + _coord_cell(y, y0, invy, nyr) + g


@njit(cache=True)
def _sort_into_cells(dpos, dhead, x0, y0, side, nx, ny, periodic, box, slot, cur, start, P):
    """Counting sort of the delayed particles into columns of width ``side`` cut into rows of
    height side / ROW_SPLIT, with a ghost layer: one column on each side and g = ROW_SPLIT rows
    at both ends of every column.

    With ey = ny·g + 2g rows per extended column, real row ry of real column cx is cell
    (cx+1)·ey + ry + g; on return its particles are rows ``start[c]:start[c+1]`` of ``P``
    (x, y, hx, hy), and particle i is row ``slot[i]``. A column's cells are contiguous.
    Periodic: the ghost cells hold the opposite border cells shifted by ±L, the corners shifted
    twice; open: they are empty. Returns the number of rows of ``P`` used.
    """
    n = dpos.shape[0]
    g = ROW_SPLIT
    nyr = ny * g
    ey = nyr + 2 * g
    ncell = (nx + 2) * ey
    invx = 1.0 / side
    invy = g / side
    for c in range(ncell + 1):
        start[c] = 0
    flat = dpos.reshape(2 * n)
    for i in range(n):            # vectorized: the cells, kept in slot until pass 2
        slot[i] = _cell_of(flat[2 * i], flat[2 * i + 1], x0, y0, invx, invy, nx, nyr, ey, g)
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
    for i in range(n):
        x = dpos[i, 0]
        y = dpos[i, 1]
        c = slot[i]
        k = cur[c]
        cur[c] = k + 1
        slot[i] = k
        P[k, 0] = x
        P[k, 1] = y
        P[k, 2] = dhead[i, 0]
        P[k, 3] = dhead[i, 1]
    if periodic:
        for cx in range(1, nx + 1):
            base = cx * ey
            # bottom ghosts: the top g real rows, shifted down; top ghosts: the bottom g, up
            _block_copy(P, start[base + nyr], start[base + nyr + g], start[base], 0.0, -box)
            _block_copy(P, start[base + g], start[base + 2 * g], start[base + g + nyr], 0.0, box)
        _block_copy(P, start[nx * ey], start[(nx + 1) * ey], start[0], -box, 0.0)
        _block_copy(P, start[ey], start[2 * ey], start[(nx + 1) * ey], box, 0.0)
    return start[ncell]


def workspace(n: int, cap: int) -> tuple:
    """Scratch arrays of the kernel for n particles and grids of at most ``cap`` cells, allocated
    once: slot (n,), cur and start (cells of the grid, with its rows split and its ghost layer,
    + 1), P (rows, 4), Q (rows, 2), G (n, 2), C and S (n,), where rows = 4n (each particle and at
    most three periodic copies) + padding for the SIMD lanes. Zero-filled, so padding lanes
    compute on finite data.
    """
    cells = ROW_SPLIT * (3 * cap + 8) + 1   # (nx+2)(ny+2)·g + 1 for nx*ny <= cap
    rows = 4 * n + 2 * MAX_LANES
    return (np.zeros(n, np.int32), np.zeros(cells, np.int32), np.zeros(cells, np.int32),
            np.zeros((rows, 4)), np.zeros((rows, 2)), np.zeros((n, 2)), np.zeros(n),
            np.zeros(n))


# --------------------------------------------------------------------------- neighbour sums
@njit(cache=True)
def _pair_sums(dpos, dhead, radius, box, periodic, cap, slot, cur, start, P, Q, lanes):
    """Q[slot[i]] = Σ_{j≠i, |dpos_i − dpos_j| < radius} dhead[j]; O(N).

    ``lanes`` (W) must be a compile-time constant (it is made literal here).
    """
    _pair_sums_w(dpos, dhead, radius, box, periodic, cap, slot, cur, start, P, Q,
                 literally(lanes))


@njit(cache=True)
def _pair_sums_w(dpos, dhead, radius, box, periodic, cap, slot, cur, start, P, Q, lanes):
    x0, y0, side, nx, ny = cell_grid(dpos, radius, box, periodic, cap)
    _sort_into_cells(dpos, dhead, x0, y0, side, nx, ny, periodic, box, slot, cur, start, P)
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
            r0 = _coord_cell(P[a, 1], y0, invy, nyr)
            r1 = _coord_cell(P[last, 1], y0, invy, nyr) + 2 * g + 1
            left = col - ey
            right = col + ey
            _chunk_sums(P, Q, a,
                        start[left + r0], start[left + r1],
                        start[col + r0], start[col + r1],
                        start[right + r0], start[right + r1], r2, lanes)
            a += lanes


@njit(cache=True)
def _neighbour_sums(dpos, dhead, radius, box, periodic, cap, sums, slot, cur, start, P, Q, G, C,
                    S, lanes):
    """sums[i] += Σ_{j≠i, |dpos_i − dpos_j| < radius} dhead[j]   (in place; O(N))."""
    _pair_sums(dpos, dhead, radius, box, periodic, cap, slot, cur, start, P, Q, lanes)
    for i in range(dpos.shape[0]):
        k = slot[i]
        sums[i, 0] += Q[k, 0]
        sums[i, 1] += Q[k, 1]


@njit(cache=True)
def _pair_sums_host(dpos, dhead, radius, box, periodic, cap, slot, cur, start, P, Q):
    """:func:`_pair_sums` with this machine's lanes (callable from Python: benchmarks)."""
    _pair_sums(dpos, dhead, radius, box, periodic, cap, slot, cur, start, P, Q, LANES)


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
        args = (dpos, dhead, float(radius), float(box), bool(periodic), cap, sums,
                *workspace(n, cap))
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


# --------------------------------------------------------------------------- sin and cos
_PIO2_HI = 1.57079632673412561417e+00     # first 33 bits of π/2
_PIO2_LO = 6.07710050650619224932e-11     # π/2 - _PIO2_HI
_TWO_OVER_PI = 6.36619772367581382433e-01
_S1, _S2, _S3 = -1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04
_S4, _S5, _S6 = 2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10
_C1, _C2, _C3 = 4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05
_C4, _C5, _C6 = -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11
#: |x| below which :func:`fast_sincos` reduces exactly enough (larger angles go to libm)
SINCOS_RANGE = 1e5


@njit(cache=True, inline="always")
def fast_sincos(x):
    """(cos x, sin x), errors below 1 ulp for |x| < SINCOS_RANGE (undefined beyond).

    Branch-free, so that a loop over it vectorizes (libm's pair costs ~6x more here): reduction
    by the nearest multiple k of π/2 in two parts (k π/2_hi is exact for |k| < 2^20), the fdlibm
    kernels on [-π/4, π/4] (FreeBSD k_sin.c, k_cos.c with tail 0), and the quadrant k mod 4
    chosen by selects.
    """
    k = math.floor(x * _TWO_OVER_PI + 0.5)
    r = (x - k * _PIO2_HI) - k * _PIO2_LO
    z = r * r
    w = z * z
    s = r + (z * r) * (_S1 + z * (_S2 + z * (_S3 + z * (_S4 + z * (_S5 + z * _S6)))))
    rc = z * (_C1 + z * (_C2 + z * _C3)) + w * w * (_C4 + z * (_C5 + z * _C6))
    hz = 0.5 * z
    c1 = 1.0 - hz
    c = c1 + (((1.0 - c1) - hz) + z * rc)
    q = k - 4.0 * math.floor(k * 0.25)          # k mod 4 in {0, 1, 2, 3}
    odd = (q == 1.0) | (q == 3.0)
    cq = s if odd else c
    sq = c if odd else s
    cq = -cq if (q == 1.0) | (q == 2.0) else cq
    sq = -sq if q >= 2.0 else sq
    return cq, sq


@njit(cache=True)
def _rotations(noise_u, eta, driven, rotation, C, S):
    """C[i], S[i] = cos, sin of the step's rotation angle of particle i: b_i for driven leaders,
    ξ_i + b_i otherwise, with ξ_i = η (2 u_i − 1) (bit-for-bit numpy's ``uniform(-1, 1) * η``).
    A vectorized loop; angles beyond SINCOS_RANGE (not reachable from the parameter schema) are
    redone with libm."""
    n = noise_u.shape[0]
    wide = 0
    for i in range(n):
        xi = (-1.0 + 2.0 * noise_u[i]) * eta
        ang = rotation[i] + (0.0 if driven[i] else xi)
        c, s = fast_sincos(ang)
        C[i] = c
        S[i] = s
        wide += 0 if abs(ang) < SINCOS_RANGE else 1
    if wide:
        for i in range(n):
            ang = rotation[i] + (0.0 if driven[i] else (-1.0 + 2.0 * noise_u[i]) * eta)
            if not abs(ang) < SINCOS_RANGE:
                C[i] = math.cos(ang)
                S[i] = math.sin(ang)


# --------------------------------------------------------------------------- one step
@njit(cache=True)
def _gather(slot, Q, G):
    """G[i] = Q[slot[i]]: the neighbour sums back in particle order."""
    for i in range(slot.shape[0]):
        k = slot[i]
        G[i, 0] = Q[k, 0]
        G[i, 1] = Q[k, 1]


@njit(cache=True)
def _update(cur_pos, cur_head, driven, speed, box, periodic, out_pos, out_head, G, C, S):
    """h(t+1) = R(C, S)[normalised h(t) + G] (free) or R(C, S) h(t) (driven); r(t+1) = r(t) +
    v0 h(t+1), wrapped into [0, L) if periodic. Branch-free over flat views, so that LLVM
    vectorizes it; positions more than one box away (v0 > L) are wrapped in a second pass."""
    n = cur_pos.shape[0]
    cp = cur_pos.reshape(2 * n)
    ch = cur_head.reshape(2 * n)
    op = out_pos.reshape(2 * n)
    oh = out_head.reshape(2 * n)
    g = G.reshape(2 * n)
    dr = driven.view(np.uint8)
    wide = 0
    for i in range(n):
        h0 = ch[2 * i]
        h1 = ch[2 * i + 1]
        sx = h0 + g[2 * i]                 # s_i = h_i(t) + Σ_j h_j(t-τ)
        sy = h1 + g[2 * i + 1]
        n2 = sx * sx + sy * sy
        free = (n2 > 0.0) & (dr[i] == 0)   # s_i = 0 exactly: keep h_i(t)
        inv = 1.0 / math.sqrt(n2 if free else 1.0)
        hx = sx * inv if free else h0
        hy = sy * inv if free else h1
        c = C[i]
        s = S[i]
        nhx = c * hx - s * hy
        nhy = s * hx + c * hy
        oh[2 * i] = nhx
        oh[2 * i + 1] = nhy
        x = cp[2 * i] + speed * nhx
        y = cp[2 * i + 1] + speed * nhy
        if periodic:
            x = x - box if x >= box else x
            x = x + box if x < 0.0 else x
            y = y - box if y >= box else y
            y = y + box if y < 0.0 else y
            wide += 0 if (0.0 <= x) & (x < box) & (0.0 <= y) & (y < box) else 1
        op[2 * i] = x
        op[2 * i + 1] = y
    if wide:
        for k in range(2 * n):
            if not (0.0 <= op[k] < box):
                op[k] = _wrap(op[k], box)


@njit(cache=True)
def step_cells(cur_pos, cur_head, del_pos, del_head, noise_u, eta, driven, rotation,
               speed, radius, box, periodic, cap, out_pos, out_head,
               slot, cur, start, P, Q, G, C, S):
    """Advance one step; writes ``out_pos`` (N,2) and ``out_head`` (N,2).

    cur_pos, cur_head : (N,2) r(t), h(t).    del_pos, del_head : (N,2) r(t-τ), h(t-τ).
    noise_u : (N,) uniform on [0, 1); the noise angle is ξ_i = η (2 u_i − 1) in [-η, η].
    driven : (N,) bool.   rotation : (N,) b_i in rad.
    ``out_*`` may alias the delayed arrays (they are read before being written) but not cur_*.
    The rest are scratch arrays from :func:`workspace` (no allocation here). All (N,2) arrays
    must be C-contiguous.
    """
    _pair_sums(del_pos, del_head, radius, box, periodic, cap, slot, cur, start, P, Q, LANES)
    _rotations(noise_u, eta, driven, rotation, C, S)
    _gather(slot, Q, G)
    _update(cur_pos, cur_head, driven, speed, box, periodic, out_pos, out_head, G, C, S)


@njit(cache=True, nogil=True)   # releases the GIL: batch.record_run stays interruptible
def run_cells(pos_ring, head_ring, t0, noise_u, eta, driven, rotation, speed, radius, box,
              periodic, cap, spare_pos, spare_head, slot, cur, start, P, Q, G, C, S):
    """``noise_u.shape[0]`` steps from step t0 on the delay ring buffer in one call (the
    per-call cost of :func:`step_cells` dominates small flocks): step k reads slots
    (t0+k) % D (current) and (t0+k+1) % D (delayed, then overwritten), D = τ+1, with the noise
    draws ``noise_u[k]``. Exactly ``noise_u.shape[0]`` calls of :func:`step_cells`.
    ``spare_*`` (N,2) hold the output for τ = 0 (D = 1), where it may not alias the input."""
    depth = pos_ring.shape[0]
    for k in range(noise_u.shape[0]):
        t = t0 + k
        c = t % depth
        o = (t + 1) % depth
        if depth == 1:
            step_cells(pos_ring[c], head_ring[c], pos_ring[o], head_ring[o], noise_u[k], eta,
                       driven, rotation, speed, radius, box, periodic, cap, spare_pos,
                       spare_head, slot, cur, start, P, Q, G, C, S)
            pos_ring[o, :, :] = spare_pos
            head_ring[o, :, :] = spare_head
        else:
            step_cells(pos_ring[c], head_ring[c], pos_ring[o], head_ring[o], noise_u[k], eta,
                       driven, rotation, speed, radius, box, periodic, cap, pos_ring[o],
                       head_ring[o], slot, cur, start, P, Q, G, C, S)
