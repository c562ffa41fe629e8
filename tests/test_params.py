"""The parameter schema: every bad input names the key, the value and the valid range."""
import math

import pytest

from delay_vicsek_ros.params import (SCHEMA, ParameterError, config_path, list_configs,
                                     load_config, load_yaml, make_params, parse_override)


@pytest.mark.parametrize("values, match", [
    ({"n_particles": 0}, r"'n_particles' = 0 is out of range: valid range \[1, "),
    ({"n_particles": 2.5}, r"'n_particles' must be an integer"),
    ({"delay": -1}, r"'delay' = -1 is out of range: valid range \[0, "),
    ({"delay": 1.5}, r"'delay' must be an integer in \[0, "),
    ({"delay": "5"}, r"'delay' must be an integer"),
    ({"noise": 3.5}, r"'noise' = 3.5 is out of range: valid range \[0, pi\]"),
    ({"noise": -0.1}, r"'noise' = -0.1 is out of range"),
    ({"speed": -0.5}, r"'speed' = -0.5 is out of range: valid range \[0, "),
    ({"speed": math.nan}, r"'speed' must be finite"),
    ({"turn_angle": math.inf}, r"'turn_angle' must be finite"),
    ({"box_size": -1.0}, r"'box_size' = -1.0 is out of range"),
    ({"density": 0.0}, r"'density' = 0.0 is out of range: valid range \(0, "),
    ({"boundary": "torus"}, r"'boundary' = 'torus' is not valid: expected one of 'open', "),
    ({"boundary": "periodic", "box_size": 2.5}, r"box too small for the cell list: L = 2.5"),
    ({"boundary": "periodic", "n_particles": 8, "density": 4.0}, r"box too small"),
    ({"n_leaders": 31, "leader_rule": "bias"}, r"'n_leaders' = 31 exceeds n_particles = 30"),
    ({"n_leaders": 2, "leader_rule": "kick"}, r"single leader, valid range \[1, 1\]"),
    ({"n_leaders": 0, "leader_rule": "bias"}, r"'n_leaders' = 0 with leader_rule = 'bias'"),
    ({"seed": True}, r"'seed' must be an integer"),
    ({"bogus": 1}, r"unknown parameter 'bogus'; valid keys: n_particles"),
    ({"bogus": 1, "other": 2}, r"unknown parameters 'bogus', 'other'"),
])
def test_bad_values(values, match):
    with pytest.raises(ParameterError, match=match):
        make_params(values)


def test_defaults_valid_and_frozen():
    p = make_params()
    with pytest.raises(Exception):
        p.delay = 3
    assert p.replace(delay=3).delay == 3 and p.delay == 0
    assert make_params(delay=5.0).delay == 5 and isinstance(make_params(delay=5.0).delay, int)
    assert set(p.to_dict()) == set(SCHEMA)


def test_derived_quantities():
    p = make_params(boundary="periodic", n_particles=1000, density=4.0)
    assert p.box_length == pytest.approx(math.sqrt(250))
    assert make_params(boundary="periodic", box_size=10.0).box_length == 10.0
    assert make_params(time_step=0.5).stamp_ns(3) == 1_500_000_000
    b = make_params(n_particles=1000, n_leaders=50, leader_rule="bias", turn_angle=0.02)
    assert b.bias_strength == pytest.approx(0.001)


def test_yaml_files(tmp_path):
    plain = tmp_path / "plain.yaml"
    plain.write_text("delay: 3\nnoise: 0.2\n")
    assert load_config(plain).delay == 3
    ros = tmp_path / "ros.yaml"
    ros.write_text("/**:\n  ros__parameters:\n    delay: 4\n")
    assert load_config(ros, {"noise": 0.1}).delay == 4
    empty = tmp_path / "empty.yaml"
    empty.write_text("# nothing\n")
    with pytest.raises(ParameterError, match="is empty"):
        load_yaml(empty)
    bad = tmp_path / "bad.yaml"
    bad.write_text("delay: [1,\n")
    with pytest.raises(ParameterError, match="not valid YAML"):
        load_yaml(bad)
    lst = tmp_path / "list.yaml"
    lst.write_text("- 1\n- 2\n")
    with pytest.raises(ParameterError, match="must hold a mapping"):
        load_yaml(lst)
    with pytest.raises(ParameterError, match="cannot read config file"):
        load_yaml(tmp_path / "missing.yaml")
    unknown = tmp_path / "unknown.yaml"
    unknown.write_text("dleay: 3\n")
    with pytest.raises(ParameterError, match="unknown parameter 'dleay'"):
        load_config(unknown)


def test_overrides():
    assert parse_override("delay=5") == ("delay", 5)
    assert parse_override("boundary=periodic") == ("boundary", "periodic")
    assert parse_override("noise=0.1") == ("noise", 0.1)
    key, value = parse_override("noise=nan")
    assert key == "noise" and math.isnan(value)
    with pytest.raises(ParameterError, match="must have the form key=value"):
        parse_override("delay")
    with pytest.raises(ParameterError, match="unknown parameter 'tau'"):
        parse_override("tau=5")


def test_packaged_scenarios_load_with_the_papers_values():
    names = list_configs()
    assert {"collective_turn", "sudden_turn", "noise_decay", "signal_static",
            "signal_propagation", "linear_response"} <= set(names)
    for n in names:
        load_config(n)
    ct = load_config("collective_turn")
    assert (ct.n_particles, ct.flock_diameter, ct.speed, ct.turn_angle, ct.noise, ct.steps) == \
        (30, 3.0, 0.5, 5e-5, 0.0, 1000)
    st = load_config("sudden_turn")
    assert (st.n_particles, st.flock_diameter, st.leader_rule, st.turn_angle) == \
        (30, 6.0, "kick", 1.0)
    lr = load_config("linear_response")
    assert (lr.n_particles, lr.n_leaders, lr.density, lr.speed, lr.noise, lr.leader_start,
            lr.steps - lr.leader_start) == (1000, 50, 4.0, 0.5, 0.1, 10_000, 20_000)
    sp = load_config("signal_static")
    assert (sp.n_particles, sp.flock_diameter, sp.turn_angle, sp.speed, sp.leader_position) == \
        (1000, 20.0, 0.1, 0.0, "center")
    with pytest.raises(ParameterError, match="neither a file nor a packaged scenario"):
        config_path("no_such_scenario")
