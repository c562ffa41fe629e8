"""Compiled delay parts on the ring of past neighbour sums.

``ring[s % D]`` (D, N, 2) holds S(s) = Σ_{j≠i} n_ij(s) w_j h_j(s) for the last D steps s; S(t)
is computed once per step for the newest state (after the commands of step t), so every delay
part costs one neighbour sum per step plus the work below.
"""
from __future__ import annotations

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
    kernel δ_kτ copies S(t − τ): bit for bit the uniform delay τ). D = ring.shape[0] >= K + 1."""
    depth = ring.shape[0]
    n = out.shape[0]
    first = True
    for k in range(weights.shape[0]):
        w = weights[k]
        if w == 0.0:
            continue
        src = ring[(t - k) % depth]
        if first:
            for i in range(n):
                out[i, 0] = w * src[i, 0]
                out[i, 1] = w * src[i, 1]
            first = False
        else:
            for i in range(n):
                out[i, 0] += w * src[i, 0]
                out[i, 1] += w * src[i, 1]
    if first:
        out[:, :] = 0.0


@njit(cache=True)
def recurse(memory, sums, decay):
    """memory <- a memory + (1 − a) sums: the exponential kernel's exact recursion."""
    b = 1.0 - decay
    for i in range(memory.shape[0]):
        memory[i, 0] = decay * memory[i, 0] + b * sums[i, 0]
        memory[i, 1] = decay * memory[i, 1] + b * sums[i, 1]
