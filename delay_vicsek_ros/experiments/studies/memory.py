"""Study 8: the collective memory of the flock (Outlook; Conclusion; theory: NOTES.md §11).

The noisy polarized steady state of Sec. VI (``linear_response``: N = 10³ periodic at ρ0 = 4,
η = 0.1, v0 = 0.5, N_L = 50 random leaders) for τ = 0 … 20, per-particle delays uniform on
[2, 8] and an exponential memory kernel (both of mean 5). After the transient t_I, three
branches of one run (shared transient, same noise stream): bias 0 and ±σ on the leaders.

* u(t) = κ(t)/Φ̄² — the increment of the mean heading angle Θ (κ = Φ̄(t−1) × Φ̄(t) ≈ Φ² ΔΘ);
* C_κ(ℓ) of u in the unbiased branch (``analysis.autocovariance``; C_κ(0) = Var);
* D(t) = ⟨(Θ(s+t) − Θ(s))²⟩ (``analysis.increment_variance``): the heading diffuses, D → 2 D_r t;
  the memory time T_mem = 1/D_r is the decay time of ⟨cos(Θ(s+t) − Θ(s))⟩ = exp(−D/2),
  2 D_r from a line fit of D(t) on [t₁, t₂] (jackknife over runs);
* R(t) = [u₊(t) − u₋(t)]/(2σ) (``analysis.antithetic_response``): the step response of κ to
  the bias, i.e. the impulse response of Θ to a kick; R(∞) from its mean over the late window.

Theory (``theory.memory``, the local mean field with n = n̄ + 1, n̄ = ρ0 π R²): R(t) = h(t),
R(∞) = 1/(1 + g τ̄), T_mem = 2(1 + g τ̄)²/q with q = η²/(3N), evaluated on the same windows.
"""
from __future__ import annotations

import math

import numpy as np

from ...analysis import antithetic_response, autocovariance, increment_variance
from ...params import load_config
from ...theory.memory import (coupling, curvature_autocovariance_kernel,
                              heading_increment_variance, kernel_response, response_limit)
from ..claims import Claim, close, fmt, pm
from ..plotting import COLORS, label_panels, panels, save
from ..tasks import Task
from .registry import StudyDef, register
from .variants import exponential_kernel, uniform_delays

DENSITY = 4.0
NOISE = 0.1
SIGMA = 0.0025           # σ = φ N_L / N: the linear regime of Fig. 8
SIZES = {
    "smoke": {"n": 100, "delays": (0, 2), "extras": False, "runs": 2, "t_i": 200,
              "window": 300, "fit": (10, 60), "late": 0.5},
    "quick": {"n": 1000, "delays": (0, 1, 2, 5, 10, 20), "extras": True, "runs": 3,
              "t_i": 2000, "window": 2000, "fit": (100, 500), "late": 0.5},
    "full": {"n": 1000, "delays": (0, 1, 2, 5, 10, 20), "extras": True, "runs": 20,
             "t_i": 10000, "window": 20000, "fit": (500, 5000), "late": 0.5},
}
REL = 0.25

EXPECTATION = ("Outlook: “investigate more thoroughly the effects of time delay on the collective "
               "memory of the flock”; Conclusion: amplitude, period and decay time “(and thus "
               "system memory) all increase with growing delay”")


def configs(cfg) -> dict:
    """name -> (parameter keys, kernel w_k of the delays for the theory)."""
    out = {}
    for t in cfg["delays"]:
        w = np.zeros(t + 1)
        w[t] = 1.0
        out[f"τ={t}"] = (uniform_delays(t, 0), w)
    if cfg["extras"]:
        out["τ∈[2,8]"] = (uniform_delays(5, 3), np.r_[np.zeros(2), np.full(7, 1 / 7)])
        a = 5.0 / 6.0
        k = np.arange(400)
        w = (1 - a) * a ** k
        out["exp. kernel"] = (exponential_kernel(5), w / w.sum())
    return out


def _params(cfg, keys, sign, seed):
    n = cfg["n"]
    n_l = max(1, int(round(0.05 * n)))
    return load_config("linear_response", keys | {
        "n_particles": n, "n_leaders": n_l, "seed": seed, "density": DENSITY, "noise": NOISE,
        "turn_angle": sign * SIGMA * n / n_l, "leader_start": cfg["t_i"],
        "steps": cfg["t_i"] + cfg["window"]})


def tasks(cfg) -> dict:
    return {(name, s, r): Task.of(_params(cfg, keys, s, r))
            for name, (keys, _) in configs(cfg).items() for s in (-1, 0, 1)
            for r in range(cfg["runs"])}


def n_eff() -> float:
    """n = n̄ + 1 of the local mean field, n̄ = ρ0 π R² (R = 1)."""
    return 1.0 + DENSITY * math.pi


def _increments(s) -> np.ndarray:
    k = np.asarray(s["kappa"], dtype=float)
    phi = np.asarray(s["polarization"], dtype=float)
    ps = np.asarray(s["phi_steps"])
    p2 = float(np.mean(phi[ps >= int(s["start"])]) ** 2)
    return k / p2


def _slope(d, lo, hi):
    t = np.arange(d.size, dtype=float)
    sel = (t >= lo) & (t <= hi)
    return float(np.polyfit(t[sel], d[sel], 1)[0])


def heading_stats(u0: np.ndarray, fit) -> tuple[float, float, np.ndarray, np.ndarray]:
    """2 D_r (slope of D(t) on ``fit``) ± jackknife over runs, C_κ(ℓ), D(t)."""
    lo, hi = fit
    x = np.cumsum(u0, axis=1)
    d = increment_variance(x, hi)
    c = autocovariance(u0, hi)
    s = _slope(d, lo, hi)
    r = u0.shape[0]
    if r < 2:
        return s, math.nan, c, d
    jack = np.array([_slope(increment_variance(np.delete(x, i, axis=0), hi), lo, hi)
                     for i in range(r)])
    return s, float(math.sqrt((r - 1) / r * np.sum((jack - jack.mean()) ** 2))), c, d


def theory(name, w, cfg) -> dict:
    n = n_eff()
    q = NOISE ** 2 / (3.0 * cfg["n"])
    km = float(np.dot(np.arange(w.size), w))
    h = kernel_response(n, w, cfg["window"])
    late = int(cfg["late"] * cfg["window"])
    lo, hi = cfg["fit"]
    out = {"R_inf": response_limit(n, km), "R_window": float(h[late:].mean()),
           "R": h[1:], "mean_delay": km, "q": q,
           "T_mem": 2.0 * (1.0 + coupling(n) * km) ** 2 / q}
    if np.count_nonzero(w) == 1:
        c = curvature_autocovariance_kernel(n, int(np.flatnonzero(w)[0]), q, hi)
        out["slope_window"] = _slope(heading_increment_variance(c), lo, hi)
    # the prediction for what the fit window measures: 2/slope of the theory's D(t) on it
    # (the transient of a long delay still rises there); the asymptote where it is not computed
    out["T_mem_window"] = 2.0 / out["slope_window"] if "slope_window" in out else out["T_mem"]
    return out


def compute(cfg, runs) -> dict:
    out = {"names": list(configs(cfg)), "n_eff": n_eff(), "g": coupling(n_eff()), "rows": {}}
    late = int(cfg["late"] * cfg["window"])
    for name, (_, w) in configs(cfg).items():
        u = {s: np.stack([_increments(runs[(name, s, r)]) for r in range(cfg["runs"])])
             for s in (-1, 0, 1)}
        slope, slope_err, c, d = heading_stats(u[0], cfg["fit"])
        # κ[0] is κ(t_I), before the bias acts: lag ℓ of the heading's response is index ℓ
        rh, rh_err = antithetic_response(u[1], u[-1], SIGMA)
        resp, resp_err = rh[1:], rh_err[1:]
        pair = (u[1] - u[-1])[:, 1:] / (2 * SIGMA)
        r_late = pair[:, late:].mean(axis=1)
        r_inf = float(r_late.mean())
        r_inf_err = (float(r_late.std(ddof=1) / math.sqrt(r_late.size)) if r_late.size > 1
                     else math.nan)
        th = theory(name, w, cfg)
        q = th["q"]
        t_mem = 2.0 / slope if slope > 0 else math.nan
        t_err = 2.0 * slope_err / slope ** 2 if slope > 0 else math.nan
        einstein = slope / (q * r_inf) if r_inf > 0 else math.nan
        e_err = (abs(einstein) * math.hypot(slope_err / slope, r_inf_err / r_inf)
                 if r_inf > 0 and slope > 0 else math.nan)
        dc = (c[:-1] - c[1:]) / q
        r_kappa = np.diff(rh)                   # R_κ(ℓ) = R(ℓ) − R(ℓ−1), ℓ = 1, 2, ...
        frr = [float(r_kappa[k] / dc[k]) if abs(dc[k]) > 1e-12 * abs(c[0] / q) else math.nan
               for k in range(4)]
        out["rows"][name] = {
            "var": float(c[0]), "var_direct": float(np.var(u[0], axis=1).mean()),
            "C": c[:60], "D": d, "R": resp, "R_err": resp_err, "R_1": (float(resp[0]),
                                                                      float(resp_err[0])),
            "R_inf": (r_inf, r_inf_err), "slope": (slope, slope_err),
            "T_mem": (t_mem, t_err), "einstein": (einstein, e_err), "frr_lags": frr,
            "theory": th}
    return out


MEMORY_CRITERION = ("T_mem = 2/slope of D(t) on the fit window (jackknife SE over runs); "
                    "supported if T_mem at the largest τ exceeds T_mem at τ = 0 by more than "
                    "2 SE; not supported if it is below by more than 2 SE; inconclusive "
                    "otherwise")
SCALING_CRITERION = (f"supported if T_mem(τ)/T_mem(0) is within max(2 SE, {int(REL * 100)} %) "
                     "of the local mean field's ratio (its D(t) fitted on the same window; "
                     "→ (1 + g τ̄)²) for every delay configuration; not "
                     f"supported if one is outside with 2 SE < {int(REL * 100)} % of the "
                     "prediction; inconclusive otherwise")
RINF_CRITERION = (f"supported if R(∞) (mean of R over the late window, SE over pairs) is "
                  f"within max(2 SE, {int(REL * 100)} %) of the local mean field over the same "
                  "window for every configuration; not supported if one is outside with "
                  f"2 SE < {int(REL * 100)} % of it; inconclusive otherwise")
FRR_CRITERION = (f"the theory's statement: supported if X = 2D_r/(q R(∞)) is within max(2 SE, "
                 f"{int(REL * 100)} %) of 1 at τ = 0 and, at the largest τ, within max(2 SE, "
                 f"{int(REL * 100)} %) of 1/(1 + gτ) and below 1 by more than 2 SE; not "
                 "supported if X(0) or X(τ_max) is outside its band with 2 SE below "
                 f"{int(REL * 100)} % of the prediction; inconclusive otherwise")


def _ratio_err(a, b):
    v = a[0] / b[0]
    return v, abs(v) * math.hypot(a[1] / a[0], b[1] / b[0])


def _band(value, err, pred):
    ok = close(value, pred, err, rel=REL)
    resolved = math.isfinite(err) and 2 * err < REL * abs(pred)
    return ok, (not ok) and resolved


def claims(cfg, res) -> list:
    rows, names = res["rows"], res["names"]
    taus = [k for k in names if k.startswith("τ=")]
    first, last = rows[taus[0]], rows[taus[-1]]
    d = last["T_mem"][0] - first["T_mem"][0]
    e = math.hypot(last["T_mem"][1], first["T_mem"][1])
    e = e if math.isfinite(e) else math.inf
    out = [Claim(
        "Does the collective memory (the time T_mem = 1/D_r over which the mean heading forgets "
        "its direction) grow with the delay?", "memory “increases with growing delay”",
        ", ".join(f"{k}: T_mem {pm(*rows[k]['T_mem'])}" for k in names),
        "supported" if d > 2 * e else ("not supported" if d < -2 * e else "inconclusive"),
        f"D(t) fitted on {cfg['fit'][0]} ≤ t ≤ {cfg['fit'][1]}; {cfg['runs']} runs of "
        f"{cfg['window']} steps after t_I = {cfg['t_i']}; local mean field on the same window "
        "(asymptote 2(1 + g τ̄)²/q, q = η²/(3N)): " + ", ".join(
            f"{k}: {fmt(rows[k]['theory']['T_mem_window'])} "
            f"({fmt(rows[k]['theory']['T_mem'])})" for k in names), {}, MEMORY_CRITERION)]
    ok, bad = [], []
    txt = []
    for k in names:
        v, ve = _ratio_err(rows[k]["T_mem"], first["T_mem"])
        pred = rows[k]["theory"]["T_mem_window"] / first["theory"]["T_mem_window"]
        a, b = _band(v, ve, pred)
        ok.append(a)
        bad.append(b)
        txt.append(f"{k}: {pm(v, ve)} (theory {fmt(pred)})")
    out.append(Claim(
        "Does T_mem scale as (1 + g τ̄)² (local mean field, g = n̄/(n̄+1) = "
        f"{fmt(res['g'])}; on the fit window)?",
        "(theory NOTES.md §11)", ", ".join(txt),
        "supported" if all(ok) else ("not supported" if any(bad) else "inconclusive"),
        "ratios to τ = 0, errors propagated; theory: the local mean field's D(t) fitted on "
        "the same window (for the spread and the kernel its asymptote)", {}, SCALING_CRITERION))
    ok, bad, txt = [], [], []
    for k in names:
        pred = rows[k]["theory"]["R_window"]
        a, b = _band(*rows[k]["R_inf"], pred)
        ok.append(a)
        bad.append(b)
        txt.append(f"{k}: {pm(*rows[k]['R_inf'])} (theory {fmt(pred)}; ∞: "
                   f"{fmt(rows[k]['theory']['R_inf'])})")
    out.append(Claim(
        "Does the mean heading keep the fraction 1/(1 + g τ̄) of a kick (R(∞) = α)?",
        "(theory NOTES.md §11: W = O + g Σ O(t−j) is conserved)", ", ".join(txt),
        "supported" if all(ok) else ("not supported" if any(bad) else "inconclusive"),
        f"R(t) = step response of κ/Φ² to the bias ±σ, σ = {SIGMA:g}, antithetic pairs; late "
        f"window t ≥ {int(cfg['late'] * cfg['window'])}", {}, RINF_CRITERION))
    x0, xl = first["einstein"], last["einstein"]
    p_l = 1.0 / (1.0 + res["g"] * float(taus[-1][2:]))
    a0, b0 = _band(*x0, 1.0)
    al, bl = _band(*xl, p_l)
    below = math.isfinite(xl[1]) and xl[0] < 1 - 2 * xl[1]
    out.append(Claim(
        "Fluctuation–response in Einstein form, 2 D_r = q R(∞): holds at τ = 0, fails by the "
        "factor 1/(1 + gτ) for τ ≥ 1?", "(theory NOTES.md §11)",
        ", ".join(f"{k}: X = {pm(*rows[k]['einstein'])}" for k in names)
        + f"; predicted X(τ_max) = {fmt(p_l)}",
        "supported" if a0 and al and below else ("not supported" if b0 or bl
                                                 else "inconclusive"),
        "q = η²/(3N) (each particle's noise on the mean heading)", {}, FRR_CRITERION))
    out.append(Claim(
        "Lag by lag: R_κ(ℓ+1) / (−ΔC_κ(ℓ)/q), ℓ = 0..3 (constant iff R ∝ −dC/dt), and "
        "R(1) (the leaders' own turn: 1 for every τ)", "(theory: constant only for τ = 0, 1)",
        "; ".join(f"{k}: R(1) {pm(*rows[k]['R_1'])}, ratios "
                  + ", ".join(fmt(v) for v in rows[k]["frr_lags"]) for k in names),
        "info", "R_κ from the antithetic pairs (R_κ(ℓ) = R(ℓ) − R(ℓ−1) of the heading)", {}))
    return out


def _logbin(y: np.ndarray, first: int = 10, per_decade: int = 12):
    """(t, y) with y averaged over log-spaced bins of t ≥ ``first`` (t = 1, 2, ... for y[0..])."""
    t = np.arange(1, y.size + 1)
    edges = np.unique(np.round(np.logspace(np.log10(first), np.log10(y.size + 1),
                                           per_decade * 4)).astype(int))
    tb = list(t[:first - 1])
    yb = list(y[:first - 1])
    for lo, hi in zip(edges[:-1], edges[1:]):
        tb.append(0.5 * (lo + hi - 1))
        yb.append(float(y[lo - 1:hi - 1].mean()))
    return np.asarray(tb), np.asarray(yb)


def plot(cfg, res, path) -> str:
    fig, axes = panels(1, 4, width=16, height=3.8)
    names, rows = res["names"], res["rows"]
    for c, k in zip(COLORS * 2, names):
        r = rows[k]
        axes[0].plot(*_logbin(r["R"]), color=c, lw=0.9, label=k)
        axes[0].plot(*_logbin(r["theory"]["R"][: r["R"].size]), color=c, lw=0.8, ls=":")
        axes[1].plot(np.arange(r["C"].size), r["C"] / r["C"][0], color=c, lw=0.8, label=k)
        axes[2].plot(np.arange(r["D"].size), r["D"], color=c, lw=0.8, label=k)
    axes[0].set_xscale("log")
    axes[0].set_xlabel("t (steps after the bias)")
    axes[0].set_ylabel("R(t), log-binned (dotted: local mean field)")
    axes[1].set_xlabel("lag ℓ")
    axes[1].set_ylabel("C_κ(ℓ)/C_κ(0)")
    axes[2].set_xlabel("t")
    axes[2].set_ylabel("D(t) = ⟨(ΔΘ)²⟩")
    ks = [k for k in names if k.startswith("τ=")]
    ts = [float(k[2:]) for k in ks]
    tm = [rows[k]["T_mem"] for k in ks]
    axes[3].errorbar(ts, [v[0] for v in tm], [v[1] for v in tm], fmt="o", ms=4, capsize=2,
                     color=COLORS[0], label="measured")
    for key, ls, lab in (("T_mem_window", "-", "local mean field, fit window"),
                         ("T_mem", "--", "2(1 + gτ)²/q")):
        th = [rows[k]["theory"][key] for k in ks]
        axes[3].plot(ts, th, ls, color=COLORS[1], lw=1, label=lab)
    axes[3].set_xlabel("τ")
    axes[3].set_ylabel("T_mem = 1/D_r (steps)")
    axes[3].set_yscale("log")
    for ax in axes:
        ax.legend(fontsize=6)
    label_panels(axes)
    return save(fig, path)


STUDY = register(StudyDef(
    "memory", 8, "The collective memory of the flock: correlation, response and the delay",
    "Outlook (Sec. VII); Conclusion; theory NOTES.md §11", EXPECTATION, SIZES, tasks, compute,
    claims, plot,
    "Sec. VI steady state (N = 10³, ρ0 = 4, η = 0.1, v0 = 0.5, N_L = 50 random leaders) for "
    "τ = 0, 1, 2, 5, 10, 20, per-particle delays uniform on [2, 8] and an exponential kernel "
    "(mean 5). Three branches per run after t_I (bias 0, ±σ, σ = 0.0025; shared transient and "
    "noise): the autocovariance C_κ of the heading increments κ/Φ², the heading's mean-square "
    "change D(t) → 2D_r t and the memory time T_mem = 1/D_r (jackknife over runs), the impulse "
    "response R(t) of the heading from the antithetic pairs and R(∞); against the local mean "
    "field of NOTES.md §11 (n = ρ0π + 1) on the same windows, and the fluctuation–response "
    "relation in Einstein form.",
    readings=("Cost of `--full`: 58 × the particle-steps of `--quick` (1.2·10¹⁰), ≈ 12 min on an "
    "idle 2-core machine (`--quick`: 25 CPU-seconds).",)))
