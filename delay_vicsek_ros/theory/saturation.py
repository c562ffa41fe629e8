"""The saturation law of the curvature variance, (Δκ)²(τ) ≈ a τ/(τ + b) (Fig. 6d and Fig. 9).

The paper fits it to its simulations (a = 5.57·10⁻⁵, b = 0.5 in Fig. 6d; a = 0.17, b = 0.93 in
Fig. 9); the exact mean-field variance has the form a (τ + c)/(τ + b′) (``NOTES.md``), which the
fit approximates. One model and one fit, shared by the theory and by the simulation analyses.
"""
from __future__ import annotations

import warnings
from typing import Any, NamedTuple

import numpy as np

from ._checks import ParameterError, check_real_array

__all__ = ["SaturationFit", "saturation_model", "fit_saturation"]


class SaturationFit(NamedTuple):
    """(Δκ)² ≈ a τ/(τ + b): parameters, their covariance (2, 2) and standard errors."""

    a: float
    b: float
    cov: np.ndarray
    a_error: float
    b_error: float


def saturation_model(tau: Any, a: float, b: float) -> np.ndarray:
    """(Δκ)²(τ) = a τ / (τ + b) (τ in steps)."""
    tau = np.asarray(tau, dtype=np.float64)
    return a * tau / (tau + b)


def _vector(name: str, value) -> np.ndarray:
    arr = check_real_array(name, value)
    if arr.ndim != 1:
        raise ParameterError(f"parameter '{name}' must be one-dimensional, got shape {arr.shape}")
    return arr


def fit_saturation(taus: Any, variances: Any, errors: Any = None,
                   p0: tuple[float, float] | None = None) -> SaturationFit:
    """Fit (Δκ)² ≈ a τ/(τ + b) to the curvature variance vs delay (Sec. VI, Fig. 6d).

    Non-linear least squares (``scipy.optimize.curve_fit``, b constrained >= 0); with ``errors``
    (absolute standard errors) the covariance is not rescaled by the residuals. The start point
    defaults to the Lineweaver-Burk line 1/V = 1/a + (b/a)/τ through the points with τ, V > 0.

    Parameters
    ----------
    taus : (K,) delays τ >= 0 (steps). variances : (K,) (Δκ)² at each τ.
    errors : (K,) positive errors of the variances, or None (then K >= 3 is required).

    Bad input raises :class:`~delay_vicsek_ros.params.ParameterError` (a ``ValueError``).
    """
    t = _vector("taus", taus)
    v = _vector("variances", variances)
    if v.shape != t.shape:
        raise ParameterError(f"parameters 'taus' and 'variances' must have the same length, "
                             f"got {t.size} and {v.size}")
    if np.any(t < 0):
        raise ParameterError("parameter 'taus' must be >= 0: valid range [0, inf)")
    e = None
    if errors is not None:
        e = _vector("errors", errors)
        if e.shape != t.shape:
            raise ParameterError(f"parameters 'errors' and 'taus' must have the same length, "
                                 f"got {e.size} and {t.size}")
        if np.any(e <= 0):
            raise ParameterError("parameter 'errors' must all be > 0: valid range (0, inf)")
    need = 2 if e is not None else 3
    if np.count_nonzero(t > 0) < need:
        raise ParameterError(f"fit_saturation needs at least {need} points with tau > 0 to fit "
                             f"a and b{'' if e is not None else ' without errors'}; got "
                             f"{np.count_nonzero(t > 0)}")
    if p0 is None:
        pos = (t > 0) & (v > 0)
        a0, b0 = float(np.max(v)), float(np.median(t[t > 0]))
        if np.count_nonzero(pos) >= 2:
            slope, icpt = np.polyfit(1.0 / t[pos], 1.0 / v[pos], 1)
            if icpt > 0 and slope >= 0:
                a0, b0 = 1.0 / icpt, slope / icpt
        p0 = (a0, max(b0, 1e-6))
    from scipy import optimize   # imported here: scipy costs ~1 s of start-up (analyzer node)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optimize.OptimizeWarning)
        try:
            popt, pcov = optimize.curve_fit(
                saturation_model, t, v, p0=p0, sigma=e, absolute_sigma=e is not None,
                bounds=([-np.inf, 0.0], [np.inf, np.inf]), max_nfev=10_000)
        except RuntimeError as exc:
            raise ParameterError(f"fit_saturation did not converge: {exc}") from None
    a, b = float(popt[0]), float(popt[1])
    perr = np.sqrt(np.clip(np.diag(pcov), 0, np.inf))
    return SaturationFit(a, b, np.asarray(pcov, dtype=np.float64), float(perr[0]),
                         float(perr[1]))
