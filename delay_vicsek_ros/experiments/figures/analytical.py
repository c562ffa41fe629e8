"""Appendix, Fig. 9 (AnalyticalModel): the exactly solvable mean-field model.

Iterations of Eqs. (A1)-(A2) and the closed forms come from :mod:`delay_vicsek_ros.theory`
(``analytical_model``; see its NOTES.md for the derivations). The paper does not give N, η, φ
for Fig. 9: we use Sec. VI's N = 10³, η = 0.1 (φ = 3 to resolve the mean; ⟨κ⟩ ∝ φ), and repeat
the mean at N = 5, where the paper's Eq. (anal) and the exact mean differ visibly.
"""
from __future__ import annotations

import math

import numpy as np

from ..claims import Claim, fmt, verdict_bool
from ..plotting import label_panels, panels, save
from .registry import FigureDef, register

PAPER_A, PAPER_B = 0.17, 0.93

SIZES = {
    "smoke": {"n": 1000, "small_n": 5, "delays": (0, 1, 2, 3, 5), "steps": 20000,
              "realizations": 2, "noise": 0.1, "turn_angle": 3.0, "seed": 9},
    "quick": {"n": 1000, "small_n": 5, "delays": (0, 1, 2, 3, 5, 8, 12, 16, 20),
              "steps": 200000, "realizations": 4, "noise": 0.1, "turn_angle": 3.0, "seed": 9},
    "full": {"n": 1000, "small_n": 5, "delays": tuple(range(21)), "steps": 5000000,
             "realizations": 8, "noise": 0.1, "turn_angle": 3.0, "seed": 9},
}


def tasks(cfg) -> dict:
    return {}


def compute(cfg, runs) -> dict:
    from ...theory import analytical_model

    rng = np.random.default_rng(cfg["seed"])
    workers = cfg.get("_jobs")
    big = analytical_model(rng, n_particles=cfg["n"], delays=cfg["delays"],
                           turn_angle=cfg["turn_angle"], noise=cfg["noise"], steps=cfg["steps"],
                           realizations=cfg["realizations"], workers=workers)
    small = analytical_model(rng, n_particles=cfg["small_n"], delays=cfg["delays"],
                             turn_angle=min(0.5, cfg["turn_angle"]), noise=cfg["noise"],
                             steps=cfg["steps"], realizations=cfg["realizations"],
                             workers=workers)
    return {"big": big, "small": small}


SHOW = (0, 1, 2, 5, 10, 20)


def _pick(delays, *cols):
    """Rows of the delays shown in the text (all of them stay in the JSON values)."""
    keep = [i for i, t in enumerate(delays) if t in SHOW] or list(range(len(delays)))
    return [[c[i] for i in keep] for c in (delays, *cols)]


def _z(sim, err, ref):
    return (sim - ref) / err if err > 0 else math.nan


def claims(cfg, res) -> list:
    out = []
    for key in ("big", "small"):
        r = res[key]
        n = r.n_particles
        zp = [_z(m, e, p) for m, e, p in zip(r.mean, r.mean_stderr, r.mean_paper)]
        ze = [_z(m, e, x) for m, e, x in zip(r.mean, r.mean_stderr, r.mean_exact)]
        bad = [t for t, z in zip(r.delays, zp) if abs(z) > 4]
        out.append(Claim(
            f"⟨κ⟩ = σ/((N−1)/N + τ) (Eq. anal) agrees with iterations of (A1)-(A2) (Fig. 9a); "
            f"N = {n}.", "σ/((N−1)/N + τ)",
            "iteration/paper: " + ", ".join(f"τ={t}: {fmt(m / p, 4)}" for t, m, p in
                                            zip(*_pick(r.delays, r.mean, r.mean_paper)))
            + f"; max |z| vs paper {fmt(max(abs(z) for z in zp), 2)}, vs exact "
            f"σ/(1 + τ(N−1)/N) {fmt(max(abs(z) for z in ze), 2)}",
            "agrees" if not bad else "disagrees",
            ("the paper's formula is off except at τ = 1 (weights of M_∞ swapped, theory NOTES "
             "§3); its error (τ−1)/(N + τ(N−1)) is invisible at N = 10³" if n < 100 else
             "at N = 10³ the paper's and the exact formula differ by ≤ 0.1 %: not resolved")
            + f"; z = (iteration − formula)/SE, {r.realizations} × {r.steps} steps per τ",
            {"n": n, "delays": r.delays, "mean": r.mean, "mean_err": r.mean_stderr,
             "paper": r.mean_paper, "exact": r.mean_exact}))
    r = res["big"]
    a, b = r.fit_simulation.a, r.fit_simulation.b
    ae, be = r.fit_exact.a, r.fit_exact.b
    out.append(Claim(
        "Var κ(τ) is well described by a τ/(τ + b), a = 0.17, b = 0.93 (Fig. 9b).",
        "a = 0.17, b = 0.93",
        f"N = {r.n_particles}, η = {r.noise:g}: fit to the iterations a = {fmt(a)}, b = {fmt(b)}; "
        f"to the exact variance a = {fmt(ae)}, b = {fmt(be)}",
        "reading",
        "N, η of Fig. 9 are not stated; the exact variance is a(τ+c)/(τ+b′) with a = N⟨ξ̂²⟩, "
        "b′ = N/(N−1): b = 0.93 needs N ≈ 11 and then a = 0.17 needs η ≈ 0.236 (theory NOTES §7)",
        {"fit_simulation": [a, b], "fit_exact": [ae, be]}))
    ok = np.isfinite(r.variance_stderr) & (r.variance_stderr > 0) & (r.delays > 0)
    fitted = a * r.delays / (r.delays + b)
    dev = np.abs(fitted[ok] / r.variance[ok] - 1)
    out.append(Claim(
        "... 'well described' by that form.", "good fit",
        f"max |fit/iteration − 1| over τ ≥ 1: {fmt(100 * dev.max(), 2)} %",
        verdict_bool(bool(dev.max() < 0.1)), "'agrees' below 10 %", {}))
    zs = [_z(v, e, p) for v, e, p in zip(r.variance, r.variance_stderr, r.variance_paper)]
    zx = [_z(v, e, x) for v, e, x in zip(r.variance, r.variance_stderr, r.variance_exact)]
    out.append(Claim(
        "(Δκ)² = (N²−2N+2)/N² · η²/(3(τ+1)) · R₁₁ with R = M_∞ᵀM_∞ + 2S − M_∞ᵀS − SM_∞.",
        "R₁₁ formula",
        "paper/iteration: " + ", ".join(f"τ={t}: {fmt(p / v, 3)}" for t, p, v in
                                        zip(*_pick(r.delays, r.variance_paper, r.variance)))
        + f"; exact closed form: max |z| {fmt(np.nanmax(np.abs(zx)), 2)}",
        "disagrees" if np.nanmax(np.abs(zs)) > 4 else "agrees",
        "S diverges; read as the limit of the printed combination the formula is right only at "
        "τ = 0 (ratio → (τ+2)/6); the correct closed form is ⟨ξ̂²⟩N(1+τ(N−1))/(N+τ(N−1)) "
        "(theory NOTES §4-5)", {"paper": r.variance_paper, "exact": r.variance_exact,
                                "simulation": r.variance, "err": r.variance_stderr}))
    return out


def plot(cfg, res, path) -> str:
    fig, axes = panels(1, 3, width=13, height=3.8)
    for ax, key in ((axes[0], "big"), (axes[1], "small")):
        r = res[key]
        t = r.delays.astype(float)
        ax.errorbar(t, r.mean, r.mean_stderr, fmt="o", ms=4, label="iteration of (A1)-(A2)")
        ax.plot(t, r.mean_paper, "--", label="paper σ/((N−1)/N+τ)")
        ax.plot(t, r.mean_exact, "-", lw=0.9, label="exact σ/(1+τ(N−1)/N)")
        ax.set_yscale("log")
        ax.set_xlabel("τ")
        ax.set_ylabel("⟨κ⟩")
        ax.set_title(f"mean, N = {r.n_particles}, φ = {r.turn_angle:g}", fontsize=9)
        ax.legend(fontsize=7)
    r = res["big"]
    t = r.delays.astype(float)
    tt = np.linspace(0, t.max(), 200)
    ax = axes[2]
    ax.errorbar(t, r.variance, r.variance_stderr, fmt="o", ms=4, label="iteration")
    ax.plot(t, r.variance_exact, "-", lw=0.9, label="exact")
    a, b = r.fit_simulation.a, r.fit_simulation.b
    ax.plot(tt, a * tt / (tt + b), "--", label=f"fit a τ/(τ+b): a={fmt(a)}, b={fmt(b, 2)}")
    ax.plot(t, r.variance_paper, ":", label="paper R₁₁ formula")
    ax.set_ylim(0, 1.3 * np.nanmax(r.variance_exact))
    ax.set_xlabel("τ")
    ax.set_ylabel("(Δκ)²")
    ax.set_title(f"variance, N = {r.n_particles}, η = {r.noise:g}", fontsize=9)
    ax.legend(fontsize=7)
    label_panels(axes)
    return save(fig, path)


FIGURE = register(FigureDef(
    "AnalyticalModel", "Fig. 9, Appendix", "Mean-field model: ⟨κ⟩ and Var κ vs τ",
    SIZES, tasks, compute, claims, plot,
    ("N = 10³, η = 0.1 (Sec. VI's values; Fig. 9's are not stated), φ = 3 (N = 5: φ = 0.5); "
     "history θ = 0 for t ≤ 0; burn-in of 10 relaxation times (theory.default_burn_in).",)))
