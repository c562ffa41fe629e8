"""Cell-order storage of the paper's fast path: the ring buffer re-sorted by cell every few steps.

Once the flock outgrows the caches (N ≳ 10⁵), the counting sort of :mod:`.neighbours.metric_simd`
scatters into ``rows`` and the gather reads ``row_sums`` at random. Keeping the particles'
*storage* in (approximately) the kernel's cell order (HOOMD-blue, LAMMPS) makes both nearly
sequential.

Every ``every`` steps — at the steps t with t % every == 0, before stepping t -> t+1, so the
schedule depends on t and the state at t only, not on how the steps are batched; by default
only where the storage has lost the order of the cell columns (RESORT_FAR_FRACTION) — the
particles are stably counting-sorted by the kernel's cell (column x-major, row y-minor,
ROW_SPLIT rows per cell) of r(t), and every slot of the ring buffer is permuted alike.
``order[q]`` is the public index of the particle stored in row q; the public order
(positions, headings, leader indices, commands, trajectories, bags, the noise stream) is
unchanged. The noise stream is numpy's, drawn in public order: particle i gets the i-th
``Generator.random()`` of the step. Row q gets that number
computed out of order from the generator's state (:mod:`.pcg64`), so no step reads the N draws
at random. The dynamics is elementwise and the grid depends only on the set of positions, so
the one thing the storage order changes is the order in which a particle's neighbours are summed
(increasing storage index within a cell): the bits move, within rounding (docs/large-flocks.md).
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from . import pcg64
from .dynamics.vicsek_kernel import rotate_update
from .neighbours.metric_simd import (LANES, gather_sums, pair_sums, cell_grid, cell_key,
                                     cell_key_grid, grid_cells)
from .neighbours.metric_window import neighbour_sums_window
from .workspace import hugepage_zeros, rows_bound

__all__ = ["RESORT_EVERY", "RESORT_MIN_PARTICLES", "RESORT_FAR_FRACTION",
           "WINDOW_MIN_PARTICLES", "default_resort_every", "CellOrder", "OrderArrays",
           "run_cells_ordered"]

#: default steps between two re-sorts (when engaged)
RESORT_EVERY = 50
#: the re-sort engages by default from this many particles on (smaller flocks fit the caches;
#: every scenario and figure of the paper, N <= 10³, keeps its bits)
RESORT_MIN_PARTICLES = 100_000


#: the default re-sort is skipped while fewer than this fraction of the rows q have a
#: particle more than one cell column away from that of row q − 1: the storage has kept the
#: order of the columns (a coherent flock keeps it for thousands of steps — the pulls of the
#: window of columns then read nearby rows, and a re-sort would cost ≈ 2 ns per particle-step
#: for nothing), while a disordered or clustering one loses it within 50 steps
#: (docs/large-flocks.md). An explicit ``resort_every`` re-sorts at every check.
RESORT_FAR_FRACTION = 0.01

#: the neighbour sums pull the sorted rows into a window of columns
#: (:mod:`.neighbours.metric_window`) from this many particles on (32 bytes a particle: the
#: sorted rows outgrow the caches)
WINDOW_MIN_PARTICLES = 100_000


def default_resort_every(n_particles: int) -> int:
    """Steps between re-sorts by default: RESORT_EVERY for N >= RESORT_MIN_PARTICLES, else 0
    (off)."""
    return RESORT_EVERY if n_particles >= RESORT_MIN_PARTICLES else 0


class OrderArrays(NamedTuple):
    """What a kernel needs of the storage order (:class:`CellOrder`): ``every`` the steps
    between re-sorts (0: the public order, no re-sort), ``far`` the fraction of rows out of
    order that makes a re-sort (0: every check), ``order`` (N,) int32 storage row -> public
    index (updated by the re-sorts), the scratch ``perm`` (int32), ``tmp`` (N, 2) and ``noise``
    (N,), the storage-order controls ``driven``, ``rotation`` (N,), and the jump tables of the
    noise (:class:`.pcg64.JumpTables`): ``low``, ``high``, the scratch ``bases``, ``step_jump``
    (the jump of N draws)."""

    every: int
    far: float
    order: np.ndarray
    perm: np.ndarray
    tmp: np.ndarray
    noise: np.ndarray
    driven: np.ndarray
    rotation: np.ndarray
    low: np.ndarray
    high: np.ndarray
    bases: np.ndarray
    step_jump: np.ndarray


class CellOrder:
    """The storage order of one run and its scratch: ``order`` (N,) int32 (storage row -> public
    index), the storage-order control arrays and noise, a (N,2) buffer for the permutation, and
    the jump tables that draw the noise of particle ``order[q]`` in row q
    (:class:`.pcg64.JumpTables` of the generator with increment ``inc``,
    :func:`.pcg64.state_of`)."""

    def __init__(self, n: int, every: int, inc: int, far: float = 0.0):
        self.every = int(every)
        # re-sort at a check only if at least this fraction of rows is far from the row before
        # (0: at every check; RESORT_FAR_FRACTION by default)
        self.far = float(far)
        self.order = hugepage_zeros(n, np.int32)
        self.order[:] = np.arange(n, dtype=np.int32)
        # the re-sort's permutation (n rows), and the window's particle of every row of ws.rows
        self.perm = hugepage_zeros(rows_bound(n), np.int32)
        self.tmp = np.empty((n, 2))
        self.noise = np.empty(n)
        self.driven = np.zeros(n, np.bool_)
        self.rotation = np.zeros(n)
        self.stale = True    # driven/rotation must be permuted anew (commands, new copy)
        self.jumps = pcg64.JumpTables(n, inc)

    def copy(self) -> "CellOrder":
        """An independent copy (the same order; scratch of its own; the jump tables, which
        depend only on N and the generator's increment, shared)."""
        new = object.__new__(CellOrder)
        new.__dict__.update({k: (v.copy() if isinstance(v, np.ndarray) and k != "perm" else v)
                             for k, v in self.__dict__.items()})
        # (scratch, 4N entries: a fresh zero-filled one is resident only where it is written)
        new.perm = hugepage_zeros(len(self.perm), np.int32)
        new.jumps = self.jumps.copy()
        new.stale = True
        return new

    def arrays(self) -> OrderArrays:
        """The order's arrays for a kernel."""
        j = self.jumps
        return OrderArrays(self.every, self.far, self.order, self.perm, self.tmp, self.noise,
                           self.driven, self.rotation, j.low, j.high, j.bases, j.step)


@njit(cache=True)
def resort_storage(pos_ring, head_ring, c, ws, order, perm, tmp, far):
    """Stable counting sort of the storage by the cell of ``pos_ring[c]`` (r(t)); every ring slot
    and ``order`` are permuted alike. Uses ``ws.slot`` and ``ws.start`` as scratch. Returns 0, or
    the ``cur``/``start`` length the grid needs (nothing is changed then), or −1 if ``far`` > 0
    and fewer than ``far`` · N rows hold a particle more than one cell column away from that of
    the row before (periodic: across the box's edge too; nothing is changed: the storage still
    has the order of the columns)."""
    pos = pos_ring[c]
    n = pos.shape[0]
    x0, y0, side, nx, ny = cell_grid(pos, ws.radius, ws.box, ws.periodic, ws.cap)
    need = grid_cells(nx, ny)
    if need > ws.start.shape[0]:
        return need
    grid = cell_key_grid(x0, y0, side, nx, ny)
    ey = grid[6]
    ncell = (nx + 2) * ey
    key, start = ws.slot, ws.start
    jumps = 0
    before = -2
    for q in range(n):
        key[q] = cell_key(pos[q, 0], pos[q, 1], grid)
        col = key[q] // ey
        d = abs(col - before)
        if ws.periodic:
            d = min(d, nx - d)           # (columns 1 and nx are neighbours)
        jumps += 1 if d > 1 else 0
        before = col
    if far > 0.0 and jumps < far * n:
        return -1
    for k in range(ncell + 1):
        start[k] = 0
    for q in range(n):
        start[key[q] + 1] += 1
    for k in range(ncell):
        start[k + 1] += start[k]
    for q in range(n):          # new row start[key]++ receives old row q (stable)
        k = start[key[q]]
        start[key[q]] = k + 1
        perm[k] = q
    for ring in (pos_ring, head_ring):
        for s in range(ring.shape[0]):
            for k in range(n):
                q = perm[k]
                tmp[k, 0] = ring[s, q, 0]
                tmp[k, 1] = ring[s, q, 1]
            ring[s, :, :] = tmp
    for k in range(n):
        key[k] = order[perm[k]]
    order[:] = key
    return 0


@njit(cache=True)
def controls_to_storage(order, driven, rotation, driven_s, rotation_s):
    for q in range(order.shape[0]):
        i = order[q]
        driven_s[q] = driven[i]
        rotation_s[q] = rotation[i]


@njit(cache=True)
def _step(cur_pos, cur_head, del_pos, del_head, noise_s, eta, driven_s, rotation_s, speed,
          out_pos, out_head, ws, perm):
    """:func:`..kernel.step_cells` with the same numbers and less memory traffic, for the large
    flocks: from WINDOW_MIN_PARTICLES on the neighbour sums are sorted and summed over a window
    of three columns and written straight to ``ws.sums``, with ``perm`` (int32, as long as
    ``ws.rows``) as scratch (:func:`..neighbours.metric_window.neighbour_sums_window`: the sorted
    rows never go to memory, and the rows they are pulled from are prefetched while the pair sums
    compute); the rotations are made in the update's loop
    (:func:`..dynamics.vicsek_kernel.rotate_update`: no ``C``, ``S`` arrays). Same contract and
    return value as step_cells."""
    if del_pos.shape[0] >= WINDOW_MIN_PARTICLES:
        need = neighbour_sums_window(del_pos, del_head, ws.radius, ws.box, ws.periodic, ws.cap,
                                     ws.slot, ws.cur, ws.start, ws.rows, ws.row_sums, ws.sums,
                                     perm, LANES)
        if need:
            return need
    else:
        need = pair_sums(del_pos, del_head, ws.radius, ws.box, ws.periodic, ws.cap, ws.slot,
                          ws.cur, ws.start, ws.rows, ws.row_sums, LANES)
        if need:
            return need
        gather_sums(ws.slot, ws.row_sums, ws.sums)
    rotate_update(cur_pos, cur_head, noise_s, eta, driven_s, rotation_s, speed, ws.box,
                  ws.periodic, out_pos, out_head, ws.sums)
    return 0


@njit(cache=True, nogil=True)   # releases the GIL: batch.record_run stays interruptible
def run_cells_ordered(ring, t0, steps, noise_state, drive, ws, cells, stale):
    """:func:`..kernel.run_cells` for ``steps`` steps from t0 on a ring (:class:`.workspace.Ring`)
    stored in cell order (``cells``, :class:`OrderArrays`), re-sorted at the steps t with
    t % every == 0 (every >= 1) — if ``far`` > 0, only at those where the storage has lost the
    order of the columns (:func:`resort_storage`). The noise: each step's N draws of the PCG64
    generator whose state is ``noise_state`` ((2,) uint64, lo and hi; advanced by N draws after
    every step done), computed in storage order from the jump tables; each step by
    :func:`_step`. ``drive`` (:class:`.workspace.Drive`) has the controls in public order;
    ``cells.driven``, ``cells.rotation`` are the storage-order ones, permuted anew here if
    ``stale`` (the public ones changed) and after every re-sort. Returns (steps done, 0) or
    (k, cells needed) as run_cells does (a re-sort repeated at step k on the next call is the
    identity: the storage is already in that order; the noise state is not advanced for a step
    not done)."""
    pos_ring, head_ring, spare_pos, spare_head = ring
    eta, driven, rotation, speed = drive
    (every, far, order, perm, tmp, noise_s, driven_s, rotation_s, low, high, bases,
     step_jump) = cells
    depth = pos_ring.shape[0]
    if stale:
        controls_to_storage(order, driven, rotation, driven_s, rotation_s)
    for k in range(steps):
        t = t0 + k
        c = t % depth
        o = (t + 1) % depth
        if t % every == 0:
            need = resort_storage(pos_ring, head_ring, c, ws, order, perm, tmp, far)
            if need > 0:
                return k, need
            if need == 0:
                controls_to_storage(order, driven, rotation, driven_s, rotation_s)
        pcg64.draws(order, low, high, bases, noise_state[0], noise_state[1], noise_s)
        if depth == 1:
            need = _step(pos_ring[c], head_ring[c], pos_ring[o], head_ring[o], noise_s, eta,
                         driven_s, rotation_s, speed, spare_pos, spare_head, ws, perm)
            if need:
                return k, need
            pos_ring[o, :, :] = spare_pos
            head_ring[o, :, :] = spare_head
        else:
            need = _step(pos_ring[c], head_ring[c], pos_ring[o], head_ring[o], noise_s, eta,
                         driven_s, rotation_s, speed, pos_ring[o], head_ring[o], ws, perm)
            if need:
                return k, need
        noise_state[0], noise_state[1] = pcg64.advance_state(
            noise_state[0], noise_state[1], step_jump[0], step_jump[1], step_jump[2],
            step_jump[3])
    return steps, 0
