"""One definition per figure of the paper, under the paper's own labels.

Every definition (:class:`FigureDef`) is four functions of a size configuration ``cfg``
(``smoke`` for the tests, ``quick`` for minutes, ``full`` for the paper's statistics):

* ``tasks(cfg)``  -> ``{name: Task}``: the realizations it needs (shared ones are cached once);
* ``compute(cfg, runs)`` -> result dict, from ``{name: summary}`` (numbers and arrays, no plots);
* ``claims(cfg, result)`` -> list of :class:`~..claims.Claim` (the table);
* ``plot(cfg, result, path)`` -> the PNG.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

__all__ = ["FigureDef", "REGISTRY", "LABELS", "SIZES", "get"]

SIZES = ("smoke", "quick", "full")


@dataclass(frozen=True)
class FigureDef:
    label: str
    paper: str                      # "Fig. 1, Sec. III"
    title: str
    sizes: Mapping[str, Mapping[str, Any]]
    tasks: Callable[[Mapping[str, Any]], dict]
    compute: Callable[[Mapping[str, Any], dict], dict]
    claims: Callable[[Mapping[str, Any], dict], list]
    plot: Callable[[Mapping[str, Any], dict, str], str]
    readings: tuple[str, ...] = field(default=())


REGISTRY: dict[str, FigureDef] = {}


def _register(fig: FigureDef) -> FigureDef:
    REGISTRY[fig.label] = fig
    return fig


def get(label: str) -> FigureDef:
    _load()
    return REGISTRY[label]


_LOADED = False


def _load() -> None:
    global _LOADED
    if _LOADED:
        return
    from . import analytical, linear_response, maneuver, perturbation, signal  # noqa: F401
    _LOADED = True


# paper order (figure environments of delay_vicsek_paper.tex)
LABELS = ("trajectories", "trajectoriesPol", "polarizationvarytau", "SpatialSignalSpreading2",
          "SpatialSignalSpreading1", "ThetaSingle", "Dispersion", "LinearResp",
          "AnalyticalModel")
