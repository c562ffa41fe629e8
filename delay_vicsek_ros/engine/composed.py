"""The model variants' step, composed from the registered parts (docs/model-variants.md).

At step t (after the commands of step t took effect on the controls and on h(t)):

1. neighbour part: S(t) = Σ_{j≠i} n_ij(t) w_j h_j(t) of the newest state, once per step;
2. delay part: the neighbour term S̃_i from the past sums — S_i(t − τ_i) (per-particle delays,
   uniform τ included) or Σ_k w_k S_i(t − k) (memory kernel; exponential and erlang ones by
   recursion);
3. dynamics part: h(t+1), r(t+1) from h(t), r(t), S̃ and the control arrays.

S(s) depends only on the state at step s, so computing it once, for the newest state, and
keeping a ring of the last D sums gives exactly the sums the delayed model needs: a per-particle
delay costs one neighbour sum per step plus a gather, the same as the uniform delay, and a
constant distribution gives the uniform-delay trajectories bit for bit. The history t < 0
(straight motion along the initial headings, Sec. III) enters through the sums of the history
states, computed at step 0.

The paper's own path (metric, uniform τ, w ≡ 1, Vicsek) is not stepped here but by the fused
kernel (:mod:`.kernel`) on the position ring: :func:`is_paper_path`.
"""
from __future__ import annotations

import numpy as np

from .brute import delayed_sums_brute
from .delays.distributions import particle_delays
from .delays.kernels import history_lags, kernel_recursion, kernel_weights
from .delays.ring import convolve, gather_by_delay, recurse, store_by_delay
from .initial import step_length, straight_lag
from .parts import DYNAMICS, NEIGHBOURS
from .threaded_parts import team_dynamics_step, team_sums
from .threads import Team
from .weights import influence_weights
from .workspace import grid_cap, kernel_box, make_workspace

__all__ = ["ComposedModel", "is_paper_path", "PAPER_PATH", "variant_summary"]

#: the parts of the paper's model (the fused SIMD step serves exactly this combination)
PAPER_PATH = {"neighbours": "metric", "delay_distribution": "constant", "memory_kernel": "none",
              "weights": "none", "dynamics": "vicsek"}


def is_paper_path(params) -> bool:
    return all(getattr(params, k) == v for k, v in PAPER_PATH.items())


class ComposedModel:
    """Neighbour part + delay part + weights + dynamics part of one run.

    ``backend``: "cells" (the parts' compiled kernels) or "brute" (the numpy O(N²) oracles:
    the neighbour part's adjacency, :func:`..brute.delayed_sums_brute`, the dynamics oracle).
    ``leaders``: the scenario's leader indices (weights = leaders). ``variant_rng``: the seed's
    fourth stream (per-particle delays). ``threads`` > 1 (cells backend): the neighbour part
    (metric, topological) and the dynamics part (Vicsek, inertial spin) on a team of that
    many threads (:mod:`.threaded_parts`: the same numbers for every count); the delay part
    on one.
    """

    def __init__(self, params, leaders: np.ndarray, variant_rng: np.random.Generator,
                 backend: str = "cells", threads: int = 1):
        n = params.n_particles
        self.params, self.backend = params, backend
        self.team = Team(threads) if backend == "cells" and threads > 1 else None
        self.weights = influence_weights(params, leaders)          # (N,) or None
        part = NEIGHBOURS[params.neighbours]
        dyn = DYNAMICS[params.dynamics]
        if backend == "cells":
            ws = make_workspace(n, grid_cap(n), params.radius, kernel_box(params),
                                params.periodic)
            self._ws = ws
            self._sums = self._team_sums() or part.build(params, ws)
            self.dynamics = dyn.build(params, n)
        else:
            def oracle_sums(positions, vectors, out):
                out[...] = part.adjacency(positions, params).astype(np.float64) @ vectors
            self._sums = oracle_sums
            self.dynamics = dyn.oracle(params, n)
        self.kernel = kernel_weights(params)                       # (K+1,) or None
        rec = kernel_recursion(params)                             # (a, α) or None
        self.decay, self.stages = (None, 0) if rec is None else rec
        self.lags = None
        if self.decay is not None:
            depth = 1
        elif self.kernel is not None:
            depth = len(self.kernel)
        else:
            self.lags = particle_delays(params, n, variant_rng)
            depth = int(self.lags.max()) + 1 if n else 1
        self.ring = np.zeros((depth, n, 2))                        # ring[s % D] = S(s)
        # compiled per-particle delays: the ring's slabs hold the particles sorted by delay
        self.order = (np.argsort(self.lags, kind="stable").astype(np.int64)
                      if self.lags is not None and backend == "cells" else None)
        self._scratch = np.zeros((n, 2))
        # the recursive kernels' filtered sums E_s, s = 0..α−1
        self.memory = np.zeros((self.stages, n, 2)) if self.decay is not None else None
        self.term = np.zeros((n, 2))                               # S̃ of this step
        self._vec = np.empty((n, 2)) if self.weights is not None else None
        self._delay_term = _delay_form(self)

    # ------------------------------------------------------------------ the parts
    def _team_sums(self):
        """The neighbour part on the team (None: one thread, or a part without a team
        kernel)."""
        if self.team is None or self.params.neighbours not in team_sums.PARTS:
            return None
        return team_sums(self.params, self.team, self._ws)

    def _vectors(self, headings: np.ndarray) -> np.ndarray:
        if self.weights is None:
            return headings
        np.multiply(headings, self.weights[:, None], out=self._vec)
        return self._vec

    def start(self, positions: np.ndarray, headings: np.ndarray) -> None:
        """The sums of the straight-motion history t = −1, −2, ... (before any command)."""
        p = self.params
        box = p.box_length if p.periodic else None
        self.dynamics.start(positions, headings)
        depth = self.ring.shape[0]
        lags = history_lags(self.decay, self.stages) if self.decay is not None else depth - 1
        if lags < 1:
            return

        step = step_length(p)

        def past(k):                                           # r(−k): a new (N, 2) array
            return straight_lag(positions, headings, step, k, box)

        vec = self._vectors(np.ascontiguousarray(headings))    # h(−k) = h(0)
        s = np.empty_like(self.term)
        if self.decay is None:
            for k in range(1, lags + 1):
                self._sums(past(k), vec, s)
                self._store(self.ring[(-k) % depth], s)
        else:      # the filters run over the history, oldest first, from E_s = S(−H)
            self._sums(past(lags), vec, s)
            self.memory[...] = s
            for k in range(lags - 1, 0, -1):
                self._sums(past(k), vec, s)
                recurse(self.memory, s, self.decay)

    def _store(self, slab: np.ndarray, sums: np.ndarray) -> None:
        if self.order is None:
            slab[...] = sums
        else:
            store_by_delay(slab, sums, self.order)

    def neighbour_term(self, t: int, positions: np.ndarray, headings: np.ndarray) -> np.ndarray:
        """S(t) into the ring, then S̃(t) (N,2) of the delay part (by the form of the delay
        part chosen when the model was made: :func:`_delay_form`)."""
        return self._delay_term(self, t, positions, headings)

    def step(self, t, cur_pos, cur_head, noise, eta, driven, rotation, out_pos, out_head):
        term = self.neighbour_term(t, cur_pos, cur_head)
        if self.team is None or not team_dynamics_step(self.dynamics, self.team, cur_pos,
                                                       cur_head, term, noise, eta, driven,
                                                       rotation, out_pos, out_head):
            self.dynamics.step(cur_pos, cur_head, term, noise, eta, driven, rotation, out_pos,
                               out_head)

    def copy(self) -> "ComposedModel":
        import copy

        new = copy.copy(self)
        new.ring = self.ring.copy()
        new.memory = None if self.memory is None else self.memory.copy()
        new.term = self.term.copy()
        new._scratch = self._scratch.copy()
        new._vec = None if self._vec is None else self._vec.copy()
        new.dynamics = self.dynamics.copy()
        if self.backend == "cells":   # own scratch: rebuild the neighbour kernel
            p = self.params
            new._ws = make_workspace(p.n_particles, grid_cap(p.n_particles), p.radius,
                                     kernel_box(p), p.periodic)
            new.team = None if self.team is None else Team(self.team.size)
            new._sums = new._team_sums() or NEIGHBOURS[p.neighbours].build(p, new._ws)
        return new


def variant_summary(params, leaders: np.ndarray) -> dict:
    """What the bag provenance records about the model variant: the parts and the per-particle
    draws (τ_i from the seed's variant stream, the weights, the kernel)."""
    out = {k: getattr(params, k) for k in PAPER_PATH}
    out["paper_path"] = is_paper_path(params)
    if out["paper_path"]:
        return out
    w = influence_weights(params, leaders)
    if w is not None:
        out["influence_weights"] = [float(v) for v in w]
    kern = kernel_weights(params)
    rec = kernel_recursion(params)
    if rec is not None:
        out["kernel_recursion"] = {"decay": float(rec[0]), "stages": int(rec[1])}
    elif kern is not None:
        out["kernel_weights"] = [float(v) for v in kern]
    else:
        from .streams import variant_stream

        out["particle_delays"] = [int(v) for v in
                                  particle_delays(params, params.n_particles,
                                                  variant_stream(params.seed))]
    return out


# ---------------------------------------------------------------------- the delay part's forms
# Each is ``form(model, t, positions, headings) -> S̃(t)``: S(t) into the ring (or the filters),
# then the delayed term. One is chosen per model (a plain function, so a copy keeps it).

def _sums_into_slot(m: ComposedModel, t: int, positions, headings) -> np.ndarray:
    slot = m.ring[t % m.ring.shape[0]]
    m._sums(positions, m._vectors(headings), slot)
    return slot


def _per_particle_delays(m: ComposedModel, t: int, positions, headings) -> np.ndarray:
    """Compiled per-particle delays: the ring's slabs hold the particles sorted by delay."""
    m._sums(positions, m._vectors(headings), m._scratch)
    store_by_delay(m.ring[t % m.ring.shape[0]], m._scratch, m.order)
    gather_by_delay(m.ring, t, m.lags, m.order, m.term)
    return m.term


def _recursive(m: ComposedModel, t: int, positions, headings) -> np.ndarray:
    """A recursive memory kernel, compiled: the filters E_s updated in place."""
    recurse(m.memory, _sums_into_slot(m, t, positions, headings), m.decay)
    return m.memory[-1]


def _convolved(m: ComposedModel, t: int, positions, headings) -> np.ndarray:
    """A finite memory kernel (one delay τ among them), compiled: Σ_k K_k S(t − k)."""
    _sums_into_slot(m, t, positions, headings)
    convolve(m.ring, t, m.kernel, m.term)
    return m.term


def _recursive_oracle(m: ComposedModel, t: int, positions, headings) -> np.ndarray:
    """The numpy reference of :func:`_recursive`."""
    x = _sums_into_slot(m, t, positions, headings)
    for st in range(m.stages):
        m.memory[st] = m.decay * m.memory[st] + (1.0 - m.decay) * x
        x = m.memory[st]
    m.term[...] = x
    return m.term


def _delayed_oracle(m: ComposedModel, t: int, positions, headings) -> np.ndarray:
    """The numpy reference of the finite kernels and the per-particle delays."""
    _sums_into_slot(m, t, positions, headings)
    depth = m.ring.shape[0]
    hist = m.ring[(t - np.arange(depth)) % depth]   # by lag
    m.term[...] = delayed_sums_brute(hist, m.lags, m.kernel)
    return m.term


def _delay_form(m: ComposedModel):
    """The form of ``m``'s delay part: per-particle delays, a recursive or a finite memory
    kernel, compiled or (backend "brute") the numpy reference."""
    if m.order is not None:
        return _per_particle_delays
    if m.backend == "brute":
        return _recursive_oracle if m.decay is not None else _delayed_oracle
    return _recursive if m.decay is not None else _convolved
