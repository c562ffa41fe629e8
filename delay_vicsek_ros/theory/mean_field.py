"""Exactly solvable mean-field model of the delay Vicsek flock (paper, Appendix, Eqs. A1-A2):
its closed forms.

A leader (orientation θ_L) and the mean orientation θ_0 of the other N − 1 flock members obey

    θ_L(t+1) = [θ_L(t) + (N−1) θ_0(t−τ)] / N + φ + ξ_L(t),                       (A1)
    θ_0(t+1) = [θ_0(t) + (N−2) θ_0(t−τ) + θ_L(t−τ)] / N + ξ_0(t),               (A2)

with ξ_L, ξ_0 independent, uniform on [−η, η], white in time, and zero history (θ = 0 for t ≤ 0).
The observable is the curvature κ(t) = O(t) − O(t−1) of the mean orientation
O = [θ_L + (N−1) θ_0] / N.

Names ↔ paper symbols: ``n_particles`` = N, ``delay`` = τ (integer, in time steps),
``turn_angle`` = φ (rad per step, the leader's bias), ``noise`` = η (rad), σ = φ/N.

What holds exactly (derivations in ``NOTES.md``; every statement is checked by
``tests/test_theory.py``):

* (A1)+(A2) imply the paper's reduced equation (MeanOrientation)
  O(t+1) = [O(t) + (N−1) O(t−τ)]/N + σ + ξ̂(t), ξ̂ = [ξ_L + (N−1) ξ_0]/N, exactly, with
  ⟨ξ̂²⟩ = (N²−2N+2) η²/(3N²) (:func:`mean_orientation_equation`).
* Differencing gives an AR(τ) process for κ:
  κ(t+1) + g [κ(t) + … + κ(t−τ+1)] = σ + ξ̂(t), g = (N−1)/N, which is stationary for every N ≥ 2.
* ⟨κ⟩ = σ / (1 + τ (N−1)/N) = φ / (N + τ (N−1))  (:func:`curvature_mean`).
  The paper prints σ / ((N−1)/N + τ); that is wrong unless τ = 1 (at τ = 0 it gives σ N/(N−1),
  while κ = σ + ξ̂ exactly). The paper's M_∞ has the weights of its left eigenvector swapped.
* Var κ = ⟨ξ̂²⟩ · N (1 + τ (N−1)) / (N + τ (N−1))  (:func:`curvature_variance`), from the
  Yule-Walker equations: all autocovariances at lags 1..τ are equal.
  The paper's R = M_∞ᵀM_∞ + 2S − M_∞ᵀS − SM_∞ does not give this under either reading of its
  divergent S (:func:`paper_curvature_variance`); with M in place of M_∞ in the two cross
  terms, R = M_∞ᵀM_∞ + 2S − MᵀS − SM (as a limit of partial sums) is correct
  (:func:`variance_r_matrix`, :func:`curvature_variance_matrix_form`).

The model is iterated (Monte Carlo) in :mod:`.mean_field_simulation`; the a τ/(τ+b) fit of the
variance lives in :mod:`.saturation`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

import numpy as np
import scipy.linalg

from ._checks import (ParameterError, check_delay, check_int, check_n_particles, check_noise,
                      check_turn_angle)

__all__ = [
    "noise_variance", "curvature_mean", "curvature_variance", "curvature_autocovariance",
    "paper_curvature_mean", "paper_curvature_variance", "transition_matrix", "stationary_matrix",
    "paper_stationary_matrix", "variance_r_matrix", "paper_r_matrix",
    "curvature_variance_matrix_form", "relaxation_time", "default_burn_in",
    "ReducedEquation", "mean_orientation_equation",
]


# ----------------------------------------------------------------------------- closed forms
def noise_variance(n_particles: int, noise: float) -> float:
    """Variance of the reduced noise ξ̂ = [ξ_L + (N−1) ξ_0]/N: ⟨ξ̂²⟩ = (N²−2N+2) η² / (3N²)."""
    n, eta = check_n_particles(n_particles), check_noise(noise)
    return (n * n - 2 * n + 2) * eta * eta / (3.0 * n * n)


def curvature_mean(n_particles: int, delay: int, turn_angle: float) -> float:
    """Exact stationary mean ⟨κ⟩ = σ / (1 + τ (N−1)/N) = φ / (N + τ (N−1)), σ = φ/N.

    Derivation: W(t) = O(t) + g Σ_{j=1..τ} O(t−j) (g = (N−1)/N, the left eigenvector of M for
    eigenvalue 1) obeys W(t+1) = W(t) + σ + ξ̂(t), so ⟨κ⟩ (1 + g τ) = σ.
    """
    n, tau, phi = check_n_particles(n_particles), check_delay(delay), check_turn_angle(turn_angle)
    return phi / (n + tau * (n - 1))


def curvature_variance(n_particles: int, delay: int, noise: float) -> float:
    """Exact stationary variance Var κ = ⟨ξ̂²⟩ · N (1 + τ (N−1)) / (N + τ (N−1)).

    Equivalently (N²−2N+2) η² / (3N) · (1 + τ(N−1)) / (N + τ(N−1)). At τ = 0 it is ⟨ξ̂²⟩
    (κ = σ + ξ̂ is white); for large N it approaches ⟨ξ̂²⟩ N τ/(τ+1) (grows ∝ N for τ ≥ 1).
    As a function of τ it is a (τ + c)/(τ + b) with a = N⟨ξ̂²⟩, b = N/(N−1), c = 1/(N−1).
    """
    n, tau = check_n_particles(n_particles), check_delay(delay)
    q = noise_variance(n, noise)
    return q * n * (1 + tau * (n - 1)) / (n + tau * (n - 1))


def curvature_autocovariance(n_particles: int, delay: int, noise: float,
                             max_lag: int) -> np.ndarray:
    """Exact stationary autocovariances γ_k = Cov[κ(t), κ(t+k)], k = 0..max_lag; (max_lag+1,).

    γ_1 = … = γ_τ = −g γ_0 / (1 + g (τ−1)) (g = (N−1)/N), and for k ≥ τ
    γ_{k+1} = γ_k / N + g γ_{k−τ} (the deterministic O dynamics). For τ = 0, γ_k = 0 for k ≥ 1.
    """
    n, tau = check_n_particles(n_particles), check_delay(delay)
    max_lag = check_int("max_lag", max_lag, 0)
    g = (n - 1) / n
    gam = np.zeros(max(max_lag, tau) + 1)
    gam[0] = curvature_variance(n, tau, noise)
    if tau > 0:
        gam[1:tau + 1] = -g * gam[0] / (1 + g * (tau - 1))
        for k in range(tau, max_lag):
            gam[k + 1] = gam[k] / n + g * gam[k - tau]
    return gam[:max_lag + 1].copy()


def paper_curvature_mean(n_particles: int, delay: int, turn_angle: float) -> float:
    """The paper's Eq. (anal) as printed: ⟨κ⟩ = σ / ((N−1)/N + τ). Wrong unless τ = 1; kept to
    compare (see :func:`curvature_mean`)."""
    n, tau, phi = check_n_particles(n_particles), check_delay(delay), check_turn_angle(turn_angle)
    return (phi / n) / ((n - 1) / n + tau)


# -------------------------------------------------------------------------- matrix forms
def transition_matrix(n_particles: int, delay: int) -> np.ndarray:
    """The paper's (τ+1)×(τ+1) matrix M of O(t+1) = M O(t) + σ + ξ̂ (O(t) = (O(t),…,O(t−τ))).

    M_11 = 1/N, M_1,τ+1 = (N−1)/N, M_{i+1,i} = 1 (for τ = 0 both entries add up: M = [[1]]).
    """
    n, tau = check_n_particles(n_particles), check_delay(delay)
    m = np.zeros((tau + 1, tau + 1))
    m[0, 0] += 1.0 / n
    m[0, tau] += (n - 1) / n
    for i in range(tau):
        m[i + 1, i] = 1.0
    return m


def stationary_matrix(n_particles: int, delay: int) -> np.ndarray:
    """M_∞ = lim M^t = 1 uᵀ / (uᵀ 1), with the left eigenvector u = (1, g, …, g), g = (N−1)/N.

    So the first column is c = 1/(1 + τ (N−1)/N) and all other entries are c (N−1)/N.
    """
    n, tau = check_n_particles(n_particles), check_delay(delay)
    u = np.full(tau + 1, (n - 1) / n)
    u[0] = 1.0
    return np.outer(np.ones(tau + 1), u) / u.sum()


def paper_stationary_matrix(n_particles: int, delay: int) -> np.ndarray:
    """M_∞ as printed in the paper: first column c (N−1)/N, other entries c, c = 1/((N−1)/N + τ).
    Not the limit of M^t for τ ≠ 1 (the weights are swapped); kept to compare."""
    n, tau = check_n_particles(n_particles), check_delay(delay)
    c = 1.0 / ((n - 1) / n + tau)
    m = np.full((tau + 1, tau + 1), c)
    m[:, 0] = c * (n - 1) / n
    return m


def _projected_sums(n: int, tau: int):
    """M, M_∞, E_0 = I − M_∞, S' = Σ_i E_iᵀE_i (E_i = M^i − M_∞), Z = Σ_i E_i."""
    m = transition_matrix(n, tau)
    minf = stationary_matrix(n, tau)
    eye = np.eye(tau + 1)
    e0 = eye - minf
    a = m - minf                       # spectral radius < 1; E_i = A^i E_0
    x = scipy.linalg.solve_discrete_lyapunov(a.T, eye)   # X = Aᵀ X A + I = Σ (A^i)ᵀ A^i
    s_reg = e0.T @ x @ e0
    z = np.linalg.solve(eye - a, e0)
    return m, minf, e0, s_reg, z


def variance_r_matrix(n_particles: int, delay: int, *, terms: int | None = None) -> np.ndarray:
    """Correct R with (τ+1) Var κ = ⟨ξ̂²⟩ R_11: R = Σ_{i≥0} D_iᵀ D_i, D_0 = I, D_i = M^i − M^{i−1}.

    This is the paper's expression with M_∞ replaced by M in the two cross terms,
    R = M_∞ᵀM_∞ + 2S − MᵀS − SM, read as the limit of partial sums S_K = Σ_{i<K} (M^i)ᵀM^i (S
    itself diverges; exactly, Σ_{i=1..K} D_iᵀD_i = 2S_K − MᵀS_K − S_K M + (M^K)ᵀM^K − I).
    ``terms = K`` evaluates those partial sums literally; by default the closed matrix form
    R = I − E_0ᵀE_0 + 2S' − MᵀS' − S'M is used, with E_i = M^i − M_∞ and the convergent
    S' = Σ_i E_iᵀ E_i from a discrete Lyapunov equation.
    """
    n, tau = check_n_particles(n_particles), check_delay(delay)
    m, minf, e0, s_reg, _ = _projected_sums(n, tau)
    if terms is None:
        return np.eye(tau + 1) - e0.T @ e0 + 2 * s_reg - m.T @ s_reg - s_reg @ m
    terms = check_int("terms", terms, 1)
    s, p = np.zeros_like(m), np.eye(tau + 1)
    for _ in range(terms):
        s += p.T @ p
        p = p @ m
    return minf.T @ minf + 2 * s - m.T @ s - s @ m


def curvature_variance_matrix_form(n_particles: int, delay: int, noise: float) -> float:
    """Var κ = ⟨ξ̂²⟩ R_11 / (τ+1) with the correct R of :func:`variance_r_matrix` (the paper's
    route, repaired). Equals :func:`curvature_variance`."""
    n, tau = check_n_particles(n_particles), check_delay(delay)
    return noise_variance(n, noise) * variance_r_matrix(n, tau)[0, 0] / (tau + 1)


def paper_r_matrix(n_particles: int, delay: int, *, reading: str = "limit",
                   terms: int | None = None) -> np.ndarray:
    """The paper's R = M_∞ᵀM_∞ + 2S − M_∞ᵀS − S M_∞, S = Σ_i (M^i)ᵀ M^i, under a reading.

    S itself diverges (M^i → M_∞ ≠ 0). ``reading``:

    * ``"limit"``: the printed combination summed term by term, which converges because the
      divergent parts cancel: R = M_∞ᵀM_∞ + 2S' + ZᵀM_∞ + M_∞ᵀZ (S' = Σ E_iᵀE_i, Z = Σ E_i).
      With ``terms = K`` the first K terms are summed literally instead (→ the limit as K → ∞).
    * ``"regularised"``: S replaced by S' = Σ (M^i − M_∞)ᵀ(M^i − M_∞): R = M_∞ᵀM_∞ + 2S'.
    """
    n, tau = check_n_particles(n_particles), check_delay(delay)
    if reading not in ("limit", "regularised"):
        raise ParameterError(
            f"parameter 'reading' = {reading!r} is not valid: expected 'limit' or 'regularised'")
    m, minf, _, s_reg, z = _projected_sums(n, tau)
    if reading == "regularised":
        return minf.T @ minf + 2 * s_reg
    if terms is None:
        return minf.T @ minf + 2 * s_reg + z.T @ minf + minf.T @ z
    terms = check_int("terms", terms, 1)
    s = np.zeros_like(m)
    p = np.eye(tau + 1)
    for _ in range(terms):
        s += p.T @ p
        p = p @ m
    return minf.T @ minf + 2 * s - minf.T @ s - s @ minf


def paper_curvature_variance(n_particles: int, delay: int, noise: float, *,
                             reading: str = "limit", terms: int | None = None) -> float:
    """The paper's (Δκ)² = (N²−2N+2)/N² · η²/(3(τ+1)) · R_11 with R of :func:`paper_r_matrix`.
    Wrong for τ ≥ 1 under both readings (see NOTES.md); kept to compare."""
    n, tau = check_n_particles(n_particles), check_delay(delay)
    r = paper_r_matrix(n, tau, reading=reading, terms=terms)
    return noise_variance(n, noise) * r[0, 0] / (tau + 1)


def relaxation_time(n_particles: int, delay: int) -> float:
    """Slowest relaxation time −1/ln ρ (steps) of κ, ρ = largest |eigenvalue| of M other than 1.

    For large N it grows like N (τ+1) / (1 − cos(2π/(τ+1))) (≈ 4.7·10⁵ steps at N = 1000,
    τ = 20). Zero for τ = 0 (κ is white).
    """
    n, tau = check_n_particles(n_particles), check_delay(delay)
    if tau == 0:
        return 0.0
    g = (n - 1) / n
    comp = np.zeros((tau, tau))            # companion matrix of the AR(τ) process of κ
    comp[0, :] = -g
    comp[np.arange(1, tau), np.arange(tau - 1)] = 1.0
    rho = float(np.max(np.abs(np.linalg.eigvals(comp))))
    return -1.0 / math.log(rho)


def default_burn_in(n_particles: int, delay: int) -> int:
    """Steps discarded before statistics: 10 relaxation times + τ + 1 (initial bias of the
    variance ≲ e^(−20))."""
    n, tau = check_n_particles(n_particles), check_delay(delay)
    return int(math.ceil(10.0 * relaxation_time(n, tau))) + tau + 1


# -------------------------------------------------------------------- reduced equation
@dataclass(frozen=True)
class ReducedEquation:
    """O(t+1) written in terms of (A1)-(A2) with exact rational coefficients.

    ``closes``: the θ_L, θ_0 dependence enters only through O(t) and O(t−τ). Then
    O(t+1) = coef_now O(t) + coef_delayed O(t−τ) + drift φ + w_L ξ_L + w_0 ξ_0, and
    ⟨ξ̂²⟩ = noise_variance · η²/3. ``matches_paper``: every coefficient equals the paper's
    (1/N, (N−1)/N, σ = φ/N, (N²−2N+2)/N²).
    """

    n_particles: int
    closes: bool
    coef_now: Fraction
    coef_delayed: Fraction
    drift: Fraction
    noise_weights: tuple[Fraction, Fraction]
    noise_variance: Fraction
    matches_paper: bool


def mean_orientation_equation(n_particles: int) -> ReducedEquation:
    """Derive the equation of O(t+1) from (A1)-(A2) in exact arithmetic (Fractions).

    Basis: (θ_L(t), θ_0(t), θ_L(t−τ), θ_0(t−τ), φ, ξ_L, ξ_0). O(t+1) = A1/N + (N−1)/N · A2.
    """
    n = check_n_particles(n_particles)
    f = Fraction
    a1 = [f(1, n), f(0), f(0), f(n - 1, n), f(1), f(1), f(0)]
    a2 = [f(0), f(1, n), f(1, n), f(n - 2, n), f(0), f(0), f(1)]
    c = [x / n + y * f(n - 1, n) for x, y in zip(a1, a2)]
    closes = c[1] == c[0] * (n - 1) and c[3] == c[2] * (n - 1)
    coef_now, coef_delayed = c[0] * n, c[2] * n
    var = c[5] ** 2 + c[6] ** 2             # in units of η²/3 (independent uniform noises)
    matches = (closes and coef_now == f(1, n) and coef_delayed == f(n - 1, n)
               and c[4] == f(1, n) and var == f(n * n - 2 * n + 2, n * n))
    return ReducedEquation(n, closes, coef_now, coef_delayed, c[4], (c[5], c[6]), var, matches)
