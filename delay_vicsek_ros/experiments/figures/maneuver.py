"""Sec. III, Figs. 1-2 (trajectories, trajectoriesPol): a flock following a slowly turning leader.

Scenario ``collective_turn``: N = 30 in a disc of diameter L_F = 3, v0 = 0.5, η = 0, the leader
turns by φ = 5·10⁻⁵ per step (Eq. 3) for 10³ steps. The two figures share one ensemble; Fig. 1
draws the tracks of its first seed (identical initial conditions for every τ).
"""
from __future__ import annotations

import math

import numpy as np

from ...params import load_config
from ..claims import Claim, fmt, pm, verdict_bool
from ..ensemble import maneuver_ensemble
from ..plotting import COLORS, label_panels, panels, save
from ..tasks import Task
from .registry import FigureDef, register

SIZES = {
    "smoke": {"delays": (0, 5, 20), "sweep": (0, 5, 20), "runs": 4, "steps": 1000,
              "literal_runs": 2, "long_runs": 2, "long_steps": 2000},
    "quick": {"delays": (0, 1, 5, 20), "sweep": (0, 1, 2, 5, 10, 20), "runs": 30, "steps": 1000,
              "literal_runs": 10, "long_runs": 10, "long_steps": 4000},
    "full": {"delays": (0, 1, 5, 20), "sweep": (0, 1, 2, 3, 5, 7, 10, 15, 20), "runs": 100,
             "steps": 1000, "literal_runs": 30, "long_runs": 50, "long_steps": 4000},
}

L_F, V0 = 3.0, 0.5


def _params(tau: int, seed: int, steps: int, factor: float = 1.0):
    return load_config("collective_turn", {"delay": tau, "seed": seed, "steps": steps,
                                           "leader_front_factor": factor})


def tasks(cfg) -> dict:
    out = {}
    for tau in sorted(set(cfg["sweep"]) | set(cfg["delays"])):
        for s in range(cfg["runs"]):
            out[("run", tau, s)] = Task.of(_params(tau, s, cfg["steps"]),
                                           keep_tracks=(s == 0 and tau in cfg["delays"]))
    for tau in cfg["delays"]:
        for s in range(cfg["literal_runs"]):
            out[("literal", tau, s)] = Task.of(_params(tau, s, cfg["steps"], 2.0))
    for s in range(cfg["long_runs"]):
        out[("long", 0, s)] = Task.of(_params(0, s, cfg["long_steps"]))
    return out


def compute(cfg, runs: dict) -> dict:
    def ens(kind, tau, n):
        return maneuver_ensemble([runs[(kind, tau, s)] for s in range(n)])

    taus = sorted(set(cfg["sweep"]) | set(cfg["delays"]))
    res = {"delays": list(cfg["delays"]), "sweep": taus,
           "stats": {tau: ens("run", tau, cfg["runs"]) for tau in taus},
           "literal": {tau: ens("literal", tau, cfg["literal_runs"]) for tau in cfg["delays"]},
           "long": ens("long", 0, cfg["long_runs"]),
           "tracks": {tau: runs[("run", tau, 0)]["tracks"] for tau in cfg["delays"]},
           "leader": int(runs[("run", cfg["delays"][0], 0)]["leaders"][0]),
           "total_turn": 5e-5 * cfg["steps"]}
    return res


def _series(res, key, taus=None):
    taus = taus or res["sweep"]
    return (np.array(taus), np.array([res["stats"][t][key] for t in taus]),
            np.array([res["stats"][t][key + "_err"] for t in taus]))


def _decreasing(v, e) -> bool:
    """Non-increasing within 2 standard errors between consecutive points, and last < first."""
    ok = all(v[i + 1] <= v[i] + 2 * math.hypot(e[i], e[i + 1]) for i in range(len(v) - 1))
    return ok and v[-1] < v[0]


def _interior_peak(t, v, e) -> tuple[bool, int]:
    k = int(np.argmax(v))
    if k in (0, len(v) - 1):
        return False, int(t[k])
    return (v[k] - v[0] > 2 * math.hypot(e[k], e[0]) and
            v[k] - v[-1] > 2 * math.hypot(e[k], e[-1])), int(t[k])


def claims_traj(cfg, res) -> list:
    main = res["delays"]
    out = []
    t, v, e = _series(res, "impact", main)
    total = res["total_turn"]
    out.append(Claim(
        "With increasing delay, the impact of the leader on the flock diminishes (Fig. 1).",
        "decreasing in τ",
        "followers' mean heading angle at t = 10³: " + ", ".join(
            f"τ={a}: {pm(b, c)} rad" for a, b, c in zip(t, v, e))
        + f" (leader turned {fmt(total)} rad)",
        verdict_bool(_decreasing(v, e)),
        f"mean ± SEM over {cfg['runs']} runs; take-up = angle / leader's turn = "
        + ", ".join(f"{fmt(b / total, 2)}" for b in v),
        {"delays": t, "impact": v, "impact_err": e}))
    t, v, e = _series(res, "dwell", main)
    out.append(Claim(
        "... and the leader's dwell time in the flock diminishes with τ.",
        "decreasing in τ",
        "steps until the leader last had a follower within R: " + ", ".join(
            f"τ={a}: {pm(b, c)}" for a, b, c in zip(t, v, e)),
        verdict_bool(_decreasing(v, e)),
        f"censored at {cfg['steps']} steps",
        {"delays": t, "dwell": v, "dwell_err": e}))
    esc = [res["stats"][tau]["escaped"] for tau in main]
    lg = res["long"]
    out.append(Claim(
        "The leader ultimately escapes its followers, for any φ > 0.",
        "always (eventually)",
        "runs whose leader has no follower within R at t = 10³: " + ", ".join(
            f"τ={a}: {fmt(100 * b, 2)} %" for a, b in zip(main, esc))
        + f"; τ = 0 at t = {lg['steps'][-1]}: {fmt(100 * lg['escaped'], 2)} %",
        verdict_bool([lg["escaped"] >= 0.9] + [x > 0 for x in esc]),
        f"τ = 0 checked on {lg['n_runs']} longer runs",
        {"escaped": esc, "escaped_long_tau0": lg["escaped"]}))
    found, text, values = [], [], {}
    for key, name, unit in (("clusters", "follower groups (link < R)", ""),
                            ("spread", "heading spread of the followers", " rad"),
                            ("gyration", "radius of gyration of the followers", " R")):
        t, v, e = _series(res, key)
        ok, peak = _interior_peak(t, v, e)
        found.append(ok)
        text.append(f"{name} at t = 10³: " + ", ".join(
            f"τ={a}: {pm(b, c, 2)}" for a, b, c in zip(t, v, e))
            + f"{unit} (max at τ = {peak}{', interior' if ok else ''})")
        values |= {"delays": t, key: v, key + "_err": e}
    out.append(Claim(
        "Defocusing / break-up grows with τ but fades again beyond τ ≳ L_F/v0 = 6 "
        "(non-monotonic).",
        "peak at intermediate τ (≈ L_F/v0 = 6)", "; ".join(text), verdict_bool(found),
        "a measure 'agrees' when its maximum is interior and 2 SE above both ends; one row per "
        "measure of coherence, all at t = 10³", values))
    lit = res["literal"]
    out.append(Claim(
        "Leader placed at r_L(0) = (L_F, 0) (disc of diameter L_F).",
        "r_L(0) = (L_F, 0)",
        "literal (L_F, 0): dwell " + ", ".join(f"τ={a}: {fmt(lit[a]['dwell'])}" for a in main)
        + "; turn taken up " + ", ".join(f"{fmt(lit[a]['impact'])}" for a in main)
        + " rad. Used here (front rim, leader_front_factor = 1): see rows 1-2",
        "reading",
        "literally the leader starts 1.5 R beyond the rim, out of range of every follower: "
        "it never interacts and the flock never turns. The figures use the front rim "
        "(L_F/2, 0) (conventions in docs/model.md)",
        {"literal_dwell": [lit[a]["dwell"] for a in main],
         "literal_impact": [lit[a]["impact"] for a in main]}))
    return out


def claims_pol(cfg, res) -> list:
    main = res["delays"]
    out = []
    drops = []
    for tau in main:
        ph = res["stats"][tau]["phi"]
        drops.append((1 - ph["mean"][-1], ph["sem"][-1]))
    out.append(Claim(
        "Averaged over 100 runs, the polarization decreases in time: the leader eventually "
        "leaves a finite flock (Fig. 2).",
        "Φ(t) decreasing",
        "1 − Φ(10³): " + ", ".join(f"τ={a}: {pm(d, e)}" for a, (d, e) in zip(main, drops)),
        verdict_bool([d > 2 * e for d, e in drops]),
        f"{cfg['runs']} runs per τ; Φ = |Σ v_i|/(N v0) (the printed (Σv)²/(v0 N) is not 1 for "
        "an aligned flock, conventions in docs/model.md). The decrease is of order 10⁻⁵-10⁻⁴: only the "
        "leader's own heading (turned by 0.05 rad in total) leaves the common direction",
        {"delays": main, "one_minus_phi_end": [d for d, _ in drops],
         "err": [e for _, e in drops]}))
    mid = [res["stats"][tau]["phi"]["mean"][len(res["stats"][tau]["phi"]["mean"]) // 2]
           for tau in main]
    out.append(Claim(
        "Φ(t) for the four delays of Fig. 1.", "(curves only)",
        "Φ(500): " + ", ".join(f"τ={a}: {fmt(1 - m, 3)} below 1" for a, m in zip(main, mid)),
        "info", "", {"one_minus_phi_mid": [1 - m for m in mid]}))
    return out


def plot_traj(cfg, res, path) -> str:
    fig, axes = panels(2, 3, width=12, height=7.2)
    lead = res["leader"]
    for ax, tau in zip(axes[:4], res["delays"]):
        tr = res["tracks"][tau]
        for i in range(tr.shape[1]):
            if i != lead:
                ax.plot(tr[:, i, 0], tr[:, i, 1], lw=0.4, color="0.5", alpha=0.7)
        ax.plot(tr[:, lead, 0], tr[:, lead, 1], lw=2.0, color="tab:red", label="leader")
        ax.plot(tr[0, :, 0], tr[0, :, 1], ".", ms=2, color="tab:blue")
        ax.plot(tr[-1, :, 0], tr[-1, :, 1], ".", ms=2, color="k")
        ax.set_title(f"τ = {tau}", fontsize=9)
        ax.set_xlabel("x / R")
        ax.set_ylabel("y / R")
    axes[0].legend(fontsize=7, loc="upper left", bbox_to_anchor=(0.05, 0.95))
    t, v, e = _series(res, "impact")
    ax = axes[4]
    ax.errorbar(t, v / res["total_turn"], e / res["total_turn"], fmt="o-", ms=3,
                label="turn taken up")
    t2, d, de = _series(res, "dwell")
    ax.errorbar(t2, d / cfg["steps"], de / cfg["steps"], fmt="s-", ms=3,
                label="dwell time / 10³")
    ax.set_xlabel("τ")
    ax.set_title("leader's impact and dwell time", fontsize=9)
    ax.legend(fontsize=7)
    ax = axes[5]
    t3, c, ce = _series(res, "clusters")
    ax.errorbar(t3, c, ce, fmt="o-", ms=3, label="groups of followers")
    t4, s, se = _series(res, "spread")
    ax2 = ax.twinx()
    ax2.errorbar(t4, s, se, fmt="s--", ms=3, color="tab:orange", label="heading spread")
    ax2.set_ylabel("heading spread [rad]", color="tab:orange")
    ax.axvline(L_F / V0, color="0.6", ls=":", lw=1)
    ax.set_xlabel("τ")
    ax.set_ylabel("groups at t = 10³")
    ax.set_title("coherence at t = 10³ (dotted: L_F/v0)", fontsize=9)
    label_panels(axes)
    return save(fig, path)


def plot_pol(cfg, res, path) -> str:
    fig, axes = panels(1, 2, width=10, height=3.6)
    for c, tau in zip(COLORS, res["delays"]):
        ph = res["stats"][tau]["phi"]
        axes[0].plot(ph["steps"], ph["mean"], color=c, lw=1.2, label=f"τ = {tau}")
        axes[1].semilogy(ph["steps"][1:], np.maximum(1 - ph["mean"][1:], 1e-12), color=c,
                         lw=1.2, label=f"τ = {tau}")
    axes[0].set_xlabel("t")
    axes[0].set_ylabel("Φ(t)")
    axes[0].set_title(f"polarization, mean of {cfg['runs']} runs", fontsize=9)
    axes[1].set_xlabel("t")
    axes[1].set_ylabel("1 − Φ(t)")
    axes[1].set_title("the same, distance from 1 (log)", fontsize=9)
    axes[0].legend(fontsize=7)
    label_panels(axes)
    return save(fig, path)


_READINGS = ("Leader on the front rim (L_F/2, 0) (leader_front_factor = 1); the literal "
             "(L_F, 0) is shown in the table.",
             "History for t < 0: straight motion along +x (conventions in docs/model.md).")

FIGURE_TRAJ = register(FigureDef(
    "trajectories", "Fig. 1, Sec. III", "Fate of a flock following a slowly turning leader",
    SIZES, tasks, compute, claims_traj, plot_traj, _READINGS))
FIGURE_POL = register(FigureDef(
    "trajectoriesPol", "Fig. 2, Sec. III", "Polarization of the flocks of Fig. 1 (run average)",
    SIZES, tasks, compute, claims_pol, plot_pol, _READINGS))
