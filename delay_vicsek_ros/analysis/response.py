"""Linear response of the flock to biased leaders (Sec. VI, Fig. 6).

κ(t) = Φ̄(t−1) × Φ̄(t) (Eq. 16, z-component of the cross product of consecutive mean headings;
dimensionless, ≈ the mean turning angle per step in rad) comes from
``delay_vicsek_ros.observables.curvature``: for mean headings recorded at steps 0..T−1 it returns
(T−1,) values, ``kappa[k]`` being κ at step k+1 — the default ``steps`` of
:func:`curvature_stats` follows that convention.

* :func:`curvature_stats` — ⟨κ⟩ and (Δκ)² = ⟨κ²⟩ − ⟨κ⟩² after the transient t_I.
* :func:`response_slope` — α in ⟨κ⟩ = α σ (σ = φ N_L / N), weighted least squares through 0.
* :func:`gaussian_fit` — P(κ) at σ = 0 with its Gaussian fit and normality tests (Fig. 6a).
* :func:`antithetic_response` — the response to a perturbation ±ε from paired runs.

The fit (Δκ)² ≈ a τ / (τ + b) of Fig. 6d (the paper finds a = 5.57·10⁻⁵, b = 0.5) is the
theory's: :func:`delay_vicsek_ros.theory.saturation.fit_saturation`.
"""
from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from ._checks import AnalysisError, as_float_array, check_int, check_real
from .timeseries import batch_means_error

__all__ = [
    "CurvatureStats", "ResponseSlope", "GaussianFit", "curvature_stats", "response_slope",
    "gaussian_fit",
    "antithetic_response",
]


class CurvatureStats(NamedTuple):
    """Steady-state statistics of κ (Sec. VI).

    ``mean`` ⟨κ⟩ and ``var`` (Δκ)²: the average over runs of each run's time average (population
    variance about the run's own mean). ``n``: samples used per run. ``mean_error`` /
    ``var_error``: standard errors of ``mean`` / ``var`` — from the spread of the R run values,
    std(ddof=1)/√R, for R ≥ 2 runs; from batch means (``n_batches``) for one run. The paper's error
    bars ("standard deviations of these averages computed from 10 independent realizations") are
    ``run_means.std(ddof=1)`` = ``mean_error · √R``. ``run_means``, ``run_vars``: (R,) per run.
    """

    mean: float
    var: float
    n: int
    mean_error: float
    var_error: float
    run_means: np.ndarray
    run_vars: np.ndarray


class ResponseSlope(NamedTuple):
    """α of ⟨κ⟩ = α σ with its standard error, the reduced χ² and the number of points used."""

    alpha: float
    alpha_error: float
    chi2_reduced: float
    n_points: int


class GaussianFit(NamedTuple):
    """Histogram of samples with its maximum-likelihood normal fit.

    ``mean``, ``std``: ML estimates (std with ddof = 0). ``bin_edges`` (B+1,), ``bin_centers``
    (B,), ``density`` (B,) normalised histogram (integrates to 1), ``fitted`` (B,) normal pdf at
    the bin centres. ``ks_statistic``: sup |F_emp − F_normal(mean, std)| (Kolmogorov-Smirnov
    distance to the fitted normal; ~0.9/√n for Gaussian data). ``pvalue``: D'Agostino-Pearson
    K² normality test (skewness + kurtosis; small p rejects a Gaussian). ``n``: sample count.
    """

    mean: float
    std: float
    bin_edges: np.ndarray
    bin_centers: np.ndarray
    density: np.ndarray
    fitted: np.ndarray
    ks_statistic: float
    pvalue: float
    n: int


# --------------------------------------------------------------------------- ⟨κ⟩, (Δκ)²
def curvature_stats(kappa: Any, transient: float = 0, steps: Any = None, *,
                    n_batches: int = 10) -> CurvatureStats:
    """⟨κ⟩ and (Δκ)² of the steady state after the transient (Sec. VI, Eq. 16, Fig. 6b,c).

    Parameters
    ----------
    kappa : (T,) one run or (R, T) R independent runs of κ(t) (dimensionless).
    transient : t_I in steps; samples with ``steps >= transient`` are kept (the paper: t_I = 10^4,
        then t = 2·10^4 steps of averaging).
    steps : (T,) step of each sample; default ``arange(1, T+1)`` (κ needs Φ̄(t−1), so the first
        value of :func:`observables.curvature` applied to steps 0..T belongs to step 1).
    n_batches : batch count for the error bars of a single run (needs >= 2 samples per batch).
    """
    k = as_float_array("kappa", kappa, ndim=(1, 2))
    k2 = k[None, :] if k.ndim == 1 else k
    n_t = k2.shape[1]
    if steps is None:
        t = np.arange(1, n_t + 1, dtype=np.float64)
    else:
        t = as_float_array("steps", steps, ndim=1)
        if t.shape[0] != n_t:
            raise AnalysisError(f"steps has {t.shape[0]} entries but kappa has {n_t} samples "
                                "per run")
    transient = check_real("transient", transient)
    keep = t >= transient
    n = int(np.count_nonzero(keep))
    if n < 2:
        raise AnalysisError(f"only {n} sample(s) of kappa lie at or after the transient "
                            f"t_I = {transient:g} (last step {t[-1]:g}); need at least 2")
    x = k2[:, keep]
    run_means = x.mean(axis=1)
    run_vars = x.var(axis=1)
    r = x.shape[0]
    if r >= 2:
        mean_err = float(run_means.std(ddof=1) / math.sqrt(r))
        var_err = float(run_vars.std(ddof=1) / math.sqrt(r))
    else:
        nb = check_int("n_batches", n_batches, 2)
        if n < 2 * nb:
            mean_err = var_err = math.nan
        else:
            mean_err = batch_means_error(x[0], nb).error
            dev2 = (x[0] - run_means[0]) ** 2
            var_err = batch_means_error(dev2, nb).error
    return CurvatureStats(float(run_means.mean()), float(run_vars.mean()), n, mean_err, var_err,
                          run_means, run_vars)


# --------------------------------------------------------------------------- α
def response_slope(sigmas: Any, mean_kappas: Any, errors: Any = None,
                   linear_max_sigma: float | None = None) -> ResponseSlope:
    """Response slope α of ⟨κ⟩ = α σ (Sec. VI, Fig. 6b; the paper: α ≈ 1/(1+τ) for σ τ ≪ 1).

    Weighted least squares through the origin: α = Σ w σ ⟨κ⟩ / Σ w σ², w = 1/err².
    With ``errors`` the standard error is 1/√(Σ w σ²) (errors taken as absolute) and
    ``chi2_reduced`` = Σ w (⟨κ⟩ − ασ)² / (n − 1) tests the linear law; without, w = 1 and the
    error follows from the residual scatter (``chi2_reduced`` is then ``nan``).

    Parameters
    ----------
    sigmas : (K,) bias strengths σ = φ N_L / N (rad). mean_kappas : (K,) ⟨κ⟩ at each σ.
    errors : (K,) positive standard errors of ⟨κ⟩, or None.
    linear_max_sigma : use only points with |σ| <= this (the linear-response regime).
    """
    s = as_float_array("sigmas", sigmas, ndim=1)
    y = as_float_array("mean_kappas", mean_kappas, ndim=1)
    if y.shape != s.shape:
        raise AnalysisError(f"mean_kappas has shape {y.shape} but sigmas has {s.shape}")
    if errors is not None:
        e = as_float_array("errors", errors, ndim=1)
        if e.shape != s.shape:
            raise AnalysisError(f"errors has shape {e.shape} but sigmas has {s.shape}")
        if np.any(e <= 0):
            raise AnalysisError("errors must all be > 0")
    else:
        e = None
    keep = np.ones(s.shape, dtype=bool)
    if linear_max_sigma is not None:
        lim = check_real("linear_max_sigma", linear_max_sigma, 0.0, low_open=True)
        keep = np.abs(s) <= lim
    s, y = s[keep], y[keep]
    w = np.ones_like(s) if e is None else 1.0 / e[keep] ** 2
    sxx = float(np.sum(w * s * s))
    if sxx == 0.0:
        raise AnalysisError("response_slope needs at least one point with sigma != 0"
                            + ("" if linear_max_sigma is None
                               else f" and |sigma| <= linear_max_sigma = {linear_max_sigma:g}"))
    alpha = float(np.sum(w * s * y) / sxx)
    n = s.shape[0]
    resid = y - alpha * s
    if e is not None:
        err = 1.0 / math.sqrt(sxx)
        chi2 = float(np.sum(w * resid ** 2) / (n - 1)) if n > 1 else math.nan
    else:
        err = math.sqrt(float(np.sum(resid ** 2)) / (n - 1) / sxx) if n > 1 else math.nan
        chi2 = math.nan
    return ResponseSlope(alpha, err, chi2, n)


# --------------------------------------------------------------------------- P(κ)
def gaussian_fit(samples: Any, bins: Any = "auto") -> GaussianFit:
    """P(κ) as a density histogram with its Gaussian fit (Sec. VI, Fig. 6a: Gaussian at σ = 0).

    Parameters
    ----------
    samples : κ values, any shape (flattened); at least 20 finite values with a non-zero spread.
    bins : anything ``numpy.histogram`` accepts (count, edges or a rule name; default "auto").

    A test for "Gaussian": ``pvalue`` (D'Agostino-Pearson) not small and ``ks_statistic`` of the
    order of 1/√n. Uniform or bimodal samples give a tiny p-value and a KS distance that does
    not shrink with n. Both tests assume independent samples: a long, time-correlated κ(t)
    series (and the paper's 10 × 2·10^4 values) makes the K² test reject on tiny deviations, so
    thin it to roughly one value per correlation time (or judge by ``ks_statistic``) first.
    """
    x = as_float_array("samples", samples, min_size=20).ravel()
    mean, std = float(x.mean()), float(x.std())
    if not std > 0:
        raise AnalysisError("samples have zero spread: cannot fit a Gaussian")
    try:
        density, edges = np.histogram(x, bins=bins, density=True)
    except (TypeError, ValueError) as exc:
        raise AnalysisError(f"bins = {bins!r} is not valid for numpy.histogram: {exc}") from None
    centers = 0.5 * (edges[1:] + edges[:-1])
    from scipy import stats

    fitted = stats.norm.pdf(centers, mean, std)
    ks = float(stats.kstest(x, "norm", args=(mean, std)).statistic)
    pvalue = float(stats.normaltest(x).pvalue)
    return GaussianFit(mean, std, edges, centers, density, fitted, ks, pvalue, x.shape[0])


def antithetic_response(plus: Any, minus: Any, amplitude: float) -> tuple[np.ndarray, np.ndarray]:
    """Linear response from paired runs perturbed by +ε and −ε with the same seed:
    R(t) = ⟨x₊(t) − x₋(t)⟩ / (2ε) over the R pairs, and its standard error over pairs.

    The pairs share their noise (common random numbers), so in a linear system the noise cancels
    exactly and even one pair gives R(t) exactly; the even (ε²) nonlinear part cancels too. For a
    bias switched on at t = 0 (a step of the drive), R is the step response; of the curvature κ
    (the increment of the mean heading) it is the impulse response of the mean heading angle.
    ``plus``, ``minus``: (R, T) or (T,). Errors are NaN for one pair.
    """
    a = as_float_array("plus", plus, ndim=(1, 2))
    b = as_float_array("minus", minus, ndim=(1, 2))
    if a.shape != b.shape:
        raise AnalysisError(f"plus and minus must have one shape, got {a.shape} and {b.shape}")
    eps = check_real("amplitude", amplitude)
    if eps == 0:
        raise AnalysisError("amplitude must be nonzero")
    d = (a - b) / (2.0 * eps)
    d = d[None, :] if d.ndim == 1 else d
    err = (d.std(axis=0, ddof=1) / math.sqrt(d.shape[0]) if d.shape[0] > 1
           else np.full(d.shape[1], math.nan))
    return d.mean(axis=0), err
