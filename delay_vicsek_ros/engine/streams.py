"""The random streams of a run: four ``numpy.random.Generator`` spawned from its seed.

``SeedSequence(seed).spawn(4)`` gives (initial condition, leaders, noise, variant); a spawned
child depends only on its index, so the first three are those of ``spawn(3)`` and a model variant
drawing from the fourth shifts none of the paper's streams.
"""
from __future__ import annotations

import numpy as np

__all__ = ["streams", "variant_stream"]


def streams(seed: int) -> tuple[np.random.Generator, ...]:
    """(initial condition, leaders, noise, variant) Generators of ``seed``."""
    return tuple(np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(4))


def variant_stream(seed: int) -> np.random.Generator:
    """The seed's fourth stream, from which the model variants draw (τ_i)."""
    return streams(seed)[3]
