"""The model as parts: the plain-numba twin of the SIMD kernel, the composed
step against the numpy O(N²) oracle, the exact invariances (width-0 distribution = uniform delay,
kernel δ_kτ = delay τ, weights 1 = plain model), per-particle delays, memory kernels, weights,
the pulse rule and the schema's checks. No ROS.
"""
import math
import os

import numpy as np
import pytest

from delay_vicsek_ros import LeaderCommand, Simulation, make_params
from delay_vicsek_ros.batch import recorded_params
from delay_vicsek_ros.engine import parts
from delay_vicsek_ros.engine.delays.kernels import kernel_weights
from delay_vicsek_ros.engine.neighbours.metric import metric_sums_plain, metric_sums_simd
from delay_vicsek_ros.engine.workspace import make_workspace
from delay_vicsek_ros.params import SCHEMA, ParameterError, parse_override


def _base(boundary, **kw):
    extra = dict(init="uniform", density=3.0, initial_headings="random") \
        if boundary == "periodic" else dict(flock_diameter=6.0)
    return dict(n_particles=100, boundary=boundary, noise=0.4, speed=0.3, steps=50, seed=2,
                **extra) | kw


def _traj(params, backend="cells", steps=None):
    return Simulation(params, backend=backend).run(params.steps if steps is None else steps)


def _same(a, b):
    assert np.array_equal(a.headings, b.headings) and np.array_equal(a.positions, b.positions)


# --------------------------------------------------------------------------- plain twin
@pytest.mark.parametrize("periodic", [False, True])
def test_plain_twin_equals_simd_bit_for_bit(periodic):
    """Random, clustered and on-edge configurations, dense and dilute grids: the readable kernel
    gives the SIMD kernel's bits."""
    for seed in range(12):
        rng = np.random.default_rng(seed)
        L = [3.0, 4.5, 9.0, 20.0][seed % 4]
        n = int(rng.integers(2, 400))
        pos = rng.random((n, 2)) * L
        if seed % 3 == 1:      # a dense cluster
            pos = (L / 2 + rng.normal(0, 0.4, (n, 2))) % L
        if seed % 3 == 2:      # lattice points on cell edges
            pos[: n // 2] = np.round(pos[: n // 2])  % L
        vec = rng.normal(size=(n, 2))
        for cap in (4 * n, 16):   # the usual grid and a coarse one
            out = []
            for f in (metric_sums_simd, metric_sums_plain):
                ws = make_workspace(n, cap, 1.0, L if periodic else 1.0, periodic)
                o = np.empty((n, 2))
                f(pos, vec, ws, o)
                out.append(o)
            assert np.array_equal(out[0], out[1]), (seed, cap)


def test_plain_step_equals_the_fused_simd_step_bit_for_bit():
    """The paper's fused step (SIMD sums + Vicsek update) against the readable composition:
    the plain-numba sums of the delayed state, then the Vicsek update -- every bit, with
    driven and biased leaders and noise."""
    from delay_vicsek_ros.engine.dynamics.vicsek_kernel import vicsek_update
    from delay_vicsek_ros.engine.kernel import step_cells

    for seed, periodic in ((0, True), (1, False), (2, True)):
        rng = np.random.default_rng(seed)
        n, L = 500, 11.0
        cur_p, del_p = rng.random((n, 2)) * L, rng.random((n, 2)) * L
        ang = rng.uniform(-np.pi, np.pi, (2, n))
        cur_h = np.stack([np.cos(ang[0]), np.sin(ang[0])], 1)
        del_h = np.stack([np.cos(ang[1]), np.sin(ang[1])], 1)
        u = rng.random(n)
        driven = rng.random(n) < 0.1
        rotation = np.where(rng.random(n) < 0.2, 0.3, 0.0)
        box = L if periodic else 1.0
        ws = make_workspace(n, 4 * n, 1.0, box, periodic)
        fused = np.empty((n, 2)), np.empty((n, 2))
        step_cells(cur_p, cur_h, del_p, del_h, u, 0.4, driven, rotation, 0.3, *fused, ws)
        sums = np.empty((n, 2))
        metric_sums_plain(del_p, del_h, make_workspace(n, 4 * n, 1.0, box, periodic), sums)
        plain = np.empty((n, 2)), np.empty((n, 2))
        vicsek_update(cur_p, cur_h, sums, u, 0.4, driven, rotation, 0.3, box, periodic,
                      np.empty(n), np.empty(n), *plain)
        assert np.array_equal(fused[0], plain[0]) and np.array_equal(fused[1], plain[1])


# --------------------------------------------------------------------------- oracle
VARIANTS = {
    "width0": lambda tau: dict(delay_distribution="uniform", delay_min=tau, delay_max=tau),
    "mixed": lambda tau: dict(delay_distribution="uniform", delay_min=0, delay_max=tau + 2),
    "poisson": lambda tau: dict(delay_distribution="poisson", delay_mean=float(tau),
                                delay_max=tau + 4),
    "binomial": lambda tau: dict(delay_distribution="binomial", delay_min=max(tau - 2, 0),
                                 delay_max=tau + 2),
    "gamma": lambda tau: dict(memory_kernel="gamma", kernel_mean=tau + 0.5, kernel_shape=2.0),
    "exp_cut": lambda tau: dict(memory_kernel="exponential", kernel_mean=float(tau),
                                kernel_cutoff=tau + 3),
    "erlang_cut": lambda tau: dict(memory_kernel="erlang", kernel_mean=tau + 0.5,
                                   kernel_shape=3.0, kernel_cutoff=tau + 4),
    "leaders": lambda tau: dict(delay=tau, weights="leaders", leader_weight=5.0,
                                leader_rule="bias", n_leaders=10, turn_angle=0.2),
}


@pytest.mark.parametrize("boundary", ["open", "periodic"])
@pytest.mark.parametrize("tau", [0, 1, 5])
@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_composed_equals_brute_force(boundary, tau, variant):
    kw = VARIANTS[variant](tau)
    kw.setdefault("leader_rule", "kick")
    kw.setdefault("turn_angle", 0.8)
    p = make_params(**_base(boundary, leader_start=2, **kw))
    a, b = _traj(p), _traj(p, "brute")
    np.testing.assert_allclose(a.headings, b.headings, rtol=0, atol=1e-11)
    np.testing.assert_allclose(a.positions, b.positions, rtol=0, atol=1e-11)


@pytest.mark.parametrize("kernel, shape", [("exponential", 2.0), ("erlang", 1.0),
                                           ("erlang", 3.0)])
def test_recursive_kernels_equal_their_long_truncation(kernel, shape):
    """The exact recursions (kernel_cutoff = 0) against the kernel truncated where its tail is
    below 1e-16, summed over the ring -- and against the numpy oracle of that sum. (erlang with
    α = 1 is the exponential kernel.)"""
    from delay_vicsek_ros.engine.delays.kernels import history_lags

    for boundary in ("open", "periodic"):
        base = _base(boundary, memory_kernel=kernel, kernel_mean=3.0, kernel_shape=shape,
                     leader_rule="kick", turn_angle=1.0, initial_headings="random")
        a = _traj(make_params(**base))
        m = 3.0
        cut = history_lags(m / (shape + m) if kernel == "erlang" else m / (1 + m), int(shape))
        b = _traj(make_params(**base | dict(kernel_cutoff=cut)))
        c = _traj(make_params(**base | dict(kernel_cutoff=cut)), "brute")
        np.testing.assert_allclose(a.headings, b.headings, atol=1e-11)
        np.testing.assert_allclose(b.headings, c.headings, atol=1e-11)
        if kernel == "erlang" and shape == 1.0:
            np.testing.assert_allclose(a.headings, _traj(make_params(
                **base | dict(memory_kernel="exponential"))).headings, atol=1e-12)


# --------------------------------------------------------------------------- exact invariances
@pytest.mark.parametrize("boundary", ["open", "periodic"])
@pytest.mark.parametrize("tau", [0, 1, 5])
@pytest.mark.parametrize("rule", ["kick", "bias", "hold"])
def test_width_zero_distribution_kernel_delta_and_unit_weights_are_the_paper_model(boundary, tau,
                                                                                   rule):
    base = _base(boundary, leader_rule=rule, turn_angle=0.5, leader_start=3,
                 n_leaders=8 if rule == "bias" else 1)
    n = base["n_particles"]
    paper = _traj(make_params(**base, delay=tau))
    for kw in (dict(delay_distribution="uniform", delay_min=tau, delay_max=tau),
               dict(delay_distribution="list", delays=",".join([str(tau)] * n)),
               dict(delay_distribution="poisson", delay_mean=0.0, delay_max=0) if tau == 0
               else dict(memory_kernel="delta", kernel_mean=float(tau)),
               dict(delay=tau, weights="list", weight_list=[1.0] * n),
               dict(delay=tau, weights="leaders", leader_weight=1.0)):
        _same(_traj(make_params(**base, **kw)), paper)


def test_weights_change_the_dynamics():
    """A heavy leader pulls its neighbours more than an ordinary one (and w = 0 silences it)."""
    base = _base("open", leader_rule="hold", turn_angle=1.0, noise=0.0, delay=1,
                 initial_headings="aligned", leader_position="center")
    def follower_turn(**kw):
        t = _traj(make_params(**base, **kw), steps=6)
        h = t.headings[-1, 1:]
        return float(np.mean(np.arctan2(h[:, 1], h[:, 0])))
    plain, heavy = follower_turn(), follower_turn(weights="leaders", leader_weight=10.0)
    silent = follower_turn(weights="leaders", leader_weight=0.0)
    assert heavy > plain > 0.0 and silent == 0.0


# --------------------------------------------------------------------------- per-particle delays
@pytest.mark.parametrize("delays, first_change", [("1,4", 5), ("4,1", 2), ("0,0", 1)])
def test_receiver_delay_sets_the_arrival_of_a_kick(delays, first_change):
    """Particle 1 sees particle 0's kick at step 0 in its update τ_1 -> τ_1 + 1: the receiver's
    own delay counts, not the sender's."""
    p = make_params(n_particles=2, speed=0.0, delay_distribution="list", delays=delays,
                    leader_rule="kick", turn_angle=1.0, leader_position="center",
                    flock_diameter=1.0, steps=8, seed=1)
    t = Simulation(p, initial=(np.array([[0.0, 0.0], [0.5, 0.0]]), np.array([[1.0, 0.0]] * 2))
                   ).run(8)
    moved = np.flatnonzero(np.abs(t.headings[:, 1, 1]) > 0)
    assert moved[0] == first_change


def test_delay_draws_follow_their_distribution_and_the_variant_stream():
    from delay_vicsek_ros.engine.composed import variant_summary

    n = 20000
    def draws(**kw):
        return np.array(variant_summary(make_params(n_particles=n, **kw), np.zeros(0, int))
                        ["particle_delays"])
    u = draws(delay_distribution="uniform", delay_min=2, delay_max=6)
    assert u.min() == 2 and u.max() == 6 and set(np.unique(u)) == {2, 3, 4, 5, 6}
    g = draws(delay_distribution="geometric", delay_mean=3.0, delay_max=1000)
    assert abs(g.mean() - 3.0) < 5 * math.sqrt(12.0 / n)          # var = m (1 + m)
    q = draws(delay_distribution="poisson", delay_mean=4.0, delay_max=1000)
    assert abs(q.mean() - 4.0) < 5 * math.sqrt(4.0 / n) and abs(q.var() - 4.0) < 0.3
    cut = draws(delay_distribution="poisson", delay_mean=4.0, delay_max=5)
    assert cut.max() == 5 and cut.min() == 0
    b = draws(delay_distribution="binomial", delay_min=3, delay_max=7)     # 3 + Bin(4, 1/2)
    assert b.min() == 3 and b.max() == 7
    freq = np.bincount(b, minlength=8)[3:] / n
    np.testing.assert_allclose(freq, np.array([1, 4, 6, 4, 1]) / 16, atol=5 * math.sqrt(0.25 / n))
    # the variant stream is the seed's own: same seed, same draws; another seed, others
    assert np.array_equal(g, draws(delay_distribution="geometric", delay_mean=3.0,
                                   delay_max=1000))
    assert not np.array_equal(g, draws(delay_distribution="geometric", delay_mean=3.0,
                                       delay_max=1000, seed=1))


def test_a_variant_does_not_shift_the_papers_streams():
    """Same initial condition, leaders and noise draws with and without per-particle delays."""
    base = _base("periodic", leader_rule="bias", n_leaders=5, turn_angle=0.1)
    a = Simulation(make_params(**base, delay=2))
    b = Simulation(make_params(**base, delay_distribution="uniform", delay_min=0, delay_max=4))
    assert np.array_equal(a.leaders, b.leaders)
    assert np.array_equal(a.state.positions, b.state.positions)
    assert np.array_equal(a._noise_rng.random(10), b._noise_rng.random(10))


# --------------------------------------------------------------------------- memory kernels
def test_kernel_weights_sum_to_one_with_the_requested_mean():
    """Σ w_k = 1 and the mean lag: m exactly (exponential, delta); for the gamma kernel with
    α = 1 (an exponential density of mean θ binned to the nearest step) the binned mean is
    Σ_{k>=1} P(X >= k − ½) = e^{1/2θ} / (e^{1/θ} − 1), and close to m for α = 3."""
    theta = 2.5
    binned = math.exp(0.5 / theta) / (math.exp(1.0 / theta) - 1.0)
    for kw, mean, tol in ((dict(memory_kernel="exponential", kernel_mean=4.0,
                                kernel_cutoff=400), 4.0, 1e-9),
                          (dict(memory_kernel="gamma", kernel_mean=6.0, kernel_shape=3.0),
                           6.0, 1e-3),
                          (dict(memory_kernel="gamma", kernel_mean=theta, kernel_shape=1.0),
                           binned, 1e-6),
                          (dict(memory_kernel="erlang", kernel_mean=6.0, kernel_shape=4.0,
                                kernel_cutoff=2000), 6.0, 1e-9),
                          (dict(memory_kernel="delta", kernel_mean=7.0), 7.0, 0.0)):
        w = kernel_weights(make_params(**kw))
        assert abs(w.sum() - 1.0) < 1e-12 and (w >= 0).all()
        assert abs((np.arange(len(w)) * w).sum() - mean) <= tol, kw


def test_list_kernel_is_a_weighted_sum_of_delayed_models_on_a_static_network():
    """v0 = 0, η = 0: the neighbour sums are linear in the headings' history, so a kernel
    (w_0, w_1) = (0.5, 0.5) acting on a static graph equals the oracle's own average of the
    sums of the lags 0 and 1 -- checked through the brute backend and by hand for 3 particles."""
    pos = np.array([[0.0, 0.0], [0.6, 0.0], [1.2, 0.0]])
    head = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.2]])
    head /= np.linalg.norm(head, axis=1)[:, None]
    p = make_params(n_particles=3, speed=0.0, memory_kernel="list", kernel_weights="0.5,0.5",
                    steps=2, flock_diameter=3.0)
    t = Simulation(p, initial=(pos, head)).run(2)
    # step 0 -> 1: S(0) and S(-1) are the same (static history): s = h + S(0)
    adj = np.array([[0, 1, 0], [1, 0, 1], [0, 1, 0]], float)
    s1 = head + adj @ head
    h1 = s1 / np.linalg.norm(s1, axis=1)[:, None]
    np.testing.assert_allclose(t.headings[1], h1, atol=1e-15)
    s2 = h1 + 0.5 * (adj @ h1) + 0.5 * (adj @ head)
    np.testing.assert_allclose(t.headings[2], s2 / np.linalg.norm(s2, axis=1)[:, None],
                               atol=1e-15)


# --------------------------------------------------------------------------- the pulse rule
def test_pulse_kicks_every_period_until_released():
    p = make_params(n_particles=10, leader_rule="pulse", turn_angle=0.5, leader_start=3,
                    pulse_period=7, steps=40)
    sim = Simulation(p)
    h0 = sim.state.headings[0].copy()
    sim.run(20)
    assert [(a.command.rule, a.applied_step) for a in sim.applied] == \
        [("pulse", 3), ("pulse", 10), ("pulse", 17)]
    branch = sim.fork()
    sim.schedule(LeaderCommand("release", 0.0, 25, (0,)))
    sim.run(20)
    assert [a.applied_step for a in sim.applied] == [3, 10, 17, 24, 25] and not sim.pending
    branch.run(20)                                        # the fork kept its own train
    assert [a.applied_step for a in branch.applied] == [3, 10, 17, 24, 31, 38]
    # a lone leader (η = 0, no neighbours in reach) turns by exactly φ at each pulse
    lone = make_params(n_particles=1, leader_rule="pulse", turn_angle=0.5, pulse_period=4,
                       steps=9)
    h = Simulation(lone).run(9).headings[:, 0]
    ang = np.unwrap(np.arctan2(h[:, 1], h[:, 0]))
    np.testing.assert_allclose(ang, 0.5 * (np.arange(10) // 4 + 1), atol=1e-14)
    assert np.allclose(h0, [1.0, 0.0])


def test_rule_registry_feeds_the_schema_and_commands():
    assert "pulse" in SCHEMA["leader_rule"].choices and "release" not in \
        SCHEMA["leader_rule"].choices
    assert "pulse_period" in SCHEMA
    LeaderCommand("pulse", 0.1, 0, (0,)).validate(3)
    assert {r.name for r in parts.RULES} >= {"turn", "kick", "hold", "bias", "release", "pulse"}


# --------------------------------------------------------------------------- engine mechanics
def test_composed_fork_and_advance_match_single_steps():
    p = make_params(**_base("periodic", delay_distribution="uniform", delay_min=0, delay_max=3,
                            memory_kernel="none", leader_rule="bias", n_leaders=4,
                            turn_angle=0.2))
    a = Simulation(p)
    a.advance(20)
    b = Simulation(p)
    for _ in range(20):
        b.step()
    assert np.array_equal(a.state.headings, b.state.headings)
    c = a.fork()
    a.advance(10)
    c.advance(10)
    assert np.array_equal(a.state.headings, c.state.headings)
    with pytest.raises(ValueError, match="variant"):
        a.fork(params=p.replace(delay_max=4))


# --------------------------------------------------------------------------- schema
@pytest.mark.parametrize("values, match", [
    ({"delay_distribution": "uniform", "delay": 2}, r"'delay' = 2 with delay_distribution = "
                                                    r"'uniform'.*delay = 0"),
    ({"delay_distribution": "uniform", "delay_min": 3, "delay_max": 2},
     r"'delay_min' = 3 exceeds delay_max = 2"),
    ({"delay_distribution": "poisson", "delay_mean": 5.0, "delay_max": 4},
     r"'delay_mean' = 5 exceeds the cut-off delay_max = 4"),
    ({"delay_distribution": "list", "delays": "1,2"}, r"'delays' has 2 delays.*n_particles = 30"),
    ({"delays": "1,2"}, r"'delays' is set but delay_distribution = 'constant'"),
    ({"delay_distribution": "list", "delays": "1,x"}, r"'delays' item 'x' is not a number"),
    ({"delay_distribution": "list", "delays": "1,2.5"}, r"'delays' item '2.5' is not an integer"),
    ({"delay_max": 100001}, r"'delay_max' = 100001 is out of range: valid range \[0, 100000\]"),
    ({"delay_distribution": "uniform", "delay_max": 100000, "n_particles": 10000},
     r"ring of 100001 neighbour sums"),
    ({"memory_kernel": "list", "kernel_weights": "0.5,0.4"}, r"'kernel_weights' must sum to 1"),
    ({"memory_kernel": "list", "kernel_weights": "0.5,-0.5,1"}, r"'kernel_weights' item -0.5 is "
                                                                r"out of range"),
    ({"memory_kernel": "delta", "kernel_mean": 2.5}, r"'kernel_mean' = 2.5 must be an integer"),
    ({"memory_kernel": "gamma"}, r"'kernel_mean' = 0 with memory_kernel = 'gamma'"),
    ({"memory_kernel": "gamma", "kernel_mean": 2.0, "delay": 1}, r"'delay' = 1 with memory_kernel"),
    ({"memory_kernel": "exponential", "kernel_mean": 9000.0}, r"'kernel_mean' = 9000 is too long"),
    ({"memory_kernel": "delta", "delay_distribution": "uniform"}, r"exclude each other"),
    ({"memory_kernel": "erlang", "kernel_mean": 2.0, "kernel_shape": 2.5},
     r"'kernel_shape' = 2.5 must be an integer number of stages"),
    ({"weights": "list", "weight_list": [1.0] * 29}, r"'weight_list' has 29 weights.*= 30"),
    ({"weights": "list", "weight_list": [-1.0] + [1.0] * 29}, r"'weight_list' item -1.0 is out "
                                                               r"of range: valid range \[0, "),
    ({"weights": "leaders"}, r"'weights' = 'leaders' needs leaders: leader_rule is 'none'"),
    ({"weight_list": "1"}, r"'weight_list' is set but weights = 'none'"),
    ({"weights": "list", "weight_list": 3}, r"'weight_list' must be comma-separated numbers"),
    ({"leader_rule": "pulse", "pulse_period": 0}, r"'pulse_period' = 0 is out of range"),
    ({"leader_rule": "pulse", "n_leaders": 2}, r"single leader"),
    ({"neighbours": "voronoi"}, r"'neighbours' = 'voronoi' is not valid: expected one of "
                                r"'metric'"),
])
def test_bad_variant_combinations_are_rejected(values, match):
    with pytest.raises(ParameterError, match=match):
        make_params(values)


def test_list_parameters_from_yaml_lists_strings_and_overrides():
    a = make_params(n_particles=3, delay_distribution="list", delays=[1, 2, 3])
    b = make_params(n_particles=3, delay_distribution="list", delays=" [1, 2,3] ")
    key, value = parse_override("delays=[1,2,3]")
    c = make_params(n_particles=3, delay_distribution="list", **{key: value})
    d = make_params(n_particles=3, delay_distribution="list", delays="1.0,2,3")
    assert a.delays == b.delays == c.delays == d.delays == "1,2,3"
    w = make_params(n_particles=2, weights="list", weight_list=[1, 0.5])
    assert w.weight_list == "1.0,0.5" and w == make_params(w.to_dict())


def test_cli_run_with_a_variant_names_it_in_the_bag(tmp_path):
    """`delay-vicsek run` with YAML keys and --set: the provenance names the parts and the
    drawn delays, and the bag holds the engine's trajectory of that variant."""
    import json
    import subprocess
    import sys

    import msg_tools
    from delay_vicsek_ros.batch import PROVENANCE_KEY
    from delay_vicsek_ros.params import load_config

    cfg = tmp_path / "variant.yaml"
    cfg.write_text("/**:\n  ros__parameters:\n    n_particles: 12\n    steps: 20\n"
                   "    delay_distribution: list\n    delays: [0, 1, 2, 3, 4, 5, 0, 1, 2, 3, 4, 5]\n"
                   "    leader_rule: pulse\n    turn_angle: 0.5\n    pulse_period: 5\n")
    bag = tmp_path / "bag"
    proc = subprocess.run([sys.executable, "-m", "delay_vicsek_ros.cli", "run", str(cfg),
                           "--out", str(bag), "--no-plot", "--quiet", "--set",
                           "weights=leaders", "--set", "leader_weight=3"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "delay_distribution=list" in proc.stdout and "weights=leaders" in proc.stdout
    prov = json.loads(msg_tools.BagReader(bag).custom_data[PROVENANCE_KEY])
    v = prov["variant"]
    assert v["delay_distribution"] == "list" and v["weights"] == "leaders"
    assert v["particle_delays"] == [0, 1, 2, 3, 4, 5] * 2 and not v["paper_path"]
    assert v["influence_weights"][0] == 3.0 and v["influence_weights"][1:] == [1.0] * 11
    p = load_config(str(cfg), {"weights": "leaders", "leader_weight": 3.0})
    assert prov["params"] == recorded_params(p)
    frames = msg_tools.read_pose_frames(bag)
    assert np.array_equal(frames.positions, Simulation(p).run(20).positions)
    bad = subprocess.run([sys.executable, "-m", "delay_vicsek_ros.cli", "run", str(cfg),
                          "--out", str(tmp_path / "b2"), "--no-plot", "--set", "delays=1,2"],
                         capture_output=True, text=True, timeout=300)
    assert bad.returncode == 2 and "Traceback" not in bad.stderr
    assert "'delays' has 2 delays" in bad.stderr


def test_the_cache_code_version_covers_the_part_packages(tmp_path, monkeypatch):
    """Editing a part's module (engine/neighbours/..., engine/delays/...) changes the code version
    the experiments' cache is keyed by."""
    import shutil

    import delay_vicsek_ros
    from delay_vicsek_ros.experiments import cache

    root = tmp_path / "pkg"
    src = os.path.dirname(delay_vicsek_ros.__file__)
    shutil.copytree(src, root / "delay_vicsek_ros", ignore=shutil.ignore_patterns("__pycache__"))
    fake = root / "delay_vicsek_ros" / "experiments" / "cache.py"
    monkeypatch.setattr(cache, "__file__", str(fake))
    versions = []
    for rel in (None, ("engine", "delays", "ring.py"), ("engine", "neighbours", "metric.py"),
                ("spec.py",)):
        if rel is not None:
            with open(root.joinpath("delay_vicsek_ros", *rel), "a") as fh:
                fh.write("\n# edited\n")
        cache.current_code_version.cache_clear()
        versions.append(cache.current_code_version())
    cache.current_code_version.cache_clear()
    assert len(set(versions)) == 4, versions
