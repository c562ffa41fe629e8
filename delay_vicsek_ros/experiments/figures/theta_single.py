"""Fig. 6, Sec. V.B (ThetaSingle): the signal θ̇(t) at two particles (raw, smoothed) and averaged,
v0 = 0.5 (the Sec. V ensemble of :mod:`.signal`)."""
from __future__ import annotations

import math

import numpy as np

from ..claims import Claim, fmt, verdict_bool
from ..ensemble import rate_spike_period
from ..plotting import COLORS, label_panels, panels, save
from .registry import FigureDef, register
from .signal import READINGS, SIZES, signal_tasks, signal_ensembles


THETA_DELAYS = (0, 1, 5)


def tasks_theta(cfg):
    return signal_tasks(cfg, [(0.5, t) for t in THETA_DELAYS])


def _envelope_decay(t, x, tau):
    w = tau + 1
    env = np.array([x[i:i + w].max() for i in range(len(x) - w + 1)])
    k = int(np.argmax(env))
    below = np.flatnonzero(env[k:] < env[k] / math.e)
    return float(t[k + below[0]] - t[k]) if below.size else math.nan


SHOWN = 200       # Fig. 6's window (steps after the turn) for the probe smoothing and the period


def compute_theta(cfg, runs):
    ens = signal_ensembles(cfg, runs, [(0.5, t) for t in THETA_DELAYS])
    out = {"ens": ens, "rows": {}}
    for tau in THETA_DELAYS:
        e = ens[(0.5, tau)]
        t, x = e["rate_steps"], e["mean_rate"]
        sel = t <= SHOWN
        period, strength = rate_spike_period(t, x, tau, t_max=SHOWN)
        smooth = np.convolve(x, np.ones(tau + 1) / (tau + 1), mode="same")
        amp = float(np.mean(np.abs(x - smooth)[(t > tau) & (t <= 100)]))
        probes = np.stack([runs[(0.5, tau, s)]["probe_rates"][:, :int(sel.sum())]
                           for s in range(cfg["runs"])])
        ref = np.abs(probes.mean(axis=2, keepdims=True))
        spikes = float(np.mean(np.sum(np.abs(probes) > 5 * ref, axis=2)) * 100 / probes.shape[2])
        after = t > tau + 1
        out["rows"][tau] = {
            "period": period, "strength": strength, "min": float(x[after].min()),
            "amplitude": amp, "early": float(x[t <= 20].sum()),
            "envelope_decay": _envelope_decay(t, x, tau), "spikes_per_100": spikes,
            "neg_fraction_probes": float(np.mean(probes < -1e-12)), "t_end": int(t[-1])}
    return out


def claims_theta(cfg, res) -> list:
    rows = res["rows"]
    out = []
    per = [(t, rows[t]["period"]) for t in THETA_DELAYS if t >= 1]
    out.append(Claim(
        "For τ > 0 the signal θ̇ oscillates with period τ + 1 (Fig. 6).", "τ + 1",
        ", ".join(f"τ={t}: {fmt(p)}" for t, p in per),
        verdict_bool([p == t + 1 for t, p in per]),
        "period of ⟨θ̇⟩_{N,runs}(t) over t ≤ 200 (autocorrelation of its increments)",
        {"period": dict(per)}))
    mins = {t: rows[t]["min"] for t in THETA_DELAYS}
    out.append(Claim(
        "The oscillations can reach negative values (particles realign with their past).",
        "θ̇ < 0 for τ > 0",
        "min ⟨θ̇⟩_{N,runs} after the first arrival (t > τ+1): " + ", ".join(
            f"τ={t}: {fmt(m)}" for t, m in mins.items())
        + "; probe samples with θ̇ < 0: " + ", ".join(
            f"τ={t}: {fmt(100 * rows[t]['neg_fraction_probes'], 2)} %" for t in THETA_DELAYS),
        verdict_bool([mins[t] < 0 for t in THETA_DELAYS if t > 0]),
        "probe samples: single particles at d ≈ 2 R and 5 R, t ≤ 200", {"min": mins}))
    amps = [rows[t]["amplitude"] for t in THETA_DELAYS if t > 0]
    out.append(Claim(
        "Their magnitude increases with the delay.", "increasing in τ",
        "mean |⟨θ̇⟩ − its (τ+1)-step moving average|, t ≤ 100: " + ", ".join(
            f"τ={t}: {fmt(rows[t]['amplitude'])}" for t in THETA_DELAYS),
        verdict_bool([b > a for a, b in zip(amps, amps[1:])]), "", {}))
    early = [rows[t]["early"] for t in THETA_DELAYS]
    env = [rows[t]["envelope_decay"] for t in THETA_DELAYS]
    out.append(Claim(
        "For short delays the signal is initially stronger ...", "decreasing in τ",
        "Σ_{t ≤ 20} ⟨θ̇⟩ (turn of the mean heading in the first 20 steps) [rad]: " + ", ".join(
            f"τ={t}: {fmt(x)}" for t, x in zip(THETA_DELAYS, early)),
        verdict_bool([b < a for a, b in zip(early, early[1:])]), "", {"early": early}))
    fin = [x for x in env if math.isfinite(x)]
    out.append(Claim(
        "... but the envelopes of the peaks for long delays decay more slowly.",
        "increasing in τ",
        "time for the running max of ⟨θ̇⟩ over τ+1 steps to fall to 1/e of its peak: " + ", ".join(
            f"τ={t}: {fmt(x)}" for t, x in zip(THETA_DELAYS, env)),
        verdict_bool([b > a for a, b in zip(fin, fin[1:])]) if len(fin) > 1 else "disagrees",
        f"over the whole runs (t ≤ {min(rows[t]['t_end'] for t in THETA_DELAYS)}); n/a: never "
        "falls that far", {"envelope_decay": env}))
    sp = [rows[t]["spikes_per_100"] for t in THETA_DELAYS]
    out.append(Claim(
        "The raw single-particle θ̇ shows sharp spikes, more frequent for long delays "
        "(Fig. 6a-c).", "more with τ",
        "samples beyond 5 |⟨θ̇_i⟩_t| per 100 steps (probe particles at d ≈ 2 R, 5 R): " + ", ".join(
            f"τ={t}: {fmt(x, 2)}" for t, x in zip(THETA_DELAYS, sp)),
        verdict_bool([b > a for a, b in zip(sp, sp[1:])]),
        "the criterion of the Sec. V.B smoothing (outliers beyond five times the time average)",
        {"spikes_per_100": sp}))
    return out


def plot_theta(cfg, res, path):
    fig, axes = panels(2, 2, width=10, height=7)
    for ax, tau in zip(axes[:3], THETA_DELAYS):
        e = res["ens"][(0.5, tau)]
        t = e["rate_steps"]
        sel = t <= SHOWN
        from ...analysis import smooth_rates
        raw = e["probe_rates"][:, sel]
        sm = smooth_rates(raw, 5, 5.0, axis=1)      # outliers judged on the shown interval
        t = t[sel]
        sel = np.ones(len(t), bool)
        for j, (c1, c2) in enumerate((("tab:blue", "gold"), ("tab:red", "tab:purple"))):
            ax.plot(t[sel], raw[j, sel], ":", color=c1, lw=0.9,
                    label=f"raw, d = {fmt(e['probe_distances'][j], 2)}")
            ax.plot(t[sel], sm[j, sel], "-" if j == 0 else "--", color=c2, lw=1.2,
                    label="smoothed")
        ax.set_title(f"τ = {tau} (run 0, two particles)", fontsize=9)
        ax.set_xlabel("t")
        ax.set_ylabel("θ̇_i(t)")
        ax.legend(fontsize=6)
    for c, tau in zip(COLORS, THETA_DELAYS):
        e = res["ens"][(0.5, tau)]
        t = e["rate_steps"]
        sel = t <= 200
        axes[3].plot(t[sel], e["mean_rate"][sel], color=c, lw=1, label=f"τ = {tau}")
    axes[3].set_title(f"⟨θ̇⟩ over N and {cfg['runs']} runs", fontsize=9)
    axes[3].set_xlabel("t")
    axes[3].legend(fontsize=7)
    label_panels(axes)
    return save(fig, path)



register(FigureDef("ThetaSingle", "Fig. 6, Sec. V.B",
                    "Signal θ̇(t) at two particles (raw, smoothed) and averaged, v0 = 0.5",
                    SIZES, tasks_theta, compute_theta, claims_theta, plot_theta, READINGS))
