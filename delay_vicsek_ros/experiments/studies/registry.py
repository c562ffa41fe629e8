"""The definition of a study (:class:`StudyDef`) and the registry of the studies; every study
module registers its definition here at import."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

from ..registry import Registry

__all__ = ["StudyDef", "REGISTRY", "SIZES"]


SIZES = ("smoke", "quick", "full")


@dataclass(frozen=True)
class StudyDef:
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
    requires: tuple[str, ...] = ()  # parameter keys of model variants it needs
    method: str = ""                # how it is measured (one paragraph for OUTLOOK.md)
    readings: tuple[str, ...] = field(default=())

    @property
    def title(self) -> str:
        return self.question

    @property
    def paper(self) -> str:
        return self.source


REGISTRY: Registry[StudyDef] = Registry(
    __package__, ("distributed_response", "hierarchy", "inertia", "recovery_law", "spikes",
                  "topological", "transition", "memory", "superspreaders"))
_register = REGISTRY.register
