"""Study 6: when does t_R(τ) = t_R(0) + τ hold? (Sec. IV, Fig. 3c.)

The sudden-turn setup of Fig. 3 (``sudden_turn``: N = 30, L_F = 6, v0 = 0.5, η = 0, the leader
kicked by φ = 1 at t = 0, then free) for a range of τ, under two history conventions for t < 0
(:mod:`.history`: straight motion — the engine's — and the flock frozen at its t = 0 state). For
each, t_R of the run-averaged Φ(t) is read under the recovery-threshold family "fraction f of the
dip Φ(∞) − Φ_min recovered" (f = 0.5 … 0.99; first crossing and 'stays recovered') and under the
three readings REPRODUCTION.md uses; the slope dt_R/dτ of a weighted line fit ± its error says
whether the law holds. Runs only on the paper's model: it needs no variant.
"""
from __future__ import annotations

import math

import numpy as np

from ...params import load_config
from ..claims import Claim, fmt, pm
from ..ensemble import READINGS, polarization_curve, relaxation_analysis
from ..plotting import COLORS, label_panels, panels, save
from .registry import StudyDef, _register
from .history import HISTORIES, history_task
from .reductions import FRACTIONS, delay_slope, law_holds, recovery_ensemble

SIZES = {
    "smoke": {"delays": (0, 2, 4, 6), "runs": 8, "steps": 150, "n_boot": 20,
              "fractions": FRACTIONS},
    "quick": {"delays": (0, 1, 2, 3, 5, 8, 10, 15, 20), "runs": 100, "steps": 600,
              "n_boot": 100, "fractions": FRACTIONS},
    "full": {"delays": (0, 1, 2, 3, 4, 5, 6, 8, 10, 12, 15, 20), "runs": 1000, "steps": 600,
             "n_boot": 200, "fractions": FRACTIONS},
}
RULES = {"first": "first crossing", "settle": "stays recovered"}
TOLERANCE = 0.1          # |slope − 1| ≤ max(2 SE, 0.1): the law holds
RESOLVED = 0.1           # a failure counts only where the slope's SE ≤ 0.1

EXPECTATION = ("“This increases the relaxation time t_R of the polarization by the delay time τ, "
               "i.e., t_R(τ) = t_R(0) + τ. This ansatz is verified in Fig. 3c” — with t_R "
               "“defined as the time when the polarization reaches 99% of its plateau value, "
               "i.e., Φ(t_R) = 0.99 Φ(∞)”")


def tasks(cfg) -> dict:
    out = {}
    for hist in HISTORIES:
        for tau in cfg["delays"]:
            for s in range(cfg["runs"]):
                out[(hist, tau, s)] = history_task(load_config(
                    "sudden_turn", {"delay": tau, "seed": s, "steps": cfg["steps"]}), hist)
    return out


def _phi_runs(cfg, runs, hist, tau):
    summ = [runs[(hist, tau, s)] for s in range(cfg["runs"])]
    curve = polarization_curve(summ)
    start = int(np.asarray(summ[0]["start"]))
    keep = curve["steps"] >= start
    return summ, (curve["steps"][keep] - start).astype(float), curve["runs"][:, keep]


def compute(cfg, runs) -> dict:
    taus = list(cfg["delays"])
    out = {"delays": taus, "fractions": list(cfg["fractions"]), "histories": list(HISTORIES)}
    for hist in HISTORIES:
        phi, readings, t = {}, {}, None
        for tau in taus:
            summ, t, phi[tau] = _phi_runs(cfg, runs, hist, tau)
            readings[tau] = relaxation_analysis(summ, tau, n_boot=cfg["n_boot"])
        fam = {rule: recovery_ensemble(t, phi, taus, cfg["fractions"], rule=rule,
                                       n_boot=cfg["n_boot"]) for rule in RULES}
        fits = {}
        for name in READINGS:
            f = delay_slope(taus, [readings[x][f"t_R_{name}"] for x in taus],
                            [readings[x][f"t_R_{name}_err"] for x in taus])
            fits[name] = {"slope": f.slope, "slope_err": f.error, "intercept": f.intercept,
                          "t_R": [readings[x][f"t_R_{name}"] for x in taus],
                          "t_R_err": [readings[x][f"t_R_{name}_err"] for x in taus]}
        out[hist] = {"family": fam, "readings": fits, "t": t, "runs": phi,
                     "mean": {tau: phi[tau].mean(axis=0) for tau in taus}}
    # the delayed connectivity n_ij(t − τ) compares delayed positions with each other, so a
    # history that is a common translation of the frozen one (straight motion of an aligned
    # flock) gives the same run bit for bit: record whether that happened
    out["identical"] = all(np.array_equal(out["straight"]["runs"][tau],
                                          out["frozen"]["runs"][tau]) for tau in taus)
    for hist in HISTORIES:
        del out[hist]["runs"]
    return out


def _verdict(slopes, errs) -> str:
    """The criterion of rows 1-4, fixed before the runs (see CRITERION)."""
    holds = [law_holds(s, e, TOLERANCE) for s, e in zip(slopes, errs)]
    resolved = [math.isfinite(s) and math.isfinite(e) and e <= RESOLVED
                for s, e in zip(slopes, errs)]
    if all(holds) and all(resolved):
        return "supported"
    return ("not supported" if any(not h and r for h, r in zip(holds, resolved))
            else "inconclusive")


CRITERION = (f"supported if the fitted slope dt_R/dτ is compatible with 1, |slope − 1| ≤ "
             f"max(2 SE, {TOLERANCE}), and resolved, SE ≤ {RESOLVED}, for every threshold f of "
             f"the family; not supported if it is incompatible for at least one f whose slope "
             f"SE ≤ {RESOLVED}; inconclusive otherwise")


def claims(cfg, res) -> list:
    out = []
    fr = res["fractions"]
    taus = res["delays"]
    for hist in res["histories"]:
        for rule, desc in RULES.items():
            fam = res[hist]["family"][rule]
            s, e = fam["slope"], fam["slope_err"]
            held = [f for f, h in zip(fr, fam["holds"]) if h]
            out.append(Claim(
                f"Does t_R(τ) = t_R(0) + τ hold for every recovery threshold f ∈ "
                f"[{fr[0]}, {fr[-1]}] (history: {hist}; t_R = {desc})?",
                "slope dt_R/dτ = 1 for the paper's t_R",
                "slope dt_R/dτ: " + ", ".join(f"f={f}: {pm(a, b)}" for f, a, b in zip(fr, s, e)),
                _verdict(s, e),
                f"holds for f ∈ {{{', '.join(str(f) for f in held) or '—'}}}; history: "
                f"{HISTORIES[hist]}; weighted line fit over τ = {taus[0]}..{taus[-1]}, "
                f"{cfg['runs']} runs per τ, bootstrap errors of t_R",
                {"history": hist, "rule": rule, "fractions": fr, "slope": s, "slope_err": e,
                 "holds": fam["holds"]}, CRITERION))
    for hist in res["histories"]:
        rd = res[hist]["readings"]
        s = [rd[n]["slope"] for n in READINGS]
        e = [rd[n]["slope_err"] for n in READINGS]
        out.append(Claim(
            f"Does the law hold under the three readings of REPRODUCTION.md (history: {hist})?",
            "slope 1 under Φ(t_R) = 0.99 Φ(∞)",
            ", ".join(f"{n}: slope {pm(a, b)}" for n, a, b in zip(READINGS, s, e)),
            _verdict(s, e),
            "readings: " + "; ".join(f"{n} = {d}" for n, (_, _, d) in READINGS.items())
            + f". Holds for: {', '.join(n for n, a, b in zip(READINGS, s, e) if law_holds(a, b)) or '—'}",
            {"history": hist, "readings": list(READINGS), "slope": s, "slope_err": e},
            CRITERION.replace("every threshold f of the family", "each reading")
                     .replace("at least one f", "at least one reading")))
    a, b = (res[h]["family"]["first"] for h in res["histories"])
    d = a["slope"] - b["slope"]
    de = np.hypot(a["slope_err"], b["slope_err"])
    same = [abs(x) <= max(2 * y, TOLERANCE) if math.isfinite(x) else False for x, y in zip(d, de)]
    resolved = [(not ok) and math.isfinite(y) and y <= RESOLVED for ok, y in zip(same, de)]
    out.append(Claim(
        "Is the slope dt_R/dτ independent of the history convention for t < 0?",
        "the paper states no convention (Sec. III: straight motion is this package's reading)",
        "slope(straight) − slope(frozen), first crossing: " + ", ".join(
            f"f={f}: {pm(x, y)}" for f, x, y in zip(fr, d, de)),
        "supported" if res["identical"] or (all(same) and all(np.isfinite(de) & (de <= RESOLVED)))
        else ("not supported" if any(resolved) else "inconclusive"),
        "differences of the fitted slopes, errors added in quadrature. "
        + ("The two histories gave bit-identical Φ(t) in every run: n_ij(t − τ) compares the "
           "delayed positions with each other, and straight motion of the aligned flock is a "
           "common translation of the frozen history, so for this setup the convention cannot "
           "matter (it would for random initial headings)" if res["identical"] else
           "the two histories gave different runs"),
        {"fractions": fr, "difference": d, "difference_err": de},
        f"supported if the two histories give bit-identical runs, or |Δslope| ≤ max(2 SE, "
        f"{TOLERANCE}) with SE ≤ {RESOLVED} for every f; "
        "not supported if it "
        f"exceeds that for an f with SE ≤ {RESOLVED}; inconclusive otherwise"))
    low = res["straight"]["family"]["first"]["t_R"][:, 0]
    both = {(h, r): [f for f, ok in zip(fr, res[h]["family"][r]["holds"]) if ok]
            for h in res["histories"] for r in RULES}
    out.append(Claim(
        "For which readings does the paper's law hold?", "all (the paper names one reading)",
        "; ".join(f"{h}/{r}: f ∈ {{{', '.join(str(f) for f in v) or '—'}}}"
                  for (h, r), v in both.items()),
        "info", "summary of rows 1-4 (|slope − 1| ≤ max(2 SE, 0.1)). The first "
        f"{fr[0]:g} of the dip is recovered at t_R = "
        f"{fmt(np.nanmin(low))}…{fmt(np.nanmax(low))} for every τ (straight history, first "
        "crossing): the kicked leader's own re-alignment with its (delayed) neighbours, which "
        "does not wait for the delay", {"holds": both, "t_R_lowest_f": low}))
    return out


def plot(cfg, res, path) -> str:
    fig, axes = panels(1, 3, width=13, height=3.8)
    fr = np.array(res["fractions"])
    taus = np.array(res["delays"])
    k = 0
    for hist, m in zip(res["histories"], "os"):
        for rule, ls in zip(RULES, ("-", ":")):
            fam = res[hist]["family"][rule]
            axes[0].errorbar(fr, fam["slope"], fam["slope_err"], fmt=m + ls, ms=4, capsize=2,
                             color=COLORS[k], label=f"{hist}, {rule}")
            k += 1
    axes[0].axhline(1.0, color="0.4", lw=0.8)
    axes[0].set_xlabel("recovery threshold f")
    axes[0].set_ylabel("slope dt_R/dτ")
    axes[0].set_title("t_R(τ) = t_R(0) + τ ⇔ slope 1", fontsize=9)
    axes[0].legend(fontsize=7)
    pick = [i for i, f in enumerate(fr) if f in (0.5, 0.9, 0.99)]
    for hist, m in zip(res["histories"], "os"):
        fam = res[hist]["family"]["first"]
        for c, j in zip(COLORS, pick):
            y, e = fam["t_R"][:, j], fam["t_R_err"][:, j]
            axes[1].errorbar(taus, y, e, fmt=m, ms=3.5, capsize=2, color=c,
                             mfc="none" if hist == "frozen" else c,
                             label=f"{hist}, f={fr[j]}")
            axes[1].plot(taus, y[0] + taus, "-", lw=0.6, color=c)
    axes[1].set_xlabel("τ")
    axes[1].set_ylabel("t_R (first crossing)")
    axes[1].set_title("t_R(τ) (lines: t_R(0) + τ; open: frozen)", fontsize=9)
    axes[1].legend(fontsize=6, ncol=2, loc="center left")
    tau = taus[len(taus) // 2]
    for hist, c in zip(res["histories"], COLORS):
        t = res[hist]["t"]
        sel = t <= min(t[-1], 6 * (tau + 1) + 20)
        axes[2].plot(t[sel], res[hist]["mean"][tau][sel], color=c, lw=1.0, label=hist)
    axes[2].set_xlabel("t")
    axes[2].set_ylabel("Φ(t)")
    axes[2].set_title(f"τ = {tau}, mean of {cfg['runs']} runs", fontsize=9)
    axes[2].legend(fontsize=7)
    label_panels(axes)
    return save(fig, path)


STUDY = _register(StudyDef(
    "recovery_law", 6,
    "When does t_R(τ) = t_R(0) + τ hold? The law against the recovery threshold and the history "
    "convention", "Sec. IV, Fig. 3c", EXPECTATION, SIZES, tasks, compute, claims, plot, (),
    "Sudden-turn setup of Fig. 3 (N = 30, L_F = 6, v0 = 0.5, η = 0, kick φ = 1); t_R of the "
    "run-averaged Φ(t) for each τ under the threshold family 'fraction f of the dip recovered' "
    "(first crossing and stays-recovered) and the readings of REPRODUCTION.md, with bootstrap "
    "errors over runs; slope dt_R/dτ from a weighted line fit (error scaled by the residuals); "
    "histories for t < 0: straight motion (the engine's) and the flock frozen at t = 0.",
    ("history 'frozen': the delay ring is filled with the t = 0 state before the kick",)))
