"""The paper's open questions as studies: ``delay-vicsek explore STUDY|all``.

Every study (:class:`StudyDef`) mirrors a :class:`~..figures.FigureDef` — four functions of a
size configuration ``cfg`` (``smoke`` for the tests, ``quick`` for minutes, ``full`` for a
referee's statistics) — plus what makes it a *question*: the question itself, the expectation
quoted from the paper (or the cited work), and the criterion of each verdict, which is written in
the study's code (``claims``), before any number exists. The verdicts are ``supported``,
``not supported`` or ``inconclusive`` (:data:`~..claims.STUDY_VERDICTS`).

* ``tasks(cfg)``  -> ``{name: Task}``; ``compute(cfg, runs)`` -> result dict;
  ``claims(cfg, result)`` -> list of :class:`~..claims.Claim` (with ``criterion``);
  ``plot(cfg, result, path)`` -> the PNG.

The reductions the studies share are ROS-free functions in :mod:`.reductions`; the variant
parameters they set are written in one module, :mod:`.variants`.
"""
from __future__ import annotations

from .registry import REGISTRY, SIZES, StudyDef

__all__ = ["StudyDef", "REGISTRY", "NAMES", "SIZES", "get"]
get = REGISTRY.get


# the order of OUTLOOK.md
NAMES = ("spikes", "distributed_response", "inertia", "topological", "hierarchy",
         "recovery_law", "transition", "memory", "superspreaders")
