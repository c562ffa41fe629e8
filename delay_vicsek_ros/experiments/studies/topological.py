"""Study 4: topological versus metric signal spreading (Sec. II).

The Figs. 5-7 setup (``signal_propagation``: N = 10³ in a disc of diameter L_F = 20, η = 0, the
central leader turned by φ = 0.1 at t = 0 and held) for several v0 and τ, with metric neighbours
(|r_ij| < R, the paper) and with the k = 7 nearest neighbours. The dispersion relation ⟨d⟩ vs ⟨T⟩
of each ensemble is fitted as the Dispersion figure does (``ensemble.signal_ensemble``: slope in
R/step and exponent β of ⟨d⟩ ∝ ⟨T⟩^β on 2 R ≤ ⟨d⟩_nn ≤ 8 R, bootstrap errors). The metric runs are
the Dispersion figure's own (same seeds: shared through the cache). Beside k = 7: k matched to
the metric flock's mean neighbour number n_c (``mean_neighbours``), a density scan (the same N
in a wider disc: the metric n_c falls, a topological rule should not care), and the fits on two
other windows. Verdicts by z tests (Bonferroni over the cases), Δβ the effect.
"""
from __future__ import annotations

import math

import numpy as np

from ..claims import Claim, fmt, pm
from ..ensemble import signal_ensemble
from ..figures.signal import SMOKE_STEPS, STEPS, signal_params
from ..plotting import COLORS, label_panels, panels, save
from ..tasks import Task
from .registry import StudyDef, register
from .reductions import REVISED, critical_z, z_test
from .variants import topological

SIZES = {
    "smoke": {"n": 300, "flock_diameter": 11.0, "runs": 3, "steps": SMOKE_STEPS,
              "fit_d": (1.5, 4.5), "fit_windows": ((1.5, 3.5), (2.0, 4.5)), "n_boot": 0,
              "delays": (0, 5), "speeds": (0.5,), "k": 7, "dilute_diameter": 14.0,
              "scan": ((0.5, 0),)},
    "quick": {"n": 1000, "flock_diameter": 20.0, "runs": 6, "steps": STEPS, "fit_d": (2.0, 8.0),
              "fit_windows": ((2.0, 6.0), (3.0, 8.0)), "n_boot": 20, "delays": (0, 1, 5),
              "speeds": (0.0, 0.5), "k": 7, "dilute_diameter": 28.0,
              "scan": ((0.0, 0), (0.5, 5))},
    "full": {"n": 1000, "flock_diameter": 20.0, "runs": 100, "steps": STEPS,
             "fit_d": (2.0, 8.0), "fit_windows": ((2.0, 6.0), (3.0, 8.0)), "n_boot": 30,
             "delays": (0, 1, 5, 20), "speeds": (0.0, 0.1, 0.5), "k": 7,
             "dilute_diameter": 28.0, "scan": ((0.0, 0), (0.0, 5), (0.5, 0), (0.5, 5))},
}
#: the neighbour rules: metric (R), k nearest (the study's k) and k matched to the metric flock's
#: mean neighbour number n_c
NEIGHBOURS = ("metric", "topological", "matched")
LEVEL = 0.05             # family-wise level of the z tests (Bonferroni)

EXPECTATION = ("“In the VM with topological interactions, which seems more appropriate for "
               "natural bird flocks, we expect qualitatively similar results for information "
               "spreading as described below”")


def mean_neighbours(n: int, diameter: float, radius: float = 1.0) -> float:
    """n_c = ρ π R² (N−1)/N of N particles uniform in a disc of diameter L_F (edge effects
    aside): the metric flock's mean neighbour number."""
    return (n - 1) / (math.pi * diameter ** 2 / 4.0) * math.pi * radius ** 2


def matched_k(cfg, diameter: float | None = None) -> int:
    return max(1, int(round(mean_neighbours(cfg["n"], diameter or cfg["flock_diameter"]))))


def _variant(cfg, nb: str, p, diameter: float | None = None):
    if nb == "metric":
        return p
    k = cfg["k"] if nb == "topological" else matched_k(cfg, diameter)
    return p.replace(**topological(k))


def tasks(cfg) -> dict:
    out = {}
    for v0 in cfg["speeds"]:
        for tau in cfg["delays"]:
            for s in range(cfg["runs"]):
                p = signal_params(cfg, v0, tau, s)
                for nb in NEIGHBOURS:
                    out[(nb, v0, tau, s)] = Task.of(_variant(cfg, nb, p))
    dil = cfg["dilute_diameter"]
    for v0, tau in cfg["scan"]:
        for s in range(cfg["runs"]):
            p = signal_params(cfg | {"flock_diameter": dil}, v0, tau, s)
            for nb in ("metric", "topological"):
                out[(f"{nb}@dilute", v0, tau, s)] = Task.of(_variant(cfg, nb, p, dil))
    return out


def _fit(cfg, summaries, fit_d) -> dict:
    ens = signal_ensemble(summaries, fit_d=tuple(fit_d), n_boot=cfg["n_boot"])
    d = ens["dispersion"]["total"]
    return {k: d[k] for k in ("slope", "slope_err", "exponent", "exponent_err")}, d


def compute(cfg, runs) -> dict:
    out = {"speeds": list(cfg["speeds"]), "delays": list(cfg["delays"]), "fits": {},
           "curves": {}, "windows": {}, "dilute": {}, "k_matched": matched_k(cfg),
           "n_c": mean_neighbours(cfg["n"], cfg["flock_diameter"]),
           "n_c_dilute": mean_neighbours(cfg["n"], cfg["dilute_diameter"])}
    for nb in NEIGHBOURS:
        for v0 in cfg["speeds"]:
            for tau in cfg["delays"]:
                summ = [runs[(nb, v0, tau, s)] for s in range(cfg["runs"])]
                fit, d = _fit(cfg, summ, cfg["fit_d"])
                out["fits"][(nb, v0, tau)] = fit
                out["curves"][(nb, v0, tau)] = (d["times"], d["distances"])
                out["windows"][(nb, v0, tau)] = [
                    _fit(cfg, summ, w)[0]["exponent"] for w in cfg["fit_windows"]]
    for v0, tau in cfg["scan"]:
        for nb in ("metric", "topological"):
            summ = [runs[(f"{nb}@dilute", v0, tau, s)] for s in range(cfg["runs"])]
            out["dilute"][(nb, v0, tau)] = _fit(cfg, summ, cfg["fit_d"])[0]
    return out


def _z(a, b) -> float:
    return z_test(a["exponent"], a["exponent_err"], b["exponent"], b["exponent_err"]).z


CRITERION = (f"two-sided z test of Δβ = β(k nearest) − β(metric) at every (v0, τ), family-wise "
             f"level {LEVEL:g} (Bonferroni): supported if no |z| exceeds the critical value and "
             "every combined SE ≤ 0.02 (resolved); not supported if some |z| exceeds it (effect: "
             "Δβ); inconclusive otherwise") + REVISED
CRITERION_TREND = (f"for every v0 and consecutive pair of delays, the change of β in each model "
                   f"and its z (Bonferroni at {LEVEL:g} over all changes of both models): "
                   "supported if every change that is significant in one model has the same "
                   "sign in the other; not supported if some change is significant in both "
                   "models with opposite signs; inconclusive otherwise") + REVISED
CRITERION_DENSITY = (f"z tests of β(dilute) − β(dense) at each scanned (v0, τ), Bonferroni at "
                     f"{LEVEL:g}: supported if no topological change is significant while some "
                     "metric change is; not supported if some topological change is "
                     "significant; inconclusive otherwise (neither changes)") + REVISED


def _beta_claim(cfg, res, nb: str, label: str) -> Claim:
    f = res["fits"]
    keys = [(v, t) for v in res["speeds"] for t in res["delays"]]
    zc = critical_z(len(keys), LEVEL)
    zs = {k: _z(f[(nb, *k)], f[("metric", *k)]) for k in keys}
    se = [math.hypot(f[(nb, *k)]["exponent_err"], f[("metric", *k)]["exponent_err"])
          for k in keys]
    off = [k for k, z in zs.items() if math.isfinite(z) and abs(z) > zc]
    ok = all(math.isfinite(z) for z in zs.values()) and all(e <= 0.02 for e in se)
    verdict = "not supported" if off else ("supported" if ok else "inconclusive")
    return Claim(
        f"Is the dispersion exponent β with {label} that of metric neighbours at every (v0, τ)?",
        "“qualitatively similar results”",
        "β metric / " + nb + " (Δβ, z): " + "; ".join(
            f"v0={v:g}, τ={t}: {pm(f[('metric', v, t)]['exponent'], f[('metric', v, t)]['exponent_err'])}"
            f" / {pm(f[(nb, v, t)]['exponent'], f[(nb, v, t)]['exponent_err'])} "
            f"({fmt(f[(nb, v, t)]['exponent'] - f[('metric', v, t)]['exponent'], 2)}, "
            f"{fmt(zs[(v, t)], 2)})" for v, t in keys) + f"; critical |z| = {fmt(zc, 3)}",
        verdict,
        f"fits on {cfg['fit_d'][0]} R ≤ ⟨d⟩_nn ≤ {cfg['fit_d'][1]} R, {cfg['runs']} runs, "
        "bootstrap errors; metric n_c = " + fmt(res["n_c"], 3),
        {"z": {f"{v:g},{t}": z for (v, t), z in zs.items()}, "critical_z": zc}, CRITERION)


def _trend_claim(cfg, res) -> Claim:
    f = res["fits"]
    taus = res["delays"]
    steps = [(v, a, b) for v in res["speeds"] for a, b in zip(taus, taus[1:])]
    zc = critical_z(max(1, 2 * len(steps)), LEVEL)
    rows, bad, unmatched = [], False, False
    for v, a, b in steps:
        ch = {}
        for nb in ("metric", "topological"):
            x, y = f[(nb, v, a)], f[(nb, v, b)]
            ch[nb] = (y["exponent"] - x["exponent"], _z(y, x))
        sig = {nb: math.isfinite(z) and abs(z) > zc for nb, (_, z) in ch.items()}
        same = np.sign(ch["metric"][0]) == np.sign(ch["topological"][0])
        bad |= all(sig.values()) and not same
        unmatched |= any(sig.values()) and not same
        rows.append(f"v0={v:g}, τ {a}→{b}: metric {fmt(ch['metric'][0], 2)} (z "
                    f"{fmt(ch['metric'][1], 2)}), topological {fmt(ch['topological'][0], 2)} "
                    f"(z {fmt(ch['topological'][1], 2)})")
    verdict = "not supported" if bad else ("inconclusive" if unmatched else "supported")
    return Claim(
        "Does β change with τ the same way for k nearest and metric neighbours (the "
        "qualitative trends)?", "“qualitatively similar results”",
        "; ".join(rows) + f"; critical |z| = {fmt(zc, 3)}", verdict,
        "changes of the fitted β between consecutive delays", {}, CRITERION_TREND)


def _density_claim(cfg, res) -> Claim:
    scan = [tuple(x) for x in cfg["scan"]]
    zc = critical_z(max(1, 2 * len(scan)), LEVEL)
    zs = {(nb, v, t): _z(res["dilute"][(nb, v, t)], res["fits"][(nb, v, t)])
          for v, t in scan for nb in ("metric", "topological")}
    sig = {k: math.isfinite(z) and abs(z) > zc for k, z in zs.items()}
    top = any(sig[k] for k in sig if k[0] == "topological")
    met = any(sig[k] for k in sig if k[0] == "metric")
    verdict = "not supported" if top else ("supported" if met else "inconclusive")
    return Claim(
        "Is β independent of the density with k nearest neighbours (the signature of "
        "topological interaction), unlike the metric β?",
        "topological interaction: no dependence on density (Ballerini et al. 2008)",
        f"flock diameter {cfg['flock_diameter']:g} → {cfg['dilute_diameter']:g} (n_c "
        f"{fmt(res['n_c'], 3)} → {fmt(res['n_c_dilute'], 3)}): " + "; ".join(
            f"v0={v:g}, τ={t}, {nb}: {pm(res['fits'][(nb, v, t)]['exponent'], res['fits'][(nb, v, t)]['exponent_err'])}"
            f" → {pm(res['dilute'][(nb, v, t)]['exponent'], res['dilute'][(nb, v, t)]['exponent_err'])}"
            f" (z {fmt(zs[(nb, v, t)], 2)})" for (nb, v, t) in zs) + f"; critical |z| = {fmt(zc, 3)}",
        verdict, "same N, the flock's diameter scaled (density ∝ 1/L_F²); same fit window in R",
        {}, CRITERION_DENSITY)


def claims(cfg, res) -> list:
    f = res["fits"]
    keys = [(v, t) for v in res["speeds"] for t in res["delays"]]
    out = [_beta_claim(cfg, res, "topological", f"k = {cfg['k']} nearest neighbours"),
           _beta_claim(cfg, res, "matched", f"k = {res['k_matched']} nearest neighbours (the "
                                            "metric flock's mean neighbour number n_c)"),
           _trend_claim(cfg, res), _density_claim(cfg, res)]
    win = res["windows"]
    out.append(Claim(
        "Sensitivity of β to the fit window", "(a referee's check)",
        "; ".join(f"{nb}, v0={v:g}, τ={t}: β = {fmt(f[(nb, v, t)]['exponent'])} on "
                  f"{tuple(cfg['fit_d'])}, " + ", ".join(
                      f"{fmt(b)} on {tuple(w)}" for b, w in zip(win[(nb, v, t)],
                                                               cfg["fit_windows"]))
                  for nb in ("metric", "topological") for v, t in keys),
        "info", "the same runs refitted; a window shift larger than the statistical SE is a "
        "systematic error of β", {}))
    out.append(Claim(
        "Dispersion slope (signal speed, R/step), metric / topological",
        "(Sec. V.B: “a retardation of the interactions slows the signal propagation”: the "
        "slope falls with τ)",
        "; ".join(f"v0={v:g}, τ={t}: {pm(f[('metric', v, t)]['slope'], f[('metric', v, t)]['slope_err'])}"
                  f" / {pm(f[('topological', v, t)]['slope'], f[('topological', v, t)]['slope_err'])}"
                  for v, t in keys), "info", "same fit window", {}))
    return out


def plot(cfg, res, path) -> str:
    speeds = res["speeds"]
    fig, axes = panels(1, len(speeds) + 1, width=4.3 * (len(speeds) + 1), height=3.6)
    for ax, v in zip(axes, speeds):
        for c, t in zip(COLORS, res["delays"]):
            for nb, ls in zip(NEIGHBOURS, ("-", "--", ":")):
                tt, dd = res["curves"][(nb, v, t)]
                ax.plot(tt, dd, ls, color=c, lw=1.0, label=f"τ={t}, {nb}")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("⟨T⟩_nn")
        ax.set_ylabel("⟨d⟩_nn")
        ax.set_title(f"v0 = {v:g} (dashed: k = {cfg['k']}, dotted: k = {res['k_matched']})",
                     fontsize=9)
        ax.legend(fontsize=6)
    ax = axes[-1]
    for c, v in zip(COLORS, speeds):
        for nb, m in zip(NEIGHBOURS, "os^"):
            y = [res["fits"][(nb, v, t)]["exponent"] for t in res["delays"]]
            e = [res["fits"][(nb, v, t)]["exponent_err"] for t in res["delays"]]
            ax.errorbar(res["delays"], y, e, fmt=m + "-", ms=4, capsize=2, color=c,
                        mfc="none" if nb == "topological" else c, label=f"v0={v:g}, {nb}")
    ax.set_xlabel("τ")
    ax.set_ylabel("β")
    ax.legend(fontsize=6)
    label_panels(axes)
    return save(fig, path)


STUDY = register(StudyDef(
    "topological", 4, "Topological versus metric signal spreading", "Sec. II", EXPECTATION,
    SIZES, tasks, compute, claims, plot,
    "Figs. 5-7 setup (N = 10³, L_F = 20, η = 0, central leader turned by φ = 0.1 and held) with "
    "metric neighbours, with the k = 7 nearest and with k matched to the metric flock's mean "
    "neighbour number n_c = ρπR²; dispersion exponent β and slope of ⟨d⟩ vs ⟨T⟩ fitted on "
    "2 R ≤ ⟨d⟩_nn ≤ 8 R as the Dispersion figure does (and refitted on two other windows), "
    "bootstrap errors over runs; a density scan at the same N in a wider disc; z tests with "
    "Bonferroni over the cases."))
