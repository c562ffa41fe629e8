"""What the nodes and the analyses take from the registered leader rules: the live
``leader/*`` inputs generated from ``RULES`` (the paper's names and types, plus
``leader/pulse``), the rule's own checks, the stream analysis's relaxation after every impulse
command (kick and each pulse), and the offline reductions registered per rule
(``experiments/rule_analyses``): pulse's against the kick reduction and a lone leader, the
generic one against κ computed directly. No ROS graph (tests/test_rule_plugin.py drives a rule
over DDS)."""
from __future__ import annotations

import math
import os
import subprocess
import sys

import numpy as np
import pytest

from delay_vicsek_ros import Simulation, make_params, observables
from delay_vicsek_ros.analysis.stream import StreamAnalysis
from delay_vicsek_ros.engine import parts
from delay_vicsek_ros.engine.parts import RULES, Rule
from delay_vicsek_ros.experiments import rule_analyses as RA
from delay_vicsek_ros.experiments.ensemble import READINGS, relaxation_analysis
from delay_vicsek_ros.experiments.summaries import summarize
from delay_vicsek_ros.nodes import interface as I


# ------------------------------------------------------------------ live inputs from RULES
def test_the_leader_inputs_are_generated_from_the_rules_with_the_old_names_and_types():
    assert {r: (t.name, t.type) for r, t in I.LEADER_TOPICS.items()} == {
        "turn": ("leader/turn_rate", "std_msgs/msg/Float64"),
        "kick": ("leader/kick", "std_msgs/msg/Float64"),
        "hold": ("leader/hold", "std_msgs/msg/Float64"),
        "bias": ("leader/bias", "std_msgs/msg/Float64"),
        "release": ("leader/release", "std_msgs/msg/Empty"),
        "pulse": ("leader/pulse", "std_msgs/msg/Float64"),
    }
    assert set(I.LEADER_TOPICS) == set(RULES.names())      # one input per registered rule
    leader_rows = [t.name for t in I.INTERFACE if t.name.startswith("leader/")]
    assert leader_rows == [f"leader/{r.topic}" for r in RULES] + ["leader/command",
                                                                  "leader/cmd_vel"]
    assert (I.LEADER_TURN_RATE, I.LEADER_KICK, I.LEADER_HOLD, I.LEADER_BIAS,
            I.LEADER_RELEASE, I.LEADER_COMMAND) == (
        "leader/turn_rate", "leader/kick", "leader/hold", "leader/bias", "leader/release",
        "leader/command")
    for t in I.LEADER_TOPICS.values():
        assert t.qos == "input" and t.subscribers == ("leader_controller",) and not t.recorded


def test_a_rule_names_a_valid_argument_and_leaders():
    noop = RULES["kick"].apply
    assert Rule("x_1", "d", noop).topic == "x_1"
    assert Rule("x", "a description", noop).topic_doc == "a description"
    for kw, match in (({"argument": "vector"}, r"argument 'vector' must be one of angle, none"),
                      ({"leaders": "all"}, r"leaders 'all' must be 'one' or 'many'")):
        with pytest.raises(ValueError, match=match):
            Rule("x", "d", noop, **kw)


@pytest.mark.parametrize("topic, match", [("command", "other than command"),
                                          ("cmd_vel", "other than command, cmd_vel"),
                                          ("Turn", r"ROS name token"), ("a/b", r"ROS name token")])
def test_the_topic_table_refuses_a_rule_topic_that_is_no_ros_name_token(monkeypatch, topic, match):
    """The engine stores a rule's topic; the nodes' topic table checks it as a ROS name."""
    rule = Rule("x", "d", RULES["kick"].apply, topic=topic)
    monkeypatch.setitem(RULES._entries, "x", rule)
    with pytest.raises(I.NodeError, match=r"leader rule 'x': topic .*" + match):
        I._leader_topics()


def test_two_rules_on_one_topic_are_refused(monkeypatch):
    clash = Rule("kick2", "d", RULES["kick"].apply, topic="kick")
    monkeypatch.setitem(RULES._entries, "kick2", clash)
    with pytest.raises(I.NodeError, match=r"'kick' and 'kick2' both take topic 'leader/kick'"):
        I._leader_topics()


# ------------------------------------------------------------------ the stream analysis
def test_the_stream_analysis_measures_a_relaxation_after_every_pulse():
    p = make_params(n_particles=30, flock_diameter=4.0, noise=0.05, delay=1,
                    leader_rule="pulse", turn_angle=0.8, leader_start=5, pulse_period=40,
                    steps=130, seed=2)
    sim = Simulation(p)
    stream = StreamAnalysis(delay=p.delay, relaxation_window=30)
    kicks, relaxed = [], []
    for step, _pos, head in sim.iterate(p.steps):
        for a in sim.applied[len(kicks):]:
            stream.apply(a.command, a.applied_step)
            kicks.append(a.applied_step)
        out = stream.push(step, head)
        if out.relaxation is not None:
            assert out.relaxation.result is not None and out.step == out.relaxation.kick_step + 30
            relaxed.append(out.relaxation.kick_step)
    assert kicks == [5, 45, 85, 125]
    assert relaxed == [5, 45, 85]            # the last window (125 + 30) is past the end


# ------------------------------------------------------------------ offline reductions
def _runs(p, seeds):
    out = []
    for s in seeds:
        q = p.replace(seed=s)
        sim = Simulation(q)
        out.append(summarize(q, sim.leaders, sim.iterate(q.steps)))
    return out


def test_each_pulse_is_reduced_like_a_kick_on_its_own_window():
    """Pulse 0 of a pulse run and a kick run of the same seed have the same frames up to the
    second pulse: pulse 0's t_R equals the kick reduction of those frames, exactly."""
    base = dict(n_particles=30, flock_diameter=4.0, noise=0.05, delay=2, turn_angle=0.8,
                leader_start=6, steps=70)
    pulse = make_params(base, leader_rule="pulse", pulse_period=30)
    kick = make_params(base, leader_rule="kick")
    runs = _runs(pulse, [1, 2, 3])
    res = RA.analysis_for("pulse").analyse(RA.GroupContext(runs, pulse, None, None, False))
    assert res["pulse_steps"] == [6, 36, 66] and res["n_pulses"] == 3
    kruns = _runs(kick, [1, 2, 3])
    window = [{"phi_steps": r["phi_steps"][r["phi_steps"] < 36],
               "polarization": r["polarization"][r["phi_steps"] < 36], "start": r["start"]}
              for r in kruns]
    ref = relaxation_analysis(window, 2, n_boot=RA.pulse.N_BOOT)
    for name in READINGS:            # (NaN where the window is too short to settle, in both)
        for key in (f"t_R_{name}", f"t_R_{name}_err"):
            np.testing.assert_equal(res["per_pulse"][0][key], ref[key], err_msg=key)
    assert math.isfinite(res["per_pulse"][0]["t_R_recovery"])
    # and pulse 1 is not pulse 0 again: its window starts at 36
    assert res["per_pulse"][1]["t_R_recovery"] != res["per_pulse"][0]["t_R_recovery"]


def test_a_lone_pulsed_leader_turns_by_phi_per_pulse():
    p = make_params(n_particles=1, leader_rule="pulse", turn_angle=0.5, pulse_period=4,
                    leader_start=2, steps=20)
    res = RA.analysis_for("pulse").analyse(RA.GroupContext(_runs(p, [1]), p, None, None, False))
    assert res["pulse_steps"] == [2, 6, 10, 14, 18]
    assert [r["turn"] for r in res["per_pulse"]] == pytest.approx([0.5] * 5, abs=1e-12)
    assert res["turn_leader_share"] == 0.5


def test_a_rule_without_a_registered_reduction_gets_the_generic_one(request, tmp_path):
    """κ(t) = Φ̄(t−1) × Φ̄(t) after t_I, pooled over runs: computed directly from the engine."""
    from delay_vicsek_ros.experiments.offline import _analyze_group, _describe

    entry = RA.ANALYSES.remove("pulse")
    request.addfinalizer(lambda: RA.ANALYSES.register(entry))
    assert RA.analysis_for("pulse") is None
    p = make_params(n_particles=30, flock_diameter=4.0, noise=0.1, delay=1,
                    leader_rule="pulse", turn_angle=0.8, leader_start=10, pulse_period=15,
                    steps=60)
    runs = _runs(p, [1, 2])
    res = _analyze_group({"params": p, "runs": runs, "bags": ["a", "b"], "seeds": [1, 2]},
                         str(tmp_path), None, False)
    assert "pulses" not in res
    kappa = []
    for s in (1, 2):
        sim = Simulation(p.replace(seed=s))
        means = np.array([observables.mean_heading(h.copy()) for _, _, h in
                          sim.iterate(p.steps)])
        kappa.append(observables.curvature(means)[p.leader_start - 1:])   # κ at steps >= t_I
    kappa = np.array(kappa)
    g = res["generic"]
    assert g["n_samples"] == kappa.size // 2
    assert g["mean"] == pytest.approx(kappa.mean(), rel=1e-9, abs=1e-15)
    assert g["var"] == pytest.approx(kappa.var(axis=1).mean(), rel=1e-6)
    assert (tmp_path / "generic.json").is_file()
    res["name"] = "x"
    assert "no offline analysis registered for rule 'pulse': the generic one" in _describe(res)


def test_analyze_gives_pulse_bags_their_own_reduction(tmp_path):
    from delay_vicsek_ros.batch import record_run
    from delay_vicsek_ros.experiments.offline import analyze

    p = make_params(n_particles=20, flock_diameter=3.0, noise=0.05, delay=1,
                    leader_rule="pulse", turn_angle=0.6, leader_start=4, pulse_period=12,
                    steps=40)
    bags = []
    for s in (1, 2):
        record_run(p.replace(seed=s), tmp_path / f"b{s}")
        bags.append(str(tmp_path / f"b{s}"))
    lines = []
    rep = analyze(bags, str(tmp_path / "out"), plots=False, log=lines.append)
    (g,) = rep["groups"]
    assert g["pulses"]["pulse_steps"] == [4, 16, 28, 40]
    assert "4 pulse(s) every 12 steps" in lines[0]
    assert (tmp_path / "out" / g["name"] / "pulses.csv").read_text().count("\n") == 5
    assert set(rep) == {"groups"} | {t.name for t in RA.cross_tables()}


def test_parts_env_names_the_module_it_cannot_import(monkeypatch):
    monkeypatch.setenv(parts.PLUGINS_ENV, "no_such_module_zz")
    monkeypatch.setattr(parts, "_LOADED", [])
    with pytest.raises(parts.PluginError, match=r"DELAY_VICSEK_PARTS='no_such_module_zz': "
                                                r"cannot import module 'no_such_module_zz'"):
        parts.load_parts()
    with pytest.raises(parts.PluginError):      # again: not silently loaded without the plugin
        parts.load_parts()


def test_a_bad_parts_env_is_one_line_and_exit_2_for_every_entry_point(tmp_path):
    """The error is raised while the package is imported, before any CLI handler exists."""
    env = dict(os.environ, DELAY_VICSEK_PARTS="no_such_module_zz")
    for code, prefix in (("import sys; from delay_vicsek_ros.cli import main; "
                          "sys.exit(main(['params']))", "delay-vicsek: error: "),
                         ("from delay_vicsek_ros.nodes.simulator import main; main()", "error: ")):
        r = subprocess.run([sys.executable, "-c", code], env=env, cwd=tmp_path,
                           capture_output=True, text=True, timeout=120)
        assert r.returncode == 2, r.stderr
        assert r.stderr.strip().splitlines() == [
            prefix + "DELAY_VICSEK_PARTS='no_such_module_zz': cannot import module "
            "'no_such_module_zz' (No module named 'no_such_module_zz'); valid: importable "
            "module names, comma-separated"]
