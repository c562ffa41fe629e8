"""Study 4: topological versus metric signal spreading (Sec. II).

The Figs. 5-7 setup (``signal_propagation``: N = 10³ in a disc of diameter L_F = 20, η = 0, the
central leader turned by φ = 0.1 at t = 0 and held) for several v0 and τ, with metric neighbours
(|r_ij| < R, the paper) and with the k = 7 nearest neighbours. The dispersion relation ⟨d⟩ vs ⟨T⟩
of each ensemble is fitted as the Dispersion figure does (``ensemble.signal_ensemble``: slope in
R/step and exponent β of ⟨d⟩ ∝ ⟨T⟩^β on 2 R ≤ ⟨d⟩_nn ≤ 8 R, bootstrap errors). The metric runs are
the Dispersion figure's own (same seeds: shared through the cache).
"""
from __future__ import annotations

import math

import numpy as np

from ..claims import Claim, fmt, pm
from ..ensemble import signal_ensemble
from ..figures.signal import SMOKE_STEPS, STEPS, _params
from ..plotting import COLORS, label_panels, panels, save
from ..tasks import Task
from .registry import StudyDef, _register
from .variants import TOPOLOGICAL_KEYS, topological

SIZES = {
    "smoke": {"n": 300, "flock_diameter": 11.0, "runs": 3, "steps": SMOKE_STEPS,
              "fit_d": (1.5, 4.5), "n_boot": 0, "delays": (0, 5), "speeds": (0.5,), "k": 7},
    "quick": {"n": 1000, "flock_diameter": 20.0, "runs": 6, "steps": STEPS, "fit_d": (2.0, 8.0),
              "n_boot": 20, "delays": (0, 1, 5), "speeds": (0.0, 0.5), "k": 7},
    "full": {"n": 1000, "flock_diameter": 20.0, "runs": 100, "steps": STEPS,
             "fit_d": (2.0, 8.0), "n_boot": 30, "delays": (0, 1, 5, 20),
             "speeds": (0.0, 0.1, 0.5), "k": 7},
}
NEIGHBOURS = ("metric", "topological")
TOL = 0.15

EXPECTATION = ("“In the VM with topological interactions, which seems more appropriate for "
               "natural bird flocks, we expect qualitatively similar results for information "
               "spreading as described below”")


def tasks(cfg) -> dict:
    out = {}
    for v0 in cfg["speeds"]:
        for tau in cfg["delays"]:
            for s in range(cfg["runs"]):
                p = _params(cfg, v0, tau, s)
                out[("metric", v0, tau, s)] = Task.of(p)
                out[("topological", v0, tau, s)] = Task.of(p.replace(**topological(cfg["k"])))
    return out


def compute(cfg, runs) -> dict:
    out = {"speeds": list(cfg["speeds"]), "delays": list(cfg["delays"]), "fits": {},
           "curves": {}}
    for nb in NEIGHBOURS:
        for v0 in cfg["speeds"]:
            for tau in cfg["delays"]:
                ens = signal_ensemble([runs[(nb, v0, tau, s)] for s in range(cfg["runs"])],
                                      fit_d=tuple(cfg["fit_d"]), n_boot=cfg["n_boot"])
                d = ens["dispersion"]["total"]
                out["fits"][(nb, v0, tau)] = {k: d[k] for k in ("slope", "slope_err",
                                                                "exponent", "exponent_err")}
                out["curves"][(nb, v0, tau)] = (d["times"], d["distances"])
    return out


CRITERION = (f"supported if β(topological) is within max(2 SE, {TOL}) of β(metric), with a "
             f"combined SE ≤ {TOL / 2}, for every (v0, τ) and the change of β from the smallest to the largest τ has the same sign "
             f"for both at every v0; not supported if some β differs by more than that with a "
             f"combined SE ≤ {TOL / 2} or a trend has the opposite sign beyond 2 SE; "
             "inconclusive otherwise")


def _same_beta(a, b) -> tuple[bool, bool]:
    d = a["exponent"] - b["exponent"]
    e = math.hypot(a["exponent_err"], b["exponent_err"])
    e0 = e if math.isfinite(e) else 0.0
    ok = math.isfinite(d) and abs(d) <= max(2 * e0, TOL)
    return ok, (not ok) and math.isfinite(e) and e <= TOL / 2


def claims(cfg, res) -> list:
    f = res["fits"]
    keys = [(v, t) for v in res["speeds"] for t in res["delays"]]
    same = [_same_beta(f[("topological", v, t)], f[("metric", v, t)]) for v, t in keys]
    trend_ok, trend_bad = [], []
    t0, t1 = res["delays"][0], res["delays"][-1]
    for v in res["speeds"]:
        dm = f[("metric", v, t1)]["exponent"] - f[("metric", v, t0)]["exponent"]
        dt = f[("topological", v, t1)]["exponent"] - f[("topological", v, t0)]["exponent"]
        em = math.hypot(f[("metric", v, t1)]["exponent_err"], f[("metric", v, t0)]["exponent_err"])
        et = math.hypot(f[("topological", v, t1)]["exponent_err"],
                        f[("topological", v, t0)]["exponent_err"])
        trend_ok.append(np.sign(dm) == np.sign(dt))
        trend_bad.append(np.sign(dm) != np.sign(dt) and abs(dm) > 2 * em and abs(dt) > 2 * et)
    sharp = all(math.hypot(f[("topological", v, t)]["exponent_err"],
                           f[("metric", v, t)]["exponent_err"]) <= TOL / 2 for v, t in keys)
    good = all(s for s, _ in same) and all(trend_ok) and sharp
    bad = any(r for _, r in same) or any(trend_bad)
    out = [Claim(
        f"Does signal spreading with k = {cfg['k']} nearest neighbours give the metric model's "
        "dispersion exponent β and its trends in τ and v0?", "“qualitatively similar results”",
        "β metric / topological: " + "; ".join(
            f"v0={v:g}, τ={t}: {pm(f[('metric', v, t)]['exponent'], f[('metric', v, t)]['exponent_err'])}"
            f" / {pm(f[('topological', v, t)]['exponent'], f[('topological', v, t)]['exponent_err'])}"
            for v, t in keys),
        "supported" if good else ("not supported" if bad else "inconclusive"),
        f"fits on {cfg['fit_d'][0]} R ≤ ⟨d⟩_nn ≤ {cfg['fit_d'][1]} R, {cfg['runs']} runs, "
        "bootstrap errors", {"fits": {f"{nb},{v:g},{t}": x for (nb, v, t), x in f.items()}},
        CRITERION)]
    out.append(Claim(
        "Dispersion slope (signal speed, R/step), metric / topological",
        "(Fig. 7: grows with τ and v0 for the metric model)",
        "; ".join(f"v0={v:g}, τ={t}: {pm(f[('metric', v, t)]['slope'], f[('metric', v, t)]['slope_err'])}"
                  f" / {pm(f[('topological', v, t)]['slope'], f[('topological', v, t)]['slope_err'])}"
                  for v, t in keys), "info", "same fit window", {}))
    return out


def plot(cfg, res, path) -> str:
    speeds = res["speeds"]
    fig, axes = panels(1, len(speeds) + 1, width=4.3 * (len(speeds) + 1), height=3.6)
    for ax, v in zip(axes, speeds):
        for c, t in zip(COLORS, res["delays"]):
            for nb, ls in zip(NEIGHBOURS, ("-", "--")):
                tt, dd = res["curves"][(nb, v, t)]
                ax.plot(tt, dd, ls, color=c, lw=1.0, label=f"τ={t}, {nb}")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("⟨T⟩_nn")
        ax.set_ylabel("⟨d⟩_nn")
        ax.set_title(f"v0 = {v:g} (dashed: k = {cfg['k']} nearest)", fontsize=9)
        ax.legend(fontsize=6)
    ax = axes[-1]
    for c, v in zip(COLORS, speeds):
        for nb, m in zip(NEIGHBOURS, "os"):
            y = [res["fits"][(nb, v, t)]["exponent"] for t in res["delays"]]
            e = [res["fits"][(nb, v, t)]["exponent_err"] for t in res["delays"]]
            ax.errorbar(res["delays"], y, e, fmt=m + "-", ms=4, capsize=2, color=c,
                        mfc="none" if nb == "topological" else c, label=f"v0={v:g}, {nb}")
    ax.set_xlabel("τ")
    ax.set_ylabel("β")
    ax.legend(fontsize=6)
    label_panels(axes)
    return save(fig, path)


STUDY = _register(StudyDef(
    "topological", 4, "Topological versus metric signal spreading", "Sec. II", EXPECTATION,
    SIZES, tasks, compute, claims, plot, TOPOLOGICAL_KEYS,
    "Figs. 5-7 setup (N = 10³, L_F = 20, η = 0, central leader turned by φ = 0.1 and held) with "
    "metric neighbours and with the k = 7 nearest; dispersion exponent β and slope of ⟨d⟩ vs ⟨T⟩ "
    "fitted on 2 R ≤ ⟨d⟩_nn ≤ 8 R as the Dispersion figure does, bootstrap errors over runs."))
