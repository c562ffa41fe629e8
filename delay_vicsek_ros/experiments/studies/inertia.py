"""Study 3: delay versus inertia in collective turns (Sec. III).

Figs. 1-2 setup (``collective_turn``: N = 30, L_F = 3, v0 = 0.5, η = 0, the leader turning by
5·10⁻⁵ rad per step for 10³ steps) with the delay Vicsek model at τ ∈ {0, 1, 5, 20} and with the
inertial spin model (Cavagna et al. 2015; τ = 0) on a grid of inertias χ.

Matching: "both relax a kick in the same time". For every model the sudden-turn kick of Fig. 3
(``sudden_turn``, φ = 1) is run too, and t_R is read as 99 % of the dip recovered (first crossing,
``READINGS['recovery']``). For each τ the χ of the grid whose t_R is nearest to the delay model's
t_R(τ) is its match (the table gives both t_R, so the quality of the match is visible). Measured,
as the trajectories figure does (``ensemble.maneuver_ensemble``): the fraction of runs whose leader
still has a follower within R at t = 10³, the followers' heading spread and radius of gyration.
Needs the inertial spin model of issue 10: it runs once it is merged.
"""
from __future__ import annotations

import math

import numpy as np

from ...params import load_config
from ..claims import Claim, fmt, pm
from ..ensemble import maneuver_ensemble, relaxation_analysis
from ..plotting import COLORS, label_panels, panels, save
from ..tasks import Task
from . import StudyDef, _register
from .variants import SPIN_KEYS, inertial_spin

SPIN = {"coupling": 1.0, "friction": 1.0, "temperature": 0.0, "spin_time_step": 0.1}
SIZES = {
    "smoke": {"delays": (0, 5), "inertias": (0.5, 2.0), "runs": 4, "kick_runs": 6,
              "steps": 1000, "kick_steps": 300, "n_boot": 10, "spin": SPIN},
    "quick": {"delays": (0, 1, 5, 20), "inertias": (0.25, 0.5, 1.0, 2.0, 5.0, 10.0), "runs": 30,
              "kick_runs": 40, "steps": 1000, "kick_steps": 600, "n_boot": 50, "spin": SPIN},
    "full": {"delays": (0, 1, 5, 20), "inertias": (0.1, 0.25, 0.5, 1.0, 2.0, 3.0, 5.0, 7.0,
                                                   10.0, 20.0),
             "runs": 100, "kick_runs": 200, "steps": 1000, "kick_steps": 600, "n_boot": 100,
             "spin": SPIN},
}

EXPECTATION = ("“the inertia spin model allows for coherent collective turns where the leader "
               "stays inside the flock. Contrary to these findings, the time delay renders the "
               "ability of the VM to perform coherent turns even worse.”")


def _spin(cfg, chi):
    s = cfg["spin"]
    return inertial_spin(chi, s["coupling"], s["friction"], s["temperature"],
                         s["spin_time_step"])


def tasks(cfg) -> dict:
    out = {}
    for tau in cfg["delays"]:
        for s in range(cfg["runs"]):
            out[("turn", "delay", tau, s)] = Task.of(load_config(
                "collective_turn", {"delay": tau, "seed": s, "steps": cfg["steps"]}))
        for s in range(cfg["kick_runs"]):
            out[("kick", "delay", tau, s)] = Task.of(load_config(
                "sudden_turn", {"delay": tau, "seed": s, "steps": cfg["kick_steps"]}))
    for chi in cfg["inertias"]:
        for s in range(cfg["runs"]):
            out[("turn", "spin", chi, s)] = Task.of(load_config(
                "collective_turn", _spin(cfg, chi) | {"seed": s, "steps": cfg["steps"]}))
        for s in range(cfg["kick_runs"]):
            out[("kick", "spin", chi, s)] = Task.of(load_config(
                "sudden_turn", _spin(cfg, chi) | {"seed": s, "steps": cfg["kick_steps"]}))
    return out


def match(t_target: float, candidates: dict) -> float:
    """The key of ``candidates`` ({χ: t_R}) whose t_R is nearest to ``t_target`` (NaN-safe)."""
    ok = {k: v for k, v in candidates.items() if math.isfinite(v)}
    if not ok or not math.isfinite(t_target):
        return math.nan
    return min(ok, key=lambda k: (abs(ok[k] - t_target), k))


def compute(cfg, runs) -> dict:
    def turn(model, x):
        return maneuver_ensemble([runs[("turn", model, x, s)] for s in range(cfg["runs"])])

    def t_r(model, x, delay):
        rel = relaxation_analysis([runs[("kick", model, x, s)] for s in range(cfg["kick_runs"])],
                                  delay, n_boot=cfg["n_boot"])
        return rel["t_R_recovery"], rel["t_R_recovery_err"]

    out = {"delays": list(cfg["delays"]), "inertias": list(cfg["inertias"]),
           "delay": {tau: turn("delay", tau) for tau in cfg["delays"]},
           "spin": {chi: turn("spin", chi) for chi in cfg["inertias"]},
           "t_R_delay": {tau: t_r("delay", tau, tau) for tau in cfg["delays"]},
           "t_R_spin": {chi: t_r("spin", chi, 0) for chi in cfg["inertias"]}}
    out["match"] = {tau: match(out["t_R_delay"][tau][0],
                               {c: v[0] for c, v in out["t_R_spin"].items()})
                    for tau in cfg["delays"]}
    return out


def kept(ens) -> tuple[float, float]:
    """Fraction of runs whose leader still has a follower within R at the end, ± SE."""
    return 1.0 - ens["escaped"], ens["escaped_err"]


DELAY_CRITERION = ("supported if the fraction of runs whose leader keeps a follower within R at "
                   "t = 10³ is lower at the largest τ than at τ = 0 by more than 2 SE; not "
                   "supported if it is higher by more than 2 SE; inconclusive otherwise")
INERTIA_CRITERION = ("supported if, for every τ ≥ 1, that fraction with inertia (the χ matched to "
                     "τ) exceeds the delay model's by more than 2 SE; not supported if for some "
                     "τ ≥ 1 it is lower by more than 2 SE; inconclusive otherwise")


def claims(cfg, res) -> list:
    taus = res["delays"]
    d = {t: kept(res["delay"][t]) for t in taus}
    gap = d[taus[-1]][0] - d[taus[0]][0]
    err = math.hypot(d[taus[-1]][1], d[taus[0]][1])
    out = [Claim(
        "Does a delay make coherent turns worse (the leader loses the flock)?",
        "the delay “renders the ability of the VM to perform coherent turns even worse”",
        "fraction with a follower within R at t = 10³: " + ", ".join(
            f"τ={t}: {pm(*d[t])}" for t in taus),
        "supported" if gap < -2 * err else ("not supported" if gap > 2 * err else
                                            "inconclusive"),
        f"{cfg['runs']} runs per τ; SE over runs", {"kept": d}, DELAY_CRITERION)]
    rows, verdicts = [], []
    for tau in taus:
        chi = res["match"][tau]
        if not math.isfinite(chi):
            rows.append(f"τ={tau}: no match")
            verdicts.append(None)
            continue
        s = kept(res["spin"][chi])
        tv, ts = res["t_R_delay"][tau], res["t_R_spin"][chi]
        rows.append(f"τ={tau} (t_R {pm(*tv)}) ↔ χ={fmt(chi)} (t_R {pm(*ts)}): delay "
                    f"{pm(*d[tau])}, inertia {pm(*s)}")
        if tau >= 1:
            diff, e = s[0] - d[tau][0], math.hypot(s[1], d[tau][1])
            verdicts.append("up" if diff > 2 * e else ("down" if diff < -2 * e else "same"))
    v = [x for x in verdicts if x is not None]
    out.append(Claim(
        "At a matched kick relaxation time, does inertia keep the leader inside the flock where "
        "a delay does not?", "inertia: “coherent collective turns where the leader stays "
        "inside the flock”", "; ".join(rows),
        "supported" if v and all(x == "up" for x in v) else (
            "not supported" if any(x == "down" for x in v) else "inconclusive"),
        "match: the χ of the grid whose kick t_R (99 % of the dip recovered) is nearest the "
        f"delay model's; inertial spin model with J = {cfg['spin']['coupling']}, η_f = "
        f"{cfg['spin']['friction']}, T = {cfg['spin']['temperature']}, dt = "
        f"{cfg['spin']['spin_time_step']}", {"match": res["match"]}, INERTIA_CRITERION))
    out.append(Claim(
        "The followers' heading spread and radius of gyration at t = 10³",
        "(coherent turn: small spread, compact flock)",
        "; ".join(f"τ={t}: spread {pm(res['delay'][t]['spread'], res['delay'][t]['spread_err'])}"
                  f", R_g {pm(res['delay'][t]['gyration'], res['delay'][t]['gyration_err'])}"
                  for t in taus) + " | " + "; ".join(
            f"χ={fmt(c)}: spread {pm(res['spin'][c]['spread'], res['spin'][c]['spread_err'])}, "
            f"R_g {pm(res['spin'][c]['gyration'], res['spin'][c]['gyration_err'])}"
            for c in res["inertias"]), "info", "at the last frame, SE over runs", {}))
    return out


def plot(cfg, res, path) -> str:
    fig, axes = panels(1, 3, width=13, height=3.6)
    taus, chis = res["delays"], res["inertias"]
    axes[0].errorbar(taus, [res["t_R_delay"][t][0] for t in taus],
                     [res["t_R_delay"][t][1] for t in taus], fmt="o-", color=COLORS[0],
                     capsize=2, label="delay model (x = τ)")
    axes[0].errorbar(chis, [res["t_R_spin"][c][0] for c in chis],
                     [res["t_R_spin"][c][1] for c in chis], fmt="s-", color=COLORS[1],
                     capsize=2, label="inertial spin (x = χ)")
    axes[0].set_xscale("symlog", linthresh=1)
    axes[0].set_ylabel("kick t_R (99 % recovered)")
    axes[0].set_title("matching the relaxation times", fontsize=9)
    axes[0].legend(fontsize=7)
    for ax, key, lab in ((axes[1], "kept", "fraction with follower at t = 10³"),
                         (axes[2], "spread", "followers' heading spread")):
        def val(e):
            return kept(e) if key == "kept" else (e["spread"], e["spread_err"])
        y = [val(res["delay"][t]) for t in taus]
        ax.errorbar(range(len(taus)), [a for a, _ in y], [b for _, b in y], fmt="o",
                    color=COLORS[0], capsize=2, label="delay τ")
        z = [val(res["spin"][res["match"][t]]) if math.isfinite(res["match"][t]) else
             (math.nan, math.nan) for t in taus]
        ax.errorbar(np.arange(len(taus)) + 0.15, [a for a, _ in z], [b for _, b in z], fmt="s",
                    color=COLORS[1], capsize=2, label="inertia, matched χ")
        ax.set_xticks(range(len(taus)))
        ax.set_xticklabels([f"τ={t}" for t in taus])
        ax.set_ylabel(lab)
        ax.legend(fontsize=7)
    label_panels(axes)
    return save(fig, path)


STUDY = _register(StudyDef(
    "inertia", 3, "Delay versus inertia in collective turns", "Sec. III", EXPECTATION, SIZES,
    tasks, compute, claims, plot, SPIN_KEYS,
    "Figs. 1-2 setup (N = 30, L_F = 3, v0 = 0.5, η = 0, leader turning 5·10⁻⁵ rad/step, 10³ "
    "steps): delay Vicsek model at τ = 0, 1, 5, 20 against the inertial spin model on a grid of "
    "χ, each τ matched to the χ whose sudden-turn t_R (99 % of the dip recovered) is nearest; "
    "fraction of runs whose leader keeps a follower within R at t = 10³, heading spread and "
    "radius of gyration of the followers, SE over runs."))
