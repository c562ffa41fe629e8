"""Per-particle delays τ_i: particle i sees its neighbours' positions and
headings of step t − τ_i; its own heading stays undelayed.

    s_i = h_i(t) + S_i(t − τ_i),    S_i(s) = Σ_{j≠i} n_ij(s) w_j h_j(s)

τ_i is drawn once per run from the seed's fourth stream (the *variant* stream: the initial
condition, leader and noise streams are not shifted) and recorded in the bag provenance.

* ``constant``: τ_i = ``delay`` for all i (the paper's model).
* ``uniform``: integers uniform on [``delay_min``, ``delay_max``].
* ``geometric``: P(τ = k) ∝ q^k, q = m/(1+m), mean m = ``delay_mean`` (before the cut at
  ``delay_max``: draws above it are drawn again, i.e. the distribution is conditioned on
  τ ≤ delay_max).
* ``poisson``: Poisson with mean ``delay_mean``, conditioned on τ ≤ ``delay_max`` likewise.
* ``binomial``: τ_i = ``delay_min`` + Binomial(``delay_max`` − ``delay_min``, 1/2): peaked at
  the midpoint τ̄ = (τ_min + τ_max)/2, no mass outside [τ_min, τ_max] (none at lag 0 for
  τ_min ≥ 1), variance (τ_max − τ_min)/4 — the uniform law's support with a bell shape.
* ``list``: τ_i from ``delays`` (one integer per particle).
"""
from __future__ import annotations

import numpy as np

from ...spec import Field, ParameterError, Spec, parse_list
from ..parts import DELAY_DISTRIBUTIONS, DelayDistribution

__all__ = ["particle_delays", "MAX_DELAY", "MAX_RING_BYTES"]

#: the largest delay any distribution may give (the schema's bound of ``delay``)
MAX_DELAY = 100_000
#: the largest ring of past neighbour sums a run may allocate (steps × N × 16 bytes)
MAX_RING_BYTES = 4 << 30

_F = dict(unit="steps", low=0, high=MAX_DELAY)
DELAY_MIN = Field("delay_min", 0, Spec("τ_min", "smallest delay of delay_distribution = "
                                                "uniform or binomial", **_F))
DELAY_MAX = Field("delay_max", 0, Spec("τ_max", "largest delay of delay_distribution = uniform "
                                                "or binomial; cut-off of geometric and poisson",
                                       **_F))
DELAY_MEAN = Field("delay_mean", 0.0, Spec("⟨τ⟩", "mean delay of delay_distribution = geometric "
                                                  "or poisson (before the cut-off)", **_F))
DELAYS = Field("delays", "", Spec("τ_i", "one delay per particle for delay_distribution = list",
                                  "steps", items="int", item_low=0, item_high=MAX_DELAY))


def particle_delays(params, n: int, rng: np.random.Generator) -> np.ndarray:
    """(N,) int64 delays τ_i of the run (drawn from ``rng``, the variant stream)."""
    return DELAY_DISTRIBUTIONS[params.delay_distribution].draw(params, n, rng)


def _redraw_above(draw, cut: int, n: int) -> np.ndarray:
    """n draws of ``draw(size)`` conditioned on <= cut (the rejected ones are drawn again, in
    order, from the same stream)."""
    out = np.asarray(draw(n), dtype=np.int64)
    bad = np.flatnonzero(out > cut)
    while bad.size:
        out[bad] = draw(bad.size)
        bad = bad[out[bad] > cut]
    return out


def _constant(p, n, rng):
    return np.full(n, p.delay, dtype=np.int64)


def _uniform(p, n, rng):
    return rng.integers(p.delay_min, p.delay_max + 1, size=n).astype(np.int64)


def _binomial(p, n, rng):
    return p.delay_min + rng.binomial(p.delay_max - p.delay_min, 0.5, size=n).astype(np.int64)


def _geometric(p, n, rng):
    prob = 1.0 / (1.0 + p.delay_mean)
    return _redraw_above(lambda k: rng.geometric(prob, size=k) - 1, p.delay_max, n)


def _poisson(p, n, rng):
    return _redraw_above(lambda k: rng.poisson(p.delay_mean, size=k), p.delay_max, n)


def _list(p, n, rng):
    return np.array(parse_list("delays", p.delays, "int"), dtype=np.int64)


def _max_list(p):
    d = parse_list("delays", p.delays, "int")
    return max(d) if d else 0


def _check(p) -> None:
    dist = p.delay_distribution
    if dist != "constant" and p.delay != 0:
        raise ParameterError(f"parameter 'delay' = {p.delay} with delay_distribution = "
                             f"{dist!r}: the distribution gives the delays, valid: delay = 0")
    if dist != "constant" and p.memory_kernel != "none":
        raise ParameterError(f"delay_distribution = {dist!r} and memory_kernel = "
                             f"{p.memory_kernel!r} exclude each other: set one of them to "
                             "'constant' / 'none'")
    if dist in ("uniform", "binomial") and p.delay_min > p.delay_max:
        raise ParameterError(f"parameter 'delay_min' = {p.delay_min} exceeds delay_max = "
                             f"{p.delay_max}: valid range [0, {p.delay_max}]")
    if dist in ("geometric", "poisson") and p.delay_mean > p.delay_max:
        raise ParameterError(f"parameter 'delay_mean' = {p.delay_mean:g} exceeds the cut-off "
                             f"delay_max = {p.delay_max} of delay_distribution = {dist!r}: valid "
                             f"range [0, {p.delay_max}] (raise delay_max)")
    n_items = len(parse_list("delays", p.delays, "int"))
    if dist == "list" and n_items != p.n_particles:
        raise ParameterError(f"parameter 'delays' has {n_items} delays for delay_distribution = "
                             f"'list': it needs exactly n_particles = {p.n_particles}")
    if dist != "list" and n_items:
        raise ParameterError(f"parameter 'delays' is set but delay_distribution = {dist!r}: set "
                             "delay_distribution = 'list' or leave delays empty")
    if dist != "constant":
        depth = DELAY_DISTRIBUTIONS[dist].max_delay(p) + 1
        if depth * p.n_particles * 16 > MAX_RING_BYTES:
            raise ParameterError(
                f"delay_distribution = {dist!r}: the largest delay {depth - 1} with "
                f"n_particles = {p.n_particles} needs a ring of {depth} neighbour sums "
                f"({depth * p.n_particles * 16 / 2**30:.1f} GiB > "
                f"{MAX_RING_BYTES / 2**30:.0f} GiB): lower the delays")


DELAY_DISTRIBUTIONS.register(DelayDistribution(
    "constant", "τ_i = delay, the paper's model", _constant, lambda p: p.delay, check=_check))
DELAY_DISTRIBUTIONS.register(DelayDistribution(
    "uniform", "integers uniform on [delay_min, delay_max]", _uniform, lambda p: p.delay_max,
    fields=(DELAY_MIN, DELAY_MAX)))
DELAY_DISTRIBUTIONS.register(DelayDistribution(
    "binomial", "delay_min + Binomial(delay_max − delay_min, 1/2): peaked at the midpoint",
    _binomial, lambda p: p.delay_max, fields=(DELAY_MIN, DELAY_MAX)))
DELAY_DISTRIBUTIONS.register(DelayDistribution(
    "geometric", "P(k) ∝ q^k with mean delay_mean, cut at delay_max", _geometric,
    lambda p: p.delay_max, fields=(DELAY_MAX, DELAY_MEAN)))
DELAY_DISTRIBUTIONS.register(DelayDistribution(
    "poisson", "Poisson with mean delay_mean, cut at delay_max", _poisson,
    lambda p: p.delay_max, fields=(DELAY_MAX, DELAY_MEAN)))
DELAY_DISTRIBUTIONS.register(DelayDistribution(
    "list", "τ_i from delays", _list, _max_list, fields=(DELAYS,)))
