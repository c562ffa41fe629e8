"""The definition of a figure (:class:`FigureDef`) and the registry of the figures; every
figure module registers its definition here at import."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

from ..registry import Registry

__all__ = ["FigureDef", "REGISTRY", "SIZES", "register"]

SIZES = ("smoke", "quick", "full")


@dataclass(frozen=True)
class FigureDef:
    """A figure of the paper (a :class:`~..registry.Definition`): its label, where the paper
    shows it, its title, its sizes and four functions (see :mod:`.figures`)."""

    label: str
    paper: str                      # "Fig. 1, Sec. III"
    title: str
    sizes: Mapping[str, Mapping[str, Any]]
    tasks: Callable[[Mapping[str, Any]], dict]
    compute: Callable[[Mapping[str, Any], dict], dict]
    claims: Callable[[Mapping[str, Any], dict], list]
    plot: Callable[[Mapping[str, Any], dict, str], str]
    readings: tuple[str, ...] = field(default=())

    def identity(self) -> dict:
        return {"paper": self.paper, "title": self.title}


REGISTRY: Registry[FigureDef] = Registry(
    __package__, ("analytical", "linear_response", "maneuver", "perturbation", "spreading",
                  "theta_single", "dispersion"))
register = REGISTRY.register
