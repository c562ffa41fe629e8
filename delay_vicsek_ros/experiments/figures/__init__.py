"""One definition per figure of the paper, under the paper's own labels.

Every definition (:class:`FigureDef`) is four functions of a size configuration ``cfg``
(``smoke`` for the tests, ``quick`` for minutes, ``full`` for the paper's statistics):

* ``tasks(cfg)``  -> ``{name: Task}``: the realizations it needs (shared ones are cached once);
* ``compute(cfg, runs)`` -> result dict, from ``{name: summary}`` (numbers and arrays, no plots);
* ``claims(cfg, result)`` -> list of :class:`~..claims.Claim` (the table);
* ``plot(cfg, result, path)`` -> the PNG.
"""
from __future__ import annotations

from .registry import REGISTRY, SIZES, FigureDef

__all__ = ["FigureDef", "REGISTRY", "LABELS", "SIZES", "get"]
get = REGISTRY.get

# paper order (figure environments of delay_vicsek_paper.tex)
LABELS = ("trajectories", "trajectoriesPol", "polarizationvarytau", "SpatialSignalSpreading2",
          "SpatialSignalSpreading1", "ThetaSingle", "Dispersion", "LinearResp",
          "AnalyticalModel")
