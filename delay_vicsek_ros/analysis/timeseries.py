"""Time-series observables of Sec. IV: relaxation and decay times, spike period, error bars;
autocovariance, integrated autocorrelation time, increment variance, equilibration time.

Conventions
-----------
* A series ``phi`` has shape (T,); ``steps`` (T,) are its time stamps in simulation steps
  (Δt = 1, the paper's time unit). ``steps=None`` means ``arange(T)``, i.e. ``phi[k]`` is the value
  at step k. Times returned are in the units of ``steps``: pass ``steps - kick_step`` to measure
  them from the perturbation (Sec. IV puts the kick at t = 0).
* Ensemble averages (the paper's N_runs = 10^3 runs) are taken *before* calling these functions:
  ``relaxation_time(phi_runs.mean(axis=0))``.
* Results are NamedTuples; "not reached" is reported as ``nan`` (a result, not an error), while a
  malformed input raises :class:`~delay_vicsek_ros.analysis.AnalysisError`.
"""
from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from ._checks import (AnalysisError, as_float_array, check_int, check_real, check_steps)

__all__ = [
    "CrossingTime", "SpikePeriod", "BatchMeans", "RunningStats",
    "plateau_value", "relaxation_time", "decay_time", "spike_period", "batch_means_error",
    "autocovariance", "integrated_time", "increment_variance", "Equilibration",
    "equilibration_time",
]


class CrossingTime(NamedTuple):
    """When a series first reaches a level.

    ``time``: crossing time in the units of ``steps`` (linearly interpolated between the two
    bracketing samples when ``interpolate``; ``nan`` if never reached). ``index``: first sample
    index at or beyond the level (-1 if never). ``level``: the level used. ``plateau``: Φ(∞) used
    (``nan`` for :func:`decay_time`).
    """

    time: float
    index: int
    level: float
    plateau: float


class SpikePeriod(NamedTuple):
    """Dominant period of a spiky series (Sec. IV: spikes of period τ + 1).

    ``period``: in the units of ``steps`` (``nan`` if no periodicity was found). ``lag``: the same
    in samples (0 if none). ``strength``: normalised autocorrelation at that lag, in [-1, 1].
    ``acf``: (max_period + 1,) normalised autocorrelation of the detrended series, lags 0..max.
    """

    period: float
    lag: int
    strength: float
    acf: np.ndarray


class BatchMeans(NamedTuple):
    """Batch-means estimate of the mean of a correlated series and its standard error."""

    mean: float
    error: float
    n_batches: int
    batch_size: int


# --------------------------------------------------------------------------- plateau / crossings
def _tail_window(n: int, plateau_window: Any) -> int:
    if plateau_window is None:
        return max(1, n // 10)
    return check_int("plateau_window", plateau_window, 1, n)


def plateau_value(phi: Any, plateau_window: int | None = None) -> float:
    """Φ(∞) estimated as the median of the last ``plateau_window`` samples of ``phi`` (T,).

    The median (not the mean) keeps the estimate robust against the decaying delay-induced spikes
    that still sit in the tail (Sec. IV). Default window: the last 10 % of the series (>= 1 sample).
    """
    phi = as_float_array("phi", phi, ndim=1)
    w = _tail_window(phi.shape[0], plateau_window)
    return float(np.median(phi[-w:]))


def _interp_crossing(t: np.ndarray, y: np.ndarray, k: int, level: float, start: int,
                     interpolate: bool) -> float:
    """Time at which the segment (k-1, k) crosses ``level`` (sample k is the first beyond it)."""
    if not interpolate or k <= start:
        return float(t[k])
    y0, y1 = y[k - 1], y[k]
    if y1 == y0:
        return float(t[k])
    frac = (level - y0) / (y1 - y0)
    frac = min(max(frac, 0.0), 1.0)
    return float(t[k - 1] + frac * (t[k] - t[k - 1]))


def relaxation_time(phi: Any, steps: Any = None, fraction: float = 0.99,
                    plateau: float | None = None, plateau_window: int | None = None, *,
                    rule: str = "first", measure: str = "plateau",
                    interpolate: bool = True) -> CrossingTime:
    """Relaxation time t_R of the polarization after a kick (Sec. IV, Fig. 2a,c).

    The paper defines t_R by Φ(t_R) = 0.99 Φ(∞). For the curve of Fig. 2a — Φ dips after the
    leader's kick and relaxes back up towards its plateau — we read this as: **the first time after
    the curve's minimum at which Φ ≥ fraction · Φ(∞)** (``rule="first"``). The minimum is taken
    over the whole series (first occurrence), so any pre-kick samples at Φ ≈ 1 are skipped. With
    ``rule="settle"`` t_R is instead the time after which Φ stays ≥ fraction · Φ(∞) for good (it
    differs from "first" only if a late delay spike dips below the level again). Precisely, the
    search starts at the sample farthest from the plateau (for Fig. 2a: the minimum). If that
    sample lies *above* the plateau (relaxation from above) the mirrored level
    (2 - fraction) · Φ(∞) is used and "reaches" means Φ ≤ that level.

    ``measure="plateau"`` (default) is the paper's literal Φ(t_R) = fraction · Φ(∞): the level sits
    (1 − fraction) · Φ(∞) below the plateau. Note that for a shallow dip (the N = 30, φ = 1 kick
    lowers Φ by only ~1.5 %) this level is crossed within the first step whatever τ is.
    ``measure="recovery"`` instead asks for ``fraction`` of the *recovery* from the extreme value
    Φ_ext: the level sits (1 − fraction) · |Φ(∞) − Φ_ext| from the plateau (for
    Φ = Φ∞ (1 − A e^{−t/T}) this gives t_R = T ln(1/(1 − fraction)), independent of A).

    Parameters
    ----------
    phi : (T,) polarization Φ(t) (dimensionless, in [0, 1]); average runs first.
    steps : (T,) increasing time stamps in steps; default ``arange(T)``.
    fraction : in (0, 1]; 0.99 in the paper.
    plateau : Φ(∞) if known (e.g. 1 for a noiseless flock), else :func:`plateau_value` of the
        last ``plateau_window`` samples (default: last 10 %).
    interpolate : linear interpolation between the two samples bracketing the crossing.

    Returns
    -------
    CrossingTime(time, index, level, plateau); ``time`` is ``nan`` if the level is never reached.
    By construction a curve shifted by τ steps has t_R + τ (the paper's t_R(τ) = t_R(0) + τ).
    """
    phi = as_float_array("phi", phi, ndim=1)
    t = check_steps(steps, phi.shape[0])
    fraction = check_real("fraction", fraction, 0.0, 1.0, low_open=True)
    if rule not in ("first", "settle"):
        raise AnalysisError(f"rule must be 'first' or 'settle', got {rule!r}")
    if measure not in ("plateau", "recovery"):
        raise AnalysisError(f"measure must be 'plateau' or 'recovery', got {measure!r}")
    if plateau is None:
        plateau = plateau_value(phi, plateau_window)
    else:
        plateau = check_real("plateau", plateau)
    if measure == "plateau" and not plateau > 0:
        raise AnalysisError(f"plateau Φ(∞) = {plateau:g} must be > 0 for a fraction-of-plateau "
                            "relaxation time")
    start = int(np.argmax(np.abs(phi - plateau)))     # the extreme excursion (first occurrence)
    scale = abs(plateau) if measure == "plateau" else abs(plateau - phi[start])
    band = (1.0 - fraction) * scale
    if phi[start] > plateau:                            # relaxation from above
        level = plateau + band
        reached = phi[start:] <= level
        y, lvl = -phi, -level
    else:                                               # the paper's dip-and-recover curve
        level = plateau - band
        reached = phi[start:] >= level
        y, lvl = phi, level
    if not reached.any():
        return CrossingTime(math.nan, -1, level, plateau)
    if rule == "first":
        k = start + int(np.argmax(reached))
    else:
        if not reached[-1]:
            return CrossingTime(math.nan, -1, level, plateau)
        below = np.flatnonzero(~reached)
        k = start + (int(below[-1]) + 1 if below.size else 0)
    return CrossingTime(_interp_crossing(t, y, k, lvl, start, interpolate), k, level, plateau)


def decay_time(phi: Any, steps: Any = None, level: float = 1.0 / math.e, *,
               interpolate: bool = True) -> CrossingTime:
    """Decay time of the polarization, Φ(t_R) = 1/e (Sec. IV, Fig. 2b,d).

    The first time Φ(t) ≤ ``level``, linearly interpolated between the last sample above and the
    first sample at or below the level. If ``phi[0]`` is already at or below it, the time is
    ``steps[0]``; if it never gets there, ``nan``.

    Parameters
    ----------
    phi : (T,) polarization (dimensionless). steps : (T,) time stamps (default ``arange(T)``).
    level : the threshold, default 1/e.
    """
    phi = as_float_array("phi", phi, ndim=1)
    t = check_steps(steps, phi.shape[0])
    level = check_real("level", level)
    hit = phi <= level
    if not hit.any():
        return CrossingTime(math.nan, -1, level, math.nan)
    k = int(np.argmax(hit))
    return CrossingTime(_interp_crossing(t, -phi, k, -level, 0, interpolate), k, level, math.nan)


# --------------------------------------------------------------------------- spike period
def _acf(x: np.ndarray, max_lag: int) -> np.ndarray:
    """Biased (1/n) normalised autocorrelation for lags 0..max_lag (FFT, O(n log n))."""
    n = x.shape[0]
    nfft = 1 << (2 * n - 1).bit_length()
    f = np.fft.rfft(x, nfft)
    r = np.fft.irfft(f * np.conj(f), nfft)[: max_lag + 1]
    if r[0] <= 0:
        return np.zeros(max_lag + 1)
    return r / r[0]


def spike_period(series: Any, steps: Any = None, *, min_period: int = 2,
                 max_period: int | None = None, detrend: str = "diff",
                 peak_fraction: float = 0.8) -> SpikePeriod:
    """Dominant period of the delay-induced spikes in Φ(t) or θ̇(t) (Sec. IV, V.B: period τ+1).

    Method: detrend the series, compute its normalised autocorrelation r(ℓ), and among the local
    maxima of r in ``[min_period, max_period]`` take the *shortest* lag whose r is at least
    ``peak_fraction`` of the highest one (so the fundamental wins over its multiples 2(τ+1), ...).
    Detrending: ``"diff"`` (first differences; removes the slow relaxation of Φ and sharpens
    spikes — the default), ``"linear"``, ``"constant"`` (subtract the mean) or ``"none"``.

    Parameters
    ----------
    series : (T,) Φ(t) or a turning rate (e.g. the ensemble-averaged ⟨θ̇⟩(t)).
    steps : (T,) equally spaced time stamps (default ``arange(T)``); the period is returned in
        their units (lag × spacing).
    min_period : shortest lag considered, >= 1 (default 2: τ = 0 has no oscillation to detect).
    max_period : longest lag considered; default T // 3.

    Returns
    -------
    SpikePeriod(period, lag, strength, acf); ``period`` is ``nan`` (``lag`` 0) if no local
    maximum with positive autocorrelation exists.
    """
    x = as_float_array("series", series, ndim=1, min_size=4)
    n = x.shape[0]
    t = check_steps(steps, n)
    spacing = 1.0
    if steps is not None:
        d = np.diff(t)
        if not np.allclose(d, d[0], rtol=1e-9, atol=0):
            raise AnalysisError("steps must be equally spaced for spike_period")
        spacing = float(d[0])
    if detrend == "diff":
        x = np.diff(x)
    elif detrend == "linear":
        idx = np.arange(n, dtype=np.float64)
        x = x - np.polyval(np.polyfit(idx, x, 1), idx)
    elif detrend == "constant":
        x = x - x.mean()
    elif detrend != "none":
        raise AnalysisError(f"detrend must be 'diff', 'linear', 'constant' or 'none', got "
                            f"{detrend!r}")
    m = x.shape[0]
    if detrend != "none":
        x = x - x.mean()
    min_period = check_int("min_period", min_period, 1, m - 2)
    if max_period is None:
        max_period = min(max(min_period + 1, m // 3), m - 2)
    max_period = check_int("max_period", max_period, min_period, m - 2)
    peak_fraction = check_real("peak_fraction", peak_fraction, 0.0, 1.0, low_open=True)
    r = _acf(x, max_period + 1)
    lags = np.arange(min_period, max_period + 1)
    is_peak = (r[lags] >= r[lags - 1]) & (r[lags] >= r[lags + 1]) & (r[lags] > 0)
    acf = r[: max_period + 1]
    if not is_peak.any():
        return SpikePeriod(math.nan, 0, math.nan, acf)
    peaks = lags[is_peak]
    best = float(r[peaks].max())
    lag = int(peaks[np.argmax(r[peaks] >= peak_fraction * best)])
    return SpikePeriod(lag * spacing, lag, float(r[lag]), acf)


# --------------------------------------------------------------------------- streaming statistics
class RunningStats:
    """Streaming mean and variance (Welford 1962; Chan, Golub & LeVeque 1979 for batches).

    O(1) work per value and O(size of one sample) memory, so the live analyzer node can feed it
    one κ(t) or Φ(t) per step. ``shape`` is the shape of one sample (default scalar); an update
    with an array of shape ``shape`` adds one sample, one of shape ``(n, *shape)`` adds n samples
    (for ``shape=()``: a scalar is one sample, a 1-D array is a batch). An empty batch is a no-op.
    A non-finite value raises :class:`AnalysisError` and leaves the accumulator unchanged.

    Properties: ``count``; ``mean``; ``variance`` (population, ddof = 0 — the paper's
    (Δκ)² = ⟨κ²⟩ − ⟨κ⟩²); ``sample_variance`` (ddof = 1); ``std``; ``sem`` (standard error of the
    mean for *uncorrelated* samples; use :func:`batch_means_error` for a correlated series).
    Empty accumulators report ``nan``.
    """

    __slots__ = ("_shape", "_n", "_mean", "_m2")

    def __init__(self, shape: tuple[int, ...] | int = ()):
        shape = (shape,) if isinstance(shape, (int, np.integer)) else tuple(int(s) for s in shape)
        if any(s < 1 for s in shape):
            raise AnalysisError(f"RunningStats shape {shape} must have positive sizes")
        self._shape = shape
        self.reset()

    def reset(self) -> None:
        self._n = 0
        self._mean = np.zeros(self._shape)
        self._m2 = np.zeros(self._shape)

    @property
    def shape(self) -> tuple[int, ...]:
        return self._shape

    def update(self, x: Any) -> "RunningStats":
        """Add one sample (shape ``shape``) or a batch (shape ``(n, *shape)``); returns self."""
        arr = as_float_array("RunningStats.update value", x, min_size=0)
        if arr.shape == self._shape:
            self._n += 1
            delta = arr - self._mean
            self._mean = self._mean + delta / self._n
            self._m2 = self._m2 + delta * (arr - self._mean)
            return self
        if arr.ndim == len(self._shape) + 1 and arr.shape[1:] == self._shape:
            nb = arr.shape[0]
            if nb == 0:
                return self
            mb = arr.mean(axis=0)
            m2b = ((arr - mb) ** 2).sum(axis=0)
            self._merge(nb, mb, m2b)
            return self
        raise AnalysisError(f"RunningStats of sample shape {self._shape} cannot take a value of "
                            f"shape {arr.shape}: expected {self._shape} or (n, *{self._shape})")

    def _merge(self, nb: int, mb: np.ndarray, m2b: np.ndarray) -> None:
        na = self._n
        n = na + nb
        delta = mb - self._mean
        self._mean = self._mean + delta * (nb / n)
        self._m2 = self._m2 + m2b + delta ** 2 * (na * nb / n)
        self._n = n

    def merge(self, other: "RunningStats") -> "RunningStats":
        """Fold another accumulator of the same sample shape into this one; returns self."""
        if not isinstance(other, RunningStats) or other._shape != self._shape:
            raise AnalysisError("can only merge a RunningStats of the same sample shape")
        if other._n:
            self._merge(other._n, other._mean, other._m2)
        return self

    def _out(self, value: np.ndarray) -> Any:
        return float(value) if self._shape == () else np.array(value)

    @property
    def count(self) -> int:
        return self._n

    @property
    def mean(self) -> Any:
        if self._n == 0:
            return self._out(np.full(self._shape, np.nan))
        return self._out(self._mean)

    @property
    def variance(self) -> Any:
        if self._n == 0:
            return self._out(np.full(self._shape, np.nan))
        return self._out(np.maximum(self._m2, 0.0) / self._n)

    @property
    def sample_variance(self) -> Any:
        if self._n < 2:
            return self._out(np.full(self._shape, np.nan))
        return self._out(np.maximum(self._m2, 0.0) / (self._n - 1))

    @property
    def std(self) -> Any:
        return self._out(np.sqrt(self.variance))

    @property
    def sem(self) -> Any:
        return self._out(np.sqrt(np.asarray(self.sample_variance) / max(self._n, 1)))

    def __repr__(self) -> str:
        return (f"RunningStats(count={self._n}, mean={self.mean!r}, "
                f"variance={self.variance!r})")


def batch_means_error(x: Any, n_batches: int = 20) -> BatchMeans:
    """Mean of a correlated stationary series and its standard error by batch means.

    The series (T,) is cut into ``n_batches`` contiguous batches of ``T // n_batches`` samples (the
    trailing ``T % n_batches`` samples are dropped); the error is std(batch means, ddof=1) /
    sqrt(n_batches). For batches much longer than the correlation time this converges to the true
    standard error, e.g. sqrt((1+ρ)/(1−ρ)) × σ/√T for an AR(1) series with lag-1 correlation ρ;
    for iid data it is σ/√T. Use it for the error bars of ⟨κ⟩ and Var κ along one run (Sec. VI).

    Returns BatchMeans(mean, error, n_batches, batch_size); ``mean`` is over the samples used.
    """
    x = as_float_array("x", x, ndim=1)
    n_batches = check_int("n_batches", n_batches, 2, x.shape[0])
    size = x.shape[0] // n_batches
    means = x[: size * n_batches].reshape(n_batches, size).mean(axis=1)
    return BatchMeans(float(means.mean()), float(means.std(ddof=1) / math.sqrt(n_batches)),
                      n_batches, size)


# --------------------------------------------------------------------------- memory, equilibration
def _runs(name: str, x: Any, min_size: int = 2) -> np.ndarray:
    arr = as_float_array(name, x, ndim=(1, 2))
    arr = arr[None, :] if arr.ndim == 1 else arr
    if arr.shape[1] < min_size:
        raise AnalysisError(f"{name} has {arr.shape[1]} samples per run: need at least "
                            f"{min_size}")
    return arr


def autocovariance(x: Any, max_lag: int | None = None) -> np.ndarray:
    """C(ℓ) = ⟨δx(s) δx(s+ℓ)⟩, ℓ = 0..max_lag, of a stationary series (T,) or of R runs (R, T).

    δx is the deviation from each run's own mean; the estimate is the biased one (sum over the
    T − ℓ pairs divided by T, FFT), averaged over runs. C(0) is the variance. Default max_lag
    T // 4.
    """
    arr = _runs("x", x)
    n = arr.shape[1]
    max_lag = n // 4 if max_lag is None else check_int("max_lag", max_lag, 0, n - 1)
    d = arr - arr.mean(axis=1, keepdims=True)
    nfft = 1 << (2 * n - 1).bit_length()
    f = np.fft.rfft(d, nfft, axis=1)
    c = np.fft.irfft(f * np.conj(f), nfft, axis=1)[:, : max_lag + 1] / n
    return c.mean(axis=0)


def integrated_time(acf: Any) -> float:
    """Integrated autocorrelation time τ_int = 1 + 2 Σ_{ℓ≥1} ρ(ℓ) (steps) of a normalised
    autocorrelation ρ (ρ(0) = 1), summed up to the first lag with ρ ≤ 0 (the usual cut that
    keeps the noise of the tail out). The variance of a mean of T correlated samples is
    τ_int Var/T; for an AR(1) series with lag-1 correlation a it is (1 + a)/(1 − a)."""
    r = as_float_array("acf", acf, ndim=1)
    if r[0] <= 0:
        raise AnalysisError(f"acf[0] = {r[0]!r} must be > 0 (a normalised autocorrelation)")
    r = r / r[0]
    cut = np.flatnonzero(r[1:] <= 0)
    m = int(cut[0]) + 1 if cut.size else r.size
    return float(1.0 + 2.0 * r[1:m].sum())


def increment_variance(x: Any, max_lag: int) -> np.ndarray:
    """D(ℓ) = ⟨(x(s+ℓ) − x(s))²⟩, ℓ = 0..max_lag, over s and runs, of a series with stationary
    increments (T,) or (R, T) — e.g. the unwrapped mean heading angle, whose D(ℓ) → 2 D_r ℓ for a
    rotational diffusion coefficient D_r. Exactly D(ℓ) = Σ_{|k|<ℓ} (ℓ − |k|) C_Δ(k) for the
    autocovariance C_Δ of the increments."""
    arr = _runs("x", x)
    max_lag = check_int("max_lag", max_lag, 0, arr.shape[1] - 1)
    out = np.zeros(max_lag + 1)
    for lag in range(1, max_lag + 1):
        out[lag] = float(np.mean((arr[:, lag:] - arr[:, :-lag]) ** 2))
    return out


class Equilibration(NamedTuple):
    """When a relaxing series has reached its stationary level.

    ``time``: first sample time from which the block means (width ``block``) stay within
    ``band`` of the ``plateau`` (the mean of the last ``tail`` fraction); NaN if only the tail
    itself qualifies. ``band``: ``width`` standard errors of a block mean over the tail, or the
    given absolute tolerance."""

    time: float
    plateau: float
    band: float
    block: int


def equilibration_time(x: Any, steps: Any = None, *, block: int | None = None,
                       tail: float = 0.5, width: float = 3.0,
                       tolerance: float | None = None) -> Equilibration:
    """Equilibration time of a series (T,) — or of the run average of (R, T) — measured, not
    assumed: the start of the first block after which every block mean is within the band of
    the tail plateau. Default ``block`` = T // 50 (≥ 1). The band is ``width`` × the standard
    deviation of the tail's block means (or ``tolerance`` if given), so a noiseless
    x = A e^{−t/T_r} with tolerance δ gives the start of the block containing T_r ln(A/δ)
    (to one block)."""
    arr = _runs("x", x, min_size=4)
    m = arr.mean(axis=0)
    n = m.size
    t = check_steps(steps, n)
    block = max(1, n // 50) if block is None else check_int("block", block, 1, n // 2)
    tail = check_real("tail", tail, 0.0, 1.0, low_open=True, high_open=True)
    nb = n // block
    bm = m[: nb * block].reshape(nb, block).mean(axis=1)
    k_tail = max(1, int(round(tail * nb)))
    plateau = float(bm[nb - k_tail:].mean())
    if tolerance is None:
        sd = float(bm[nb - k_tail:].std(ddof=1)) if k_tail >= 2 else 0.0
        band = width * sd
    else:
        band = check_real("tolerance", tolerance, 0.0)
    out = np.abs(bm - plateau) > band
    if not out.any():
        return Equilibration(float(t[0]), plateau, band, block)
    last = int(np.flatnonzero(out)[-1]) + 1
    if last >= nb - k_tail + 1:
        return Equilibration(math.nan, plateau, band, block)
    return Equilibration(float(t[last * block]), plateau, band, block)
