"""Engine tests: oracles (cell list == brute force), invariants and hand-computed cases.

No ROS anywhere in here.
"""
import math

import numpy as np
import pytest
from scipy import stats

from delay_vicsek_ros import LeaderCommand, Simulation, make_params, observables, run
from delay_vicsek_ros.engine import adjacency_brute, neighbour_counts_cells

RULES = ["none", "turn", "kick", "hold", "bias"]


def _both(params, **kw):
    a = Simulation(params, backend="cells", **kw).run(params.steps)
    b = Simulation(params, backend="brute", **kw).run(params.steps)
    return a, b


# --------------------------------------------------------------------------- oracles
@pytest.mark.parametrize("boundary", ["open", "periodic"])
@pytest.mark.parametrize("delay", [0, 1, 5])
@pytest.mark.parametrize("rule", RULES)
def test_cells_equal_brute_force(boundary, delay, rule):
    for seed in range(4):
        extra = dict(init="uniform", density=3.0, initial_headings="random") \
            if boundary == "periodic" else dict(flock_diameter=8.0)
        p = make_params(n_particles=150, boundary=boundary, delay=delay, noise=0.4, speed=0.3,
                        leader_rule=rule, turn_angle=0.3, n_leaders=7 if rule == "bias" else 1,
                        leader_start=3, steps=100, seed=seed, **extra)
        a, b = _both(p)
        np.testing.assert_allclose(a.headings, b.headings, rtol=0, atol=1e-12)
        np.testing.assert_allclose(a.positions, b.positions, rtol=0, atol=1e-12)


@pytest.mark.parametrize("seed", range(20))
@pytest.mark.parametrize("boundary", ["open", "periodic"])
def test_neighbour_counts_equal_brute_force(seed, boundary):
    rng = np.random.default_rng(seed)
    L = [3.0, 3.5, 7.2, 12.0][seed % 4]
    n = int(rng.integers(2, 300))
    pos = rng.random((n, 2)) * L
    got = neighbour_counts_cells(pos, 1.0, L, boundary == "periodic", 4 * n)
    want = adjacency_brute(pos, 1.0, L, boundary == "periodic").sum(axis=1)
    np.testing.assert_array_equal(got, want)


def test_reciprocity_and_points_on_edges():
    """Points exactly on cell and box edges, pairs at exactly R (not neighbours: n_ij needs < R)."""
    L = 6.0
    grid = np.array([(x, y) for x in (0.0, 1.0, 2.0, 3.0, 5.0, 5.999999) for y in
                     (0.0, 0.5, 2.0, 3.0, 5.999999)])
    for periodic in (True, False):
        got = neighbour_counts_cells(grid, 1.0, L, periodic, 1000)
        adj = adjacency_brute(grid, 1.0, L, periodic)
        assert (adj == adj.T).all()
        np.testing.assert_array_equal(got, adj.sum(axis=1))
    # the pair at distance exactly R = 1 is not connected, at 1 - 1e-12 it is
    two = np.array([[0.0, 0.0], [1.0, 0.0]])
    assert neighbour_counts_cells(two, 1.0, L, False, 10).tolist() == [0, 0]
    two[1, 0] = 1 - 1e-12
    assert neighbour_counts_cells(two, 1.0, L, False, 10).tolist() == [1, 1]
    # across the periodic boundary: (0.2, y) and (L - 0.3, y) are 0.5 apart
    wrap = np.array([[0.2, 3.0], [L - 0.3, 3.0], [3.0, 0.1], [3.0, L - 0.1]])
    assert neighbour_counts_cells(wrap, 1.0, L, True, 10).tolist() == [1, 1, 1, 1]
    assert neighbour_counts_cells(wrap, 1.0, L, False, 10).tolist() == [0, 0, 0, 0]


def test_cells_equal_brute_force_on_cell_edges_dynamics():
    """A lattice flock whose particles sit on cell edges at t = 0, periodic and open."""
    xs = np.arange(0.0, 8.0, 0.5)
    pos = np.array([(x, y) for x in xs for y in xs])
    rng = np.random.default_rng(3)
    ang = rng.uniform(-0.3, 0.3, len(pos))
    head = np.stack([np.cos(ang), np.sin(ang)], 1)
    for boundary in ("periodic", "open"):
        p = make_params(n_particles=len(pos), boundary=boundary, box_size=8.0, delay=2,
                        noise=0.2, speed=0.25, steps=100, seed=5, init="uniform")
        a, b = _both(p, initial=(pos, head))
        np.testing.assert_allclose(a.positions, b.positions, rtol=0, atol=1e-12)
        np.testing.assert_allclose(a.headings, b.headings, rtol=0, atol=1e-12)


# --------------------------------------------------------------------------- the model
def _plain_vicsek(pos, head, eta, v0, steps, rng_noise, box=None):
    """Textbook Vicsek (1995) update, written from scratch: average of the headings of all
    particles within R (itself included) at the *same* time, rotated by uniform noise."""
    pos, head = pos.copy(), head.copy()
    out = [head.copy()]
    for _ in range(steps):
        d = pos[None] - pos[:, None]
        if box:
            d -= box * np.round(d / box)
        nb = (d ** 2).sum(-1) < 1.0          # includes i itself (distance 0)
        s = nb.astype(float) @ head
        theta = np.arctan2(s[:, 1], s[:, 0]) + eta * rng_noise.uniform(-1, 1, len(pos))
        head = np.stack([np.cos(theta), np.sin(theta)], 1)
        pos = pos + v0 * head
        if box:
            pos %= box
        out.append(head.copy())
    return np.array(out)


def test_tau_zero_is_standard_vicsek():
    p = make_params(n_particles=80, boundary="periodic", box_size=5.0, noise=0.5, speed=0.2,
                    delay=0, steps=50, seed=11, init="uniform", initial_headings="random")
    sim = Simulation(p)
    pos0, head0 = sim.state.positions.copy(), sim.state.headings.copy()
    traj = sim.run(p.steps)
    noise_rng = np.random.default_rng(np.random.SeedSequence(11).spawn(3)[2])
    ref = _plain_vicsek(pos0, head0, 0.5, 0.2, 50, noise_rng, box=5.0)
    np.testing.assert_allclose(traj.headings, ref, atol=1e-9)


def test_noiseless_aligned_flock_stays_polarized():
    for delay in (0, 5):
        p = make_params(n_particles=200, flock_diameter=6.0, delay=delay, speed=0.5, noise=0.0,
                        steps=1000, record_every=10)
        traj = run(p)
        phi = observables.polarization(traj.headings)
        assert np.max(np.abs(phi - 1.0)) <= 1e-12
        # the rigid flock translates along x by v0 per step
        np.testing.assert_allclose(traj.positions[-1] - traj.positions[0],
                                   np.tile([500.0, 0.0], (200, 1)), atol=1e-9)


@pytest.mark.parametrize("delay", [0, 1, 3, 7])
def test_kick_reaches_neighbour_at_step_tau_plus_one(delay):
    """A leader kicked at step 0 changes a neighbour's heading first at step τ+1 (Eq. 1)."""
    pos = np.array([[0.0, 0.0], [0.5, 0.0], [1.2, 0.0]])   # 0~1, 1~2, 0 !~ 2
    head = np.tile([1.0, 0.0], (3, 1))
    p = make_params(n_particles=3, speed=0.0, delay=delay, leader_rule="kick", turn_angle=0.5,
                    steps=3 * delay + 6)
    traj = Simulation(p, initial=(pos, head)).run(p.steps)
    theta = observables.heading_angles(traj.headings)
    assert theta[0, 0] == pytest.approx(0.5)
    changed_1 = np.nonzero(np.abs(theta[:, 1]) > 1e-15)[0]
    assert changed_1[0] == delay + 1
    changed_2 = np.nonzero(np.abs(theta[:, 2]) > 1e-15)[0]
    assert changed_2[0] == 2 * (delay + 1)   # a second hop costs another τ+1 steps


def test_three_particles_by_hand():
    """One step of Eq. (1) computed by hand: own undelayed heading + delayed neighbours."""
    pos = np.array([[0.0, 0.0], [0.6, 0.0], [5.0, 5.0]])
    head = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0]])
    p = make_params(n_particles=3, speed=0.1, delay=0, steps=1)
    traj = Simulation(p, initial=(pos, head)).run(1)
    s = np.sqrt(0.5)
    np.testing.assert_allclose(traj.headings[1], [[s, s], [s, s], [-1.0, 0.0]], atol=1e-15)
    np.testing.assert_allclose(traj.positions[1],
                               [[0.1 * s, 0.1 * s], [0.6 + 0.1 * s, 0.1 * s], [4.9, 5.0]],
                               atol=1e-15)


def test_own_heading_undelayed_neighbours_delayed():
    """τ = 2: particle 0 sees its own h(t) but particle 1's h(t-2) and r(t-2)."""
    pos = np.array([[0.0, 0.0], [0.8, 0.0]])
    head = np.array([[1.0, 0.0], [1.0, 0.0]])
    p = make_params(n_particles=2, speed=0.0, delay=2, leader_rule="hold", turn_angle=math.pi / 2,
                    steps=4)
    traj = Simulation(p, initial=(pos, head)).run(4)
    th1 = observables.heading_angles(traj.headings)[:, 1]
    # steps 1, 2: particle 1 still sees the leader's pre-hold heading (1, 0) from t-2 < 0
    np.testing.assert_allclose(th1[:3], 0.0, atol=1e-15)
    # step 3 = τ+1: h1(3) = norm(h1(2) + hL(0)) = norm((1,0) + (0,1)) -> π/4
    assert th1[3] == pytest.approx(math.pi / 4, abs=1e-15)
    # step 4: norm(h1(3) + hL(1)) with hL(1) = (0, 1)
    want = math.atan2(math.sin(math.pi / 4) + 1, math.cos(math.pi / 4))
    assert th1[4] == pytest.approx(want, abs=1e-15)


def test_noise_angles_uniform():
    """An isolated particle turns each step by exactly its noise angle ξ ~ U[-η, η]."""
    eta = 0.7
    p = make_params(n_particles=1, noise=eta, speed=0.3, steps=20000, seed=4)
    traj = run(p)
    xi = observables.turning_rates(observables.heading_angles(traj.headings))[:, 0]
    assert np.max(np.abs(xi)) <= eta + 1e-12
    assert stats.kstest(xi, stats.uniform(loc=-eta, scale=2 * eta).cdf).pvalue > 1e-3
    assert np.var(xi) == pytest.approx(eta ** 2 / 3, rel=0.03)   # the paper's η²/3


def test_periodic_positions_stay_in_box():
    p = make_params(n_particles=400, boundary="periodic", box_size=10.0, noise=1.0, speed=0.9,
                    delay=3, steps=300, init="uniform", initial_headings="random", seed=2)
    traj = run(p)
    assert traj.positions.min() >= 0.0 and traj.positions.max() < 10.0


def test_turn_hold_bias_rules():
    p = make_params(n_particles=30, flock_diameter=3.0, speed=0.5, leader_rule="turn",
                    turn_angle=0.01, steps=50, delay=1)
    th = observables.heading_angles(run(p).headings)
    np.testing.assert_allclose(np.diff(th[:, 0]), 0.01, atol=1e-13)
    p = p.replace(leader_rule="hold", turn_angle=0.3)
    th = observables.heading_angles(run(p).headings)
    np.testing.assert_allclose(th[:, 0], 0.3, atol=1e-14)
    # bias leaders: their update is the free one rotated by φ -> with η = 0 and everything
    # aligned, a lone biased particle turns by exactly φ per step
    p = make_params(n_particles=1, leader_rule="bias", n_leaders=1, turn_angle=0.02, steps=20,
                    leader_start=5)
    th = observables.heading_angles(run(p).headings)[:, 0]
    np.testing.assert_allclose(np.diff(th), [0.0] * 5 + [0.02] * 15, atol=1e-14)


def test_live_command_at_named_step_and_late_command():
    p = make_params(n_particles=5, speed=0.0, steps=10)
    sim = Simulation(p, commands=[])
    sim.schedule(LeaderCommand("turn", 0.1, 4, (2,)))
    traj = sim.run(6)
    th = observables.heading_angles(traj.headings)[:, 2]
    assert np.abs(th[:5]).max() < 1e-15 and th[5] == pytest.approx(0.1)
    sim.schedule(LeaderCommand("release", 0.0, 1, (2,)))    # for a step already past
    applied = sim.step()
    assert applied[0].late and applied[0].applied_step == 6


def test_translation_and_rotation_equivariance():
    p = make_params(n_particles=60, flock_diameter=5.0, delay=2, speed=0.3, noise=0.0,
                    initial_headings="random", steps=60, seed=9)
    sim = Simulation(p)
    pos0, head0 = sim.state.positions.copy(), sim.state.headings.copy()
    base = sim.run(p.steps)
    a = 0.7
    rot = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
    shift = np.array([12.5, -3.25])
    moved = Simulation(p, initial=(pos0 @ rot.T + shift, head0 @ rot.T)).run(p.steps)
    np.testing.assert_allclose(moved.positions, base.positions @ rot.T + shift, atol=1e-9)
    np.testing.assert_allclose(moved.headings, base.headings @ rot.T, atol=1e-9)


def test_seeded_reproducibility_and_reset():
    p = make_params(n_particles=100, noise=0.3, delay=2, steps=40, seed=7,
                    leader_rule="bias", n_leaders=5, turn_angle=0.1)
    sim = Simulation(p)
    a = sim.run(p.steps)
    sim.reset()
    b = sim.run(p.steps)
    assert np.array_equal(a.positions, b.positions) and np.array_equal(a.headings, b.headings)
    c = run(p.replace(seed=8))
    assert not np.array_equal(a.positions, c.positions)


def test_static_network_v0_zero():
    p = make_params(n_particles=200, speed=0.0, flock_diameter=10.0, leader_rule="hold",
                    leader_position="center", turn_angle=0.1, steps=30)
    traj = run(p)
    assert np.array_equal(traj.positions[0], traj.positions[-1])
    theta = observables.heading_angles(traj.headings)
    # information only spreads: no particle overshoots the leader's fixed angle (averaging)
    assert theta.max() <= 0.1 + 1e-14 and theta.min() >= -1e-14


def test_initial_conditions():
    p = make_params(n_particles=2000, flock_diameter=3.0, leader_rule="kick", turn_angle=1.0)
    sim = Simulation(p)
    pos = sim.state.positions
    r = np.hypot(pos[1:, 0], pos[1:, 1])
    assert r.max() <= 1.5
    # uniform in the disc: the fraction inside radius 0.75 is 1/4
    assert abs(np.mean(r < 0.75) - 0.25) < 0.03
    np.testing.assert_allclose(pos[0], [1.5, 0.0])         # leader on the front rim
    # the straight history: r(-k) = r(0) - k v0 x̂
    p5 = p.replace(delay=5)
    s5 = Simulation(p5)
    r_back, h_back = s5.state.delayed(5)
    np.testing.assert_allclose(r_back, s5.state.positions - [2.5, 0.0], atol=1e-15)
    assert np.all(h_back[:, 0] == 1.0)


def test_fork_continues_identically_and_independently():
    p = make_params(n_particles=120, noise=0.2, delay=3, boundary="periodic", init="uniform",
                    density=3.0, steps=30, seed=1)
    sim = Simulation(p)
    for _ in range(20):
        sim.step()
    branch = sim.fork()
    a = sim.run(15)
    b = branch.run(15)
    assert np.array_equal(a.positions, b.positions) and np.array_equal(a.headings, b.headings)
    # a branch with a bias command diverges, the parent is untouched by it
    c = sim.fork(commands=[LeaderCommand("bias", 0.1, sim.step_index, (0, 1, 2))])
    c.run(5)
    d = sim.fork()
    d.run(5)
    assert not np.array_equal(c.state.headings, d.state.headings)
    with pytest.raises(ValueError, match="delay and n_particles must equal"):
        sim.fork(params=p.replace(delay=4))


def test_dilute_periodic_box_uses_coarser_cells():
    """A big box with few particles: the cell grid is capped (no out-of-range cell index)."""
    from delay_vicsek_ros.engine.kernel import cell_grid
    pos = np.random.default_rng(0).random((10, 2)) * 200.0
    _, _, side, nx, ny = cell_grid(pos, 1.0, 200.0, True, 1024)
    assert nx * ny <= 1024 and side >= 1.0
    p = make_params(n_particles=10, boundary="periodic", box_size=200.0, init="uniform",
                    noise=0.3, steps=20, initial_headings="random")
    a, b = _both(p)
    np.testing.assert_allclose(a.positions, b.positions, atol=1e-12)
    for n in (2, 3, 5):
        got = neighbour_counts_cells(pos[:n], 1.0, 200.0, True, 4 * n)
        assert got.tolist() == adjacency_brute(pos[:n], 1.0, 200.0, True).sum(1).tolist()


# --------------------------------------------------------------------------- the SIMD kernel
@pytest.mark.parametrize("boundary", ["open", "periodic"])
def test_lane_count_does_not_change_a_bit(boundary):
    """Each SIMD lane adds its neighbours in the same order whatever the lane count W, so the
    neighbour sums are bit-for-bit identical for W = 2, 4, 8 and 16 (AVX2 and AVX-512 machines
    give the same trajectories)."""
    from delay_vicsek_ros.engine.kernel import neighbour_sums
    rng = np.random.default_rng(5)
    periodic = boundary == "periodic"
    for n, L in ((7, 3.0), (300, 7.2), (2000, 20.0), (500, 60.0)):
        pos = rng.random((n, 2)) * L
        head = rng.normal(size=(n, 2))
        sums = [neighbour_sums(pos, head, 1.0, L, periodic, 4 * n, lanes=w) for w in (2, 4, 8, 16)]
        for s in sums[1:]:
            assert np.array_equal(s, sums[0])
        ref = adjacency_brute(pos, 1.0, L, periodic).astype(float) @ head
        np.testing.assert_allclose(sums[0], ref, rtol=0, atol=1e-12)


def test_coincident_particles_are_neighbours():
    """|r_i − r_j| = 0 < R: distinct particles at the same point count each other (only i = j is
    excluded), in the cell list as in the brute force."""
    pos = np.array([[2.0, 2.0], [2.0, 2.0], [2.0, 2.0], [4.5, 4.5]])
    for periodic in (True, False):
        got = neighbour_counts_cells(pos, 1.0, 6.0, periodic, 100)
        assert got.tolist() == [2, 2, 2, 0]
        assert got.tolist() == adjacency_brute(pos, 1.0, 6.0, periodic).sum(1).tolist()


def test_cells_are_wider_than_r_with_margin():
    """L/R integral (the paper's boxes): the cells are a hair wider than R, so rounding of a
    coordinate's cell index can never put a pair closer than R two cells apart."""
    from delay_vicsek_ros.engine.kernel import CELL_MARGIN, cell_grid
    pos = np.zeros((1, 2))
    for L in (3.0, 15.811388300841896, 50.0, 158.11388300841898):
        _, _, side, nx, ny = cell_grid(pos, 1.0, L, True, 10**6)
        assert side >= 1.0 + CELL_MARGIN and nx == ny >= 3 or L == 3.0
        assert nx * side == pytest.approx(L)
    # a pair just inside R straddling a cell boundary on an integral grid
    two = np.array([[0.9999999999999999, 0.5], [1.9999999999999996, 0.5]])
    assert neighbour_counts_cells(two, 1.0, 50.0, True, 10**4).tolist() == [1, 1]


def test_fast_sincos_within_an_ulp_of_libm():
    from delay_vicsek_ros.engine.kernel import step_rotations, fast_sincos
    x = np.concatenate([np.linspace(-4 * math.pi, 4 * math.pi, 200_001),
                        [0.0, -0.0, 1e-300, math.pi / 4, math.pi / 2, math.pi, 2 * math.pi,
                         99_999.0, -12345.678]])
    c = np.empty_like(x)
    s = np.empty_like(x)
    zeros = np.zeros(len(x))
    # step_rotations(u, η, driven, b): driven particles turn by b exactly -> cos b, sin b
    step_rotations(zeros, 0.0, np.ones(len(x), bool), x, c, s)
    assert np.max(np.abs(c - np.cos(x))) <= 2.3e-16
    assert np.max(np.abs(s - np.sin(x))) <= 2.3e-16
    assert fast_sincos.py_func(0.3) == pytest.approx((math.cos(0.3), math.sin(0.3)), abs=1e-16)
    # beyond SINCOS_RANGE the loop falls back to libm exactly
    big = np.array([1e6, -3e7, 0.5])
    cb, sb = np.empty(3), np.empty(3)
    step_rotations(np.zeros(3), 0.0, np.ones(3, bool), big, cb, sb)
    assert cb[:2].tolist() == [math.cos(1e6), math.cos(-3e7)]
    assert sb[:2].tolist() == [math.sin(1e6), math.sin(-3e7)]


def test_noise_angles_are_numpy_uniform_bit_for_bit():
    """The kernel draws u = random() and turns by ξ = η(2u − 1): exactly the numbers
    ``Generator.uniform(-1, 1, N) * η`` gives (the noise stream of earlier versions)."""
    from delay_vicsek_ros.engine.kernel import step_rotations
    eta, n = 0.37, 1000
    u = np.random.default_rng(9).random(n)
    xi = np.random.default_rng(9).uniform(-1.0, 1.0, n) * eta
    assert np.array_equal((-1.0 + 2.0 * u) * eta, xi)
    c, s = np.empty(n), np.empty(n)
    step_rotations(u, eta, np.zeros(n, bool), np.zeros(n), c, s)
    np.testing.assert_allclose(np.arctan2(s, c), xi, rtol=0, atol=1e-15)


@pytest.mark.parametrize("delay", [0, 1, 5])
@pytest.mark.parametrize("rule", RULES)
def test_advance_equals_single_steps(delay, rule):
    """advance(k) (compiled multi-step calls, split at due commands, noise drawn k steps at once)
    is bit for bit k calls of step(), with commands due in between and a noise change."""
    p = make_params(n_particles=60, boundary="periodic", box_size=5.0, init="uniform",
                    initial_headings="random", delay=delay, noise=0.3, speed=0.3,
                    leader_rule=rule, turn_angle=0.4, n_leaders=5 if rule == "bias" else 1,
                    leader_start=7, steps=40, seed=3)
    a, b = Simulation(p), Simulation(p)
    for sim in (a, b):
        sim.schedule(LeaderCommand("kick", 0.2, 23, (0,)))
    for _ in range(17):
        a.step()
    a.set_noise(0.1)
    for _ in range(40):
        a.step()
    b.advance(17)
    b.set_noise(0.1)
    b.advance(40)
    assert a.state.step == b.state.step == 57
    assert np.array_equal(a.state.positions_history, b.state.positions_history)
    assert np.array_equal(a.state.headings_history, b.state.headings_history)
    assert [(x.command, x.applied_step) for x in a.applied] == \
        [(x.command, x.applied_step) for x in b.applied]
    # iterate() records the same frames as step() (it advances between records)
    c = Simulation(p)
    got = [(s, pos.copy()) for s, pos, _ in c.iterate(40, 7)]
    d = Simulation(p)
    want = [(0, d.state.positions.copy())]
    for _ in range(40):
        d.step()
        if d.state.step % 7 == 0:
            want.append((d.state.step, d.state.positions.copy()))
    assert [s for s, _ in got] == [s for s, _ in want]
    for (_, x), (_, y) in zip(got, want):
        assert np.array_equal(x, y)


@pytest.mark.parametrize("kind", ["paper", "resorted", "variant"])
def test_stepping_builds_the_frozen_state(kind):
    """The stepping loops build each step's State without the dataclass's ``__init__`` (the
    per-call cost of small flocks): it must still be the frozen State, every field of the
    dataclass set (a field added to State but not to the fast constructor fails here), equal to
    the one the constructor gives, and immutable."""
    import dataclasses

    from delay_vicsek_ros.engine.simulation import State

    extra = {"variant": dict(delay=0, delay_distribution="uniform", delay_min=0, delay_max=4)
             }.get(kind, dict(delay=3))
    p = make_params(n_particles=40, noise=0.2, seed=4, **extra)
    sim = Simulation(p, resort_every=2 if kind == "resorted" else None)
    assert (sim.model is not None) == (kind == "variant")
    assert (sim.resort_every > 0) == (kind == "resorted")
    names = {f.name for f in dataclasses.fields(State)}
    for move in (sim.step, lambda: sim.advance(1), lambda: sim.advance(9)):
        before = sim.state.step
        move()
        st = sim.state
        assert type(st) is State and set(vars(st)) == names
        assert st.step > before
        ref = State(st.step, st.positions_history, st.headings_history, st.order)
        assert all(getattr(st, k) is getattr(ref, k) for k in names)
        assert st == ref and repr(st) == repr(ref)
        with pytest.raises(dataclasses.FrozenInstanceError):
            st.step = 0
        np.testing.assert_array_equal(st.positions, ref.positions)
        np.testing.assert_array_equal(st.headings, ref.headings)


def test_vector_width_does_not_change_a_bit():
    """The update loops of the Vicsek and inertial spin dynamics are compiled with 512-bit
    vectors where the CPU has them (engine.simd.prefer_wide_vectors); recompiled without the
    hint they give the same bits, on free and driven particles, s_i = 0 exactly, angles beyond
    SINCOS_RANGE (libm) and positions outside the box; and the hint reaches LLVM."""
    from delay_vicsek_ros.engine import simd
    from delay_vicsek_ros.engine.dynamics import inertial_spin as ism
    from delay_vicsek_ros.engine.dynamics import vicsek_kernel as vk

    rng = np.random.default_rng(11)
    n, L = 4099, 30.0
    pos = rng.random((n, 2)) * L
    pos[:7] += 1.7 * L                       # more than one box away after the step
    head = rng.normal(size=(n, 2))
    head /= np.linalg.norm(head, axis=1)[:, None]
    G = rng.normal(size=(n, 2)) * 3
    G[10:20] = -head[10:20]                  # s_i = 0 exactly: keeps h_i(t)
    u = rng.random(n)
    driven = rng.random(n) < 0.05
    rotation = np.where(rng.random(n) < 0.1, rng.normal(size=n), 0.0)
    rotation[30:33] = 3e5                    # beyond SINCOS_RANGE: libm
    parts = (vk.step_rotations, vk.update_rotated, vk.rotate_update, ism.inertial_spin_update)
    builds = {wide: [simd.compiled_copy(f, wide) for f in parts] for wide in (True, False)}
    spin0 = rng.normal(size=n)
    for periodic in (True, False):
        outs = []
        for wide in (True, False):
            rot, upd, fused, spin_update = builds[wide]
            C, S = np.empty(n), np.empty(n)
            rot(u, 0.4, driven, rotation, C, S)
            op, oh = np.empty((n, 2)), np.empty((n, 2))
            upd(pos, head, driven, 0.5, L, periodic, op, oh, G, C, S)
            fp, fh = np.empty((n, 2)), np.empty((n, 2))
            fused(pos, head, u, 0.4, driven, rotation, 0.5, L, periodic, fp, fh, G)
            spin = spin0.copy()
            sp, sh = np.empty((n, 2)), np.empty((n, 2))
            spin_update(pos, head, spin, G, u - 0.5, driven, rotation, 0.5, 0.1, 1.0, 1.0,
                        0.9, 0.1, 0.01, L, periodic, np.empty(n), np.empty(n), sp, sh)
            outs.append((C, S, op, oh, fp, fh, spin, sp, sh))
        for a, b in zip(*outs):
            assert np.array_equal(a, b)
        assert np.array_equal(outs[0][2], outs[0][4])   # fused = rotations + update
    for wide, fns in builds.items():                     # the hint reaches LLVM (or not)
        for f in fns:
            assert all((simd.WIDE_VECTORS in ir) == wide for ir in f.inspect_llvm().values())


def test_initial_state_holds_the_ring_once():
    """The straight-motion history is written into the ring slot by slot: building the initial
    state allocates little more than the ring itself (no second copy of the ring at the peak), and the ring equals engine.initial.straight_history bit for bit."""
    import tracemalloc

    from delay_vicsek_ros.engine.initial import straight_history
    from delay_vicsek_ros.engine.simulation import initial_state

    for boundary in ("periodic", "open"):
        p = make_params(n_particles=20_000, delay=50, boundary=boundary, speed=0.7, seed=4,
                        init="uniform" if boundary == "periodic" else "disc")
        ring = 2 * (p.delay + 1) * p.n_particles * 2 * 8
        tracemalloc.start()
        state, _ = initial_state(p)
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        assert ring <= peak < 1.2 * ring, (peak / ring, boundary)
        depth = p.delay + 1
        pos, head = state.delayed(0)
        hp, hh = straight_history(pos, head, p.speed, p.delay,
                                  p.box_length if p.periodic else None)
        for lag in range(depth):
            assert np.array_equal(state.positions_history[(-lag) % depth], hp[lag])
            assert np.array_equal(state.headings_history[(-lag) % depth], hh[lag])
