"""Reference O(N²) implementation of one delay-Vicsek step, in plain numpy.

Written independently of the compiled cell-list kernel (all pairs, dense adjacency matrix, no
cells, no shared helpers) so that tests can compare the two. Same contract as
:func:`delay_vicsek_ros.engine.kernel.step_cells`.
"""
from __future__ import annotations

import numpy as np

__all__ = ["adjacency_brute", "step_brute", "wrap_positions"]


def wrap_positions(pos: np.ndarray, box: float) -> np.ndarray:
    """Map positions into [0, box) (numpy twin of the kernel's wrap)."""
    out = pos - box * np.floor(pos / box)
    out = np.where(out < 0.0, out + box, out)
    return np.where(out >= box, out - box, out)


def adjacency_brute(pos: np.ndarray, radius: float, box: float, periodic: bool) -> np.ndarray:
    """Dense connectivity n_ij: True iff |r_i - r_j| < R and i != j (minimum image if periodic)."""
    d = pos[None, :, :] - pos[:, None, :]
    if periodic:
        d = d - box * np.round(d / box)
    r2 = np.einsum("ijk,ijk->ij", d, d)
    adj = r2 < radius * radius
    np.fill_diagonal(adj, False)
    return adj


def step_brute(cur_pos, cur_head, del_pos, del_head, noise, driven, rotation,
               speed, radius, box, periodic):
    """One step of Eqs. (1)-(3), (15) with an all-pairs neighbour search. Returns (pos, head)."""
    adj = adjacency_brute(del_pos, radius, box, periodic)
    s = cur_head + adj.astype(np.float64) @ del_head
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
