"""Study 7: the order–disorder transition with delay (Conclusion; Sec. II).

Periodic box at density ρ0 = 2, v0 = 0.5 (the reference point of Chaté et al. 2008 for the
Vicsek model with angular noise: at this speed and density the discontinuous, banded transition
is documented, and ρ0 = 2 gives the largest box L = √(N/ρ0) for a given N — the discontinuity
appears only beyond a crossover size), no leaders, random initial positions and headings. For
every delay τ (and a spread of per-particle delays at mean 5) and noise η, R runs of ``steps``
steps, Φ recorded every ``every`` steps. Per state point (:mod:`delay_vicsek_ros.analysis.order`,
``timeseries``):

* the equilibration time t_eq of the run-averaged Φ(t) (``equilibration_time``: block means
  within 3 SD of the tail plateau) — measured, and the samples before it dropped (if Φ has not
  settled, the point is flagged and its second half used);
* the integrated autocorrelation time τ_int of Φ after t_eq (``integrated_time``);
* ⟨Φ⟩, χ = N(⟨Φ²⟩ − ⟨Φ⟩²), G = 1 − ⟨Φ⁴⟩/(3⟨Φ²⟩²) with jackknife errors over runs;
* η_c(τ, N) from the susceptibility peak (parabolic vertex; error: jackknife over runs and the
  grid resolution Δη/√12 in quadrature) and
  from the crossing of G(η) of consecutive sizes; the signs of a discontinuous transition:
  min_η G < 0, and one snapshot per regime (ordered / near η_c / disordered) at the largest N.
"""
from __future__ import annotations

import math

import numpy as np

from ...analysis import (autocovariance, crossing, equilibration_time, integrated_time,
                         order_stats, peak_location)
from ...params import load_config
from ..claims import Claim, fmt, pm
from ..plotting import COLORS, label_panels, panels, save
from ..tasks import Task
from .registry import StudyDef, register
from .variants import uniform_delays

DENSITY = 2.0
SPEED = 0.5
SPREAD = ("spread", 5, 5)      # per-particle delays uniform on [0, 10]: mean 5

SIZES = {
    "smoke": {"sizes": (64, 128), "delays": (0,), "spread": False,
              "noises": (0.3, 1.5, 2.8), "runs": 2, "steps": 300, "every": 5},
    "quick": {"sizes": (256, 1024, 4096), "delays": (0, 5, 20), "spread": True,
              "noises": (1.2, 1.5, 1.8, 2.1, 2.4, 2.7, 3.0), "runs": 2, "steps": 3000,
              "every": 10},
    "full": {"sizes": (1000, 4000, 16000, 64000), "delays": (0, 1, 2, 5, 10, 20),
             "spread": True,
             "noises": tuple(round(1.3 + 0.1 * k, 2) for k in range(12)), "runs": 4,
             "steps": 50_000, "every": 20},
}

EXPECTATION = ("the results “explain the findings in Refs. [piwowarczyk2019, holubec2021] that "
               "short delays facilitate and long delays hinder flocking in the delay VM”; "
               "Sec. II: without delay the transition is discontinuous for large N")


def delay_sets(cfg) -> dict:
    out = {f"τ={t}": uniform_delays(t, 0) for t in cfg["delays"]}
    if cfg["spread"]:
        out["τ∈[0,10]"] = uniform_delays(SPREAD[1], SPREAD[2])
    return out


def mean_delays(cfg) -> dict:
    out = {f"τ={t}": float(t) for t in cfg["delays"]}
    if cfg["spread"]:
        out["τ∈[0,10]"] = float(SPREAD[1])
    return out


def _params(cfg, n, keys, eta, seed):
    return load_config("linear_response", keys | {
        "n_particles": n, "density": DENSITY, "speed": SPEED, "noise": eta,
        "initial_headings": "random", "leader_rule": "none", "n_leaders": 0,
        "leader_start": 0, "turn_angle": 0.0, "steps": cfg["steps"],
        "record_every": cfg["every"], "seed": seed})


def tasks(cfg) -> dict:
    big = max(cfg["sizes"])
    out = {}
    for name, keys in delay_sets(cfg).items():
        for n in cfg["sizes"]:
            for eta in cfg["noises"]:
                for r in range(cfg["runs"]):
                    p = _params(cfg, n, keys, eta, r)
                    snap = n == big and r == 0
                    out[(name, n, eta, r)] = Task.of(p, keep_final=True) if snap else Task.of(p)
    return out


def point(phi_runs: np.ndarray, steps: np.ndarray, n: int) -> dict:
    """The reductions of one state point (R, T) Φ on ``steps``."""
    eq = equilibration_time(phi_runs, steps)
    settled = math.isfinite(eq.time)
    t0 = eq.time if settled else steps[steps.size // 2]
    keep = steps >= t0
    x = phi_runs[:, keep]
    every = float(steps[1] - steps[0]) if steps.size > 1 else 1.0
    c = autocovariance(x, max(1, x.shape[1] // 4))
    tau_int = integrated_time(c) * every if c[0] > 0 else every
    st = order_stats(x, n)
    return {"phi": (st.phi, st.phi_err), "chi": (st.chi, st.chi_err),
            "binder": (st.binder, st.binder_err), "t_eq": float(t0), "settled": settled,
            "tau_int": float(tau_int), "window": float(steps[-1] - t0),
            "independent": float((steps[-1] - t0) / tau_int) * x.shape[0],
            "phi_runs": x}


def _peak(noises, pts):
    """η_c from the χ peak, its error — the jackknife over runs and the grid's resolution
    Δη/√12 in quadrature (a few runs alone can put the peak on one grid point every time) —
    and whether the peak sits at an end of the grid."""
    chi = [pts[e]["chi"][0] for e in noises]
    eta_c = peak_location(noises, chi)
    runs = [pts[e]["phi_runs"] for e in noises]
    r = runs[0].shape[0]
    at_end = int(np.argmax(chi)) in (0, len(noises) - 1)
    if r < 2:
        return eta_c, math.nan, at_end
    jack = []
    for i in range(r):
        cj = [order_stats(np.delete(x, i, axis=0), 1).chi for x in runs]
        jack.append(peak_location(noises, cj))
    jack = np.asarray(jack)
    se = math.sqrt((r - 1) / r * np.sum((jack - jack.mean()) ** 2))
    k = int(np.argmax(chi))
    lo, hi = max(k - 1, 0), min(k + 1, len(noises) - 1)
    spacing = (noises[hi] - noises[lo]) / max(hi - lo, 1)
    return eta_c, float(math.hypot(se, spacing / math.sqrt(12.0))), at_end


def compute(cfg, runs) -> dict:
    noises = list(cfg["noises"])
    names = list(delay_sets(cfg))
    sizes = list(cfg["sizes"])
    big = max(sizes)
    out = {"names": names, "sizes": sizes, "noises": noises, "mean_delay": mean_delays(cfg),
           "points": {}, "eta_c": {}, "crossings": {}, "snapshots": {}}
    for name in names:
        for n in sizes:
            pts = {}
            for eta in noises:
                rs = [runs[(name, n, eta, r)] for r in range(cfg["runs"])]
                steps = np.asarray(rs[0]["phi_steps"], dtype=float)
                phi = np.stack([np.asarray(x["polarization"], dtype=float) for x in rs])
                pts[eta] = point(phi, steps, n)
            out["eta_c"][(name, n)] = _peak(noises, pts)
            for eta, v in pts.items():
                v = dict(v)
                hist = np.histogram(v.pop("phi_runs").ravel(), bins=25, range=(0, 1))[0]
                v["histogram"] = hist
                out["points"][(name, n, eta)] = v
        for a, b in zip(sizes[:-1], sizes[1:]):
            ga = [out["points"][(name, a, e)]["binder"][0] for e in noises]
            gb = [out["points"][(name, b, e)]["binder"][0] for e in noises]
            out["crossings"][(name, a, b)] = crossing(noises, ga, gb)
        # one snapshot per regime at the largest N: ordered, nearest η_c, disordered
        ec = out["eta_c"][(name, big)][0]
        near = min(noises, key=lambda e: abs(e - ec))
        for regime, eta in (("ordered", noises[0]), ("near η_c", near),
                            ("disordered", noises[-1])):
            s = runs[(name, big, eta, 0)]
            out["snapshots"][(name, regime)] = (eta, np.asarray(s["final_positions"]),
                                                np.asarray(s["final_headings"]))
    return out


ETA_C_CRITERION = ("η_c(τ) = the susceptibility peak at the largest N (SE: jackknife over runs "
                   "and the grid resolution Δη/√12 in quadrature); "
                   "supported if some intermediate τ has η_c above η_c(0) by more than 2 SE and "
                   "above η_c at the largest τ by more than 2 SE (rise, then fall); not "
                   "supported if no τ > 0 has η_c above η_c(0) by more than 2 SE while every "
                   "peak is bracketed by the η grid and every SE ≤ 0.05; inconclusive "
                   "otherwise (also when a peak sits at an end of the η grid)")
DISC_CRITERION = ("supported (a sign of a discontinuous transition) if min_η G at the largest N "
                  "is below 0 by more than 2 SE; inconclusive otherwise — no finite-size "
                  "result can exclude a discontinuity beyond the sizes run")


def _rises_then_falls(res, big):
    taus = [k for k in res["names"] if not k.startswith("τ∈")]
    ec = {k: res["eta_c"][(k, big)] for k in taus}
    if any(v[2] for v in ec.values()):
        return "inconclusive", ec
    first, last = taus[0], taus[-1]

    def above(a, b):
        d = ec[a][0] - ec[b][0]
        e = math.hypot(ec[a][1], ec[b][1])
        return math.isfinite(e) and d > 2 * e

    if any(above(k, first) and above(k, last) for k in taus[1:-1]):
        return "supported", ec
    resolved = all(math.isfinite(v[1]) and v[1] <= 0.05 for v in ec.values())
    if resolved and not any(above(k, first) for k in taus[1:]):
        return "not supported", ec
    return "inconclusive", ec


def claims(cfg, res) -> list:
    big = max(res["sizes"])
    verdict, ec = _rises_then_falls(res, big)
    names = res["names"]
    out = [Claim(
        f"Does η_c first rise and then fall with τ (N = {big}, ρ0 = {DENSITY:g}, v0 = "
        f"{SPEED:g})?", "short delays facilitate, long delays hinder flocking",
        "η_c from the χ peak: " + ", ".join(
            f"{k}: {pm(*res['eta_c'][(k, big)][:2])}" + (" (grid end)" if
                                                        res["eta_c"][(k, big)][2] else "")
            for k in names),
        verdict, f"{cfg['runs']} runs per point; η grid {fmt(res['noises'][0])} … "
                  f"{fmt(res['noises'][-1])}; the spread τ ∈ [0, 10] (mean 5) is shown, not "
                  "used by the criterion",
        {"eta_c": {f"{k},{n}": v for (k, n), v in res["eta_c"].items()}}, ETA_C_CRITERION)]
    out.append(Claim(
        "η_c(τ, N): susceptibility peak per size, and the Binder-cumulant crossing of "
        "consecutive sizes", "(finite-size estimates; η_c(N) converges for N → ∞)",
        "; ".join(f"{k}: " + ", ".join(f"N={n}: {pm(*res['eta_c'][(k, n)][:2])}"
                                      for n in res["sizes"])
                  + "; crossings " + ", ".join(
                      f"{a}/{b}: {fmt(res['crossings'][(k, a, b)])}"
                      for a, b in zip(res["sizes"][:-1], res["sizes"][1:]))
                  for k in names), "info", "n/a: the curves do not cross on the grid", {}))
    rows, flags = [], []
    for k in names:
        gs = [res["points"][(k, big, e)]["binder"] for e in res["noises"]]
        i = int(np.nanargmin([g[0] for g in gs]))
        g, e = gs[i]
        neg = math.isfinite(e) and g < -2 * e
        flags.append(neg)
        rows.append(f"{k}: min G = {pm(g, e)} at η = {fmt(res['noises'][i])}")
    out.append(Claim(
        f"Signs of a discontinuous transition at N = {big}: a negative dip of the Binder "
        "cumulant", "Sec. II: discontinuous for large N (without delay)", "; ".join(rows),
        "supported" if flags and flags[0] else "inconclusive",
        "the τ = 0 row decides; bands: see the snapshots in the figure", {}, DISC_CRITERION))
    eqs = []
    for k in names:
        for n in res["sizes"]:
            pts = [res["points"][(k, n, e)] for e in res["noises"]]
            unsettled = sum(not p["settled"] for p in pts)
            eqs.append(f"{k}, N={n}: t_eq ≤ {fmt(max(p['t_eq'] for p in pts))}, τ_int ≤ "
                       f"{fmt(max(p['tau_int'] for p in pts))}, ≥ "
                       f"{fmt(min(p['independent'] for p in pts))} independent samples"
                       + (f", {unsettled} point(s) not settled" if unsettled else ""))
    out.append(Claim(
        "Equilibration and correlation times (measured per point; the largest over η shown)",
        "(measured, not assumed)", "; ".join(eqs), "info",
        "t_eq: block means within 3 SD of the tail plateau (not settled: the second half "
        "used); τ_int in steps after t_eq; independent samples = runs × window/τ_int", {}))
    return out


def plot(cfg, res, path) -> str:
    names, big, noises = res["names"], max(res["sizes"]), res["noises"]
    fig, axes = panels(2, 4, width=16, height=7.5)
    ax = axes.ravel()
    for c, k in zip(COLORS, names):
        for a, key in ((ax[0], "phi"), (ax[1], "chi"), (ax[2], "binder")):
            y = [res["points"][(k, big, e)][key] for e in noises]
            a.errorbar(noises, [v[0] for v in y], [v[1] for v in y], fmt="o-", ms=3,
                       capsize=2, color=c, label=k)
    for a, lab in zip(ax[:3], ("⟨Φ⟩", "χ = N(⟨Φ²⟩ − ⟨Φ⟩²)", "Binder G")):
        a.set_xlabel("η")
        a.set_ylabel(lab)
        a.set_title(f"N = {big}", fontsize=9)
    ax[0].legend(fontsize=7)
    for c, n in zip(COLORS, res["sizes"]):
        ks = [k for k in names if not k.startswith("τ∈")]
        ts = [res["mean_delay"][k] for k in ks]
        v = [res["eta_c"][(k, n)] for k in ks]
        ax[3].errorbar(ts, [x[0] for x in v], [x[1] for x in v], fmt="o-", ms=4, capsize=2,
                       color=c, label=f"N = {n}")
    ax[3].set_xlabel("τ")
    ax[3].set_ylabel("η_c (χ peak)")
    ax[3].legend(fontsize=7)
    first = names[0]
    for a, regime in zip(ax[4:7], ("ordered", "near η_c", "disordered")):
        eta, pos, head = res["snapshots"][(first, regime)]
        a.quiver(pos[:, 0], pos[:, 1], head[:, 0], head[:, 1], np.arctan2(head[:, 1], head[:, 0]),
                 cmap="hsv", scale=60, width=0.002)
        a.set_aspect("equal")
        a.set_title(f"{first}, N = {big}, η = {fmt(eta)} ({regime})", fontsize=8)
        a.set_xticks([])
        a.set_yticks([])
    hist_eta = min(noises, key=lambda e: abs(e - res["eta_c"][(first, big)][0]))
    for c, k in zip(COLORS, names):
        h = np.asarray(res["points"][(k, big, hist_eta)]["histogram"], float)
        ax[7].plot(np.linspace(0.02, 0.98, h.size), h / max(h.sum(), 1), color=c, label=k)
    ax[7].set_xlabel("Φ")
    ax[7].set_ylabel(f"P(Φ), η = {fmt(hist_eta)}")
    label_panels(ax)
    return save(fig, path)


STUDY = register(StudyDef(
    "transition", 7, "The flocking transition with delay: do short delays facilitate and long "
    "delays hinder flocking?", "Conclusion (Sec. VII); Sec. II", EXPECTATION, SIZES, tasks,
    compute, claims, plot,
    "Periodic box, ρ0 = 2, v0 = 0.5 (Chaté et al. 2008's reference point for the angular-noise "
    "Vicsek model, where the banded, discontinuous transition is documented; ρ0 = 2 gives the "
    "largest L for a given N), no leaders, random initial positions and headings; τ = 0 … 20 "
    "and per-particle delays uniform on [0, 10] (mean 5); for each N and noise η: the "
    "equilibration time t_eq of Φ(t) (measured; earlier samples dropped), the integrated "
    "correlation time τ_int, ⟨Φ⟩, χ = N(⟨Φ²⟩ − ⟨Φ⟩²) and the Binder cumulant "
    "G = 1 − ⟨Φ⁴⟩/(3⟨Φ²⟩²) with jackknife errors over runs; η_c from the χ peak and from the "
    "G crossings of consecutive sizes; a snapshot per regime and P(Φ) near η_c.",
    readings=("Cost of `--full`: 1.6·10³ × the particle-steps of `--quick` (1.4·10¹² vs 9.2·10⁸), "
    "≈ 13 h on an idle 2-core machine (`--quick`: 60 CPU-seconds), days on a loaded one: use "
    "`--executor dask` on more cores.",)))
