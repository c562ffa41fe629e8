"""The paper's step, fused: metric neighbours, one uniform delay τ, Vicsek dynamics (numba, one
thread, cell lists, O(N)).

One call advances every particle from step t to t+1 (Geiss, Kroy & Holubec, Eqs. 1-3 and 15):

    s_i       = h_i(t) + sum_{j != i, |r_i(t-τ) - r_j(t-τ)| < R} h_j(t-τ)
    h_i(t+1)  = T_{b_i} R_{ξ_i}[ s_i / |s_i| ]        (free particles and bias leaders)
    h_i(t+1)  = T_{b_i} h_i(t)                        (driven leaders: turn, hold)
    r_i(t+1)  = r_i(t) + v0 h_i(t+1)

with headings h = v / v0 (unit vectors, so v0 = 0 works), ξ_i = η (2 u_i − 1) uniform on
[-η, η] (u_i drawn by the caller from a numpy Generator), and b_i the per-particle extra rotation
(φ for bias and turn leaders, 0 otherwise). If s_i = 0 exactly (perfectly cancelling neighbours)
the particle keeps its own heading before noise. Positions in a periodic box are wrapped into
[0, L).

It is the composition of two parts, each in its own module: the metric neighbour sums
(:mod:`.neighbours.metric_simd`: counting sort into a ghost-layer cell list, SIMD full-shell pair
sums; its plain-numba twin is :mod:`.neighbours.metric`) and the Vicsek update
(:mod:`.dynamics.vicsek_kernel`: vectorized sin/cos, branch-free update). The scratch arrays and
grid settings travel in one :class:`~.workspace.Workspace`. Per particle-step at N = 10⁴, ρ0 = 4
(benchmarks/bench_engine.py): the pair sums ≈ 19 ns, the sort ≈ 8-12 ns, the rotations ≈ 4 ns,
the update ≈ 6 ns.

The model variants (per-particle delays, memory kernels, weights, other neighbour or dynamics
parts) are stepped by :mod:`.composed` from the same parts; this fused step serves the paper's
path alone, whose bits the tests hold fixed (the recorded trajectories and bags).

Nothing here is parallel: a ``parallel=True`` numba function spins OpenMP threads merely by being
loaded, which slows concurrent single-thread processes on small machines.
"""
from __future__ import annotations

from numba import njit

from .dynamics.vicsek_kernel import SINCOS_RANGE, step_rotations, update_rotated, fast_sincos
from .neighbours.metric_simd import (CELL_MARGIN, LANES, MAX_LANES, ROW_SPLIT, gather_sums,
                                     pair_sums, pair_sums_host, sort_into_cells, cell_grid,
                                     neighbour_counts_cells, neighbour_sums)
from .workspace import Workspace, make_workspace

__all__ = ["step_cells", "run_cells", "run_cells_flat", "neighbour_counts_cells", "neighbour_sums", "cell_grid",
           "make_workspace", "Workspace", "LANES", "MAX_LANES", "ROW_SPLIT", "CELL_MARGIN",
           "SINCOS_RANGE", "fast_sincos"]

# (re-exported for the tests and benchmarks that time the parts)
_PARTS = (step_rotations, update_rotated, gather_sums, pair_sums_host, sort_into_cells)


@njit(cache=True)
def step_cells(cur_pos, cur_head, del_pos, del_head, noise_u, eta, driven, rotation, speed,
               out_pos, out_head, ws):
    """Advance one step; writes ``out_pos`` (N,2) and ``out_head`` (N,2).

    cur_pos, cur_head : (N,2) r(t), h(t).    del_pos, del_head : (N,2) r(t-τ), h(t-τ).
    noise_u : (N,) uniform on [0, 1); the noise angle is ξ_i = η (2 u_i − 1) in [-η, η].
    driven : (N,) bool.   rotation : (N,) b_i in rad.   speed : v0.
    ws : the :class:`Workspace` (radius, box, periodic, cap and the scratch arrays; no
    allocation here). ``out_*`` may alias the delayed arrays (they are read before being
    written) but not cur_*. All (N,2) arrays must be C-contiguous.
    Returns 0; or, if the grid needs longer ``ws.cur``/``ws.start`` arrays, that length, and
    nothing is written (grow them, :func:`~.workspace.grow_cells`, and call again).
    """
    need = pair_sums(del_pos, del_head, ws.radius, ws.box, ws.periodic, ws.cap, ws.slot,
                      ws.cur, ws.start, ws.rows, ws.row_sums, LANES)
    if need:
        return need
    step_rotations(noise_u, eta, driven, rotation, ws.cos, ws.sin)
    gather_sums(ws.slot, ws.row_sums, ws.sums)
    update_rotated(cur_pos, cur_head, driven, speed, ws.box, ws.periodic, out_pos, out_head, ws.sums,
            ws.cos, ws.sin)
    return 0


@njit(cache=True, nogil=True)   # releases the GIL: batch.record_run stays interruptible
def run_cells(pos_ring, head_ring, t0, noise_u, eta, driven, rotation, speed, spare_pos,
              spare_head, ws):
    """``noise_u.shape[0]`` steps from step t0 on the delay ring buffer in one call (the
    per-call cost of :func:`step_cells` dominates small flocks): step k reads slots
    (t0+k) % D (current) and (t0+k+1) % D (delayed, then overwritten), D = τ+1, with the noise
    draws ``noise_u[k]``. Exactly ``noise_u.shape[0]`` calls of :func:`step_cells`.
    ``spare_*`` (N,2) hold the output for τ = 0 (D = 1), where it may not alias the input.
    Returns (steps done, 0), or (k, cells needed) if step k's grid does not fit ``ws`` (steps
    0..k-1 are done, step k is not)."""
    depth = pos_ring.shape[0]
    for k in range(noise_u.shape[0]):
        t = t0 + k
        c = t % depth
        o = (t + 1) % depth
        if depth == 1:
            need = step_cells(pos_ring[c], head_ring[c], pos_ring[o], head_ring[o], noise_u[k],
                              eta, driven, rotation, speed, spare_pos, spare_head, ws)
            if need:
                return k, need
            pos_ring[o, :, :] = spare_pos
            head_ring[o, :, :] = spare_head
        else:
            need = step_cells(pos_ring[c], head_ring[c], pos_ring[o], head_ring[o], noise_u[k],
                              eta, driven, rotation, speed, pos_ring[o], head_ring[o], ws)
            if need:
                return k, need
    return noise_u.shape[0], 0


@njit(cache=True, nogil=True)
def run_cells_flat(pos_ring, head_ring, t0, noise_u, eta, driven, rotation, speed, spare_pos,
                   spare_head, radius, box, periodic, cap, slot, cur, start, rows, row_sums,
                   sums, cos, sin):
    """:func:`run_cells` with the :class:`Workspace` passed as its fields (``*ws``) and rebuilt
    inside compiled code. The entry point for Python callers: numba types a NamedTuple argument
    in Python, which costs about 1 µs a call — a fifth of a whole step of a 30-particle flock —
    while arrays and scalars are typed in C."""
    return run_cells(pos_ring, head_ring, t0, noise_u, eta, driven, rotation, speed, spare_pos,
                     spare_head, Workspace(radius, box, periodic, cap, slot, cur, start, rows,
                                           row_sums, sums, cos, sin))
