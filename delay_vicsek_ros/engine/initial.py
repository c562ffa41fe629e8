"""Initial conditions and leader placement (Secs. III, V and VI of the paper).

All functions take an explicit ``numpy.random.Generator``; nothing draws from global state.
"""
from __future__ import annotations

import numpy as np

from .schema import SimParams
from .geometry import wrap_positions
from .parts import DYNAMICS, RULES

__all__ = ["initial_configuration", "choose_leaders", "straight_history", "straight_lag",
           "step_length"]


def _disc(n: int, diameter: float, rng: np.random.Generator) -> np.ndarray:
    """n points uniform in a disc of the given diameter centred at the origin."""
    r = 0.5 * diameter * np.sqrt(rng.random(n))
    a = 2.0 * np.pi * rng.random(n)
    return np.stack([r * np.cos(a), r * np.sin(a)], axis=1)


def initial_configuration(params: SimParams, rng: np.random.Generator
                          ) -> tuple[np.ndarray, np.ndarray]:
    """Positions (N,2) and unit headings (N,2) at t = 0.

    ``init = disc``: uniform in a disc of diameter L_F at the origin (Sec. III); in a periodic box
    the disc is centred in the box instead. ``init = uniform``: uniform in the periodic box
    [0, L)² (Sec. VI, ρ0 = N/L²), or, in open space, in a square of side L_F at the origin.
    Headings all along +x (``aligned``) or uniform on the circle (``random``).
    """
    n = params.n_particles
    if params.init == "disc":
        pos = _disc(n, params.flock_diameter, rng)
        if params.periodic:
            pos = wrap_positions(pos + 0.5 * params.box_length, params.box_length)
    else:
        side = params.box_length if params.periodic else params.flock_diameter
        pos = side * rng.random((n, 2))
        if not params.periodic:
            pos -= 0.5 * side
    if params.initial_headings == "aligned":
        head = np.zeros((n, 2))
        head[:, 0] = 1.0
    else:
        a = 2.0 * np.pi * rng.random(n)
        head = np.stack([np.cos(a), np.sin(a)], axis=1)
    return pos, head


def choose_leaders(params: SimParams, positions: np.ndarray, rng: np.random.Generator
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Pick the leader indices and place single leaders; returns (indices, positions).

    * ``leader_rule = bias`` (and every rule registered with ``leaders="many"``): ``n_leaders``
      distinct particles drawn at random (Sec. VI).
    * turn / kick / hold / pulse (rules with one leader): particle 0 is the leader. ``leader_position = front`` puts it
      at (leader_front_factor · L_F/2, 0) relative to the flock centre, i.e. on the front rim of
      the disc for the default factor 1 (the paper's literal r_L(0) = (L_F, 0) is factor 2, which
      for L_F = 3 leaves the leader 1.5 R outside the flock with nobody to interact with);
      ``center`` puts it at the flock centre; ``random`` leaves particle 0 where it was drawn.
    * ``leader_rule = none``: no leader.
    """
    pos = positions.copy()
    if params.leader_rule == "none":
        return np.zeros(0, np.int64), pos
    if RULES[params.leader_rule].leaders == "many":
        idx = np.sort(rng.choice(params.n_particles, size=params.n_leaders, replace=False))
        return idx.astype(np.int64), pos
    centre = np.full(2, 0.5 * params.box_length) if params.periodic else np.zeros(2)
    if params.leader_position == "front":
        pos[0] = centre + np.array([params.leader_front_factor * 0.5 * params.flock_diameter, 0.0])
    elif params.leader_position == "center":
        pos[0] = centre
    if params.periodic:
        pos = wrap_positions(pos, params.box_length)
    return np.zeros(1, np.int64), pos


def step_length(params: SimParams) -> float:
    """The distance a particle moves in one step, as its dynamics part declares it (v0 for the
    Vicsek model, v0·dt for a part with a model time step dt)."""
    return DYNAMICS[params.dynamics].step_length(params)


def straight_lag(positions: np.ndarray, headings: np.ndarray, step: float, lag: int,
                 box: float | None) -> np.ndarray:
    """r(-lag) = r(0) - lag·step·h(0) of straight motion along the initial headings (wrapped
    into the box if ``box``), ``step`` the distance moved per step (:func:`step_length`: v0 for
    the Vicsek model): one slot of :func:`straight_history`, with N-sized temporaries only."""
    r = positions - (np.float64(lag) * step) * headings
    return wrap_positions(r, box) if box is not None else r


def straight_history(positions: np.ndarray, headings: np.ndarray, step: float, lags: int,
                     box: float | None) -> tuple[np.ndarray, np.ndarray]:
    """History for t = 0, -1, ..., -lags of straight motion along the initial headings.

    The paper: "we assume that the whole flock had evolved along the x-axis for t < 0". Returns
    arrays (lags+1, N, 2) indexed by lag k: r(-k) = r(0) - k·step·h(0), h(-k) = h(0), ``step``
    the distance moved per step (:func:`step_length`; :func:`straight_lag`; the simulation
    fills its ring from that, slot by slot).
    """
    hist_pos = np.empty((lags + 1,) + positions.shape)
    for k in range(lags + 1):
        hist_pos[k] = straight_lag(positions, headings, step, k, box)
    hist_head = np.broadcast_to(headings, (lags + 1,) + headings.shape).copy()
    return hist_pos, hist_head
