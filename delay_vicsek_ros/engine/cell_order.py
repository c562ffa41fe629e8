"""Cell-order storage of the paper's fast path: the ring buffer re-sorted by cell every few steps.

Once the flock outgrows the caches (N ≳ 10⁵), the counting sort of :mod:`.neighbours.metric_simd`
scatters into ``P`` and the gather reads ``Q`` at random. Keeping the particles' *storage* in
(approximately) the kernel's cell order (HOOMD-blue, LAMMPS) makes both nearly sequential.

Every ``every`` steps — at the steps t with t % every == 0, before stepping t -> t+1, so the
schedule depends on t only, not on how the steps are batched — the particles are stably
counting-sorted by the kernel's cell (column x-major, row y-minor, ROW_SPLIT rows per cell) of
r(t), and every slot of the ring buffer is permuted alike. ``order[q]`` is the public index of the
particle stored in row q; the public order (positions, headings, leader indices, commands,
trajectories, bags, the noise stream: drawn in public order and permuted, u_s[q] = u[order[q]])
is unchanged. The dynamics is elementwise and the grid depends only on the set of positions, so
the one thing the storage order changes is the order in which a particle's neighbours are summed
(increasing storage index within a cell): the bits move, within rounding (docs/large-flocks.md).
"""
from __future__ import annotations

import numpy as np
from numba import njit

from .kernel import step_cells
from .neighbours.metric_simd import ROW_SPLIT, _cell_of, cell_grid, grid_cells

__all__ = ["RESORT_EVERY", "RESORT_MIN_PARTICLES", "default_resort_every", "CellOrder",
           "run_cells_ordered", "noise_to_storage"]

#: default steps between two re-sorts (when engaged)
RESORT_EVERY = 50
#: the re-sort engages by default from this many particles on (smaller flocks fit the caches;
#: every scenario and figure of the paper, N <= 10³, keeps its bits)
RESORT_MIN_PARTICLES = 100_000


def default_resort_every(n_particles: int) -> int:
    """Steps between re-sorts by default: RESORT_EVERY for N >= RESORT_MIN_PARTICLES, else 0
    (off)."""
    return RESORT_EVERY if n_particles >= RESORT_MIN_PARTICLES else 0


class CellOrder:
    """The storage order of one run and its scratch: ``order`` (N,) int32 (storage row -> public
    index), the storage-order control arrays and noise, and a (N,2) buffer for the permutation."""

    def __init__(self, n: int, every: int):
        self.every = int(every)
        self.order = np.arange(n, dtype=np.int32)
        self.perm = np.empty(n, np.int32)
        self.tmp = np.empty((n, 2))
        self.noise = np.empty(n)
        self.driven = np.zeros(n, np.bool_)
        self.rotation = np.zeros(n)
        self.stale = True    # driven/rotation must be permuted anew (commands, new copy)

    def copy(self) -> "CellOrder":
        new = CellOrder(len(self.order), self.every)
        new.order[:] = self.order
        return new


@njit(cache=True)
def _resort(pos_ring, head_ring, c, ws, order, perm, tmp):
    """Stable counting sort of the storage by the cell of ``pos_ring[c]`` (r(t)); every ring slot
    and ``order`` are permuted alike. Uses ``ws.slot`` and ``ws.start`` as scratch. Returns 0, or
    the ``cur``/``start`` length the grid needs (nothing is changed then)."""
    pos = pos_ring[c]
    n = pos.shape[0]
    x0, y0, side, nx, ny = cell_grid(pos, ws.radius, ws.box, ws.periodic, ws.cap)
    need = grid_cells(nx, ny)
    if need > ws.start.shape[0]:
        return need
    g = ROW_SPLIT
    nyr = ny * g
    ey = nyr + 2 * g
    ncell = (nx + 2) * ey
    invx = 1.0 / side
    invy = g / side
    key, start = ws.slot, ws.start
    for k in range(ncell + 1):
        start[k] = 0
    for q in range(n):
        key[q] = _cell_of(pos[q, 0], pos[q, 1], x0, y0, invx, invy, nx, nyr, ey, g)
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
def _to_storage(order, driven, rotation, driven_s, rotation_s):
    for q in range(order.shape[0]):
        i = order[q]
        driven_s[q] = driven[i]
        rotation_s[q] = rotation[i]


@njit(cache=True)
def noise_to_storage(noise_u, order, noise_s):
    """noise_s[q] = noise_u[order[q]]: one step's public-order draws (N,) in storage order (a
    random read per particle: ≈ 5 ns at N = 10⁶, benchmarks/bench_large.py --phases)."""
    for q in range(order.shape[0]):
        noise_s[q] = noise_u[order[q]]


@njit(cache=True, nogil=True)   # releases the GIL: batch.record_run stays interruptible
def run_cells_ordered(pos_ring, head_ring, t0, noise_u, eta, driven, rotation, speed, spare_pos,
                      spare_head, ws, every, order, perm, tmp, noise_s, driven_s, rotation_s,
                      stale):
    """:func:`..kernel.run_cells` on a ring stored in cell order, re-sorted at the steps t with
    t % every == 0 (every >= 1). ``noise_u`` (K, N), ``driven``, ``rotation`` (N,) are in public
    order; ``order`` (N,) int32 is updated by the re-sorts; ``perm``, ``tmp``, ``noise_s`` are
    scratch and ``driven_s``, ``rotation_s`` the storage-order controls (:class:`CellOrder`),
    permuted anew here if ``stale`` (the public ones changed) and after every re-sort.
    Returns (steps done, 0) or (k, cells needed) as run_cells does (a re-sort repeated at step k
    on the next call is the identity: the storage is already in that order)."""
    depth = pos_ring.shape[0]
    if stale:
        _to_storage(order, driven, rotation, driven_s, rotation_s)
    for k in range(noise_u.shape[0]):
        t = t0 + k
        c = t % depth
        o = (t + 1) % depth
        if t % every == 0:
            need = _resort(pos_ring, head_ring, c, ws, order, perm, tmp)
            if need:
                return k, need
            _to_storage(order, driven, rotation, driven_s, rotation_s)
        noise_to_storage(noise_u[k], order, noise_s)
        if depth == 1:
            need = step_cells(pos_ring[c], head_ring[c], pos_ring[o], head_ring[o], noise_s,
                              eta, driven_s, rotation_s, speed, spare_pos, spare_head, ws)
            if need:
                return k, need
            pos_ring[o, :, :] = spare_pos
            head_ring[o, :, :] = spare_head
        else:
            need = step_cells(pos_ring[c], head_ring[c], pos_ring[o], head_ring[o], noise_s,
                              eta, driven_s, rotation_s, speed, pos_ring[o], head_ring[o], ws)
            if need:
                return k, need
    return noise_u.shape[0], 0
