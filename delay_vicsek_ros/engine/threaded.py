"""The paper's fast path on k threads (a :class:`.threads.Team`), bit for bit the one-thread
step for every k.

A step of :func:`..kernel.step_cells` (or, on the cell-order storage of large flocks, of
:func:`..cell_order._step`) is cut into phases; between two phases the members meet at the
team's barrier. Member m of k:

1. **keys** (particles i in [m N/k, (m+1) N/k)): the cell of every particle of r(t−τ) (column
   and row, as :func:`.neighbours.metric_simd.cell_starts` computes it) and, per column, how
   many of its particles lie in the column (and in its bottom and top ROW_SPLIT rows: the
   ghost rows of a periodic box). An open box first reduces the bounding box of the positions
   (min and max: exact in any order).
2. **partition**: every member adds the counts up the same way and cuts the columns 1 … nx into
   k runs of consecutive columns holding about N/k particles each; then it moves the indices of
   its particles into the run (*bucket*) of the member owning their column, in increasing i.
3. **sort** (the member's columns): the counting sort of its bucket into its columns' cells,
   ghost rows included (the owners of columns nx and 1 also make the ghost columns): the rows
   of ``rows`` (or, in the window mode of large flocks, the indices ``perm``) and the cell starts
   are those of the one-thread sort, since a bucket lists its particles in increasing i.
4. **pair sums** (the member's columns): the SIMD chunks of each column, as in
   :func:`.neighbours.metric_simd.pair_sums_lanes` (every chunk starts where it starts there, so it
   has the same candidates in the same order) or, for large flocks, through a window of three
   column buffers of the member's own (:mod:`.neighbours.metric_window`).
5. **update** (particles i in [m N/k, (m+1) N/k)): the noise of the step computed from the
   generator's state (:func:`.pcg64.draws_rows`: draw number i, or order[q] for row q of the
   cell-order storage: the same numbers as drawing them, whoever computes them), the gather
   and :func:`.dynamics.vicsek_kernel.rotate_update` (bit for bit the rotations and the update
   of step_cells).

Every particle's sum is thus computed in the same order as with one thread and its update by
the same arithmetic: the trajectory does not depend on k, nor on the partition (which only
balances the work). Four barriers a step (five in an open box, one more before a re-sort and
for τ = 0).
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from . import pcg64
from .cell_order import WINDOW_MIN_PARTICLES, resort_storage, controls_to_storage
from .dynamics.vicsek_kernel import rotate_update
from .neighbours.metric_simd import (LANES, MAX_LANES, ROW_SPLIT, block_copy,
                                     chunk_sums, coord_cell, bounds, cell_grid, grid_cells,
                                     open_grid)
from .neighbours.metric_window import fill_column
from .simd import prefetch_row, prefetch_row_for_write
from .threads import barrier_wait

__all__ = ["TeamWork", "make_team_work", "team_steps", "MIN_PARTICLES_PER_THREAD",
           "MIN_PARTICLES_PER_THREAD_METRIC_VARIANT", "effective_threads"]

#: a step is split among threads only while every thread gets at least this many particles:
#: below, the four barriers of a step (≈ 5-40 µs each on a 2-core VM) cost more than the
#: work they share (≈ 30 ns per particle-step, so 2000 particles ≈ 60 µs)
MIN_PARTICLES_PER_THREAD = 2000

#: the same for a model variant with metric neighbours (:mod:`.threaded_parts`): its step is
#: two team calls with the delay part and the noise on one thread between them, and on two
#: cores it is no faster on 2 threads than on 1 up to 10⁵ particles (inertial spin 0.4-0.65×
#: at 10⁴, 1.0-1.09× at 10⁵, 1.33× at 10⁶; per-particle delays 0.35× / 0.86× / 1.02×;
#: docs/performance.md). The topological part, whose k-nearest queries are most of its
#: step, keeps MIN_PARTICLES_PER_THREAD.
MIN_PARTICLES_PER_THREAD_METRIC_VARIANT = 100_000


def effective_threads(threads: int, n: int, metric_variant: bool = False) -> int:
    """The threads a flock of ``n`` particles is stepped on when ``threads`` are asked for:
    at most one per MIN_PARTICLES_PER_THREAD particles (per
    MIN_PARTICLES_PER_THREAD_METRIC_VARIANT for a model variant with metric neighbours), at
    least 1."""
    per = MIN_PARTICLES_PER_THREAD_METRIC_VARIANT if metric_variant else \
        MIN_PARTICLES_PER_THREAD
    return max(1, min(int(threads), n // per))


class TeamWork(NamedTuple):
    """The team's scratch for one run of N particles on k threads (besides the
    :class:`~.workspace.Workspace`): ``keys`` (N,) int32 the cell of each particle,
    ``cols`` (N,) int32 its extended column, ``bucket`` (N,) int32 the particles by owner and ``bucket_keys`` their cells,
    ``counts`` (k, columns, 3) per member: particles per column, in its bottom and its top
    ROW_SPLIT rows; ``owner`` (k, columns) int32 and ``ext`` (k, columns) int64 each member's
    copy of the partition and of the columns' row counts; ``offsets`` (k, 3, k + 1) int64
    bucket and column bounds and bucket cursors; ``box`` (k, 4) the bounding boxes; ``bases`` (k, blocks, 2)
    uint64 the noise's block states; ``flag`` (2,) int64 member 0's news (a re-sort's
    result); ``spill`` (k, MAX_LANES, 2) each member's sums of its last chunk."""

    keys: np.ndarray
    cols: np.ndarray
    bucket: np.ndarray
    bucket_keys: np.ndarray
    counts: np.ndarray
    owner: np.ndarray
    ext: np.ndarray
    offsets: np.ndarray
    box: np.ndarray
    bases: np.ndarray
    flag: np.ndarray
    spill: np.ndarray


def make_team_work(n: int, threads: int, cells: int, blocks: int) -> TeamWork:
    """Scratch for n particles, ``threads`` members, a workspace whose ``start`` holds
    ``cells`` entries (any grid that fits it has at most cells // (3 ROW_SPLIT) + 1 extended
    columns) and noise jump tables of ``blocks`` high rows."""
    cols = cells // (3 * ROW_SPLIT) + 3
    k = int(threads)
    return TeamWork(np.zeros(n, np.int32), np.zeros(n, np.int32), np.zeros(n, np.int32),
                    np.zeros(n, np.int32),
                    np.zeros((k, cols, 3), np.int64), np.zeros((k, cols), np.int32),
                    np.zeros((k, cols), np.int64), np.zeros((k, 3, k + 1), np.int64),
                    np.zeros((k, 4)), np.zeros((k, blocks, 2), np.uint64),
                    np.zeros(2, np.int64), np.zeros((k, MAX_LANES, 2)))


@njit(cache=True, inline="always")
def member_share(n, m, k):
    return n * m // k, n * (m + 1) // k


@njit(cache=True)
def team_grid(dpos, ws, tw, sync, m, k):
    """(x0, y0, side, nx, ny) of :func:`.neighbours.metric_simd.cell_grid`, the bounding box of
    an open flock reduced over the members."""
    if ws.periodic:
        return cell_grid(dpos, ws.radius, ws.box, ws.periodic, ws.cap)
    a, b = member_share(dpos.shape[0], m, k)
    if b > a:
        tw.box[m, 0], tw.box[m, 1], tw.box[m, 2], tw.box[m, 3] = bounds(dpos, a, b)
    barrier_wait(sync)
    first = True
    x0 = x1 = y0 = y1 = 0.0
    for j in range(k):
        a, b = member_share(dpos.shape[0], j, k)
        if b <= a:
            continue
        if first:
            x0, x1, y0, y1 = tw.box[j, 0], tw.box[j, 1], tw.box[j, 2], tw.box[j, 3]
            first = False
        else:
            x0 = min(x0, tw.box[j, 0])
            x1 = max(x1, tw.box[j, 1])
            y0 = min(y0, tw.box[j, 2])
            y1 = max(y1, tw.box[j, 3])
    return open_grid(x0, x1, y0, y1, ws.radius, ws.cap)


@njit(cache=True)
def team_keys(dpos, x0, y0, side, nx, ny, tw, m, k):
    """Phase 1: cells and per-column counts of member m's particles."""
    g = ROW_SPLIT
    nyr = ny * g
    ey = nyr + 2 * g
    invx = 1.0 / side
    invy = g / side
    cnt = tw.counts[m]
    for e in range(nx + 2):
        cnt[e, 0] = 0
        cnt[e, 1] = 0
        cnt[e, 2] = 0
    a, b = member_share(dpos.shape[0], m, k)
    keys, cols = tw.keys, tw.cols
    for i in range(a, b):                  # (vectorized)
        e = coord_cell(dpos[i, 0], x0, invx, nx) + 1
        r = coord_cell(dpos[i, 1], y0, invy, nyr)
        keys[i] = e * ey + r + g
        cols[i] = e
    for i in range(a, b):
        e = cols[i]
        r = keys[i] - e * ey - g
        cnt[e, 0] += 1
        cnt[e, 1] += 1 if r < g else 0
        cnt[e, 2] += 1 if r >= nyr - g else 0


@njit(cache=True)
def team_partition(n, nx, periodic, tw, m, k):
    """Phase 2 (every member alike, into its own rows of ``tw``): the extended columns' row
    counts, the owner of every real column (k runs of consecutive columns of about n/k
    particles), the members' first columns and bucket starts; then member m's particles into
    the buckets. Returns the rows of the widest extended column."""
    ext = tw.ext[m]
    own = tw.owner[m]
    off = tw.offsets[m]
    width = 0
    for e in range(1, nx + 1):
        tot = 0
        edge = 0
        for j in range(k):
            tot += tw.counts[j, e, 0]
            edge += tw.counts[j, e, 1] + tw.counts[j, e, 2]
        ext[e] = tot + (edge if periodic else 0)
        width = max(width, ext[e])
    ext[0] = ext[nx] if periodic else 0
    ext[nx + 1] = ext[1] if periodic else 0
    # owners: column e goes to the member in whose share of n its middle particle falls
    cum = 0
    for e in range(1, nx + 1):
        tot = 0
        for j in range(k):
            tot += tw.counts[j, e, 0]
        own[e] = min(k - 1, ((2 * cum + tot) * k) // (2 * n)) if n > 0 else 0
        cum += tot
    # off[1, b] = first real column of member b (off[1, k] = nx + 1)
    b = 0
    off[1, 0] = 1
    for e in range(1, nx + 1):
        while b < own[e]:
            b += 1
            off[1, b] = e
    while b < k:
        b += 1
        off[1, b] = nx + 1
    # off[0, b] = first bucket slot of member b; member m's own slots in each bucket follow
    # those of members j < m
    total = 0
    for b in range(k):
        off[0, b] = total
        for e in range(off[1, b], off[1, b + 1]):
            for j in range(k):
                total += tw.counts[j, e, 0]
    off[0, k] = total
    for b in range(k):                          # off[2, b]: member m's cursor in bucket b
        slot = off[0, b]
        for e in range(off[1, b], off[1, b + 1]):
            for j in range(m):
                slot += tw.counts[j, e, 0]
        off[2, b] = slot
    a, z = member_share(n, m, k)
    bucket, bkeys, keys, cols = tw.bucket, tw.bucket_keys, tw.keys, tw.cols
    for i in range(a, z):
        b = own[cols[i]]
        s = off[2, b]
        bucket[s] = i
        bkeys[s] = keys[i]
        off[2, b] = s + 1
    return width


@njit(cache=True)
def team_sort(dpos, dhead, nx, ny, periodic, box, ws, perm, window, tw, m):
    """Phase 3: the counting sort of member m's bucket into its columns' cells (and the ghost
    columns next to columns nx and 1 if it owns those); ``window``: indices into ``perm``,
    else rows into ``ws.rows``."""
    g = ROW_SPLIT
    nyr = ny * g
    ey = nyr + 2 * g
    ncell = (nx + 2) * ey
    ext = tw.ext[m]
    off = tw.offsets[m]
    c0, c1 = off[1, m], off[1, m + 1]
    start, cur, P = ws.start, ws.cur, ws.rows
    row = 0
    for e in range(c0):
        row += ext[e]
    if c1 > c0:
        bucket, bkeys = tw.bucket, tw.bucket_keys
        s0, s1 = off[0, m], off[0, m + 1]
        for c in range(c0 * ey, c1 * ey):
            cur[c] = 0
        for s in range(s0, s1):
            cur[bkeys[s]] += 1
        for e in range(c0, c1):
            base = e * ey
            if periodic:
                for j in range(g):
                    cur[base + j] = cur[base + nyr + j]
                    cur[base + g + nyr + j] = cur[base + g + j]
            for c in range(base, base + ey):
                cnt = cur[c]
                start[c] = row
                cur[c] = row
                row += cnt
        if window:
            for s in range(s0, s1):
                c = bkeys[s]
                r = cur[c]
                cur[c] = r + 1
                perm[r] = bucket[s]
        else:
            slot = ws.slot
            for s in range(s0, s1):
                i = bucket[s]
                c = bkeys[s]
                r = cur[c]
                cur[c] = r + 1
                slot[i] = r
                P[r, 0] = dpos[i, 0]
                P[r, 1] = dpos[i, 1]
                P[r, 2] = dhead[i, 0]
                P[r, 3] = dhead[i, 1]
        if periodic and not window:
            for e in range(c0, c1):
                base = e * ey
                block_copy(P, start[base + nyr], start[base + nyr + g], start[base], 0.0,
                            -box)
                block_copy(P, start[base + g], start[base + 2 * g], start[base + g + nyr],
                            0.0, box)
    if c0 <= nx < c1:          # ghost column 0 (a copy of column nx) and the end
        shift = start[nx * ey]
        for j in range(ey):
            start[j] = (start[nx * ey + j] - shift) if periodic else 0
        total = 0
        for e in range(nx + 2):
            total += ext[e]
        start[ncell] = total
        if periodic and not window:
            # (the end of column nx from its row count: start[(nx + 1) ey] may not be set yet)
            block_copy(P, shift, shift + ext[nx], 0, -box, 0.0)
    if c0 <= 1 < c1:           # ghost column nx + 1 (a copy of column 1)
        first = 0
        for e in range(nx + 1):
            first += ext[e]
        shift = start[ey]
        for j in range(ey):
            start[(nx + 1) * ey + j] = first + ((start[ey + j] - shift) if periodic else 0)
        if periodic and not window:
            block_copy(P, shift, shift + ext[1], first, box, 0.0)


@njit(cache=True)
def team_sums_plain(y0, side, nx, ny, ws, tw, m):
    """Phase 4, plain: the pair sums of member m's columns into ``ws.row_sums``
    (:func:`.neighbours.metric_simd.pair_sums_lanes`'s loop)."""
    g = ROW_SPLIT
    nyr = ny * g
    ey = nyr + 2 * g
    invy = g / side
    r2 = ws.radius * ws.radius
    P, Q, start = ws.rows, ws.row_sums, ws.start
    off = tw.offsets[m]
    for cx in range(off[1, m], off[1, m + 1]):
        col = cx * ey
        a = start[col + g]
        a_end = start[col + g + nyr]
        while a < a_end:
            last = min(a + LANES, a_end) - 1
            r0 = coord_cell(P[a, 1], y0, invy, nyr)
            r1 = coord_cell(P[last, 1], y0, invy, nyr) + 2 * g + 1
            left = col - ey
            right = col + ey
            if a + LANES > a_end:
                # a column's last chunk: its lanes past the column would overwrite the first
                # rows of the next column, which may be another member's (with one thread the
                # next column's chunks come later)
                spill = tw.spill[m]
                chunk_sums(P, spill, a, 0, start[left + r0], start[left + r1],
                            start[col + r0], start[col + r1], start[right + r0],
                            start[right + r1], r2, LANES)
                for r in range(a, a_end):
                    Q[r, 0] = spill[r - a, 0]
                    Q[r, 1] = spill[r - a, 1]
            else:
                chunk_sums(P, Q, a, a, start[left + r0], start[left + r1], start[col + r0],
                            start[col + r1], start[right + r0], start[right + r1], r2, LANES)
            a += LANES


@njit(cache=True)
def _sums_window(dpos, dhead, y0, side, nx, ny, periodic, box, ws, perm, span, tw, m):
    """Phase 4, window mode: the pair sums of member m's columns through its own window of
    three column buffers (rows 3 m span … of ``ws.rows``, sums at rows m span … of
    ``ws.row_sums``), straight to ``ws.sums``
    (:func:`.neighbours.metric_window._window_w`'s loop)."""
    g = ROW_SPLIT
    nyr = ny * g
    ey = nyr + 2 * g
    invy = g / side
    r2 = ws.radius * ws.radius
    P, Q, G, start = ws.rows, ws.row_sums, ws.sums, ws.start
    off = tw.offsets[m]
    c0, c1 = off[1, m], off[1, m + 1]
    if c1 <= c0:
        return
    pb = 3 * m * span
    qb = m * span
    fill_column(dpos, dhead, perm, start, P, pb + ((c0 - 1) % 3) * span, c0 - 1, nx, ey, periodic,
          box)
    fill_column(dpos, dhead, perm, start, P, pb + (c0 % 3) * span, c0, nx, ey, periodic, box)
    for cx in range(c0, c1):
        fill_column(dpos, dhead, perm, start, P, pb + ((cx + 1) % 3) * span, cx + 1, nx, ey,
              periodic, box)
        col = cx * ey
        left = col - ey
        right = col + ey
        oc = pb + (cx % 3) * span - start[col]
        ol = pb + ((cx - 1) % 3) * span - start[left]
        orr = pb + ((cx + 1) % 3) * span - start[right]
        a0 = start[col + g]
        a_end = start[col + g + nyr]
        # (hints only: the particles of the member's fill after the next one, and the rows of
        # G its next column writes)
        pk = pend = gk = gend = 0
        if cx + 2 < c1:
            pk, pend = start[(cx + 2) * ey + g], start[(cx + 2) * ey + g + nyr]
        if cx + 1 < c1:
            gk, gend = start[col + ey + g], start[col + ey + g + nyr]
        a = a0
        while a < a_end:
            for _ in range(LANES):
                if pk < pend:
                    i = perm[pk]
                    prefetch_row(dpos, i)
                    prefetch_row(dhead, i)
                    pk += 1
                if gk < gend:
                    prefetch_row_for_write(G, perm[gk])
                    gk += 1
            last = min(a + LANES, a_end) - 1
            r0 = coord_cell(P[a + oc, 1], y0, invy, nyr)
            r1 = coord_cell(P[last + oc, 1], y0, invy, nyr) + 2 * g + 1
            chunk_sums(P, Q, a + oc, qb + a - start[col],
                        start[left + r0] + ol, start[left + r1] + ol,
                        start[col + r0] + oc, start[col + r1] + oc,
                        start[right + r0] + orr, start[right + r1] + orr, r2, LANES)
            a += LANES
        for r in range(a0, a_end):
            i = perm[r]
            G[i, 0] = Q[qb + r - start[col], 0]
            G[i, 1] = Q[qb + r - start[col], 1]


@njit(cache=True)
def _update(cur_pos, cur_head, out_pos, out_head, noise_s, eta, driven_s, rotation_s, speed,
            ws, window, order, low, high, s_lo, s_hi, tw, m, k):
    """Phase 5: member m's particles: the noise of the step, the gather (plain mode) and
    :func:`.dynamics.vicsek_kernel.rotate_update`."""
    a, b = member_share(cur_pos.shape[0], m, k)
    if b <= a:
        return
    pcg64.draws_rows(order, a, b, low, high, tw.bases[m], s_lo, s_hi, noise_s)
    G = ws.sums
    if not window:
        Q, slot = ws.row_sums, ws.slot
        for i in range(a, b):
            r = slot[i]
            G[i, 0] = Q[r, 0]
            G[i, 1] = Q[r, 1]
    rotate_update(cur_pos[a:b], cur_head[a:b], noise_s[a:b], eta, driven_s[a:b],
                  rotation_s[a:b], speed, ws.box, ws.periodic, out_pos[a:b], out_head[a:b],
                  G[a:b])


@njit(cache=True)
def _one_step(cur_pos, cur_head, del_pos, del_head, out_pos, out_head, noise_s, eta, driven_s,
              rotation_s, speed, ws, perm, order, low, high, s_lo, s_hi, tw, sync, m, k):
    """One step on the team (phases 1-5); returns 0 or the cells the grid needs (then nothing
    is written, by any member)."""
    n = del_pos.shape[0]
    x0, y0, side, nx, ny = team_grid(del_pos, ws, tw, sync, m, k)
    need = grid_cells(nx, ny)
    if need > ws.start.shape[0] or need > ws.cur.shape[0]:
        return need
    team_keys(del_pos, x0, y0, side, nx, ny, tw, m, k)
    barrier_wait(sync)
    width = team_partition(n, nx, ws.periodic, tw, m, k)
    g = ROW_SPLIT
    ey = ny * g + 2 * g
    span = width + MAX_LANES
    total = 0
    for e in range(nx + 2):
        total += tw.ext[m, e]
    window = (n >= WINDOW_MIN_PARTICLES and 3 * k * span <= ws.rows.shape[0]
              and k * span <= ws.row_sums.shape[0] and perm.shape[0] >= total)
    barrier_wait(sync)
    team_sort(del_pos, del_head, nx, ny, ws.periodic, ws.box, ws, perm, window, tw, m)
    barrier_wait(sync)
    if window:
        _sums_window(del_pos, del_head, y0, side, nx, ny, ws.periodic, ws.box, ws, perm, span,
                     tw, m)
    else:
        team_sums_plain(y0, side, nx, ny, ws, tw, m)
    barrier_wait(sync)
    _update(cur_pos, cur_head, out_pos, out_head, noise_s, eta, driven_s, rotation_s, speed,
            ws, window, order, low, high, s_lo, s_hi, tw, m, k)
    return 0


@njit(cache=True, nogil=True)
def team_steps(ring, t0, steps, noise_state, drive, ws, cells, stale, tw, sync, m):
    """``steps`` steps of the paper's fast path from t0 by member m of the team ``sync``
    (:class:`.threads.Team`; every member calls it with the same arguments): the contract of
    :func:`..cell_order.run_cells_ordered` — noise from the PCG64 state ``noise_state`` (lo,
    hi; advanced by N draws per step done, by member 0) and the jump tables of ``cells``
    (:class:`..cell_order.OrderArrays`) — on the cell-order storage if ``cells.every`` >= 1
    (re-sorted at t % every == 0 by member 0, ``cells.order`` its row -> particle map,
    ``cells.driven``, ``cells.rotation`` the storage-order controls, permuted anew if
    ``stale``), else on the public order (``order`` empty; ``cells.driven``,
    ``cells.rotation`` = ``drive.driven``, ``drive.rotation``). ``cells.perm`` (int32, as long
    as ``ws.rows``, or empty) is the window mode's scratch; ``tw`` the team's
    (:class:`TeamWork`). Returns (steps done, 0) or (k, cells needed)."""
    pos_ring, head_ring, spare_pos, spare_head = ring
    eta, driven, rotation, speed = drive
    (every, far, order, perm, tmp, noise_s, driven_s, rotation_s, low, high, _,
     step_jump) = cells
    k = int(sync[2])
    depth = pos_ring.shape[0]
    s_lo, s_hi = noise_state[0], noise_state[1]
    if every > 0 and stale and m == 0:
        controls_to_storage(order, driven, rotation, driven_s, rotation_s)
    for step in range(steps):
        t = t0 + step
        c = t % depth
        o = (t + 1) % depth
        if every > 0 and t % every == 0:
            barrier_wait(sync)           # (every member's update of step t − 1 is done)
            if m == 0:
                tw.flag[0] = resort_storage(pos_ring, head_ring, c, ws, order, perm, tmp, far)
                if tw.flag[0] == 0:
                    controls_to_storage(order, driven, rotation, driven_s, rotation_s)
            barrier_wait(sync)
            if tw.flag[0] > 0:
                return step, tw.flag[0]
        out_p = spare_pos if depth == 1 else pos_ring[o]
        out_h = spare_head if depth == 1 else head_ring[o]
        need = _one_step(pos_ring[c], head_ring[c], pos_ring[o], head_ring[o], out_p, out_h,
                         noise_s, eta, driven_s, rotation_s, speed, ws, perm, order, low, high,
                         s_lo, s_hi, tw, sync, m, k)
        if need:
            return step, need
        if depth == 1:
            barrier_wait(sync)           # (the old positions are read until here)
            a, b = member_share(pos_ring.shape[1], m, k)
            pos_ring[0, a:b, :] = spare_pos[a:b]
            head_ring[0, a:b, :] = spare_head[a:b]
        s_lo, s_hi = pcg64.advance_state(s_lo, s_hi, step_jump[0], step_jump[1],
                                         step_jump[2], step_jump[3])
        if m == 0:
            noise_state[0], noise_state[1] = s_lo, s_hi
    return steps, 0
