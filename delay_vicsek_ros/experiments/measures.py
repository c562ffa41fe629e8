"""Per-realization measures for ``delay-vicsek sweep``: one run's summary in, one number out.

Each :class:`Measure` reduces the summary of one realization (:mod:`.summaries`) with the
existing analysis functions (:mod:`delay_vicsek_ros.analysis`, :mod:`.ensemble`) to a float —
NaN where the quantity is undefined for that run (a level never reached, a signal that never
arrived). ``transient`` is the first step that time averages use (default: the leader start
t_I). :func:`check` tells, before anything runs, whether a measure applies to a parameter point.

============================  ===========================================================  ======
name                          meaning (paper)                                              unit
============================  ===========================================================  ======
polarization                  ⟨Φ⟩ over recorded steps ≥ transient (Secs. III-VI)           1
polarization_final            Φ at the last recorded step                                   1
kappa                         ⟨κ⟩, κ = Φ̄(t−1) × Φ̄(t) over recorded steps ≥ transient        rad
                              (Eq. 16; per recorded interval)
kappa_var                     (Δκ)², the population variance of the same κ samples          rad²
alpha                         response ⟨κ⟩/σ, σ = φ N_L/N (Sec. VI, Fig. 8b); bias, σ ≠ 0   1
relaxation                    t_R after the kick, Φ(t_R) = 0.99 Φ(∞) (Sec. IV, literal)    steps
relaxation_recovery           t_R: 99 % of the dip recovered (first crossing)               steps
relaxation_recovery_settle    t_R: stays within 1 % of the dip from Φ(∞)                    steps
decay                         first t with Φ(t) ≤ 1/e (Sec. IV, Fig. 3b,d)                  steps
signal_speed                  slope of d_i vs T_i on 2 R ≤ d_i ≤ 8 R (Sec. V, Fig. 7); hold R/step
signal_exponent               β of d_i ∝ T_i^β on the same range; hold                      1
dwell                         last step the turning leader had a follower within R (III)    steps
impact                        followers' mean heading angle at the end (Sec. III)           rad
============================  ===========================================================  ======
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Mapping

import numpy as np

from ..analysis import curvature_stats, decay_time, relaxation_time
from ..observables import curvature
from ..params import SimParams
from .ensemble import READINGS, maneuver_ensemble, signal_ensemble

__all__ = ["Measure", "MEASURES", "check", "compute", "transient_of"]

Summary = Mapping[str, np.ndarray]


@dataclass(frozen=True)
class Measure:
    name: str
    description: str
    unit: str
    compute: Callable[[Summary, SimParams, int], float]
    rules: tuple[str, ...] = ()          # leader rules it needs (empty: any)


def transient_of(params: SimParams, transient: int | None) -> int:
    """The first step of the time averages: ``transient``, or t_I (leader start) if None."""
    return int(params.leader_start) if transient is None else int(transient)


def _polarization(s, p, t0) -> float:
    keep = s["phi_steps"] >= t0
    return float(np.mean(s["polarization"][keep])) if keep.any() else math.nan


def _kappa_samples(s, p) -> tuple[np.ndarray, np.ndarray]:
    if "kappa" in s:                                      # bias runs keep κ from t_I on
        return np.asarray(s["kappa"]), np.asarray(s["kappa_steps"])
    return curvature(s["mean_heading"]), np.asarray(s["mean_steps"])[1:]


def _kappa_stats(s, p, t0):
    k, steps = _kappa_samples(s, p)
    if np.count_nonzero(steps >= t0) < 2:
        return None
    return curvature_stats(k, transient=t0, steps=steps)


def _kappa(s, p, t0) -> float:
    cs = _kappa_stats(s, p, t0)
    return math.nan if cs is None else float(cs.run_means[0])


def _kappa_var(s, p, t0) -> float:
    cs = _kappa_stats(s, p, t0)
    return math.nan if cs is None else float(cs.run_vars[0])


def _alpha(s, p, t0) -> float:
    return _kappa(s, p, t0) / p.bias_strength


def _relaxation(reading: str):
    measure, rule, _ = READINGS[reading]

    def f(s, p, t0) -> float:
        start = int(np.asarray(s["start"]))
        keep = s["phi_steps"] >= start
        t = (s["phi_steps"][keep] - start).astype(float)
        return float(relaxation_time(s["polarization"][keep], t, measure=measure,
                                     rule=rule).time)
    return f


def _decay(s, p, t0) -> float:
    return float(decay_time(s["polarization"], s["phi_steps"].astype(float)).time)


def _signal(field: str):
    def f(s, p, t0) -> float:
        disp = signal_ensemble([s], window=1, n_boot=0)["dispersion"].get("total")
        return math.nan if disp is None else float(disp[field])
    return f


def _maneuver(field: str):
    return lambda s, p, t0: float(maneuver_ensemble([s])[field])


_LIST = [
    Measure("polarization", "time-averaged polarization ⟨Φ⟩ over recorded steps ≥ transient",
            "1", _polarization),
    Measure("polarization_final", "polarization Φ at the last recorded step", "1",
            lambda s, p, t0: float(s["polarization"][-1])),
    Measure("kappa", "mean curvature ⟨κ⟩, κ(t) = Φ̄(t−1) × Φ̄(t) (Eq. 16), steps ≥ transient",
            "rad", _kappa),
    Measure("kappa_var", "curvature variance (Δκ)² over the same samples", "rad²", _kappa_var),
    Measure("alpha", "response ⟨κ⟩/σ with σ = φ N_L/N (Sec. VI)", "1", _alpha, ("bias",)),
    Measure("relaxation", "relaxation time t_R after the kick, Φ(t_R) = 0.99 Φ(∞) (Sec. IV)",
            "steps", _relaxation("literal"), ("kick",)),
    Measure("relaxation_recovery", "t_R: first time 99 % of the dip is recovered", "steps",
            _relaxation("recovery"), ("kick",)),
    Measure("relaxation_recovery_settle", "t_R: time after which Φ stays within 1 % of the "
            "dip from Φ(∞)", "steps", _relaxation("recovery_settle"), ("kick",)),
    Measure("decay", "decay time: first t with Φ(t) ≤ 1/e (Sec. IV)", "steps", _decay),
    Measure("signal_speed", "slope of the dispersion relation d_i vs T_i, 2 R ≤ d_i ≤ 8 R "
            "(Sec. V)", "R/step", _signal("slope"), ("hold",)),
    Measure("signal_exponent", "exponent β of d_i ∝ T_i^β, 2 R ≤ d_i ≤ 8 R (Sec. V)", "1",
            _signal("exponent"), ("hold",)),
    Measure("dwell", "last step the turning leader had a follower within R (Sec. III)",
            "steps", _maneuver("dwell"), ("turn",)),
    Measure("impact", "followers' mean heading angle at the end (Sec. III)", "rad",
            _maneuver("impact"), ("turn",)),
]
MEASURES: dict[str, Measure] = {m.name: m for m in _LIST}


def check(name: str, params: SimParams, transient: int | None) -> str | None:
    """Why measure ``name`` does not apply to ``params`` (None if it does)."""
    m = MEASURES[name]
    if m.rules and params.leader_rule not in m.rules:
        return (f"measure {name!r} needs leader_rule {' or '.join(m.rules)}, not "
                f"{params.leader_rule!r}")
    if name == "alpha" and params.bias_strength == 0.0:
        return "measure 'alpha' needs a bias σ = φ N_L/N ≠ 0, but turn_angle = 0"
    t0 = transient_of(params, transient)
    if t0 > params.steps:
        return f"transient = {t0} is beyond the run's last step (steps = {params.steps})"
    return None


def compute(name: str, summary: Summary, params: SimParams, transient: int | None) -> float:
    """Measure ``name`` of one realization."""
    return MEASURES[name].compute(summary, params, transient_of(params, transient))
