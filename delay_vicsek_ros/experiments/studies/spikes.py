"""Study 1: do distributed delays average out the spikes? (Conclusion.)

Sudden-turn setup of Fig. 3 (``sudden_turn``: N = 30, L_F = 6, v0 = 0.5, η = 0, kick φ = 1) at
mean delay τ̄ ∈ {5, 10}: one delay for all (spread 0, the paper), per-particle delays uniform on
[τ̄ − w, τ̄ + w] for growing w up to τ̄, geometric delays of mean τ̄, and an exponential memory
kernel of mean τ̄. Measured on the run-averaged Φ(t): the spike amplitude (largest one-step drop
in the window of first arrivals, ``reductions.spike_amplitude``), whether the period τ̄ + 1 shows
in the autocorrelation of dΦ/dt (``reductions.period_signal``), the later echoes' strengths
and the spectral weight near 1/(τ̄ + 1) (``reductions.echo_strengths``, ``spectral_weight``),
and t_R under the readings of REPRODUCTION.md (``ensemble.relaxation_analysis``). Beside the
uniform spreads: laws with little or no weight at lag 0 (binomial, Erlang and gamma kernels).
"""
from __future__ import annotations

import math

import numpy as np

from ...params import load_config
from ..claims import Claim, fmt, pm
from ..ensemble import READINGS, polarization_curve, relaxation_analysis
from ..plotting import COLORS, label_panels, panels, save
from ..tasks import Task
from .registry import StudyDef, register
from .reductions import REVISED, critical_z, spike_ensemble, z_test
from .variants import (binomial_delays, erlang_kernel, exponential_kernel, gamma_kernel,
                       geometric_delays, lag_law, uniform_delays)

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
               "expected to average out, at least to some extent.” (Sec. VII); Sec. IV: the "
               "oscillations “represent a robust, time-local effect that does not vanish in large "
               "ensembles of particles, not even after averaging over the noise, unless one "
               "introduces sufficient dispersion in the reaction-time delays of the individual "
               "particles.”")
LEVEL = 0.05             # family-wise level of the z tests (Bonferroni)
ECHOES = (2, 3)          # the later echoes tested (k = 1 is the first arrival)


def distributions(cfg, mean: int) -> dict:
    """name -> variant keys, for one mean delay: uniform spreads, then the laws of other shapes
    (binomial on [1, 2τ̄ − 1], geometric, exponential, Erlang (3 stages) and gamma (shape 8)
    kernels), all of mean τ̄."""
    out = {}
    for f in cfg["spreads"]:
        w = int(round(f * mean))
        out[f"uniform w={w}"] = uniform_delays(mean, w)
    out[f"binomial w={mean - 1}"] = binomial_delays(mean, mean - 1)
    out["geometric"] = geometric_delays(mean, 6 * mean)
    out["exp. kernel"] = exponential_kernel(mean)
    out["Erlang kernel α=3"] = erlang_kernel(mean, 3)
    out["gamma kernel α=8"] = gamma_kernel(mean, 8.0)
    return out


def _run_params(cfg, keys, seed):
    return load_config("sudden_turn", keys | {"seed": seed, "steps": cfg["steps"]})


def tasks(cfg) -> dict:
    out = {}
    for m in cfg["means"]:
        for name, keys in distributions(cfg, m).items():
            for s in range(cfg["runs"]):
                out[(m, name, s)] = Task.of(_run_params(cfg, keys, s))
    return out


def compute(cfg, runs) -> dict:
    out = {"means": list(cfg["means"]), "stats": {}, "curves": {}}
    for m in cfg["means"]:
        for name, keys in distributions(cfg, m).items():
            summ = [runs[(m, name, s)] for s in range(cfg["runs"])]
            rel = relaxation_analysis(summ, m, n_boot=cfg["n_boot"])
            curve = polarization_curve(summ)
            start = int(np.asarray(summ[0]["start"]))
            keep = curve["steps"] >= start
            t = (curve["steps"][keep] - start).astype(float)
            sp = spike_ensemble(t, curve["runs"][:, keep], m, window=2 * m + 2,
                                n_boot=cfg["n_boot"])
            law = lag_law(_run_params(cfg, keys, 0))
            k = np.arange(law.size)
            sd = float(np.sqrt(np.sum(law * (k - np.sum(law * k)) ** 2)))
            out["stats"][(m, name)] = sp | {f"t_R_{r}": rel[f"t_R_{r}"] for r in READINGS} | {
                f"t_R_{r}_err": rel[f"t_R_{r}_err"] for r in READINGS} | {
                "lag0": float(law[0]), "lag_sd": sd}
            out["curves"][(m, name)] = (t, rel["mean"])
    return out


ECHO_CRITERION = (f"one-sided z tests of E_k(one delay) − E_k(law) for k = "
                  f"{', '.join(map(str, ECHOES))} and every law with a spread (each uniform "
                  f"width, the other laws), Bonferroni at {LEVEL:g} over all of them: supported "
                  "if every echo is significantly weaker at the widest uniform spread and for "
                  "every other law; not supported if one of these is significantly stronger; "
                  "inconclusive otherwise") + REVISED
SPECTRAL_CRITERION = (f"one-sided z tests of W(one delay) − W(law), W the spectral weight of "
                      f"dΦ/dt near 1/(τ̄ + 1), for every law with a spread, Bonferroni at "
                      f"{LEVEL:g}: supported if W is significantly lower at the widest uniform "
                      "spread and for every other law; not supported if one of these is "
                      "significantly higher; inconclusive otherwise") + REVISED
PERIOD_CRITERION = ("supported if the period τ̄ + 1 shows (local maximum of the autocorrelation "
                    "of dΦ/dt above the 2/√n band) with one delay but not at the largest spread; "
                    "not supported if it still shows there; inconclusive if it does not show "
                    "with one delay either")


def _lower(ref: tuple[float, float], x: tuple[float, float], zc: float) -> str:
    """'lower' / 'higher' / 'same': x against ref by a one-sided z at ``zc``."""
    z = z_test(ref[0], ref[1], x[0], x[1]).z
    if not math.isfinite(z):
        return "same"
    return "lower" if z > zc else ("higher" if z < -zc else "same")


def _suppression(names, tested, values, zc) -> tuple[str, dict]:
    ref = values[names[0]]
    cmp = {n: _lower(ref, values[n], zc) for n in names[1:]}
    if any(cmp[n] == "higher" for n in tested):
        return "not supported", cmp
    return ("supported" if all(cmp[n] == "lower" for n in tested) else "inconclusive"), cmp


def claims(cfg, res) -> list:
    out = []
    n_uni = len(cfg["spreads"])
    for m in res["means"]:
        names = list(distributions(cfg, m))
        st = {n: res["stats"][(m, n)] for n in names}
        base = names[0]
        tested = [names[n_uni - 1]] + names[n_uni:]      # widest uniform, then the other laws
        zc = critical_z(len(ECHOES) * (len(names) - 1), 2 * LEVEL)   # one-sided at LEVEL
        rows, verdicts = [], []
        for k in ECHOES:
            vals = {n: (st[n]["echoes"][k - 1], st[n]["echoes_err"][k - 1]) for n in names}
            v, _ = _suppression(names, tested, vals, zc)
            verdicts.append(v)
            e0 = vals[base][0]
            rows.append(f"E_{k}: " + ", ".join(
                f"{n}: {pm(*vals[n])}" + (f" (×{fmt(vals[n][0] / e0, 2)})" if e0 > 0 and n != base
                                          else "") for n in names))
        verdict = ("not supported" if "not supported" in verdicts else
                   ("supported" if all(v == "supported" for v in verdicts) else "inconclusive"))
        out.append(Claim(
            f"Do distributed delays weaken the later echoes k = {', '.join(map(str, ECHOES))} of "
            f"the kick (τ̄ = {m})?",
            "the spikes average out “at least to some extent” (Sec. VII); “unless one introduces "
            "sufficient dispersion in the reaction-time delays” (Sec. IV)",
            "; ".join(rows) + f"; critical z = {fmt(zc, 3)}", verdict,
            f"E_k: total drop of the run-averaged Φ within one period of k(τ̄ + 1) (a smeared "
            f"arrival keeps it; only damping lowers it); {cfg['runs']} runs, bootstrap errors",
            {"mean": m}, ECHO_CRITERION))
        zs = critical_z(len(names) - 1, 2 * LEVEL)
        vals = {n: (st[n]["spectral"], st[n]["spectral_err"]) for n in names}
        v, _ = _suppression(names, tested, vals, zs)
        out.append(Claim(
            f"Does the spectral weight of dΦ/dt near 1/(τ̄ + 1) fall at every spread (τ̄ = {m})?",
            "no oscillation of period τ̄ + 1 left (the spikes averaged out)",
            ", ".join(f"{n}: {pm(*vals[n])}" for n in names) + f"; critical z = {fmt(zs, 3)}", v,
            f"power of dΦ/dt for 1/(τ̄ + 1.5) ≤ ν ≤ 1/(τ̄ + 0.5) over its total, 0 ≤ t ≤ "
            f"8(τ̄ + 1); bootstrap errors", {"mean": m}, SPECTRAL_CRITERION))
        a0 = st[base]["amplitude"]
        out.append(Claim(
            f"Largest one-step drop in the window of first arrivals against kinematics "
            f"(τ̄ = {m})", "(kinematics alone: the first arrival spread over 2w + 1 steps, "
            "the drop ∝ 1/(2w + 1))",
            ", ".join(f"{n}: {pm(st[n]['amplitude'], st[n]['amplitude_err'])}"
                      + (f" (×{fmt(st[n]['amplitude'] / a0, 2)} vs 1/(2w+1) = "
                         f"{fmt(1 / (2 * int(n.split('=')[1]) + 1), 2)})"
                         if n.startswith("uniform w=") and n != base and a0 > 0 else "")
                      for n in names),
            "info", "1 ≤ t ≤ 2τ̄ + 2: a drop that follows from the definition, not a test", {}))
        shows0, showsw = st[base]["period_shows"], st[names[n_uni - 1]]["period_shows"]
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
            "; ".join(f"{n} (lag-0 weight {fmt(st[n]['lag0'], 2)}, sd {fmt(st[n]['lag_sd'], 2)}): "
                      + ", ".join(f"{r} {pm(st[n][f't_R_{r}'], st[n][f't_R_{r}_err'])}"
                                  for r in READINGS) for n in names),
            "info", "bootstrap errors over runs; the lag-0 weight is the share of the neighbour "
            "term read without delay (the geometric law and the exponential kernel: 1/(τ̄ + 1))",
            {"mean": m}))
    return out


def plot(cfg, res, path) -> str:
    ms = res["means"]
    fig, axes = panels(1, len(ms) + 1, width=4.3 * (len(ms) + 1), height=3.6)
    for ax, m in zip(axes, ms):
        for c, n in zip(COLORS * 2, distributions(cfg, m)):
            t, y = res["curves"][(m, n)]
            sel = t <= 6 * (m + 1)
            ax.plot(t[sel], y[sel], color=c, lw=1.0, label=n)
        ax.set_xlabel("t")
        ax.set_ylabel("Φ(t)")
        ax.set_title(f"τ̄ = {m}, mean of {cfg['runs']} runs", fontsize=9)
        ax.legend(fontsize=5)
    ax = axes[-1]
    for c, m in zip(COLORS, ms):
        names = list(distributions(cfg, m))
        x = np.arange(len(names))
        for k, mk in zip(ECHOES, "os"):
            y = [res["stats"][(m, n)]["echoes"][k - 1] for n in names]
            e = [res["stats"][(m, n)]["echoes_err"][k - 1] for n in names]
            ax.errorbar(x, y, e, fmt=mk + "-", ms=4, capsize=2, color=c,
                        mfc=c if k == ECHOES[0] else "none", label=f"τ̄ = {m}, E_{k}")
        ax.set_xticks(x)
        ax.set_xticklabels(names, rotation=60, fontsize=5)
    ax.set_yscale("symlog", linthresh=1e-6)
    ax.set_ylabel("echo strength E_k (total drop)")
    ax.legend(fontsize=6)
    label_panels(axes)
    return save(fig, path)


STUDY = register(StudyDef(
    "spikes", 1, "Do distributed delays average out the spikes?", "Conclusion (Sec. VII), Sec. IV",
    EXPECTATION, SIZES, tasks, compute, claims, plot,
    "Sudden-turn setup of Fig. 3 (N = 30, L_F = 6, v0 = 0.5, η = 0, kick φ = 1) at mean delay "
    "τ̄ = 5 and 10; per-particle delays uniform on [τ̄ − w, τ̄ + w] and binomial on "
    "[1, 2τ̄ − 1] (peaked at τ̄, no lag 0), geometric of mean τ̄, and memory kernels of mean τ̄: "
    "exponential, Erlang (3 stages) and gamma (shape 8; the last two with little weight at lag "
    "0). Measured on the run-averaged Φ(t), bootstrap errors over runs: the echo strengths E_k "
    "(total drop of Φ within one period of k(τ̄ + 1), k = 2, 3: a smeared arrival keeps it, only "
    "damping lowers it), the spectral weight of dΦ/dt near 1/(τ̄ + 1), the period τ̄ + 1 in the "
    "autocorrelation of dΦ/dt, the largest one-step drop beside its kinematic 1/(2w + 1), t_R "
    "under the readings of REPRODUCTION.md with each law's lag-0 weight; z tests with "
    "Bonferroni over the laws."))
