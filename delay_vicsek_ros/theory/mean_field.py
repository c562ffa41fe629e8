"""Exactly solvable mean-field model of the delay Vicsek flock (paper, Appendix, Eqs. A1-A2).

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
"""
from __future__ import annotations

import math
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from fractions import Fraction
from typing import Callable

import numba
import numpy as np
import scipy.linalg

from ..analysis.response import saturation_model  # the one definition, shared with the fits
from scipy.optimize import curve_fit

from ._checks import (ParameterError, check_generator, check_int, check_real,
                      check_real_array)

__all__ = [
    "noise_variance", "curvature_mean", "curvature_variance", "curvature_autocovariance",
    "paper_curvature_mean", "paper_curvature_variance", "transition_matrix", "stationary_matrix",
    "paper_stationary_matrix", "variance_r_matrix", "paper_r_matrix",
    "curvature_variance_matrix_form", "relaxation_time", "default_burn_in",
    "ReducedEquation", "mean_orientation_equation", "mean_field_curvature_from_noise",
    "simulate_mean_field", "simulate_mean_orientation", "CurvatureStatistics",
    "curvature_statistics", "fit_saturation", "saturation_model",
]

_CHUNK = 1 << 16          # time steps per kernel call (noise is drawn per chunk)
_PI_TEXT = "pi"


# ---------------------------------------------------------------------------------- checks
def _n(n_particles) -> int:
    return check_int("n_particles", n_particles, 2)


def _tau(delay) -> int:
    return check_int("delay", delay, 0)


def _eta(noise) -> float:
    return check_real("noise", noise, 0.0, math.pi, high_text=_PI_TEXT)


def _phi(turn_angle) -> float:
    return check_real("turn_angle", turn_angle, -math.pi, math.pi, low_text="-pi",
                      high_text=_PI_TEXT)


# ----------------------------------------------------------------------------- closed forms
def noise_variance(n_particles: int, noise: float) -> float:
    """Variance of the reduced noise ξ̂ = [ξ_L + (N−1) ξ_0]/N: ⟨ξ̂²⟩ = (N²−2N+2) η² / (3N²)."""
    n, eta = _n(n_particles), _eta(noise)
    return (n * n - 2 * n + 2) * eta * eta / (3.0 * n * n)


def curvature_mean(n_particles: int, delay: int, turn_angle: float) -> float:
    """Exact stationary mean ⟨κ⟩ = σ / (1 + τ (N−1)/N) = φ / (N + τ (N−1)), σ = φ/N.

    Derivation: W(t) = O(t) + g Σ_{j=1..τ} O(t−j) (g = (N−1)/N, the left eigenvector of M for
    eigenvalue 1) obeys W(t+1) = W(t) + σ + ξ̂(t), so ⟨κ⟩ (1 + g τ) = σ.
    """
    n, tau, phi = _n(n_particles), _tau(delay), _phi(turn_angle)
    return phi / (n + tau * (n - 1))


def curvature_variance(n_particles: int, delay: int, noise: float) -> float:
    """Exact stationary variance Var κ = ⟨ξ̂²⟩ · N (1 + τ (N−1)) / (N + τ (N−1)).

    Equivalently (N²−2N+2) η² / (3N) · (1 + τ(N−1)) / (N + τ(N−1)). At τ = 0 it is ⟨ξ̂²⟩
    (κ = σ + ξ̂ is white); for large N it approaches ⟨ξ̂²⟩ N τ/(τ+1) (grows ∝ N for τ ≥ 1).
    As a function of τ it is a (τ + c)/(τ + b) with a = N⟨ξ̂²⟩, b = N/(N−1), c = 1/(N−1).
    """
    n, tau = _n(n_particles), _tau(delay)
    q = noise_variance(n, noise)
    return q * n * (1 + tau * (n - 1)) / (n + tau * (n - 1))


def curvature_autocovariance(n_particles: int, delay: int, noise: float,
                             max_lag: int) -> np.ndarray:
    """Exact stationary autocovariances γ_k = Cov[κ(t), κ(t+k)], k = 0..max_lag; (max_lag+1,).

    γ_1 = … = γ_τ = −g γ_0 / (1 + g (τ−1)) (g = (N−1)/N), and for k ≥ τ
    γ_{k+1} = γ_k / N + g γ_{k−τ} (the deterministic O dynamics). For τ = 0, γ_k = 0 for k ≥ 1.
    """
    n, tau = _n(n_particles), _tau(delay)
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
    n, tau, phi = _n(n_particles), _tau(delay), _phi(turn_angle)
    return (phi / n) / ((n - 1) / n + tau)


# -------------------------------------------------------------------------- matrix forms
def transition_matrix(n_particles: int, delay: int) -> np.ndarray:
    """The paper's (τ+1)×(τ+1) matrix M of O(t+1) = M O(t) + σ + ξ̂ (O(t) = (O(t),…,O(t−τ))).

    M_11 = 1/N, M_1,τ+1 = (N−1)/N, M_{i+1,i} = 1 (for τ = 0 both entries add up: M = [[1]]).
    """
    n, tau = _n(n_particles), _tau(delay)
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
    n, tau = _n(n_particles), _tau(delay)
    u = np.full(tau + 1, (n - 1) / n)
    u[0] = 1.0
    return np.outer(np.ones(tau + 1), u) / u.sum()


def paper_stationary_matrix(n_particles: int, delay: int) -> np.ndarray:
    """M_∞ as printed in the paper: first column c (N−1)/N, other entries c, c = 1/((N−1)/N + τ).
    Not the limit of M^t for τ ≠ 1 (the weights are swapped); kept to compare."""
    n, tau = _n(n_particles), _tau(delay)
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
    n, tau = _n(n_particles), _tau(delay)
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
    n, tau = _n(n_particles), _tau(delay)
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
    n, tau = _n(n_particles), _tau(delay)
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
    n, tau = _n(n_particles), _tau(delay)
    r = paper_r_matrix(n, tau, reading=reading, terms=terms)
    return noise_variance(n, noise) * r[0, 0] / (tau + 1)


def relaxation_time(n_particles: int, delay: int) -> float:
    """Slowest relaxation time −1/ln ρ (steps) of κ, ρ = largest |eigenvalue| of M other than 1.

    For large N it grows like N (τ+1) / (1 − cos(2π/(τ+1))) (≈ 4.7·10⁵ steps at N = 1000,
    τ = 20). Zero for τ = 0 (κ is white).
    """
    n, tau = _n(n_particles), _tau(delay)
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
    n, tau = _n(n_particles), _tau(delay)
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
    n = _n(n_particles)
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


# ---------------------------------------------------------------------------- kernels
@numba.njit(cache=True, nogil=True)
def _full_chunk(tl, t0, pos, o_prev, n, phi, u, offset, scale, out):
    """Iterate (A1)-(A2) over len(u) steps with noise ξ = offset + scale·u (u: (L, 2) columns
    leader, flock). tl, t0: ring buffers (τ+1,); slot pos holds time t, slot pos+1 (mod τ+1)
    holds t−τ and is overwritten by t+1. Writes κ into out."""
    m = tl.shape[0]
    inv = 1.0 / n
    l_now = tl[pos]
    z_now = t0[pos]
    for s in range(u.shape[0]):
        old = pos + 1
        if old == m:
            old = 0
        l_new = (l_now + (n - 1.0) * t0[old]) * inv + phi + (offset + scale * u[s, 0])
        z_new = (z_now + (n - 2.0) * t0[old] + tl[old]) * inv + (offset + scale * u[s, 1])
        tl[old] = l_new
        t0[old] = z_new
        pos = old
        l_now = l_new
        z_now = z_new
        o = (l_new + (n - 1.0) * z_new) * inv
        out[s] = o - o_prev
        o_prev = o
    return pos, o_prev


@numba.njit(cache=True, nogil=True)
def _reduced_chunk(ob, pos, n, phi, u, offset, scale, out):
    """Iterate the reduced Eq. (MeanOrientation) with ξ̂ = [ξ_L + (N−1) ξ_0]/N from the same
    draws as :func:`_full_chunk`. ob: ring buffer of O (τ+1,)."""
    m = ob.shape[0]
    inv = 1.0 / n
    o_now = ob[pos]
    for s in range(u.shape[0]):
        old = pos + 1
        if old == m:
            old = 0
        xl = offset + scale * u[s, 0]
        x0 = offset + scale * u[s, 1]
        o_new = (o_now + (n - 1.0) * ob[old]) * inv + phi * inv + (xl + (n - 1.0) * x0) * inv
        out[s] = o_new - o_now
        ob[old] = o_new
        pos = old
        o_now = o_new
    return pos


@numba.njit(cache=True, nogil=True)
def _accumulate(chunk, start, batch_length, s1, s2):
    """Add chunk[i] (post-burn-in sample index start + i) to the batch sums s1, s2."""
    i, size = 0, chunk.shape[0]
    while i < size:
        b = (start + i) // batch_length
        stop = min(size, (b + 1) * batch_length - start)
        a1 = 0.0
        a2 = 0.0
        for j in range(i, stop):
            x = chunk[j]
            a1 += x
            a2 += x * x
        s1[b] += a1
        s2[b] += a2
        i = stop


class _Realization:
    """State of one realisation (ring buffers, zero history) of either model."""

    def __init__(self, n: int, tau: int, phi: float, reduced: bool):
        self.n, self.phi, self.reduced = float(n), phi, reduced
        self.tl = np.zeros(tau + 1)
        self.t0 = np.zeros(tau + 1)
        self.pos, self.o_prev = 0, 0.0

    def advance(self, u: np.ndarray, offset: float, scale: float, out: np.ndarray) -> None:
        """Advance len(u) steps with noise ξ = offset + scale·u; κ into out."""
        if self.reduced:
            self.pos = _reduced_chunk(self.tl, self.pos, self.n, self.phi, u, offset, scale,
                                      out)
            self.tl -= self.tl[self.pos]           # re-base: κ is invariant under O → O − c
        else:
            self.pos, self.o_prev = _full_chunk(self.tl, self.t0, self.pos, self.o_prev,
                                                self.n, self.phi, u, offset, scale, out)
            c = self.o_prev
            self.tl -= c
            self.t0 -= c
            self.o_prev = 0.0


def _check_run(n_particles, delay, turn_angle, noise, steps, rng, burn_in, realizations,
               workers):
    n, tau, phi, eta = _n(n_particles), _tau(delay), _phi(turn_angle), _eta(noise)
    steps = check_int("steps", steps, 1)
    rng = check_generator("rng", rng)
    burn_in = default_burn_in(n, tau) if burn_in is None else check_int("burn_in", burn_in, 0)
    r = 1 if realizations is None else check_int("realizations", realizations, 1)
    workers = (min(r, os.cpu_count() or 1) if workers is None
               else check_int("workers", workers, 1))
    return n, tau, phi, eta, steps, rng, burn_in, r, workers


def _run_one(seed: int, n, tau, phi, eta, steps, burn_in, reduced,
             sink: Callable[[int, np.ndarray], None]) -> None:
    """One realisation: noise from its own Generator(seed), drawn in time order
    (ξ_L(t), ξ_0(t)), so the path depends neither on the chunk size nor on the other
    realisations. Calls sink(first post-burn-in index, κ chunk) for the kept steps."""
    gen = np.random.default_rng(seed)
    state = _Realization(n, tau, phi, reduced)
    out = np.empty(_CHUNK)
    u = np.empty((_CHUNK, 2))
    total, done = burn_in + steps, 0
    while done < total:
        length = min(_CHUNK, total - done)
        gen.random(out=u[:length])                   # ξ = −η + 2η u, u uniform on [0, 1)
        state.advance(u[:length], -eta, 2.0 * eta, out[:length])
        lo = max(burn_in - done, 0)
        if lo < length:
            sink(done + lo - burn_in, out[lo:length])
        done += length


def _run_all(rng, r, workers, job: Callable[[int, int], None]) -> None:
    """job(k, seed) for k = 0..r−1; seeds drawn from rng first (deterministic whatever the
    thread schedule: every realisation writes only its own row). The kernels and
    Generator.random release the GIL, so threads run in parallel."""
    seeds = [int(x) for x in rng.integers(0, 2 ** 63 - 1, size=r)]
    if workers == 1 or r == 1:
        for k in range(r):
            job(k, seeds[k])
        return
    with ThreadPoolExecutor(max_workers=workers) as pool:
        for f in [pool.submit(job, k, seeds[k]) for k in range(r)]:
            f.result()


def _collect(reduced, n_particles, delay, turn_angle, noise, steps, rng, burn_in, realizations,
             workers):
    n, tau, phi, eta, steps, rng, burn_in, r, workers = _check_run(
        n_particles, delay, turn_angle, noise, steps, rng, burn_in, realizations, workers)
    kappa = np.empty((r, steps))

    def job(k: int, seed: int) -> None:
        row = kappa[k]

        def sink(start: int, chunk: np.ndarray) -> None:
            row[start:start + chunk.size] = chunk
        _run_one(seed, n, tau, phi, eta, steps, burn_in, reduced, sink)

    _run_all(rng, r, workers, job)
    return kappa[0] if realizations is None else kappa


def simulate_mean_field(n_particles: int, delay: int, turn_angle: float, noise: float,
                        steps: int, rng: np.random.Generator, *, burn_in: int | None = None,
                        realizations: int | None = None,
                        workers: int | None = None) -> np.ndarray:
    """Iterate (A1)-(A2) directly and return the curvature series κ(t) = O(t) − O(t−1).

    History θ_L = θ_0 = 0 for t ≤ 0; ξ_L(t), ξ_0(t) independent uniform on [−η, η].
    Returns κ(t) for t = burn_in+1 … burn_in+steps: shape (steps,) if ``realizations`` is None,
    else (realizations, steps) for independent realisations. ``burn_in`` defaults to
    :func:`default_burn_in` (10 relaxation times). ``workers`` threads run realisations in
    parallel (default: one per CPU); the result does not depend on it. Compiled kernel:
    ~3·10⁷ steps per second per thread (10⁶ steps take ~0.03 s).
    """
    return _collect(False, n_particles, delay, turn_angle, noise, steps, rng, burn_in,
                    realizations, workers)


def simulate_mean_orientation(n_particles: int, delay: int, turn_angle: float, noise: float,
                              steps: int, rng: np.random.Generator, *,
                              burn_in: int | None = None,
                              realizations: int | None = None,
                              workers: int | None = None) -> np.ndarray:
    """Iterate the reduced Eq. (MeanOrientation) O(t+1) = [O(t) + (N−1) O(t−τ)]/N + σ + ξ̂(t),
    ξ̂ = [ξ_L + (N−1) ξ_0]/N, with the same draws as :func:`simulate_mean_field` for the same
    generator state, so the two series agree to rounding (the reduction is exact)."""
    return _collect(True, n_particles, delay, turn_angle, noise, steps, rng, burn_in,
                    realizations, workers)


def mean_field_curvature_from_noise(n_particles: int, delay: int, turn_angle: float,
                                    noise_samples, *, reduced: bool = False) -> np.ndarray:
    """κ(1..T) of (A1)-(A2) (or of the reduced equation) for given noise values, zero history.

    ``noise_samples``: (T, 2) array of (ξ_L(t), ξ_0(t)), t = 0..T−1 (any real values: the model
    is linear). Returns (T,). Used to test the kernels against a literal implementation.
    """
    n, tau, phi = _n(n_particles), _tau(delay), _phi(turn_angle)
    xi = check_real_array("noise_samples", noise_samples)
    if xi.ndim != 2 or xi.shape[1] != 2:
        raise ParameterError(f"parameter 'noise_samples' must have shape (T, 2), got {xi.shape}")
    xi = np.ascontiguousarray(xi)
    state = _Realization(n, tau, phi, reduced)
    out = np.empty(xi.shape[0])
    for lo in range(0, xi.shape[0], _CHUNK):
        state.advance(xi[lo:lo + _CHUNK], 0.0, 1.0, out[lo:lo + _CHUNK])
    return out


# ------------------------------------------------------------------------- statistics
@dataclass(frozen=True)
class CurvatureStatistics:
    """Batch sums of κ and κ² from independent realisations of the mean-field model.

    ``batch_sums``, ``batch_sums_sq``: (R, B) Σκ and Σκ² over consecutive batches of
    ``batch_length`` steps (after ``burn_in`` steps). Standard errors come from *blocks*:
    consecutive batches of one realisation merged until a block spans at least
    ``10 × relaxation_time`` steps, so that block means are effectively independent (check
    :attr:`block_lag1` ≈ 0); with fewer than 2 blocks the errors are NaN.
    """

    n_particles: int
    delay: int
    turn_angle: float
    noise: float
    burn_in: int
    batch_length: int
    relaxation_time: float
    batch_sums: np.ndarray
    batch_sums_sq: np.ndarray

    @property
    def n_samples(self) -> int:
        return int(self.batch_sums.size) * self.batch_length

    @property
    def mean(self) -> float:
        return float(self.batch_sums.sum() / self.n_samples)

    @property
    def variance(self) -> float:
        return float(self.batch_sums_sq.sum() / self.n_samples - self.mean ** 2)

    @property
    def batches_per_block(self) -> int:
        per = int(math.ceil(10.0 * self.relaxation_time / self.batch_length))
        return max(1, min(per, self.batch_sums.shape[1]))

    @property
    def block_length(self) -> int:
        return self.batches_per_block * self.batch_length

    def _blocks(self) -> tuple[np.ndarray, np.ndarray]:
        """(R, nb) block sums of κ and κ² (trailing batches that fill no block are dropped)."""
        per = self.batches_per_block
        r, b = self.batch_sums.shape
        nb = b // per
        s1 = self.batch_sums[:, :nb * per].reshape(r, nb, per).sum(axis=2)
        s2 = self.batch_sums_sq[:, :nb * per].reshape(r, nb, per).sum(axis=2)
        return s1, s2

    @property
    def n_blocks(self) -> int:
        return int(self._blocks()[0].size)

    @property
    def mean_stderr(self) -> float:
        s1, _ = self._blocks()
        means = (s1 / self.block_length).ravel()
        if means.size < 2:
            return float("nan")
        return float(means.std(ddof=1) / math.sqrt(means.size))

    @property
    def variance_stderr(self) -> float:
        """Jackknife (leave one block out) standard error of the variance."""
        s1, s2 = (x.ravel() for x in self._blocks())
        nb = s1.size
        if nb < 2:
            return float("nan")
        m = (nb - 1) * self.block_length
        mu = (s1.sum() - s1) / m
        v = (s2.sum() - s2) / m - mu ** 2
        return float(math.sqrt((nb - 1) / nb * np.sum((v - v.mean()) ** 2)))

    @property
    def effective_samples(self) -> float:
        """Effectively independent κ samples for the mean: Var κ / SE(mean)²."""
        return self.variance / self.mean_stderr ** 2

    @property
    def block_lag1(self) -> float:
        """Lag-1 correlation of consecutive block means (pooled over realisations)."""
        s1, _ = self._blocks()
        x = s1 / self.block_length
        if x.shape[1] < 3:
            return float("nan")
        x = x - x.mean()
        return float(np.sum(x[:, 1:] * x[:, :-1]) / np.sum(x * x))


def curvature_statistics(n_particles: int, delay: int, turn_angle: float, noise: float,
                         steps: int, rng: np.random.Generator, *, realizations: int = 8,
                         batches: int = 32, burn_in: int | None = None,
                         reduced: bool = False,
                         workers: int | None = None) -> CurvatureStatistics:
    """Run ``realizations`` independent realisations of ``steps`` steps each (after ``burn_in``)
    and accumulate batch statistics of κ without storing the series (memory O(R·B)). For
    meaningful error bars, ``steps × realizations`` should span ≳ 20 blocks of
    10 :func:`relaxation_time` each.

    ``steps`` is truncated to a multiple of ``batches``. ``reduced=True`` iterates the reduced
    equation instead of (A1)-(A2). ``workers``: threads (the result does not depend on it).
    """
    n, tau, phi, eta, steps, rng, burn_in, r, workers = _check_run(
        n_particles, delay, turn_angle, noise, steps, rng, burn_in, realizations, workers)
    batches = check_int("batches", batches, 2, steps)
    blen = steps // batches
    steps = blen * batches
    s1 = np.zeros((r, batches))
    s2 = np.zeros((r, batches))

    def job(k: int, seed: int) -> None:
        row1, row2 = s1[k], s2[k]

        def sink(start: int, chunk: np.ndarray) -> None:
            _accumulate(chunk, start, blen, row1, row2)
        _run_one(seed, n, tau, phi, eta, steps, burn_in, reduced, sink)

    _run_all(rng, r, workers, job)
    return CurvatureStatistics(n, tau, phi, eta, burn_in, blen, relaxation_time(n, tau), s1, s2)


# ------------------------------------------------------------------------ saturation fit
def fit_saturation(taus, values, *, sigma=None) -> tuple[float, float, np.ndarray]:
    """Least-squares fit of a τ/(τ+b); returns (a, b, 2×2 covariance).

    A thin wrapper over :func:`delay_vicsek_ros.analysis.fit_saturation` (the one fit the
    simulations and the theory share), translating its errors into this module's
    :class:`ParameterError`. ``sigma``: optional standard errors of ``values``.
    """
    from ..analysis import AnalysisError
    from ..analysis import fit_saturation as _fit

    t = check_real_array("taus", taus, min_size=3).ravel()
    v = check_real_array("values", values, min_size=3).ravel()
    if t.shape != v.shape:
        raise ParameterError(
            f"parameters 'taus' and 'values' must have the same length, got {t.size} and {v.size}")
    if np.any(t < 0):
        raise ParameterError("parameter 'taus' must be >= 0: valid range [0, inf)")
    try:
        fit = _fit(t, v, None if sigma is None else check_real_array("sigma", sigma).ravel())
    except AnalysisError as exc:
        raise ParameterError(str(exc)) from None
    return float(fit.a), float(fit.b), np.asarray(fit.cov, dtype=np.float64)
