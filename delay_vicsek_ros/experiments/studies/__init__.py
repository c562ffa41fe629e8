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
* ``requires``: the parameter keys (model variants) the study needs; a study whose
  keys the schema does not know is skipped with a message naming them (:func:`missing_keys`).

The reductions the studies share are ROS-free functions in :mod:`.reductions`; the variant
parameter keys they use are in one table, :mod:`.variants`.
"""
from __future__ import annotations

from .registry import REGISTRY, SIZES, StudyDef

__all__ = ["StudyDef", "REGISTRY", "NAMES", "SIZES", "get", "missing_keys"]
get = REGISTRY.get


def missing_keys(study: StudyDef) -> list[str]:
    """The parameter keys ``study`` needs that the schema does not know (empty: it can run)."""
    from ...params import SCHEMA

    return [k for k in study.requires if k not in SCHEMA]


# the order of OUTLOOK.md
NAMES = ("spikes", "distributed_response", "inertia", "topological", "hierarchy",
         "recovery_law", "transition", "memory", "superspreaders")
