"""Vicsek dynamics part, compiled: the rotations R_ξ T_b and the update of Eq. (1)-(2), (15).

    h_i(t+1)  = T_{b_i} R_{ξ_i}[ s_i / |s_i| ],  s_i = h_i(t) + S̃_i   (free particles, bias leaders)
    h_i(t+1)  = T_{b_i} h_i(t)                                     (driven leaders: turn, hold)
    r_i(t+1)  = r_i(t) + v0 h_i(t+1)

with S̃_i the (delayed) neighbour term, ξ_i = η (2 u_i − 1) uniform on [-η, η] and b_i the
leader rotation; if s_i = 0 exactly the particle keeps its own heading before noise. Positions in a
periodic box are wrapped into [0, L). The rotation uses a branch-free, vectorized sin/cos
(:func:`fast_sincos`, < 1 ulp) and the update is branch-free over flat views so that it
vectorizes too; both with 512-bit vectors where the CPU has them (:mod:`..simd`).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..geometry import wrap_coordinate
from ..simd import prefer_wide_vectors

__all__ = ["fast_sincos", "SINCOS_RANGE", "vicsek_update", "advance_in_box", "store_moved",
           "rotate_update"]


@njit(cache=True, inline="always")
def advance_in_box(x, y, step, hx, hy, box, periodic):
    """(x, y) + step (hx, hy), wrapped by one box side into [0, L) if periodic (branch-free, so
    the callers' loops vectorize); returns (x, y, outside), outside = 1 if the position is still
    outside the box (it moved by more than L: the caller wraps it fully with
    :func:`wrap_coordinate`)."""
    x = x + step * hx
    y = y + step * hy
    outside = 0
    if periodic:
        x = x - box if x >= box else x
        x = x + box if x < 0.0 else x
        y = y - box if y >= box else y
        y = y + box if y < 0.0 else y
        outside = 0 if (0.0 <= x) & (x < box) & (0.0 <= y) & (y < box) else 1
    return x, y, outside


@njit(cache=True, inline="always")
def store_moved(op, oh, cp, i, hx, hy, step, box, periodic):
    """Particle i's new heading (hx, hy) and its position r_i + step (hx, hy)
    (:func:`advance_in_box`) written into the flat (2N,) views ``oh``, ``op`` (``cp``: the
    current positions); returns 1 if the position is still outside the box, else 0."""
    oh[2 * i] = hx
    oh[2 * i + 1] = hy
    x, y, outside = advance_in_box(cp[2 * i], cp[2 * i + 1], step, hx, hy, box, periodic)
    op[2 * i] = x
    op[2 * i + 1] = y
    return outside


# --------------------------------------------------------------------------- sin and cos
_PIO2_HI = 1.57079632673412561417e+00     # first 33 bits of π/2
_PIO2_LO = 6.07710050650619224932e-11     # π/2 - _PIO2_HI
_TWO_OVER_PI = 6.36619772367581382433e-01
_S1, _S2, _S3 = -1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04
_S4, _S5, _S6 = 2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10
_C1, _C2, _C3 = 4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05
_C4, _C5, _C6 = -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11
#: |x| below which :func:`fast_sincos` reduces exactly enough (larger angles go to libm)
SINCOS_RANGE = 1e5


@njit(cache=True, inline="always")
def fast_sincos(x):
    """(cos x, sin x), errors below 1 ulp for |x| < SINCOS_RANGE (undefined beyond).

    Branch-free, so that a loop over it vectorizes (libm's pair costs ~6x more here): reduction
    by the nearest multiple k of π/2 in two parts (k π/2_hi is exact for |k| < 2^20), the fdlibm
    kernels on [-π/4, π/4] (FreeBSD k_sin.c, k_cos.c with tail 0), and the quadrant k mod 4
    chosen by selects.
    """
    k = math.floor(x * _TWO_OVER_PI + 0.5)
    r = (x - k * _PIO2_HI) - k * _PIO2_LO
    z = r * r
    w = z * z
    s = r + (z * r) * (_S1 + z * (_S2 + z * (_S3 + z * (_S4 + z * (_S5 + z * _S6)))))
    rc = z * (_C1 + z * (_C2 + z * _C3)) + w * w * (_C4 + z * (_C5 + z * _C6))
    hz = 0.5 * z
    c1 = 1.0 - hz
    c = c1 + (((1.0 - c1) - hz) + z * rc)
    q = k - 4.0 * math.floor(k * 0.25)          # k mod 4 in {0, 1, 2, 3}
    odd = (q == 1.0) | (q == 3.0)
    cq = s if odd else c
    sq = c if odd else s
    cq = -cq if (q == 1.0) | (q == 2.0) else cq
    sq = -sq if q >= 2.0 else sq
    return cq, sq


@njit(cache=True, inline="always")
def _angle(u, eta, driven, rotation):
    """The step's rotation angle: b_i for a driven leader, ξ_i + b_i otherwise, with
    ξ_i = η (2 u_i − 1) (bit-for-bit numpy's ``uniform(-1, 1) * η``)."""
    return rotation + (0.0 if driven else (-1.0 + 2.0 * u) * eta)


@njit(cache=True, inline="always")
def _turn(h0, h1, gx, gy, driven, c, s):
    """h(t+1) = R(c, s)[normalised h(t) + g] (free) or R(c, s) h(t) (driven or s_i = 0
    exactly), branch-free."""
    sx = h0 + gx                       # s_i = h_i(t) + Σ_j h_j(t-τ)
    sy = h1 + gy
    n2 = sx * sx + sy * sy
    free = (n2 > 0.0) & (driven == 0)  # s_i = 0 exactly: keep h_i(t)
    inv = 1.0 / math.sqrt(n2 if free else 1.0)
    hx = sx * inv if free else h0
    hy = sy * inv if free else h1
    return c * hx - s * hy, s * hx + c * hy


@njit(cache=True)
def step_rotations(noise_u, eta, driven, rotation, C, S):
    """C[i], S[i] = cos, sin of the step's rotation angle of particle i (:func:`_angle`).
    A vectorized loop; angles beyond SINCOS_RANGE (not reachable from the parameter schema) are
    redone with libm."""
    prefer_wide_vectors()
    n = noise_u.shape[0]
    wide = 0
    for i in range(n):
        ang = _angle(noise_u[i], eta, driven[i], rotation[i])
        c, s = fast_sincos(ang)
        C[i] = c
        S[i] = s
        wide += 0 if abs(ang) < SINCOS_RANGE else 1
    if wide:
        for i in range(n):
            ang = _angle(noise_u[i], eta, driven[i], rotation[i])
            if not abs(ang) < SINCOS_RANGE:
                C[i] = math.cos(ang)
                S[i] = math.sin(ang)


@njit(cache=True)
def update_rotated(cur_pos, cur_head, driven, speed, box, periodic, out_pos, out_head, G, C, S):
    """h(t+1) = R(C, S)[normalised h(t) + G] (free) or R(C, S) h(t) (driven); r(t+1) = r(t) +
    v0 h(t+1), wrapped into [0, L) if periodic. Branch-free over flat views, so that LLVM
    vectorizes it; positions more than one box away (v0 > L) are wrapped in a second pass."""
    prefer_wide_vectors()
    n = cur_pos.shape[0]
    cp = cur_pos.reshape(2 * n)
    ch = cur_head.reshape(2 * n)
    op = out_pos.reshape(2 * n)
    oh = out_head.reshape(2 * n)
    g = G.reshape(2 * n)
    dr = driven.view(np.uint8)
    wide = 0
    for i in range(n):
        nhx, nhy = _turn(ch[2 * i], ch[2 * i + 1], g[2 * i], g[2 * i + 1], dr[i], C[i], S[i])
        wide += store_moved(op, oh, cp, i, nhx, nhy, speed, box, periodic)
    if wide:
        _wrap_all(op, box)


@njit(cache=True)
def _wrap_all(flat, box):
    for k in range(flat.shape[0]):
        if not (0.0 <= flat[k] < box):
            flat[k] = wrap_coordinate(flat[k], box)


@njit(cache=True)
def rotate_update(cur_pos, cur_head, noise_u, eta, driven, rotation, speed, box, periodic,
                  out_pos, out_head, G):
    """:func:`step_rotations` and :func:`update_rotated` in one pass, bit for bit (no C, S
    arrays: 48 bytes less memory traffic per particle, which counts once the flock outgrows the caches;
    large flocks, :mod:`..cell_order`). Angles beyond SINCOS_RANGE are redone with libm."""
    prefer_wide_vectors()
    n = cur_pos.shape[0]
    cp = cur_pos.reshape(2 * n)
    ch = cur_head.reshape(2 * n)
    op = out_pos.reshape(2 * n)
    oh = out_head.reshape(2 * n)
    g = G.reshape(2 * n)
    dr = driven.view(np.uint8)
    wide = 0
    far = 0
    for i in range(n):
        ang = _angle(noise_u[i], eta, dr[i] != 0, rotation[i])
        c, s = fast_sincos(ang)
        far += 0 if abs(ang) < SINCOS_RANGE else 1
        nhx, nhy = _turn(ch[2 * i], ch[2 * i + 1], g[2 * i], g[2 * i + 1], dr[i], c, s)
        wide += store_moved(op, oh, cp, i, nhx, nhy, speed, box, periodic)
    if far:   # (not reachable from the schema) redo those particles from h(t) with libm
        for i in range(n):
            ang = _angle(noise_u[i], eta, dr[i] != 0, rotation[i])
            if not abs(ang) < SINCOS_RANGE:
                nhx, nhy = _turn(ch[2 * i], ch[2 * i + 1], g[2 * i], g[2 * i + 1], dr[i],
                                 math.cos(ang), math.sin(ang))
                wide += store_moved(op, oh, cp, i, nhx, nhy, speed, box, periodic)
    if wide:
        _wrap_all(op, box)


@njit(cache=True)
def vicsek_update(cur_pos, cur_head, sums, noise_u, eta, driven, rotation, speed, box, periodic,
                  C, S, out_pos, out_head):
    """One Vicsek update from the neighbour term ``sums`` (N,2): the rotations into the scratch
    ``C``, ``S`` (N,), then :func:`update_rotated`. ``out_*`` may not alias ``cur_*``."""
    step_rotations(noise_u, eta, driven, rotation, C, S)
    update_rotated(cur_pos, cur_head, driven, speed, box, periodic, out_pos, out_head, sums, C, S)
