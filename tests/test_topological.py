"""Topological neighbours: the k-nearest kernel against the numpy O(N²)
oracle (many seeds, ties, coincident points, clusters, points on the box edges, both search
paths), runs against the brute-force backend (open and periodic, τ ∈ {0, 1, 5}, mixed delays),
the invariance k = N − 1 in a dense cluster = metric with a large R, and the schema's checks.
No ROS.
"""
import numpy as np
import pytest

from delay_vicsek_ros import LeaderCommand, Simulation, make_params
from delay_vicsek_ros.engine.brute import adjacency_brute, topological_neighbours_brute
from delay_vicsek_ros.engine.neighbours.topological import (
    OCCUPANCY, TopologicalWorkspace, topological_grid, topological_neighbours, topological_sums,
    topological_sums_into)
from delay_vicsek_ros.params import ParameterError


def _both(pos, k, box, periodic):
    got = topological_neighbours(pos, k, box, periodic)
    want = topological_neighbours_brute(pos, k, box, periodic)
    assert np.array_equal(got, want), np.argwhere(got != want)[:5]


@pytest.mark.parametrize("periodic", [False, True])
@pytest.mark.parametrize("n,k", [(40, 1), (200, 7), (300, 20), (25, 24), (500, 7)])
def test_k_nearest_equal_the_oracle(periodic, n, k):
    rng = np.random.default_rng(n + k)
    L = float(np.sqrt(n / 4.0))
    for _ in range(4):
        pos = rng.random((n, 2)) * L if periodic else rng.normal(size=(n, 2)) * 2.0
        _both(pos, k, L, periodic)


@pytest.mark.parametrize("periodic", [False, True])
def test_ties_coincident_points_and_clusters(periodic):
    """A lattice (every distance tied many times: ties by the smaller index), coincident points
    (d = 0), a dense cluster in a dilute gas (the fast path's reach fails, the ring search takes
    over), a line, and points on the box edges (minimum image across the boundary)."""
    g = np.arange(8) * 0.5
    lattice = np.array([(x, y) for x in g for y in g])
    for k in (1, 4, 5, 8, 9, 12, 20, 63):
        _both(lattice, k, 4.0, periodic)
    rng = np.random.default_rng(0)
    _both(np.repeat(rng.random((20, 2)) * 3.0, 3, axis=0), 7, 3.0, periodic)
    cluster = np.concatenate([3.0 + 0.05 * rng.normal(size=(300, 2)),
                              10.0 * rng.random((300, 2))]) % 10.0
    _both(cluster, 7, 10.0, periodic)
    _both(np.stack([np.linspace(0, 4.9, 50), np.zeros(50)], axis=1), 7, 5.0, periodic)
    edges = np.array([[0.0, 0.0], [0.0, 4.999], [4.999, 0.0], [4.999, 4.999], [2.5, 0.0],
                      [0.0, 2.5], [2.5, 2.5], [1.0, 4.0], [4.0, 1.0], [0.001, 2.0]])
    _both(np.concatenate([edges, rng.random((30, 2)) * 5.0]), 3, 5.0, periodic)


def test_sums_are_the_adjacency_times_the_vectors_and_the_workspace_is_reusable():
    rng = np.random.default_rng(1)
    n, k, L = 400, 7, 10.0
    work = TopologicalWorkspace.allocate(n, k)
    out = np.empty((n, 2))
    for _ in range(3):
        pos = rng.random((n, 2)) * L
        vec = rng.normal(size=(n, 2))
        adj = np.zeros((n, n))
        adj[np.arange(n)[:, None], topological_neighbours_brute(pos, k, L, True)] = 1.0
        topological_sums_into(pos, vec, k, L, True, work, out)
        np.testing.assert_allclose(out, adj @ vec, rtol=0, atol=1e-13)
        np.testing.assert_allclose(topological_sums(pos, vec, k, L, True), out, rtol=0, atol=0)


# --------------------------------------------------------------------------- the hint
def _hinted(frames, k, box, periodic, factor):
    """Neighbour lists and sums of consecutive calls on one workspace (every call after the
    first starts each particle's threshold from ``factor`` x its previous k-th d²), each
    checked against the oracle and, bit for bit, against a fresh (unhinted) call."""
    n = len(frames[0])
    work = TopologicalWorkspace.allocate(n, k)
    work.hint_factor = factor
    out = np.empty((n, 2))
    vec = np.random.default_rng(7).normal(size=(n, 2))
    for pos in frames:
        pos = np.ascontiguousarray(pos)
        topological_sums_into(pos, vec, k, box, periodic, work, out)
        want = topological_neighbours_brute(pos, k, box, periodic)
        assert np.array_equal(work.neighbours, want), np.argwhere(work.neighbours != want)[:5]
        np.testing.assert_array_equal(out, topological_sums(pos, vec, k, box, periodic))
    return work


@pytest.mark.parametrize("periodic", [False, True])
@pytest.mark.parametrize("factor", [1e-6, 1.0, 1.15, 1e6])
def test_hinted_calls_equal_the_oracle_whatever_the_hint(periodic, factor):
    """The threshold hint only decides how many candidates are sorted, never which k are
    taken. Factors: 1e-6 (far too small: the threshold must grow), 1.0 (exactly the previous
    k-th d²: on repeated positions the ties sit at the threshold), 1.15 (the default), 1e6
    (every particle of the block a candidate: more than 8, the insertion path, no cell
    skipped). Frames: a gas moving a little, the same scaled by 3 (hints 9x too small) and back
    (9x too large), a lattice of spacing a/4 (periodic: every 4th line on a cell edge; every
    distance tied many times), twice, and moved across the periodic boundary; k = 7 (the
    network) and 12 (insertion)."""
    rng = np.random.default_rng(11)
    L = 12.0
    gas = rng.random((400, 2)) * (L / 3)
    frames = [gas, gas + 0.02 * rng.normal(size=gas.shape), 3.0 * gas, gas]
    side = topological_grid(gas, L, True, 800, OCCUPANCY)[2]     # the periodic grid's cell
    g = np.arange(int(round(4 * L / side))) * (side / 4)
    lattice = np.array([(x, y) for x in g for y in g])[:400]
    assert len(lattice) == 400 and lattice.max() < L
    frames += [lattice, lattice, (lattice + [L - side / 4, L - side / 2]) % L]
    if periodic:
        frames = [f % L for f in frames]
    for k in (7, 12):
        _hinted(frames, k, L, periodic, factor)


@pytest.mark.parametrize("periodic", [False, True])
def test_a_neighbour_from_beyond_the_last_radius_and_neighbours_that_move_away(periodic):
    """Particle 0 at (5, 5) has k = 3 neighbours at 0.4 (indices 1-3), particle 4 sits at 0.95
    (beyond its last k-th distance, in the next cell); then 4 jumps in to 0.1 (a neighbour
    that was not a candidate of the hint: 4 first, then two of 1-3), then 1-3 and 4 move out
    to 0.9 and 2.0 (the k-th distance grows past the hint). A dilute gas around them."""
    rng = np.random.default_rng(5)
    L = 10.0
    gas = 4.0 + 2.0 * rng.random((60, 2))
    gas = gas[np.hypot(gas[:, 0] - 5.0, gas[:, 1] - 5.0) > 2.5]
    ang = np.array([0.3, 0.3 + 2 * np.pi / 3, 0.3 + 4 * np.pi / 3])

    def frame(r_near, r4):
        near = 5.0 + r_near * np.stack([np.cos(ang), np.sin(ang)], axis=1)
        return np.concatenate([[[5.0, 5.0]], near, [[5.0 + r4, 5.0]], gas])

    frames = [frame(0.4, 0.95), frame(0.4, 0.1), frame(0.9, 2.0)]
    work = _hinted(frames[:1], 3, L, periodic, 1.15)
    first = work.neighbours[0].copy()
    vec = np.zeros((len(frames[0]), 2))
    out = np.empty_like(vec)
    assert set(first) == {1, 2, 3}
    for pos, head in zip(frames[1:], [4, None]):
        topological_sums_into(np.ascontiguousarray(pos), vec, 3, L, periodic, work, out)
        nb = work.neighbours[0]
        assert (nb[0] == 4 and set(nb[1:]) < {1, 2, 3}) if head else set(nb) == {1, 2, 3}
        assert np.array_equal(work.neighbours, topological_neighbours_brute(pos, 3, L,
                                                                            periodic))


def test_bad_arguments_name_the_value():
    with pytest.raises(ValueError, match=r"n_nearest k = 10 must be in \[1, N - 1\] = \[1, 9\]"):
        topological_neighbours(np.zeros((10, 2)), 10)
    with pytest.raises(ValueError, match="shape"):
        topological_neighbours(np.zeros((10, 3)), 2)


# --------------------------------------------------------------------------- runs
def _params(boundary, **kw):
    extra = dict(init="uniform", density=3.0, initial_headings="random") \
        if boundary == "periodic" else dict(flock_diameter=6.0)
    return make_params(dict(n_particles=80, boundary=boundary, noise=0.4, speed=0.3, steps=40,
                            seed=5, neighbours="topological", n_nearest=7, **extra) | kw)


@pytest.mark.parametrize("boundary", ["open", "periodic"])
@pytest.mark.parametrize("tau", [0, 1, 5])
def test_topological_run_equals_the_brute_force_backend(boundary, tau):
    p = _params(boundary, delay=tau, leader_rule="kick", turn_angle=1.0, leader_start=3)
    a = Simulation(p).run(p.steps)
    b = Simulation(p, backend="brute").run(p.steps)
    np.testing.assert_allclose(a.headings, b.headings, rtol=0, atol=1e-10)
    np.testing.assert_allclose(a.positions, b.positions, rtol=0, atol=1e-10)


def test_topological_with_mixed_delays_equals_the_brute_force_backend():
    p = _params("periodic", delay_distribution="uniform", delay_min=0, delay_max=5)
    a = Simulation(p).run(p.steps)
    b = Simulation(p, backend="brute").run(p.steps)
    np.testing.assert_allclose(a.headings, b.headings, rtol=0, atol=1e-10)


@pytest.mark.parametrize("dynamics", ["vicsek", "inertial_spin"])
def test_all_neighbours_of_a_dense_cluster_is_metric_with_a_large_radius(dynamics):
    """k = N − 1 in a cluster smaller than R: every particle sees all others either way."""
    n = 40
    extra = dict(noise=0.0, temperature=0.2) if dynamics == "inertial_spin" else dict(noise=0.3)
    base = dict(n_particles=n, flock_diameter=1.0, speed=0.2, delay=2, steps=30, seed=4,
                initial_headings="random", dynamics=dynamics, **extra)
    topo = make_params(base | dict(neighbours="topological", n_nearest=n - 1))
    metric = make_params(base | dict(radius=1e3))
    cmd = [LeaderCommand("kick", 1.0, 5, (0,))]
    a = Simulation(topo, commands=cmd).run(30)
    b = Simulation(metric, commands=cmd).run(30)
    d = a.positions[:, :, None, :] - a.positions[:, None, :, :]
    assert np.sqrt((d ** 2).sum(-1)).max() < 1e3          # the cluster stays within R
    np.testing.assert_allclose(a.headings, b.headings, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a.positions, b.positions, rtol=0, atol=1e-12)
    # and k < N − 1 is a different model
    c = Simulation(topo.replace(n_nearest=5), commands=cmd).run(30)
    assert np.abs(c.headings - a.headings).max() > 1e-3


def test_topological_neighbours_are_not_the_metric_ones():
    """Sanity of the oracle itself: at ρ0 = 4 a particle has ~12.6 metric neighbours within R,
    7 topological ones, all of them inside its metric disc when its 7th is closer than R."""
    rng = np.random.default_rng(3)
    n, L = 400, 10.0
    pos = rng.random((n, 2)) * L
    nb = topological_neighbours(pos, 7, L, True)
    adj = adjacency_brute(pos, 1.0, L, True)
    inside = adj[np.arange(n)[:, None], nb]
    assert inside.mean() > 0.95 and adj.sum(1).mean() > 10


@pytest.mark.parametrize("values, match", [
    (dict(neighbours="topological", n_nearest=30, n_particles=30),
     r"'n_nearest' = 30 with n_particles = 30.*\[1, 29\]"),
    (dict(n_nearest=5), r"'n_nearest' = 5 is set but neighbours = 'metric'"),
    (dict(neighbours="topological", n_nearest=0), r"'n_nearest' = 0 is out of range"),
    (dict(neighbours="nearest"), r"'neighbours' = 'nearest' is not valid.*'topological'"),
])
def test_bad_topological_parameters_are_rejected(values, match):
    with pytest.raises(ParameterError, match=match):
        make_params(values)
