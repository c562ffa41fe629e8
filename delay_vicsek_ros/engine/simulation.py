"""State, delay ring buffer and the step loop of the delay Vicsek model.

Typical use (a notebook, the CLI, the simulator node and the experiments all do this)::

    from delay_vicsek_ros import make_params, Simulation
    sim = Simulation(make_params(n_particles=30, delay=5, leader_rule="kick", turn_angle=1.0))
    traj = sim.run(1000)                 # Trajectory(steps (T,), positions (T,N,2), headings (T,N,2))
    from delay_vicsek_ros.observables import polarization
    phi = polarization(traj.headings)    # (T,)

Randomness: one ``numpy.random.SeedSequence(seed)`` spawns independent Generators — initial
condition, leader choice, noise, and a fourth *variant* stream for per-particle draws of the model
variants (delays τ_i) — so that e.g. choosing bias leaders later does not shift the noise stream,
and a variant does not shift the paper's streams. The noise stream draws N angles every step,
whatever η is (η scales them), so changing η mid-run keeps the stream aligned.

The paper's model (metric neighbours, one uniform delay τ, w ≡ 1, Vicsek) is stepped by the fused
SIMD kernel on the position ring; every other combination of parts by :mod:`.composed`. From
N = 10⁵ on, that ring is stored in cell order, re-sorted every 50 steps (:mod:`.cell_order`,
docs/large-flocks.md), behind the public order.

Each run steps on one *path*, chosen when it is made (:meth:`Simulation._choose_path`): the
paper's fused kernel on one thread (:class:`_Cells`), on the cell-order storage
(:class:`_Ordered`) or on a team of threads (:class:`_Team`), the numpy reference
(:class:`_Brute`), or a variant's composed parts (:class:`_Composed`). ``step`` and ``advance``
apply the due commands and hand the steps to the path.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Callable, Iterator, NamedTuple

import numpy as np

from .schema import SimParams
from .brute import step_brute
from . import pcg64
from .cell_order import (RESORT_FAR_FRACTION, CellOrder, OrderArrays, default_resort_every,
                         run_cells_ordered)
from .composed import ComposedModel, is_paper_path
from .initial import choose_leaders, initial_configuration, step_length, straight_lag
from .kernel import cell_grid, run_cells, run_cells_flat
from .neighbours.metric_simd import grid_cells
from .leaders import LeaderCommand, LeaderControls, scenario_commands
from .parts import RULES
from .streams import streams
from .workspace import (Drive, Ring, cells_bound, grid_cap, grow_cells, kernel_box,
                        make_workspace)
from .threaded import effective_threads, make_team_work, team_steps
from .threads import Team

__all__ = ["State", "Trajectory", "Simulation", "AppliedCommand", "initial_state", "leader_indices",
           "run"]


@dataclass(frozen=True)
class State:
    """Positions and headings of the last τ+1 steps (the delay ring buffer) at step ``step``.

    ``positions_history[k % (τ+1)]`` holds r(k) for k in [step-τ, step] (same for headings).
    The arrays are advanced in place by :meth:`Simulation.step` (copying τ+1 snapshots every
    step would dominate the cost); use :meth:`copy` to keep a state.

    ``order`` (N,) int32 or None: with the cell-order storage of large flocks
    (:mod:`.cell_order`), row q of every ring slot holds particle ``order[q]``; the accessors
    below then return new arrays in the public order (else views). The ``*_history`` arrays are
    always in storage order.
    """

    step: int
    positions_history: np.ndarray   # (τ+1, N, 2)
    headings_history: np.ndarray    # (τ+1, N, 2)
    order: np.ndarray | None = None

    def public(self, stored: np.ndarray) -> np.ndarray:
        """An (N, ...) array in storage order -> public order (itself if not re-sorted)."""
        if self.order is None:
            return stored
        out = np.empty_like(stored)
        out[self.order] = stored
        return out

    @property
    def depth(self) -> int:
        return self.positions_history.shape[0]

    def slot(self, lag: int = 0) -> int:
        if not 0 <= lag < self.depth:
            raise ValueError(f"lag {lag} outside the delay buffer [0, {self.depth - 1}]")
        return (self.step - lag) % self.depth

    @property
    def positions(self) -> np.ndarray:
        """r(t), (N,2) — a view into the ring buffer (a copy in cell-order storage)."""
        ring = self.positions_history       # (read once a step by the nodes: no extra calls)
        now = ring[self.step % ring.shape[0]]
        return now if self.order is None else self.public(now)

    @property
    def headings(self) -> np.ndarray:
        """h(t) = v(t)/v0, (N,2) unit vectors — a view into the ring buffer (a copy in
        cell-order storage)."""
        ring = self.headings_history
        now = ring[self.step % ring.shape[0]]
        return now if self.order is None else self.public(now)

    def delayed(self, lag: int) -> tuple[np.ndarray, np.ndarray]:
        """(r(t-lag), h(t-lag)) views (copies in cell-order storage)."""
        k = self.slot(lag)
        return self.public(self.positions_history[k]), self.public(self.headings_history[k])

    def copy(self) -> "State":
        return State(self.step, self.positions_history.copy(), self.headings_history.copy(),
                     None if self.order is None else self.order.copy())


_new = object.__new__


def _at_step(step: int, positions_history: np.ndarray, headings_history: np.ndarray,
             order: np.ndarray | None = None) -> State:
    """``State(step, positions_history, headings_history, order)``, built without the frozen
    dataclass's ``__init__`` (one ``object.__setattr__`` per field: ≈ 0.3 µs, a tenth of a whole
    step of a 30-particle flock, paid once per step by the stepping loops). The same object."""
    st = _new(State)
    d = st.__dict__
    d["step"] = step
    d["positions_history"] = positions_history
    d["headings_history"] = headings_history
    d["order"] = order
    return st


class Trajectory(NamedTuple):
    steps: np.ndarray       # (T,) int64
    positions: np.ndarray   # (T, N, 2)
    headings: np.ndarray    # (T, N, 2)


class AppliedCommand(NamedTuple):
    command: LeaderCommand
    applied_step: int       # the step at which it took effect
    late: bool              # True if it named a step already past (applied at the next step)


def initial_state(params: SimParams, init_rng: np.random.Generator | None = None,
                  leader_rng: np.random.Generator | None = None,
                  initial: tuple[np.ndarray, np.ndarray] | None = None
                  ) -> tuple[State, np.ndarray]:
    """Initial state (with its straight-motion history, Sec. III) and the leader indices.

    Without generators, the seed's own initial-condition and leader streams are used.
    ``initial = (positions (N,2), headings (N,2))`` replaces the drawn configuration (headings are
    normalised; single leaders are then not moved).
    """
    if init_rng is None or leader_rng is None:
        init_rng, leader_rng, _, _ = streams(params.seed)
    if initial is None:
        pos, head = initial_configuration(params, init_rng)
        leaders, pos = choose_leaders(params, pos, leader_rng)
    else:
        pos, head = _check_initial(params, *initial)
        leaders, _ = choose_leaders(params, pos, leader_rng)
    depth = params.delay + 1
    box = params.box_length if params.periodic else None
    # the straight-motion history (Sec. III) written slot by slot into the ring: no second
    # (τ+1, N, 2) copy is ever held (it doubled the peak memory of a large run)
    ring_p = np.empty((depth,) + pos.shape)
    ring_h = np.empty((depth,) + head.shape)
    step = step_length(params)
    for lag in range(depth):
        ring_p[(-lag) % depth] = straight_lag(pos, head, step, lag, box)
        ring_h[(-lag) % depth] = head
    return State(0, ring_p, ring_h), leaders


def leader_indices(params: SimParams) -> np.ndarray:
    """The leader indices a scenario's seed gives (the same the batch run and the nodes use)."""
    return initial_state(params)[1]


def _check_initial(params: SimParams, positions, headings) -> tuple[np.ndarray, np.ndarray]:
    n = params.n_particles
    pos = np.array(positions, dtype=np.float64)
    head = np.array(headings, dtype=np.float64)
    for name, a in (("positions", pos), ("headings", head)):
        if a.shape != (n, 2):
            raise ValueError(f"initial {name} must have shape ({n}, 2), got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"initial {name} contain NaN or inf")
    norm = np.hypot(head[:, 0], head[:, 1])
    if np.any(norm == 0):
        raise ValueError("initial headings must be non-zero vectors")
    head /= norm[:, None]
    if params.periodic:
        L = params.box_length
        if np.any(pos < 0) or np.any(pos >= L):
            raise ValueError(f"initial positions must lie in the periodic box [0, {L:g})")
    return pos, head


def _variant_keys() -> tuple[str, ...]:
    """Parameters a fork may not change when the model is composed (its parts were built with
    them): the parts' own fields and the geometry."""
    from .parts import RULES, schema_fields

    rule_fields = {f.name for r in RULES for f in r.fields}
    return tuple(f.name for f in schema_fields() if f.name not in rule_fields) + (
        "radius", "speed", "boundary", "box_size", "density")


class Simulation:
    """A seeded delay-Vicsek run: state + leader controls + scheduled commands + noise stream.

    ``backend = "cells"`` (compiled O(N) cell list, default) or ``"brute"`` (numpy O(N²) reference).
    ``commands``: leader commands to schedule; default: those of the scenario parameters
    (``scenario_commands``). Pass ``[]`` to let a live controller send them instead.
    ``initial``: optional (positions, headings) at t = 0 instead of the drawn configuration.
    ``resort_every``: steps between two re-sorts of the storage by cell (:mod:`.cell_order`;
    the paper's path on the cells backend only); 0 = off; default (None):
    :func:`.cell_order.default_resort_every` (checks every 50 steps for N >= 10⁵, else off),
    re-sorting only where the storage has lost the order of the cell columns
    (:data:`.cell_order.RESORT_FAR_FRACTION`); an explicit value re-sorts at every check. It
    changes the neighbour summation order, hence the last bits, and nothing else.
    """

    def __init__(self, params: SimParams, *, backend: str = "cells",
                 commands: list[LeaderCommand] | None = None,
                 initial: tuple[np.ndarray, np.ndarray] | None = None,
                 resort_every: int | None = None):
        if backend not in ("cells", "brute"):
            raise ValueError(f"backend {backend!r} must be 'cells' or 'brute'")
        if resort_every is not None and (isinstance(resort_every, bool)
                                         or not isinstance(resort_every, (int, np.integer))
                                         or resort_every < 0):
            raise ValueError(f"resort_every must be an integer >= 0 (0 = off), "
                             f"got {resort_every!r}")
        self.backend = backend
        self._initial = initial
        self._resort_request = resort_every
        self.reset(params, commands=commands)

    # ------------------------------------------------------------------ set-up
    def reset(self, params: SimParams | None = None, *,
              commands: list[LeaderCommand] | None = None) -> None:
        """Back to step 0 with the same (or new) parameters: identical to a fresh Simulation."""
        if params is not None:
            self.params = params
        p = self.params
        init_rng, leader_rng, self._noise_rng, variant_rng = streams(p.seed)
        self.state, self.leaders = initial_state(p, init_rng, leader_rng, self._initial)
        self.model: ComposedModel | None = None      # None: the paper's fused path
        # threads > 1 (the cells backend): the fast path's team and its scratch, made on its
        # first step (a fork makes its own), or the composed model's team
        self.threads = (effective_threads(p.threads, p.n_particles, metric_variant=not
                                          is_paper_path(p) and p.neighbours == "metric")
                        if self.backend == "cells" else 1)
        self._team: Team | None = None
        self._team_work = None
        if not is_paper_path(p):
            self.model = ComposedModel(p, self.leaders, variant_rng, self.backend,
                                       self.threads)
            self.model.start(self.state.positions, self.state.headings)
        self.controls = LeaderControls(p.n_particles)
        self._pending: list[LeaderCommand] = []
        self._follow_ups: list[LeaderCommand] = []   # scheduled by periodic rules themselves
        self.applied: list[AppliedCommand] = []
        self._noise_amplitude = p.noise
        every = (default_resort_every(p.n_particles) if self._resort_request is None
                 else int(self._resort_request))
        far = RESORT_FAR_FRACTION if self._resort_request is None else 0.0
        self._order = (CellOrder(p.n_particles, every, pcg64.state_of(self._noise_rng)[1], far)
                       if every > 0 and self.backend == "cells" and self.model is None else None)
        if self._order is not None:
            self.state = replace(self.state, order=self._order.order)
        self._path = self._choose_path()
        self._cap = grid_cap(p.n_particles)
        self._noise_u = np.empty((1, p.n_particles))   # step()'s draws
        self._noise_batch: np.ndarray | None = None    # (k, N) draws of advance(), reused
        self._spare = (np.empty((p.n_particles, 2)), np.empty((p.n_particles, 2)))
        self._spare_ring: tuple[np.ndarray, np.ndarray] | None = None
        self._work = self._workspace()
        for cmd in (scenario_commands(p, self.leaders) if commands is None else commands):
            self.schedule(cmd)

    def fork(self, *, params: SimParams | None = None,
             commands: list[LeaderCommand] | None = None) -> "Simulation":
        """An independent copy at the current step (state, controls, pending commands and the
        noise stream's position), e.g. to branch several biased runs off one shared transient.

        ``params``: replacement parameters for the branch; only fields that do not change the
        state's layout may differ (``delay`` and ``n_particles`` must match).
        ``commands``: replaces the pending commands of the copy (default: keep them).
        """
        import copy

        new = copy.copy(self)
        if params is not None:
            if (params.delay, params.n_particles) != (self.params.delay, self.params.n_particles):
                raise ValueError("fork: delay and n_particles must equal those of the parent "
                                 f"({self.params.delay}, {self.params.n_particles})")
            new.params = params
            new._noise_amplitude = params.noise
        new.state = self.state.copy()
        if self._order is not None:
            new._order = self._order.copy()
            new.state = replace(new.state, order=new._order.order)
        new._path = new._choose_path()
        new.controls = self.controls.copy()
        if self.model is not None:
            if params is not None and not all(getattr(params, k) == getattr(self.params, k)
                                              for k in _variant_keys()):
                raise ValueError("fork: the model variant's parameters must equal those of "
                                 "the parent")
            new.model = self.model.copy()
        new._noise_u = np.empty_like(self._noise_u)
        new._noise_batch = None
        new._spare = (np.empty_like(self._spare[0]), np.empty_like(self._spare[1]))
        new._spare_ring = None
        new._work = new._workspace(len(self._work.start))
        new._team = new._team_work = None
        new._noise_rng = copy.deepcopy(self._noise_rng)
        new.applied = list(self.applied)
        new._pending = []
        new._follow_ups = list(self._follow_ups) if commands is None else []
        for cmd in (list(self._pending) if commands is None else commands):
            new.schedule(cmd)
        return new

    def _choose_path(self) -> "_Path":
        """The path this run steps on, chosen once (at reset and fork): a model variant's
        composed parts; on the paper's path the team of threads, the cell-order storage, the
        plain compiled loop, or the numpy reference (``backend="brute"``)."""
        if self.model is not None:
            return _COMPOSED
        if self.backend != "cells":
            return _BRUTE
        if self.threads > 1:
            return _TEAM
        return _ORDERED if self._order is not None else _CELLS

    @property
    def resort_every(self) -> int:
        """Steps between two re-sorts of the storage by cell (0: the storage is the public
        order)."""
        return 0 if self._order is None else self._order.every

    def _workspace(self, cells: int | None = None):
        """The kernels' workspace, ``cur``/``start`` sized from the actual grid (a periodic
        box's is fixed; an open flock's gets twice its present size and grows on demand)
        instead of for the worst grid of ``_cap`` cells (≈ 12× more at ρ0 = 4)."""
        p = self.params
        box = kernel_box(p)
        if cells is None:
            if self.model is not None or self.backend != "cells":
                cells = 1 if self.backend != "cells" else None   # composed parts: the bound
            else:
                nx, ny = cell_grid(self.state.positions_history[self.state.slot(0)], p.radius,
                                   box, p.periodic, self._cap)[3:]
                need = int(grid_cells(nx, ny))
                cells = need if p.periodic else min(2 * need, cells_bound(self._cap))
        return make_workspace(p.n_particles, self._cap, p.radius, box, p.periodic, cells)

    def _grow(self, need: int) -> None:
        self._work = grow_cells(self._work, need)
        if self._team_work is not None:
            self._team_work = self._make_team_work()

    def _ring(self) -> Ring:
        st = self.state
        return Ring(st.positions_history, st.headings_history, self._spare[0], self._spare[1])

    def _drive(self) -> Drive:
        c = self.controls
        return Drive(self._noise_amplitude, c.driven, c.rotation, self.params.speed)

    def _make_team_work(self):
        p = self.params
        jumps = self._order.jumps if self._order is not None else self._team_jumps
        return make_team_work(p.n_particles, self.threads, len(self._work.start),
                              len(jumps.high))

    @property
    def step_index(self) -> int:
        return self.state.step

    @property
    def noise_amplitude(self) -> float:
        return self._noise_amplitude

    def set_noise(self, eta: float) -> None:
        """Change η from the next step on (the only parameter that may change mid-run)."""
        self.params = self.params.replace(noise=eta)  # validates
        self._noise_amplitude = self.params.noise

    def schedule(self, cmd: LeaderCommand) -> None:
        """Queue a command for its step; one for a step already past runs at the next step."""
        cmd.validate(self.params.n_particles)
        self._pending.append(cmd)
        self._pending.sort(key=lambda c: c.step)

    @property
    def pending(self) -> tuple[LeaderCommand, ...]:
        return tuple(self._pending)

    # ------------------------------------------------------------------ stepping
    def _apply_due(self) -> list[AppliedCommand]:
        t = self.state.step
        done = []
        while self._pending and self._pending[0].step <= t:
            cmd = self._pending.pop(0)
            self._end_follow_ups(cmd)
            if self._order is None:
                self.controls.apply(cmd, self.state.headings)
            else:   # kick and hold rotate h(t) in place: in public order, then stored back
                head = self.state.headings
                self.controls.apply(cmd, head)
                self.state.headings_history[self.state.slot(0)] = head[self._order.order]
            done.append(AppliedCommand(cmd, t, cmd.step < t))
            follow_up = RULES[cmd.rule].follow_up
            nxt = None if follow_up is None else follow_up(replace(cmd, step=t), self.params)
            if nxt is not None:
                self.schedule(nxt)
                self._follow_ups.append(nxt)
        self.applied.extend(done)
        if done and self._order is not None:
            self._order.stale = True
        return done

    def _end_follow_ups(self, cmd: LeaderCommand) -> None:
        """A command for some leaders ends the self-scheduled commands of a periodic rule for
        them (``Rule.follow_up``)."""
        if not self._follow_ups:
            return
        mine = set(cmd.leaders)
        ended = [c for c in self._follow_ups if c is not cmd and mine & set(c.leaders)]
        self._follow_ups = [c for c in self._follow_ups if c is not cmd and c not in ended]
        self._pending = [c for c in self._pending if not any(c is e for e in ended)]

    def step(self) -> list[AppliedCommand]:
        """Advance t -> t+1. Returns the commands that took effect at step t."""
        done = self._apply_due()
        self._path.step(self)
        return done

    #: most particle-steps of noise drawn at once by :meth:`advance` (8 MB)
    _BATCH = 1 << 20

    def advance(self, steps: int) -> None:
        """``steps`` calls of :meth:`step`, bit for bit, with the steps between two due commands
        run in one call of the path (one compiled call on the fast path): much faster for small
        flocks, whose steps are dominated by the per-call cost. The noise of k steps is drawn at
        once, which gives the numbers k draws of N give."""
        if steps < 0:
            raise ValueError(f"steps must be >= 0, got {steps}")
        run = self._path.run
        most = max(1, self._BATCH // self.params.n_particles)
        while steps > 0:
            self._apply_due()       # (then no command is due before the next one's step)
            k = min(steps, most)
            if self._pending:                       # stop where the next command is due
                k = min(k, self._pending[0].step - self.state.step)
            run(self, k)
            steps -= k

    def iterate(self, steps: int, every: int = 1, *, include_initial: bool = True
                ) -> Iterator[tuple[int, np.ndarray, np.ndarray]]:
        """Yield (step, positions, headings) at step 0 (optionally) and every ``every`` steps.

        The arrays are views into the ring buffer: copy them to keep them.
        """
        if include_initial and self.state.step % every == 0:
            self._apply_due()   # a kick or hold at this step belongs to the recorded state
            yield self.state.step, self.state.positions, self.state.headings
        target = self.state.step + steps
        while self.state.step < target:
            t = self.state.step
            self.advance(min((t // every + 1) * every, target) - t)   # to the next record
            if self.state.step % every == 0:
                self._apply_due()
                yield self.state.step, self.state.positions, self.state.headings

    def run(self, steps: int, every: int = 1, *, progress: Callable[[int], None] | None = None
            ) -> Trajectory:
        """Run ``steps`` steps and return the recorded trajectory (step 0 included)."""
        rec_s, rec_p, rec_h = [], [], []
        for k, (s, pos, head) in enumerate(self.iterate(steps, every)):
            rec_s.append(s)
            rec_p.append(pos.copy())
            rec_h.append(head.copy())
            if progress is not None:
                progress(s)
        return Trajectory(np.asarray(rec_s, dtype=np.int64), np.stack(rec_p), np.stack(rec_h))


# ---------------------------------------------------------------------------- the paths
class _Path:
    """How a run steps, chosen once per run (:meth:`Simulation._choose_path`): ``step(sim)``
    one step t -> t+1, ``run(sim, k)`` k steps between two due commands (:meth:`Simulation.
    advance`). A path holds no state (one instance serves every run; a run's arrays, team and
    generator are the Simulation's), so no reference cycle keeps a dropped run's team alive."""

    def step(self, sim: Simulation) -> None:
        self.run(sim, 1)

    def run(self, sim: Simulation, k: int) -> None:
        for _ in range(k):
            self.step(sim)


class _Cells(_Path):
    """The paper's path on one thread: the fused compiled kernel on the position ring, the
    noise drawn from the generator (``step``: one step through the kernel's flat entry; ``run``:
    the k steps' draws at once and one compiled call)."""

    def step(self, sim: Simulation) -> None:
        p, st = sim.params, sim.state
        t = st.step
        # ξ = η (2u − 1): the same draws as uniform(-1, 1) * η; (1, N): one step's draws
        u = sim._noise_rng.random(out=sim._noise_u)
        rp, rh = st.positions_history, st.headings_history
        # (a Workspace argument costs ≈ 1 µs a call to type: the flat entry point); τ = 0
        # writes through the spare arrays, as step_cells needs
        while True:
            need = run_cells_flat(rp, rh, t, u, sim._noise_amplitude, sim.controls.driven,
                                  sim.controls.rotation, p.speed, sim._spare[0],
                                  sim._spare[1], *sim._work)[1]
            if not need:
                break
            sim._grow(need)
        sim.state = _at_step(t + 1, rp, rh)

    def run(self, sim: Simulation, k: int) -> None:
        p, st = sim.params, sim.state
        t = st.step
        if sim._noise_batch is None:   # (drawing into fresh pages costs ~7 ns a number)
            sim._noise_batch = np.empty((max(1, sim._BATCH // p.n_particles), p.n_particles))
        u = sim._noise_rng.random(out=sim._noise_batch[:k])
        rp, rh = st.positions_history, st.headings_history
        n_done, need = run_cells_flat(rp, rh, t, u, sim._noise_amplitude, sim.controls.driven,
                                      sim.controls.rotation, p.speed, sim._spare[0],
                                      sim._spare[1], *sim._work)
        sim.state = _at_step(t + n_done, rp, rh)
        if need:
            sim._grow(need)      # an open flock outgrew the grid: the rest as below
            self._rest(sim, u[n_done:])

    @staticmethod
    def _rest(sim: Simulation, u: np.ndarray) -> None:
        """The steps t .. t+K-1 for noise draws ``u`` (K, N) in public order, growing the
        workspace whenever an open flock's grid outgrows it."""
        p, st = sim.params, sim.state
        t, done, k = st.step, 0, u.shape[0]
        rp, rh = st.positions_history, st.headings_history
        while done < k:
            n_done, need = run_cells(rp, rh, t + done, u[done:], sim._noise_amplitude,
                                     sim.controls.driven, sim.controls.rotation, p.speed,
                                     sim._spare[0], sim._spare[1], sim._work)
            done += n_done
            if need:
                sim._grow(need)
        sim.state = _at_step(t + k, rp, rh)


def _from_noise_state(sim: Simulation, k: int, steps) -> None:
    """k steps of a kernel that computes the noise from the generator's state: ``steps(t, left,
    noise_state)`` runs up to ``left`` steps from t, advancing ``noise_state`` ((2,) uint64) by N
    draws a step done, and returns (steps done, cells needed); the workspace grows whenever an
    open flock's grid outgrows it. The generator then moves on as drawing k N numbers would
    leave it."""
    st = sim.state
    t, done = st.step, 0
    noise_state = pcg64.state_words(sim._noise_rng)
    while done < k:
        n_done, need = steps(t + done, k - done, noise_state)
        done += n_done
        if need:
            sim._grow(need)
    pcg64.set_state_words(sim._noise_rng, noise_state)
    sim.state = _at_step(t + k, st.positions_history, st.headings_history, st.order)


class _Ordered(_Path):
    """The paper's path on the cell-order storage of large flocks (:mod:`.cell_order`): the
    noise computed in storage order from the generator's state, which then moves on by k N
    draws, as drawing them would leave it."""

    def run(self, sim: Simulation, k: int) -> None:
        o = sim._order

        def steps(t, left, noise_state):
            out = run_cells_ordered(sim._ring(), t, left, noise_state, sim._drive(), sim._work,
                                    o.arrays(), o.stale)
            o.stale = False
            return out

        _from_noise_state(sim, k, steps)


class _Team(_Path):
    """The paper's path on a team of :attr:`Simulation.threads` threads
    (:func:`.threaded.team_steps`; on the cell-order storage if it is engaged): the noise
    computed from the generator's state, which then moves on by k N draws. The team and its
    scratch are made on the run's first step (a fork makes its own)."""

    def run(self, sim: Simulation, k: int) -> None:
        p, o = sim.params, sim._order
        if sim._team is None:
            sim._team = Team(sim.threads)
            if o is None:
                sim._team_jumps = pcg64.JumpTables(p.n_particles,
                                                   pcg64.state_of(sim._noise_rng)[1])
                sim._team_none = np.zeros(0, np.int32)
            sim._team_work = sim._make_team_work()
        if o is not None:
            cells = o.arrays()
        else:      # the public order: no re-sort; the noise drawn for rows = particles
            j, c = sim._team_jumps, sim.controls
            cells = OrderArrays(0, 0.0, sim._team_none, sim._team_none, sim._spare[0],
                                sim._noise_u[0], c.driven, c.rotation, j.low, j.high, j.bases,
                                j.step)
        ring, drive = sim._ring(), sim._drive()

        def steps(t, left, noise_state):
            out = sim._team.run(team_steps, ring, t, left, noise_state, drive, sim._work, cells,
                                o is not None and o.stale, sim._team_work, sim._team.sync)
            if o is not None:
                o.stale = False
            return out

        _from_noise_state(sim, k, steps)


class _Brute(_Path):
    """The paper's path on the numpy O(N²) reference (``backend="brute"``, the test oracle)."""

    def step(self, sim: Simulation) -> None:
        p, st = sim.params, sim.state
        depth, t = st.depth, st.step
        cur, old = t % depth, (t + 1) % depth      # slot of r(t-τ); overwritten by r(t+1)
        u = sim._noise_rng.random(out=sim._noise_u)
        noise = (-1.0 + 2.0 * u[0]) * sim._noise_amplitude
        rp, rh = st.positions_history, st.headings_history
        new_p, new_h = step_brute(rp[cur], rh[cur], rp[old], rh[old], noise,
                                  sim.controls.driven, sim.controls.rotation, p.speed,
                                  p.radius, sim._work.box, p.periodic)
        rp[old], rh[old] = new_p, new_h
        sim.state = _at_step(t + 1, rp, rh)


class _Composed(_Path):
    """A model variant: its composed parts (:class:`.composed.ComposedModel`: neighbour sums,
    the delay part's ring of past sums, the dynamics) step the position ring, or swap two
    buffers when τ = 0 keeps no position ring."""

    def step(self, sim: Simulation) -> None:
        st, model = sim.state, sim.model
        depth, t = st.depth, st.step
        cur, old = t % depth, (t + 1) % depth
        rp, rh = st.positions_history, st.headings_history
        noise = model.dynamics.draw(sim._noise_rng, sim.params.n_particles)
        if depth == 1:   # (no position ring: the delays are in the sum ring) swap two buffers
            if sim._spare_ring is None or sim._spare_ring[0] is rp:
                sim._spare_ring = (np.empty_like(rp), np.empty_like(rh))
            new_p, new_h = sim._spare_ring
            out_p, out_h = new_p[0], new_h[0]
        else:
            new_p, new_h = rp, rh
            out_p, out_h = rp[old], rh[old]
        model.step(t, rp[cur], rh[cur], noise, sim._noise_amplitude, sim.controls.driven,
                   sim.controls.rotation, out_p, out_h)
        if depth == 1:
            sim._spare_ring = (rp, rh)
        sim.state = _at_step(t + 1, new_p, new_h)


_CELLS, _ORDERED, _TEAM, _BRUTE, _COMPOSED = _Cells(), _Ordered(), _Team(), _Brute(), _Composed()


def run(params: SimParams, *, backend: str = "cells") -> Trajectory:
    """Run a scenario as its parameters describe: ``params.steps`` steps every ``record_every``."""
    return Simulation(params, backend=backend).run(params.steps, params.record_every)
