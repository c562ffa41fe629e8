"""The typed objects the kernels take: the scratch arrays and grid settings (:class:`Workspace`),
the state ring (:class:`Ring`) and what drives a step (:class:`Drive`).

Each is a NamedTuple, so numba passes it to compiled functions as one argument (attribute access
compiles to a field load: no cost). Typing a NamedTuple argument at a call from Python costs
about 1 µs, a fifth of a whole step of a 30-particle flock: the entry point of the paper's
small-flock path (:func:`.kernel.run_cells_flat`) takes the fields and rebuilds the tuple inside
compiled code; the large-flock entries, whose calls run many milliseconds, take the tuples.
"""
from __future__ import annotations

import mmap
from typing import NamedTuple

import numpy as np

from .grid import MAX_LANES, ROW_SPLIT

__all__ = ["Workspace", "Ring", "Drive", "grid_cap", "kernel_box", "make_workspace",
           "cells_bound", "rows_bound", "grow_cells", "aligned_zeros", "hugepage_zeros",
           "HUGEPAGE_MIN_BYTES"]


class Workspace(NamedTuple):
    """Grid settings and scratch arrays of the cell-list kernels, allocated once per run.

    radius : R, the interaction radius.      box : L of the periodic box (1.0 if open).
    periodic : minimum-image box or open space.    cap : most grid cells (>= 9).
    slot (N,) int32 : row of particle i in ``rows`` after the sort.
    cur, start (cells + 1,) int32 : cursors and row starts of the cells (rows split ROW_SPLIT
    times, ghost layer included); the simulation sizes them from its actual grid (a periodic
    box's grid is fixed, an open flock's grows: :func:`grow_cells`), not for the worst grid.
    rows (R, 4) : the sorted (x, y, vx, vy) rows; R = 4N (each particle and at most three
    periodic copies) + padding for the SIMD lanes (:func:`rows_bound`); 64-byte aligned. (Large
    flocks use only its head, as a window of three columns: :mod:`.neighbours.metric_window`.)
    row_sums (R, 2) : the pair sums of every row of ``rows``.      sums (N, 2) : the neighbour
    term of every particle (64-byte aligned).      cos, sin (N,) : of the step's rotations.
    """

    radius: float
    box: float
    periodic: bool
    cap: int
    slot: np.ndarray
    cur: np.ndarray
    start: np.ndarray
    rows: np.ndarray
    row_sums: np.ndarray
    sums: np.ndarray
    cos: np.ndarray
    sin: np.ndarray


class Ring(NamedTuple):
    """A run's state: the ring buffer of the last τ + 1 steps, ``pos`` and ``head`` (τ + 1, N, 2)
    (step t in slot t % (τ + 1)), and the spare step ``spare_pos``, ``spare_head`` (N, 2) a
    kernel writes through when τ = 0 (the one slot is read while the next step is written)."""

    pos: np.ndarray
    head: np.ndarray
    spare_pos: np.ndarray
    spare_head: np.ndarray


class Drive(NamedTuple):
    """What drives every step: ``eta`` the noise amplitude η (a draw u in [0, 1) adds
    η (2u − 1) to a free particle's turn), ``rotation`` (N,) the turn b_i every heading gets
    (rad: the leaders' commands), ``driven`` (N,) bool the driven leaders (turned by b_i alone:
    no noise, no neighbours), ``speed`` v₀ (the distance a particle moves per step)."""

    eta: float
    driven: np.ndarray
    rotation: np.ndarray
    speed: float


def grid_cap(n: int) -> int:
    """The most grid cells of a run of n particles: 4N, at least 64 (the grid's work per step
    stays O(N) for small flocks too)."""
    return max(4 * int(n), 64)


def kernel_box(params) -> float:
    """The ``box`` a kernel takes for a run of ``params``: L of a periodic box, 1.0 in open space
    (where it is not used)."""
    return float(params.box_length) if params.periodic else 1.0


def cells_bound(cap: int) -> int:
    """Length of ``cur``/``start`` that holds any grid of at most ``cap`` cells (the worst case:
    an open grid of cap × 1 cells): ROW_SPLIT (3 cap + 8) + 1."""
    return ROW_SPLIT * (3 * max(int(cap), 9) + 8) + 1


def make_workspace(n: int, cap: int, radius: float = 1.0, box: float = 1.0,
                   periodic: bool = False, cells: int | None = None) -> Workspace:
    """Zero-filled scratch for n particles and grids of at most ``cap`` cells (padding lanes
    then compute on finite data).

    ``cells``: length of the ``cur``/``start`` arrays; default :func:`cells_bound` (any grid
    fits). A shorter workspace serves the grids that fit (:func:`..neighbours.metric_simd.
    grid_cells`); the fast step reports a grid that does not, and :func:`grow_cells` makes room.
    """
    cap = max(int(cap), 9)
    cells = cells_bound(cap) if cells is None else min(max(int(cells), 1), cells_bound(cap))
    rows = rows_bound(n)
    return Workspace(float(radius), float(box), bool(periodic), cap,
                     hugepage_zeros(n, np.int32), hugepage_zeros(cells, np.int32),
                     hugepage_zeros(cells, np.int32),
                     aligned_zeros((rows, 4)), np.zeros((rows, 2)), aligned_zeros((n, 2)),
                     np.zeros(n), np.zeros(n))


def rows_bound(n: int) -> int:
    """Rows of ``rows`` and ``row_sums`` for n particles: each particle and at most three
    periodic copies, and the padding of the SIMD lanes."""
    return 4 * int(n) + 2 * MAX_LANES


def aligned_zeros(shape: tuple[int, int], align: int = 64) -> np.ndarray:
    """A zero-filled float64 array whose data starts at a multiple of ``align`` bytes (rows of
    ``rows`` are then whole halves of cache lines: a chunk's candidate row is one line's load)."""
    size = shape[0] * shape[1]
    buf = np.zeros(size + align // 8, np.float64)
    skip = (-buf.ctypes.data % align) // 8
    return buf[skip:skip + size].reshape(shape)


#: arrays from this size on are given transparent huge pages by :func:`hugepage_zeros`
HUGEPAGE_MIN_BYTES = 1 << 20
_HUGEPAGE = 2 << 20


def hugepage_zeros(n: int, dtype) -> np.ndarray:
    """A zero-filled (n,) array on transparent huge pages (2 MiB; Linux ``MADV_HUGEPAGE``) if it
    takes at least HUGEPAGE_MIN_BYTES, else ``np.zeros``.

    numpy asks for huge pages itself only from 4 MiB on, so at N = 10⁶ the int32 scratch of the
    cell sort (``slot``, ``cur``, ``start``: 4 MB each, read and written every step) sat on 4 KiB
    pages: 3000 pages, more than the second-level TLB holds. On huge pages the large-flock step
    is 3–4 % faster (docs/large-flocks.md). Where the kernel or Python offers no
    ``MADV_HUGEPAGE``, the array is the same, on ordinary pages."""
    dtype = np.dtype(dtype)
    nbytes = int(n) * dtype.itemsize
    if nbytes < HUGEPAGE_MIN_BYTES or not hasattr(mmap, "MADV_HUGEPAGE"):
        return np.zeros(n, dtype)
    # whole huge pages from a 2 MiB boundary: the kernel backs only aligned 2 MiB ranges that
    # lie inside the mapping
    span = -(-nbytes // _HUGEPAGE) * _HUGEPAGE
    region = mmap.mmap(-1, span + _HUGEPAGE, flags=mmap.MAP_PRIVATE | mmap.MAP_ANONYMOUS)
    try:
        region.madvise(mmap.MADV_HUGEPAGE)
    except OSError:            # THP disabled or unsupported: ordinary pages
        pass
    raw = np.frombuffer(region, np.uint8)      # keeps the mapping alive; zero-filled
    skip = -raw.ctypes.data % _HUGEPAGE
    return raw[skip:skip + nbytes].view(dtype)


def grow_cells(ws: Workspace, need: int) -> Workspace:
    """``ws`` with ``cur``/``start`` of length >= ``need`` (at least doubled: amortised O(1) per
    step for a spreading open flock; at most :func:`cells_bound`). The other arrays are kept."""
    size = min(max(int(need), 2 * len(ws.start)), cells_bound(ws.cap))
    if size < need:
        raise ValueError(f"grid of {need} cell entries exceeds the bound {cells_bound(ws.cap)}")
    return ws._replace(cur=hugepage_zeros(size, np.int32), start=hugepage_zeros(size, np.int32))
