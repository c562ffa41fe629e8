"""Study 5: leadership hierarchies (Outlook, paragraph 2).

The Sec. VI setup (``linear_response``) with the N_L leaders' headings weighted w_L in their
neighbours' sums, w_L ∈ {1, 2, 5, 10} (w_L = 1: the paper), at τ ∈ {0, 5}: α from ⟨κ⟩ = α σ
and Var κ at σ = 0 (``ensemble.curvature_analysis``, ``analysis.response_slope``); and the
sudden-turn t_R of Fig. 3 with a weighted kicked leader (readings of REPRODUCTION.md). Uses the
leadership weights (``engine/weights.py``).
"""
from __future__ import annotations

import math

import numpy as np

from ...params import load_config
from ..claims import Claim, fmt, pm
from ..ensemble import READINGS, curvature_analysis, relaxation_analysis
from ..plotting import COLORS, label_panels, panels, save
from ..tasks import Task
from .registry import StudyDef, _register
from .distributed_response import SIGMAS, alpha_of
from .variants import WEIGHT_KEYS, leader_weights

SIZES = {
    "smoke": {"n": 200, "delays": (0,), "weights": (1.0, 10.0), "sigmas": SIGMAS,
              "realizations": 2, "t_i": 500, "steps": 2000, "linear_max": 0.0025,
              "kick_delay": 5, "kick_runs": 6, "kick_steps": 200, "n_boot": 10},
    "quick": {"n": 1000, "delays": (0, 5), "weights": (1.0, 2.0, 5.0, 10.0), "sigmas": SIGMAS,
              "realizations": 2, "t_i": 2000, "steps": 4500, "linear_max": 0.0025,
              "kick_delay": 5, "kick_runs": 100, "kick_steps": 600, "n_boot": 100},
    "full": {"n": 1000, "delays": (0, 5), "weights": (1.0, 2.0, 5.0, 10.0), "sigmas": SIGMAS,
             "realizations": 10, "t_i": 10000, "steps": 30000, "linear_max": 0.0025,
             "kick_delay": 5, "kick_runs": 1000, "kick_steps": 600, "n_boot": 200},
}

EXPECTATION = ("“information spreading in more complex interaction networks, e.g., with "
               "distributed individual weights for the flock members. Such leadership "
               "hierarchies are often observed in natural groups, and it has been argued that "
               "they increase the group fitness”")


def _bias(cfg, tau, w, sigma, seed):
    n = cfg["n"]
    n_l = max(1, int(round(0.05 * n)))
    return load_config("linear_response", leader_weights(w) | {
        "n_particles": n, "n_leaders": n_l, "delay": tau, "seed": seed,
        "turn_angle": sigma * n / n_l, "leader_start": cfg["t_i"], "steps": cfg["steps"]})


def tasks(cfg) -> dict:
    out = {("bias", tau, w, sg, r): Task.of(_bias(cfg, tau, w, sg, r))
           for tau in cfg["delays"] for w in cfg["weights"] for sg in cfg["sigmas"]
           for r in range(cfg["realizations"])}
    for w in cfg["weights"]:
        for s in range(cfg["kick_runs"]):
            out[("kick", w, s)] = Task.of(load_config("sudden_turn", leader_weights(w) | {
                "delay": cfg["kick_delay"], "seed": s, "steps": cfg["kick_steps"]}))
    return out


def compute(cfg, runs) -> dict:
    out = {"delays": list(cfg["delays"]), "weights": list(cfg["weights"]), "alpha": {},
           "var": {}, "t_R": {}}
    for tau in cfg["delays"]:
        for w in cfg["weights"]:
            st = {sg: curvature_analysis([runs[("bias", tau, w, sg, r)]
                                          for r in range(cfg["realizations"])], sg)
                  for sg in cfg["sigmas"]}
            out["alpha"][(tau, w)] = alpha_of(st, cfg["sigmas"], cfg["linear_max"])
            out["var"][(tau, w)] = (st[0.0]["var"], st[0.0]["var_err"])
    for w in cfg["weights"]:
        rel = relaxation_analysis([runs[("kick", w, s)] for s in range(cfg["kick_runs"])],
                                  cfg["kick_delay"], n_boot=cfg["n_boot"])
        out["t_R"][w] = {r: (rel[f"t_R_{r}"], rel[f"t_R_{r}_err"]) for r in READINGS}
    return out


ALPHA_CRITERION = ("supported if α at the largest w_L exceeds α at w_L = 1 by more than 2 SE at "
                   "every τ; not supported if it is lower by more than 2 SE at some τ; "
                   "inconclusive otherwise")
TR_CRITERION = ("supported if t_R (99 % of the dip recovered, first crossing) at the largest w_L "
                "is below t_R at w_L = 1 by more than 2 SE; not supported if it is above by "
                "more than 2 SE; inconclusive otherwise")


def _compare(hi, lo) -> str:
    d = hi[0] - lo[0]
    e = math.hypot(hi[1], lo[1])
    e = e if math.isfinite(e) else 0.0
    return "up" if d > 2 * e else ("down" if d < -2 * e else "same")


def claims(cfg, res) -> list:
    ws, taus = res["weights"], res["delays"]
    cmp = [_compare(res["alpha"][(t, ws[-1])], res["alpha"][(t, ws[0])]) for t in taus]
    out = [Claim(
        "Do weighted leaders (a leadership hierarchy) steer the flock more: does α grow with "
        "w_L?", "hierarchies “increase the group fitness”",
        "; ".join(f"τ={t}: " + ", ".join(f"w_L={w:g}: α {pm(*res['alpha'][(t, w)])}" for w in ws)
                  for t in taus),
        "supported" if all(c == "up" for c in cmp) else (
            "not supported" if any(c == "down" for c in cmp) else "inconclusive"),
        f"N_L = 5 % of N random leaders; weighted fit ⟨κ⟩ = α σ over σ ≤ {cfg['linear_max']:g}",
        {"alpha": {f"{t},{w:g}": v for (t, w), v in res["alpha"].items()}}, ALPHA_CRITERION)]
    out.append(Claim(
        "Var κ at σ = 0 against w_L", "(no expectation stated)",
        "; ".join(f"τ={t}: " + ", ".join(f"w_L={w:g}: {pm(*res['var'][(t, w)])}" for w in ws)
                  for t in taus), "info", "(Δκ)² after t_I, SEM over realizations", {}))
    tr = res["t_R"]
    c = _compare(tr[ws[-1]]["recovery"], tr[ws[0]]["recovery"])
    out.append(Claim(
        f"Does a weighted kicked leader make the flock relax faster (sudden turn, τ = "
        f"{cfg['kick_delay']})?", "superspreaders: “a rapid increase in ... spreading”",
        "; ".join(f"w_L={w:g}: " + ", ".join(f"{r} {pm(*tr[w][r])}" for r in READINGS)
                  for w in ws),
        "supported" if c == "down" else ("not supported" if c == "up" else "inconclusive"),
        f"{cfg['kick_runs']} runs per w_L, bootstrap errors", {}, TR_CRITERION))
    return out


def plot(cfg, res, path) -> str:
    fig, axes = panels(1, 3, width=13, height=3.6)
    ws = res["weights"]
    for c, t in zip(COLORS, res["delays"]):
        for ax, key in ((axes[0], "alpha"), (axes[1], "var")):
            ax.errorbar(ws, [res[key][(t, w)][0] for w in ws], [res[key][(t, w)][1] for w in ws],
                        fmt="o-", ms=4, capsize=2, color=c, label=f"τ = {t}")
    for ax, lab in ((axes[0], "α"), (axes[1], "Var κ (σ = 0)"), (axes[2], "t_R")):
        ax.set_xscale("log")
        ax.set_xlabel("leader weight w_L")
        ax.set_ylabel(lab)
    for c, (r, m) in zip(COLORS, zip(READINGS, "os^")):
        axes[2].errorbar(ws, [res["t_R"][w][r][0] for w in ws], [res["t_R"][w][r][1] for w in ws],
                         fmt=m + "-", ms=4, capsize=2, color=c, label=r)
    axes[2].set_title(f"sudden turn, τ = {cfg['kick_delay']}", fontsize=9)
    for ax in axes:
        ax.legend(fontsize=7)
    label_panels(axes)
    return save(fig, path)


STUDY = _register(StudyDef(
    "hierarchy", 5, "Leadership hierarchies: weighted leaders", "Outlook (Sec. VII, paragraph 2)",
    EXPECTATION, SIZES, tasks, compute, claims, plot, WEIGHT_KEYS,
    "Sec. VI setup (N = 10³, ρ0 = 4, η = 0.1, N_L = 50) with the leaders weighted w_L ∈ {1, 2, 5, "
    "10} in their neighbours' sums, τ = 0 and 5: α from ⟨κ⟩ = α σ, Var κ at σ = 0; sudden-turn "
    "t_R (Fig. 3 setup, τ = 5) with a weighted kicked leader under the readings of "
    "REPRODUCTION.md."))
