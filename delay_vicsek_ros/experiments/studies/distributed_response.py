"""Study 2: linear response with distributed delays (Sec. VI setup; theory: NOTES.md §10).

The LinearResp setup (``linear_response``: N = 10³ periodic at ρ0 = 4, η = 0.1, v0 = 0.5,
N_L = 50 random leaders biased after t_I) at a fixed mean delay τ̄, with per-particle delays
uniform on [τ̄ − w, τ̄ + w] of growing w, geometric delays of mean τ̄ and an exponential memory
kernel of mean τ̄; σ in the linear regime. α from the weighted fit ⟨κ⟩ = α σ through 0
(``analysis.response_slope``) over four σ > 0 with the χ² of the line, Var κ at σ = 0
(``ensemble.curvature_analysis``). Predictions (``theory.distributed_delays``): the mean-field
α = 1/(1 + τ̄(N−1)/N) whatever the spread (tested by z scores, the excess over mean field being
the effect), and Var κ of the linearised mean-heading recursion closed with the lag law of each
distribution (``curvature_variance_kernel``: an AR(K) of κ, the discrete Lyapunov equation).
"""
from __future__ import annotations

import math

import numpy as np

from ...analysis import response_slope
from ...params import load_config
from ...theory.distributed_delays import curvature_variance_kernel, response_distributed
from ..claims import Claim, fmt, pm
from ..ensemble import curvature_analysis
from ..plotting import COLORS, label_panels, panels, save
from ..tasks import Task
from .registry import StudyDef, register
from .reductions import REVISED, critical_z, homogeneity, z_test
from .variants import exponential_kernel, geometric_delays, lag_law, uniform_delays

SIGMAS = (0.0, 0.000625, 0.00125, 0.001875, 0.0025)
SIZES = {
    "smoke": {"n": 200, "mean": 5, "spreads": (0, 5), "sigmas": SIGMAS, "realizations": 2,
              "t_i": 500, "steps": 2000, "linear_max": 0.0025},
    "quick": {"n": 1000, "mean": 5, "spreads": (0, 1, 3, 5), "sigmas": SIGMAS, "realizations": 4,
              "t_i": 2000, "steps": 4500, "linear_max": 0.0025},
    "full": {"n": 1000, "mean": 5, "spreads": (0, 1, 2, 3, 4, 5), "sigmas": SIGMAS,
             "realizations": 10, "t_i": 10000, "steps": 30000, "linear_max": 0.0025},
}
#: family-wise level of the tests (Bonferroni over the distributions)
LEVEL = 0.05
#: the linear law ⟨κ⟩ = α σ is rejected at this p value of its χ²
LINEAR_P = 0.01
#: a collapse of Var κ: the one-delay value exceeds the spread one by more than this z (one-sided)
COLLAPSE_Z = 3.0

EXPECTATION = ("the Outlook asks for “a better understanding of the concomitant internal "
               "averaging” of distributed delays; the mean-field model of the Appendix, extended "
               "here (NOTES.md §10), predicts α = 1/(1 + τ̄(N−1)/N) for any spread at fixed mean "
               "delay τ̄")


def distributions(cfg) -> dict:
    m = cfg["mean"]
    out = {f"uniform w={w}": uniform_delays(m, w) for w in cfg["spreads"]}
    out["geometric"] = geometric_delays(m, 6 * m)
    out["exp. kernel"] = exponential_kernel(m)
    return out


def _params(cfg, keys, sigma, seed):
    n = cfg["n"]
    n_l = max(1, int(round(0.05 * n)))
    return load_config("linear_response", keys | {
        "n_particles": n, "n_leaders": n_l, "seed": seed, "turn_angle": sigma * n / n_l,
        "leader_start": cfg["t_i"], "steps": cfg["steps"]})


def tasks(cfg) -> dict:
    return {(name, sg, r): Task.of(_params(cfg, keys, sg, r))
            for name, keys in distributions(cfg).items() for sg in cfg["sigmas"]
            for r in range(cfg["realizations"])}


def alpha_of(stats: dict, sigmas, linear_max) -> tuple[float, float]:
    """α ± error from {σ: curvature_analysis} (σ > 0 only), weighted when every error is > 0."""
    a = _slope(stats, sigmas, linear_max)
    return float(a.alpha), float(a.alpha_error)


def _slope(stats: dict, sigmas, linear_max):
    nz = [s for s in sigmas if s > 0]
    means = [stats[s]["mean"] for s in nz]
    errs = [stats[s]["mean_err"] for s in nz]
    ok = all(math.isfinite(e) and e > 0 for e in errs)
    return response_slope(nz, means, errs if ok else None, linear_max_sigma=linear_max)


def linearity_p(chi2_reduced: float, points: int) -> float:
    """p value of the χ² of the fit through the origin (points − 1 degrees of freedom)."""
    from scipy.stats import chi2

    if points < 2 or not math.isfinite(chi2_reduced):
        return math.nan
    return float(chi2.sf(chi2_reduced * (points - 1), points - 1))


def lag_weights(cfg, keys: dict) -> np.ndarray:
    """The lag law the linear theory closes with (``variants.lag_law`` of the study's run)."""
    return lag_law(_params(cfg, keys, 0.0, 0))


def variance_theory(cfg, keys: dict) -> float:
    """Var κ of the linearised mean-heading recursion (``theory.distributed_delays``,
    ``curvature_variance_kernel``): own weight 1/(1 + n̄), n̄ = ρ0 π R² (N−1)/N the mean number
    of metric neighbours, ⟨ξ̂²⟩ = η²/(3N) (N independent uniform noises)."""
    p = _params(cfg, keys, 0.0, 0)
    n = p.n_particles
    nbar = p.density * math.pi * p.radius ** 2 * (n - 1) / n
    return curvature_variance_kernel(lag_weights(cfg, keys), 1.0 / (1.0 + nbar),
                                     p.noise ** 2 / (3.0 * n))


def compute(cfg, runs) -> dict:
    dists = distributions(cfg)
    out = {"names": list(dists), "alpha": {}, "var": {}, "var_theory": {}, "linearity": {},
           "kappa": {}, "prediction": response_distributed(cfg["n"], cfg["mean"])}
    for name in out["names"]:
        st = {sg: curvature_analysis([runs[(name, sg, r)] for r in range(cfg["realizations"])],
                                     sg) for sg in cfg["sigmas"]}
        fit = _slope(st, cfg["sigmas"], cfg["linear_max"])
        out["alpha"][name] = (float(fit.alpha), float(fit.alpha_error))
        out["linearity"][name] = {"chi2_reduced": float(fit.chi2_reduced),
                                  "points": int(fit.n_points),
                                  "p": linearity_p(fit.chi2_reduced, fit.n_points)}
        out["kappa"][name] = [(sg, st[sg]["mean"], st[sg]["mean_err"]) for sg in cfg["sigmas"]]
        out["var"][name] = (st[0.0]["var"], st[0.0]["var_err"]) if 0.0 in st else (math.nan,) * 2
        out["var_theory"][name] = variance_theory(cfg, dists[name])
    return out


CRITERION = (f"two-sided z test of each α (each spread, geometric, kernel) against the mean-field "
             f"prediction at family-wise level {LEVEL:g} (Bonferroni over the distributions): "
             "supported if no |z| exceeds the critical value and every 2 SE < 5 % of the "
             "prediction (resolved); not supported if some |z| exceeds it (the excess α/α_mf − 1 "
             "is the effect beyond mean field); inconclusive otherwise") + REVISED
CRITERION_FLAT = (f"χ² test that the α of all distributions share one value, at level {LEVEL:g}: "
                  "supported if p ≥ level, not supported if p < level; inconclusive if an "
                  "error is missing") + REVISED
CRITERION_LINEAR = (f"χ² test of ⟨κ⟩ = α σ through the origin over the ≥ 4 σ > 0 of the linear "
                    f"regime, for every distribution: supported if every p ≥ {LINEAR_P:g} "
                    f"(Bonferroni: p ≥ {LINEAR_P:g}/M for M distributions), not supported if "
                    "one is below; inconclusive with fewer than 4 σ values or missing "
                    "errors") + REVISED
CRITERION_COLLAPSE = (f"one-sided z test: supported if Var κ of one delay exceeds that of every "
                      f"distribution with a spread by more than z = {COLLAPSE_Z:g} (a collapse), "
                      f"not supported if for one it does not exceed it (z < {-COLLAPSE_Z:g} or "
                      "within ±z with 2 SE < 10 % of the value); inconclusive otherwise. The "
                      "linearised mean-heading theory (NOTES.md §10) is set beside it with the "
                      "ratio simulation/theory") + REVISED


def _alpha_claims(cfg, res) -> list:
    pred = res["prediction"]
    names = res["names"]
    a = res["alpha"]
    zc = critical_z(len(names), LEVEL)
    tests = {n: z_test(a[n][0], a[n][1], pred) for n in names}
    finite = all(math.isfinite(tests[n].z) for n in names)
    off = [n for n in names if math.isfinite(tests[n].z) and abs(tests[n].z) > zc]
    resolved = finite and all(2 * a[n][1] < 0.05 * pred for n in names)
    verdict = "not supported" if off else ("supported" if resolved else "inconclusive")
    rows = [Claim(
        f"At fixed mean delay τ̄ = {cfg['mean']}, does α equal the mean-field prediction for "
        "every delay distribution?",
        "α = 1/(1 + τ̄(N−1)/N) for any spread (mean field, NOTES.md §10)",
        f"α_mf = {fmt(pred, 4)}; " + "; ".join(
            f"{n}: {pm(*a[n])} (excess {fmt(100 * tests[n].relative, 2)} %, z = "
            f"{fmt(tests[n].z, 2)})" for n in names) + f"; critical |z| = {fmt(zc, 3)}",
        verdict,
        f"weighted fit ⟨κ⟩ = α σ through 0 over {sum(1 for s in cfg['sigmas'] if s > 0)} σ in "
        f"(0, {cfg['linear_max']:g}]; {cfg['realizations']} realizations of "
        f"{cfg['steps'] - cfg['t_i']} steps after t_I = {cfg['t_i']}; effect: excess over mean "
        "field in %",
        {"prediction": pred, "alpha": a, "z": {n: tests[n].z for n in names},
         "excess": {n: tests[n].relative for n in names}, "critical_z": zc}, CRITERION)]
    errs = [a[n][1] for n in names]
    if all(math.isfinite(e) and e > 0 for e in errs):
        h = homogeneity([a[n][0] for n in names], errs)
        flat = "supported" if h.p >= LEVEL else "not supported"
        text = (f"weighted mean α = {pm(h.mean, h.error)}, χ² = {fmt(h.chi2, 3)} on {h.dof} "
                f"dof, p = {fmt(h.p, 2)}; spread of α: {fmt(min(x[0] for x in a.values()), 3)} "
                f"… {fmt(max(x[0] for x in a.values()), 3)}")
    else:
        flat, text, h = "inconclusive", "errors missing", None
    rows.append(Claim(
        f"Is α the same for every delay distribution of mean τ̄ = {cfg['mean']} (flat in the "
        "spread)?", "mean field: α depends on the mean delay only (NOTES.md §10)", text, flat,
        "the χ² of the α values around their weighted mean",
        {"chi2": h.chi2 if h else math.nan, "p": h.p if h else math.nan}, CRITERION_FLAT))
    lin = res["linearity"]
    pts = min(lin[n]["points"] for n in names)
    ps = [lin[n]["p"] for n in names]
    if pts < 4 or not all(math.isfinite(x) for x in ps):
        lv = "inconclusive"
    else:
        lv = "supported" if min(ps) >= LINEAR_P / len(names) else "not supported"
    rows.append(Claim(
        "Is ⟨κ⟩ linear in σ over the fitted range (the linear regime)?",
        "⟨κ⟩ = α σ for σ τ̄ ≪ 1 (Sec. VI)",
        "; ".join(f"{n}: χ²/dof = {fmt(lin[n]['chi2_reduced'], 3)}, p = {fmt(lin[n]['p'], 2)}"
                  for n in names) + f" ({pts} σ values each)",
        lv, "the fit through the origin weighted by the SE of ⟨κ⟩ at each σ",
        {"linearity": lin}, CRITERION_LINEAR))
    return rows


def _collapse_claim(cfg, res) -> list:
    names = res["names"]
    v, th = res["var"], res["var_theory"]
    one = names[0]                               # uniform w=0: the one delay τ̄
    spread = [n for n in names if n != one]
    zs = {n: z_test(v[one][0], v[one][1], v[n][0], v[n][1]).z for n in spread}
    if any(not math.isfinite(z) for z in zs.values()):
        verdict = "inconclusive"
    elif all(z > COLLAPSE_Z for z in zs.values()):
        verdict = "supported"
    elif any(z < -COLLAPSE_Z or (abs(z) <= COLLAPSE_Z and 2 * v[n][1] < 0.1 * v[n][0])
             for n, z in zs.items()):
        verdict = "not supported"
    else:
        verdict = "inconclusive"
    ratio = {n: v[n][0] / th[n] if th[n] > 0 else math.nan for n in names}
    fac = {n: (v[one][0] / v[n][0], v[one][0] / v[n][0] * math.hypot(
        v[one][1] / v[one][0], v[n][1] / v[n][0])) for n in spread}
    return [Claim(
        f"Does Var κ (σ = 0) collapse when the delays spread (τ̄ = {cfg['mean']}), and does the "
        "linearised mean-heading theory predict it?",
        "no prediction in the paper; linear theory: NOTES.md §10 (AR(K) of κ, discrete Lyapunov "
        "equation)",
        "; ".join(f"{n}: {pm(*v[n])}, theory {fmt(th[n], 3)} (sim/theory "
                  f"{fmt(ratio[n], 3)})" + (f", collapse ×{pm(*fac[n])} (theory ×"
                                            f"{fmt(th[one] / th[n], 3)}), z = {fmt(zs[n], 3)}"
                                            if n in zs else "") for n in names),
        verdict,
        "(Δκ)² after t_I, SEM over realizations; theory: own weight 1/(1 + n̄), n̄ = ρ0πR²(N−1)/N, "
        "⟨ξ̂²⟩ = η²/(3N), the lag law of each distribution (per-particle delays: annealed)",
        {"var": v, "theory": th, "ratio": ratio, "z": zs}, CRITERION_COLLAPSE)]


def claims(cfg, res) -> list:
    return _alpha_claims(cfg, res) + _collapse_claim(cfg, res)


def plot(cfg, res, path) -> str:
    fig, axes = panels(1, 2, width=10, height=3.6)
    names = res["names"]
    x = np.arange(len(names))
    for ax, key, lab in ((axes[0], "alpha", "α"), (axes[1], "var", "Var κ (σ = 0)")):
        y = [res[key][n][0] for n in names]
        e = [res[key][n][1] for n in names]
        ax.errorbar(x, y, e, fmt="o", ms=5, capsize=3, color=COLORS[0])
        ax.set_xticks(x)
        ax.set_xticklabels(names, rotation=30, fontsize=7)
        ax.set_ylabel(lab)
    axes[0].axhline(res["prediction"], color=COLORS[1], ls="--", lw=1,
                    label="mean field 1/(1 + τ̄(N−1)/N)")
    axes[0].legend(fontsize=7)
    if res.get("var_theory"):
        axes[1].plot(x, [res["var_theory"][n] for n in names], "s", mfc="none", ms=7,
                     color=COLORS[1], label="linear theory (NOTES.md §10)")
        axes[1].set_yscale("log")
        axes[1].legend(fontsize=7)
    axes[0].set_title(f"τ̄ = {cfg['mean']}, N = {cfg['n']}", fontsize=9)
    label_panels(axes)
    return save(fig, path)


STUDY = register(StudyDef(
    "distributed_response", 2, "Linear response with distributed delays",
    "Sec. VI, Outlook; theory NOTES.md §10", EXPECTATION, SIZES, tasks, compute, claims, plot,
    "LinearResp setup (N = 10³, ρ0 = 4, η = 0.1, v0 = 0.5, N_L = 50 random leaders biased after "
    "t_I) at mean delay τ̄ = 5 with per-particle delays uniform on [τ̄ − w, τ̄ + w], geometric of "
    "mean τ̄ and an exponential kernel of mean τ̄; α from the weighted fit ⟨κ⟩ = α σ over four σ "
    "in (0, 0.0025] with the χ² of the line, Var κ at σ = 0, errors over independent "
    "realizations; α against the mean-field α of NOTES.md §10 by z scores (Bonferroni over the "
    "distributions), the excess over mean field reported as the effect; Var κ against the "
    "linearised mean-heading recursion (own weight 1/(1 + n̄), the lag law of each distribution, "
    "stationary variance from the discrete Lyapunov equation, NOTES.md §10)."))
