"""Reference O(N²) implementation of one delay-Vicsek step, in plain numpy.

Written independently of the compiled cell-list kernel (all pairs, dense adjacency matrix, no
cells, no shared helpers) so that tests can compare the two. Same contract as
:func:`delay_vicsek_ros.engine.kernel.step_cells`.
"""
from __future__ import annotations

import numpy as np

from .geometry import min_image, wrap_positions

__all__ = ["adjacency_brute", "step_brute", "vicsek_update_brute", "delayed_sums_brute"]


def adjacency_brute(pos: np.ndarray, radius: float, box: float, periodic: bool) -> np.ndarray:
    """Dense connectivity n_ij: True iff |r_i - r_j| < R and i != j (minimum image if periodic)."""
    d = pos[None, :, :] - pos[:, None, :]
    if periodic:
        d = min_image(d, box)
    r2 = np.einsum("ijk,ijk->ij", d, d)
    adj = r2 < radius * radius
    np.fill_diagonal(adj, False)
    return adj


def step_brute(cur_pos, cur_head, del_pos, del_head, noise, driven, rotation,
               speed, radius, box, periodic):
    """One step of Eqs. (1)-(3), (15) with an all-pairs neighbour search. Returns (pos, head)."""
    adj = adjacency_brute(del_pos, radius, box, periodic)
    return vicsek_update_brute(cur_pos, cur_head, adj.astype(np.float64) @ del_head, noise,
                               driven, rotation, speed, box, periodic)


def vicsek_update_brute(cur_pos, cur_head, sums, noise, driven, rotation, speed, box, periodic):
    """The Vicsek update (Eqs. 1-3, 15) from the neighbour term ``sums`` (N,2) = S̃_i and the
    noise angles ``noise`` (N,) rad. Returns (pos, head)."""
    s = cur_head + sums
    norm = np.hypot(s[:, 0], s[:, 1])
    safe = norm > 0
    u = np.where(safe[:, None], s / np.where(safe, norm, 1.0)[:, None], cur_head)
    ang = np.where(driven, rotation, noise + rotation)
    u = np.where(driven[:, None], cur_head, u)
    c, sn = np.cos(ang), np.sin(ang)
    head = np.stack([c * u[:, 0] - sn * u[:, 1], sn * u[:, 0] + c * u[:, 1]], axis=1)
    pos = cur_pos + speed * head
    if periodic:
        pos = wrap_positions(pos, box)
    return pos, head


# ------------------------------------------------ topological and inertial spin oracles
# Topological neighbours and the inertial spin model, written without the compiled
# kernels' helpers: dense distance matrices, sorting, angles instead of rotated vectors.

def topological_neighbours_brute(pos: np.ndarray, k: int, box: float, periodic: bool
                                 ) -> np.ndarray:
    """(N, k): the k nearest j != i of every i, nearest first, ties by the smaller index
    (minimum image if periodic); all pairs, sorted with ``np.lexsort``."""
    pos = np.asarray(pos, dtype=np.float64)
    n = len(pos)
    d = pos[None, :, :] - pos[:, None, :]
    if periodic:
        d = min_image(d, box)
    r2 = d[:, :, 0] ** 2 + d[:, :, 1] ** 2
    r2[np.arange(n), np.arange(n)] = np.inf
    index = np.broadcast_to(np.arange(n), (n, n))
    out = np.empty((n, k), dtype=np.int64)
    for i in range(n):
        out[i] = np.lexsort((index[i], r2[i]))[:k]
    return out


def topological_adjacency_brute(pos: np.ndarray, k: int, box: float, periodic: bool
                                ) -> np.ndarray:
    """Dense n_ij (bool, N x N): True iff j is among the k nearest of i (not symmetric)."""
    nb = topological_neighbours_brute(pos, k, box, periodic)
    adj = np.zeros((len(pos), len(pos)), dtype=bool)
    adj[np.arange(len(pos))[:, None], nb] = True
    return adj


def spin_torque_brute(adjacency, del_head, cur_head) -> np.ndarray:
    """(N,): Σ_j n_ij sin(θ_j(t-τ) - θ_i(t)) from angles (the inertial spin model's alignment
    torque per unit J), with ``adjacency`` n_ij(t-τ) dense (N, N)."""
    theta = np.arctan2(cur_head[:, 1], cur_head[:, 0])
    theta_d = np.arctan2(del_head[:, 1], del_head[:, 0])
    return (np.asarray(adjacency, dtype=np.float64)
            * np.sin(theta_d[None, :] - theta[:, None])).sum(axis=1)


def inertial_spin_update_brute(cur_pos, cur_head, cur_spin, torque, normal, driven, rotation,
                               speed, time_step, inertia, coupling, friction, temperature, box,
                               periodic):
    """One step of the 2D inertial spin model from the torque F_i (N,) (per unit J), in angles.

    γ = η_f/χ;  s(t+dt) = e^{-γ dt} s + (1 - e^{-γ dt})/γ J F + sqrt(χ T (1 - e^{-2γ dt})) ζ
    (dt J F at γ = 0),  θ(t+dt) = θ + dt s(t+dt)/χ + b;  driven: s(t+dt) = χ b/dt,
    θ(t+dt) = θ + b;  r(t+dt) = r + v0 dt (cos, sin) θ(t+dt).  Returns (pos, head, spin)."""
    theta = np.arctan2(cur_head[:, 1], cur_head[:, 0])
    gamma = friction / inertia
    dt = time_step
    decay = np.exp(-gamma * dt)
    gain = dt if gamma == 0 else (1.0 - decay) / gamma
    sd = np.sqrt(inertia * temperature * (1.0 - np.exp(-2.0 * gamma * dt)))
    spin = decay * cur_spin + gain * coupling * torque + sd * normal
    turn = dt * spin / inertia + rotation
    spin = np.where(driven, inertia * rotation / dt, spin)
    turn = np.where(driven, rotation, turn)
    theta = theta + turn
    head = np.stack([np.cos(theta), np.sin(theta)], axis=1)
    pos = cur_pos + speed * dt * head
    if periodic:
        pos = wrap_positions(pos, box)
    return pos, head, spin


def delayed_sums_brute(sums_history, lags=None, kernel=None):
    """The delay part, numpy: ``sums_history[k]`` (K+1, N, 2) holds S(t−k). Per-particle lags
    (N,) int: ``S_i(t − τ_i)``; a memory kernel w (K+1,): ``Σ_k w_k S_i(t−k)``."""
    h = np.asarray(sums_history)
    if kernel is not None:
        return np.einsum("k,kid->id", np.asarray(kernel, dtype=np.float64), h)
    lags = np.asarray(lags, dtype=np.int64)
    return h[lags, np.arange(h.shape[1])]
