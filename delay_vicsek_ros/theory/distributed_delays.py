"""Mean-field linear response for distributed delays: per-particle delays τ_i and memory kernels.

The appendix's model (``mean_field.py``) lets every particle interact with all others through one
delay τ. Here each particle i has its own kernel w^(i)_k ≥ 0, Σ_k w^(i)_k = 1, k = 0..K, over the
delayed states it sees (a per-particle delay τ_i is the one-hot kernel w^(i)_k = δ_{k,τ_i}; a
memory kernel w_k is the same kernel for everyone), and its own bias b_i (φ for the N_L leaders,
0 for the others). Linearised like (A1)-(A2) (all N particles neighbours, small angles):

    θ_i(t+1) = [θ_i(t) + Σ_k w^(i)_k Σ_{j≠i} θ_j(t−k)] / N + b_i + ξ_i(t),            (D)

ξ_i independent, uniform on [−η, η]. With one τ for all and ξ shared by the followers, (D) is
(A1)-(A2) again. The curvature κ(t) = O(t) − O(t−1) of O = Σ θ_i / N has the exact stationary mean

    ⟨κ⟩ = b̄ / (1 + g k̄),   b̄ = Σ_i b_i / N = σ,   g = (N−1)/N,
    k̄ = (1/N) Σ_i Σ_k k w^(i)_k   (the mean delay, averaged over particles),

i.e. ⟨κ⟩ = Σ_i b_i / (N + (N−1) k̄) — the single-delay formula σ/(1 + τ(N−1)/N) with τ replaced by
the mean delay. The linear response α = ⟨κ⟩/σ = 1/(1 + g k̄) depends on the delays only through
their mean: in mean field, neither the spread of per-particle delays nor the shape of a memory
kernel changes it (derivation: ``NOTES.md``, section 10). The proof is a drift solution
θ_i(t) = v t + c_i of (D) without noise, which fixes v; the deviation from it obeys the
noiseless homogeneous (D), a consensus iteration with delays that converges to a common constant,
so ⟨κ⟩ = v.

**Variance.** Where every particle sees the same kernel w_k (a memory kernel; per-particle delays
in the annealed closure w_k = P(τ_i = k)), the mean heading closes. With a = the weight of the
particle's own heading (1/N in (D); 1/(1 + n̄) for n̄ neighbours in the linearised Vicsek update)
and ξ̂ = Σ ξ_i / N,

    O(t+1) = a O(t) + (1 − a) Σ_k w_k O(t−k) + σ + ξ̂(t),
    κ(t+1) = −(1 − a) Σ_{j=0..K−1} c_j κ(t−j) + σ + ξ̂(t),   c_j = Σ_{k>j} w_k,

an AR(K) process for κ (its mean is σ/(1 + (1 − a) k̄) again, Σ_j c_j = k̄). Its stationary
variance is P_00 of the discrete Lyapunov equation P = A P Aᵀ + ⟨ξ̂²⟩ e_0 e_0ᵀ of the companion
matrix A (:func:`curvature_variance_kernel`; NOTES.md section 10). One delay τ gives the
closed form of ``mean_field.curvature_variance`` (§4).

:func:`simulate_distributed_mean_field` iterates (D) directly (compiled), to test the formula.
Names: ``kernels`` (N, K+1) = w^(i)_k, ``delays`` (N,) = τ_i, ``biases`` (N,) = b_i (rad/step),
``noise`` = η (rad), ``turn_angle`` = φ.
"""
from __future__ import annotations

import math

import numba
import numpy as np

from ._checks import ParameterError, check_generator, check_int, check_real, check_real_array

__all__ = ["delay_kernels", "mean_delay", "leader_biases", "curvature_mean_kernels",
           "curvature_mean_per_particle", "curvature_mean_kernel", "curvature_mean_distribution",
           "response_distributed", "curvature_variance_kernel", "simulate_distributed_mean_field"]

_CHUNK = 1 << 14


# ------------------------------------------------------------------------------- inputs
def _kernels(kernels) -> np.ndarray:
    w = check_real_array("kernels", kernels)
    if w.ndim != 2 or w.shape[0] < 2 or w.shape[1] < 1:
        raise ParameterError(f"parameter 'kernels' must have shape (N >= 2, K+1 >= 1), got "
                             f"{w.shape}")
    if np.any(w < 0):
        raise ParameterError("parameter 'kernels' must be >= 0: valid range [0, 1]")
    sums = w.sum(axis=1)
    bad = np.flatnonzero(np.abs(sums - 1.0) > 1e-9)
    if bad.size:
        raise ParameterError(f"parameter 'kernels': row {int(bad[0])} sums to "
                             f"{sums[bad[0]]:.12g}; every kernel must sum to 1")
    return np.ascontiguousarray(w, dtype=np.float64)


def delay_kernels(delays) -> np.ndarray:
    """One-hot kernels (N, max τ + 1) of per-particle integer delays τ_i (w^(i)_k = δ_{k,τ_i})."""
    d = check_real_array("delays", delays)
    if d.ndim != 1 or d.size < 2:
        raise ParameterError(f"parameter 'delays' must be 1-D with N >= 2 entries, got shape "
                             f"{d.shape}")
    if np.any(d < 0) or np.any(d != np.floor(d)):
        raise ParameterError("parameter 'delays' must hold integers >= 0: valid range [0, inf)")
    tau = d.astype(np.int64)
    w = np.zeros((tau.size, int(tau.max()) + 1))
    w[np.arange(tau.size), tau] = 1.0
    return w


def mean_delay(kernels) -> float:
    """k̄ = (1/N) Σ_i Σ_k k w^(i)_k, the mean delay over particles and kernel lags."""
    w = _kernels(kernels)
    return float((w @ np.arange(w.shape[1], dtype=np.float64)).sum() / w.shape[0])


def leader_biases(n_particles: int, turn_angle: float, n_leaders: int = 1) -> np.ndarray:
    """b_i: φ for the first ``n_leaders`` particles, 0 for the rest (the mean response does not
    depend on which particles lead)."""
    n = check_int("n_particles", n_particles, 2)
    n_l = check_int("n_leaders", n_leaders, 0, n)
    phi = check_real("turn_angle", turn_angle, -math.pi, math.pi, low_text="-pi",
                     high_text="pi")
    b = np.zeros(n)
    b[:n_l] = phi
    return b


# --------------------------------------------------------------------------- the formula
def curvature_mean_kernels(kernels, biases) -> float:
    """Exact stationary ⟨κ⟩ of (D): Σ_i b_i / (N + (N−1) k̄) = σ / (1 + g k̄).

    ``kernels`` (N, K+1), each row summing to 1; ``biases`` (N,) rad per step.
    """
    w = _kernels(kernels)
    b = check_real_array("biases", biases)
    n = w.shape[0]
    if b.shape != (n,):
        raise ParameterError(f"parameter 'biases' must have shape ({n},), got {b.shape}")
    kbar = mean_delay(w)
    return float(b.sum()) / (n + (n - 1) * kbar)


def curvature_mean_per_particle(delays, turn_angle: float, n_leaders: int = 1) -> float:
    """⟨κ⟩ for per-particle delays τ_i (N = len(delays)) and N_L leaders biased by φ:
    N_L φ / (N + (N−1) τ̄), τ̄ = mean τ_i. One delay for all: ``mean_field.curvature_mean``."""
    w = delay_kernels(delays)
    return curvature_mean_kernels(w, leader_biases(w.shape[0], turn_angle, n_leaders))


def curvature_mean_kernel(n_particles: int, kernel, turn_angle: float,
                          n_leaders: int = 1) -> float:
    """⟨κ⟩ when every particle averages its delayed neighbours with the memory kernel w_k
    (K+1,): N_L φ / (N + (N−1) Σ_k k w_k)."""
    n = check_int("n_particles", n_particles, 2)
    k = check_real_array("kernel", kernel)
    if k.ndim != 1:
        raise ParameterError(f"parameter 'kernel' must be 1-D, got shape {k.shape}")
    return curvature_mean_kernels(np.tile(k, (n, 1)),
                                  leader_biases(n, turn_angle, n_leaders))


def curvature_mean_distribution(n_particles: int, mean: float, turn_angle: float,
                                n_leaders: int = 1) -> float:
    """⟨κ⟩ for delays drawn from any distribution p(τ) (or any kernel) of mean ``mean``, to
    leading order in the fluctuation of the sample mean: N_L φ / (N + (N−1) mean). (For one
    realization use :func:`curvature_mean_per_particle` with the drawn τ_i: it is exact.)"""
    n = check_int("n_particles", n_particles, 2)
    m = check_real("mean", mean, 0.0)
    n_l = check_int("n_leaders", n_leaders, 0, n)
    phi = check_real("turn_angle", turn_angle, -math.pi, math.pi, low_text="-pi",
                     high_text="pi")
    return n_l * phi / (n + (n - 1) * m)


def response_distributed(n_particles: int, mean: float) -> float:
    """Linear response α = ⟨κ⟩/σ = 1/(1 + (N−1)/N · mean): the mean delay alone sets it."""
    n = check_int("n_particles", n_particles, 2)
    m = check_real("mean", mean, 0.0)
    return 1.0 / (1.0 + (n - 1) / n * m)


def curvature_variance_kernel(kernel, own_weight: float, noise_variance: float) -> float:
    """Stationary Var κ of the closed mean-heading recursion (module docstring, "Variance"):

        κ(t+1) = −(1 − a) Σ_{j=0..K−1} c_j κ(t−j) + σ + ξ̂(t),   c_j = Σ_{k>j} w_k,

    from the discrete Lyapunov equation P = A P Aᵀ + ⟨ξ̂²⟩ e_0 e_0ᵀ of its companion matrix A
    (K × K; K = 0, a kernel of lag 0 only: κ is white, Var κ = ⟨ξ̂²⟩).

    ``kernel`` (K+1,) w_k ≥ 0 summing to 1; ``own_weight`` a ∈ [0, 1) (1/N in (D), 1/(1 + n̄)
    in the linearised Vicsek update); ``noise_variance`` ⟨ξ̂²⟩ ≥ 0 (η²/(3N) for N independent
    uniform noises on [−η, η]). Raises ParameterError when the recursion is not stationary.
    """
    w = check_real_array("kernel", kernel)
    if w.ndim != 1 or np.any(w < 0) or abs(w.sum() - 1.0) > 1e-9:
        raise ParameterError("parameter 'kernel' must be 1-D with weights >= 0 summing to 1, "
                             f"got shape {w.shape}, sum {w.sum():.12g}")
    a = check_real("own_weight", own_weight, 0.0, 1.0)
    if a == 1.0:
        raise ParameterError("parameter 'own_weight' = 1 is out of range: valid range [0, 1)")
    q = check_real("noise_variance", noise_variance, 0.0)
    last = np.flatnonzero(w > 0)[-1]
    w = w[:last + 1]
    K = w.size - 1
    if K == 0:
        return float(q)
    c = np.cumsum(w[::-1])[::-1][1:]           # c_j = Σ_{k>j} w_k, j = 0..K−1
    A = np.zeros((K, K))
    A[0] = -(1.0 - a) * c
    A[np.arange(1, K), np.arange(K - 1)] = 1.0
    rho = float(np.max(np.abs(np.linalg.eigvals(A))))
    if not rho < 1.0:
        raise ParameterError(f"the κ recursion of this kernel and own_weight = {a:g} is not "
                             f"stationary (spectral radius {rho:.6g} >= 1)")
    from scipy.linalg import solve_discrete_lyapunov

    Q = np.zeros((K, K))
    Q[0, 0] = q
    return float(solve_discrete_lyapunov(A, Q)[0, 0])


# ---------------------------------------------------------------------------- simulation
@numba.njit(cache=True, nogil=True)
def _chunk(theta, osum, pos, w, b, xi, out):
    """Iterate (D) over len(xi) steps. theta (K+1, N), osum (K+1,) = Σ_j θ_j: rings, slot pos
    holds time t, slot (pos − k) mod (K+1) time t − k; the oldest slot is overwritten by t+1.
    Writes κ(t+1) = [osum(t+1) − osum(t)] / N into out."""
    m, n = theta.shape
    inv = 1.0 / n
    new = np.empty(n)
    for s in range(xi.shape[0]):
        for i in range(n):
            acc = 0.0
            for k in range(m):
                wk = w[i, k]
                if wk != 0.0:
                    slot = pos - k
                    if slot < 0:
                        slot += m
                    acc += wk * (osum[slot] - theta[slot, i])
            new[i] = (theta[pos, i] + acc) * inv + b[i] + xi[s, i]
        nxt = pos + 1
        if nxt == m:
            nxt = 0
        tot = 0.0
        for i in range(n):
            theta[nxt, i] = new[i]
            tot += new[i]
        out[s] = (tot - osum[pos]) * inv
        osum[nxt] = tot
        pos = nxt
    return pos


def simulate_distributed_mean_field(kernels, biases, noise: float, steps: int,
                                    rng: np.random.Generator, *, burn_in: int | None = None
                                    ) -> np.ndarray:
    """Iterate (D) and return κ(t) = O(t) − O(t−1) for ``steps`` steps after ``burn_in``.

    Zero history (θ = 0 for t ≤ 0); ξ_i(t) uniform on [−η, η] from ``rng``, drawn in time order.
    ``burn_in`` defaults to 200 N (K+1) steps. Returns (steps,).
    """
    w = _kernels(kernels)
    n, m = w.shape
    b = check_real_array("biases", biases)
    if b.shape != (n,):
        raise ParameterError(f"parameter 'biases' must have shape ({n},), got {b.shape}")
    eta = check_real("noise", noise, 0.0, math.pi, high_text="pi")
    steps = check_int("steps", steps, 1)
    rng = check_generator("rng", rng)
    burn_in = 200 * n * m if burn_in is None else check_int("burn_in", burn_in, 0)
    theta = np.zeros((m, n))
    osum = np.zeros(m)
    pos = 0
    kappa = np.empty(steps)
    buf = np.empty(_CHUNK)
    total, done = burn_in + steps, 0
    while done < total:
        length = min(_CHUNK, total - done)
        xi = -eta + 2.0 * eta * rng.random((length, n))
        pos = _chunk(theta, osum, pos, w, np.ascontiguousarray(b, dtype=np.float64), xi,
                     buf[:length])
        c = osum[pos] / n              # re-base: κ is invariant under θ → θ − c
        theta -= c
        osum -= n * c
        lo = max(burn_in - done, 0)
        if lo < length:
            kappa[done + lo - burn_in:done + length - burn_in] = buf[lo:length]
        done += length
    return kappa
