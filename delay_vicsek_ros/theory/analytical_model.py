"""Data of the paper's Fig. 9 ("AnalyticalModel"): mean and variance of κ vs τ in the mean-field
model of the Appendix, long iterations of Eqs. (A1)-(A2) against the exact results, plus the
paper's empirical fit a τ/(τ+b). Computation only; plotting lives in :mod:`.plotting`.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._checks import ParameterError, check_generator, check_int
from .mean_field import (curvature_mean, curvature_variance, paper_curvature_mean,
                         paper_curvature_variance)
from .mean_field_simulation import curvature_statistics
from .saturation import SaturationFit, fit_saturation

__all__ = ["AnalyticalModelResult", "analytical_model"]


@dataclass(frozen=True)
class AnalyticalModelResult:
    """Arrays of shape (T,) over ``delays``.

    Simulation: ``mean``, ``mean_stderr``, ``variance``, ``variance_stderr`` (from independent
    blocks, see :class:`~.mean_field_simulation.CurvatureStatistics`). Theory: ``mean_exact``,
    ``variance_exact`` (this package's closed forms), ``mean_paper``, ``variance_paper`` (the
    paper's Eq. (anal) and its R_11 formula, "limit" reading). Fits of a τ/(τ+b):
    ``fit_exact`` to ``variance_exact``, ``fit_simulation`` to ``variance``
    weighted by ``variance_stderr``.
    """

    n_particles: int
    turn_angle: float
    noise: float
    steps: int
    realizations: int
    delays: np.ndarray
    mean: np.ndarray
    mean_stderr: np.ndarray
    variance: np.ndarray
    variance_stderr: np.ndarray
    mean_exact: np.ndarray
    variance_exact: np.ndarray
    mean_paper: np.ndarray
    variance_paper: np.ndarray
    fit_exact: SaturationFit
    fit_simulation: SaturationFit


def analytical_model(rng: np.random.Generator, *, n_particles: int = 1000,
                     delays=tuple(range(21)), turn_angle: float = 0.5, noise: float = 0.1,
                     steps: int = 2_000_000, realizations: int = 8, batches: int = 64,
                     workers: int | None = None) -> AnalyticalModelResult:
    """Simulate the mean-field model for every τ in ``delays`` (``realizations`` × ``steps``
    steps after the default burn-in of 10 relaxation times) and collect theory and fits.

    Costs ≈ (steps + burn-in) × realizations × len(delays) kernel steps (~10 ns each).
    The statistical error of the variance grows with the relaxation time (≈ 4.7·10⁵ steps at
    N = 1000, τ = 20), so large N and τ need large ``steps``.
    """
    rng = check_generator("rng", rng)
    taus = np.array([check_int("delays", d, 0) for d in delays], dtype=np.int64)
    if taus.size < 3:
        raise ParameterError(f"parameter 'delays' must list at least 3 delays, got {taus.size}")
    rows = []
    for tau in taus:
        st = curvature_statistics(n_particles, int(tau), turn_angle, noise, steps, rng,
                                  realizations=realizations, batches=batches, workers=workers)
        rows.append((st.mean, st.mean_stderr, st.variance, st.variance_stderr))
    mean, mean_err, var, var_err = (np.array(c) for c in zip(*rows))
    n = int(n_particles)
    mean_exact = np.array([curvature_mean(n, int(t), turn_angle) for t in taus])
    var_exact = np.array([curvature_variance(n, int(t), noise) for t in taus])
    mean_paper = np.array([paper_curvature_mean(n, int(t), turn_angle) for t in taus])
    var_paper = np.array([paper_curvature_variance(n, int(t), noise) for t in taus])
    fit_exact = fit_saturation(taus, var_exact)
    ok = np.isfinite(var_err) & (var_err > 0)
    if ok.sum() >= 3:
        fit_sim = fit_saturation(taus[ok], var[ok], var_err[ok])
    else:
        nan = float("nan")
        fit_sim = SaturationFit(nan, nan, np.full((2, 2), nan), nan, nan)
    return AnalyticalModelResult(n, float(turn_angle), float(noise), int(steps),
                                 int(realizations), taus, mean, mean_err, var, var_err,
                                 mean_exact, var_exact, mean_paper, var_paper, fit_exact,
                                 fit_sim)
