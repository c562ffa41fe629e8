"""The 2D inertial spin model: compiled step = numpy oracle (metric and
topological, open and periodic, τ ∈ {0, 1, 5}, mixed delays, every leader rule), first-order
convergence in the time step, conservation of the total spin for η_f = T = 0 with symmetric
undelayed interactions (and its breaking by delay or topological neighbours), the overdamped
limit = the linearised Vicsek update, the stationary spin variance χT, the spin-wave frequency
and speed on a static lattice against theory/inertial_spin.py (NOTES.md §9), leader rules, the
schema's checks; the straight-motion history spaced v0·dt per step (random headings, τ > 0,
against a hand-iterated integrator); the trajectories pinned bit for bit (``PINNED``) and the
compiled normals (engine/normals.py) = numpy's. No ROS.
"""
import math

import numpy as np
import pytest

from delay_vicsek_ros import LeaderCommand, Simulation, make_params
from delay_vicsek_ros.engine.brute import adjacency_brute, spin_torque_brute
from delay_vicsek_ros.params import ParameterError
from delay_vicsek_ros.theory import inertial_spin as theory


def _params(boundary="open", **kw):
    extra = dict(init="uniform", density=3.0, initial_headings="random") \
        if boundary == "periodic" else dict(flock_diameter=5.0, initial_headings="random")
    return make_params(dict(n_particles=60, boundary=boundary, speed=0.5, steps=40, seed=7,
                            dynamics="inertial_spin", inertia=0.5, coupling=1.0, friction=0.7,
                            temperature=0.05, spin_time_step=0.1, **extra) | kw)


def _spins(sim):
    return sim.model.dynamics.spins


# --------------------------------------------------------------------------- oracle
@pytest.mark.parametrize("boundary", ["open", "periodic"])
@pytest.mark.parametrize("tau", [0, 1, 5])
@pytest.mark.parametrize("neighbours", ["metric", "topological"])
def test_compiled_step_equals_the_numpy_oracle(boundary, tau, neighbours):
    p = _params(boundary, delay=tau, neighbours=neighbours)
    cmds = [LeaderCommand("kick", 1.0, 2, (0,)), LeaderCommand("turn", 0.05, 5, (1,)),
            LeaderCommand("hold", 0.5, 8, (2,)), LeaderCommand("bias", 0.1, 3, (3, 4)),
            LeaderCommand("release", 0.0, 20, (1, 2))]
    a, b = Simulation(p, commands=cmds), Simulation(p, backend="brute", commands=cmds)
    ta, tb = a.run(p.steps), b.run(p.steps)
    np.testing.assert_allclose(ta.headings, tb.headings, rtol=0, atol=1e-10)
    np.testing.assert_allclose(ta.positions, tb.positions, rtol=0, atol=1e-10)
    np.testing.assert_allclose(_spins(a), _spins(b), rtol=0, atol=1e-10)
    assert np.abs(_spins(a)).max() > 0.1


def test_mixed_delays_equal_the_numpy_oracle():
    p = _params("periodic", delay_distribution="uniform", delay_min=0, delay_max=5)
    ta = Simulation(p).run(p.steps)
    tb = Simulation(p, backend="brute").run(p.steps)
    np.testing.assert_allclose(ta.headings, tb.headings, rtol=0, atol=1e-10)


def test_the_torque_is_the_cross_product_with_the_neighbour_sum():
    """Σ_j n_ij sin(θ_j − θ_i) = h_i × Σ_j n_ij h_j (what the kernel uses) for random data."""
    rng = np.random.default_rng(0)
    pos = rng.random((50, 2)) * 4
    th, thd = rng.uniform(-np.pi, np.pi, (2, 50))
    h = np.stack([np.cos(th), np.sin(th)], 1)
    hd = np.stack([np.cos(thd), np.sin(thd)], 1)
    adj = adjacency_brute(pos, 1.0, 4.0, True)
    s = adj.astype(float) @ hd
    np.testing.assert_allclose(h[:, 0] * s[:, 1] - h[:, 1] * s[:, 0],
                               spin_torque_brute(adj, hd, h), rtol=0, atol=1e-13)


# --------------------------------------------------------------------------- physics
def _static(n_side=6, spacing=0.9, **kw):
    """A static periodic square lattice (v0 = 0) with its 4 nearest neighbours within R = 1."""
    L = n_side * spacing
    g = (np.arange(n_side) + 0.5) * spacing
    pos = np.array([(x, y) for x in g for y in g])
    p = make_params(dict(n_particles=len(pos), boundary="periodic", box_size=L, speed=0.0,
                         init="uniform", dynamics="inertial_spin", friction=0.0,
                         temperature=0.0) | kw)
    return p, pos


def _run_angles(p, pos, theta0, steps):
    h0 = np.stack([np.cos(theta0), np.sin(theta0)], 1)
    tr = Simulation(p, initial=(pos, h0)).run(steps)
    return np.arctan2(tr.headings[..., 1], tr.headings[..., 0])


def test_first_order_convergence_in_the_time_step():
    """θ(t = 2) with dt = 0.1, 0.05, 0.025 against dt = 0.1/64: the error halves with dt."""
    rng = np.random.default_rng(1)
    pos = rng.random((30, 2)) * 3.0
    theta0 = rng.uniform(-1.0, 1.0, 30)
    h0 = np.stack([np.cos(theta0), np.sin(theta0)], 1)

    def final(dt):
        p = make_params(n_particles=30, speed=0.0, dynamics="inertial_spin", inertia=0.5,
                        coupling=1.0, friction=0.3, spin_time_step=dt)
        steps = int(round(2.0 / dt))
        th = Simulation(p, initial=(pos, h0)).run(steps, every=steps).headings[-1]
        return np.arctan2(th[:, 1], th[:, 0])

    ref = final(0.1 / 64)
    err = [np.abs(final(dt) - ref).max() for dt in (0.1, 0.05, 0.025)]
    assert err[0] > 1e-3                           # the test sees the discretisation
    for a, b in zip(err, err[1:]):
        assert 1.7 < a / b < 2.3, err


@pytest.mark.parametrize("neighbours", ["metric", "topological"])
def test_total_spin_is_conserved_without_friction_noise_and_delay(neighbours):
    """η_f = T = 0, τ = 0: Σ s_i stays 0 (to rounding) in a moving flock whose neighbour sets
    change; metric n_ij is symmetric. Topological n_ij is not, nor is any delayed interaction:
    then Σ s_i drifts."""
    base = dict(n_particles=50, flock_diameter=4.0, speed=0.3, initial_headings="random",
                dynamics="inertial_spin", friction=0.0, temperature=0.0, spin_time_step=0.1,
                seed=2)
    sim = Simulation(make_params(base))
    total, largest = [], 0.0
    for _ in range(300):
        sim.step()
        total.append(_spins(sim).sum())
        largest = max(largest, np.abs(_spins(sim)).max())
    assert largest > 0.5
    if neighbours == "metric":
        assert np.abs(total).max() < 1e-12 * 50 * largest
    for broken in (dict(delay=2), dict(neighbours="topological", n_nearest=5)):
        if broken.get("neighbours", "metric") != neighbours and "delay" not in broken:
            continue
        other = Simulation(make_params(base | broken))
        other.advance(300)
        assert abs(_spins(other).sum()) > 1e-3


def test_strongly_overdamped_limit_is_the_linearised_vicsek_update():
    """γ dt ≫ 1 with dt J/η_f = 1/(1 + n_c): on a lattice with n_c = 4 the inertial spin step
    is the Vicsek step up to O(δθ³); another dt differs at O(δθ)."""
    p, pos = _static(inertia=1e-4, friction=1.0, coupling=1.0, spin_time_step=0.2)
    vicsek = make_params(p.to_dict() | dict(dynamics="vicsek", inertia=1.0, friction=1.0,
                                            spin_time_step=0.1))
    rng = np.random.default_rng(3)
    delta = 0.01
    theta0 = delta * rng.uniform(-1, 1, len(pos))
    a = _run_angles(p, pos, theta0, 40)
    b = _run_angles(vicsek, pos, theta0, 40)
    assert np.ptp(b[-1]) < 0.5 * np.ptp(b[0])              # the flock aligns
    assert np.abs(a - b).max() < 5 * delta ** 3
    c = _run_angles(p.replace(spin_time_step=0.1), pos, theta0, 40)
    assert np.abs(c - b).max() > 0.05 * delta


def test_stationary_spin_variance_is_inertia_times_temperature():
    """J = 0: each spin is an exact Ornstein-Uhlenbeck step, ⟨s²⟩ = χ T at any dt."""
    p = make_params(n_particles=4000, speed=0.0, boundary="periodic", init="uniform",
                    dynamics="inertial_spin", coupling=0.0, inertia=2.0, friction=3.0,
                    temperature=0.25, spin_time_step=0.5, seed=11)
    sim = Simulation(p)
    sim.advance(30)                                          # γ t = 22: stationary
    var = np.mean(_spins(sim) ** 2)
    assert abs(var / (2.0 * 0.25) - 1.0) < 0.06             # 4000 samples: σ ≈ 2.2 %


@pytest.mark.parametrize("neighbours", ["metric", "topological"])
def test_spin_wave_frequency_and_speed_on_a_static_lattice(neighbours):
    """A standing wave θ = ε cos(k x), k = 2π/L, on a periodic 40 x 40 square lattice
    (η_f = T = 0, 4 neighbours at a < R, the diagonals at √2 a > R): its frequency is the
    scheme's cos(ω dt) = 1 − dt² J λ/(2χ) with λ = 2(1 − cos ka), and ω/k the speed a √(J/χ)
    up to the lattice and time-step corrections."""
    n_side, a = 40, 0.9
    chi, J, dt = 0.8, 1.5, 0.05
    L = n_side * a
    g = (np.arange(n_side) + 0.5) * a
    pos = np.array([(x, y) for x in g for y in g])
    kw = dict(neighbours="topological", n_nearest=4) if neighbours == "topological" else {}
    p = make_params(n_particles=len(pos), boundary="periodic", box_size=L, speed=0.0,
                    init="uniform", dynamics="inertial_spin", inertia=chi, coupling=J,
                    friction=0.0, temperature=0.0, spin_time_step=dt, **kw)
    k = 2 * np.pi / L
    eps = 1e-4
    mode = np.cos(k * pos[:, 0])
    steps = 300
    th = _run_angles(p, pos, eps * mode, steps)
    amp = th @ mode / (mode @ mode)                          # (steps+1,)
    # the recurrence A_{n+1} + A_{n-1} = 2 cos(ω dt) A_n, least squares for cos(ω dt)
    x = amp[1:-1]
    cos_w = x @ (amp[2:] + amp[:-2]) / (2 * x @ x)
    omega = math.acos(cos_w) / dt
    lam = 2 * (1 - math.cos(k * a))
    assert omega == pytest.approx(theory.scheme_frequency(lam, J, chi, dt), rel=1e-6)
    assert omega == pytest.approx(theory.lattice_frequency(lam, J, chi), rel=1e-3)
    c = theory.spin_wave_speed(J, chi, a)
    assert omega / k == pytest.approx(c, rel=3e-3)           # (2/ka) sin(ka/2) = 0.9974
    assert omega / k != pytest.approx(c, rel=1e-5)           # ... and not exactly


def test_leader_rules_drive_the_inertial_spin_model():
    """turn: the leader rotates by φ per step exactly, with spin χφ/dt; hold: heading kept and
    spin 0; after release the leader's spin relaxes with the friction."""
    p = _params(temperature=0.0, n_particles=20)
    sim = Simulation(p, commands=[LeaderCommand("turn", 0.02, 0, (0,)),
                                  LeaderCommand("hold", 0.3, 0, (1,))])
    th0 = np.arctan2(*sim.state.headings[:2, ::-1].T)
    sim.advance(10)
    th = np.arctan2(*sim.state.headings[:2, ::-1].T)
    d = np.angle(np.exp(1j * (th - th0)))
    assert d[0] == pytest.approx(10 * 0.02, abs=1e-12) and d[1] == pytest.approx(0.3, abs=1e-12)
    assert _spins(sim)[0] == pytest.approx(0.5 * 0.02 / 0.1) and _spins(sim)[1] == 0.0


def test_fork_copies_the_spins():
    """A fork at step 10 continues exactly like the original (same spins, same noise), and
    stepping the fork leaves the original's spins alone."""
    p = _params("periodic", delay=2)
    ref = Simulation(p)
    ref.advance(10)
    fork = ref.fork()
    assert fork.model.dynamics.spins is not ref.model.dynamics.spins
    before = _spins(ref).copy()
    fork.advance(10)
    assert np.array_equal(_spins(ref), before)
    ref.advance(10)
    assert np.array_equal(_spins(ref), _spins(fork))
    assert np.array_equal(ref.state.headings, fork.state.headings)


@pytest.mark.parametrize("values, match", [
    (dict(dynamics="inertial_spin", noise=0.1), r"'noise' = 0.1 with dynamics = 'inertial_spin'"),
    (dict(inertia=2.0), r"'inertia' = 2.0 is set but dynamics = 'vicsek'"),
    (dict(dynamics="inertial_spin", inertia=0.0), r"'inertia' = 0.0 is out of range.*\(0, "),
    (dict(dynamics="inertial_spin", spin_time_step=0.0), r"'spin_time_step' = 0.0 is out of"),
    (dict(dynamics="inertial_spin", friction=-1.0), r"'friction' = -1.0 is out of range"),
])
def test_bad_inertial_spin_parameters_are_rejected(values, match):
    with pytest.raises(ParameterError, match=match):
        make_params(values)


# --------------------------------------------------------------------------- pinned bits
#: sha256 (first 16 hex digits) of the trajectories below, those the committed inertia studies of
#: OUTLOOK.md were run on: the compiled inertial spin step must keep producing them bit for bit.
#: The τ = 5 digests are those of the straight-motion history spaced v0·dt per step, as the
#: dynamics move (test_the_history_moves_v0_dt_per_step_like_the_dynamics); τ = 0 reads no
#: history.
PINNED = {
    ("open", 0, 0.05, 0.7): "398314e75e7916fc",
    ("open", 5, 0.05, 0.7): "ae845d23a8a8495a",
    ("periodic", 0, 0.05, 0.7): "1a78c2f296736431",
    ("periodic", 5, 0.05, 0.7): "5900474de18df515",
    ("open", 0, 0.0, 0.0): "98e035131dfd6d5c",              # γ = 0: gain = dt, no noise
    ("periodic", 5, 2.0, 20.0): "da9308d0f92c60ee",         # overdamped, hot
    ("periodic", 5, 0.05, 0.7, 2500, 30): "36aea29993978d28",   # a larger flock
}


def _trajectory_digest(boundary, tau, temperature, friction, n=80, steps=300):
    import hashlib

    p = _params(boundary, n_particles=n, delay=tau, temperature=temperature,
                friction=friction, steps=steps)
    cmds = [LeaderCommand("kick", 1.0, 20, (0,)), LeaderCommand("turn", 0.05, 40, (1,)),
            LeaderCommand("hold", 0.5, 60, (2,)), LeaderCommand("bias", 0.1, 30, (3, 4)),
            LeaderCommand("release", 0.0, 150, (1, 2, 3, 4))]
    sim = Simulation(p, commands=cmds)
    tr = sim.run(steps)
    h = hashlib.sha256()
    for a in (tr.positions, tr.headings, _spins(sim)):
        h.update(np.ascontiguousarray(a, dtype="<f8").tobytes())
    return h.hexdigest()[:16]


@pytest.mark.parametrize("case", list(PINNED))
def test_trajectories_are_bit_for_bit_those_of_main(case):
    """300 steps of N = 80 with T > 0 (and the γ = 0 and overdamped corners), τ ∈ {0, 5}, open
    and periodic, every leader rule, and 30 steps of N = 2500: positions,
    headings (every step) and final spins hash to the digests computed on main's code."""
    assert _trajectory_digest(*case) == PINNED[case]


def test_numba_normals_are_numpys_bit_for_bit():
    """standard_normal_into = Generator.standard_normal: the same 10⁶ numbers, the tail beyond
    the ziggurat's base r = 3.654 (its rejection loop) among them, and the generator left in
    the same state (the same number of raw draws consumed); every numpy bit generator (their
    C functions are looked up once per type), sizes 0 and 1, two draws in a row."""
    from delay_vicsek_ros.engine.normals import standard_normal_into

    a, b = np.random.default_rng(3), np.random.default_rng(3)
    x = standard_normal_into(a, np.empty(1_000_000))
    assert np.array_equal(x, b.standard_normal(1_000_000))
    assert (np.abs(x) > 3.6541528853610088).sum() > 100
    assert a.bit_generator.state == b.bit_generator.state
    for kind in (np.random.PCG64, np.random.PCG64DXSM, np.random.Philox, np.random.SFC64,
                 np.random.MT19937):
        a, b = np.random.Generator(kind(5)), np.random.Generator(kind(5))
        for n in (0, 1, 20_000, 7):
            assert np.array_equal(standard_normal_into(a, np.empty(n)), b.standard_normal(n))
        assert np.array_equal(a.bit_generator.random_raw(64), b.bit_generator.random_raw(64))


@pytest.mark.parametrize("backend", ["cells", "brute"])
def test_the_draw_is_numpys_standard_normal(backend):
    """The compiled part (numba) and the oracle (numpy) draw the same normals, twice in a
    row (the second draw continues the stream)."""
    p = _params(n_particles=300)
    sim = Simulation(p, backend=backend)
    a, b = np.random.default_rng(9), np.random.default_rng(9)
    for _ in range(2):
        assert np.array_equal(sim.model.dynamics.draw(a, 300), b.standard_normal(300))


# --------------------------------------------------------------------------- history
def _hand_iterated(p, pos0, head0, steps, history_step):
    """An independent numpy integrator of the documented scheme (noiseless, open space, no
    leaders, spins 0 at t = 0): S_i(s) = Σ_{j≠i, |r_i(s) − r_j(s)| < R} h_j(s) with the history
    r(−k) = r(0) − k·history_step·h(0), h(−k) = h(0); s ← e^{−γ dt} s + (1 − e^{−γ dt})/γ J
    h_i × S_i(t − τ), θ ← θ + dt s/χ, r ← r + v0 dt h. Returns the headings (steps, N, 2)."""
    tau, dt = p.delay, p.spin_time_step
    gamma = p.friction / p.inertia
    decay, gain = math.exp(-gamma * dt), -math.expm1(-gamma * dt) / gamma
    past = {-k: (pos0 - k * history_step * head0, head0) for k in range(tau + 1)}
    pos, th, spin = pos0.copy(), np.arctan2(head0[:, 1], head0[:, 0]), np.zeros(len(pos0))
    out = []
    for t in range(steps):
        past[t] = (pos, np.stack([np.cos(th), np.sin(th)], 1))
        dp, dh = past[t - tau]
        d = dp[None, :, :] - dp[:, None, :]
        adj = np.einsum("ijk,ijk->ij", d, d) < p.radius ** 2
        np.fill_diagonal(adj, False)
        s = adj.astype(float) @ dh
        h = past[t][1]
        spin = decay * spin + gain * p.coupling * (h[:, 0] * s[:, 1] - h[:, 1] * s[:, 0])
        th = th + dt * spin / p.inertia
        pos = pos + p.speed * dt * np.stack([np.cos(th), np.sin(th)], 1)
        out.append(np.stack([np.cos(th), np.sin(th)], 1))
    return np.array(out)


def test_the_history_moves_v0_dt_per_step_like_the_dynamics():
    """Random headings, τ = 3, dt = 0.2, T = 0: the first τ + 1 steps read the straight-motion
    history, whose slots must be spaced by the distance the dynamics move in one step, v0·dt,
    not v0. Compiled and brute backends agree with an independent hand-iterated integrator of
    the documented scheme to rounding, and that integrator with the history spaced v0 per step
    differs at step 1 by far more (the test can fail). An aligned start cannot see a wrong
    spacing: with equal headings every slot is a rigid translation of r(0), the relative
    positions and so the neighbour sums are the same, hence the random headings here."""
    p = make_params(dict(n_particles=100, boundary="open", flock_diameter=4.0, speed=1.0,
                         initial_headings="random", steps=5, seed=11, delay=3,
                         dynamics="inertial_spin", inertia=0.5, coupling=1.0, friction=0.7,
                         temperature=0.0, spin_time_step=0.2))
    steps = p.delay + 2
    sims = Simulation(p), Simulation(p, backend="brute")
    pos0, head0 = (a.copy() for a in sims[0].state.delayed(0))
    ref = _hand_iterated(p, pos0, head0, steps, p.speed * p.spin_time_step)
    wrong = _hand_iterated(p, pos0, head0, steps, p.speed)
    for sim in sims:
        got = sim.run(steps).headings[1:]
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-9)
    assert np.abs(wrong[0] - ref[0]).max() > 0.05
