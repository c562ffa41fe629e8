"""The paper's open questions as studies (issue 13): ``delay-vicsek explore STUDY|all``.

Every study (:class:`StudyDef`) mirrors a :class:`~..figures.FigureDef` — four functions of a
size configuration ``cfg`` (``smoke`` for the tests, ``quick`` for minutes, ``full`` for a
referee's statistics) — plus what makes it a *question*: the question itself, the expectation
quoted from the paper (or the cited work), and the criterion of each verdict, which is written in
the study's code (``claims``), before any number exists. The verdicts are ``supported``,
``not supported`` or ``inconclusive`` (:data:`~..claims.STUDY_VERDICTS`).

* ``tasks(cfg)``  -> ``{name: Task}``; ``compute(cfg, runs)`` -> result dict;
  ``claims(cfg, result)`` -> list of :class:`~..claims.Claim` (with ``criterion``);
  ``plot(cfg, result, path)`` -> the PNG.
* ``requires``: the parameter keys (model variants of issue 10) the study needs; a study whose
  keys the schema does not know is skipped with a message naming them (:func:`missing_keys`).

The reductions the studies share are ROS-free functions in :mod:`.reductions`; the variant
parameter keys they use are in one table, :mod:`.variants`.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

__all__ = ["StudyDef", "REGISTRY", "NAMES", "SIZES", "get", "missing_keys"]

SIZES = ("smoke", "quick", "full")


@dataclass(frozen=True)
class StudyDef:
    label: str                      # the study's name on the command line
    number: int                     # its number in issue 13
    question: str
    source: str                     # where the expectation is stated ("Conclusion", "Sec. III")
    expectation: str                # quoted
    sizes: Mapping[str, Mapping[str, Any]]
    tasks: Callable[[Mapping[str, Any]], dict]
    compute: Callable[[Mapping[str, Any], dict], dict]
    claims: Callable[[Mapping[str, Any], dict], list]
    plot: Callable[[Mapping[str, Any], dict, str], str]
    requires: tuple[str, ...] = ()  # parameter keys of model variants it needs
    method: str = ""                # how it is measured (one paragraph for OUTLOOK.md)
    readings: tuple[str, ...] = field(default=())

    @property
    def title(self) -> str:
        return self.question

    @property
    def paper(self) -> str:
        return self.source


REGISTRY: dict[str, StudyDef] = {}


def _register(study: StudyDef) -> StudyDef:
    REGISTRY[study.label] = study
    return study


_LOADED = False


def _load() -> None:
    global _LOADED
    if _LOADED:
        return
    from . import (distributed_response, hierarchy, inertia, recovery_law,  # noqa: F401
                   spikes, topological)
    from . import memory, superspreaders, transition  # noqa: F401
    _LOADED = True


def get(label: str) -> StudyDef:
    _load()
    return REGISTRY[label]


def missing_keys(study: StudyDef) -> list[str]:
    """The parameter keys ``study`` needs that the schema does not know (empty: it can run)."""
    from ...params import SCHEMA

    return [k for k in study.requires if k not in SCHEMA]


# the studies' numbers: 1-6, then the Outlook's three new questions 7-9
NAMES = ("spikes", "distributed_response", "inertia", "topological", "hierarchy",
         "recovery_law", "transition", "memory", "superspreaders")
