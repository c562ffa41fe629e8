"""The nodes' ROS-free modules (interface, protocol, parameters, runtime) without a ROS graph:
the command JSON, descriptors from the schema, the leader indices, the environment. (rcl_interfaces message classes are plain Python; no rclpy.init.)"""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from delay_vicsek_ros import make_params
from delay_vicsek_ros.batch import provenance
from delay_vicsek_ros.engine import CommandError, LeaderCommand, Simulation
from delay_vicsek_ros.nodes import interface as I, parameters as PA, protocol as PR, runtime as RT
from delay_vicsek_ros.params import SCHEMA


def test_commands_round_trip_exactly():
    cmds = [LeaderCommand("kick", 1.0, 0, (0,)),
            LeaderCommand("bias", 0.1 + 0.2, 10_000, (3, 17, 999)),
            LeaderCommand("release", 0.0, 5, (3,))]
    text = PR.encode_commands(cmds, "script", "leader_controller")
    source, back = PR.parse_commands(text)
    assert source == "script" and back == cmds          # floats survive JSON bit for bit
    assert json.loads(text)["node"] == "leader_controller"
    # a bare command object, as a user publishes it by hand
    assert PR.parse_commands('{"rule": "hold", "angle": 0.3, "step": 7, "leaders": [2]}') == \
        ("live", [LeaderCommand("hold", 0.3, 7, (2,))])
    # "in" is relative to the current step (leader controller), leaders default
    assert PR.parse_commands('{"rule": "turn", "angle": 1e-3, "in": 20}', default_leaders=(0,),
                            current_step=100) == ("live", [LeaderCommand("turn", 1e-3, 120, (0,))])


@pytest.mark.parametrize("text, match", [
    ("{", "not valid JSON"),
    ("[1, 2]", "must be a JSON object"),
    ('{"rule": 3, "step": 1, "leaders": [0]}', "'rule' must be one of"),
    ('{"rule": "kick", "angle": "x", "step": 1, "leaders": [0]}', "'angle' must be a number"),
    ('{"rule": "kick", "angle": 1, "leaders": [0]}', "'step' must be an integer >= 0"),
    ('{"rule": "kick", "angle": 1, "step": -2, "leaders": [0]}', "'step' must be an integer"),
    ('{"rule": "kick", "angle": 1, "step": 1.5, "leaders": [0]}', "'step' must be an integer"),
    ('{"rule": "kick", "angle": 1, "step": 1}', "'leaders' .* is required"),
    ('{"rule": "kick", "angle": 1, "step": 1, "leaders": []}', "non-empty list"),
    ('{"rule": "kick", "angle": 1, "step": 1, "leaders": [true]}', "non-empty list"),
    ('{"rule": "kick", "step": 1, "leaders": [0], "when": 3}', "unknown command keys"),
    ('{"rule": "kick", "step": 1, "in": 2, "leaders": [0]}', "either 'step'"),
    ('{"rule": "kick", "in": 2, "leaders": [0]}', "only understood by the leader controller"),
    ('{"commands": {"rule": "kick"}}', "'commands' must be a list"),
    ('{"source": "user", "commands": []}', "'source' must be 'script' or 'live'"),
])
def test_malformed_commands_raise_command_error_naming_the_problem(text, match):
    with pytest.raises(CommandError, match=match):
        PR.parse_commands(text)


def test_out_of_range_values_are_left_to_the_engine_validation():
    _, [cmd] = PR.parse_commands('{"rule": "kick", "angle": 7.0, "step": 0, "leaders": [50]}')
    with pytest.raises(CommandError, match=r"angle 7.0 must be finite, in \[-pi, pi\]"):
        cmd.validate(100)
    _, [cmd] = PR.parse_commands('{"rule": "kick", "angle": 1.0, "step": 0, "leaders": [50]}')
    with pytest.raises(CommandError, match=r"\[50\] out of range \[0, 29\]"):
        cmd.validate(30)


def test_scenario_leaders_are_the_batch_runs_leaders():
    p = make_params(n_particles=500, boundary="periodic", init="uniform", leader_rule="bias",
                    n_leaders=25, turn_angle=0.1, seed=11)
    leaders = PA.scenario_leaders(p)
    sim = Simulation(p)
    assert leaders == tuple(int(i) for i in sim.leaders) and len(set(leaders)) == 25
    assert provenance(p, sim.leaders, list(sim.pending))["leaders"] == list(leaders)
    assert PA.scenario_leaders(make_params(leader_rule="kick", turn_angle=1.0)) == (0,)
    assert PA.scenario_leaders(make_params()) == ()


def test_descriptors_come_from_the_schema():
    from rcl_interfaces.msg import ParameterType

    for key, spec in SCHEMA.items():
        d = PA._descriptor(key)
        assert d.read_only == (not spec.live)
        assert spec.description in d.description and spec.range_text() in d.description
        if spec.symbol:
            assert d.description.startswith(spec.symbol)
        if d.type == ParameterType.PARAMETER_DOUBLE:
            (r,) = d.floating_point_range
            assert (r.from_value, r.to_value) == (spec.low, spec.high)
        elif d.type == ParameterType.PARAMETER_INTEGER:
            (r,) = d.integer_range
            assert (r.from_value, r.to_value) == (spec.low, spec.high)
        else:
            assert d.type == ParameterType.PARAMETER_STRING
    assert not PA._descriptor("noise").read_only and PA._descriptor("delay").read_only
    assert PA._descriptor("noise").floating_point_range[0].to_value == math.pi


def test_integral_values_in_params_files_are_coerced_as_make_params_does():
    assert PA._coerce("noise", 0) == 0.0 and isinstance(PA._coerce("noise", 0), float)
    assert PA._coerce("steps", 300.0) == 300 and isinstance(PA._coerce("steps", 300.0), int)
    assert PA._coerce("steps", 300.5) == 300.5          # left for make_params to reject


def test_ros_env_is_loopback_only_on_its_own_domain():
    env = RT.ros_env(17, {"PATH": "/bin", "ROS_LOCALHOST_ONLY": "1", "ROS_DOMAIN_ID": "0"})
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert env["ROS_DOMAIN_ID"] == "17" and "ROS_LOCALHOST_ONLY" not in env
    for bad in (-1, 233, True, "3"):
        with pytest.raises(I.NodeError, match=r"\[0, 232\]"):
            RT.ros_env(bad)


def test_every_project_topic_has_a_type_known_to_msg_tools_and_a_qos():
    import msg_tools

    for topic, (msgtype, kind) in I.PROJECT_TOPICS.items():
        assert msg_tools.get_definition(msgtype) is not None, msgtype
        assert I.qos(kind).depth >= 1
    assert I.ACK not in I.RECORDED_BY_DEFAULT and I.POSES in I.RECORDED_BY_DEFAULT
    assert PR.split_names(" analyzer, recorder ,,") == ["analyzer", "recorder"]


def test_ack_messages_parse_and_reject_garbage():
    import msg_tools

    data = msg_tools.encode_string('{"frames": 12, "node": "recorder", "stamp_ns": 11000}')
    assert PR.parse_ack(data) == PR.Ack("recorder", "", 12, 11000)
    with pytest.raises(CommandError, match="malformed flock/ack"):
        PR.parse_ack(msg_tools.encode_string('{"node": "x"}'))
    with pytest.raises(CommandError, match="flock/ack: not a std_msgs/String"):
        PR.parse_ack(b"\x00\x01\x00\x00")


def test_demo_analysis_stops_at_a_live_change(tmp_path, capsys):
    """A live noise change in the bag ends the scenario's parameters: the demo's κ statistics
    cover the frames before it only (a pooled Var κ would mix η = 0.1 and 0.4), it says so, and
    the analyzer's pooled live values are not reported."""
    import test_offline_trust as trust          # its live bag, written as the recorder does

    from delay_vicsek_ros.analysis import curvature_stats
    from delay_vicsek_ros.nodes.demo_report import analyse_bag, print_analysis

    p = make_params(trust.BIAS)
    frames = trust._engine_frames(p, trust.CHANGE_AT, trust.NEW_NOISE)
    event = {"node": "simulator", "event": "noise_changed", "noise": trust.NEW_NOISE,
             "from_step": trust.CHANGE_AT}
    bag = trust._write_live_bag(tmp_path / "live", p, frames, [(trust.CHANGE_AT - 1, event)])
    r = analyse_bag(bag, p)
    ref = curvature_stats(trust._kappa(frames, 0, trust.CHANGE_AT))
    assert r["stats"].n == ref.n and r["stats"].var == pytest.approx(ref.var, rel=1e-9)
    assert [s.first_step for s in r["segments"]] == [0, trust.CHANGE_AT]
    assert r["response"] == pytest.approx(ref.mean / p.bias_strength, rel=1e-9)
    print_analysis(r, p)
    out = capsys.readouterr().out
    assert "noise -> 0.4 from step 120" in out and f"before step {trust.CHANGE_AT}" in out, out


def test_demo_analysis_of_a_batch_bag(tmp_path):
    """The demo's offline analysis (bag -> msg_tools -> observables) on a batch bag."""
    from delay_vicsek_ros.batch import record_run
    from delay_vicsek_ros.nodes.demo_report import analyse_bag
    from delay_vicsek_ros.report import plot_analysis

    p = make_params(n_particles=200, boundary="periodic", init="uniform", noise=0.1,
                    delay=1, leader_rule="bias", n_leaders=10, turn_angle=0.1,
                    leader_start=50, steps=300, seed=2)
    record_run(p, tmp_path / "bag")
    r = analyse_bag(tmp_path / "bag", p)
    assert r["missing_frames"] == 0 and r["expected_frames"] == 301
    assert r["stats"].n == 251                     # κ at steps 50..300
    assert r["sigma"] == pytest.approx(0.1 * 10 / 200)
    kappa = r["kappa"][r["steps"][1:] >= 50]
    assert r["response"] == pytest.approx(kappa.mean() / r["sigma"], rel=1e-12)
    assert r["alpha_mean_field"] == pytest.approx(1 / (1 + 199 / 200))
    assert np.all((r["phi"] > 0) & (r["phi"] <= 1))
    png = plot_analysis(r, p, str(tmp_path / "x.png"))
    assert (tmp_path / "x.png").stat().st_size > 10_000 and png.endswith("x.png")


def test_demo_plot_labels_t_i_and_holds_every_curve():
    """runs/demo.png: the t_I line is in the legends, and the κ axis holds the whole running
    ⟨κ⟩ (whose first frames after t_I are one frame's noise, ~10x the mean)."""
    from delay_vicsek_ros.report import analysis_figure

    p = make_params(n_particles=1000, leader_rule="bias", n_leaders=50, turn_angle=0.1,
                    leader_start=1000, steps=4000)
    steps = np.arange(p.steps + 1)
    rng = np.random.default_rng(0)
    kappa = rng.normal(0.0, 0.005, p.steps) + np.where(steps[1:] >= 1000, 0.0015, 0.0)
    kappa[steps[1:] == 1000] = 0.0166                # the first frame after t_I
    r = {"steps": steps, "phi": np.ones(p.steps + 1), "kappa": kappa, "sigma": 0.005,
         "alpha_mean_field": 1 / (1 + 2 * 999 / 1000)}
    fig = analysis_figure(r, p)
    ax, bx = fig.axes
    for a in (ax, bx):
        labels = [t.get_text() for t in a.get_legend().get_texts()]
        assert "$t_I$ = 1000: leaders start" in labels
    lo, hi = bx.get_ylim()
    running = [line for line in bx.get_lines() if "running" in line.get_label()]
    assert len(running) == 1
    for line in bx.get_lines():
        if len(set(line.get_xdata())) == 1:
            continue                                # the t_I line (y in axes units)
        y = np.asarray(line.get_ydata(), dtype=float)
        assert lo <= y.min() and y.max() <= hi, line.get_label()
    x = running[0].get_xdata()
    assert x[0] < 1200 and x[-1] == 4000            # from t_I on (after one window), to the end
