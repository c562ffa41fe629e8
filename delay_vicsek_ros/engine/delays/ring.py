"""Compiled delay parts on the ring of past neighbour sums.

``ring[s % D]`` (D, N, 2) holds S(s) = Σ_{j≠i} n_ij(s) w_j h_j(s) for the last D steps s (for
per-particle delays with the particles sorted by delay, :func:`store_by_delay`); S(t)
is computed once per step for the newest state (after the commands of step t), so every delay
part costs one neighbour sum per step plus the work below. (The recursive kernels keep α
filtered sums instead of a ring.)
"""
from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["store_by_delay", "gather_by_delay", "convolve", "recurse"]


@njit(cache=True)
def store_by_delay(slab, sums, order):
    """slab[q] = sums[order[q]]: S(s) stored with the particles sorted by their delay
    (``order`` = a stable argsort of τ_i), so that :func:`gather_by_delay` reads each past slab
    in one contiguous block per delay class instead of a sparse pick across the whole slab."""
    for q in range(order.shape[0]):
        i = order[q]
        slab[q, 0] = sums[i, 0]
        slab[q, 1] = sums[i, 1]


@njit(cache=True)
def gather_by_delay(ring, t, lags, order, out):
    """out[i] = S_i(t − τ_i) from a ring stored by :func:`store_by_delay` (per-particle
    delays): particle i = order[q] reads row q of slab (t − τ_i) mod D."""
    depth = ring.shape[0]
    for q in range(order.shape[0]):
        i = order[q]
        k = (t - lags[i]) % depth
        out[i, 0] = ring[k, q, 0]
        out[i, 1] = ring[k, q, 1]


@njit(cache=True)
def convolve(ring, t, weights, out):
    """out[i] = Σ_k w_k S_i(t − k), k = 0..K in increasing order, zero weights skipped (so a
    kernel δ_kτ copies S(t − τ): bit for bit the uniform delay τ). D = ring.shape[0] >= K + 1.

    Particle-major (each particle's K' terms summed in registers, the ring read once): the
    memory traffic is the ring's K' slabs, not K' passes over ``out``."""
    depth = ring.shape[0]
    m = 0
    for k in range(weights.shape[0]):
        if weights[k] != 0.0:
            m += 1
    if m == 0:
        out[:, :] = 0.0
        return
    slots = np.empty(m, np.int64)
    w = np.empty(m)
    q = 0
    for k in range(weights.shape[0]):
        if weights[k] != 0.0:
            slots[q] = (t - k) % depth
            w[q] = weights[k]
            q += 1
    for i in range(out.shape[0]):
        s0 = slots[0]
        ax = w[0] * ring[s0, i, 0]
        ay = w[0] * ring[s0, i, 1]
        for q in range(1, m):
            sq = slots[q]
            ax += w[q] * ring[sq, i, 0]
            ay += w[q] * ring[sq, i, 1]
        out[i, 0] = ax
        out[i, 1] = ay


@njit(cache=True)
def recurse(memory, sums, decay):
    """The cascade E_s <- a E_s + (1 − a) E_{s−1}, s = 0..α−1, E_{−1} = ``sums`` (N,2);
    ``memory`` (α, N, 2): the geometric (α = 1) and discrete Erlang kernels' exact recursion."""
    b = 1.0 - decay
    for i in range(sums.shape[0]):
        x = sums[i, 0]
        y = sums[i, 1]
        for s in range(memory.shape[0]):
            x = decay * memory[s, i, 0] + b * x
            y = decay * memory[s, i, 1] + b * y
            memory[s, i, 0] = x
            memory[s, i, 1] = y
