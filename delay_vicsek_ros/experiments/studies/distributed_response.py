"""Study 2: linear response with distributed delays (Sec. VI setup; theory: NOTES.md §10).

The LinearResp setup (``linear_response``: N = 10³ periodic at ρ0 = 4, η = 0.1, v0 = 0.5,
N_L = 50 random leaders biased after t_I) at a fixed mean delay τ̄, with per-particle delays
uniform on [τ̄ − w, τ̄ + w] of growing w, geometric delays of mean τ̄ and an exponential memory
kernel of mean τ̄; σ in the linear regime. α from the weighted fit ⟨κ⟩ = α σ through 0
(``analysis.response_slope``), Var κ at σ = 0 (``ensemble.curvature_analysis``). Prediction
(``theory.distributed_delays``): the mean-field α = 1/(1 + τ̄(N−1)/N) whatever the spread.
"""
from __future__ import annotations

import math

import numpy as np

from ...analysis import response_slope
from ...params import load_config
from ...theory.distributed_delays import response_distributed
from ..claims import Claim, close, fmt, pm
from ..ensemble import curvature_analysis
from ..plotting import COLORS, label_panels, panels, save
from ..tasks import Task
from .registry import StudyDef, _register
from .variants import (DISTRIBUTED_DELAY_KEYS, KERNEL_KEYS, exponential_kernel,
                       geometric_delays, uniform_delays)

SIGMAS = (0.0, 0.00125, 0.0025)
SIZES = {
    "smoke": {"n": 200, "mean": 5, "spreads": (0, 5), "sigmas": SIGMAS, "realizations": 2,
              "t_i": 500, "steps": 2000, "linear_max": 0.0025},
    "quick": {"n": 1000, "mean": 5, "spreads": (0, 1, 3, 5), "sigmas": SIGMAS, "realizations": 4,
              "t_i": 2000, "steps": 4500, "linear_max": 0.0025},
    "full": {"n": 1000, "mean": 5, "spreads": (0, 1, 2, 3, 4, 5), "sigmas": SIGMAS,
             "realizations": 10, "t_i": 10000, "steps": 30000, "linear_max": 0.0025},
}
REL = 0.15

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
    nz = [s for s in sigmas if s > 0]
    means = [stats[s]["mean"] for s in nz]
    errs = [stats[s]["mean_err"] for s in nz]
    ok = all(math.isfinite(e) and e > 0 for e in errs)
    a = response_slope(nz, means, errs if ok else None, linear_max_sigma=linear_max)
    return float(a.alpha), float(a.alpha_error)


def compute(cfg, runs) -> dict:
    out = {"names": list(distributions(cfg)), "alpha": {}, "var": {},
           "prediction": response_distributed(cfg["n"], cfg["mean"])}
    for name in out["names"]:
        st = {sg: curvature_analysis([runs[(name, sg, r)] for r in range(cfg["realizations"])],
                                     sg) for sg in cfg["sigmas"]}
        out["alpha"][name] = alpha_of(st, cfg["sigmas"], cfg["linear_max"])
        out["var"][name] = (st[0.0]["var"], st[0.0]["var_err"]) if 0.0 in st else (math.nan,) * 2
    return out


CRITERION = (f"supported if every α (each spread, geometric, kernel) is within max(2 SE, "
             f"{int(REL * 100)} %) of the mean-field prediction with 2 SE < {int(REL * 100)} % "
             "of it (resolved); not supported if one is outside "
             f"and its 2 SE < {int(REL * 100)} % of the prediction (resolved); inconclusive "
             "otherwise")


def claims(cfg, res) -> list:
    pred = res["prediction"]
    names = res["names"]
    a = res["alpha"]
    ok = [close(a[n][0], pred, a[n][1], rel=REL) for n in names]
    resolved = [not o and math.isfinite(a[n][1]) and 2 * a[n][1] < REL * pred
                for o, n in zip(ok, names)]
    out = [Claim(
        f"At fixed mean delay τ̄ = {cfg['mean']}, is the linear response α independent of how "
        "the delays are distributed (mean-field prediction)?",
        "α = 1/(1 + τ̄(N−1)/N) for any spread (mean field, NOTES.md §10)",
        f"α_mf = {fmt(pred, 4)}; " + ", ".join(f"{n}: {pm(*a[n])}" for n in names),
        "supported" if all(ok) and all(math.isfinite(a[n][1]) and 2 * a[n][1] < REL * pred
                                       for n in names)
        else ("not supported" if any(resolved) else "inconclusive"),
        f"weighted fit ⟨κ⟩ = α σ over 0 < σ ≤ {cfg['linear_max']:g}; {cfg['realizations']} "
        f"realizations of {cfg['steps'] - cfg['t_i']} steps after t_I = {cfg['t_i']}",
        {"prediction": pred, "alpha": a}, CRITERION)]
    v = res["var"]
    out.append(Claim(
        f"Var κ at σ = 0 against the delay distribution (τ̄ = {cfg['mean']})",
        "no prediction (mean field: depends on the spread, NOTES.md §10)",
        ", ".join(f"{n}: {pm(*v[n])}" for n in names), "info",
        "(Δκ)² after t_I, SEM over realizations", {"var": v}))
    return out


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
    axes[0].set_title(f"τ̄ = {cfg['mean']}, N = {cfg['n']}", fontsize=9)
    label_panels(axes)
    return save(fig, path)


STUDY = _register(StudyDef(
    "distributed_response", 2, "Linear response with distributed delays",
    "Sec. VI, Outlook; theory NOTES.md §10", EXPECTATION, SIZES, tasks, compute, claims, plot,
    DISTRIBUTED_DELAY_KEYS + KERNEL_KEYS,
    "LinearResp setup (N = 10³, ρ0 = 4, η = 0.1, v0 = 0.5, N_L = 50 random leaders biased after "
    "t_I) at mean delay τ̄ = 5 with per-particle delays uniform on [τ̄ − w, τ̄ + w], geometric of "
    "mean τ̄ and an exponential kernel of mean τ̄; α from ⟨κ⟩ = α σ (σ ≤ 0.0025), Var κ at σ = 0, "
    "errors over independent realizations; against the mean-field α of NOTES.md §10."))
