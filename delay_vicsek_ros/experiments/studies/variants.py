"""The parameters of the model variants the studies run — in one module.

The studies run model variants (per-particle delays, memory kernels, topological neighbours,
leadership and influence weights, the inertial spin model). They name the variants only through
the functions below, so a renamed key or value is fixed here, once.
"""
from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["uniform_delays", "geometric_delays", "exponential_kernel", "binomial_delays",
           "erlang_kernel", "gamma_kernel", "lag_law", "topological", "leader_weights",
           "influence_list", "inertial_spin"]


def uniform_delays(mean: int, half_width: int) -> dict[str, Any]:
    """Per-particle τ_i uniform on the integers [τ̄ − w, τ̄ + w] (w = 0: the uniform delay τ̄,
    the paper's path)."""
    if half_width == 0:
        return {"delay": int(mean)}
    return {"delay": 0, "delay_distribution": "uniform",
            "delay_min": int(mean - half_width), "delay_max": int(mean + half_width)}


def geometric_delays(mean: int, maximum: int) -> dict[str, Any]:
    """Per-particle τ_i geometric on {0, 1, ...} with mean τ̄ (truncated at ``maximum``)."""
    return {"delay": 0, "delay_distribution": "geometric", "delay_mean": float(mean),
            "delay_max": int(maximum)}


def binomial_delays(mean: int, half_width: int) -> dict[str, Any]:
    """Per-particle τ_i = τ̄ − w + Binomial(2w, 1/2): peaked at τ̄, support [τ̄ − w, τ̄ + w]."""
    if half_width == 0:
        return {"delay": int(mean)}
    return {"delay": 0, "delay_distribution": "binomial",
            "delay_min": int(mean - half_width), "delay_max": int(mean + half_width)}


def erlang_kernel(mean: float, shape: int) -> dict[str, Any]:
    """Memory kernel: ``shape`` geometric stages in series (discrete Erlang) of mean ``mean``."""
    return {"delay": 0, "memory_kernel": "erlang", "kernel_mean": float(mean),
            "kernel_shape": float(shape)}


def gamma_kernel(mean: float, shape: float) -> dict[str, Any]:
    """Memory kernel: the discretised gamma law of mean ``mean`` and shape ``shape``."""
    return {"delay": 0, "memory_kernel": "gamma", "kernel_mean": float(mean),
            "kernel_shape": float(shape)}


def lag_law(params, draws: int = 400_000) -> np.ndarray:
    """w_k, the weight of lag k in a run of ``params``: the memory kernel's weights, or the
    frequencies of ``draws`` per-particle delays from the engine's own law (a fixed seed), or
    δ_kτ for one delay."""
    from ...engine.delays.distributions import particle_delays
    from ...engine.delays.kernels import kernel_weights

    w = kernel_weights(params)
    if w is not None:
        return np.asarray(w, dtype=float)
    if params.delay_distribution == "constant":
        w = np.zeros(params.delay + 1)
        w[-1] = 1.0
        return w
    d = particle_delays(params, draws, np.random.default_rng(20240521))
    return np.bincount(d) / d.size


def exponential_kernel(mean: float) -> dict[str, Any]:
    """Memory kernel w_k ∝ exp(−k/T) with mean Σ k w_k = ``mean`` (every particle)."""
    return {"delay": 0, "memory_kernel": "exponential",
            "kernel_mean": float(mean)}


def topological(k: int = 7) -> dict[str, Any]:
    """k nearest neighbours instead of the metric radius R."""
    return {"neighbours": "topological", "n_nearest": int(k)}


def leader_weights(weight: float) -> dict[str, Any]:
    """The leaders' headings weighted w_L in their neighbours' sums (w_L = 1: the plain model)."""
    if weight == 1:
        return {}
    return {"weights": "leaders", "leader_weight": float(weight)}


def influence_list(weights) -> dict[str, Any]:
    """One influence weight w_j per particle (superspreaders)."""
    return {"weights": "list", "weight_list": ",".join(f"{float(x):g}" for x in weights)}



def inertial_spin(inertia: float, coupling: float, friction: float, temperature: float = 0.0,
                  spin_time_step: float = 1.0) -> dict[str, Any]:
    """The inertial spin model (Cavagna et al. 2015) with χ, J, η_f, T and its time step."""
    return {"dynamics": "inertial_spin", "inertia": float(inertia), "coupling": float(coupling),
            "friction": float(friction), "temperature": float(temperature),
            "spin_time_step": float(spin_time_step)}
