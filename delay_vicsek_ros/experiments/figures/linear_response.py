"""Sec. VI, Fig. 8 (LinearResp): linear response of a periodic flock to biased leaders.

``linear_response``: N = 10³ in a periodic box at ρ0 = 4, v0 = 0.5, η = 0.1, aligned start; after
t_I the N_L = 0.05 N leaders (random, from the seed) get the bias φ of Eq. (15), σ = φ N_L/N;
κ(t) (Eq. 16) is averaged over the following steps. The paper: t_I = 10⁴, 2·10⁴ averaging steps,
10 realizations. The biases of one (τ, realization) branch off one shared unbiased transient
(:mod:`..tasks`).
"""
from __future__ import annotations

import math

import numpy as np

from ...analysis import response_slope
from ...theory.saturation import fit_saturation, saturation_model
from ...params import load_config
from ..claims import Claim, close, fmt, pm, verdict_bool, verdict_close
from ..ensemble import curvature_analysis
from ..plotting import COLORS, label_panels, panels, save
from ..tasks import Task
from .registry import FigureDef, register

SIGMAS = (0.0, 0.00125, 0.0025, 0.005, 0.01, 0.02)
PAPER_A, PAPER_B = 5.57, 0.5

SIZES = {
    "smoke": {"n": 200, "delays": (0, 5), "sigmas": (0.0, 0.0025, 0.005), "realizations": 2,
              "t_i": 500, "steps": 2000, "linear_max": 0.0025},
    "quick": {"n": 1000, "delays": (0, 1, 5, 20), "sigmas": SIGMAS, "realizations": 2,
              "t_i": 2000, "steps": 4500, "linear_max": 0.0025},
    "full": {"n": 1000, "delays": (0, 1, 5, 20), "sigmas": SIGMAS, "realizations": 10,
             "t_i": 10000, "steps": 30000, "linear_max": 0.0025},
}


def _params(cfg, tau: int, sigma: float, seed: int):
    n = cfg["n"]
    n_l = max(1, int(round(0.05 * n)))
    return load_config("linear_response", {
        "n_particles": n, "n_leaders": n_l, "delay": tau, "seed": seed,
        "turn_angle": sigma * n / n_l, "leader_start": cfg["t_i"], "steps": cfg["steps"]})


def tasks(cfg) -> dict:
    return {(tau, sg, r): Task.of(_params(cfg, tau, sg, r))
            for tau in cfg["delays"] for sg in cfg["sigmas"] for r in range(cfg["realizations"])}


def compute(cfg, runs) -> dict:
    stats, slopes = {}, {}
    phi_ti = {}
    for tau in cfg["delays"]:
        for sg in cfg["sigmas"]:
            summ = [runs[(tau, sg, r)] for r in range(cfg["realizations"])]
            stats[(tau, sg)] = curvature_analysis(summ, sg)
        s0 = [runs[(tau, 0.0, r)] for r in range(cfg["realizations"])]
        phi_ti[tau] = float(np.mean([np.interp(cfg["t_i"], s["phi_steps"], s["polarization"])
                                     for s in s0]))
        nz = [sg for sg in cfg["sigmas"] if sg > 0]
        means = [stats[(tau, sg)]["mean"] for sg in nz]
        errs = [stats[(tau, sg)]["mean_err"] for sg in nz]
        use_err = all(math.isfinite(e) and e > 0 for e in errs)
        slopes[tau] = response_slope(nz, means, errs if use_err else None,
                                     linear_max_sigma=cfg["linear_max"])
    taus = list(cfg["delays"])
    v0 = np.array([stats[(t, 0.0)]["var"] for t in taus])
    e0 = np.array([stats[(t, 0.0)]["var_err"] for t in taus])
    fit = None
    if sum(t > 0 for t in taus) >= 2:
        try:
            ok = np.isfinite(e0) & (e0 > 0)
            fit = fit_saturation(taus, v0, e0 if ok.all() else None)
        except ValueError:
            fit = None
    return {"stats": stats, "slopes": slopes, "fit": fit, "phi_ti": phi_ti,
            "delays": taus, "sigmas": list(cfg["sigmas"])}


def claims(cfg, res) -> list:
    taus, sigmas, st = res["delays"], res["sigmas"], res["stats"]
    n, r = cfg["n"], cfg["realizations"]
    n_avg = cfg["steps"] - cfg["t_i"]
    out = []
    rows, oks = [], []
    for t in taus:
        s = st[(t, 0.0)]
        g = s["gaussian"]
        if g is None:
            continue
        ok = abs(s["mean"]) <= 3 * s["mean_err"] and g["pvalue_thinned"] > 0.01
        oks.append(ok)
        rows.append(f"τ={t}: ⟨κ⟩ = {pm(s['mean'], s['mean_err'])}, KS {fmt(g['ks_thinned'], 2)}, "
                    f"p = {fmt(g['pvalue_thinned'], 2)}, skew {fmt(g['skew'], 2)}, "
                    f"kurt {fmt(g['excess_kurtosis'], 2)}")
    out.append(Claim(
        "σ = 0: the flock turns randomly, κ(t) is Gaussian with zero mean (Fig. 8a).",
        "Gaussian, ⟨κ⟩ = 0", "; ".join(rows), verdict_bool(oks),
        "tests on κ thinned to one sample per integrated autocorrelation time (the series is "
        "correlated); p: D'Agostino-Pearson K²; 'agrees' if |⟨κ⟩| ≤ 3 SE and p > 0.01",
        {"delays": taus}))
    rows, oks, vals = [], [], {}
    for t in taus:
        a = res["slopes"][t]
        exp = 1.0 / (1.0 + t)
        ok = close(a.alpha, exp, a.alpha_error, rel=0.15)
        oks.append(ok)
        vals[t] = (a.alpha, a.alpha_error)
        rows.append(f"τ={t}: α = {pm(a.alpha, a.alpha_error)} vs {fmt(exp)}")
    out.append(Claim(
        "Linear response ⟨κ⟩ = α σ with α ≈ (1 + τ)⁻¹ for small σ τ (Fig. 8b).",
        "α = 1/(1+τ)", "; ".join(rows), verdict_bool(oks),
        f"weighted fit through 0 over 0 < σ ≤ {cfg['linear_max']:g}; {r} realizations of "
        f"{n_avg} steps after t_I = {cfg['t_i']}; 'agrees' within 15 % or 2 SE",
        {"alpha": vals}))
    g = (n - 1) / n
    out.append(Claim(
        "Appendix: ⟨κ⟩ = σ/((N−1)/N + τ) (and the mean-field model's exact σ/(1 + τ(N−1)/N)).",
        "α = 1/((N−1)/N + τ)",
        ", ".join(f"τ={t}: paper {fmt(1 / (g + t), 4)}, exact m.f. {fmt(1 / (1 + g * t), 4)}, "
                  f"measured {fmt(vals[t][0], 3)}" for t in taus),
        "info", f"at N = {n} the three agree to {fmt(100 / n, 2)} %, below the error bars: the "
        "flock cannot tell them apart (AnalyticalModel does, at small N)", {}))
    top = sigmas[-1]
    ratios = {t: st[(t, top)]["response"] * (1 + t) for t in taus}
    low = {t: st[(t, sigmas[1])]["response"] * (1 + t) for t in taus} if len(sigmas) > 1 else {}
    xs, ys = [], []
    for t in taus:
        if t == 0:
            continue
        for sg in sigmas[1:]:
            xs.append(sg * t)
            ys.append(abs(st[(t, sg)]["response"] * (1 + t) - 1))
    from scipy.stats import spearmanr
    rho = float(spearmanr(xs, ys).statistic) if len(xs) > 2 else math.nan
    out.append(Claim(
        "The linear regime shrinks for long delays and large biases; α ≈ (1+τ)⁻¹ holds the "
        "better the smaller σ τ.", "deviation grows with σ τ",
        f"⟨κ⟩(1+τ)/σ at σ = {fmt(sigmas[1])}: " + ", ".join(f"τ={t}: {fmt(low[t], 2)}"
                                                          for t in taus)
        + f"; at σ = {fmt(top)}: " + ", ".join(f"τ={t}: {fmt(ratios[t], 2)}" for t in taus)
        + f"; Spearman ρ(σ τ, |⟨κ⟩(1+τ)/σ − 1|) = {fmt(rho, 2)}",
        verdict_bool([all(ratios[t] < low[t] for t in taus), rho > 0.3]),
        "ρ over τ > 0 and σ > 0 (for τ = 0, σ τ = 0 and the breakdown is driven by σ alone); "
        "'agrees' if the largest σ falls below the smallest for every τ and ρ > 0.3",
        {"spearman": rho}))
    rows, oks = [], []
    for t in taus:
        v0 = st[(t, 0.0)]["var"]
        rs = [(sg, st[(t, sg)]["var"] / v0) for sg in sigmas[1:] if sg <= cfg["linear_max"]]
        oks += [abs(x - 1) <= 0.2 for _, x in rs]
        rows.append(f"τ={t}: " + ", ".join(f"{fmt(x, 2)}" for _, x in rs))
    out.append(Claim(
        "The variance of κ stays constant as σ grows (Fig. 8c).", "Var κ(σ) = Var κ(0)",
        f"Var κ(σ)/Var κ(0) for σ ≤ {cfg['linear_max']:g}: " + "; ".join(rows)
        + f". At σ = {fmt(top)}: " + ", ".join(
            f"τ={t}: {fmt(st[(t, top)]['var'] / st[(t, 0.0)]['var'], 2)}" for t in taus),
        verdict_bool(oks), "'agrees' within 20 % in the linear regime", {}))
    fit = res["fit"]
    vs = {t: (st[(t, 0.0)]["var"], st[(t, 0.0)]["var_err"]) for t in taus}
    vtext = ", ".join(f"τ={t}: {pm(v, e)}" for t, (v, e) in vs.items())
    if fit is not None:
        out.append(Claim(
            "Var κ(τ) ≈ a τ/(τ + b) with a = 5.57, b = 0.5 (Fig. 8d).", "a = 5.57, b = 0.5",
            f"a = {pm(fit.a, fit.a_error)}, b = {pm(fit.b, fit.b_error)}; Var κ(σ = 0): {vtext}",
            "reading",
            f"|κ| ≤ 1, so a = 5.57 cannot be in plain units; read as 10⁻⁵ (a unit the figure "
            f"presumably shows) the measured a = {fmt(fit.a / 1e-5, 3)}·10⁻⁵ "
            + ("agrees" if close(fit.a / 1e-5, PAPER_A, fit.a_error / 1e-5, rel=0.2)
               else "disagrees") + f" with 5.57·10⁻⁵; b = {fmt(fit.b, 2)} vs 0.5 "
            + ("agrees" if close(fit.b, PAPER_B, fit.b_error, rel=0.3) else "disagrees"),
            {"a": fit.a, "a_err": fit.a_error, "b": fit.b, "b_err": fit.b_error,
             "var": {t: v for t, v in vs.items()}}))
    if 0 in taus:
        v, e = vs[0]
        eta = 0.1
        exp = eta ** 2 / (3 * n)
        out.append(Claim(
            "Without delay, Var κ ≈ ⟨Δθ_i²⟩/N = η²/(3N) (law of large numbers, Sec. VI).",
            f"η²/(3N) = {fmt(exp)}", f"Var κ(τ = 0, σ = 0) = {pm(v, e)}",
            verdict_close(v, exp, e, rel=0.15), "", {"var": v, "expected": exp}))
    out.append(Claim(
        "The flock has reached a highly ordered steady state at t_I.", "(highly aligned)",
        "Φ(t_I): " + ", ".join(f"τ={t}: {fmt(p, 4)}" for t, p in res["phi_ti"].items()),
        "info", f"t_I = {cfg['t_i']}", {}))
    return out


def plot(cfg, res, path) -> str:
    fig, axes = panels(2, 2, width=10, height=7)
    st, taus, sigmas = res["stats"], res["delays"], res["sigmas"]
    ax = axes[0]
    for c, t in zip(COLORS, taus[:2]):
        g = st[(t, 0.0)]["gaussian"]
        if g is None:
            continue
        ax.step(g["bin_centers"], g["density"], where="mid", color=c, lw=1, label=f"τ = {t}")
        ax.plot(g["bin_centers"], g["fitted"], "--", color=c, lw=0.9)
    ax.set_yscale("log")
    ax.set_xlabel("κ")
    ax.set_ylabel("P(κ), σ = 0")
    ax.set_title("curvature distribution (dashed: Gaussian fit)", fontsize=9)
    ax.legend(fontsize=7)
    s = np.array(sigmas)
    for c, t in zip(COLORS, taus):
        m = [st[(t, sg)]["mean"] for sg in sigmas]
        e = [st[(t, sg)]["mean_err"] for sg in sigmas]
        axes[1].errorbar(s, m, e, fmt="o", ms=3, capsize=2, color=c, label=f"τ = {t}")
        axes[1].plot(s, s / (1 + t), "-", color=c, lw=0.7)
        v = [st[(t, sg)]["var"] for sg in sigmas]
        ve = [st[(t, sg)]["var_err"] for sg in sigmas]
        axes[2].errorbar(s, v, ve, fmt="o-", ms=3, capsize=2, color=c, label=f"τ = {t}")
    axes[1].set_xlabel("σ")
    axes[1].set_ylabel("⟨κ⟩")
    axes[1].set_title("mean curvature (lines: σ/(1+τ))", fontsize=9)
    axes[1].legend(fontsize=7)
    axes[2].set_yscale("log")
    axes[2].set_xlabel("σ")
    axes[2].set_ylabel("(Δκ)²")
    axes[2].set_title("variance", fontsize=9)
    ax = axes[3]
    v0 = [st[(t, 0.0)]["var"] for t in taus]
    e0 = [st[(t, 0.0)]["var_err"] for t in taus]
    ax.errorbar(taus, v0, e0, fmt="o", ms=4, capsize=2, label="σ = 0")
    xs = np.linspace(0, max(taus), 200)
    if res["fit"] is not None:
        f = res["fit"]
        ax.plot(xs, saturation_model(xs, f.a, f.b), "-", lw=1,
                label=f"fit a τ/(τ+b): a = {fmt(f.a)}, b = {fmt(f.b, 2)}")
    ax.plot(xs, saturation_model(xs, PAPER_A * 1e-5, PAPER_B), ":", color="k", lw=1,
            label="paper a = 5.57·10⁻⁵, b = 0.5")
    ax.set_xlabel("τ")
    ax.set_ylabel("(Δκ)²")
    ax.set_title("variance vs delay", fontsize=9)
    ax.legend(fontsize=7)
    label_panels(axes)
    return save(fig, path)


FIGURE = register(FigureDef(
    "LinearResp", "Fig. 8, Sec. VI", "Linear response of the curvature to biased leaders",
    SIZES, tasks, compute, claims, plot,
    ("κ(t) = Φ̄(t−1) × Φ̄(t) averaged over t ≥ t_I; error bars are SEM over realizations (the "
     "paper's bars are the standard deviation, √R times larger);",
     "σ values chosen here (the paper does not list them): 0, 1.25, 2.5, 5, 10, 20 ·10⁻³.")))
