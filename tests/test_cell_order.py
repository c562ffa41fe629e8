"""Cell-order storage (engine/cell_order.py) and the grid-sized workspace of the fast path.

The re-sort is forced on at small N (``resort_every``); no ROS in here.
"""
import math

import numpy as np
import pytest

from delay_vicsek_ros import LeaderCommand, Simulation, make_params
from delay_vicsek_ros.engine import neighbour_counts_cells
from delay_vicsek_ros.engine.cell_order import RESORT_EVERY, RESORT_MIN_PARTICLES
from delay_vicsek_ros.engine.workspace import cells_bound, make_workspace


def _periodic(n=400, **kw):
    base = dict(n_particles=n, boundary="periodic", init="uniform", density=3.0,
                initial_headings="random", delay=3, noise=0.3, speed=0.3, steps=60, seed=2)
    base.update(kw)
    return make_params(**base)


@pytest.mark.parametrize("boundary", ["open", "periodic"])
@pytest.mark.parametrize("delay", [0, 5])
@pytest.mark.parametrize("rule", ["turn", "kick", "hold", "bias"])
def test_resorted_cells_equal_brute_force(boundary, delay, rule):
    """The O(N²) oracle (public order, same noise draws) against the re-sorted fast path, every
    rule: a wrong permutation of noise, controls, commands or ring slots is an O(1) error."""
    for seed in range(2):
        extra = dict(init="uniform", density=3.0, initial_headings="random") \
            if boundary == "periodic" else dict(flock_diameter=8.0)
        p = make_params(n_particles=150, boundary=boundary, delay=delay, noise=0.4, speed=0.3,
                        leader_rule=rule, turn_angle=0.3, n_leaders=7 if rule == "bias" else 1,
                        leader_start=3, steps=100, seed=seed, **extra)
        sim = Simulation(p, resort_every=3)
        a = sim.run(p.steps)
        b = Simulation(p, backend="brute").run(p.steps)
        assert not np.array_equal(sim.state.order, np.arange(150))   # the storage is permuted
        np.testing.assert_allclose(a.headings, b.headings, rtol=0, atol=1e-12)
        np.testing.assert_allclose(a.positions, b.positions, rtol=0, atol=1e-12)


def test_resorted_run_is_byte_identical_from_call_to_call_and_batching():
    p = _periodic(leader_rule="kick", turn_angle=1.0, leader_start=10)
    a = Simulation(p, resort_every=7).run(60)
    b = Simulation(p, resort_every=7).run(60)
    c = Simulation(p, resort_every=7).run(60, 9)      # other batches between records
    stepped = Simulation(p, resort_every=7)
    for _ in range(60):
        stepped.step()
    assert a.positions.tobytes() == b.positions.tobytes()
    assert a.headings.tobytes() == b.headings.tobytes()
    np.testing.assert_array_equal(c.headings, a.headings[::9])
    np.testing.assert_array_equal(stepped.state.headings, a.headings[-1])
    np.testing.assert_array_equal(stepped.state.positions, a.positions[-1])


def test_noiseless_resorted_trajectories_stay_within_rounding():
    """Only the neighbour summation order changes: after 200 noiseless steps of a disordered
    periodic flock (N = 4000, ρ0 = 4, τ = 5) the headings differ by < 1e-12 (measured: ~1e-14)."""
    p = make_params(n_particles=4000, boundary="periodic", init="uniform", density=4.0,
                    initial_headings="random", delay=5, noise=0.0, speed=0.5, seed=3)
    off = Simulation(p, resort_every=0).run(200, 50)
    on_sim = Simulation(p, resort_every=10)
    on = on_sim.run(200, 50)
    assert not np.array_equal(on_sim.state.order, np.arange(4000))
    dh = np.abs(on.headings - off.headings).max()
    dr = np.abs(on.positions - off.positions).max()
    assert dh < 1e-12 and dr < 1e-11, (dh, dr)
    # (the flock did evolve: the comparison is not between two frozen states)
    assert np.abs(on.headings[-1] - on.headings[0]).max() > 0.1


def test_isolated_particles_are_bit_identical_so_the_noise_is_drawn_in_public_order():
    """v0 = 0 in a dilute box: a particle with at most one neighbour has nothing to reorder, so
    its noisy heading must equal the unsorted run's bit for bit — only if particle i receives
    the public draw u_i whatever its storage row."""
    p = make_params(n_particles=400, boundary="periodic", init="uniform", density=0.02,
                    initial_headings="random", delay=2, noise=1.0, speed=0.0, seed=5)
    off = Simulation(p, resort_every=0).run(30)
    on = Simulation(p, resort_every=4).run(30)
    counts = neighbour_counts_cells(off.positions[0], p.radius, p.box_length, True, 4 * 400)
    lonely = counts <= 1
    assert lonely.sum() > 300
    np.testing.assert_array_equal(on.headings[:, lonely], off.headings[:, lonely])
    np.testing.assert_allclose(on.headings, off.headings, rtol=0, atol=1e-12)


def test_commands_name_public_indices():
    """A turn leader i (driven: no sums at all) turns by exactly φ per step, a kick of j rotates
    h_j(t) of the public particle j, with the storage re-sorted under them."""
    p = _periodic(noise=0.2)
    i, j, phi = 17, 250, 0.25
    cmds = [LeaderCommand("turn", phi, 5, (i,)), LeaderCommand("kick", 1.0, 23, (j,))]
    sim = Simulation(p, commands=cmds, resort_every=3)
    ref = Simulation(p, commands=cmds, resort_every=0)
    tr, tref = sim.run(40), ref.run(40)
    c, s = math.cos(phi), math.sin(phi)
    h = tr.headings[:, i]
    for t in range(6, 40):
        assert h[t, 0] == c * h[t - 1, 0] - s * h[t - 1, 1]
        assert h[t, 1] == s * h[t - 1, 0] + c * h[t - 1, 1]
    # the kick of j is recorded at step 23 (the kicked state), as without the re-sort
    np.testing.assert_allclose(tr.headings[23, j], tref.headings[23, j], rtol=0, atol=1e-12)
    np.testing.assert_allclose(tr.headings, tref.headings, rtol=0, atol=1e-12)
    assert [a.applied_step for a in sim.applied] == [5, 23]


def test_fork_and_reset_with_resort():
    p = _periodic()
    whole = Simulation(p, resort_every=5).run(77)
    sim = Simulation(p, resort_every=5)
    sim.advance(37)
    branch = sim.fork()
    sim.advance(40)
    branch.advance(40)
    for s in (sim, branch):
        np.testing.assert_array_equal(s.state.headings, whole.headings[-1])
        np.testing.assert_array_equal(s.state.positions, whole.positions[-1])
    assert branch.state.order is not sim.state.order
    quiet = sim.fork(params=p.replace(noise=0.0))
    quiet.advance(3)
    np.testing.assert_array_equal(sim.state.headings, whole.headings[-1])   # parent untouched
    sim.reset()
    again = sim.run(77)
    np.testing.assert_array_equal(again.headings, whole.headings)


def test_default_engagement_and_bad_values():
    assert Simulation(_periodic()).resort_every == 0                        # paper sizes: off
    big = make_params(n_particles=RESORT_MIN_PARTICLES, boundary="periodic", init="uniform")
    assert Simulation(big).resort_every == RESORT_EVERY
    assert Simulation(big, resort_every=0).resort_every == 0
    assert Simulation(_periodic(), backend="brute", resort_every=5).resort_every == 0
    assert Simulation(_periodic(delay=0, delay_distribution="poisson", delay_mean=2.0, delay_max=6),
                      resort_every=5).resort_every == 0                       # variants: plain
    for bad in (-1, 2.5, True, "5"):
        with pytest.raises(ValueError, match="resort_every"):
            Simulation(_periodic(), resort_every=bad)


def _resorts(sim, stretches, steps):
    """How many of ``stretches`` stretches of ``steps`` steps changed the storage order."""
    count = 0
    for _ in range(stretches):
        before = sim.state.order.copy()
        sim.advance(steps)
        count += not np.array_equal(before, sim.state.order)
    return count


def test_the_default_resort_is_skipped_while_the_storage_keeps_the_columns_order(monkeypatch):
    """A coherent flock (η = 0, aligned: every particle moves alike, so each storage row keeps
    its neighbours) is sorted once, at t = 0, and never again; a disordered one (random
    headings, η = 0.5: particles cross many columns in 50 steps) at every check, as with an
    explicit ``resort_every``. Either way the run is byte-identical from call to call and over
    any batching (the decision depends only on the state at the check), and within rounding of
    the plain storage."""
    from delay_vicsek_ros.engine import cell_order

    monkeypatch.setattr(cell_order, "RESORT_MIN_PARTICLES", 500)
    coherent = _periodic(n=3000, density=4.0, initial_headings="aligned", noise=0.0, speed=0.5)
    sim = Simulation(coherent)
    assert sim.resort_every == RESORT_EVERY and sim._order.far == cell_order.RESORT_FAR_FRACTION
    sim.advance(1)                                       # the sort at t = 0
    assert not np.array_equal(sim.state.order, np.arange(3000))
    assert _resorts(sim, 6, RESORT_EVERY) == 0
    assert _resorts(Simulation(coherent, resort_every=RESORT_EVERY), 6, RESORT_EVERY) == 6

    disordered = _periodic(n=3000, density=4.0, initial_headings="random", noise=0.5, speed=0.5)
    dis = Simulation(disordered)
    dis.advance(1)
    assert _resorts(dis, 6, RESORT_EVERY) == 6
    for p in (coherent, disordered):
        a = Simulation(p).run(160)
        stepped = Simulation(p)
        for k in (1, 49, 50, 60):                        # batches across the checks
            stepped.advance(k)
        assert a.headings[-1].tobytes() == Simulation(p).run(160).headings[-1].tobytes()
        assert stepped.state.headings.tobytes() == a.headings[-1].tobytes()
        off = Simulation(p, resort_every=0).run(160)
        assert np.abs(a.headings - off.headings).max() < 1e-12


def test_workspace_is_sized_from_the_grid_and_grows_for_an_open_flock():
    """Periodic: cur/start hold exactly the fixed grid (>= 10× less than the worst-grid bound);
    open: a spreading flock outgrows its first workspace, which grows, and the run equals one
    with the worst-grid workspace bit for bit."""
    per = Simulation(_periodic(n=4000))
    assert len(per._work.start) * 10 < cells_bound(per._cap)
    p = make_params(n_particles=300, flock_diameter=4.0, initial_headings="random", noise=0.5,
                    speed=1.0, delay=2, seed=4)
    grown = Simulation(p)
    first = len(grown._work.start)
    full = Simulation(p)
    full._work = make_workspace(300, full._cap, p.radius, 1.0, False)
    a, b = grown.run(150), full.run(150)
    assert len(grown._work.start) > first
    np.testing.assert_array_equal(a.positions, b.positions)
    np.testing.assert_array_equal(a.headings, b.headings)


@pytest.mark.parametrize("delay", [0, 2])
def test_step_grows_the_workspace_and_equals_advance(delay):
    """step() goes through the kernel's flat entry point one step at a time: on a spreading open
    flock it must grow the workspace when the grid outgrows it (the step is redone, not skipped
    or half done) and give advance()'s bits, τ = 0 (the spare output arrays) included."""
    p = make_params(n_particles=300, flock_diameter=4.0, initial_headings="random", noise=0.5,
                    speed=1.0, delay=delay, seed=4)
    stepped, advanced = Simulation(p), Simulation(p)
    first = len(stepped._work.start)
    for _ in range(150):
        stepped.step()
    advanced.advance(150)
    assert len(stepped._work.start) > first
    assert stepped.state.step == advanced.state.step == 150
    np.testing.assert_array_equal(stepped.state.positions_history,
                                  advanced.state.positions_history)
    np.testing.assert_array_equal(stepped.state.headings_history,
                                  advanced.state.headings_history)


def _anon_huge_kib(lo: int, hi: int) -> int:
    """AnonHugePages (KiB) of this process's mappings overlapping [lo, hi)."""
    total, overlaps = 0, False
    with open("/proc/self/smaps") as fh:
        for line in fh:
            head = line.split()[0]
            if "-" in head and len(line.split()) >= 5:
                a, b = (int(x, 16) for x in head.split("-"))
                overlaps = a < hi and b > lo
            elif overlaps and line.startswith("AnonHugePages:"):
                total += int(line.split()[1])
    return total


def test_large_scratch_arrays_are_zeroed_and_on_huge_pages():
    """workspace.hugepage_zeros: np.zeros below HUGEPAGE_MIN_BYTES; above, a zero-filled,
    writeable, 2 MiB-aligned array that the kernel backs with transparent huge pages (where it
    offers them: checked on Linux with THP in 'madvise' or 'always' mode)."""
    import mmap

    from delay_vicsek_ros.engine.workspace import HUGEPAGE_MIN_BYTES, hugepage_zeros

    small = hugepage_zeros(10, np.int32)
    assert small.dtype == np.int32 and small.shape == (10,) and not small.any()
    a = hugepage_zeros(3_000_000, np.int32)
    assert a.nbytes >= HUGEPAGE_MIN_BYTES
    assert a.dtype == np.int32 and a.shape == (3_000_000,) and a.flags.writeable
    assert a.flags.c_contiguous and not a.any()
    a[:] = np.arange(a.size, dtype=np.int32)         # the kernel's writes land in it
    assert a[-1] == a.size - 1
    try:
        with open("/sys/kernel/mm/transparent_hugepage/enabled") as fh:
            mode = fh.read()
    except OSError:
        pytest.skip("no transparent huge pages here")
    if not hasattr(mmap, "MADV_HUGEPAGE") or "[never]" in mode:
        pytest.skip(f"transparent huge pages off: {mode.strip()}")
    assert a.ctypes.data % (2 << 20) == 0
    assert _anon_huge_kib(a.ctypes.data, a.ctypes.data + a.nbytes) >= 2048
    sim = Simulation(make_params(n_particles=300_000, boundary="periodic", init="uniform",
                                 density=4.0, delay=1, seed=2))
    sim.advance(2)
    for arr in (sim._work.slot, sim._work.start, sim._order.order):
        assert _anon_huge_kib(arr.ctypes.data, arr.ctypes.data + arr.nbytes) >= 2048


@pytest.mark.parametrize("case", ["periodic", "open", "open, one column", "periodic, 3 x 3"])
def test_the_window_neighbour_sums_are_the_sorted_pair_sums_bit_for_bit(case):
    """neighbours.metric_window (large flocks: the rows pulled column by column into a window,
    the sums written straight to G) against the plain sort + pair sums + gather: the same sums,
    bit for bit, on a storage in cell order (as the large flocks') and on a random one, and the
    same row starts; a flock in one column of an open grid; the smallest periodic grid (3 x 3
    columns: the ghost columns are the columns next to them); and, with no room for the
    indices of the rows, the plain path."""
    from delay_vicsek_ros.engine.neighbours.metric_simd import gather_sums, pair_sums_host
    from delay_vicsek_ros.engine.neighbours.metric_window import neighbour_sums_window_host

    n, rng = 5000, np.random.default_rng(8)
    periodic = case.startswith("periodic")
    side = 3.2 if "3 x 3" in case else math.sqrt(n / 4.0)
    pos = rng.random((n, 2)) * side
    if case == "open, one column":
        pos[:, 0] *= 0.5 / side
    head = rng.normal(size=(n, 2))
    for storage in (np.lexsort((pos[:, 1], pos[:, 0])), rng.permutation(n)):
        dp, dh = np.ascontiguousarray(pos[storage]), np.ascontiguousarray(head[storage])
        ref = make_workspace(n, 4 * n, 1.0, side, periodic)
        assert pair_sums_host(dp, dh, 1.0, side, periodic, ref.cap, ref.slot, ref.cur,
                               ref.start, ref.rows, ref.row_sums) is None
        gather_sums(ref.slot, ref.row_sums, ref.sums)
        ws = make_workspace(n, 4 * n, 1.0, side, periodic)
        perm = np.full(ws.rows.shape[0], -1, np.int32)
        assert neighbour_sums_window_host(dp, dh, 1.0, side, periodic, ws.cap, ws.slot, ws.cur,
                                          ws.start, ws.rows, ws.row_sums, ws.sums, perm) == 0
        assert ws.sums.tobytes() == ref.sums.tobytes()
        assert ws.start.tobytes() == ref.start.tobytes()
        pulled = perm[perm >= 0]                              # every particle's row, once
        assert np.array_equal(np.sort(pulled), np.arange(n))
        assert np.abs(ref.sums).sum() > 0
        short = np.full(n - 1, -1, np.int32)                  # no room for the rows' indices:
        ws.sums[:] = 0.0                                         # the plain path
        assert neighbour_sums_window_host(dp, dh, 1.0, side, periodic, ws.cap, ws.slot, ws.cur,
                                          ws.start, ws.rows, ws.row_sums, ws.sums, short) == 0
        assert ws.sums.tobytes() == ref.sums.tobytes() and (short == -1).all()


def test_a_large_flock_step_stays_within_rounding_of_the_plain_storage():
    """N = 10⁵ (the size from which the large-flock step sums over a window of columns): 20 steps
    re-sorted every 5 against the storage in public order, which shares none of that code; only
    the summation order of the neighbours differs."""
    from delay_vicsek_ros.engine.cell_order import WINDOW_MIN_PARTICLES

    n = WINDOW_MIN_PARTICLES
    p = make_params(n_particles=n, boundary="periodic", init="uniform", density=4.0,
                    initial_headings="random", delay=3, noise=0.2, speed=0.5, seed=5,
                    leader_rule="bias", n_leaders=50, turn_angle=0.3, leader_start=0)
    on = Simulation(p, resort_every=5)
    off = Simulation(p, resort_every=0)
    a, b = on.run(20, 10), off.run(20, 10)
    assert not np.array_equal(on.state.order, np.arange(n))
    np.testing.assert_allclose(a.headings, b.headings, rtol=0, atol=1e-11)
    np.testing.assert_allclose(a.positions, b.positions, rtol=0, atol=1e-10)
    assert np.abs(a.headings[-1] - a.headings[0]).max() > 0.1
