"""delay_vicsek_ros: the two-dimensional delay Vicsek model (Geiss, Kroy & Holubec).

Python API (no ROS needed)::

    from delay_vicsek_ros import load_config, make_params, Simulation, observables
    params = load_config("collective_turn", {"delay": 5})
    traj = Simulation(params).run(params.steps)
    phi = observables.polarization(traj.headings)
"""
__version__ = "0.1.0"

from . import observables
from .engine import LeaderCommand, Simulation, State, Trajectory, initial_state, run
from .params import ParameterError, SimParams, load_config, make_params

__all__ = ["__version__", "observables", "LeaderCommand", "Simulation", "State", "Trajectory",
           "initial_state", "run", "ParameterError", "SimParams", "load_config", "make_params"]
