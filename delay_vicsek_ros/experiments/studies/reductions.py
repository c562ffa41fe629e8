"""Reductions of the studies: arrays in, numbers out (ROS-free, no I/O).

They build on :mod:`delay_vicsek_ros.analysis` (``relaxation_time``, ``spike_period``) and
:mod:`..ensemble` (``bootstrap``, ``fit_line``, ``spike_amplitudes``); the ensemble reductions of
the figures (``maneuver_ensemble``, ``curvature_analysis``, ``signal_ensemble``, the dispersion
fits) are used as they are. Times are steps measured from the kick (t = 0), Φ is the polarization.
Error bars come from a bootstrap over whole runs (``ensemble.bootstrap``).

Bad input raises :class:`~delay_vicsek_ros.analysis.AnalysisError` naming the argument.
"""
from __future__ import annotations

import math
from typing import Any, NamedTuple, Sequence

import numpy as np

from ...analysis import AnalysisError, plateau_value, relaxation_time, spike_period
from ..ensemble import bootstrap, fit_line

__all__ = ["FRACTIONS", "spike_amplitude", "PeriodSignal", "period_signal", "recovery_times",
           "recovery_ensemble", "DelaySlope", "delay_slope", "law_holds", "spike_ensemble",
           "echo_strengths", "spectral_weight", "slope_interval", "integrated_relaxation",
           "integrated_ensemble", "REVISED", "ZTest", "z_test", "two_proportion_z", "critical_z",
           "Homogeneity",
           "homogeneity"]

#: the recovery-threshold family of study 6: fraction f of the dip recovered, 0.7 ... 0.99
#: (not 0.5: the kicked leader alone recovers half the dip in one step, whatever τ)
FRACTIONS = (0.7, 0.8, 0.9, 0.95, 0.99)


def _series(t, phi) -> tuple[np.ndarray, np.ndarray]:
    t = np.asarray(t, dtype=float)
    phi = np.asarray(phi, dtype=float)
    if t.ndim != 1 or phi.shape != t.shape:
        raise AnalysisError(f"t and phi must be 1-D of one length, got shapes {t.shape} and "
                            f"{phi.shape}")
    if t.size >= 2 and np.any(np.diff(t) <= 0):
        raise AnalysisError("t must be increasing")
    return t, phi


def spike_amplitude(t, phi, window: float) -> float:
    """Spike amplitude of a kicked Φ(t): its largest one-step drop Φ(t−1) − Φ(t) over
    1 ≤ t ≤ ``window`` (the first delay spike; Sec. IV), 0 if Φ never drops there.

    For one delay τ the first spike is the drop at t = τ + 1 (``ensemble.spike_amplitudes``);
    with distributed delays the arrivals spread over [τ_min + 1, τ_max + 1] and the drop is
    shared among several steps — what "average out" means. ``t`` must hold consecutive steps
    (spacing 1) over the window.
    """
    t, phi = _series(t, phi)
    if not window >= 1:
        raise AnalysisError(f"window = {window!r} is out of range: valid range [1, inf)")
    sel = np.flatnonzero((t >= 1) & (t <= window))
    sel = sel[sel >= 1]
    if sel.size == 0:
        return math.nan
    if np.any(t[sel] - t[sel - 1] != 1):
        raise AnalysisError("spike_amplitude needs Φ at every step (spacing 1) in the window")
    drops = phi[sel - 1] - phi[sel]
    return float(max(0.0, drops.max()))


class PeriodSignal(NamedTuple):
    """Whether a period shows in the autocorrelation r(ℓ) of dΦ/dt.

    ``strength`` r(period); ``shows``: r(period) is a local maximum of r and above the
    white-noise band 2/√n (n increments); ``dominant``: the dominant period (``spike_period``).
    """

    strength: float
    shows: bool
    dominant: float
    band: float


def period_signal(t, phi, period: int, t_max: float | None = None) -> PeriodSignal:
    """Does the period ``period`` (τ̄ + 1) show in the autocorrelation of dΦ/dt (Sec. IV)?

    Uses Φ for t ≤ ``t_max`` (default: all), equally spaced by 1 step.
    """
    t, phi = _series(t, phi)
    if isinstance(period, bool) or not float(period).is_integer() or period < 1:
        raise AnalysisError(f"period = {period!r} must be an integer >= 1")
    period = int(period)
    if t_max is not None:
        keep = t <= t_max
        t, phi = t[keep], phi[keep]
    n = phi.size - 1
    if n < period + 4:
        raise AnalysisError(f"series of {phi.size} samples too short for period {period}: "
                            f"needs >= {period + 5}")
    sp = spike_period(phi, t, min_period=1, max_period=min(max(3 * period, period + 1), n - 2))
    r = sp.acf
    band = 2.0 / math.sqrt(n)
    s = float(r[period])
    local = s >= r[period - 1] and (period + 1 >= r.size or s >= r[period + 1])
    return PeriodSignal(s, bool(local and s > band), float(sp.period), band)


def recovery_times(t, runs, fractions: Sequence[float] = FRACTIONS, *, rule: str = "first",
                   n_boot: int = 200, seed: int = 12345) -> tuple[np.ndarray, np.ndarray]:
    """t_R of the run-averaged Φ(t) for each recovery threshold f (fraction of the dip
    Φ(∞) − Φ_min recovered; ``relaxation_time(measure="recovery")``), and its bootstrap error.

    ``runs``: (R, T) Φ of R runs on the steps ``t``. ``rule``: ``first`` crossing or ``settle``
    (stays recovered). Returns (values (F,), errors (F,)) — NaN where never recovered.
    """
    t = np.asarray(t, dtype=float)
    runs = np.asarray(runs, dtype=float)
    if runs.ndim != 2 or runs.shape[1] != t.size:
        raise AnalysisError(f"runs must have shape (R, {t.size}), got {runs.shape}")
    fr = [float(f) for f in fractions]
    bad = [f for f in fr if not 0 < f < 1]
    if bad:
        raise AnalysisError(f"fraction {bad[0]!r} is out of range: valid range (0, 1)")

    def stat(x):
        m = x.mean(axis=0)
        return np.array([relaxation_time(m, t, fraction=f, measure="recovery", rule=rule).time
                         for f in fr])
    v, e = bootstrap(stat, runs, n_boot, seed)
    return np.asarray(v, dtype=float), np.asarray(e, dtype=float)


class DelaySlope(NamedTuple):
    """Fitted t_R(τ) = intercept + slope τ (weighted by the t_R errors); ``points``: the finite
    t_R values fitted."""

    slope: float
    error: float
    intercept: float
    points: int = 0


def delay_slope(delays, values, errors) -> DelaySlope:
    """The slope dt_R/dτ of t_R(τ) and its error (``ensemble.fit_line``, ≥ 4 points for an
    error); the paper's law t_R(τ) = t_R(0) + τ has slope 1."""
    a, b, be = fit_line(delays, values, errors)
    return DelaySlope(b, be, a, int(np.isfinite(np.asarray(values, dtype=float)).sum()))


def slope_interval(fit: DelaySlope, level: float = 0.95) -> tuple[float, float]:
    """Two-sided ``level`` confidence interval of the slope: slope ± t_{n−2} · error (Student's
    t with n − 2 degrees of freedom, the error being scaled by the residuals); NaNs without an
    error."""
    from scipy.stats import t as student

    if not (math.isfinite(fit.error) and fit.points >= 3):
        return math.nan, math.nan
    h = float(student.isf((1.0 - level) / 2.0, fit.points - 2)) * fit.error
    return fit.slope - h, fit.slope + h


def integrated_relaxation(t, phi, plateau: float | None = None) -> float:
    """Integrated relaxation time T_int = Σ_k (Φ(∞) − Φ(t_k)) (t_{k+1} − t_k) / (Φ(∞) − Φ_min)
    of a kicked Φ(t) from the kick (t = 0) to the end of the series (left Riemann sum; the last
    sample weighs the previous spacing). Φ(∞): ``plateau`` or ``analysis.plateau_value`` (the
    median of the last 10 %); Φ_min the lowest sample.

    Under the paper's ansatz Φ_τ(t) = Φ_0(max(t − τ, 0)) with Φ_0(0) = Φ_min (nobody reacts for
    τ steps) T_int shifts by exactly τ: the sum gains τ (Φ(∞) − Φ_min). Overshoots above Φ(∞)
    count negatively. NaN when there is no dip.
    """
    t, phi = _series(t, phi)
    if t.size < 2:
        raise AnalysisError("integrated_relaxation needs at least 2 samples")
    inf = plateau_value(phi) if plateau is None else float(plateau)
    dip = inf - float(phi.min())
    if not dip > 0:
        return math.nan
    dt = np.diff(t)
    dt = np.append(dt, dt[-1])
    return float(np.sum((inf - phi) * dt) / dip)


def integrated_ensemble(t, runs, n_boot: int = 200, seed: int = 12345) -> tuple[float, float]:
    """T_int of the run-averaged Φ (``runs`` (R, T)) and its bootstrap error over runs."""
    runs = np.asarray(runs, dtype=float)
    v, e = bootstrap(lambda x: integrated_relaxation(t, x.mean(axis=0)), runs, n_boot, seed)
    return float(v), float(e)


def law_holds(slope: float, error: float, tolerance: float = 0.1) -> bool:
    """The slope is compatible with 1: |slope − 1| ≤ max(2 error, tolerance)."""
    if not math.isfinite(slope):
        return False
    err = error if math.isfinite(error) else 0.0
    return abs(slope - 1.0) <= max(2.0 * err, tolerance)


def recovery_ensemble(t, runs, delays, fractions: Sequence[float] = FRACTIONS, *,
                      rule: str = "first", n_boot: int = 200) -> dict[str, Any]:
    """Study 6's reduction for one history convention: t_R(τ, f) ± error for every delay and
    threshold, the fitted slope dt_R/dτ per threshold ± its error, and whether the law holds.

    ``runs``: {τ: (R, T) Φ runs}, all on the steps ``t`` from the kick.
    """
    fr = list(fractions)
    tr = np.full((len(delays), len(fr)), np.nan)
    te = np.full_like(tr, np.nan)
    for i, tau in enumerate(delays):
        tr[i], te[i] = recovery_times(t, runs[tau], fr, rule=rule, n_boot=n_boot)
    fits = [delay_slope(delays, tr[:, j], te[:, j]) for j in range(len(fr))]
    return {"delays": list(delays), "fractions": fr, "t_R": tr, "t_R_err": te,
            "slope": np.array([f.slope for f in fits]),
            "slope_err": np.array([f.error for f in fits]),
            "intercept": np.array([f.intercept for f in fits]),
            "holds": np.array([law_holds(f.slope, f.error) for f in fits])}


def echo_strengths(t, phi, period: float, echoes: int = 3) -> np.ndarray:
    """The k-th echo's total drop E_k = Σ max(0, Φ(t−1) − Φ(t)) over the one-period window
    k·P − P/2 < t ≤ k·P + P/2 (P = ``period`` = τ̄ + 1), k = 1..``echoes``.

    Unlike the largest one-step drop, E_k does not shrink when the arrivals of an echo are only
    smeared over several steps inside its window (kinematics): it falls only where drops cancel
    against rises, i.e. where the oscillation itself is damped. ``t`` consecutive steps from the
    kick; NaN for an echo beyond the series.
    """
    t, phi = _series(t, phi)
    out = np.full(echoes, np.nan)
    if t.size >= 2 and np.any(np.diff(t) != 1):
        raise AnalysisError("echo_strengths needs Φ at every step (spacing 1)")
    drops = np.maximum(0.0, phi[:-1] - phi[1:])          # drop into t[1:]
    tt = t[1:]
    for k in range(1, echoes + 1):
        lo, hi = k * period - 0.5 * period, k * period + 0.5 * period
        if hi > t[-1]:
            break
        out[k - 1] = float(drops[(tt > lo) & (tt <= hi)].sum())
    return out


def spectral_weight(t, phi, period: float, t_max: float) -> float:
    """Fraction of the power of dΦ/dt (1 ≤ t ≤ ``t_max``, mean removed) at frequencies within
    1/(P + ½) ≤ ν ≤ 1/(P − ½) of the spike frequency 1/P (P = τ̄ + 1), from the periodogram
    zero-padded to 16× (so that the band holds several bins even for short series)."""
    t, phi = _series(t, phi)
    keep = (t >= 0) & (t <= t_max)
    x = np.diff(phi[keep])
    if x.size < 8:
        raise AnalysisError(f"spectral_weight needs >= 9 samples in [0, {t_max:g}]")
    x = x - x.mean()
    m = 16 * x.size
    power = np.abs(np.fft.rfft(x, n=m)) ** 2
    nu = np.fft.rfftfreq(m)
    band = (nu >= 1.0 / (period + 0.5)) & (nu <= 1.0 / (period - 0.5))
    total = power[1:].sum()
    return float(power[band].sum() / total) if total > 0 else math.nan


def spike_ensemble(t, runs, mean_delay: float, window: float, *, n_boot: int = 200,
                   echoes: int = 3, t_spectrum: float | None = None) -> dict[str, Any]:
    """Study 1's reduction of one delay distribution, of the run-averaged Φ ± bootstrap errors:
    the largest one-step drop in ``window`` (:func:`spike_amplitude`), the echo strengths E_k
    (:func:`echo_strengths`), the spectral weight of dΦ/dt near 1/(τ̄ + 1) over
    0 ≤ t ≤ ``t_spectrum`` (default 8 (τ̄ + 1); :func:`spectral_weight`), and whether the period
    τ̄ + 1 shows in the autocorrelation of dΦ/dt.

    ``runs``: (R, T) Φ on consecutive steps ``t`` from the kick.
    """
    t = np.asarray(t, dtype=float)
    runs = np.asarray(runs, dtype=float)
    period = int(round(mean_delay)) + 1
    ts = 8.0 * period if t_spectrum is None else float(t_spectrum)
    v, e = bootstrap(lambda x: spike_amplitude(t, x.mean(axis=0), window), runs, n_boot)
    ev, ee = bootstrap(lambda x: echo_strengths(t, x.mean(axis=0), period, echoes), runs,
                       n_boot)
    sv, se = bootstrap(lambda x: spectral_weight(t, x.mean(axis=0), period, ts), runs, n_boot)
    ps = period_signal(t, runs.mean(axis=0), period)
    return {"amplitude": float(v), "amplitude_err": float(e), "period": period,
            "echoes": [float(x) for x in np.atleast_1d(ev)],
            "echoes_err": [float(x) for x in np.atleast_1d(ee)],
            "spectral": float(sv), "spectral_err": float(se),
            "period_strength": ps.strength, "period_shows": ps.shows,
            "dominant_period": ps.dominant, "band": ps.band, "n_runs": int(runs.shape[0])}


# ------------------------------------------------------------------------ the tests of verdicts
#: appended to a criterion that was set after a full run of the study had been seen
REVISED = " (Criterion changed after a full run.)"

class ZTest(NamedTuple):
    """A measured value against an expected one: z = (m − e)/√(σ_m² + σ_e²), its two-sided p
    value (normal), and the effect: ``excess`` = m − e ± ``excess_err``, ``relative`` = m/e − 1."""

    z: float
    p: float
    excess: float
    excess_err: float
    relative: float


def z_test(measured: float, error: float, expected: float, expected_error: float = 0.0
           ) -> ZTest:
    """z score of ``measured`` ± ``error`` against ``expected`` ± ``expected_error``
    (NaN when the combined error is not > 0)."""
    from scipy.stats import norm

    d = float(measured) - float(expected)
    se = math.hypot(float(error), float(expected_error))
    z = d / se if se > 0 and math.isfinite(se) else math.nan
    p = float(2.0 * norm.sf(abs(z))) if math.isfinite(z) else math.nan
    rel = d / float(expected) if expected else math.nan
    return ZTest(z, p, d, se, rel)


def two_proportion_z(p1: float, p2: float, n1: int, n2: int) -> float:
    """z of the difference p1 − p2 of two fractions of n1 and n2 runs, with the pooled
    standard error √(p̄(1 − p̄)(1/n1 + 1/n2)); 0 when both fractions are 0 or both 1."""
    pool = (p1 * n1 + p2 * n2) / (n1 + n2)
    se = math.sqrt(pool * (1.0 - pool) * (1.0 / n1 + 1.0 / n2))
    return (p1 - p2) / se if se > 0 else 0.0


def critical_z(tests: int, level: float = 0.05) -> float:
    """Two-sided critical |z| of ``tests`` simultaneous tests at family-wise ``level``
    (Bonferroni): Φ⁻¹(1 − level/(2 tests)); 1.96 for one test at 5 %."""
    from scipy.stats import norm

    if tests < 1 or not 0 < level < 1:
        raise AnalysisError(f"tests = {tests!r} (valid >= 1) and level = {level!r} (valid "
                            "(0, 1))")
    return float(norm.isf(level / (2.0 * tests)))


class Homogeneity(NamedTuple):
    """Are values with errors one common value? Weighted mean ± error, χ², dof, p = P(χ² ≥)."""

    mean: float
    error: float
    chi2: float
    dof: int
    p: float


def homogeneity(values, errors) -> Homogeneity:
    """χ² test that ``values`` ± ``errors`` (all > 0) share one mean (the weighted mean)."""
    from scipy.stats import chi2 as chi2_dist

    v = np.asarray(values, dtype=float)
    e = np.asarray(errors, dtype=float)
    if v.ndim != 1 or v.shape != e.shape or v.size < 2:
        raise AnalysisError(f"values and errors must be 1-D of one length >= 2, got shapes "
                            f"{v.shape} and {e.shape}")
    if not np.all(e > 0):
        raise AnalysisError("errors must all be > 0")
    w = 1.0 / e ** 2
    m = float(np.sum(w * v) / np.sum(w))
    c = float(np.sum(w * (v - m) ** 2))
    dof = v.size - 1
    return Homogeneity(m, float(1.0 / math.sqrt(np.sum(w))), c, dof,
                       float(chi2_dist.sf(c, dof)))
