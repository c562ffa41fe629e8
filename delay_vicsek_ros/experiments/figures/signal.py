"""Sec. V, Figs. 4-7 (SpatialSignalSpreading2, SpatialSignalSpreading1, ThetaSingle, Dispersion).

One ensemble serves all four: N = 10³ in a disc of diameter L_F = 20, η = 0, the leader at the
centre turns by φ = 0.1 at t = 0 and holds that heading (``signal_propagation``), for
v0 ∈ {0, 0.1, 0.5} and τ ∈ {0, 1, 5, 20}; N_runs = 10² in the paper. Each figure asks only for
the (v0, τ) it shows; the run lengths depend on (v0, τ) only (not on the size), so a ``--full``
run reuses the cached ``--quick`` seeds.
"""
from __future__ import annotations

import math

import numpy as np
from scipy import stats as sstats

from ...params import load_config
from ..claims import Claim, close, fmt, pm, verdict_bool
from ..ensemble import rate_spike_period, signal_ensemble
from ..plotting import COLORS, label_panels, panels, save
from ..tasks import Task
from .registry import FigureDef, _register

PHI, L_F = 0.1, 20.0

# run length per (v0, τ): long enough for the signal to peak at the flock's rim
STEPS = {0.0: {0: 800, 1: 1500, 5: 4000, 20: 10000},
         0.1: {0: 2500, 1: 2500, 5: 3000, 20: 5000},
         0.5: {0: 1200, 1: 1200, 5: 1500, 20: 2500}}
SMOKE_STEPS = {0.0: {0: 200, 1: 300, 5: 800, 20: 2000},
               0.1: {0: 600, 1: 600, 5: 800, 20: 1200},
               0.5: {0: 300, 1: 300, 5: 400, 20: 600}}

SIZES = {
    "smoke": {"n": 300, "flock_diameter": 11.0, "runs": 3, "steps": SMOKE_STEPS,
              "fit_d": (1.5, 4.5), "n_boot": 0, "delays": (0, 5), "speeds": (0.0, 0.5)},
    "quick": {"n": 1000, "flock_diameter": L_F, "runs": 6, "steps": STEPS, "fit_d": (2.0, 8.0),
              "n_boot": 20, "delays": (0, 1, 5, 20), "speeds": (0.0, 0.1, 0.5)},
    "full": {"n": 1000, "flock_diameter": L_F, "runs": 100, "steps": STEPS, "fit_d": (2.0, 8.0),
             "n_boot": 30, "delays": (0, 1, 5, 20), "speeds": (0.0, 0.1, 0.5)},
}


def _params(cfg, v0: float, tau: int, seed: int):
    return load_config("signal_propagation", {
        "speed": v0, "delay": tau, "seed": seed, "n_particles": cfg["n"],
        "flock_diameter": cfg["flock_diameter"], "steps": cfg["steps"][v0][tau]})


def _tasks(cfg, pairs) -> dict:
    return {(v0, tau, s): Task.of(_params(cfg, v0, tau, s))
            for v0, tau in pairs for s in range(cfg["runs"])}


def _ensembles(cfg, runs, pairs, n_boot=0) -> dict:
    return {(v0, tau): signal_ensemble([runs[(v0, tau, s)] for s in range(cfg["runs"])],
                                       fit_d=tuple(cfg["fit_d"]), n_boot=n_boot)
            for v0, tau in pairs}


def _step_index(ens, step: int) -> int:
    hits = np.flatnonzero(ens["profiles"]["steps"] == step)
    return int(hits[0]) if hits.size else -1


def _jump(ens, step: int, radius: float = 1.0, delta: float = 0.1, half: str = "all") -> float:
    """⟨θ⟩_nn just inside R minus just outside (the discontinuity of Figs. 4-5)."""
    k = _step_index(ens, step)
    if k < 0:
        return math.nan
    p = ens["profiles"][half]
    d, th = p["distance"], p["theta"][:, k]
    a = th[(d >= radius - delta) & (d < radius)]
    b = th[(d > radius) & (d <= radius + delta)]
    return float(a.mean() - b.mean()) if a.size and b.size else math.nan


def _band(ens, step: int, lo: float, hi: float, half: str = "all", what: str = "rate") -> float:
    k = _step_index(ens, step)
    if k < 0:
        return math.nan
    p = ens["profiles"][half]
    sel = (p["distance"] > lo) & (p["distance"] <= hi)
    return float(p[what][sel, k].mean()) if sel.any() else math.nan


def _mean_rate_at(ens, t: int) -> float:
    hit = np.flatnonzero(ens["rate_steps"] == t)
    return float(ens["mean_rate"][hit[0]]) if hit.size else math.nan


# ============================================================================ Fig. 4 / 5
PROFILE_STEPS = (1, 2, 3, 4, 5)


def _pairs_static(cfg):
    return [(0.0, t) for t in (0, 1)]


def _pairs_moving(cfg):
    return [(0.5, t) for t in (0, 1)] + [(0.0, t) for t in (0, 1)]


def tasks_static(cfg):
    return _tasks(cfg, _pairs_static(cfg))


def tasks_moving(cfg):
    return _tasks(cfg, _pairs_moving(cfg))


def compute_static(cfg, runs):
    return {"ens": _ensembles(cfg, runs, _pairs_static(cfg)), "v0": 0.0}


def compute_moving(cfg, runs):
    return {"ens": _ensembles(cfg, runs, _pairs_moving(cfg)), "v0": 0.5}


def _spearman(ens, step: int) -> float:
    k = _step_index(ens, step)
    p = ens["profiles"]["all"]
    front = ens["front"][k]
    sel = (p["distance"] > 0.05) & (p["distance"] < front)
    if np.count_nonzero(sel) < 5:
        return math.nan
    return float(sstats.spearmanr(p["distance"][sel], p["rate"][sel, k]).statistic)


def claims_static(cfg, res) -> list:
    e0, e1 = res["ens"][(0.0, 0)], res["ens"][(0.0, 1)]
    steps = [s for s in PROFILE_STEPS if _step_index(e0, s) >= 0]
    out = []
    fm = [float(e0["front_max"][_step_index(e0, s)]) for s in steps]
    out.append(Claim(
        "τ = 0: after the first step the signal fills the interaction disc d < R and nothing "
        "beyond; it then spreads in steps of width R (Fig. 4a,c).",
        "front at t·R",
        "largest d_i with θ̇_i ≠ 0 (max over runs): " + ", ".join(
            f"t={s}: {fmt(f)} R" for s, f in zip(steps, fm)),
        verdict_bool([f <= s * 1.0 + 1e-9 for s, f in zip(steps, fm)] + [fm[0] > 0.9]),
        "exact zero test |θ̇| > 10⁻¹³; on a static network a signal moves at most R per "
        "interaction, so front ≤ t R is a hard bound",
        {"steps": steps, "front_max": fm}))
    rho = [_spearman(e0, s) for s in steps]
    out.append(Claim(
        "τ = 0: θ̇_i decreases monotonically with the distance from the leader (after the first "
        "step, which is homogeneous within R).", "monotonic decrease",
        "Spearman ρ(⟨d⟩_nn, ⟨θ̇⟩_nn) inside the front: " + ", ".join(
            f"t={s}: {fmt(r, 2)}" for s, r in zip(steps, rho)),
        verdict_bool([r < -0.9 for s, r in zip(steps, rho) if math.isfinite(r) and s >= 2]),
        "ρ = −1 is a strictly decreasing profile, ρ ≈ 0 a flat one (t = 1: every particle "
        "within R sees the same single turned neighbour); judged on t ≥ 2; ⟨·⟩_nn window N_runs",
        {"steps": steps, "spearman": rho}))
    fm1 = [float(e1["front_max"][_step_index(e1, s)]) for s in steps]
    out.append(Claim(
        "τ = 1: the information starts spreading only at t = τ + 1 = 2 (Fig. 4b).",
        "first change at t = 2",
        "largest d_i with θ̇_i ≠ 0: " + ", ".join(f"t={s}: {fmt(f)} R" for s, f in
                                                  zip(steps, fm1)),
        verdict_bool([fm1[0] == 0.0, fm1[1] > 0.9] if len(fm1) > 1 else [False]),
        "the leader itself (d = 0) holds its heading and is excluded by construction",
        {"steps": steps, "front_max": fm1}))
    mr = [_mean_rate_at(e1, s) for s in steps]
    even = [m for s, m in zip(steps, mr) if s % 2 == 0]
    odd = [m for s, m in zip(steps, mr) if s % 2 == 1]
    out.append(Claim(
        "τ = 1: θ̇ oscillates with period τ + 1 = 2: large at t = 2, 4, strongly damped at "
        "t = 1, 3, 5 (Fig. 4d).", "large at even t",
        "⟨θ̇⟩_{N,runs} [rad/step]: " + ", ".join(f"t={s}: {fmt(m)}" for s, m in zip(steps, mr)),
        verdict_bool([min(even) > 3 * max(abs(x) for x in odd)]) if even and odd
        else "disagrees",
        f"ratio min(even)/max|odd| = {fmt(min(even) / max(abs(x) for x in odd))}"
        if even and odd and max(abs(x) for x in odd) > 0 else "",
        {"steps": steps, "mean_rate": mr}))
    jumps0 = [_jump(e0, s) for s in steps]
    jumps1 = [_jump(e1, s) for s in steps]
    inc0 = all(b > a for a, b in zip(jumps0, jumps0[1:]))
    j1 = [j for j in jumps1 if math.isfinite(j) and j > 0]
    inc1 = all(b >= a for a, b in zip(j1, j1[1:]))
    out.append(Claim(
        "θ_i(t) has a discontinuity at d_i = R that grows with time (both τ).",
        "jump at R, increasing",
        "⟨θ⟩_nn(R−0.1 < d < R) − ⟨θ⟩_nn(R < d < R+0.1) [rad]: τ=0: " + ", ".join(
            fmt(j) for j in jumps0) + "; τ=1: " + ", ".join(fmt(j) for j in jumps1),
        verdict_bool([inc0, inc1]), f"t = {steps[0]}..{steps[-1]}",
        {"steps": steps, "jump_tau0": jumps0, "jump_tau1": jumps1}))
    return out


def claims_moving(cfg, res) -> list:
    out = []
    ens = res["ens"]
    steps = [s for s in PROFILE_STEPS if _step_index(ens[(0.5, 0)], s) >= 0]
    for tau in (0, 1):
        js = [_jump(ens[(0.0, tau)], s) for s in steps]
        jm = [_jump(ens[(0.5, tau)], s) for s in steps]
        ratio = [m / s_ if s_ else math.nan for m, s_ in zip(jm, js)]
        ok = [r < 1 for s, r in zip(steps, ratio) if math.isfinite(r) and s >= tau + 2]
        out.append(Claim(
            f"τ = {tau}: for v0 = 0.5 the discontinuity of θ_i at d_i = R is smeared out "
            "compared with the static network (Fig. 5 vs 4).", "smaller jump",
            "jump moving / static: " + ", ".join(f"t={s}: {fmt(r, 2)}" for s, r in
                                                 zip(steps, ratio)),
            verdict_bool(ok) if ok else "disagrees",
            "jump = ⟨θ⟩_nn on (R−0.1, R) minus (R, R+0.1); judged from t = τ + 2 (at t = τ + 1 "
            "the first update still uses the initial, identical network: ratio 1); n/a: no "
            "signal yet",
            {"steps": steps, "jump_static": js, "jump_moving": jm}))
    e = ens[(0.5, 0)]
    up = [_band(e, s, 1.0, 1.3, "upper") for s in steps]
    lo = [_band(e, s, 1.0, 1.3, "lower") for s in steps]
    out.append(Claim(
        "v0 = 0.5: kinks in θ̇_i at d_i = R: particles ahead of the moving leader enter its "
        "zone (upward kink), those behind leave it (downward kink).",
        "ahead > behind",
        "⟨θ̇⟩_nn on R < d < 1.3 R, upper half-plane (towards the leader's turn) / lower: "
        + ", ".join(f"t={s}: {fmt(u)} / {fmt(w)}" for s, u, w in zip(steps, up, lo)),
        verdict_bool([u > w for s, u, w in zip(steps, up, lo)
                      if math.isfinite(u) and math.isfinite(w) and s >= 2]),
        "judged on t ≥ 2 (at t = 1 nothing has reached d > R; the band only holds ⟨·⟩_nn "
        "spill-over); the flock and the leader both move at v0; relative to the flock the leader drifts "
        "by v0 (e^{iφ} − 1) ≈ (−0.0025, 0.05) per step, i.e. towards +y (the upper half)",
        {"steps": steps, "upper": up, "lower": lo}))
    return out


def _plot_profiles(res, v0, path, title):
    fig, axes = panels(2, 2, width=10, height=7)
    for col, tau in enumerate((0, 1)):
        e = res["ens"][(v0, tau)]
        p = e["profiles"]["all"]
        for c, s in zip(COLORS, PROFILE_STEPS):
            k = _step_index(e, s)
            if k < 0:
                continue
            axes[col].plot(p["distance"], p["theta"][:, k], color=c, lw=1, label=f"t = {s}")
            axes[2 + col].plot(p["distance"], p["rate"][:, k], color=c, lw=1, label=f"t = {s}")
        for ax, what in ((axes[col], "⟨θ_i(t)⟩_nn [rad]"), (axes[2 + col], "⟨θ̇_i(t)⟩_nn")):
            ax.set_xlim(0, 6.5)
            ax.axvline(1.0, color="0.6", ls=":", lw=0.8)
            ax.set_xlabel("⟨d_i⟩_nn [R]")
            ax.set_ylabel(what)
            ax.set_title(f"v0 = {v0:g}, τ = {tau}", fontsize=9)
            ax.set_yscale("symlog", linthresh=1e-6)
            ax.set_ylim(bottom=0)
        axes[col].legend(fontsize=7)
    label_panels(axes, "acbd")
    fig.suptitle(title, fontsize=10)
    return save(fig, path)


def plot_static(cfg, res, path):
    return _plot_profiles(res, 0.0, path, "static network (v0 = 0)")


def plot_moving(cfg, res, path):
    return _plot_profiles(res, 0.5, path, "moving flock (v0 = 0.5)")


# ============================================================================ Fig. 6
THETA_DELAYS = (0, 1, 5)


def tasks_theta(cfg):
    return _tasks(cfg, [(0.5, t) for t in THETA_DELAYS])


def _envelope_decay(t, x, tau):
    w = tau + 1
    env = np.array([x[i:i + w].max() for i in range(len(x) - w + 1)])
    k = int(np.argmax(env))
    below = np.flatnonzero(env[k:] < env[k] / math.e)
    return float(t[k + below[0]] - t[k]) if below.size else math.nan


SHOWN = 200       # Fig. 6's window (steps after the turn) for the probe smoothing and the period


def compute_theta(cfg, runs):
    ens = _ensembles(cfg, runs, [(0.5, t) for t in THETA_DELAYS])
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


# ============================================================================ Fig. 7
def _pairs_disp(cfg):
    return [(v, t) for v in cfg["speeds"] for t in cfg["delays"]]


def tasks_disp(cfg):
    return _tasks(cfg, _pairs_disp(cfg))


def compute_disp(cfg, runs):
    from ...theory import SpinWaveParams, dispersion_curves

    ens = _ensembles(cfg, runs, _pairs_disp(cfg), n_boot=cfg["n_boot"])
    quarter = max(2, cfg["runs"] // 4)       # convergence of the fits with N_runs
    sub = {(v0, tau): signal_ensemble([runs[(v0, tau, s)] for s in range(quarter)],
                                      fit_d=tuple(cfg["fit_d"]), n_boot=0)["dispersion"]["total"]
           for v0, tau in _pairs_disp(cfg)}
    theory = {}
    k = np.linspace(0.0, 0.99, 100)
    for tau in cfg["delays"]:
        p = SpinWaveParams(delay=float(tau))
        br = (0,) if tau == 0 else (0, 1, -1)
        theory[tau] = dispersion_curves(k, p, br)
    hist_periods = {}
    for (v0, tau), e in ens.items():
        h = e["dispersion"]["hist"].astype(float)
        if tau > 0 and len(h) > 4 * (tau + 1):
            from ...analysis import spike_period
            sp = spike_period(h, min_period=2, max_period=min(3 * (tau + 1), len(h) // 3),
                              detrend="constant")
            hist_periods[(v0, tau)] = (float(sp.period), float(sp.strength))
    return {"ens": ens, "theory": theory, "hist_periods": hist_periods,
            "subset": {k: (v["slope"], v["exponent"]) for k, v in sub.items()},
            "quarter": quarter}


def _d(res, v0, tau, name="total"):
    return res["ens"][(v0, tau)]["dispersion"][name]


def claims_disp(cfg, res) -> list:
    speeds, delays = cfg["speeds"], cfg["delays"]
    ens = res["ens"]
    out = []
    t5 = {(v, t): ens[(v, t)]["time_at"]["5"] for v in speeds for t in delays}
    out.append(Claim(
        "A delay slows the signal propagation, for every speed (Fig. 7a-c).",
        "⟨T⟩ at fixed d grows with τ",
        "⟨T⟩_nn at ⟨d⟩_nn = 5 R: " + "; ".join(
            f"v0={v:g}: " + ", ".join(f"τ={t}: {fmt(t5[(v, t)])}" for t in delays)
            for v in speeds),
        verdict_bool([all(t5[(v, b)] > t5[(v, a)] for a, b in zip(delays, delays[1:]))
                      for v in speeds]), "", {"time_at_5": {f"{v:g},{t}": x
                                                            for (v, t), x in t5.items()}}))
    rows = []
    for v in [x for x in speeds if x <= 0.1]:
        d = _d(res, v, delays[0])
        rows.append((v, d["exponent"], d["exponent_err"]))
    out.append(Claim(
        "Diffusive ⟨d⟩_nn ∝ ⟨T⟩_nn^{1/2} for τ = 0 and small speeds.", "β = 0.5",
        ", ".join(f"v0={v:g}: β = {pm(b, e)}" for v, b, e in rows),
        verdict_bool([close(b, 0.5, e, rel=0.3) for _, b, e in rows]),
        f"β from a log-log fit on {cfg['fit_d'][0]:g} R ≤ ⟨d⟩_nn ≤ {cfg['fit_d'][1]:g} R; "
        "'agrees' within 30 %",
        {"exponents": rows}))
    trend = []
    text = []
    for v in [x for x in speeds if x > 0]:
        bs = [_d(res, v, t)["exponent"] for t in delays]
        trend.append(bs[-1] > bs[0])
        text.append(f"v0={v:g}: " + ", ".join(f"τ={t}: {fmt(b, 2)}" for t, b in zip(delays, bs)))
    out.append(Claim(
        "For v0 > 0, increasing τ makes the dispersion relation gradually more linear.",
        "β → 1 with τ", "β: " + "; ".join(text), verdict_bool(trend),
        "β = 1 is ballistic (linear), 0.5 diffusive", {}))
    if 0.1 in speeds:
        sl = [(t, _d(res, 0.1, t)["slope"], _d(res, 0.1, t)["slope_err"]) for t in delays
              if t in (5, 20)]
        out.append(Claim(
            "v0 = 0.1: slope 0.01 for τ = 5 and τ = 20 (≈ v0 sin φ, the leader's speed relative "
            "to the flock).", "0.01",
            ", ".join(f"τ={t}: {pm(s, e)} R/step" for t, s, e in sl)
            + "; all τ: " + ", ".join(f"{fmt(_d(res, 0.1, t)['slope'])}" for t in delays),
            verdict_bool([close(s, 0.01, e, rel=0.3) for _, s, e in sl]),
            f"least-squares slope of ⟨d⟩_nn vs ⟨T⟩_nn on {cfg['fit_d'][0]:g}-"
            f"{cfg['fit_d'][1]:g} R; v0 sin φ = {fmt(0.1 * math.sin(PHI))}; 'agrees' within 30 %",
            {"slopes": sl}))
    if 0.5 in speeds:
        sl = [(t, _d(res, 0.5, t)["slope"], _d(res, 0.5, t)["slope_err"]) for t in delays]
        vs = 0.5 * math.sin(PHI)
        out.append(Claim(
            "v0 = 0.5: the slopes of all dispersion relations are ≈ 0.4, 'while v0 sin φ ≈ 0.5'.",
            "0.4 (text); v0 sin φ = 0.05",
            ", ".join(f"τ={t}: {pm(s, e)} R/step" for t, s, e in sl),
            "disagrees" if not any(close(s, 0.4, e, rel=0.3) for _, s, e in sl) else "partly",
            f"v0 sin φ = 0.5 sin 0.1 = {fmt(vs)}, not 0.5: the text's two numbers are 10× "
            "apart from each other's formula; measured slopes are compared with 0.4 "
            f"(the text) — against v0 sin φ = {fmt(vs)}: "
            + ", ".join(f"{fmt(s / vs, 2)}×" for _, s, _ in sl),
            {"slopes": sl, "v0_sin_phi": vs}))
        b0 = _d(res, 0.5, delays[0])
        out.append(Claim(
            "v0 = 0.5: already the τ = 0 dispersion relation has a significant linear part.",
            "β closer to 1 than for v0 ≤ 0.1",
            f"β(v0=0.5, τ=0) = {pm(b0['exponent'], b0['exponent_err'])} vs β(v0=0, τ=0) = "
            f"{fmt(_d(res, 0.0, delays[0])['exponent'], 2) if 0.0 in speeds else 'n/a'}",
            verdict_bool(b0["exponent"] > _d(res, 0.0, delays[0])["exponent"])
            if 0.0 in speeds else "info", "", {}))
    hp = res["hist_periods"]
    if hp:
        out.append(Claim(
            "For longer delays the dispersion relations show downward spikes with period τ+1.",
            "τ + 1",
            "period of the histogram of the T_i: " + ", ".join(
                f"v0={v:g}, τ={t}: {fmt(p)}" for (v, t), (p, _) in sorted(hp.items())),
            verdict_bool([p == t + 1 for (v, t), (p, _) in hp.items() if t >= 5]),
            "the T_i pile up at a fixed phase of the τ+1 cycle; those points pull ⟨T⟩_nn down in "
            "narrow d ranges (the spikes)", {}))
    if 0.5 in speeds and 5 in delays:
        up, lo, tot = (_d(res, 0.5, 5, n) for n in ("upper", "lower", "total"))
        out.append(Claim(
            "v0 = 0.5, τ = 5: the upper half-plane (towards the leader's turn) spreads linearly, "
            "the lower one diffusively; the total lies between (Fig. 7d).",
            "β_up ≈ 1, β_low ≈ 0.5",
            f"β upper {pm(up['exponent'], up['exponent_err'])}, lower "
            f"{pm(lo['exponent'], lo['exponent_err'])}, total {pm(tot['exponent'], tot['exponent_err'])}"
            f"; slopes {fmt(up['slope'])}, {fmt(lo['slope'])}, {fmt(tot['slope'])} R/step",
            verdict_bool([close(up["exponent"], 1.0, up["exponent_err"], rel=0.25),
                          close(lo["exponent"], 0.5, lo["exponent_err"], rel=0.3)]),
            "half-planes y_i(0) − y_L(0) ≷ 0", {}))
    if any("path" in res["ens"][(v, t)]["dispersion"] for v in speeds if v > 0 for t in delays):
        rows, oks = [], []
        for v in [x for x in speeds if x > 0]:
            for t in delays:
                dd = res["ens"][(v, t)]["dispersion"].get("path")
                if dd is None:
                    continue
                rows.append(f"v0={v:g}, τ={t}: {pm(dd['slope'], dd['slope_err'])} (β "
                            f"{fmt(dd['exponent'], 2)})")
                oks.append(close(dd["slope"], v * math.sin(PHI), dd["slope_err"], rel=0.3))
        out.append(Claim(
            "The linear part is convective: its slope is the leader's speed v0 sin φ relative "
            "to the flock.", "slope ≈ v0 sin φ (0.01, 0.05)",
            "along the leader's path (particles with |x_i − x_L| < R, y_i > y_L at t = 0): "
            + "; ".join(rows), verdict_bool(oks),
            "the paper's total ⟨d⟩_nn vs ⟨T⟩_nn pools all directions (rows above); restricted to "
            "the strip the leader sweeps through, the spreading is linear at ≈ v0 sin φ "
            "(particles there are reached when the leader passes by)", {}))
    pairs = [(v, t) for v in speeds for t in delays]
    rows, same = [], []
    for v, t in pairs:
        dd = res["ens"][(v, t)]["dispersion"]
        raw, m5, sm = (dd.get(k, {}).get("slope", math.nan)
                       for k in ("total", "total_mean5", "total_smooth"))
        rows.append(f"v0={v:g},τ={t}: {fmt(m5 / raw if raw else math.nan, 2)} / "
                    f"{fmt(sm / raw if raw else math.nan, 2)}")
        same.append((abs(m5 - raw) <= 0.3 * abs(raw), abs(sm - raw) <= 0.3 * abs(raw)))
    out.append(Claim(
        "With the Sec. V.B smoothing (sliding mean of 5, then outliers beyond 5× the time "
        "average replaced) the dispersion relations stay qualitatively the same.", "same",
        "slope (sliding mean only) / raw and (with outlier step) / raw: " + ", ".join(rows),
        "reading" if all(a for a, _ in same) and not all(b for _, b in same)
        else verdict_bool([a and b for a, b in same]),
        "the sliding mean alone leaves the slopes within 30 %" if all(a for a, _ in same) else
        "the sliding mean alone changes some slopes by > 30 %",
        {"cases": [f"{v:g},{t}" for v, t in pairs]}))
    if not all(b for _, b in same):
        out[-1].note += ("; the outlier step as written (|s| > 5 |⟨θ̇_i⟩_t|, time average over "
                         "the whole run) also removes the genuine peak where the run is much "
                         "longer than the signal, shifting T_i: it depends on the interval "
                         "'shown', which the paper does not give")
    sub, q = res["subset"], res["quarter"]
    out.append(Claim(
        "(convergence of the fits with the number of runs)", "N_runs = 10²",
        f"β with the first {q} runs → all {cfg['runs']}: " + "; ".join(
            f"v0={v:g},τ={t}: {fmt(sub[(v, t)][1], 2)} → {fmt(_d(res, v, t)['exponent'], 2)}"
            for v in speeds for t in delays),
        "info",
        "the ⟨·⟩_nn window is N_runs points of N·N_runs: for moving flocks the heavy-tailed T_i make "
        "⟨T⟩_nn noisy for few runs, which flattens the log-log slope (errors in the variable); "
        "compare only at equal N_runs", {}))
    th = res["theory"]
    re0 = max(float(np.nanmax(np.abs(th[t].omega[0].real))) for t in delays)
    re1 = [float(np.nanmax(np.abs(th[t].omega[1].real))) for t in delays if t > 0]
    out.append(Claim(
        "Spin-wave theory (Eq. omk): τ = 0 purely damped diffusion ω = −i J n_c a² k²; "
        "branches n ≠ 0 have Re ω ≠ 0 (damped waves).", "Re ω_0 = 0, Re ω_{±1} ≠ 0",
        f"max |Re ω_0| over k a < 1: {fmt(re0)}; max |Re ω_1|: " + ", ".join(
            fmt(x, 2) for x in re1),
        verdict_bool([re0 < 1e-9] + [x > 0 for x in re1]),
        "J = n_c = η̃ = a = 1 (the model's constants are not mapped onto the Vicsek flock, so the "
        "theory is shown beside the simulations, not fitted to them)", {}))
    return out


def plot_disp(cfg, res, path):
    speeds, delays = cfg["speeds"], cfg["delays"]
    fig, axes = panels(2, 3, width=13, height=7.4)
    for ax, v in zip(axes[:3], speeds):
        for c, t in zip(COLORS, delays):
            d = _d(res, v, t)
            ax.plot(d["times"], d["distances"], color=c, lw=1, label=f"τ = {t}")
        if v > 0:
            xs = np.linspace(0, 9.0 / (v * math.sin(PHI)), 50)
            ax.plot(xs, 1 + v * math.sin(PHI) * xs, "k:", lw=0.8, label="slope v0 sin φ")
        ax.set_title(f"v0 = {v:g}", fontsize=9)
        ax.set_xlabel("⟨T_i⟩_nn")
        ax.set_ylabel("⟨d_i⟩_nn [R]")
        ax.legend(fontsize=7)
    ax = axes[3]
    if 0.5 in speeds and 5 in delays:
        for name, c in (("total", "tab:blue"), ("upper", "tab:red"), ("lower", "gold"),
                        ("path", "tab:green")):
            if name not in res["ens"][(0.5, 5)]["dispersion"]:
                continue
            d = _d(res, 0.5, 5, name)
            ax.plot(d["times"], d["distances"], color=c, lw=1,
                    label=name if name != "path" else "leader's path |x| < R")
        ax.set_title("v0 = 0.5, τ = 5, by half-plane", fontsize=9)
        ax.legend(fontsize=7)
    ax.set_xlabel("⟨T_i⟩_nn")
    ax.set_ylabel("⟨d_i⟩_nn [R]")
    ax = axes[4]
    v = speeds[-1]
    for c, t in zip(COLORS, delays):
        d, s = _d(res, v, t), _d(res, v, t, "total_smooth")
        ax.plot(d["times"], d["distances"], color=c, lw=0.8)
        ax.plot(s["times"], s["distances"], "--", color=c, lw=1, label=f"τ = {t} smoothed")
    ax.set_title(f"v0 = {v:g}: raw (solid) vs smoothed T_i (dashed)", fontsize=9)
    ax.set_xlabel("⟨T_i⟩_nn")
    ax.legend(fontsize=7)
    ax = axes[5]
    for c, t in zip(COLORS, delays):
        th = res["theory"][t]
        ax.plot(th.k, -th.omega[0].imag, color=c, lw=1.2, label=f"τ={t}: −Im ω_0")
        if t > 0:
            ax.plot(th.k, np.abs(th.omega[1].real), "--", color=c, lw=0.9,
                    label=f"τ={t}: |Re ω_1|")
    ax.set_title("spin-wave theory, Eq. (omk) (J = n_c = η̃ = a = 1)", fontsize=9)
    ax.set_xlabel("k a")
    ax.set_ylabel("rate")
    ax.set_yscale("log")
    ax.legend(fontsize=6, ncol=2)
    label_panels(axes)
    return save(fig, path)


_READ = ("d_i = distance to the leader at t = 0; T_i = argmax_t θ̇_i(t) (raw; smoothed in the "
         "table); ⟨·⟩_nn over N_runs points; the leader (d = 0) excluded.",)

_register(FigureDef("SpatialSignalSpreading2", "Fig. 4, Sec. V.A",
                    "θ_i(t) and θ̇_i(t) vs d_i on a static network (v0 = 0), τ = 0, 1",
                    SIZES, tasks_static, compute_static, claims_static, plot_static, _READ))
_register(FigureDef("SpatialSignalSpreading1", "Fig. 5, Sec. V.A",
                    "θ_i(t) and θ̇_i(t) vs d_i in a moving flock (v0 = 0.5), τ = 0, 1",
                    SIZES, tasks_moving, compute_moving, claims_moving, plot_moving, _READ))
_register(FigureDef("ThetaSingle", "Fig. 6, Sec. V.B",
                    "Signal θ̇(t) at two particles (raw, smoothed) and averaged, v0 = 0.5",
                    SIZES, tasks_theta, compute_theta, claims_theta, plot_theta, _READ))
_register(FigureDef("Dispersion", "Fig. 7, Sec. V.B",
                    "Dispersion relations ⟨d⟩_nn vs ⟨T⟩_nn for v0 = 0, 0.1, 0.5",
                    SIZES, tasks_disp, compute_disp, claims_disp, plot_disp, _READ))
