"""Periodic-box geometry for numpy code (ROS-free): the minimum image of a separation.

The compiled kernels need none of it on the paper's path (the ghost layer of the cell sort
copies the particles near the edges, ``neighbours/metric_simd.py``) and the k-nearest search
has its own scalar form; the numpy oracle (``brute.py``), the observables and the run summaries
use this one.
"""
from __future__ import annotations

import numpy as np

__all__ = ["min_image"]


def min_image(d: np.ndarray, box: float) -> np.ndarray:
    """The separations ``d`` (any shape) mapped to their nearest periodic image in a box of side
    ``box``: d − L round(d / L), each component in [−L/2, L/2] (a new array)."""
    return d - box * np.round(d / box)
