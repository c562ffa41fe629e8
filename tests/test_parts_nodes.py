"""A model variant through the ROS nodes (separate processes, real DDS on loopback): the nodes
declare the variant's parameters by looping over the schema, and the simulator steps it exactly
as the batch run does (through the nodes, and into bags whose provenance names them).
"""
from __future__ import annotations

import json

import msg_tools
from delay_vicsek_ros import make_params
from delay_vicsek_ros.batch import POSES_TOPIC, record_run
from delay_vicsek_ros.nodes import interface as I

from conftest import RosProcesses, new_domain_id, ros_env_for
from test_nodes import write_params

VARIANT = dict(n_particles=60, flock_diameter=5.0, speed=0.4, noise=0.1,
               delay_distribution="uniform", delay_min=0, delay_max=4, weights="leaders",
               leader_weight=4.0, leader_rule="pulse", turn_angle=0.8, pulse_period=25,
               leader_start=5, steps=120, seed=3)


def nodes_and_batch_bags(tmp_path, variant: dict):
    """Run ``variant`` through simulator + leader_controller + recorder and as a batch run;
    returns the two bags' /flock/poses messages and provenances (live, batch) and the live bag."""
    bag = tmp_path / "bag"
    ros = write_params(tmp_path, variant, {
        "simulator": {"consumers": "recorder", "wait_for_script": True, "exit_on_finish": True},
        "recorder": {"output": str(bag), "flush_period": 0.2}})
    procs = RosProcesses(ros_env_for(new_domain_id()), tmp_path / "logs")
    try:
        for name in ("recorder", "leader_controller", "simulator"):
            procs.node(name, *ros)
        assert procs.wait("simulator", 90) == 0, procs.log("simulator")[-3000:]
        assert procs.stop("leader_controller") == 0
        assert procs.stop("recorder", 30) == 0, procs.log("recorder")[-2000:]
    finally:
        procs.stop_all()
    batch = tmp_path / "batch"
    record_run(make_params(variant), batch)
    frames = [list(msg_tools.BagReader(b).messages(POSES_TOPIC)) for b in (bag, batch)]
    provs = [json.loads(msg_tools.BagReader(b).custom_data["delay_vicsek_ros.provenance"])
             for b in (bag, batch)]
    return frames, provs, bag


def test_variant_through_the_nodes_equals_the_batch_run(tmp_path):
    (live, ref), (prov, want), bag = nodes_and_batch_bags(tmp_path, VARIANT)
    assert len(live) == len(ref) == VARIANT["steps"] + 1
    assert all(a.data == b.data for a, b in zip(live, ref))
    assert prov["variant"] == want["variant"] and not prov["variant"]["paper_path"]
    assert len(prov["variant"]["particle_delays"]) == 60
    status = [json.loads(msg_tools.decode_string(m.data))
              for m in msg_tools.BagReader(bag).messages("/" + I.STATUS)]
    applied = [e["applied_step"] for e in status if e["event"] == "command_applied"]
    assert applied == [5, 30, 55, 80, 105]       # the pulses the simulator scheduled itself
