"""ROS-free engine of the delay Vicsek model: arrays in, arrays out.

No rclpy, messages, YAML, plotting, logging set-up or clocks in this package.
"""
from .brute import adjacency_brute, step_brute, wrap_positions
from .initial import choose_leaders, initial_configuration, straight_history
from .kernel import neighbour_counts_cells, step_cells
from .leaders import RULES, CommandError, LeaderCommand, LeaderControls, scenario_commands
from .simulation import (AppliedCommand, Simulation, State, Trajectory, initial_state,
                         leader_indices, run)

__all__ = [
    "adjacency_brute", "step_brute", "wrap_positions", "choose_leaders", "initial_configuration",
    "straight_history", "neighbour_counts_cells", "step_cells", "RULES", "CommandError",
    "LeaderCommand", "LeaderControls", "scenario_commands", "AppliedCommand", "Simulation",
    "State", "Trajectory", "initial_state", "leader_indices", "run",
]
