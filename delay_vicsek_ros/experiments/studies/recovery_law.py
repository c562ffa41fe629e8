"""Study 6: when does t_R(τ) = t_R(0) + τ hold? (Sec. IV, Fig. 3c.)

The sudden-turn setup of Fig. 3 (``sudden_turn``: N = 30, L_F = 6, v0 = 0.5, η = 0, the leader
kicked by φ = 1 at t = 0, then free) for a range of τ. The main reading is the integrated
relaxation time T_int = Σ_t (Φ(∞) − Φ(t)) / (Φ(∞) − Φ_min) of the run-averaged Φ
(``reductions.integrated_relaxation``), which shifts by exactly τ under the paper's ansatz;
beside it the three readings of REPRODUCTION.md and the recovery-threshold family "fraction f of
the dip recovered" (f = 0.7 … 0.99; first crossing and 'stays recovered'). Each slope dt_R/dτ
of a weighted line fit comes with its 95 % interval (Student t). The history convention for
t < 0 is the engine's straight motion: for this aligned start the frozen flock
(:mod:`.history`) gives bit-identical runs (the delayed connectivity compares delayed positions
with each other, and straight motion of an aligned flock is a common translation;
``tests/test_explore.py``), so it is not run. Runs only on the paper's model.
"""
from __future__ import annotations

import math

import numpy as np

from ...params import load_config
from ..claims import Claim, fmt, pm
from ..ensemble import READINGS, polarization_curve, relaxation_analysis
from ..plotting import COLORS, label_panels, panels, save
from ..tasks import Task
from .registry import StudyDef, register
from .reductions import (FRACTIONS, REVISED, delay_slope, integrated_ensemble,
                         recovery_ensemble,
                         slope_interval)

SIZES = {
    "smoke": {"delays": (0, 2, 4, 6), "runs": 8, "steps": 150, "n_boot": 20,
              "fractions": FRACTIONS},
    "quick": {"delays": (0, 1, 2, 3, 5, 8, 10, 15, 20), "runs": 100, "steps": 600,
              "n_boot": 100, "fractions": FRACTIONS},
    "full": {"delays": (0, 1, 2, 3, 4, 5, 6, 8, 10, 12, 15, 20), "runs": 1000, "steps": 600,
             "n_boot": 200, "fractions": FRACTIONS},
}
CRITERIA = {"first": "first crossing", "settle": "stays recovered"}
LEVEL = 0.95             # the slope's confidence interval
MARGIN = 0.1             # equivalence margin: |slope − 1| ≤ 0.1 counts as the law

EXPECTATION = ("“This increases the relaxation time t_R of the polarization by the delay time τ, "
               "i.e., t_R(τ) = t_R(0) + τ. This ansatz is verified in Fig. 3c” — with t_R "
               "“defined as the time when the polarization reaches 99% of its plateau value, "
               "i.e., Φ(t_R) = 0.99 Φ(∞)”")
MAIN = "integrated"
MAIN_TEXT = "T_int = Σ_t (Φ(∞) − Φ(t)) / (Φ(∞) − Φ_min), the integrated relaxation time"


def tasks(cfg) -> dict:
    return {(tau, s): Task.of(load_config("sudden_turn", {"delay": tau, "seed": s,
                                                          "steps": cfg["steps"]}))
            for tau in cfg["delays"] for s in range(cfg["runs"])}


def _phi_runs(cfg, runs, tau):
    summ = [runs[(tau, s)] for s in range(cfg["runs"])]
    curve = polarization_curve(summ)
    start = int(np.asarray(summ[0]["start"]))
    keep = curve["steps"] >= start
    return summ, (curve["steps"][keep] - start).astype(float), curve["runs"][:, keep]


def _fit(taus, values, errors) -> dict:
    f = delay_slope(taus, values, errors)
    lo, hi = slope_interval(f, LEVEL)
    return {"slope": f.slope, "slope_err": f.error, "intercept": f.intercept, "low": lo,
            "high": hi, "t_R": list(values), "t_R_err": list(errors)}


def compute(cfg, runs) -> dict:
    taus = list(cfg["delays"])
    phi, readings, integ, t = {}, {}, {}, None
    for tau in taus:
        summ, t, phi[tau] = _phi_runs(cfg, runs, tau)
        readings[tau] = relaxation_analysis(summ, tau, n_boot=cfg["n_boot"])
        integ[tau] = integrated_ensemble(t, phi[tau], cfg["n_boot"])
    fits = {MAIN: _fit(taus, [integ[x][0] for x in taus], [integ[x][1] for x in taus])}
    for name in READINGS:
        fits[name] = _fit(taus, [readings[x][f"t_R_{name}"] for x in taus],
                          [readings[x][f"t_R_{name}_err"] for x in taus])
    fam = {}
    for rule in CRITERIA:
        e = recovery_ensemble(t, phi, taus, cfg["fractions"], rule=rule, n_boot=cfg["n_boot"])
        fam[rule] = {f"f={f}": _fit(taus, e["t_R"][:, j], e["t_R_err"][:, j])
                     for j, f in enumerate(cfg["fractions"])}
    return {"delays": taus, "fractions": list(cfg["fractions"]), "readings": fits,
            "family": fam, "t": t, "mean": {tau: phi[tau].mean(axis=0) for tau in taus}}


def verdict(fit: dict) -> str:
    """The criterion of the slope rows, fixed before the runs (see CRITERION): an equivalence
    test of the slope against 1 with margin MARGIN."""
    lo, hi = fit["low"], fit["high"]
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return "inconclusive"
    if 1.0 - MARGIN <= lo and hi <= 1.0 + MARGIN:
        return "supported"
    if hi < 1.0 - MARGIN or lo > 1.0 + MARGIN:
        return "not supported"
    return "inconclusive"


CRITERION = (f"equivalence test of the fitted slope dt_R/dτ against 1 with margin {MARGIN}: its "
             f"{int(LEVEL * 100)} % confidence interval (weighted line fit over τ, Student t "
             "with n − 2 dof, error scaled by the residuals) inside [1 − "
             f"{MARGIN}, 1 + {MARGIN}]: supported; entirely outside it: not supported; "
             "otherwise inconclusive. Effect: slope − 1 with that interval") + REVISED


def _interval(fit: dict) -> str:
    return (f"slope {pm(fit['slope'], fit['slope_err'])}, {int(LEVEL * 100)} % interval "
            f"[{fmt(fit['low'])}, {fmt(fit['high'])}], slope − 1 = {fmt(fit['slope'] - 1.0, 2)}")


def claims(cfg, res) -> list:
    taus = res["delays"]
    rd = res["readings"]
    note = (f"weighted line fit over τ = {taus[0]}..{taus[-1]} ({len(taus)} delays), "
            f"{cfg['runs']} runs per τ, bootstrap errors of t_R; history: straight motion "
            "(the frozen flock gives bit-identical runs for this aligned start)")
    m = rd[MAIN]
    out = [Claim(
        "Does the integrated relaxation time shift by τ, T_int(τ) = T_int(0) + τ?",
        "slope dT_int/dτ = 1 (the ansatz Φ_τ(t) = Φ_0(t − τ) shifts T_int by exactly τ)",
        _interval(m) + "; T_int(τ) − τ: " + ", ".join(
            f"τ={x}: {pm(v - x, e)}" for x, v, e in zip(taus, m["t_R"], m["t_R_err"])),
        verdict(m), f"main reading: {MAIN_TEXT}; " + note, {"fit": m}, CRITERION)]
    for name, (_, _, desc) in READINGS.items():
        f = rd[name]
        out.append(Claim(
            f"Does t_R(τ) = t_R(0) + τ hold under the reading '{name}' of REPRODUCTION.md?",
            "slope 1 under Φ(t_R) = 0.99 Φ(∞)", _interval(f), verdict(f),
            f"{name} = {desc}; " + note, {"reading": name, "fit": f}, CRITERION))
    for rule, desc in CRITERIA.items():
        fam = res["family"][rule]
        out.append(Claim(
            f"The slope against the recovery threshold f (t_R = {desc})",
            "(the paper names f = 0.99 of Φ(∞))",
            "; ".join(f"{k}: {_interval(v)}" for k, v in fam.items()), "info",
            f"fraction f of the dip Φ(∞) − Φ_min recovered; {note}", {"rule": rule,
                                                                       "family": fam}))
    return out


def plot(cfg, res, path) -> str:
    fig, axes = panels(1, 3, width=13, height=3.8)
    fr = np.array(res["fractions"])
    taus = np.array(res["delays"])
    for k, rule in enumerate(CRITERIA):
        fam = res["family"][rule]
        y = np.array([fam[f"f={f}"]["slope"] for f in fr])
        lo = np.array([fam[f"f={f}"]["low"] for f in fr])
        hi = np.array([fam[f"f={f}"]["high"] for f in fr])
        axes[0].errorbar(fr, y, [y - lo, hi - y], fmt="o-" if k == 0 else "s:", ms=4,
                         capsize=2, color=COLORS[k], label=f"threshold f, {rule}")
    m = res["readings"][MAIN]
    axes[0].errorbar([1.0], [m["slope"]], [[m["slope"] - m["low"]], [m["high"] - m["slope"]]],
                     fmt="D", ms=6, capsize=3, color=COLORS[2], label="T_int (main)")
    axes[0].axhline(1.0, color="0.4", lw=0.8)
    axes[0].set_xlabel("recovery threshold f")
    axes[0].set_ylabel(f"slope dt_R/dτ ({int(LEVEL * 100)} % interval)")
    axes[0].set_title("t_R(τ) = t_R(0) + τ ⇔ slope 1", fontsize=9)
    axes[0].legend(fontsize=7)
    y, e = np.array(m["t_R"]), np.array(m["t_R_err"])
    axes[1].errorbar(taus, y, e, fmt="D", ms=3.5, capsize=2, color=COLORS[2], label="T_int")
    axes[1].plot(taus, y[0] + taus, "-", lw=0.6, color=COLORS[2])
    for c, f in zip(COLORS, (0.9, 0.99)):
        fit = res["family"]["first"].get(f"f={f}")
        if fit is None:
            continue
        y = np.array(fit["t_R"])
        axes[1].errorbar(taus, y, fit["t_R_err"], fmt="o", ms=3.5, capsize=2, color=c,
                         label=f"f={f}, first")
        axes[1].plot(taus, y[0] + taus, "-", lw=0.6, color=c)
    axes[1].set_xlabel("τ")
    axes[1].set_ylabel("t_R")
    axes[1].set_title("t_R(τ) (lines: t_R(0) + τ)", fontsize=9)
    axes[1].legend(fontsize=6)
    tau = taus[len(taus) // 2]
    t = res["t"]
    sel = t <= min(t[-1], 6 * (tau + 1) + 20)
    axes[2].plot(t[sel], res["mean"][tau][sel], color=COLORS[0], lw=1.0)
    axes[2].set_xlabel("t")
    axes[2].set_ylabel("Φ(t)")
    axes[2].set_title(f"τ = {tau}, mean of {cfg['runs']} runs", fontsize=9)
    label_panels(axes)
    return save(fig, path)


STUDY = register(StudyDef(
    "recovery_law", 6,
    "When does t_R(τ) = t_R(0) + τ hold? The law against the reading of t_R", "Sec. IV, Fig. 3c",
    EXPECTATION, SIZES, tasks, compute, claims, plot,
    "Sudden-turn setup of Fig. 3 (N = 30, L_F = 6, v0 = 0.5, η = 0, kick φ = 1). Main reading: "
    "the integrated relaxation time T_int = Σ_t (Φ(∞) − Φ(t)) / (Φ(∞) − Φ_min) of the "
    "run-averaged Φ, which shifts by exactly τ under the paper's ansatz Φ_τ(t) = Φ_0(t − τ); "
    "beside it the readings of REPRODUCTION.md and the threshold family 'fraction f of the dip "
    "recovered' (f = 0.7 … 0.99, first crossing and stays-recovered; f = 0.5 is left out, the "
    "kicked leader alone recovers half the dip in one step). Bootstrap errors over runs; slope "
    "dt_R/dτ from a weighted line fit with its 95 % interval (Student t, error scaled by the "
    "residuals). History for t < 0: straight motion; the frozen flock gives bit-identical runs "
    "for this aligned start (tested), so it is not run."))
