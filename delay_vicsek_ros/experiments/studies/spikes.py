"""Study 1: do distributed delays average out the spikes? (Conclusion.)

Sudden-turn setup of Fig. 3 (``sudden_turn``: N = 30, L_F = 6, v0 = 0.5, η = 0, kick φ = 1) at
mean delay τ̄ ∈ {5, 10}: one delay for all (spread 0, the paper), per-particle delays uniform on
[τ̄ − w, τ̄ + w] for growing w up to τ̄, geometric delays of mean τ̄, and an exponential memory
kernel of mean τ̄. Measured on the run-averaged Φ(t): the spike amplitude (largest one-step drop
in the window of first arrivals, ``reductions.spike_amplitude``), whether the period τ̄ + 1 shows
in the autocorrelation of dΦ/dt (``reductions.period_signal``), and t_R under the readings of
REPRODUCTION.md (``ensemble.relaxation_analysis``).
"""
from __future__ import annotations

import math

import numpy as np

from ...params import load_config
from ..claims import Claim, fmt, pm
from ..ensemble import READINGS, polarization_curve, relaxation_analysis
from ..plotting import COLORS, label_panels, panels, save
from ..tasks import Task
from .registry import StudyDef, _register
from .reductions import spike_ensemble
from .variants import (DISTRIBUTED_DELAY_KEYS, KERNEL_KEYS, exponential_kernel,
                       geometric_delays, uniform_delays)

SIZES = {
    "smoke": {"means": (5,), "spreads": (0.0, 1.0), "runs": 6, "steps": 200, "n_boot": 20},
    "quick": {"means": (5, 10), "spreads": (0.0, 0.25, 0.5, 1.0), "runs": 100, "steps": 600,
              "n_boot": 100},
    "full": {"means": (5, 10), "spreads": (0.0, 0.2, 0.4, 0.6, 0.8, 1.0), "runs": 1000,
             "steps": 600, "n_boot": 200},
}

EXPECTATION = ("“the spikes may be considered an artifact of choosing precisely the same delay "
               "time for all interactions. In practical applications, the time delay is more "
               "likely to be randomly distributed among the individuals, so that the spikes are "
               "expected to average out, at least to some extent.”")


def distributions(cfg, mean: int) -> dict:
    """name -> variant keys, for one mean delay: uniform spreads, geometric, exponential kernel."""
    out = {}
    for f in cfg["spreads"]:
        w = int(round(f * mean))
        out[f"uniform w={w}"] = uniform_delays(mean, w)
    out["geometric"] = geometric_delays(mean, 6 * mean)
    out["exp. kernel"] = exponential_kernel(mean)
    return out


def tasks(cfg) -> dict:
    out = {}
    for m in cfg["means"]:
        for name, keys in distributions(cfg, m).items():
            for s in range(cfg["runs"]):
                out[(m, name, s)] = Task.of(load_config(
                    "sudden_turn", keys | {"seed": s, "steps": cfg["steps"]}))
    return out


def compute(cfg, runs) -> dict:
    out = {"means": list(cfg["means"]), "stats": {}, "curves": {}}
    for m in cfg["means"]:
        for name in distributions(cfg, m):
            summ = [runs[(m, name, s)] for s in range(cfg["runs"])]
            rel = relaxation_analysis(summ, m, n_boot=cfg["n_boot"])
            curve = polarization_curve(summ)
            start = int(np.asarray(summ[0]["start"]))
            keep = curve["steps"] >= start
            t = (curve["steps"][keep] - start).astype(float)
            sp = spike_ensemble(t, curve["runs"][:, keep], m, window=2 * m + 2,
                                n_boot=cfg["n_boot"])
            out["stats"][(m, name)] = sp | {f"t_R_{r}": rel[f"t_R_{r}"] for r in READINGS} | {
                f"t_R_{r}_err": rel[f"t_R_{r}_err"] for r in READINGS}
            out["curves"][(m, name)] = (t, rel["mean"])
    return out


AMP_CRITERION = ("supported if the spike amplitude at the largest spread (or of the other "
                 "distribution) is below 1/3 of the one-delay amplitude by more than 2 standard "
                 "errors; not supported if it is above 1/3 of it by more than 2 standard errors; "
                 "inconclusive otherwise")
PERIOD_CRITERION = ("supported if the period τ̄ + 1 shows (local maximum of the autocorrelation "
                    "of dΦ/dt above the 2/√n band) with one delay but not at the largest spread; "
                    "not supported if it still shows there; inconclusive if it does not show "
                    "with one delay either")


def _amp_verdict(a0, e0, a, e) -> str:
    gap = a0 / 3.0 - a
    err = math.hypot(e0 / 3.0 if math.isfinite(e0) else 0.0, e if math.isfinite(e) else 0.0)
    if gap > 2 * err:
        return "supported"
    return "not supported" if -gap > 2 * err else "inconclusive"


def claims(cfg, res) -> list:
    out = []
    for m in res["means"]:
        names = list(distributions(cfg, m))
        st = {n: res["stats"][(m, n)] for n in names}
        base, widest = names[0], names[len(cfg["spreads"]) - 1]
        a0, e0 = st[base]["amplitude"], st[base]["amplitude_err"]
        out.append(Claim(
            f"Do per-particle delays spread uniformly on [τ̄ − w, τ̄ + w] average out the spikes "
            f"(τ̄ = {m})?", "the spikes average out, “at least to some extent”",
            "spike amplitude: " + ", ".join(
                f"{n}: {pm(st[n]['amplitude'], st[n]['amplitude_err'])}"
                for n in names[:len(cfg["spreads"])]),
            _amp_verdict(a0, e0, st[widest]["amplitude"], st[widest]["amplitude_err"]),
            f"largest one-step drop of the run-averaged Φ in 1 ≤ t ≤ 2τ̄ + 2; {cfg['runs']} runs, "
            "bootstrap errors", {"mean": m, "amplitude": {n: st[n]["amplitude"] for n in names},
                                 "amplitude_err": {n: st[n]["amplitude_err"] for n in names}},
            AMP_CRITERION))
        for other in names[len(cfg["spreads"]):]:
            out.append(Claim(
                f"Does the {other} distribution of delays (mean τ̄ = {m}) average out the "
                "spikes?", "the spikes average out, “at least to some extent”",
                f"spike amplitude {pm(st[other]['amplitude'], st[other]['amplitude_err'])} vs "
                f"one delay {pm(a0, e0)}",
                _amp_verdict(a0, e0, st[other]["amplitude"], st[other]["amplitude_err"]),
                "geometric: per-particle τ_i of mean τ̄; exp. kernel: every particle averages "
                "the neighbour sums with weights ∝ e^(−k/T) of mean τ̄",
                {"mean": m, "distribution": other}, AMP_CRITERION))
        shows0, showsw = st[base]["period_shows"], st[widest]["period_shows"]
        out.append(Claim(
            f"Does the period τ̄ + 1 = {m + 1} disappear from the autocorrelation of dΦ/dt "
            f"when the delays spread (τ̄ = {m})?", "no oscillation of period τ̄ + 1 left",
            ", ".join(f"{n}: r({m + 1}) = {fmt(st[n]['period_strength'], 2)}"
                      f"{' (shows)' if st[n]['period_shows'] else ''}, dominant period "
                      f"{fmt(st[n]['dominant_period'])}" for n in names),
            ("inconclusive" if not shows0 else ("not supported" if showsw else "supported")),
            f"2/√n band = {fmt(st[base]['band'], 2)}", {"mean": m}, PERIOD_CRITERION))
        out.append(Claim(
            f"t_R under the readings of REPRODUCTION.md against the delay distribution "
            f"(τ̄ = {m})", "(the paper: t_R(τ) = t_R(0) + τ for one delay)",
            "; ".join(f"{n}: " + ", ".join(f"{r} {pm(st[n][f't_R_{r}'], st[n][f't_R_{r}_err'])}"
                                           for r in READINGS) for n in names),
            "info", "bootstrap errors over runs", {"mean": m}))
    return out


def plot(cfg, res, path) -> str:
    ms = res["means"]
    fig, axes = panels(1, len(ms) + 1, width=4.3 * (len(ms) + 1), height=3.6)
    for ax, m in zip(axes, ms):
        for c, n in zip(COLORS, distributions(cfg, m)):
            t, y = res["curves"][(m, n)]
            sel = t <= 6 * (m + 1)
            ax.plot(t[sel], y[sel], color=c, lw=1.0, label=n)
        ax.set_xlabel("t")
        ax.set_ylabel("Φ(t)")
        ax.set_title(f"τ̄ = {m}, mean of {cfg['runs']} runs", fontsize=9)
        ax.legend(fontsize=6)
    ax = axes[-1]
    for c, m in zip(COLORS, ms):
        names = list(distributions(cfg, m))
        x = list(cfg["spreads"]) + [1.25, 1.5][:len(names) - len(cfg["spreads"])]
        y = [res["stats"][(m, n)]["amplitude"] for n in names]
        e = [res["stats"][(m, n)]["amplitude_err"] for n in names]
        ax.errorbar(x, y, e, fmt="o-", ms=4, capsize=2, color=c, label=f"τ̄ = {m}")
        ax.axhline(y[0] / 3, color=c, ls=":", lw=0.8)
    ax.set_xticks(list(cfg["spreads"]) + [1.25, 1.5])
    ax.set_xticklabels([f"{f:g}" for f in cfg["spreads"]] + ["geo", "kern"], fontsize=7)
    ax.set_xlabel("spread w/τ̄ (then geometric, exp. kernel)")
    ax.set_ylabel("spike amplitude (first drop of Φ)")
    ax.set_title("dotted: 1/3 of the one-delay amplitude", fontsize=9)
    ax.legend(fontsize=7)
    label_panels(axes)
    return save(fig, path)


STUDY = _register(StudyDef(
    "spikes", 1, "Do distributed delays average out the spikes?", "Conclusion (Sec. VII)",
    EXPECTATION, SIZES, tasks, compute, claims, plot,
    DISTRIBUTED_DELAY_KEYS + KERNEL_KEYS,
    "Sudden-turn setup of Fig. 3 (N = 30, L_F = 6, v0 = 0.5, η = 0, kick φ = 1) at mean delay "
    "τ̄ = 5 and 10; per-particle delays uniform on [τ̄ − w, τ̄ + w], geometric of mean τ̄, and an "
    "exponential memory kernel of mean τ̄. Spike amplitude = largest one-step drop of the "
    "run-averaged Φ(t) for 1 ≤ t ≤ 2τ̄ + 2 (bootstrap error over runs); the period τ̄ + 1 in "
    "the autocorrelation of dΦ/dt; t_R under the readings of REPRODUCTION.md."))
