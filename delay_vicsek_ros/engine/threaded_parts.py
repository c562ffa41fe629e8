"""The model variants' neighbour parts and dynamics parts on a :class:`.threads.Team`, bit for
bit their one-thread kernels for every number of threads (the partition of :mod:`.threaded`).

* metric sums: the team's keys, column partition, counting sort and pair sums of
  :mod:`.threaded`, then the gather by particle ranges;
* topological sums: the grid and the counting sort of :mod:`.neighbours.topological` by
  member 0, the k-nearest queries by runs of consecutive cell columns of about N/k particles
  each (every query is exact and independent of the others: the same lists, the same k-th
  distances), the sums by particle ranges;
* the Vicsek and inertial spin updates: elementwise, by particle ranges.

The delay parts (the ring of past sums) and the noise draws stay on one thread: each is one
pass over N numbers (the inertial spin model's normal draws come from one sequential
generator).
"""
from __future__ import annotations

import numpy as np
from numba import njit

from .dynamics.inertial_spin import InertialSpinDynamics, inertial_spin_update
from .dynamics.vicsek import VicsekDynamics
from .dynamics.vicsek_kernel import vicsek_update
from .neighbours.topological import (TopologicalWorkspace, knn_columns, sort_into_grid,
                                     sum_over_neighbours, topological_grid)
from .threaded import (member_share, team_grid, team_keys, team_partition, team_sort,
                       team_sums_plain)
from .threaded import make_team_work
from .threads import Team, barrier_wait
from .workspace import Drive

__all__ = ["team_sums", "team_dynamics_step"]


@njit(cache=True, nogil=True)
def _metric_sums(positions, vectors, ws, out, tw, perm, sync, m):
    """out[i] = Σ_{j≠i, |r_i − r_j| < R} vectors[j] (:func:`.neighbours.metric_simd.
    metric_sums_simd`) by member m."""
    k = int(sync[2])
    n = positions.shape[0]
    x0, y0, side, nx, ny = team_grid(positions, ws, tw, sync, m, k)
    team_keys(positions, x0, y0, side, nx, ny, tw, m, k)
    barrier_wait(sync)
    team_partition(n, nx, ws.periodic, tw, m, k)
    barrier_wait(sync)
    team_sort(positions, vectors, nx, ny, ws.periodic, ws.box, ws, perm, False, tw, m)
    barrier_wait(sync)
    team_sums_plain(y0, side, nx, ny, ws, tw, m)
    barrier_wait(sync)
    a, b = member_share(n, m, k)
    Q, slot = ws.row_sums, ws.slot
    for i in range(a, b):
        r = slot[i]
        out[i, 0] = Q[r, 0]
        out[i, 1] = Q[r, 1]
    return 0


@njit(cache=True, nogil=True)
def _topological_sums(pos, vectors, k_nn, box, periodic, work, sums, sync, m):
    """:func:`.neighbours.topological.topological_sums_into` by member m, with the arrays
    ``work`` (:class:`.neighbours.topological.KnnArrays`; ``best_d2``, ``pick_d2``, ``pick_j``:
    one row of scratch per member)."""
    (max_cells, occupancy, cell, start, order, sorted_xy, neighbours, last_d2, hint,
     hint_factor, best_d2, pick_d2, pick_j) = work
    k = int(sync[2])
    n = pos.shape[0]
    grid = topological_grid(pos, box, periodic, max_cells, occupancy)
    x0, y0, side, nx, ny = grid
    if m == 0:
        sort_into_grid(pos, x0, y0, side, nx, ny, cell, start, order, sorted_xy)
    hinted = hint[0] != 0
    barrier_wait(sync)
    # columns cx0 … cx1 − 1: those whose first particle is in member m's share of n
    lo, hi = member_share(n, m, k)
    cx0 = 0
    while cx0 < nx and start[cx0 * ny] < lo:
        cx0 += 1
    cx1 = cx0
    while cx1 < nx and start[cx1 * ny] < hi:
        cx1 += 1
    if m == k - 1:
        cx1 = nx
    if m == 0:
        cx0 = 0
    knn_columns(k_nn, box, periodic, grid, (start, order, sorted_xy), (neighbours, last_d2),
                hinted, hint_factor, (best_d2[m], pick_d2[m], pick_j[m]), cx0, cx1)
    barrier_wait(sync)
    if m == 0:
        hint[0] = 1
    sum_over_neighbours(neighbours[lo:hi], vectors, sums[lo:hi])
    return 0


class team_sums:
    """The neighbour part ``params.neighbours`` (metric or topological) on ``team``: called as
    ``sums(positions, vectors, out)``, the contract of :class:`..parts.NeighbourPart`'s
    kernels. ``ws``: the model's :class:`~.workspace.Workspace` (any grid fits)."""

    #: the neighbour parts that run on a team
    PARTS = ("metric", "topological")

    def __init__(self, params, team: Team, ws):
        self.team, self.ws = team, ws
        n = params.n_particles
        self.kind = params.neighbours
        if self.kind == "metric":
            self.work = make_team_work(n, team.size, len(ws.start), 1)
            self.perm = np.zeros(0, np.int32)
        else:
            self.k = params.n_nearest
            self.work = TopologicalWorkspace.allocate(n, self.k)
            rows = max(n, 8)
            self.scratch = (np.zeros((team.size, self.k)), np.zeros((team.size, rows)),
                            np.zeros((team.size, rows), np.int64))

    def __call__(self, positions, vectors, out) -> None:
        ws = self.ws
        if self.kind == "metric":
            self.team.run(_metric_sums, positions, vectors, ws, out, self.work, self.perm,
                          self.team.sync)
            return
        w = self.work
        self.team.run(_topological_sums, positions, vectors, self.k, float(ws.box),
                      bool(ws.periodic), w.arrays()._replace(best_d2=self.scratch[0],
                                                            pick_d2=self.scratch[1],
                                                            pick_j=self.scratch[2]),
                      out, self.team.sync)


@njit(cache=True, nogil=True)
def _vicsek(cur_pos, cur_head, sums, noise_u, drive, box, periodic, scratch, out_pos, out_head,
            sync, m):
    """:func:`.dynamics.vicsek_kernel.vicsek_update` of member m's share of the particles
    (``drive``: :class:`.workspace.Drive`; ``scratch`` the cos and sin arrays)."""
    eta, driven, rotation, speed = drive
    C, S = scratch
    a, b = member_share(cur_pos.shape[0], m, int(sync[2]))
    if b > a:
        vicsek_update(cur_pos[a:b], cur_head[a:b], sums[a:b], noise_u[a:b], eta, driven[a:b],
                      rotation[a:b], speed, box, periodic, C[a:b], S[a:b], out_pos[a:b],
                      out_head[a:b])
    return 0


@njit(cache=True, nogil=True)
def _inertial_spin(cur_pos, cur_head, spin, sums, normal, driven, rotation, model, scratch,
                   out_pos, out_head, sync, m):
    """:func:`.dynamics.inertial_spin.inertial_spin_update` of member m's share of the
    particles; ``model`` = (speed, dt, inertia, coupling, decay, gain, noise_sd, box, periodic),
    ``scratch`` the cos and sin arrays."""
    speed, dt, inertia, coupling, decay, gain, noise_sd, box, periodic = model
    C, S = scratch
    a, b = member_share(cur_pos.shape[0], m, int(sync[2]))
    if b > a:
        inertial_spin_update(cur_pos[a:b], cur_head[a:b], spin[a:b], sums[a:b], normal[a:b],
                             driven[a:b], rotation[a:b], speed, dt, inertia, coupling, decay,
                             gain, noise_sd, box, periodic, C[a:b], S[a:b], out_pos[a:b],
                             out_head[a:b])
    return 0


def team_dynamics_step(dyn, team: Team, cur_pos, cur_head, sums, noise, eta, driven, rotation,
                       out_pos, out_head) -> bool:
    """``dyn.step(...)`` on ``team`` by particle ranges if the dynamics part has a team kernel
    (the Vicsek and the inertial spin update); False (nothing done) otherwise."""
    if type(dyn) is VicsekDynamics:
        team.run(_vicsek, cur_pos, cur_head, sums, noise,
                 Drive(eta, driven, rotation, dyn.speed), dyn.box, dyn.periodic,
                 (dyn._C, dyn._S), out_pos, out_head, team.sync)
        return True
    if type(dyn) is InertialSpinDynamics:
        team.run(_inertial_spin, cur_pos, cur_head, dyn.spins, sums, noise, driven, rotation,
                 (dyn.speed, dyn.dt, dyn.inertia, dyn.coupling, dyn.decay, dyn.gain,
                  dyn.noise_sd, dyn.box, dyn.periodic), (dyn._C, dyn._S), out_pos, out_head,
                 team.sync)
        return True
    return False
