"""The compiled loops of the PoseArray codec (:mod:`msg_tools.cdr`): the encoder's poses
(x, y, 0, 0, 0, z, w) written into the message's buffer in one pass, the quaternions alone, and
the sum of the decoded headings (the analyzer's mean heading).

(z, w) = (sin(θ/2), cos(θ/2)) by the half-angle identity of :func:`msg_tools.cdr.yaw_quaternion`,
with its operations in its order: +, −, ×, ÷, sqrt and sign copies, each rounded exactly (numba
contracts nothing into a fused multiply-add without fastmath), so the bytes are the formula's in
plain floating point on every machine (``tests/test_msg_tools.py`` compares them).
"""
from __future__ import annotations

import math

from numba import njit


@njit(cache=True, nogil=True)
def half_angle(hx, hy):
    """(z, w) of the heading (hx, hy), whose squared norm is in (0, inf): ∝ (hy, r + hx), r = |h|,
    or for hx < 0 the form (sign(hy)(r + |hx|), |hy|), in which nothing cancels near θ = ±π."""
    u = math.sqrt(hx * hx + hy * hy) + abs(hx)
    norm = math.sqrt(u * u + hy * hy)
    if hx < 0.0:
        return math.copysign(u, hy) / norm, abs(hy) / norm
    return hy / norm, u / norm


@njit(cache=True, nogil=True)
def pose_rows(pos, head, out):
    """Fill ``out`` (N, 7) with the poses of ``pos``, ``head`` (N, 2); returns the first row whose
    heading's squared norm is not in (0, inf) (``out`` then incomplete), else -1."""
    for i in range(pos.shape[0]):
        hx = head[i, 0]
        hy = head[i, 1]
        r2 = hx * hx + hy * hy
        if not (r2 > 0.0 and r2 < math.inf):
            return i
        z, w = half_angle(hx, hy)
        out[i, 0] = pos[i, 0]
        out[i, 1] = pos[i, 1]
        out[i, 2] = 0.0
        out[i, 3] = 0.0
        out[i, 4] = 0.0
        out[i, 5] = z
        out[i, 6] = w
    return -1


@njit(cache=True, nogil=True)
def quaternions(head, z, w):
    """(z, w) of every heading of ``head`` (N, 2), each of squared norm in (0, inf)."""
    for i in range(head.shape[0]):
        z[i], w[i] = half_angle(head[i, 0], head[i, 1])


@njit(cache=True, nogil=True)
def heading_sums(poses):
    """(first bad pose or -1, Σ cos θ, Σ sin θ) of the (N >= 1, 7) poses: each heading
    (w² − z², 2wz) / (w² + z²) as :func:`msg_tools.cdr._heading_components` computes it, summed
    in index order from the first term, as numpy's reduction of an (N, 2) array over its rows
    does (so the sums are its bits); a pose whose squared norm w² + z² is not in (0, inf)
    stops the sums."""
    sx = 0.0
    sy = 0.0
    for i in range(poses.shape[0]):
        z = poses[i, 5]
        w = poses[i, 6]
        ww = w * w
        zz = z * z
        norm = ww + zz
        if not (norm > 0.0 and norm < math.inf):
            return i, sx, sy
        hx = (ww - zz) / norm
        hy = (w * z) * 2.0 / norm
        if i == 0:
            sx = hx
            sy = hy
        else:
            sx += hx
            sy += hy
    return -1, sx, sy
