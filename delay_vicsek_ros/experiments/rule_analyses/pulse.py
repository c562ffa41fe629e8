"""The offline analysis of the ``pulse`` rule (``engine/rules/pulse.py``): the response to each
pulse of the train.

The leader is kicked by φ at s_k = t_I + k P (k = 0, 1, ...; P = ``pulse_period``) while
s_k ≤ the last recorded step. Each pulse is a kick (Sec. IV), so each is reduced as the kick
rule's runs are, on its own window of frames s_k ≤ t < s_k + P (up to the next pulse, whose
frame already shows the next kick; the last window runs to the end):

* ``t_R_<reading>`` (± bootstrap error over runs), the relaxation time of the run-averaged Φ(t)
  after pulse k under every reading of :data:`..ensemble.READINGS`
  (:func:`..ensemble.relaxation_analysis` on the window, times from s_k);
* ``turn``: the rotation of the mean heading Φ̄ over the pulse's window, from the last frame
  before s_k to the last frame of the window (rad, wrapped to (−π, π]; mean ± SEM over runs);
  for comparison, the leader's own share of the mean heading turns by ≈ φ/N at s_k
  (``turn_leader_share`` = φ/N).

Written to ``pulses.json`` (the result) and ``pulses.csv`` (one row per pulse). A window with
fewer than 3 frames (a pulse at the very end) gives NaN.
"""
from __future__ import annotations

import math
import os
from typing import Any

import numpy as np

from ...analysis import AnalysisError
from ..claims import fmt, pm
from ..ensemble import READINGS, EnsembleError, relaxation_analysis, stack
from .registry import GroupContext, RuleAnalysis, register, write_csv

#: bootstrap resamples per pulse (each pulse is one relaxation analysis)
N_BOOT = 50


def pulse_steps(params, last_step: int) -> list[int]:
    """s_k = t_I + k P for s_k ≤ ``last_step``."""
    t_i, period = int(params.leader_start), int(params.pulse_period)
    return list(range(t_i, int(last_step) + 1, period))


def _angle(v: np.ndarray) -> np.ndarray:
    return np.arctan2(v[..., 1], v[..., 0])


def _pulses(ctx: GroupContext) -> dict:
    p = ctx.params
    steps = stack(ctx.runs, "phi_steps")[0]
    phi = stack(ctx.runs, "polarization")                    # (R, T)
    ms = stack(ctx.runs, "mean_steps")[0]
    mh = stack(ctx.runs, "mean_heading")                     # (R, T, 2)
    starts = pulse_steps(p, steps[-1])
    nan = math.nan
    rows: list[dict[str, Any]] = []
    for k, s in enumerate(starts):
        end = starts[k + 1] if k + 1 < len(starts) else int(steps[-1]) + 1
        row: dict[str, Any] = {"pulse": k, "step": s}
        sel = (steps >= s) & (steps < end)
        window = [{"phi_steps": steps[sel], "polarization": phi[r, sel],
                   "start": np.asarray(s)} for r in range(phi.shape[0])]
        try:
            if np.count_nonzero(sel) < 3:
                raise AnalysisError(f"pulse {k} at step {s}: fewer than 3 frames before the "
                                    "next pulse or the end")
            rel = relaxation_analysis(window, p.delay, n_boot=N_BOOT)
            for name in READINGS:
                row[f"t_R_{name}"] = rel[f"t_R_{name}"]
                row[f"t_R_{name}_err"] = rel[f"t_R_{name}_err"]
        except (AnalysisError, EnsembleError):
            for name in READINGS:
                row[f"t_R_{name}"] = row[f"t_R_{name}_err"] = nan
        before = np.flatnonzero(ms < s)
        inside = np.flatnonzero((ms >= s) & (ms < end))
        if len(before) and len(inside):
            d = _angle(mh[:, inside[-1]]) - _angle(mh[:, before[-1]])
            d = (d + math.pi) % (2 * math.pi) - math.pi      # (R,), wrapped
            row["turn"] = float(d.mean())
            row["turn_err"] = float(d.std(ddof=1) / math.sqrt(len(d))) if len(d) > 1 else nan
        else:
            row["turn"] = row["turn_err"] = nan
        rows.append(row)
    turns = np.array([r["turn"] for r in rows])
    out: dict[str, Any] = {
        "period": int(p.pulse_period), "n_pulses": len(rows),
        "pulse_steps": [r["step"] for r in rows], "per_pulse": rows,
        "turn_leader_share": float(p.turn_angle) / p.n_particles,
        "turn_mean": float(np.nanmean(turns)) if np.isfinite(turns).any() else nan,
    }
    for name in READINGS:
        t = np.array([r[f"t_R_{name}"] for r in rows])
        out[f"t_R_{name}_mean"] = float(np.nanmean(t)) if np.isfinite(t).any() else nan
    ctx.dump("pulses.json", out)
    if ctx.gdir is not None:
        keys = [f"t_R_{k}" for k in READINGS]
        write_csv(os.path.join(ctx.gdir, "pulses.csv"),
                  ["pulse", "step"] + keys + [k + "_err" for k in keys] + ["turn", "turn_err"],
                  ([r["pulse"], r["step"]] + [r[k] for k in keys] + [r[k + "_err"] for k in keys]
                   + [r["turn"], r["turn_err"]] for r in rows))
    return out


def _describe(res: dict, params: dict) -> str:
    first = res["per_pulse"][0] if res["per_pulse"] else {}
    return (f"; {res['n_pulses']} pulse(s) every {res['period']} steps; t_R (recovery) "
            f"first {pm(first.get('t_R_recovery', math.nan), first.get('t_R_recovery_err', math.nan))}"
            f", mean over pulses {fmt(res['t_R_recovery_mean'])}; mean heading turned "
            f"{fmt(res['turn_mean'])} rad per pulse (leader's share φ/N = "
            f"{fmt(res['turn_leader_share'])})")


register(RuleAnalysis("pulse", "pulses", _pulses, _describe,
                      "per pulse: relaxation time t_R (as for a kick) and the mean heading's "
                      "turn over the pulse's window"))
