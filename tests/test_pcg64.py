"""The out-of-order PCG64 draws of the cell-order storage (engine/pcg64.py) and the fused rotation
+ update of large flocks (vicsek_kernel.rotate_update): numpy's numbers and the unfused kernels'
numbers, bit for bit."""
import numpy as np
import pytest

from delay_vicsek_ros import Simulation, make_params
from delay_vicsek_ros.engine import pcg64
from delay_vicsek_ros.engine.dynamics.vicsek_kernel import (SINCOS_RANGE, rotate_update,
                                                            step_rotations, update_rotated)

M64 = (1 << 64) - 1


def _draw_in_order(rng, order):
    s, inc = pcg64.state_of(rng)
    tables = pcg64.JumpTables(len(order), inc)
    out = np.empty(len(order))
    pcg64.draws(order.astype(np.int32), tables.low, tables.high, tables.bases,
                np.uint64(s & M64), np.uint64(s >> 64), out)
    lo, hi = pcg64.advance_state(np.uint64(s & M64), np.uint64(s >> 64), *tables.step)
    return out, int(hi) << 64 | int(lo)


@pytest.mark.parametrize("n", [1, 2, 1023, 1024, 1025, 2048, 5000])
def test_draws_in_any_order_are_numpys_draws_and_the_state_moves_on_by_n(n):
    rng = np.random.default_rng(n)
    rng.random(7)                                       # anywhere in the stream
    order = np.random.default_rng(99).permutation(n)
    got, after = _draw_in_order(rng, order)
    want = rng.random(n)                                 # (moves rng on by n draws)
    np.testing.assert_array_equal(got, want[order])
    assert after == pcg64.state_of(rng)[0]


def test_the_jump_of_k_draws_is_k_steps_of_the_generator():
    inc = pcg64.state_of(np.random.default_rng(3))[1]
    s = 12345678901234567890123
    for k in (0, 1, 2, 3, 1000, 1024, 77777):
        a, c = pcg64._jump(k, inc)
        t = s
        for _ in range(k):
            t = (t * pcg64.MULTIPLIER + inc) & ((1 << 128) - 1)
        assert (a * s + c) & ((1 << 128) - 1) == t, k


def test_set_state_keeps_the_buffered_half_word_as_drawing_doubles_does():
    rng = np.random.default_rng(4)
    rng.integers(0, 2**32, size=3, dtype=np.uint32)      # leaves a buffered 32-bit half
    ref = np.random.default_rng(4)
    ref.integers(0, 2**32, size=3, dtype=np.uint32)
    assert rng.bit_generator.state["has_uint32"] == 1
    _, after = _draw_in_order(rng, np.arange(10))
    pcg64.set_state(rng, after)
    ref.random(10)
    assert rng.bit_generator.state == ref.bit_generator.state
    assert rng.integers(0, 2**32, dtype=np.uint32) == ref.integers(0, 2**32, dtype=np.uint32)


def test_another_bit_generator_is_refused():
    with pytest.raises(TypeError, match="PCG64"):
        pcg64.state_of(np.random.Generator(np.random.Philox(1)))


def test_a_resorted_run_leaves_the_noise_stream_where_drawing_leaves_it():
    p = make_params(n_particles=3000, boundary="periodic", init="uniform", density=4.0,
                    delay=2, noise=0.3, speed=0.5, seed=8)
    on, off = Simulation(p, resort_every=3), Simulation(p, resort_every=0)
    on.advance(10)
    on.step()
    branch = on.fork()
    for sim in (on, branch):
        sim.advance(6)
    off.advance(17)
    for sim in (on, branch):
        assert sim._noise_rng.bit_generator.state == off._noise_rng.bit_generator.state
        np.testing.assert_allclose(sim.state.headings, off.state.headings, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(on.state.positions, branch.state.positions)


@pytest.mark.parametrize("periodic, speed", [(True, 0.4), (False, 0.4), (True, 7.5)])
def test_rotate_update_is_rotations_then_update_bit_for_bit(periodic, speed):
    """Driven and free particles, s_i = 0 exactly, angles beyond SINCOS_RANGE (libm), and
    (speed > L) positions that leave the box by more than one side."""
    rng = np.random.default_rng(5)
    n, box = 1000, 5.0
    pos = rng.random((n, 2)) * box
    th = rng.random(n) * 2 * np.pi
    head = np.stack([np.cos(th), np.sin(th)], axis=1)
    sums = rng.normal(size=(n, 2)) * 3
    sums[:10] = -head[:10]                                # s_i = 0: keeps h_i(t)
    u = rng.random(n)
    driven = rng.random(n) < 0.1
    rotation = np.where(rng.random(n) < 0.2, rng.normal(size=n), 0.0)
    rotation[20:23] = 3 * SINCOS_RANGE                    # the libm branch
    C, S = np.empty(n), np.empty(n)
    want_p, want_h = np.empty((n, 2)), np.empty((n, 2))
    step_rotations(u, 0.7, driven, rotation, C, S)
    update_rotated(pos, head, driven, speed, box, periodic, want_p, want_h, sums, C, S)
    got_p, got_h = np.empty((n, 2)), np.empty((n, 2))
    rotate_update(pos, head, u, 0.7, driven, rotation, speed, box, periodic, got_p, got_h, sums)
    np.testing.assert_array_equal(got_h, want_h)
    np.testing.assert_array_equal(got_p, want_p)
    if periodic:
        assert ((0 <= got_p) & (got_p < box)).all()
