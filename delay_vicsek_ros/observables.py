"""Observables of the paper, arrays in / arrays out (used by batch runs, the analyzer node and the
offline bag analysis alike).

Headings are unit vectors h = v / v0, so every observable works for v0 = 0 too.
"""
from __future__ import annotations

import numpy as np

from .engine.geometry import min_image

__all__ = ["polarization", "mean_heading", "curvature", "heading_angles", "turning_rates",
           "distances_to"]


def _check_headings(headings: np.ndarray) -> np.ndarray:
    h = np.asarray(headings, dtype=np.float64)
    if h.ndim < 2 or h.shape[-1] != 2:
        raise ValueError(f"headings must have shape (..., N, 2), got {h.shape}")
    if h.shape[-2] == 0:
        raise ValueError("headings hold no particle (N = 0)")
    return h


def mean_heading(headings: np.ndarray) -> np.ndarray:
    """Mean orientation Φ̄ = (1/(N v0)) Σ_i v_i = (1/N) Σ_i h_i; (..., N, 2) -> (..., 2)."""
    return _check_headings(headings).mean(axis=-2)


def polarization(headings: np.ndarray) -> np.ndarray:
    """Polarization Φ = |Σ_i v_i| / (N v0) = |Φ̄| in [0, 1]; (..., N, 2) -> (...).

    The paper prints (Σ v)²/(v0 N), which is not 1 for an aligned flock; we use the standard
    Vicsek order parameter, which its text ("fully polarized ... Φ = 1") describes.
    """
    m = mean_heading(headings)
    return np.hypot(m[..., 0], m[..., 1])


def curvature(mean_headings: np.ndarray) -> np.ndarray:
    """Discrete curvature κ(t) = Φ̄(t−1) × Φ̄(t) (Eq. 16, z-component); (T, 2) -> (T−1,).

    Element k is κ at the time of row k+1.
    """
    m = np.asarray(mean_headings, dtype=np.float64)
    if m.ndim != 2 or m.shape[-1] != 2:
        raise ValueError(f"mean headings must have shape (T, 2), got {m.shape}")
    return m[:-1, 0] * m[1:, 1] - m[:-1, 1] * m[1:, 0]


def heading_angles(headings: np.ndarray) -> np.ndarray:
    """θ_i(t) = atan2(h_y, h_x), unwrapped along time; (T, N, 2) -> (T, N)."""
    h = _check_headings(headings)
    if h.ndim != 3:
        raise ValueError(f"headings must have shape (T, N, 2), got {h.shape}")
    return np.unwrap(np.arctan2(h[..., 1], h[..., 0]), axis=0)


def turning_rates(angles: np.ndarray) -> np.ndarray:
    """θ̇_i(t) = θ_i(t) − θ_i(t−1) (rad per step); (T, N) -> (T−1, N), row k is time of row k+1."""
    a = np.asarray(angles, dtype=np.float64)
    if a.ndim != 2:
        raise ValueError(f"angles must have shape (T, N), got {a.shape}")
    return np.diff(a, axis=0)


def distances_to(positions: np.ndarray, point: np.ndarray, box: float | None = None
                 ) -> np.ndarray:
    """|r_i − point| (minimum image when ``box`` is given); (N, 2), (2,) -> (N,)."""
    d = np.asarray(positions, dtype=np.float64) - np.asarray(point, dtype=np.float64)
    if box is not None:
        d = min_image(d, box)
    return np.hypot(d[..., 0], d[..., 1])
