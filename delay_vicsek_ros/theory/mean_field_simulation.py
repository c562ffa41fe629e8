"""Monte Carlo of the mean-field model (paper, Appendix, Eqs. A1-A2; closed forms in
:mod:`.mean_field`): compiled iteration of (A1)-(A2) or of the reduced Eq. (MeanOrientation),
and batch statistics of the curvature κ without storing the series.

Every realisation draws its noise from its own generator in time order, so a path depends neither
on the chunk size nor on the thread count.
"""
from __future__ import annotations

import math
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Callable

import numba
import numpy as np

from ._checks import (ParameterError, check_delay, check_generator, check_int,
                      check_n_particles, check_noise, check_real_array, check_turn_angle)
from .mean_field import default_burn_in, relaxation_time

__all__ = ["mean_field_curvature_from_noise", "simulate_mean_field", "simulate_mean_orientation",
           "CurvatureStatistics", "curvature_statistics"]

_CHUNK = 1 << 16          # time steps per kernel call (noise is drawn per chunk)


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
    n, tau, phi, eta = check_n_particles(n_particles), check_delay(delay), check_turn_angle(turn_angle), check_noise(noise)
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
    n, tau, phi = check_n_particles(n_particles), check_delay(delay), check_turn_angle(turn_angle)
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
