"""Sec. IV, Fig. 3 (polarizationvarytau): relaxation after a kick, and decay under noise.

a, c) ``sudden_turn``: N = 30, L_F = 6, v0 = 0.5, η = 0; the leader is turned by φ = 1 at t = 0,
then free. t_R from Φ(t_R) = 0.99 Φ(∞) under three readings (see :data:`~..ensemble.READINGS`).
b, d) ``noise_decay``: the same flock without leader, η = 0.1; decay time Φ(t_R) = 1/e.
N_runs = 10³ in the paper.
"""
from __future__ import annotations

import math

import numpy as np

from ...params import load_config
from ..claims import Claim, fmt, pm, verdict_bool
from ..ensemble import READINGS, decay_analysis, relaxation_analysis
from ..ensemble import fit_line as _fit_line
from ..plotting import COLORS, label_panels, panels, save
from ..tasks import Task
from .registry import FigureDef, register

SIZES = {
    "smoke": {"curve": (0, 5), "delays": (0, 1, 3, 5), "runs": 60, "steps": 200,
              "decay_delays": (0, 10), "decay_runs": 6, "decay_steps": 6000, "n_boot": 40,
              "literal_runs": 4},
    "quick": {"curve": (0, 1, 5, 20), "delays": (0, 1, 2, 3, 5, 10, 15, 20), "runs": 100,
              "steps": 600, "decay_delays": (0, 2, 5, 10, 20, 40), "decay_runs": 20,
              "decay_steps": 7000, "n_boot": 100, "literal_runs": 20},
    "full": {"curve": (0, 1, 5, 20), "delays": (0, 1, 2, 3, 4, 5, 6, 8, 10, 12, 15, 20),
             "runs": 1000, "steps": 600, "decay_delays": (0, 1, 2, 3, 5, 7, 10, 15, 20, 30, 40),
             "decay_runs": 1000, "decay_steps": 7000, "n_boot": 200, "literal_runs": 50},
}


def tasks(cfg) -> dict:
    out = {}
    for tau in sorted(set(cfg["delays"]) | set(cfg["curve"])):
        for s in range(cfg["runs"]):
            out[("kick", tau, s)] = Task.of(load_config(
                "sudden_turn", {"delay": tau, "seed": s, "steps": cfg["steps"]}))
    for tau in cfg["curve"]:
        for s in range(cfg["literal_runs"]):
            out[("literal", tau, s)] = Task.of(load_config(
                "sudden_turn", {"delay": tau, "seed": s, "steps": cfg["steps"],
                                "leader_front_factor": 2.0}))
    for tau in cfg["decay_delays"]:
        for s in range(cfg["decay_runs"]):
            out[("decay", tau, s)] = Task.of(load_config(
                "noise_decay", {"delay": tau, "seed": s, "steps": cfg["decay_steps"],
                                "record_every": 10}))
    return out


def compute(cfg, runs: dict) -> dict:
    taus = sorted(set(cfg["delays"]) | set(cfg["curve"]))
    kick = {tau: relaxation_analysis([runs[("kick", tau, s)] for s in range(cfg["runs"])], tau,
                                     n_boot=cfg["n_boot"]) for tau in taus}
    decay = {tau: decay_analysis([runs[("decay", tau, s)] for s in range(cfg["decay_runs"])],
                                 n_boot=cfg["n_boot"]) for tau in cfg["decay_delays"]}
    fits = {}
    for name in READINGS:
        y = [kick[t][f"t_R_{name}"] for t in cfg["delays"]]
        e = [kick[t][f"t_R_{name}_err"] for t in cfg["delays"]]
        fits[name] = _fit_line(cfg["delays"], y, e)
    literal = {tau: relaxation_analysis([runs[("literal", tau, s)]
                                         for s in range(cfg["literal_runs"])], tau, n_boot=0)
               for tau in cfg["curve"]}
    return {"kick": kick, "decay": decay, "fits": fits, "literal": literal,
            "delays": list(cfg["delays"]),
            "curve": list(cfg["curve"]), "decay_delays": list(cfg["decay_delays"])}


def claims(cfg, res) -> list:
    out = []
    kick, taus = res["kick"], res["delays"]
    dip = kick[taus[0]]["mean"][0]
    for name, (_, _, desc) in READINGS.items():
        a, b, be = res["fits"][name]
        vals = [kick[t][f"t_R_{name}"] for t in taus]
        errs = [kick[t][f"t_R_{name}_err"] for t in taus]
        t0, e0 = vals[0], errs[0]
        resid = [v - t0 - t for t, v in zip(taus, vals)]
        fine = [abs(r_) <= max(2 * math.hypot(e_ if math.isfinite(e_) else 0.0,
                                              e0 if math.isfinite(e0) else 0.0),
                               0.2 * (t0 + t)) for t, r_, e_ in zip(taus, resid, errs)]
        good = "agrees" if all(fine) else ("partly" if sum(fine) >= len(fine) / 2
                                           else "disagrees")
        note = f"reading '{name}': {desc}; weighted line fit over τ = {taus[0]}..{taus[-1]}"
        if name == "literal":
            note += (f". The run-averaged Φ starts at its minimum {fmt(dip, 4)} (the leader's own "
                     f"kick, 1 − Φ ≈ (1 − cos 1)/N) and Φ(∞) ≈ {fmt(kick[taus[0]]['plateau'], 4)}"
                     ": the 1 % band is crossed within the first step for every τ")
        out.append(Claim(
            "t_R(τ) = t_R(0) + τ (Fig. 3c).", "slope dt_R/dτ = 1",
            f"slope {pm(b, be)}; t_R: " + ", ".join(
                f"τ={t}: {pm(v, e_)}" for t, v, e_ in zip(taus, vals, errs))
            + "; t_R(τ) − t_R(0) − τ: " + ", ".join(
                f"τ={t}: {fmt(r_, 2)}" for t, r_ in zip(taus, resid) if t > 0),
            good, note + "; 'agrees' when every t_R(τ) − t_R(0) − τ is within 2 SE or 20 %",
            {"reading": name, "slope": b, "slope_err": be, "intercept": a, "delays": taus,
             "t_R": vals, "t_R_err": errs}))
    lit = res["literal"]
    out.append(Claim(
        "The kicked leader placed at r_L(0) = (L_F, 0).", "r_L(0) = (L_F, 0)",
        "literal (L_F, 0) = (6, 0): Φ at the end " + ", ".join(
            f"τ={t}: {fmt(lit[t]['mean'][-1], 4)}" for t in lit)
        + f" (its value right after the kick: {fmt(lit[min(lit)]['mean'][0], 4)}); with the "
        f"front rim: {fmt(res['kick'][min(lit)]['mean'][-1], 4)}",
        "reading",
        "literally the leader starts 3 R beyond the rim of the disc (diameter L_F = 6): it never "
        "interacts, Φ never recovers and t_R is undefined; rows 1-3 use the front rim (L_F/2, 0)",
        {"literal_final_phi": [lit[t]["mean"][-1] for t in lit]}))
    per = [(t, kick[t]["spike_period"], kick[t]["spike_strength"]) for t in taus if t >= 1]
    out.append(Claim(
        "Polarization spikes with period τ + 1 (Fig. 3a).", "τ + 1",
        ", ".join(f"τ={t}: {fmt(p)} (τ+1 = {t + 1})" for t, p, _ in per),
        verdict_bool([p == t + 1 for t, p, _ in per]),
        "dominant period of the run-averaged Φ(t) (autocorrelation of its increments); "
        f"τ = 0 has none (period {fmt(kick[taus[0]]['spike_period'])}, autocorrelation "
        f"{fmt(kick[taus[0]]['spike_strength'], 2)}). Single runs: period τ+1 in "
        + ", ".join(f"{fmt(100 * kick[t]['run_periods'][0], 2)} %" for t, _, _ in per)
        + " of the runs, τ+2 in " + ", ".join(f"{fmt(100 * kick[t]['run_periods'][1], 2)} %"
                                              for t, _, _ in per)
        + " (the average needs ≳ 40 runs to show τ+1)",
        {"delays": [t for t, _, _ in per], "period": [p for _, p, _ in per],
         "strength": [s for _, _, s in per]}))
    sp = [(t, kick[t]["spike_heights"]) for t in taus if t >= 1]
    first = [h[0] for _, h in sp]
    decays = [h[0] > h[1] > h[2] for _, h in sp if np.all(np.isfinite(h))]
    grows = all(first[i + 1] >= first[i] * (1 - 0.05) for i in range(len(first) - 1))
    out.append(Claim(
        "The spike amplitude increases with τ and decays with lab time t.",
        "grows with τ, decays in t",
        "drops Φ(k(τ+1)−1) − Φ(k(τ+1)), k = 1, 2, 3: " + "; ".join(
            f"τ={t}: " + ", ".join(fmt(x, 2) for x in h) for t, h in sp),
        verdict_bool([grows, all(decays) and bool(decays)]),
        "first spike vs τ " + ("non-decreasing" if grows else "not monotonic in τ")
        + "; successive spikes " + ("decay" if decays and all(decays) else "do not all decay"),
        {"heights": {t: h for t, h in sp}}))
    dec = res["decay"]
    dt = res["decay_delays"]
    v = np.array([dec[t]["decay_time"] for t in dt])
    e = np.array([dec[t]["decay_time_err"] for t in dt])
    k = int(np.nanargmax(v))
    interior = 0 < k < len(v) - 1
    out.append(Claim(
        "Under noise (η = 0.1) a delay increases the polarization decay time (Fig. 3b,d).",
        "t_R(τ) > t_R(0)",
        "decay time Φ = 1/e: " + ", ".join(f"τ={t}: {pm(a, b)}" for t, a, b in zip(dt, v, e)),
        verdict_bool([x > v[0] + 2 * math.hypot(y, e[0]) for x, y in zip(v[1:], e[1:])]),
        f"{cfg['decay_runs']} runs per τ, bootstrap errors",
        {"delays": dt, "decay_time": v, "decay_time_err": e}))
    out.append(Claim(
        "The decay time peaks at intermediate delays, then decreases to a finite asymptotic "
        "value (Fig. 3d).", "interior maximum",
        f"maximum {pm(v[k], e[k])} at τ = {dt[k]}; at τ = {dt[-1]}: {pm(v[-1], e[-1])}",
        "agrees" if interior and v[-1] < v[k] - 2 * math.hypot(e[k], e[-1]) else "disagrees",
        "whether the tail is 'asymptotic' needs longer delays than the figure shows",
        {"peak_delay": dt[k]}))
    fin = [dec[t]["final"] for t in dt]
    out.append(Claim(
        "Φ decays to the disordered value of the finite flock.", "(to 0 for N → ∞)",
        f"Φ at t = {int(dec[dt[0]]['t'][-1])}: " + ", ".join(
            f"τ={t}: {fmt(f, 2)}" for t, f in zip(dt, fin)),
        "info", f"1/√N = {fmt(1 / math.sqrt(30), 2)} for N = 30", {"final": fin}))
    return out


def plot(cfg, res, path) -> str:
    fig, axes = panels(2, 2, width=10, height=7)
    kick = res["kick"]
    tmax = min(120, int(kick[res["curve"][0]]["t"][-1]))
    for c, tau in zip(COLORS, res["curve"]):
        k = kick[tau]
        sel = k["t"] <= tmax
        axes[0].plot(k["t"][sel], k["mean"][sel], color=c, lw=1.1, label=f"τ = {tau}")
    axes[0].set_xlabel("t")
    axes[0].set_ylabel("Φ(t)")
    axes[0].set_title(f"kick φ = 1, mean of {cfg['runs']} runs", fontsize=9)
    axes[0].legend(fontsize=7)
    dec = res["decay"]
    for c, tau in zip(COLORS, res["decay_delays"]):
        axes[1].plot(dec[tau]["t"], dec[tau]["mean"], color=c, lw=1.0, label=f"τ = {tau}")
    axes[1].axhline(1 / math.e, color="0.5", ls=":", lw=1)
    axes[1].set_xlabel("t")
    axes[1].set_ylabel("Φ(t)")
    axes[1].set_title(f"noise η = 0.1, mean of {cfg['decay_runs']} runs", fontsize=9)
    axes[1].legend(fontsize=7, ncol=2)
    taus = np.array(res["delays"])
    for (name, _), c, m in zip(READINGS.items(), COLORS, "os^"):
        y = np.array([kick[t][f"t_R_{name}"] for t in taus])
        e = np.array([kick[t][f"t_R_{name}_err"] for t in taus])
        axes[2].errorbar(taus, y, e, fmt=m, ms=4, color=c, capsize=2, label=name)
        axes[2].plot(taus, y[0] + taus, "-", color=c, lw=0.8)
    axes[2].set_yscale("symlog", linthresh=1)
    axes[2].set_xlabel("τ")
    axes[2].set_ylabel("t_R")
    axes[2].set_title("relaxation time (lines: t_R(0) + τ)", fontsize=9)
    axes[2].legend(fontsize=7)
    dt = res["decay_delays"]
    axes[3].errorbar(dt, [dec[t]["decay_time"] for t in dt],
                     [dec[t]["decay_time_err"] for t in dt], fmt="o-", ms=4, capsize=2)
    axes[3].set_xlabel("τ")
    axes[3].set_ylabel("decay time (Φ = 1/e)")
    axes[3].set_title("decay time vs delay", fontsize=9)
    label_panels(axes)
    return save(fig, path)


FIGURE = register(FigureDef(
    "polarizationvarytau", "Fig. 3, Sec. IV",
    "Relaxation of Φ after a kick (a, c) and its decay under noise (b, d)",
    SIZES, tasks, compute, claims, plot,
    ("t_R under three readings of Φ(t_R) = 0.99 Φ(∞) (table rows 1-3);",
     "the kick rotates the leader's heading of step 0 (Φ(0) < 1); decay time is the first "
     "crossing of Φ = 1/e by the run average, interpolated (Φ recorded every 10 steps).")))
