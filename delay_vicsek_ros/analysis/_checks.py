"""Input normalisation shared by the analysis modules (the one place where arrays are checked).

Every public function of :mod:`delay_vicsek_ros.analysis` converts its array arguments through the
helpers below, so a bad input (wrong shape, empty, NaN/inf, a window out of range) raises
:class:`AnalysisError` — a ``ValueError`` — naming the argument and what was expected.
"""
from __future__ import annotations

import numbers
from typing import Any

import numpy as np

from ..errors import UserError

__all__ = ["AnalysisError"]


class AnalysisError(UserError):
    """An analysis input is malformed: wrong shape, empty, non-finite or out of range."""


def as_float_array(name: str, x: Any, *, ndim: int | tuple[int, ...] | None = None,
                   min_size: int = 1, finite: bool = True) -> np.ndarray:
    """``x`` as a float64 array with ``ndim`` dimensions, at least ``min_size`` elements, finite."""
    try:
        arr = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError):
        raise AnalysisError(f"{name} must be an array of real numbers, got {type(x).__name__}"
                            ) from None
    if ndim is not None:
        dims = (ndim,) if isinstance(ndim, int) else tuple(ndim)
        if arr.ndim not in dims:
            want = " or ".join(str(d) for d in dims)
            raise AnalysisError(f"{name} must have {want} dimension(s), got shape {arr.shape}")
    if arr.size < min_size:
        raise AnalysisError(f"{name} is empty (shape {arr.shape}): need at least {min_size} "
                            f"value{'s' if min_size > 1 else ''}")
    if finite and not np.all(np.isfinite(arr)):
        bad = int(np.count_nonzero(~np.isfinite(arr)))
        raise AnalysisError(f"{name} contains {bad} non-finite value(s) (NaN or inf); all "
                            "values must be finite")
    return arr


def as_bool_array(name: str, x: Any, shape: tuple[int, ...]) -> np.ndarray:
    arr = np.asarray(x)
    if arr.dtype != np.bool_:
        raise AnalysisError(f"{name} must be a boolean array, got dtype {arr.dtype}")
    if arr.shape != shape:
        raise AnalysisError(f"{name} has shape {arr.shape}, expected {shape}")
    return arr


def check_int(name: str, value: Any, low: int | None = None, high: int | None = None) -> int:
    """``value`` as an int in ``[low, high]`` (inclusive)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        if isinstance(value, numbers.Real) and float(value).is_integer():
            value = int(value)
        else:
            raise AnalysisError(f"{name} must be an integer, got {value!r}")
    value = int(value)
    lo = "-inf" if low is None else str(low)
    hi = "inf" if high is None else str(high)
    if (low is not None and value < low) or (high is not None and value > high):
        raise AnalysisError(f"{name} = {value} is out of range: valid range [{lo}, {hi}]")
    return value


def check_real(name: str, value: Any, low: float | None = None, high: float | None = None, *,
               low_open: bool = False, high_open: bool = False) -> float:
    """``value`` as a finite float inside the given (closed unless ``*_open``) bounds."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise AnalysisError(f"{name} must be a real number, got {value!r}")
    value = float(value)
    rng = (f"{'(' if low_open else '['}{'-inf' if low is None else f'{low:g}'}, "
           f"{'inf' if high is None else f'{high:g}'}{')' if high_open else ']'}")
    if not np.isfinite(value):
        raise AnalysisError(f"{name} must be finite, in {rng}; got {value!r}")
    if low is not None and (value <= low if low_open else value < low):
        raise AnalysisError(f"{name} = {value:g} is out of range: valid range {rng}")
    if high is not None and (value >= high if high_open else value > high):
        raise AnalysisError(f"{name} = {value:g} is out of range: valid range {rng}")
    return value


def check_steps(steps: Any, length: int, name: str = "steps") -> np.ndarray:
    """Time stamps for a series of ``length`` samples: default ``arange(length)``, else strictly
    increasing finite values of that length (returned as float64)."""
    if steps is None:
        return np.arange(length, dtype=np.float64)
    s = as_float_array(name, steps, ndim=1)
    if s.shape[0] != length:
        raise AnalysisError(f"{name} has {s.shape[0]} entries but the series has {length} samples"
                            )
    if length > 1 and not np.all(np.diff(s) > 0):
        raise AnalysisError(f"{name} must be strictly increasing")
    return s


def check_window(window: Any, n_points: int, name: str = "window") -> int:
    """A sliding-window width in ``[1, n_points]``."""
    if isinstance(window, bool) or not isinstance(window, numbers.Integral):
        raise AnalysisError(f"{name} must be an integer in [1, {n_points}], got {window!r}")
    window = int(window)
    if window < 1:
        raise AnalysisError(f"{name} = {window} must be >= 1 (valid range [1, {n_points}])")
    if window > n_points:
        raise AnalysisError(f"{name} = {window} exceeds the number of data points {n_points} "
                            f"(valid range [1, {n_points}])")
    return window


def check_fit_range(fit_range: Any, name: str = "fit_range") -> tuple[float, float] | None:
    if fit_range is None:
        return None
    try:
        lo, hi = fit_range
    except (TypeError, ValueError):
        raise AnalysisError(f"{name} must be a pair (low, high) or None, got {fit_range!r}"
                            ) from None
    lo = -np.inf if lo is None else float(lo)
    hi = np.inf if hi is None else float(hi)
    if np.isnan(lo) or np.isnan(hi) or lo > hi:
        raise AnalysisError(f"{name} = ({lo:g}, {hi:g}) must satisfy low <= high")
    return lo, hi
