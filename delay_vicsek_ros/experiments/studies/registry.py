"""The definition of a study (:class:`StudyDef`) and the registry of the studies; every study
module registers its definition here at import."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

from ..registry import Registry

__all__ = ["StudyDef", "REGISTRY", "SIZES", "register"]


SIZES = ("smoke", "quick", "full")


@dataclass(frozen=True)
class StudyDef:
    """An open question of the paper (a :class:`~..registry.Definition`): its label, number,
    question, where the expectation is stated and the quoted expectation, its sizes, four
    functions (see :mod:`.studies`) and how it is measured."""

    label: str                      # the study's name on the command line
    number: int                     # its number in OUTLOOK.md
    question: str
    source: str                     # where the expectation is stated ("Conclusion", "Sec. III")
    expectation: str                # quoted
    sizes: Mapping[str, Mapping[str, Any]]
    tasks: Callable[[Mapping[str, Any]], dict]
    compute: Callable[[Mapping[str, Any], dict], dict]
    claims: Callable[[Mapping[str, Any], dict], list]
    plot: Callable[[Mapping[str, Any], dict, str], str]
    method: str = ""                # how it is measured (one paragraph for OUTLOOK.md)
    readings: tuple[str, ...] = field(default=())

    def identity(self) -> dict:
        return {"number": self.number, "question": self.question, "source": self.source,
                "expectation": self.expectation, "method": self.method}


REGISTRY: Registry[StudyDef] = Registry(
    __package__, ("distributed_response", "hierarchy", "inertia", "recovery_law", "spikes",
                  "topological", "transition", "memory", "superspreaders"))
register = REGISTRY.register
