"""Fig. 7, Sec. V.B (Dispersion): the dispersion relations ⟨d⟩_nn vs ⟨T⟩_nn for v0 = 0, 0.1, 0.5
(the Sec. V ensemble of :mod:`.signal`)."""
from __future__ import annotations

import math

import numpy as np

from ..claims import Claim, close, fmt, pm, verdict_bool
from ..ensemble import signal_ensemble
from ..plotting import COLORS, label_panels, panels, save
from .registry import FigureDef, register
from .signal import PHI, READINGS, SIZES, signal_tasks, signal_ensembles


def _pairs_disp(cfg):
    return [(v, t) for v in cfg["speeds"] for t in cfg["delays"]]


def tasks_disp(cfg):
    return signal_tasks(cfg, _pairs_disp(cfg))


def compute_disp(cfg, runs):
    from ...theory import SpinWaveParams, dispersion_curves

    ens = signal_ensembles(cfg, runs, _pairs_disp(cfg), n_boot=cfg["n_boot"])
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



register(FigureDef("Dispersion", "Fig. 7, Sec. V.B",
                    "Dispersion relations ⟨d⟩_nn vs ⟨T⟩_nn for v0 = 0, 0.1, 0.5",
                    SIZES, tasks_disp, compute_disp, claims_disp, plot_disp, READINGS))
