"""Compiled delay parts on the ring of past neighbour sums.

``ring[s % D]`` (D, N, 2) holds S(s) = Σ_{j≠i} n_ij(s) w_j h_j(s) for the last D steps s; S(t)
is computed once per step for the newest state (after the commands of step t), so every delay
part costs one neighbour sum per step plus the work below. (The recursive kernels keep α
filtered sums instead of a ring.)
"""
from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["gather_lags", "convolve", "recurse"]


@njit(cache=True)
def gather_lags(ring, t, lags, out):
    """out[i] = S_i(t − τ_i) = ring[(t − lags[i]) % D, i]   (per-particle delays)."""
    depth = ring.shape[0]
    for i in range(lags.shape[0]):
        k = (t - lags[i]) % depth
        out[i, 0] = ring[k, i, 0]
        out[i, 1] = ring[k, i, 1]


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
