"""Spin-wave dispersion relation of the delay Vicsek model (paper Sec. V.B, Eqs. transEQ, omk).

Linearised continuum model (Eq. varphiFin, noise dropped), one spatial dimension:

    η̃ ∂_t φ(x,t) = J n_c a² ∂_x² φ(x,t−τ) + J n_c [φ(x,t−τ) − φ(x,t)].

Convention: plane waves φ ∝ exp[i(kx − ωt)], so φ(t−τ) → e^{iωτ} φ and Im ω < 0 means decay.
This gives the paper's Eq. (transEQ) exactly as printed,

    η̃ ω = −i J n_c [(k²a² − 1) e^{iωτ} + 1],                                          (transEQ)

whose roots are, with J̃ = J n_c τ / η̃ and the Lambert-W branch n = 0, ±1, ±2, …,

    ω_n(k) = (i/τ) { −J̃ + W_n[(1 − a²k²) J̃ e^{J̃}] }                                   (omk)

(derivation: x = iωτ obeys x = J̃ (1 − β e^x), β = 1 − a²k²; u = J̃ − x solves u e^u = β J̃ e^{J̃}).
So the paper's Eq. (omk) solves its Eq. (transEQ) as printed. (With exp[i(ωt − kx)] instead, the
delay factor is e^{−iωτ} and every ω changes sign: ω → −ω.)

At τ = 0 the root is ω = −i J n_c a² k² / η̃. The paper prints ω = −i J n_c a² k²: the factor
1/η̃ is missing (the paper's text is right only for η̃ = 1).

Names ↔ symbols: ``coupling`` = J, ``neighbours`` = n_c, ``damping`` = η̃ (intrinsic relaxation
time scale), ``spacing`` = a, ``delay`` = τ (continuous time, ≥ 0, need not be an integer).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq
from scipy.special import lambertw

from ._checks import ParameterError, check_int, check_real, check_real_array

__all__ = ["SpinWaveParams", "transcendental_residual", "dispersion_relation",
           "dispersion_tau0", "paper_dispersion_tau0", "group_velocity", "phase_velocity",
           "effective_diffusivity", "critical_wavenumber", "DispersionCurves",
           "dispersion_curves"]


@dataclass(frozen=True)
class SpinWaveParams:
    """Parameters of the linearised spin-wave model (all > 0 except ``delay`` ≥ 0)."""

    coupling: float = 1.0      # J
    neighbours: float = 1.0    # n_c
    damping: float = 1.0       # η̃
    spacing: float = 1.0       # a
    delay: float = 1.0         # τ

    def __post_init__(self) -> None:
        for name in ("coupling", "neighbours", "damping", "spacing"):
            object.__setattr__(self, name, check_real(name, getattr(self, name), 0.0,
                                                      low_open=True))
        object.__setattr__(self, "delay", check_real("delay", self.delay, 0.0))

    @property
    def rate(self) -> float:
        """J n_c / η̃ (inverse time)."""
        return self.coupling * self.neighbours / self.damping

    @property
    def reduced_coupling(self) -> float:
        """J̃ = J n_c τ / η̃ (dimensionless)."""
        return self.rate * self.delay


def _params(params) -> SpinWaveParams:
    if not isinstance(params, SpinWaveParams):
        raise ParameterError(
            f"parameter 'params' must be a SpinWaveParams, got {type(params).__name__}")
    return params


def _k(k) -> np.ndarray:
    return check_real_array("k", k)


def _branch(branch) -> int:
    return check_int("branch", branch, -(10 ** 6), 10 ** 6)


def transcendental_residual(omega, k, params: SpinWaveParams) -> np.ndarray:
    """F(ω, k) = η̃ ω + i J n_c [(k²a² − 1) e^{iωτ} + 1]; zero on the dispersion relation."""
    p = _params(params)
    om = np.asarray(omega, dtype=np.complex128)
    kk = _k(k)
    jn = p.coupling * p.neighbours
    return p.damping * om + 1j * jn * ((kk * kk * p.spacing ** 2 - 1.0)
                                       * np.exp(1j * om * p.delay) + 1.0)


def dispersion_tau0(k, params: SpinWaveParams) -> np.ndarray:
    """τ = 0 root of (transEQ): ω = −i J n_c a² k² / η̃ (diffusive, purely damped)."""
    p = _params(params)
    kk = _k(k)
    return -1j * p.rate * p.spacing ** 2 * kk * kk + 0j


def paper_dispersion_tau0(k, params: SpinWaveParams) -> np.ndarray:
    """The paper's printed τ = 0 result ω = −i J n_c a² k² (η̃ missing); kept to compare."""
    p = _params(params)
    kk = _k(k)
    return -1j * p.coupling * p.neighbours * p.spacing ** 2 * kk * kk + 0j


def _polish(x: np.ndarray, jt: float, beta: np.ndarray) -> np.ndarray:
    """Two safeguarded Newton steps on g(x) = x − J̃ + J̃ β e^x (x = iωτ), which is evaluated
    with relative accuracy even where ω is tiny (small k or small τ)."""
    for _ in range(2):
        e = jt * beta * np.exp(x)
        g = x - jt + e
        dg = 1.0 + e
        with np.errstate(divide="ignore", invalid="ignore"):
            step = g / dg
        ok = np.isfinite(step) & (np.abs(step) < 1e-6 * (1.0 + np.abs(x)))
        x = np.where(ok, x - step, x)
    return x


def dispersion_relation(k, params: SpinWaveParams, branch: int = 0) -> np.ndarray:
    """ω_n(k) of Eq. (omk) on Lambert-W branch ``branch`` (complex, shape of ``k``).

    For τ = 0 only branch 0 exists and equals :func:`dispersion_tau0`. Branch 0 contains the
    Goldstone mode ω_0(0) = 0 and is the least damped one for |k| a < 1 (there, ω_0 is purely
    imaginary: diffusive). Branches n ≠ 0 are gapped, damped oscillations; ω_{−n} = −ω_n* for
    real arguments. At |k| a = 1 exactly, W_{n≠0}(0) = −∞ (those modes are infinitely damped):
    the result is NaN there.
    """
    p = _params(params)
    kk = _k(k)
    n = _branch(branch)
    if p.delay == 0.0:
        if n != 0:
            raise ParameterError(
                f"parameter 'branch' = {n} is out of range for delay = 0: valid range [0, 0] "
                "(without delay (transEQ) has the single root ω = −i J n_c a² k² / η̃)")
        return dispersion_tau0(kk, p)
    jt = p.reduced_coupling
    beta = 1.0 - (kk * p.spacing) ** 2
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        w = lambertw(beta * jt * math.exp(jt), n)
        x = jt - w                                   # x = iωτ
        x = np.where(np.isfinite(x), _polish(x, jt, beta), np.nan + 0j)
    return -1j * x / p.delay


def group_velocity(k, params: SpinWaveParams, branch: int = 0) -> np.ndarray:
    """Complex group velocity dω_n/dk = (i/τ) W'(z) dz/dk, z = (1 − a²k²) J̃ e^{J̃},
    W'(z) = e^{−W}/(1 + W). Real part: propagation speed of a weakly damped packet; it is ∝ k for
    small k on every branch. τ = 0: dω/dk = −2i J n_c a² k / η̃ (no propagation)."""
    p = _params(params)
    kk = _k(k)
    n = _branch(branch)
    if p.delay == 0.0:
        dispersion_relation(kk, p, n)            # validates the branch
        return -2j * p.rate * p.spacing ** 2 * kk + 0j
    jt = p.reduced_coupling
    om = dispersion_relation(kk, p, n)
    w = jt - 1j * om * p.delay                      # W_n(z) = J̃ − x, x = iωτ
    dz = -2.0 * p.spacing ** 2 * kk * jt * math.exp(jt)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        return (1j / p.delay) * np.exp(-w) / (1.0 + w) * dz


def phase_velocity(k, params: SpinWaveParams, branch: int = 0) -> np.ndarray:
    """Re ω_n(k) / k (NaN at k = 0)."""
    kk = _k(k)
    om = dispersion_relation(kk, params, branch)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(kk != 0, om.real / np.where(kk != 0, kk, 1.0), np.nan)


def effective_diffusivity(params: SpinWaveParams) -> float:
    """Small-k limit of the Goldstone branch, ω_0 ≈ −i D k²: D = J n_c a² / (η̃ + J n_c τ).

    The delay slows the diffusive spreading by the factor 1 + J̃ (cf. the mean-field result
    ⟨κ⟩ = σ / (1 + τ (N−1)/N)).
    """
    p = _params(params)
    return p.rate * p.spacing ** 2 / (1.0 + p.reduced_coupling)


def critical_wavenumber(params: SpinWaveParams) -> float:
    """Smallest |k| at which a mode of (transEQ) becomes undamped (Im ω = 0, ω ≠ 0), τ > 0.

    A real root ω requires cos ωτ = −1/B, B = k²a² − 1 ≥ 1, and ωτ/J̃ = B sin ωτ; the first one
    has θ = ωτ ∈ (π/2, π) with tan θ = −θ/J̃, so k_c a = [1 + (1 + θ²/J̃²)^{1/2}]^{1/2} ≥ √2.
    Beyond k_c the delayed Laplacian drives an instability; it lies outside the continuum
    model's range of validity (k a ≪ 1). Returns inf for τ = 0 (no instability).
    """
    p = _params(params)
    if p.delay == 0.0:
        return math.inf
    jt = p.reduced_coupling
    theta = brentq(lambda t: math.sin(t) * jt + t * math.cos(t), math.pi / 2, math.pi,
                   xtol=1e-15, rtol=1e-15)
    return math.sqrt(1.0 + math.sqrt(1.0 + (theta / jt) ** 2)) / p.spacing


@dataclass(frozen=True)
class DispersionCurves:
    """ω_n(k) for plotting: ``k`` (K,), ``branches`` (B,), ``omega`` (B, K) complex."""

    k: np.ndarray
    branches: tuple[int, ...]
    omega: np.ndarray
    params: SpinWaveParams

    @property
    def real(self) -> np.ndarray:
        """Re ω (B, K): oscillation frequency."""
        return self.omega.real

    @property
    def imag(self) -> np.ndarray:
        """Im ω (B, K): minus the damping rate."""
        return self.omega.imag


def dispersion_curves(k, params: SpinWaveParams,
                      branches: tuple[int, ...] = (0, 1, -1, 2, -2)) -> DispersionCurves:
    """Re ω and Im ω of the listed branches on the grid ``k`` (1-D)."""
    p = _params(params)
    kk = _k(k).ravel()
    bs = tuple(_branch(b) for b in branches)
    if not bs:
        raise ParameterError("parameter 'branches' must list at least one branch")
    om = np.stack([dispersion_relation(kk, p, b) for b in bs])
    return DispersionCurves(kk, bs, om, p)
