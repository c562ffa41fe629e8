"""Batch runs without a ROS graph: engine -> msg_tools CDR -> rosbag2/MCAP bag.

The bag layout is the one the live recorder writes (see README, "Bags"):

* ``/flock/poses`` (geometry_msgs/msg/PoseArray): one message per recorded step, particles in
  index order, orientation = yaw quaternion of the heading, ``header.stamp`` = log time =
  ``step * time_step`` (sim time; never wall time), ``header.frame_id = params.frame_id``.
* ``/flock/provenance`` (std_msgs/msg/String, transient-local, stamped at step 0): JSON with the
  resolved parameters, seed, leader indices, leader commands, the model variant (its parts and
  per-particle draws: ``engine.composed.variant_summary``), package and numpy versions. The same
  JSON is in ``metadata.yaml`` under ``custom_data["delay_vicsek_ros.provenance"]``.
"""
from __future__ import annotations

import json
import os
from typing import Callable, NamedTuple

import numpy as np

import msg_tools

from . import __version__
from .engine import LeaderCommand, Simulation
from .engine.composed import variant_summary
from .params import SimParams

__all__ = ["POSES_TOPIC", "PROVENANCE_TOPIC", "provenance", "record_run", "RunResult"]

POSES_TOPIC = "/flock/poses"
PROVENANCE_TOPIC = "/flock/provenance"
PROVENANCE_KEY = "delay_vicsek_ros.provenance"


def provenance(params: SimParams, leaders: np.ndarray, commands: list[LeaderCommand],
               source: str = "batch") -> dict:
    """Everything needed to rerun a bag: no wall-clock time, no host names (bags stay
    byte-identical for the same config and seed)."""
    return {
        "package": "delay_vicsek_ros",
        "version": __version__,
        "numpy": np.__version__,
        "source": source,
        "params": params.to_dict(),
        "seed": params.seed,
        "leaders": [int(i) for i in leaders],
        "variant": variant_summary(params, leaders),
        "commands": [{"rule": c.rule, "angle": c.angle, "step": c.step,
                      "leaders": list(c.leaders)} for c in commands],
        "time_step_ns": params.time_step_ns,
        "stamp": "header.stamp = log_time = step * time_step_ns",
    }


class RunResult(NamedTuple):
    steps: np.ndarray          # (T,) recorded steps
    polarization: np.ndarray   # (T,) Φ at those steps
    bag_path: str
    leaders: np.ndarray        # leader indices
    interrupted: bool          # Ctrl-C: the bag holds every frame recorded so far


def record_run(params: SimParams, out: str | os.PathLike, *, overwrite: bool = False,
               on_frame: Callable[[int, np.ndarray, np.ndarray], None] | None = None
               ) -> RunResult:
    """Run ``params.steps`` steps of the scenario and write the bag ``out``.

    ``on_frame(step, positions, headings)`` is called for every recorded frame (views: copy what
    you keep). Returns the recorded steps and Φ(t). Bad input is rejected before the bag is created; an
    exception while running removes the partial bag; Ctrl-C closes the bag cleanly with what was
    recorded (``interrupted`` is then True and the provenance says so).
    """
    from .observables import polarization

    sim = Simulation(params)
    commands = list(sim.pending)
    prov = provenance(params, sim.leaders, commands)
    steps, phis = [], []
    interrupted = False
    writer = msg_tools.BagWriter(os.fspath(out), overwrite=overwrite)
    try:
        writer.add_topic(POSES_TOPIC, "geometry_msgs/msg/PoseArray", qos="reliable_volatile")
        writer.add_topic(PROVENANCE_TOPIC, "std_msgs/msg/String", qos="transient_local")
        writer.write(PROVENANCE_TOPIC, 0, msg_tools.encode_string(json.dumps(prov,
                                                                             sort_keys=True)))
        try:
            for step, pos, head in sim.iterate(params.steps, params.record_every):
                writer.write(POSES_TOPIC, params.stamp_ns(step),
                             msg_tools.encode_pose_array(pos, head, params.stamp_ns(step),
                                                         params.frame_id))
                steps.append(step)
                phis.append(float(polarization(head)))
                if on_frame is not None:
                    on_frame(step, pos, head)
        except KeyboardInterrupt:
            interrupted = True
            prov["interrupted_at_step"] = int(sim.step_index)
        writer.set_custom_data(PROVENANCE_KEY, json.dumps(prov, sort_keys=True))
    except BaseException:
        writer.abort()
        raise
    writer.close()
    return RunResult(np.asarray(steps, np.int64), np.asarray(phis), os.fspath(out), sim.leaders,
                     interrupted)
