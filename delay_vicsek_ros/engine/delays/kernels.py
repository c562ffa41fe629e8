"""Memory kernels: the neighbour term is a weighted sum over past steps,

    s_i = h_i(t) + Σ_{k=0..K} w_k S_i(t − k),   S_i(s) = Σ_{j≠i} n_ij(s) w_j h_j(s),   Σ w_k = 1.

Lags are integers (steps); m = ``kernel_mean`` is the mean lag Σ k w_k (exactly for delta and the
untruncated exponential; up to the truncation for the others).

* ``delta``: w_k = δ_{k m} (m an integer): the paper's model with τ = m, bit for bit.
* ``exponential``: w_k = (1 − a) a^k, a = m / (1 + m) (a discretised exponential, the geometric
  law with mean m). ``kernel_cutoff`` = 0 (default): untruncated, computed by the exact recursion
  E(t) = a E(t−1) + (1 − a) S(t) — O(N) per step and no ring; the history t < 0 enters through
  E(−1), built from the straight-motion history back to the lag H where a^H < 1e-16.
  ``kernel_cutoff`` = K > 0: truncated at K and renormalised, computed as a sum over the ring.
* ``erlang``: w_k = C(k+α−1, k) (1 − a)^α a^k, a = m / (α + m), α = ``kernel_shape`` an integer:
  the discrete Erlang (negative binomial) kernel, α geometric stages in series -- the discrete
  twin of a gamma law with integer shape (mean m, peak near m (α − 1)/α). ``kernel_cutoff`` = 0:
  untruncated, by the exact cascade of α recursions E_s(t) = a E_s(t−1) + (1 − a) E_{s−1}(t),
  E_0 = S -- O(α N) per step, no ring; K > 0: truncated at K, renormalised, over the ring.
* ``gamma``: w_k ∝ F(k + ½) − F(k − ½) (F(−½) := 0), F the gamma distribution's CDF with shape
  α = ``kernel_shape`` and scale m/α (mean m, a peak at m (α − 1)/α for α > 1); truncated at
  K = ``kernel_cutoff`` or, for 0, at the first K whose tail 1 − F(K + ½) < 1e-9; renormalised.
* ``list``: w_k from ``kernel_weights`` (k = 0, 1, ...); they must sum to 1 (|Σ − 1| <= 1e-9).

Cost: the ring kernels cost one neighbour sum per step plus K' (N, 2) multiply-adds, K' the
number of non-zero weights (:func:`.ring.convolve`); the recursions cost one neighbour sum plus
α (N, 2) updates.
"""
from __future__ import annotations

import math

import numpy as np

from ...spec import Field, ParameterError, Spec, parse_list
from ..parts import MEMORY_KERNELS, MemoryKernel
from .distributions import MAX_DELAY, MAX_RING_BYTES

__all__ = ["kernel_weights", "kernel_recursion", "history_lags"]

KERNEL_MEAN = Field("kernel_mean", 0.0, Spec("m", "mean lag of the memory kernel (delta: its lag)",
                                             "steps", low=0.0, high=MAX_DELAY))
KERNEL_SHAPE = Field("kernel_shape", 2.0, Spec("α", "shape of memory_kernel = gamma (1: "
                                                    "exponential-like)", low=0.0, high=1e3,
                                               low_open=True))
KERNEL_CUTOFF = Field("kernel_cutoff", 0, Spec("K", "largest lag of exponential (0: untruncated, "
                                                    "by recursion) and gamma (0: tail < 1e-9)",
                                               "steps", low=0, high=MAX_DELAY))
KERNEL_WEIGHTS = Field("kernel_weights", "", Spec("w_k", "kernel weights w_0, w_1, ... for "
                                                         "memory_kernel = list (sum 1)",
                                                  items="float", item_low=0.0,
                                                  item_high=1.0))
SUM_TOLERANCE = 1e-9
GAMMA_TAIL = 1e-9
HISTORY_TAIL = 1e-16


def kernel_weights(params) -> np.ndarray | None:
    """(K+1,) weights w_k of the run's memory kernel, or None (memory_kernel = none)."""
    return MEMORY_KERNELS[params.memory_kernel].weights(params)


def kernel_recursion(params) -> tuple[float, int] | None:
    """(a, α) of the exact recursive kernels, or None when the kernel is a sum over the ring."""
    k = MEMORY_KERNELS[params.memory_kernel]
    return None if k.recursion is None else k.recursion(params)


def _cascade_log_weights(a: float, stages: int, lags: np.ndarray) -> np.ndarray:
    """log w_k of the cascade of ``stages`` geometric filters: C(k+α−1, k) (1 − a)^α a^k."""
    from scipy.special import gammaln

    return (gammaln(lags + stages) - gammaln(stages) - gammaln(lags + 1.0)
            + stages * math.log1p(-a) + lags * math.log(a))


def history_lags(decay: float, stages: int = 1) -> int:
    """H beyond which the recursive kernel's weights sum to less than HISTORY_TAIL: how far
    back the filtered sums E_s(−1) read the straight-motion history (MAX_DELAY + 1 if beyond)."""
    if decay <= 0.0:
        return 1
    if stages == 1:
        return max(1, int(math.ceil(math.log(HISTORY_TAIL) / math.log(decay))))
    k = np.arange(MAX_DELAY + 2, dtype=np.float64)
    ratio = decay * (k + stages) / (k + 1.0)          # w_{k+1} / w_k, falling below 1
    with np.errstate(divide="ignore"):
        bound = _cascade_log_weights(decay, stages, k) - np.log1p(-np.minimum(ratio, 1.0))
    ok = np.flatnonzero((ratio < 1.0) & (bound < math.log(HISTORY_TAIL)))
    return int(ok[0]) if ok.size else MAX_DELAY + 1


def _a(p) -> float:
    return p.kernel_mean / (1.0 + p.kernel_mean)


def _exponential(p):
    a = _a(p)
    K = p.kernel_cutoff if p.kernel_cutoff > 0 else history_lags(a)
    w = (1.0 - a) * a ** np.arange(K + 1, dtype=np.float64)
    return w / w.sum()


def _erlang_a(p) -> float:
    return p.kernel_mean / (p.kernel_shape + p.kernel_mean)


def _erlang(p):
    a, stages = _erlang_a(p), int(p.kernel_shape)
    if a == 0.0:
        return np.ones(1)
    K = p.kernel_cutoff if p.kernel_cutoff > 0 else history_lags(a, stages)
    w = np.exp(_cascade_log_weights(a, stages, np.arange(K + 1, dtype=np.float64)))
    return w / w.sum()


def _gamma_cdf(x, shape, scale):
    from scipy.special import gammainc   # (scipy is imported lazily, as elsewhere)

    return gammainc(shape, np.maximum(x, 0.0) / scale)


def _gamma_cutoff(p) -> int:
    if p.kernel_cutoff > 0:
        return p.kernel_cutoff
    shape, scale = p.kernel_shape, p.kernel_mean / p.kernel_shape
    K = max(1, int(math.ceil(p.kernel_mean)))
    while 1.0 - float(_gamma_cdf(K + 0.5, shape, scale)) >= GAMMA_TAIL:
        if K > MAX_DELAY:
            break
        K *= 2
    lo, hi = 0, K              # the first K with tail < GAMMA_TAIL
    while lo < hi:
        mid = (lo + hi) // 2
        if 1.0 - float(_gamma_cdf(mid + 0.5, shape, scale)) < GAMMA_TAIL:
            hi = mid
        else:
            lo = mid + 1
    return lo


def _gamma(p):
    K = _gamma_cutoff(p)
    edges = np.arange(K + 2, dtype=np.float64) - 0.5
    F = _gamma_cdf(edges, p.kernel_shape, p.kernel_mean / p.kernel_shape)
    w = np.diff(F)
    return w / w.sum()


def _delta(p):
    w = np.zeros(int(p.kernel_mean) + 1)
    w[-1] = 1.0
    return w


def _list(p):
    return np.array(parse_list("kernel_weights", p.kernel_weights, "float"), dtype=np.float64)


def _check(p) -> None:
    kern = p.memory_kernel
    if kern != "none" and p.delay != 0:
        raise ParameterError(f"parameter 'delay' = {p.delay} with memory_kernel = {kern!r}: the "
                             "kernel gives the delays, valid: delay = 0")
    n_items = len(parse_list("kernel_weights", p.kernel_weights, "float"))
    if kern != "list" and n_items:
        raise ParameterError(f"parameter 'kernel_weights' is set but memory_kernel = {kern!r}: "
                             "set memory_kernel = 'list' or leave kernel_weights empty")
    if kern == "delta" and p.kernel_mean != int(p.kernel_mean):
        raise ParameterError(f"parameter 'kernel_mean' = {p.kernel_mean:g} must be an integer "
                             "number of steps for memory_kernel = 'delta'")
    if kern == "gamma" and p.kernel_mean <= 0:
        raise ParameterError("parameter 'kernel_mean' = 0 with memory_kernel = 'gamma': valid "
                             f"range (0, {MAX_DELAY}]")
    if kern == "list":
        w = _list(p)
        if n_items == 0 or abs(float(w.sum()) - 1.0) > SUM_TOLERANCE:
            raise ParameterError(f"parameter 'kernel_weights' must sum to 1 (within "
                                 f"{SUM_TOLERANCE:g}), got sum {float(w.sum())!r} of {n_items} "
                                 "weights")
    if kern == "erlang" and (p.kernel_shape != int(p.kernel_shape) or p.kernel_shape > 100):
        raise ParameterError(f"parameter 'kernel_shape' = {p.kernel_shape:g} must be an integer "
                             "number of stages in [1, 100] for memory_kernel = 'erlang'")
    if kern == "erlang" and p.kernel_cutoff == 0 and \
            history_lags(_erlang_a(p), int(p.kernel_shape)) > MAX_DELAY:
        raise ParameterError(f"parameter 'kernel_mean' = {p.kernel_mean:g} is too long for the "
                             f"untruncated erlang kernel (history > {MAX_DELAY} steps): "
                             "lower it or set kernel_cutoff")
    if kern == "exponential" and p.kernel_cutoff == 0 and history_lags(_a(p)) > MAX_DELAY:
        raise ParameterError(f"parameter 'kernel_mean' = {p.kernel_mean:g} is too long for the "
                             f"untruncated exponential kernel (history > {MAX_DELAY} steps): "
                             f"valid range [0, {MAX_DELAY / -math.log(HISTORY_TAIL) - 1:.0f}], "
                             "or set kernel_cutoff")
    if kern == "gamma" and p.kernel_cutoff == 0 and _gamma_cutoff(p) > MAX_DELAY:
        raise ParameterError(f"memory_kernel = 'gamma' with kernel_mean = {p.kernel_mean:g}, "
                             f"kernel_shape = {p.kernel_shape:g} has a tail beyond "
                             f"{MAX_DELAY} steps: set kernel_cutoff <= {MAX_DELAY}")
    if kern in ("delta", "gamma", "list") or (kern in ("exponential", "erlang")
                                               and p.kernel_cutoff > 0):
        depth = len(MEMORY_KERNELS[kern].weights(p))
        if depth * p.n_particles * 16 > MAX_RING_BYTES:
            raise ParameterError(
                f"memory_kernel = {kern!r}: {depth} lags with n_particles = {p.n_particles} "
                f"need a ring of {depth * p.n_particles * 16 / 2**30:.1f} GiB > "
                f"{MAX_RING_BYTES / 2**30:.0f} GiB: shorten the kernel (kernel_cutoff)")


MEMORY_KERNELS.register(MemoryKernel("none", "no kernel: the delay distribution decides",
                                     lambda p: None, check=_check))
MEMORY_KERNELS.register(MemoryKernel("delta", "w_k = δ(k, kernel_mean): delay kernel_mean",
                                     _delta, fields=(KERNEL_MEAN,)))
MEMORY_KERNELS.register(MemoryKernel(
    "exponential", "w_k = (1-a) a^k, a = m/(1+m)", _exponential,
    recursion=lambda p: (_a(p), 1) if p.kernel_cutoff == 0 else None,
    fields=(KERNEL_MEAN, KERNEL_CUTOFF)))
MEMORY_KERNELS.register(MemoryKernel(
    "erlang", "α = kernel_shape geometric stages in series (negative binomial), mean m",
    _erlang,
    recursion=lambda p: (_erlang_a(p), int(p.kernel_shape)) if p.kernel_cutoff == 0 else None,
    fields=(KERNEL_MEAN, KERNEL_SHAPE, KERNEL_CUTOFF)))
MEMORY_KERNELS.register(MemoryKernel(
    "gamma", "discretised gamma law, mean kernel_mean, shape kernel_shape", _gamma,
    fields=(KERNEL_MEAN, KERNEL_SHAPE, KERNEL_CUTOFF)))
MEMORY_KERNELS.register(MemoryKernel("list", "w_k from kernel_weights", _list,
                                     fields=(KERNEL_WEIGHTS,)))
