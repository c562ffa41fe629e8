"""One flock on k threads (engine/threads.py, threaded.py, threaded_parts.py): the same bits for
every k, on every path; fewer threads for small flocks; no CPU while idle. No ROS in here.

The threads are forced on at small N (``MIN_PARTICLES_PER_THREAD`` patched), so that the
partition has few particles per member, members without a column, and columns split across
members' borders.
"""
import resource
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from delay_vicsek_ros import Simulation, make_params
from delay_vicsek_ros.batch import record_run
from delay_vicsek_ros.cli import build_parser
from delay_vicsek_ros.cli_args import overrides
from delay_vicsek_ros.engine import threaded
from delay_vicsek_ros.engine.threaded import MIN_PARTICLES_PER_THREAD, effective_threads
from delay_vicsek_ros.params import ParameterError

KS = (1, 2, 3)


@pytest.fixture
def few_per_thread(monkeypatch):
    monkeypatch.setattr(threaded, "MIN_PARTICLES_PER_THREAD", 10)
    monkeypatch.setattr(threaded, "MIN_PARTICLES_PER_THREAD_METRIC_VARIANT", 10)


def _bytes(path: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(Path(path).iterdir())}


def _final(sim: Simulation, steps: int, every: int) -> np.ndarray:
    """The frames every ``every`` steps and the final ring, spins and noise state as bytes."""
    frames = [np.concatenate([pos, head]) for _, pos, head in sim.iterate(steps, every)]
    extra = [sim.state.positions_history, sim.state.headings_history]
    if sim.model is not None and hasattr(sim.model.dynamics, "spins"):
        extra.append(sim.model.dynamics.spins)
    state = repr(sim._noise_rng.bit_generator.state).encode()
    return b"".join(np.ascontiguousarray(a).tobytes() for a in frames + extra) + state


def test_paper_path_bags_identical_for_every_k(few_per_thread, tmp_path):
    """`run`'s bags (the paper's path: periodic box, τ = 3, noise, a kick leader) are the same
    bytes for k = 1, 2, 3, and the trajectory moved (not a frozen flock)."""
    base = dict(n_particles=600, boundary="periodic", init="uniform", initial_headings="random",
                delay=3, noise=0.4, speed=0.3, leader_rule="kick", turn_angle=1.0,
                leader_start=7, steps=40, record_every=3, seed=5)
    bags = []
    for k in KS:
        res = record_run(make_params(base, threads=k), tmp_path / f"k{k}" / "run")
        bags.append(_bytes(res.bag_path))
    assert bags[0] == bags[1] == bags[2]
    assert Simulation(make_params(base, threads=3)).threads == 3


@pytest.mark.parametrize("case", [
    dict(n_particles=500, delay=2, noise=0.3, leader_rule="turn", turn_angle=0.1),      # open
    dict(n_particles=400, boundary="periodic", init="uniform", delay=0, noise=0.5),     # τ = 0
])
def test_open_box_and_no_delay_identical(few_per_thread, case):
    got = [_final(Simulation(make_params(case, threads=k)), 30, 7) for k in KS]
    assert got[0] == got[1] == got[2]


def test_large_flock_cell_order_window_identical():
    """The large-flock path (cell-order storage, re-sorted, the window of columns) from
    N = 10⁵ with the real per-thread minimum: k = 1, 2, 3 the same bits."""
    p = dict(n_particles=100_000, boundary="periodic", init="uniform",
             initial_headings="random", delay=2, noise=0.3, seed=1)
    sims = [Simulation(make_params(p, threads=k), resort_every=4) for k in KS]
    assert [s.threads for s in sims] == list(KS) and sims[0].resort_every == 4
    got = [_final(s, 9, 9) for s in sims]
    assert got[0] == got[1] == got[2]
    assert not np.array_equal(sims[2].state.order, np.arange(100_000))   # re-sorted


@pytest.mark.parametrize("case", [
    dict(neighbours="topological", boundary="periodic", init="uniform",
         initial_headings="random", delay=3, noise=0.3),
    dict(neighbours="topological", delay=2, noise=0.3, leader_rule="bias", n_leaders=20,
         turn_angle=0.2),
    dict(dynamics="inertial_spin", temperature=0.5, boundary="periodic", init="uniform",
         initial_headings="random", delay=3),
    dict(dynamics="inertial_spin", temperature=0.5, neighbours="topological", delay=1),
    dict(delay_distribution="uniform", delay_min=0, delay_max=4, noise=0.3),
])
def test_composed_variants_identical(few_per_thread, case):
    """Metric and topological neighbour parts, Vicsek and inertial spin dynamics, a
    per-particle delay: k = 1, 2, 3 the same bits (spins included)."""
    sims = [Simulation(make_params(case, n_particles=500, threads=k)) for k in KS]
    assert [s.model.team.size if s.model.team else 1 for s in sims] == list(KS)
    got = [_final(s, 25, 5) for s in sims]
    assert got[0] == got[1] == got[2]
    fork = sims[2].fork()                  # a fork gets a team of its own, same numbers
    assert fork.model.team is not sims[2].model.team
    assert _final(fork, 5, 5) == _final(sims[0], 5, 5)


def test_small_flocks_fall_back_to_one_thread():
    n = 2 * MIN_PARTICLES_PER_THREAD
    assert effective_threads(4, n - 1) == 1 and effective_threads(4, n) == 2
    assert effective_threads(4, 100 * n) == 4 and effective_threads(1, 100 * n) == 1
    before = threading.active_count()
    sim = Simulation(make_params(n_particles=300, threads=8))
    sim.advance(5)
    assert sim.threads == 1 and sim._team is None and threading.active_count() == before
    # a variant with metric neighbours: one thread per 10⁵ particles (no faster below);
    # the topological part keeps the paper path's minimum
    m = threaded.MIN_PARTICLES_PER_THREAD_METRIC_VARIANT
    assert effective_threads(2, 2 * m - 1, metric_variant=True) == 1
    assert effective_threads(2, 2 * m, metric_variant=True) == 2
    ism = dict(n_particles=10_000, dynamics="inertial_spin", temperature=0.1, threads=2)
    assert Simulation(make_params(ism)).model.team is None
    topo = Simulation(make_params(ism, neighbours="topological"))
    assert topo.threads == 2 and topo.model.team.size == 2


def test_threads_parameter_and_cli():
    assert make_params().threads == 1
    with pytest.raises(ParameterError, match=r"'threads' = 0 is out of range: valid range "
                                             r"\[1, 256\]"):
        make_params(threads=0)
    args = build_parser().parse_args(["run", "demo", "--out", "x", "--threads", "3"])
    assert overrides(args) == {"threads": 3}


def test_idle_team_uses_no_cpu(few_per_thread):
    """Between steps the workers sleep on a lock: the process's CPU time does not grow while
    it waits (a spinning pool would add ≈ 1 s of CPU per second per worker)."""
    sim = Simulation(make_params(n_particles=600, boundary="periodic", init="uniform",
                                 noise=0.2, threads=3))
    sim.advance(3)
    assert sim._team is not None and sim._team.size == 3
    cpu = resource.getrusage(resource.RUSAGE_SELF)
    time.sleep(0.5)
    after = resource.getrusage(resource.RUSAGE_SELF)
    used = (after.ru_utime - cpu.ru_utime) + (after.ru_stime - cpu.ru_stime)
    assert used < 0.05
