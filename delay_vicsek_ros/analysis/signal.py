"""Signal propagation from a turned leader (Sec. V, Figs. 4-7).

Symbols and conventions
-----------------------
* θ_i(t) heading angle of particle i at step t (rad), unwrapped over time; ``angles`` (T, N)
  from ``observables.heading_angles`` with ``angles[k]`` at step k (step 0 = the leader's kick,
  which the engine applies to the state of step 0 itself).
* θ̇_i(t) turning rate, the signal strength (rad/step); ``rates = observables.turning_rates(
  angles)`` (T−1, N) is the *backward* difference θ(t) − θ(t−1), so ``rates[k]`` is θ̇ at step
  k + 1. That is the ``first_step=1`` default of :func:`signal_times`: a particle whose heading
  jumps between steps s−1 and s has T_i = s. With delay τ the first followers move at step τ + 1.
* d_i the distance of particle i from the leader, both at t = 0 (Sec. V.A; the paper keeps this
  definition for moving flocks, and the slopes it quotes, ≈ v0 sin φ, are consistent with it):
  :func:`initial_distances`. Lengths are in units of R.
* Runs are stacked on a leading axis: distances (R, N), signal times (R, N), quantities
  (R, N, T) (time last, so ``quantity[..., k]`` lines up with ``distances``).
* ⟨·⟩_nn (Sec. V.A): pool all N·N_runs points, sort them by d_i, and take a sliding average over
  ``window`` = N_runs neighbouring points (:func:`nn_average`).
"""
from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from ._checks import (AnalysisError, as_bool_array, as_float_array, check_fit_range, check_int,
                      check_real, check_window)

__all__ = [
    "NNAverage", "HalfPlanes", "Dispersion", "Profile", "LinearFit", "PowerLawFit",
    "initial_distances", "half_plane_masks", "nn_average", "signal_times", "smooth_rates",
    "dispersion_relation", "profile_vs_distance", "dispersion_slope", "diffusive_exponent",
]


class NNAverage(NamedTuple):
    """Sliding averages over the key-sorted data: ``keys`` (M−w+1,), ``values`` (M−w+1[, T])."""

    keys: np.ndarray
    values: np.ndarray


class HalfPlanes(NamedTuple):
    """Boolean masks (R, N) of the particles initially in the upper / lower half-plane."""

    upper: np.ndarray
    lower: np.ndarray


class Dispersion(NamedTuple):
    """The dispersion relation of Fig. 7: ⟨T_i⟩_nn (steps) against ⟨d_i⟩_nn (R), both (M−w+1,)."""

    times: np.ndarray
    distances: np.ndarray


class Profile(NamedTuple):
    """⟨q_i(t)⟩_nn vs ⟨d_i⟩_nn (Figs. 4-5): ``distances`` (M'), ``values`` (M', K) at ``steps``
    (K,) — or ``values`` (M',) and ``steps`` None for a time-independent quantity."""

    distances: np.ndarray
    values: np.ndarray
    steps: np.ndarray | None


class LinearFit(NamedTuple):
    """d = slope · T + intercept (least squares) with standard errors and the points used."""

    slope: float
    intercept: float
    slope_error: float
    intercept_error: float
    n_points: int


class PowerLawFit(NamedTuple):
    """d = prefactor · T^exponent (least squares in log-log) with the exponent's standard error."""

    exponent: float
    prefactor: float
    exponent_error: float
    n_points: int


# --------------------------------------------------------------------------- geometry at t = 0
def _leader_positions(pos: np.ndarray, leader_index: Any, leader_position: Any) -> np.ndarray:
    """Leader positions (R, 2) for positions (R, N, 2) from exactly one of index / position."""
    r, n = pos.shape[:2]
    if (leader_index is None) == (leader_position is None):
        raise AnalysisError("give exactly one of leader_index (int or (R,) ints) and "
                            "leader_position ((2,) or (R, 2))")
    if leader_index is not None:
        idx = np.asarray(leader_index)
        if idx.dtype.kind not in "iu":
            raise AnalysisError(f"leader_index must be integer(s), got dtype {idx.dtype}")
        idx = np.broadcast_to(idx, (r,)) if idx.ndim == 0 else idx
        if idx.shape != (r,):
            raise AnalysisError(f"leader_index has shape {idx.shape}, expected () or ({r},)")
        if np.any((idx < 0) | (idx >= n)):
            raise AnalysisError(f"leader_index out of range: valid range [0, {n - 1}]")
        return pos[np.arange(r), idx]
    lp = as_float_array("leader_position", leader_position, ndim=(1, 2))
    lp = np.broadcast_to(lp, (r, 2)) if lp.shape == (2,) else lp
    if lp.shape != (r, 2):
        raise AnalysisError(f"leader_position has shape {lp.shape}, expected (2,) or ({r}, 2)")
    return lp


def _offsets(initial_positions: Any, leader_index: Any, leader_position: Any,
             box_length: Any) -> tuple[np.ndarray, bool]:
    pos = as_float_array("initial_positions", initial_positions, ndim=(2, 3))
    single = pos.ndim == 2
    if single:
        pos = pos[None]
    if pos.shape[-1] != 2:
        raise AnalysisError(f"initial_positions must end in an axis of 2 (x, y), got shape "
                            f"{pos.shape[1:] if single else pos.shape}")
    lead = _leader_positions(pos, leader_index, leader_position)
    off = pos - lead[:, None, :]
    if box_length is not None:
        box = check_real("box_length", box_length, 0.0, low_open=True)
        off = off - box * np.round(off / box)
    return off, single


def initial_distances(initial_positions: Any, leader_index: Any = None,
                      leader_position: Any = None, box_length: float | None = None) -> np.ndarray:
    """d_i = |r_i(0) − r_L(0)| (Sec. V), in units of R.

    ``initial_positions`` (R, N, 2) (or (N, 2) for one run) at t = 0; the leader by
    ``leader_index`` (int or (R,)) or ``leader_position`` ((2,) or (R, 2)). ``box_length``: use
    the minimum image in a periodic box. Returns (R, N) (or (N,)); the leader itself has d = 0.
    """
    off, single = _offsets(initial_positions, leader_index, leader_position, box_length)
    d = np.hypot(off[..., 0], off[..., 1])
    return d[0] if single else d


def half_plane_masks(initial_positions: Any, leader_index: Any = None,
                     leader_position: Any = None, normal: Any = (0.0, 1.0),
                     box_length: float | None = None) -> HalfPlanes:
    """Particles in the upper / lower half-plane relative to the leader at t = 0 (Fig. 7d).

    ``upper`` = (r_i(0) − r_L(0)) · n > 0 and ``lower`` = ... < 0, with n = ``normal`` (normalised).
    The default n = (0, 1) fits the paper's set-up: the flock moves along +x and the leader turns
    by φ > 0 (counter-clockwise) toward +y, i.e. into the upper ("positive direction") half; for
    φ < 0 pass ``normal=(0, -1)``. Particles exactly on the line, the leader included, are in
    neither mask. Shapes as :func:`initial_distances`.
    """
    off, single = _offsets(initial_positions, leader_index, leader_position, box_length)
    nv = as_float_array("normal", normal, ndim=1)
    if nv.shape != (2,) or not np.hypot(*nv) > 0:
        raise AnalysisError(f"normal must be a non-zero 2-vector, got {normal!r}")
    proj = off @ (nv / np.hypot(*nv))
    up, low = proj > 0, proj < 0
    return HalfPlanes(up[0], low[0]) if single else HalfPlanes(up, low)


# --------------------------------------------------------------------------- ⟨·⟩_nn
def _sliding_mean(x: np.ndarray, window: int) -> np.ndarray:
    """Valid-part moving average along axis 0 (cumulative sums of the centred data)."""
    ref = x.mean(axis=0)
    c = np.cumsum(x - ref, axis=0)
    c = np.concatenate([np.zeros((1,) + x.shape[1:]), c], axis=0)
    return (c[window:] - c[:-window]) / window + ref


def nn_average(keys: Any, values: Any, window: int) -> NNAverage:
    """The ⟨·⟩_nn average of Sec. V.A: sort by key, then a sliding mean of ``window`` points.

    All M points are sorted by ``keys`` (stable sort, so ties keep their input order); output
    point j is the plain mean of sorted points j..j+window−1, for both the keys and the values
    (each column of a 2-D ``values`` separately). Only the *valid* part is returned — no padding
    or shrinking windows at the edges — so there are M − window + 1 points, the first one
    averaging the ``window`` smallest keys. ``window = 1`` just sorts. The paper uses
    window = N_runs on M = N · N_runs points.

    Parameters
    ----------
    keys : (M,) e.g. distances d_i (R). values : (M,) or (M, T) e.g. θ_i(t), θ̇_i(t) or T_i.
    window : int in [1, M].
    """
    k = as_float_array("keys", keys, ndim=1)
    v = as_float_array("values", values, ndim=(1, 2))
    if v.shape[0] != k.shape[0]:
        raise AnalysisError(f"values has {v.shape[0]} rows but keys has {k.shape[0]} points")
    w = check_window(window, k.shape[0])
    order = np.argsort(k, kind="stable")
    return NNAverage(_sliding_mean(k[order], w), _sliding_mean(v[order], w))


def _pooled(distances: Any, other: np.ndarray, other_name: str, mask: Any,
            trailing: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    d = as_float_array("distances", distances, ndim=(1, 2))
    lead = other.shape[: other.ndim - trailing]
    if lead != d.shape:
        raise AnalysisError(f"{other_name} has shape {other.shape}, which does not match "
                            f"distances {d.shape}")
    sel = np.ones(d.shape, dtype=bool) if mask is None else as_bool_array("mask", mask, d.shape)
    if not sel.any():
        raise AnalysisError("mask selects no data points")
    return d, d[sel], other[sel]


def _default_window(d: np.ndarray, window: Any, n_points: int) -> int:
    if window is None:
        if d.ndim != 2:
            raise AnalysisError("window is required for 1-D distances (the paper uses N_runs)")
        window = d.shape[0]
    return check_window(window, n_points)


# --------------------------------------------------------------------------- signal times
def signal_times(rates: Any, first_step: int = 1, *, axis: int = 0,
                 absolute: bool = False, threshold: float | None = None) -> np.ndarray:
    """Signal arrival times T_i = argmax_t θ̇_i(t) (Sec. V.B), in steps.

    ``rates`` has time along ``axis`` (default 0: (T', N) as from ``turning_rates``; use
    ``axis=1`` for a stack (R, T', N)). ``rates`` index k is step ``k + first_step``; the default
    ``first_step=1`` matches backward differences of angles recorded from step 0 (see the module
    docstring). The maximum of the signed rate is used (the leader turns by φ > 0); ``absolute``
    uses |θ̇| instead. Ties go to the earliest step, so a particle the signal never reached (all
    rates 0, e.g. a held leader) gets ``first_step``; with ``threshold`` set, particles whose
    maximum is <= threshold get -1 instead (mask them with ``times >= 0``). Returns int64 with
    ``axis`` removed.
    """
    x = as_float_array("rates", rates)
    if x.ndim == 0:
        raise AnalysisError("rates must have a time axis")
    ax = check_int("axis", axis, -x.ndim, x.ndim - 1)
    first = check_int("first_step", first_step)
    y = np.abs(x) if absolute else x
    times = np.argmax(y, axis=ax).astype(np.int64) + first
    if threshold is not None:
        thr = check_real("threshold", threshold)
        times = np.where(np.max(y, axis=ax) > thr, times, -1)
    return times


def smooth_rates(rates: Any, width: int = 5, outlier_factor: float | None = 5.0, *,
                 axis: int = 0) -> np.ndarray:
    """The smoothing of Sec. V.B / Fig. 6: a sliding average, then outlier replacement.

    1. A centred sliding mean over ``width`` raw samples (window k − (width−1)//2 .. k + width//2;
       at the ends it shrinks to the samples available), so the result keeps the input's length
       and time stamps (a trailing window would delay every T_i by (width−1)/2 steps).
    2. Per particle, smoothed values with |s(t)| > ``outlier_factor`` · |⟨θ̇_i(t)⟩_t| — the time
       average of the raw rates over the whole given interval — are outliers and are replaced by
       the mean of the nearest non-outlier neighbours on either side (one side at the ends).
       ``outlier_factor=None`` skips this step. A series whose every value is an outlier is left
       as smoothed.

    ``rates``: time along ``axis`` (default 0), any other axes are independent series.
    Returns an array of the same shape (rad/step).
    """
    x = as_float_array("rates", rates)
    if x.ndim == 0:
        raise AnalysisError("rates must have a time axis")
    ax = check_int("axis", axis, -x.ndim, x.ndim - 1)
    n_t = x.shape[ax]
    width = check_window(width, n_t, "width")
    xt = np.moveaxis(x, ax, 0)
    shape = xt.shape
    flat = xt.reshape(n_t, -1)
    c = np.concatenate([np.zeros((1, flat.shape[1])), np.cumsum(flat, axis=0)], axis=0)
    k = np.arange(n_t)
    lo = np.maximum(k - (width - 1) // 2, 0)
    hi = np.minimum(k + width // 2 + 1, n_t)
    s = (c[hi] - c[lo]) / (hi - lo)[:, None]
    if outlier_factor is not None:
        factor = check_real("outlier_factor", outlier_factor, 0.0, low_open=True)
        ref = np.abs(flat.mean(axis=0))
        out = np.abs(s) > factor * ref
        if out.any():
            good = ~out
            left = np.maximum.accumulate(np.where(good, k[:, None], -1), axis=0)
            right = np.minimum.accumulate(np.where(good, k[:, None], n_t)[::-1], axis=0)[::-1]
            cols = np.broadcast_to(np.arange(flat.shape[1]), s.shape)
            has_l, has_r = left >= 0, right < n_t
            lv = np.where(has_l, s[np.clip(left, 0, n_t - 1), cols], 0.0)
            rv = np.where(has_r, s[np.clip(right, 0, n_t - 1), cols], 0.0)
            cnt = has_l.astype(float) + has_r
            repl = np.where(cnt > 0, (lv + rv) / np.maximum(cnt, 1), s)
            s = np.where(out, repl, s)
    return np.moveaxis(s.reshape(shape), 0, ax)


# --------------------------------------------------------------------------- dispersion relation
def dispersion_relation(distances: Any, signal_times: Any, window: int | None = None,
                        mask: Any = None) -> Dispersion:
    """Dispersion relation ⟨T_i⟩_nn vs ⟨d_i⟩_nn (Sec. V.B, Fig. 7).

    All (selected) pairs (d_i, T_i) of all runs are pooled, sorted by d_i, and both are averaged
    over ``window`` neighbouring points — by default N_runs = R, the paper's choice.

    Parameters
    ----------
    distances : (R, N) d_i at t = 0 (R). signal_times : (R, N) T_i (steps) from
        :func:`signal_times`.
    window : default R (needs 2-D input). mask : (R, N) bool, e.g. a :func:`half_plane_masks`
        entry, or ``(distances > 0) & (signal_times >= 0)`` to drop the leader and the particles
        :func:`signal_times` flagged as not reached.
    Returns Dispersion(times, distances), each (M − window + 1,), M = number of selected points.
    """
    t = as_float_array("signal_times", signal_times, ndim=(1, 2))
    d, dk, tk = _pooled(distances, t, "signal_times", mask, 0)
    w = _default_window(d, window, dk.shape[0])
    avg = nn_average(dk, tk, w)
    return Dispersion(avg.values, avg.keys)


def profile_vs_distance(distances: Any, quantity: Any, window: int | None = None,
                        steps: Any = None, *, first_step: int = 0, time_axis: int = -1,
                        mask: Any = None) -> Profile:
    """⟨θ_i(t)⟩_nn or ⟨θ̇_i(t)⟩_nn against ⟨d_i⟩_nn at chosen times (Sec. V.A, Figs. 4-5).

    Parameters
    ----------
    distances : (R, N) d_i (R).
    quantity : (R, N, T) with time along ``time_axis`` (default last; pass ``time_axis=1`` for a
        stack of (T, N) series, i.e. (R, T, N)), or a time-independent (R, N).
    window : default R = N_runs.
    steps : the steps to report (K,), default all; time index = step − ``first_step``. Use
        ``first_step=0`` for angles recorded from step 0 and ``first_step=1`` for their backward
        differences (rates), so that both are addressed by the same physical step.
    mask : (R, N) bool selection of particles.
    """
    q = as_float_array("quantity", quantity, ndim=(1, 2, 3))
    first = check_int("first_step", first_step)
    d_shape = np.shape(distances)
    sel_steps = None
    if q.ndim == len(d_shape) + 1:
        ax = check_int("time_axis", time_axis, -q.ndim, q.ndim - 1)
        q = np.moveaxis(q, ax, -1)
        n_t = q.shape[-1]
        if steps is None:
            idx = np.arange(n_t)
        else:
            sv = np.asarray(steps)
            if sv.dtype.kind not in "iu" or sv.ndim > 1:
                raise AnalysisError("steps must be an integer scalar or 1-D integer array")
            idx = np.atleast_1d(sv).astype(np.int64) - first
            if idx.size == 0:
                raise AnalysisError("steps is empty")
            if np.any((idx < 0) | (idx >= n_t)):
                raise AnalysisError(f"steps out of range: valid steps [{first}, "
                                    f"{first + n_t - 1}] for {n_t} samples from first_step "
                                    f"{first}")
        q = q[..., idx]
        sel_steps = idx + first
        d, dk, qk = _pooled(distances, q, "quantity", mask, 1)
    elif steps is not None:
        raise AnalysisError("steps given but quantity has no time axis (shape matches "
                            "distances)")
    else:
        d, dk, qk = _pooled(distances, q, "quantity", mask, 0)
    w = _default_window(d, window, dk.shape[0])
    avg = nn_average(dk, qk, w)
    return Profile(avg.keys, avg.values, sel_steps)


# --------------------------------------------------------------------------- fits
def _fit_points(times: Any, distances: Any, fit_range: Any) -> tuple[np.ndarray, np.ndarray]:
    t = as_float_array("times", times, ndim=1)
    d = as_float_array("distances", distances, ndim=1)
    if t.shape != d.shape:
        raise AnalysisError(f"times has shape {t.shape} but distances has {d.shape}")
    rng = check_fit_range(fit_range)
    if rng is not None:
        keep = (t >= rng[0]) & (t <= rng[1])
        t, d = t[keep], d[keep]
    return t, d


def _ols(x: np.ndarray, y: np.ndarray, what: str) -> tuple[float, float, float, float]:
    n = x.shape[0]
    if n < 2:
        raise AnalysisError(f"{what} needs at least 2 points in the fit range, got {n}")
    xm, ym = x.mean(), y.mean()
    sxx = float(np.sum((x - xm) ** 2))
    if sxx == 0:
        raise AnalysisError(f"{what}: all times in the fit range are equal; cannot fit a slope")
    slope = float(np.sum((x - xm) * (y - ym)) / sxx)
    icpt = float(ym - slope * xm)
    if n > 2:
        s2 = float(np.sum((y - icpt - slope * x) ** 2)) / (n - 2)
        se = math.sqrt(s2 / sxx)
        ie = math.sqrt(s2 * (1.0 / n + xm * xm / sxx))
    else:
        se = ie = math.nan
    return slope, icpt, se, ie


def dispersion_slope(times: Any, distances: Any, fit_range: Any = None) -> LinearFit:
    """Signal speed: slope of ⟨d⟩_nn = slope · ⟨T⟩_nn + intercept (Sec. V.B), in R/step.

    ``times``, ``distances`` (M,) e.g. a :class:`Dispersion`; ``fit_range`` = (T_min, T_max)
    inclusive (None for either end = open). The paper: ≈ 0.01 for v0 = 0.1, τ = 5, 20 (≈ v0 sin φ)
    and ≈ 0.4 for v0 = 0.5.
    """
    t, d = _fit_points(times, distances, fit_range)
    return LinearFit(*_ols(t, d, "dispersion_slope"), t.shape[0])


def diffusive_exponent(times: Any, distances: Any, fit_range: Any = None) -> PowerLawFit:
    """Exponent β of ⟨d⟩_nn ∝ ⟨T⟩_nn^β by a log-log least-squares fit (Sec. V.B).

    β ≈ 1/2: diffusive (conductive) spreading, the τ = 0 / small-v0 case; β ≈ 1: ballistic
    (convective). Points with T <= 0 or d <= 0 (e.g. the leader) are left out of the fit.
    """
    t, d = _fit_points(times, distances, fit_range)
    pos = (t > 0) & (d > 0)
    t, d = t[pos], d[pos]
    beta, logc, be, _ = _ols(np.log(t), np.log(d), "diffusive_exponent")
    return PowerLawFit(beta, float(math.exp(logc)), be, t.shape[0])
