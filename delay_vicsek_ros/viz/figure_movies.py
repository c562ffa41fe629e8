"""Short movies of the paper's scenario figures, written next to their PNGs on request
(``delay-vicsek reproduce FIGURE --movies``).

Each movie is one realization (seed 0) of the figure's scenario, run to a temporary bag with
:func:`~delay_vicsek_ros.batch.record_run` and drawn with :func:`~.animate.animate`:

* ``trajectories`` (Fig. 1): the slowly turning leader, ``collective_turn`` at τ = 5, trails;
* ``polarizationvarytau`` (Fig. 3): the kicked leader, ``sudden_turn`` at τ = 5;
* ``SpatialSignalSpreading2`` (Fig. 4): the signal θ̇_i on the static network (v0 = 0, τ = 1);
* ``SpatialSignalSpreading1`` (Fig. 5): the same in the moving flock (v0 = 0.5, τ = 1).

The signal movies are coloured by θ̇_i, so the front spreading out from the leader is visible.
"""
from __future__ import annotations

import os
import tempfile
from typing import Callable, NamedTuple

from .animate import AnimateOptions, animate

__all__ = ["MOVIES", "MovieSpec", "figure_movie", "movie_labels"]


class MovieSpec(NamedTuple):
    scenario: str          # packaged config
    overrides: dict        # parameter overrides
    options: dict          # AnimateOptions fields
    what: str


MOVIES: dict[str, MovieSpec] = {
    "trajectories": MovieSpec("collective_turn", {"delay": 5, "seed": 0, "steps": 1000},
                              {"stride": 4, "trail": 250, "fps": 25}, "Fig. 1: turning leader, τ = 5"),
    "polarizationvarytau": MovieSpec("sudden_turn", {"delay": 5, "seed": 0, "steps": 300},
                                     {"stride": 1, "trail": 60, "fps": 25},
                                     "Fig. 3: kicked leader, τ = 5"),
    "SpatialSignalSpreading2": MovieSpec("signal_static", {"delay": 1, "seed": 0, "steps": 160},
                                         {"color": "rate", "fps": 20, "follow": "none"},
                                         "Fig. 4: signal on the static network, τ = 1"),
    "SpatialSignalSpreading1": MovieSpec("signal_propagation",
                                         {"delay": 1, "seed": 0, "steps": 160},
                                         {"color": "rate", "fps": 20, "follow": "none"},
                                         "Fig. 5: signal in the moving flock, τ = 1"),
}


def movie_labels(labels) -> list[str]:
    """The labels among ``labels`` that have a movie."""
    return [x for x in labels if x in MOVIES]


def figure_movie(label: str, out_dir: str, *, suffix: str = ".mp4",
                 log: Callable[[str], None] | None = print) -> str:
    """Write ``<out_dir>/<label><suffix>`` for a scenario figure; returns its path."""
    from ..batch import record_run
    from ..params import load_config

    spec = MOVIES[label]
    params = load_config(spec.scenario, spec.overrides)
    os.makedirs(out_dir, exist_ok=True)
    path = os.path.join(out_dir, f"{label}{suffix}")
    with tempfile.TemporaryDirectory(prefix="dv_movie_") as tmp:
        bag = os.path.join(tmp, "bag")
        record_run(params, bag)
        res = animate(bag, path, AnimateOptions(**spec.options), overwrite=True)
    if log is not None:
        log(f"movie: {path} ({spec.what}; {res.frames} frames, {res.seconds:.1f} s)")
    return path
