"""Collective memory of the mean heading in the linear mean-field recursion (NOTES.md §11).

The mean orientation obeys (MeanOrientation, ``mean_field.py``)

    O(t+1) = O(t)/n + g O(t−τ) + σ(t) + ξ(t),       g = (n−1)/n,                       (M)

with white noise ξ of variance q. n = N for the appendix's all-to-all model; for a linearised
flock on a fixed graph in which every particle has n − 1 neighbours, summing the update over the
particles gives (M) *exactly* with that n and q = η²/(3N) (each particle's own noise, averaged),
so (M) with n = n̄ + 1 (n̄ the mean number of neighbours) is the local mean-field model of the
mean heading of the real flock.

What follows exactly from (M) (derivations in NOTES.md §11; tests in ``tests/test_theory_memory.py``):

* Impulse response of the mean heading, R(t) = ∂O(t)/∂ξ(0): h(1) = 1 and
  h(t+1) = h(t)/n + g h(t−τ) (:func:`heading_response`). W(t) = O(t) + g Σ_{j=1..τ} O(t−j) is
  a random walk (W(t+1) = W(t) + σ + ξ), so h(t) → 1/(1 + gτ): a kick is remembered forever,
  reduced by 1 + gτ (:func:`response_limit`). The step response of κ to a bias σ switched on
  at t = 0 is σ h(t): α = ⟨κ⟩/σ = h(∞).
* κ(t) = O(t) − O(t−1) is stationary with impulse response r(t) = h(t) − h(t−1) and
  autocovariance C_κ(ℓ) = q Σ_s r(s) r(s+ℓ) (:func:`curvature_autocovariance_kernel`) — the same
  numbers as the Yule–Walker solution ``mean_field.curvature_autocovariance``.
* The mean heading itself diffuses: D(t) = Var[O(s+t) − O(s)] = Σ_{|k|<t} (t−|k|) C_κ(k)
  (:func:`heading_increment_variance`) → 2 D_r t with D_r = q / (2 (1 + gτ)²)
  (:func:`heading_diffusion`); its memory C_O(t) = ⟨cos(O(s+t) − O(s))⟩ = exp(−D(t)/2)
  (Gaussian) has the memory time 1/D_r = 2(1 + gτ)²/q (:func:`memory_time`).
* Fluctuation–response: R(t) = h(t) and C = q h⋆h hold for every τ (linear Gaussian). The
  proportionality R ∝ −ΔC of κ holds where κ is white or AR(1) — τ = 0 and τ = 1
  (κ(t+1) = −g κ(t) + ξ) — and not for τ ≥ 2 (:func:`fluctuation_response_ratio`); the Einstein form R(t) = ΔD(t)/q holds at τ = 0
  and fails at long times by the factor h(∞) = 1/(1 + gτ) for τ ≥ 1.
"""
from __future__ import annotations

import numpy as np

from ._checks import check_int, check_real

__all__ = ["coupling", "heading_response", "kernel_response", "response_limit", "curvature_response",
           "curvature_autocovariance_kernel", "heading_increment_variance", "heading_diffusion",
           "memory_time", "fluctuation_response_ratio", "simulate_heading"]


def _n(n_eff) -> float:
    return check_real("n_eff", n_eff, 1.0)


def coupling(n_eff: float) -> float:
    """g = (n − 1)/n, the weight of the delayed neighbours in (M)."""
    n = _n(n_eff)
    return (n - 1.0) / n


def heading_response(n_eff: float, delay: int, steps: int) -> np.ndarray:
    """h(t), t = 0..steps: response of O(t) to a unit kick ξ(0) = 1 in (M) (h(0) = 0, h(1) = 1,
    history zero). ``n_eff`` = n of (M) (real ≥ 1), ``delay`` = τ."""
    n, tau = _n(n_eff), check_int("delay", delay, 0)
    steps = check_int("steps", steps, 1)
    g = (n - 1.0) / n
    h = np.zeros(steps + 1)
    h[1] = 1.0
    for t in range(1, steps):
        h[t + 1] = h[t] / n + g * (h[t - tau] if t - tau >= 0 else 0.0)
    return h


def kernel_response(n_eff: float, weights, steps: int) -> np.ndarray:
    """h(t) of O(t+1) = O(t)/n + g Σ_k w_k O(t−k) + ξ(t) (h(0) = 0, h(1) = 1): the response for a
    memory kernel w_k ≥ 0, Σ w_k = 1 shared by every particle — exact in mean field, since the
    sum over particles then closes in O as in (M) — and, as an approximation, for per-particle
    delays distributed as w_k. h(∞) = 1/(1 + g Σ k w_k)."""
    n = _n(n_eff)
    w = np.asarray(weights, dtype=float)
    if w.ndim != 1 or w.size < 1 or np.any(w < 0) or abs(w.sum() - 1.0) > 1e-9:
        raise ValueError("parameter 'weights' must be a 1-D kernel w_k >= 0 that sums to 1")
    steps = check_int("steps", steps, 1)
    g = (n - 1.0) / n
    h = np.zeros(steps + 1)
    h[1] = 1.0
    k = np.arange(w.size)
    for t in range(1, steps):
        lag = t - k
        ok = lag >= 0
        h[t + 1] = h[t] / n + g * float(np.dot(w[ok], h[lag[ok]]))
    return h


def response_limit(n_eff: float, mean_delay: float) -> float:
    """h(∞) = 1/(1 + g τ̄): the fraction of a kick of the mean heading that stays (α of Sec. VI);
    for per-particle delays or a kernel τ̄ is the mean delay (NOTES.md §10)."""
    return 1.0 / (1.0 + coupling(n_eff) * check_real("mean_delay", mean_delay, 0.0))


def curvature_response(n_eff: float, delay: int, steps: int) -> np.ndarray:
    """r(t) = h(t) − h(t−1), t = 0..steps: the impulse response of κ."""
    h = heading_response(n_eff, delay, steps)
    return np.diff(h, prepend=0.0)


def curvature_autocovariance_kernel(n_eff: float, delay: int, noise_variance: float,
                                    max_lag: int, *, terms: int | None = None) -> np.ndarray:
    """C_κ(ℓ) = q Σ_{s≥0} r(s) r(s+ℓ), ℓ = 0..max_lag, summed over ``terms`` lags of r
    (default: until the tail of r is below 1e-13 of its maximum, at most 2·10⁶)."""
    q = check_real("noise_variance", noise_variance, 0.0)
    max_lag = check_int("max_lag", max_lag, 0)
    n, tau = _n(n_eff), check_int("delay", delay, 0)
    if terms is None:
        terms = 256
        while True:
            r = curvature_response(n, tau, terms + max_lag)
            w = max(tau + 1, 64)
            if np.max(np.abs(r[-w:])) < 1e-13 * np.max(np.abs(r)) or terms >= 2_000_000:
                break
            terms *= 2
    else:
        terms = check_int("terms", terms, 1)
        r = curvature_response(n, tau, terms + max_lag)
    return np.array([q * float(np.dot(r[:terms + 1], r[lag:lag + terms + 1]))
                     for lag in range(max_lag + 1)])


def heading_increment_variance(autocovariance) -> np.ndarray:
    """D(t) = Σ_{|k|<t} (t − |k|) C_κ(k), t = 0..len−1, from C_κ(0..L−1): the variance of the
    heading change over t steps."""
    c = np.asarray(autocovariance, dtype=float)
    t = np.arange(c.size)
    out = np.zeros(c.size)
    for k in range(1, c.size):
        out[k] = k * c[0] + 2.0 * float(np.sum((k - t[1:k]) * c[1:k]))
    return out


def heading_diffusion(n_eff: float, delay: float, noise_variance: float) -> float:
    """D_r = q / (2 (1 + g τ̄)²): lim D(t)/(2t) of the mean heading."""
    q = check_real("noise_variance", noise_variance, 0.0)
    return q / (2.0 * (1.0 + coupling(n_eff) * check_real("delay", delay, 0.0)) ** 2)


def memory_time(n_eff: float, delay: float, noise_variance: float) -> float:
    """1/D_r = 2 (1 + g τ̄)² / q: the time over which the mean heading forgets its direction
    (the integral of C_O(t) = exp(−D_r t) at long times)."""
    return 1.0 / heading_diffusion(n_eff, delay, noise_variance)


def fluctuation_response_ratio(n_eff: float, delay: int, max_lag: int) -> np.ndarray:
    """ρ(ℓ) = r(ℓ+1) / [(C_κ(ℓ) − C_κ(ℓ+1)) / q], ℓ = 0..max_lag (NaN where the denominator is below 1e-12 C_κ(0)):
    constant (= 1 + a for an AR(1) of coefficient a) iff R ∝ −ΔC holds lag by lag."""
    c = curvature_autocovariance_kernel(n_eff, delay, 1.0, max_lag + 1)
    r = curvature_response(n_eff, delay, max_lag + 2)
    d = c[:-1] - c[1:]
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(np.abs(d) > 1e-12 * c[0], r[1:max_lag + 2] / d, np.nan)


def simulate_heading(n_eff: float, delay: int, noise_variance: float, steps: int,
                     rng: np.random.Generator, *, burn_in: int = 0) -> np.ndarray:
    """O(t), t = 1..steps, of (M) with Gaussian white noise of variance q (zero history; the
    first ``burn_in`` steps dropped). Python loop: for tests of modest length."""
    n, tau = _n(n_eff), check_int("delay", delay, 0)
    q = check_real("noise_variance", noise_variance, 0.0)
    steps, burn_in = check_int("steps", steps, 1), check_int("burn_in", burn_in, 0)
    total = steps + burn_in
    xi = rng.normal(0.0, np.sqrt(q), total)
    o = np.zeros(total + tau + 1)     # o[k + tau] = O(k), k = -tau..total
    g = (n - 1.0) / n
    for t in range(total):
        k = t + tau
        o[k + 1] = o[k] / n + g * o[k - tau] + xi[t]
    return o[tau + 1 + burn_in:]
