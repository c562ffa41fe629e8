"""analysis.stream: the one streaming analysis of the analyzer node and the demo report, against
the vectorised observables and the mean-field theory (ROS-free)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from delay_vicsek_ros import Simulation, make_params, observables
from delay_vicsek_ros.analysis import relaxation_time
from delay_vicsek_ros.analysis.stream import StreamAnalysis, StreamError, alpha_mean_field
from delay_vicsek_ros.engine import LeaderCommand
from delay_vicsek_ros.theory import mean_field

BIAS = dict(n_particles=120, boundary="periodic", init="uniform", noise=0.1, delay=2,
            leader_rule="bias", n_leaders=6, turn_angle=0.1, leader_start=40, steps=200,
            seed=5)


def frames(params):
    sim = Simulation(params)
    cmds = list(sim.pending)
    return cmds, [(s, h.copy()) for s, _, h in sim.iterate(params.steps, params.record_every)]


def test_stream_equals_the_vectorised_observables_and_the_response():
    p = make_params(BIAS)
    cmds, fr = frames(p)
    st = StreamAnalysis(delay=p.delay, transient=p.leader_start)
    for c in cmds:                      # as the simulator reports them (command_applied)
        st.apply(c)
    outs = [st.push(s, h) for s, h in fr]
    heads = np.stack([h for _, h in fr])
    mean = observables.mean_heading(heads)
    kappa = observables.curvature(mean)
    assert np.array_equal([o.polarization for o in outs], observables.polarization(heads))
    assert np.array_equal(np.stack([o.mean_heading for o in outs]), mean)
    assert math.isnan(outs[0].kappa)
    assert np.array_equal([o.kappa for o in outs[1:]], kappa)
    steps = np.array([s for s, _ in fr])
    after = kappa[steps[1:] >= p.leader_start]
    assert outs[-1].kappa_mean == pytest.approx(after.mean(), rel=1e-12)
    assert outs[-1].kappa_var == pytest.approx(after.var(), rel=1e-9)
    sigma = p.turn_angle * p.n_leaders / p.n_particles
    assert outs[-1].sigma == pytest.approx(sigma, rel=1e-15)
    assert [o.sigma for o in outs[:p.leader_start]] == [0.0] * p.leader_start
    assert outs[-1].response == pytest.approx(after.mean() / sigma, rel=1e-12)
    assert math.isnan(outs[p.leader_start - 1].response)
    a = alpha_mean_field(p.n_particles, p.delay)
    assert a == pytest.approx(1 / (1 + p.delay * (p.n_particles - 1) / p.n_particles), 1e-15)
    assert a * sigma == pytest.approx(mean_field.curvature_mean(
        p.n_particles, p.delay, p.turn_angle * p.n_leaders), rel=1e-14)
    assert all(o.restart is None and o.missed is None for o in outs)
    # the analyzer's path: the mean heading taken from the frame's bytes, pushed as Φ̄ and N,
    # gives what decoding the frame and pushing its headings gives (the bag's analysis)
    import msg_tools

    ref, fast = (StreamAnalysis(delay=p.delay, transient=p.leader_start) for _ in range(2))
    for c in cmds:
        ref.apply(c)
        fast.apply(c)
    pos = np.zeros((p.n_particles, 2))
    for s, h in fr:
        data = msg_tools.encode_pose_array(pos, h, s, "m")
        want = ref.push(s, msg_tools.decode_pose_array(data).headings)
        _, n, mean_from_bytes = msg_tools.pose_array_mean_heading(data)
        got = fast.push_mean(s, mean_from_bytes, n)
        assert got.mean_heading.tobytes() == want.mean_heading.tobytes()
        assert np.array_equal(np.array(got[2:9], float), np.array(want[2:9], float),
                              equal_nan=True)
    assert fast.last.kappa_mean == ref.last.kappa_mean and fast.last.sigma > 0


def test_a_live_change_starts_a_segment_of_the_kappa_statistics():
    """new_segment(s): ⟨κ⟩, Var κ and ⟨κ⟩/σ restart with the κ of frames both at steps >= s
    (the segment ``analyze`` cuts); an announcement after such frames restarts at once."""
    p = make_params(BIAS)
    cmds, fr = frames(p)
    heads = np.stack([h for _, h in fr])
    kappa = observables.curvature(observables.mean_heading(heads))   # kappa[k] at step k + 1
    for change, announce in ((120, 100), (120, 150)):
        st = StreamAnalysis(delay=p.delay, transient=p.leader_start)
        for c in cmds:
            st.apply(c)
        for s, h in fr:
            if s == announce:
                assert st.new_segment(change) is (announce <= change)
            out = st.push(s, h)
        first = change + 1 if announce <= change else announce
        seg = kappa[first - 1:]
        assert out.kappa_mean == pytest.approx(seg.mean(), rel=1e-12)
        assert out.kappa_var == pytest.approx(seg.var(), rel=1e-9)
        assert out.response == pytest.approx(seg.mean() / out.sigma, rel=1e-12)
        assert st.segment_start == change


def test_kick_relaxation_late_command_restart_gaps_and_bad_frames():
    p = make_params(n_particles=60, flock_diameter=4.0, speed=0.5, noise=0.05, delay=3,
                    leader_rule="kick", turn_angle=1.0, leader_start=0, steps=120, seed=3)
    _, fr = frames(p)
    st = StreamAnalysis(delay=3, relaxation_window=100)
    outs = [st.push(*fr[0]), st.push(*fr[1])]
    st.apply(LeaderCommand("kick", 1.0, 0, (0,)))      # arrives after its frame: still counted
    outs += [st.push(s, h) for s, h in fr[2:101]]
    relax = [o.relaxation for o in outs if o.relaxation is not None]
    assert len(relax) == 1 and outs[100].relaxation is relax[0]
    phi = observables.polarization(np.stack([h for _, h in fr[:101]]))
    ref = relaxation_time(phi, np.arange(101.0), 0.99)
    assert relax[0].kick_step == 0
    assert np.array_equal([relax[0].result.time, relax[0].result.plateau],
                          [ref.time, ref.plateau], equal_nan=True)
    # a frame with NaN headings changes nothing
    before = (st.last_step, st.kappa_stats.count)
    bad = fr[101][1].copy()
    bad[3, 0] = np.nan
    with pytest.raises(StreamError, match="non-finite"):
        st.push(101, bad)
    with pytest.raises(StreamError, match=r"shape \(N >= 1, 2\)"):
        st.push(101, np.zeros((0, 2)))
    assert (st.last_step, st.kappa_stats.count) == before
    # a gap, then a step that goes back: missed frames, then a new run
    gap = st.push(105, fr[105][1])
    assert gap.missed == (4, 101, 104) and math.isnan(gap.kappa)
    again = st.push(0, fr[0][1])
    assert again.restart == 105 and math.isnan(again.kappa) and again.sigma == 0.0
    assert st.kappa_stats.count == 0 and st.missed_total == 4


def test_bad_stream_settings_name_the_parameter():
    with pytest.raises(StreamError, match="record_every = 0 must be an integer >= 1"):
        StreamAnalysis(delay=1, record_every=0)
    with pytest.raises(StreamError, match="relaxation_measure"):
        StreamAnalysis(delay=1, relaxation_measure="x")
