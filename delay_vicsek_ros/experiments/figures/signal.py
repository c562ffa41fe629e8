"""The ensemble of Sec. V that Figs. 4-7 share (:mod:`.spreading`, :mod:`.theta_single`,
:mod:`.dispersion`): its sizes, tasks and reductions.

One ensemble serves all four: N = 10³ in a disc of diameter L_F = 20, η = 0, the leader at the
centre turns by φ = 0.1 at t = 0 and holds that heading (``signal_propagation``), for
v0 ∈ {0, 0.1, 0.5} and τ ∈ {0, 1, 5, 20}; N_runs = 10² in the paper. Each figure asks only for
the (v0, τ) it shows; the run lengths depend on (v0, τ) only (not on the size), so a ``--full``
run reuses the cached ``--quick`` seeds.
"""
from __future__ import annotations

import math

import numpy as np

from ...params import load_config
from ..ensemble import signal_ensemble
from ..tasks import Task

PHI, L_F = 0.1, 20.0

# run length per (v0, τ): long enough for the signal to peak at the flock's rim
STEPS = {0.0: {0: 800, 1: 1500, 5: 4000, 20: 10000},
         0.1: {0: 2500, 1: 2500, 5: 3000, 20: 5000},
         0.5: {0: 1200, 1: 1200, 5: 1500, 20: 2500}}
SMOKE_STEPS = {0.0: {0: 200, 1: 300, 5: 800, 20: 2000},
               0.1: {0: 600, 1: 600, 5: 800, 20: 1200},
               0.5: {0: 300, 1: 300, 5: 400, 20: 600}}

SIZES = {
    "smoke": {"n": 300, "flock_diameter": 11.0, "runs": 3, "steps": SMOKE_STEPS,
              "fit_d": (1.5, 4.5), "n_boot": 0, "delays": (0, 5), "speeds": (0.0, 0.5)},
    "quick": {"n": 1000, "flock_diameter": L_F, "runs": 6, "steps": STEPS, "fit_d": (2.0, 8.0),
              "n_boot": 20, "delays": (0, 1, 5, 20), "speeds": (0.0, 0.1, 0.5)},
    "full": {"n": 1000, "flock_diameter": L_F, "runs": 100, "steps": STEPS, "fit_d": (2.0, 8.0),
             "n_boot": 30, "delays": (0, 1, 5, 20), "speeds": (0.0, 0.1, 0.5)},
}


def signal_params(cfg, v0: float, tau: int, seed: int):
    return load_config("signal_propagation", {
        "speed": v0, "delay": tau, "seed": seed, "n_particles": cfg["n"],
        "flock_diameter": cfg["flock_diameter"], "steps": cfg["steps"][v0][tau]})


def signal_tasks(cfg, pairs) -> dict:
    return {(v0, tau, s): Task.of(signal_params(cfg, v0, tau, s))
            for v0, tau in pairs for s in range(cfg["runs"])}


def signal_ensembles(cfg, runs, pairs, n_boot=0) -> dict:
    return {(v0, tau): signal_ensemble([runs[(v0, tau, s)] for s in range(cfg["runs"])],
                                       fit_d=tuple(cfg["fit_d"]), n_boot=n_boot)
            for v0, tau in pairs}


def step_index(ens, step: int) -> int:
    hits = np.flatnonzero(ens["profiles"]["steps"] == step)
    return int(hits[0]) if hits.size else -1


def jump_at(ens, step: int, radius: float = 1.0, delta: float = 0.1, half: str = "all") -> float:
    """⟨θ⟩_nn just inside R minus just outside (the discontinuity of Figs. 4-5)."""
    k = step_index(ens, step)
    if k < 0:
        return math.nan
    p = ens["profiles"][half]
    d, th = p["distance"], p["theta"][:, k]
    a = th[(d >= radius - delta) & (d < radius)]
    b = th[(d > radius) & (d <= radius + delta)]
    return float(a.mean() - b.mean()) if a.size and b.size else math.nan


def band_at(ens, step: int, lo: float, hi: float, half: str = "all", what: str = "rate") -> float:
    k = step_index(ens, step)
    if k < 0:
        return math.nan
    p = ens["profiles"][half]
    sel = (p["distance"] > lo) & (p["distance"] <= hi)
    return float(p[what][sel, k].mean()) if sel.any() else math.nan


def mean_rate_at(ens, t: int) -> float:
    hit = np.flatnonzero(ens["rate_steps"] == t)
    return float(ens["mean_rate"][hit[0]]) if hit.size else math.nan


#: the readings the four figures of Sec. V share (their tables' footnote)
READINGS = ("d_i = distance to the leader at t = 0; T_i = argmax_t θ̇_i(t) (raw; smoothed in "
            "the table); ⟨·⟩_nn over N_runs points; the leader (d = 0) excluded.",)
