"""Order-parameter statistics of the flocking transition: moments of Φ, susceptibility, Binder
cumulant, and the transition point from a susceptibility peak or a Binder-cumulant crossing.

Conventions: ``phi`` holds samples of the polarization Φ ∈ [0, 1] of one state point (a 1-D
array, or (R, T) for R runs of T samples: the moments pool every sample). Moments are taken of Φ
itself (the order parameter of Vicsek et al. 1995 and Chaté et al. 2008):

* susceptibility χ = N (⟨Φ²⟩ − ⟨Φ⟩²);
* Binder cumulant G = 1 − ⟨Φ⁴⟩ / (3 ⟨Φ²⟩²). A sharp Φ (a delta, the ordered phase) gives
  G = 2/3; a two-dimensional Gaussian order parameter vector (the disordered phase, Φ then
  Rayleigh-distributed) gives G = 1/3; a one-dimensional Gaussian gives 0; a bimodal P(Φ) with
  weight near Φ = 0 makes G dip below the disordered value (negative near a discontinuous
  transition, Chaté et al. 2008).

Bad input raises :class:`~delay_vicsek_ros.analysis.AnalysisError` naming the argument.
"""
from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from ._checks import AnalysisError, as_float_array, check_int

__all__ = ["OrderStats", "binder_cumulant", "susceptibility", "order_stats", "peak_location",
           "crossing"]


class OrderStats(NamedTuple):
    """⟨Φ⟩, χ = N (⟨Φ²⟩ − ⟨Φ⟩²), G = 1 − ⟨Φ⁴⟩/(3⟨Φ²⟩²) of one state point, each with its
    standard error over runs (jackknife over the R runs; NaN for one run)."""

    phi: float
    phi_err: float
    chi: float
    chi_err: float
    binder: float
    binder_err: float
    n_runs: int
    n_samples: int


def _moments(phi: np.ndarray) -> tuple[float, float, float]:
    return float(phi.mean()), float(np.mean(phi ** 2)), float(np.mean(phi ** 4))


def binder_cumulant(phi: Any) -> float:
    """G = 1 − ⟨Φ⁴⟩ / (3 ⟨Φ²⟩²) over every sample of ``phi`` (NaN if ⟨Φ²⟩ = 0)."""
    x = as_float_array("phi", phi, ndim=(1, 2))
    _, m2, m4 = _moments(x)
    return 1.0 - m4 / (3.0 * m2 * m2) if m2 > 0 else math.nan


def susceptibility(phi: Any, n_particles: int) -> float:
    """χ = N (⟨Φ²⟩ − ⟨Φ⟩²) over every sample of ``phi``."""
    x = as_float_array("phi", phi, ndim=(1, 2))
    n = check_int("n_particles", n_particles, 1)
    m1, m2, _ = _moments(x)
    return n * (m2 - m1 * m1)


def order_stats(phi_runs: Any, n_particles: int) -> OrderStats:
    """⟨Φ⟩, χ and G of one state point with jackknife errors over the runs.

    ``phi_runs``: (R, T) stationary Φ samples of R independent runs (equilibration removed).
    Each quantity is computed from the pooled moments; its error is the delete-one-run jackknife
    standard error, which accounts for the time correlation inside each run.
    """
    x = as_float_array("phi_runs", phi_runs, ndim=2)
    n = check_int("n_particles", n_particles, 1)
    r, t = x.shape
    per = np.stack([x.mean(axis=1), np.mean(x ** 2, axis=1), np.mean(x ** 4, axis=1)], axis=1)

    def stats(m):
        m1, m2, m4 = m
        return np.array([m1, n * (m2 - m1 * m1), 1.0 - m4 / (3.0 * m2 * m2) if m2 > 0
                         else math.nan])

    full = stats(per.mean(axis=0))
    if r < 2:
        err = np.full(3, math.nan)
    else:
        jack = np.array([stats(np.delete(per, i, axis=0).mean(axis=0)) for i in range(r)])
        err = np.sqrt((r - 1) / r * np.sum((jack - jack.mean(axis=0)) ** 2, axis=0))
    return OrderStats(float(full[0]), float(err[0]), float(full[1]), float(err[1]),
                      float(full[2]), float(err[2]), int(r), int(r * t))


def peak_location(x: Any, y: Any) -> float:
    """Abscissa of the maximum of y(x): the vertex of the parabola through the largest sample
    and its two neighbours (the grid point itself at an end of the grid). ``x`` increasing."""
    xs = as_float_array("x", x, ndim=1, min_size=1)
    ys = as_float_array("y", y, ndim=1, min_size=1)
    if ys.shape != xs.shape:
        raise AnalysisError(f"x and y must have one length, got {xs.size} and {ys.size}")
    if xs.size >= 2 and np.any(np.diff(xs) <= 0):
        raise AnalysisError("x must be increasing")
    k = int(np.argmax(ys))
    if k == 0 or k == xs.size - 1:
        return float(xs[k])
    a, b, c = np.polyfit(xs[k - 1:k + 2], ys[k - 1:k + 2], 2)
    if a >= 0:
        return float(xs[k])
    return float(np.clip(-b / (2 * a), xs[k - 1], xs[k + 1]))


def crossing(x: Any, y1: Any, y2: Any) -> float:
    """First x where y1(x) − y2(x) changes sign, linearly interpolated between grid points (an
    exact zero on the grid is returned as it is); NaN if the curves do not cross. For the Binder
    cumulants G_N(η) of two sizes this is the finite-size estimate of η_c."""
    xs = as_float_array("x", x, ndim=1, min_size=2)
    a = as_float_array("y1", y1, ndim=1, finite=False)
    b = as_float_array("y2", y2, ndim=1, finite=False)
    if not (a.shape == b.shape == xs.shape):
        raise AnalysisError(f"x, y1 and y2 must have one length, got {xs.size}, {a.size}, "
                            f"{b.size}")
    if np.any(np.diff(xs) <= 0):
        raise AnalysisError("x must be increasing")
    d = a - b
    for i in range(xs.size - 1):
        if not (math.isfinite(d[i]) and math.isfinite(d[i + 1])):
            continue
        if d[i] == 0:
            return float(xs[i])
        if d[i] * d[i + 1] < 0:
            return float(xs[i] + (xs[i + 1] - xs[i]) * d[i] / (d[i] - d[i + 1]))
    if math.isfinite(d[-1]) and d[-1] == 0:
        return float(xs[-1])
    return math.nan
