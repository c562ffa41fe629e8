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

# the public names load on first use: ``import delay_vicsek_ros.cli`` (the delay-vicsek command)
# does not pay for numba and the model parts before its own error handling runs
_EXPORTS = {
    "observables": None,
    "LeaderCommand": "engine", "Simulation": "engine", "State": "engine",
    "Trajectory": "engine", "initial_state": "engine", "run": "engine",
    "ParameterError": "params", "SimParams": "params", "load_config": "params",
    "make_params": "params",
}

__all__ = ["__version__", *_EXPORTS]


def __getattr__(name):
    from importlib import import_module

    try:
        module = _EXPORTS[name]
    except KeyError:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
    value = (import_module(f"{__name__}.{name}") if module is None
             else getattr(import_module(f"{__name__}.{module}"), name))
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_EXPORTS))
