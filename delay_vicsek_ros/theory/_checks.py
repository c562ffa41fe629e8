"""Input checks of the theory package: one place, one error type.

Every check raises :class:`delay_vicsek_ros.params.ParameterError` (a ``ValueError``) whose message
names the parameter, the offending value and the valid range.
"""
from __future__ import annotations

import math
import numbers

import numpy as np

from ..params import ParameterError

__all__ = ["ParameterError", "check_int", "check_real", "check_real_array", "check_generator",
           "check_n_particles", "check_delay", "check_noise", "check_turn_angle"]


def check_int(name: str, value, low: int, high: int | None = None) -> int:
    """``value`` as an ``int`` in ``[low, high]`` (``high = None``: no upper bound).

    Integral floats (``3.0``) are accepted; ``bool``, NaN, infinities and non-integral numbers are
    not.
    """
    rng = f"[{low}, {'inf' if high is None else high}]"
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise ParameterError(f"parameter '{name}' must be an integer in {rng}, got {value!r}")
    if not isinstance(value, numbers.Integral):
        v = float(value)
        if not math.isfinite(v) or v != math.floor(v):
            raise ParameterError(f"parameter '{name}' must be an integer in {rng}, got {value!r}")
    iv = int(value)
    if iv < low or (high is not None and iv > high):
        raise ParameterError(f"parameter '{name}' = {iv} is out of range: valid range {rng}")
    return iv


def check_real(name: str, value, low: float | None = None, high: float | None = None, *,
               low_open: bool = False, low_text: str | None = None,
               high_text: str | None = None) -> float:
    """``value`` as a finite ``float`` in ``[low, high]`` (``(low, high]`` if ``low_open``)."""
    lo = low_text or ("-inf" if low is None else f"{low:g}")
    hi = high_text or ("inf" if high is None else f"{high:g}")
    rng = f"{'(' if low_open else '['}{lo}, {hi}]"
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise ParameterError(f"parameter '{name}' must be a real number in {rng}, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ParameterError(f"parameter '{name}' must be finite, in {rng}; got {value!r}")
    if low is not None and (v <= low if low_open else v < low):
        raise ParameterError(f"parameter '{name}' = {v!r} is out of range: valid range {rng}")
    if high is not None and v > high:
        raise ParameterError(f"parameter '{name}' = {v!r} is out of range: valid range {rng}")
    return v


def check_real_array(name: str, value, *, min_size: int = 1) -> np.ndarray:
    """``value`` as a finite float64 array (any shape) with at least ``min_size`` elements."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"parameter '{name}' must be an array of real numbers: {exc}") from exc
    if arr.size < min_size:
        raise ParameterError(
            f"parameter '{name}' must hold at least {min_size} value(s), got {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"parameter '{name}' must be finite (no NaN or inf): got {value!r}")
    return arr


def check_generator(name: str, value) -> np.random.Generator:
    """An explicit :class:`numpy.random.Generator` (no global RNG, no bare seeds)."""
    if not isinstance(value, np.random.Generator):
        raise ParameterError(
            f"parameter '{name}' must be a numpy.random.Generator (e.g. "
            f"numpy.random.default_rng(seed)), got {type(value).__name__}")
    return value


# ------------------------------------------------- the mean-field model's parameters (N, τ, η, φ)
def check_n_particles(n_particles) -> int:
    """N, an integer >= 2."""
    return check_int("n_particles", n_particles, 2)


def check_delay(delay) -> int:
    """τ in steps, an integer >= 0."""
    return check_int("delay", delay, 0)


def check_noise(noise) -> float:
    """η in rad, in [0, pi]."""
    return check_real("noise", noise, 0.0, math.pi, high_text="pi")


def check_turn_angle(turn_angle) -> float:
    """φ in rad per step, in [-pi, pi]."""
    return check_real("turn_angle", turn_angle, -math.pi, math.pi, low_text="-pi",
                      high_text="pi")
