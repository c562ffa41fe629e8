"""ROS-free engine of the delay Vicsek model: arrays in, arrays out.

No rclpy, messages, YAML, plotting, logging set-up or clocks in this package.

The model is built from parts (:mod:`.parts`: neighbours, delays, weights, dynamics, rules);
the parameter schema is :mod:`.schema`. The names below are imported on first use, so that a
module needing only the schema or a part does not load the simulation and its kernels.
"""
from importlib import import_module

_EXPORTS = {
    "adjacency_brute": "brute", "step_brute": "brute", "wrap_positions": "geometry",
    "choose_leaders": "initial", "initial_configuration": "initial",
    "straight_history": "initial",
    "neighbour_counts_cells": "kernel", "step_cells": "kernel",
    "RULE_NAMES": "leaders", "CommandError": "leaders", "LeaderCommand": "leaders",
    "LeaderControls": "leaders", "scenario_commands": "leaders",
    "AppliedCommand": "simulation", "Simulation": "simulation", "State": "simulation",
    "Trajectory": "simulation", "initial_state": "simulation", "leader_indices": "simulation",
    "run": "simulation", "Workspace": "workspace", "make_workspace": "workspace",
}

__all__ = list(_EXPORTS)


def __getattr__(name):
    try:
        module = _EXPORTS[name]
    except KeyError:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
    value = getattr(import_module(f"{__name__}.{module}"), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_EXPORTS))
