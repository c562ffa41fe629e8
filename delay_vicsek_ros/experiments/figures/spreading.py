"""Figs. 4 and 5, Sec. V.A (SpatialSignalSpreading2, SpatialSignalSpreading1): θ_i(t) and θ̇_i(t)
against the distance d_i to the leader on a static network and in a moving flock (the Sec. V
ensemble of :mod:`.signal`)."""
from __future__ import annotations

import math

import numpy as np
from scipy import stats as sstats

from ..claims import Claim, fmt, verdict_bool
from ..plotting import COLORS, label_panels, panels, save
from .registry import FigureDef, register
from .signal import (READINGS, SIZES, band_at, jump_at, mean_rate_at, signal_ensembles,
                     signal_tasks, step_index)


PROFILE_STEPS = (1, 2, 3, 4, 5)


def _pairs_static(cfg):
    return [(0.0, t) for t in (0, 1)]


def _pairs_moving(cfg):
    return [(0.5, t) for t in (0, 1)] + [(0.0, t) for t in (0, 1)]


def tasks_static(cfg):
    return signal_tasks(cfg, _pairs_static(cfg))


def tasks_moving(cfg):
    return signal_tasks(cfg, _pairs_moving(cfg))


def compute_static(cfg, runs):
    return {"ens": signal_ensembles(cfg, runs, _pairs_static(cfg)), "v0": 0.0}


def compute_moving(cfg, runs):
    return {"ens": signal_ensembles(cfg, runs, _pairs_moving(cfg)), "v0": 0.5}


def _spearman(ens, step: int) -> float:
    k = step_index(ens, step)
    p = ens["profiles"]["all"]
    front = ens["front"][k]
    sel = (p["distance"] > 0.05) & (p["distance"] < front)
    if np.count_nonzero(sel) < 5:
        return math.nan
    return float(sstats.spearmanr(p["distance"][sel], p["rate"][sel, k]).statistic)


def claims_static(cfg, res) -> list:
    e0, e1 = res["ens"][(0.0, 0)], res["ens"][(0.0, 1)]
    steps = [s for s in PROFILE_STEPS if step_index(e0, s) >= 0]
    out = []
    fm = [float(e0["front_max"][step_index(e0, s)]) for s in steps]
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
    fm1 = [float(e1["front_max"][step_index(e1, s)]) for s in steps]
    out.append(Claim(
        "τ = 1: the information starts spreading only at t = τ + 1 = 2 (Fig. 4b).",
        "first change at t = 2",
        "largest d_i with θ̇_i ≠ 0: " + ", ".join(f"t={s}: {fmt(f)} R" for s, f in
                                                  zip(steps, fm1)),
        verdict_bool([fm1[0] == 0.0, fm1[1] > 0.9] if len(fm1) > 1 else [False]),
        "the leader itself (d = 0) holds its heading and is excluded by construction",
        {"steps": steps, "front_max": fm1}))
    mr = [mean_rate_at(e1, s) for s in steps]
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
    jumps0 = [jump_at(e0, s) for s in steps]
    jumps1 = [jump_at(e1, s) for s in steps]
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
    steps = [s for s in PROFILE_STEPS if step_index(ens[(0.5, 0)], s) >= 0]
    for tau in (0, 1):
        js = [jump_at(ens[(0.0, tau)], s) for s in steps]
        jm = [jump_at(ens[(0.5, tau)], s) for s in steps]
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
    up = [band_at(e, s, 1.0, 1.3, "upper") for s in steps]
    lo = [band_at(e, s, 1.0, 1.3, "lower") for s in steps]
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
            k = step_index(e, s)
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



register(FigureDef("SpatialSignalSpreading2", "Fig. 4, Sec. V.A",
                    "θ_i(t) and θ̇_i(t) vs d_i on a static network (v0 = 0), τ = 0, 1",
                    SIZES, tasks_static, compute_static, claims_static, plot_static, READINGS))
register(FigureDef("SpatialSignalSpreading1", "Fig. 5, Sec. V.A",
                    "θ_i(t) and θ̇_i(t) vs d_i in a moving flock (v0 = 0.5), τ = 0, 1",
                    SIZES, tasks_moving, compute_moving, claims_moving, plot_moving, READINGS))
