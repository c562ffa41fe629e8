"""Study 9: superspreaders — a few well-connected agents with a large influence weight (Outlook).

Part 1, the signal-propagation setup of Sec. V (``signal_propagation``: N = 10³ in a disc of
L_F = 20, η = 0, the central leader turned by φ = 0.1 at t = 0 and held; v0 = 0 and 0.5,
τ = 0 and 5): K ∈ {1, 5, 20} agents (never the leader) weigh w ≫ 1 in their neighbours' sums
(``weights = list``), placed at random or at the best-connected positions (the K largest
numbers of neighbours within R at t = 0). Measured: the arrival times T_i and the dispersion
relation ⟨d⟩ vs ⟨T⟩ (``ensemble.signal_ensemble``: slope = signal speed in R/step, exponent β,
bootstrap errors over runs), against the unweighted flock with the same seeds.

Part 2, the same few agents as the biased leaders of Sec. VI (``linear_response``, N = 10³,
ρ0 = 4, η = 0.1, K random leaders, weight w or 1, τ = 0 and 5): α = ⟨κ⟩/σ from antithetic
branches ±σ (shared transient and noise: ``analysis.antithetic_response``), Var κ at σ = 0.
"""
from __future__ import annotations

import math

import numpy as np

from ...analysis import antithetic_response
from ...params import load_config
from ..claims import Claim, pm
from ..ensemble import signal_ensemble
from ..figures.signal import SMOKE_STEPS, STEPS, signal_params
from ..plotting import COLORS, label_panels, panels, save
from ..tasks import Task
from .registry import StudyDef, register
from .variants import influence_list, leader_weights

WEIGHT = 20.0
PHI_BIAS = 0.05          # bias per leader and step (rad): σ = φ K / N
PLACEMENTS = ("random", "connected")

SIZES = {
    "smoke": {"n": 200, "flock_diameter": 9.0, "runs": 2, "steps": SMOKE_STEPS,
              "fit_d": (1.5, 3.5), "n_boot": 0, "delays": (0,), "speeds": (0.5,),
              "counts": (5,), "bias_n": 100, "bias_runs": 2, "t_i": 200, "window": 200},
    "quick": {"n": 1000, "flock_diameter": 20.0, "runs": 3, "steps": STEPS,
              "fit_d": (2.0, 8.0), "n_boot": 20, "delays": (0, 5), "speeds": (0.0, 0.5),
              "counts": (5, 20), "bias_n": 1000, "bias_runs": 2, "t_i": 1500,
              "window": 1500},
    "full": {"n": 1000, "flock_diameter": 20.0, "runs": 100, "steps": STEPS,
             "fit_d": (2.0, 8.0), "n_boot": 30, "delays": (0, 5), "speeds": (0.0, 0.5),
             "counts": (1, 5, 20), "bias_n": 1000, "bias_runs": 10, "t_i": 10000,
             "window": 20000},
}

EXPECTATION = ("hierarchies “increase the group fitness”; “a few (well-connected) agents, known "
               "as superspreaders, lead to a rapid increase in disease (or fad) spreading”")


def choose(params, count: int, placement: str, seed: int) -> np.ndarray:
    """Indices of the ``count`` superspreaders of the run ``params`` (never its leader)."""
    from ...engine import Simulation
    from scipy.spatial import cKDTree

    sim = Simulation(params)
    pos = np.asarray(sim.state.positions, dtype=float)
    lead = set(int(i) for i in sim.leaders)
    cand = np.array([i for i in range(len(pos)) if i not in lead])
    if placement == "random":
        rng = np.random.default_rng([seed, count, 7])
        return np.sort(rng.choice(cand, size=count, replace=False))
    deg = np.array([len(x) - 1 for x in cKDTree(pos).query_ball_point(
        pos[cand], params.radius * (1 - 1e-12))])
    order = np.lexsort((cand, -deg))          # most neighbours first, ties by index
    return np.sort(cand[order[:count]])


def _weighted(params, idx) -> dict:
    w = np.ones(params.n_particles)
    w[idx] = WEIGHT
    return influence_list(w)


def _bias(cfg, count, w, tau, sign, seed):
    n = cfg["bias_n"]
    return load_config("linear_response", leader_weights(w) | {
        "n_particles": n, "n_leaders": count, "delay": tau, "seed": seed,
        "turn_angle": sign * PHI_BIAS, "leader_start": cfg["t_i"],
        "steps": cfg["t_i"] + cfg["window"]})


def tasks(cfg) -> dict:
    out = {}
    chosen = {}     # the t = 0 positions depend on the seed only (not on v0 or τ)
    for v0 in cfg["speeds"]:
        for tau in cfg["delays"]:
            for s in range(cfg["runs"]):
                p = signal_params(cfg, v0, tau, s)
                out[("signal", v0, tau, 0, "none", s)] = Task.of(p)
                for k in cfg["counts"]:
                    for pl in PLACEMENTS:
                        if (k, pl, s) not in chosen:
                            chosen[(k, pl, s)] = choose(p, k, pl, s)
                        idx = chosen[(k, pl, s)]
                        out[("signal", v0, tau, k, pl, s)] = Task.of(
                            p.replace(**_weighted(p, idx)))
    for k in cfg["counts"]:
        for w in (1.0, WEIGHT):
            for tau in cfg["delays"]:
                for sign in (-1, 0, 1):
                    for r in range(cfg["bias_runs"]):
                        out[("bias", k, w, tau, sign, r)] = Task.of(
                            _bias(cfg, k, w, tau, sign, r))
    return out


def _configs(cfg):
    return [(0, "none")] + [(k, pl) for k in cfg["counts"] for pl in PLACEMENTS]


def compute(cfg, runs) -> dict:
    out = {"speeds": list(cfg["speeds"]), "delays": list(cfg["delays"]),
           "configs": _configs(cfg), "fits": {}, "curves": {}, "T_mean": {}, "alpha": {},
           "var": {}}
    for v0 in cfg["speeds"]:
        for tau in cfg["delays"]:
            for k, pl in out["configs"]:
                ss = [runs[("signal", v0, tau, k, pl, s)] for s in range(cfg["runs"])]
                ens = signal_ensemble(ss, fit_d=tuple(cfg["fit_d"]), n_boot=cfg["n_boot"])
                d = ens["dispersion"]["total"]
                out["fits"][(v0, tau, k, pl)] = {x: d[x] for x in ("slope", "slope_err",
                                                                   "exponent",
                                                                   "exponent_err")}
                out["curves"][(v0, tau, k, pl)] = (d["times"], d["distances"])
                # mean arrival time of the particles at fit_d[0] ≤ d_i ≤ fit_d[1], per run
                per = []
                for s in ss:
                    di = np.asarray(s["distances"])
                    ti = np.asarray(s["signal_time"], dtype=float)
                    got = np.asarray(s["signal_peak"]) > 1e-12
                    sel = (di >= cfg["fit_d"][0]) & (di <= cfg["fit_d"][1]) & got
                    per.append(float(ti[sel].mean()) if sel.any() else math.nan)
                per = np.asarray(per)
                per = per[np.isfinite(per)]
                out["T_mean"][(v0, tau, k, pl)] = (
                    float(per.mean()) if per.size else math.nan,
                    float(per.std(ddof=1) / math.sqrt(per.size)) if per.size > 1 else math.nan)
    for k in cfg["counts"]:
        sigma = PHI_BIAS * k / cfg["bias_n"]
        for w in (1.0, WEIGHT):
            for tau in cfg["delays"]:
                kap = {sg: np.stack([np.asarray(runs[("bias", k, w, tau, sg, r)]["kappa"],
                                                dtype=float)[1:]
                                     for r in range(cfg["bias_runs"])]) for sg in (-1, 0, 1)}
                pair = (kap[1] - kap[-1]) / (2 * sigma)
                late = pair[:, pair.shape[1] // 2:].mean(axis=1)
                out["alpha"][(k, w, tau)] = (
                    float(late.mean()), float(late.std(ddof=1) / math.sqrt(late.size))
                    if late.size > 1 else math.nan)
                v = kap[0].var(axis=1)
                out["var"][(k, w, tau)] = (float(v.mean()), float(v.std(ddof=1) /
                                                                  math.sqrt(v.size))
                                           if v.size > 1 else math.nan)
                out.setdefault("R", {})[(k, w, tau)] = antithetic_response(
                    kap[1], kap[-1], sigma)[0][:200]
    return out


def _ratio(a, b):
    v = a["slope"] / b["slope"]
    e = abs(v) * math.hypot(a["slope_err"] / a["slope"], b["slope_err"] / b["slope"])
    return v, e


SPEED_CRITERION = ("speed-up s = dispersion slope with superspreaders / without (same seeds), "
                   "error propagated from the bootstrap SEs; supported if s − 1 > 2 SE for the "
                   "largest K at the best-connected placement at τ = 0 for every v0; not "
                   "supported if s − 1 < 2 SE there for every v0 with SE ≤ 0.1; inconclusive "
                   "otherwise")
UNDO_CRITERION = ("supported if, for the largest K at the best-connected placement, the gain "
                  "s − 1 at τ = 5 is below the gain at τ = 0 by more than 2 SE at every v0 "
                  "where the τ = 0 gain is resolved (> 2 SE); not supported if it is above or "
                  "within 2 SE with SE ≤ 0.1 at every such v0; inconclusive otherwise (also "
                  "when no τ = 0 gain is resolved)")
ALPHA_CRITERION = ("supported if α with the weighted leaders (w = 20) exceeds α with w = 1 by "
                   "more than 2 SE for every K and τ; not supported if it is lower by more than "
                   "2 SE for some K and τ; inconclusive otherwise")


def claims(cfg, res) -> list:
    speeds, taus, fits = res["speeds"], res["delays"], res["fits"]
    kmax = max(cfg["counts"])
    txt = []
    for v0 in speeds:
        for tau in taus:
            base = fits[(v0, tau, 0, "none")]
            parts = [f"v0={v0:g}, τ={tau}: unweighted {pm(base['slope'], base['slope_err'])}"]
            for k, pl in res["configs"][1:]:
                s = _ratio(fits[(v0, tau, k, pl)], base)
                parts.append(f"K={k} {pl}: s {pm(*s)}")
            txt.append(", ".join(parts))
    s0 = {v0: _ratio(fits[(v0, taus[0], kmax, "connected")], fits[(v0, taus[0], 0, "none")])
          for v0 in speeds}
    up = [math.isfinite(e) and v - 1 > 2 * e for v, e in s0.values()]
    flat = [math.isfinite(e) and e <= 0.1 and v - 1 < 2 * e for v, e in s0.values()]
    out = [Claim(
        f"Do K superspreaders of weight w = {WEIGHT:g} speed up the signal (Sec. V setup)?",
        "superspreaders: “a rapid increase in ... spreading”", "; ".join(txt),
        "supported" if all(up) else ("not supported" if all(flat) else "inconclusive"),
        f"dispersion slope on {cfg['fit_d'][0]:g} R ≤ ⟨d⟩_nn ≤ {cfg['fit_d'][1]:g} R, "
        f"{cfg['runs']} runs, bootstrap errors; placements: random, or the K particles with "
        "the most neighbours at t = 0", {}, SPEED_CRITERION)]
    out.append(Claim(
        f"Mean arrival time ⟨T_i⟩ of the particles at {cfg['fit_d'][0]:g} R ≤ d_i ≤ "
        f"{cfg['fit_d'][1]:g} R", "(no expectation stated)",
        "; ".join(f"v0={v0:g}, τ={tau}: " + ", ".join(
            ("unweighted" if k == 0 else f"K={k} {pl}") + " "
            + pm(*res["T_mean"][(v0, tau, k, pl)]) for k, pl in res["configs"])
            for v0 in speeds for tau in taus), "info",
        "T_i = argmax_t θ̇_i(t) (raw rates); mean per run, SE over runs", {}))
    if len(taus) > 1:
        gains, verdicts = [], []
        for v0 in speeds:
            a, ae = s0[v0]
            b, be = _ratio(fits[(v0, taus[-1], kmax, "connected")],
                           fits[(v0, taus[-1], 0, "none")])
            gains.append(f"v0={v0:g}: gain τ={taus[0]} {pm(a - 1, ae)}, τ={taus[-1]} "
                         f"{pm(b - 1, be)}")
            if not (math.isfinite(ae) and a - 1 > 2 * ae):
                continue
            e = math.hypot(ae, be)
            verdicts.append("yes" if (a - 1) - (b - 1) > 2 * e else
                            ("no" if math.isfinite(e) and e <= 0.1 else "?"))
        v = ("supported" if verdicts and all(x == "yes" for x in verdicts) else
             "not supported" if verdicts and all(x == "no" for x in verdicts) else
             "inconclusive")
        out.append(Claim(f"Does the delay undo the superspreaders' gain (K = {kmax}, "
                         "best-connected)?", "(no expectation stated)", "; ".join(gains), v,
                         "gain = s − 1", {}, UNDO_CRITERION))
    cmp = []
    for k in cfg["counts"]:
        for tau in taus:
            hi, lo = res["alpha"][(k, WEIGHT, tau)], res["alpha"][(k, 1.0, tau)]
            d, e = hi[0] - lo[0], math.hypot(hi[1], lo[1])
            cmp.append("up" if math.isfinite(e) and d > 2 * e else
                       ("down" if math.isfinite(e) and d < -2 * e else "same"))
    out.append(Claim(
        f"As the biased leaders of Sec. VI: does weighting K leaders by w = {WEIGHT:g} raise "
        "α?", "hierarchies “increase the group fitness”",
        "; ".join(f"K={k}, τ={t}: α(w=1) {pm(*res['alpha'][(k, 1.0, t)])}, α(w={WEIGHT:g}) "
                  f"{pm(*res['alpha'][(k, WEIGHT, t)])}" for k in cfg["counts"] for t in taus),
        "supported" if all(c == "up" for c in cmp) else (
            "not supported" if any(c == "down" for c in cmp) else "inconclusive"),
        f"α = mean of (κ₊ − κ₋)/(2σ) over the second half of {cfg['window']} steps after t_I "
        f"= {cfg['t_i']}, σ = {PHI_BIAS:g} K/N, {cfg['bias_runs']} antithetic pairs",
        {}, ALPHA_CRITERION))
    out.append(Claim(
        "Var κ at σ = 0 with K weighted leaders", "(no expectation stated)",
        "; ".join(f"K={k}, τ={t}: w=1 {pm(*res['var'][(k, 1.0, t)])}, w={WEIGHT:g} "
                  f"{pm(*res['var'][(k, WEIGHT, t)])}" for k in cfg["counts"] for t in taus),
        "info", "variance of κ after t_I, SE over runs", {}))
    return out


def plot(cfg, res, path) -> str:
    speeds, taus = res["speeds"], res["delays"]
    fig, axes = panels(1, len(speeds) + 1, width=5 * (len(speeds) + 1), height=3.8)
    axes = np.atleast_1d(axes)
    kmax = max(cfg["counts"])
    for ax, v0 in zip(axes, speeds):
        for c, tau in zip(COLORS, taus):
            for (k, pl), ls in (((0, "none"), "-"), ((kmax, "connected"), "--"),
                                ((kmax, "random"), ":")):
                t, d = res["curves"][(v0, tau, k, pl)]
                ax.plot(t, d, ls, color=c, lw=1,
                        label=f"τ={tau}, " + ("unweighted" if k == 0 else f"K={k} {pl}"))
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("⟨T⟩ (steps)")
        ax.set_ylabel("⟨d⟩ (R)")
        ax.set_title(f"v0 = {v0:g}, w = {WEIGHT:g}", fontsize=9)
        ax.legend(fontsize=6)
    ax = axes[-1]
    for c, tau in zip(COLORS, taus):
        for w, m in ((1.0, "o-"), (WEIGHT, "s--")):
            a = [res["alpha"][(k, w, tau)] for k in cfg["counts"]]
            ax.errorbar(cfg["counts"], [x[0] for x in a], [x[1] for x in a], fmt=m, ms=4,
                        capsize=2, color=c, label=f"τ={tau}, w={w:g}")
    ax.set_xscale("log")
    ax.set_xlabel("K (biased leaders)")
    ax.set_ylabel("α")
    ax.legend(fontsize=6)
    label_panels(axes)
    return save(fig, path)


STUDY = register(StudyDef(
    "superspreaders", 9, "Superspreaders: a few heavily weighted, well-connected agents",
    "Outlook (Sec. VII, paragraph 2)", EXPECTATION, SIZES, tasks, compute, claims, plot,
    "Sec. V hold setup (N = 10³, L_F = 20, η = 0, central leader turned by φ = 0.1 and held; "
    "v0 = 0 and 0.5, τ = 0 and 5) with K = 1, 5, 20 agents weighted w = 20 in their neighbours' "
    "sums (weights = list), placed at random or at the K best-connected positions at t = 0: "
    "arrival times and the dispersion slope against the unweighted flock with the same seeds. "
    "The same K as the biased leaders of Sec. VI (N = 10³, ρ0 = 4, η = 0.1) with weight 20 or "
    "1: α from antithetic ±σ branches, Var κ at σ = 0.",
    readings=("Cost of `--full`: 66 × the particle-steps of `--quick` (1.4·10¹⁰), ≈ 25 min on an "
              "idle 2-core machine (`--quick`: 43 CPU-seconds).",)))
