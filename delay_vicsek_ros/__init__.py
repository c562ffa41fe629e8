"""delay_vicsek_ros: the two-dimensional delay Vicsek model (Geiss, Kroy & Holubec).

Python API (no ROS needed)::

    from delay_vicsek_ros import load_config, make_params, Simulation, observables
    params = load_config("collective_turn", {"delay": 5})
    traj = Simulation(params).run(params.steps)
    phi = observables.polarization(traj.headings)
"""
import os as _os

from ._version import __version__

from . import _numba_cache

_numba_cache.refresh(_os.path.dirname(_os.path.abspath(__file__)))   # before any compiled code

from . import observables  # noqa: E402
from .engine import LeaderCommand, Simulation, State, Trajectory, initial_state, run  # noqa: E402
from .params import ParameterError, SimParams, load_config, make_params  # noqa: E402

__all__ = ["__version__", "observables", "LeaderCommand", "Simulation", "State", "Trajectory",
           "initial_state", "run", "ParameterError", "SimParams", "load_config", "make_params"]
