"""The offline analyses of the paper's rules (Secs. III-VI) and the two cross-group tables.

* ``kick``: relaxation time t_R under every reading, delay-spike period (``relaxation.json``);
* ``bias``: ⟨κ⟩, Var κ after t_I (from the provenance), ⟨κ⟩/σ, P(κ) with its Gaussian fit
  (``kappa.json``, ``kappa_hist.csv``, ``kappa_hist.png``);
* ``hold``: θ_i(t), θ̇_i(t) vs d_i with ⟨·⟩_nn (``profiles.csv``, ``profiles.png``), T_i,
  dispersion relations — total and per half-plane, raw and with the Sec. V.B smoothing
  (``dispersion.csv``, ``dispersion.png``, fits in ``signal.json``);
* ``turn``: leader dwell time, take-up of the turn, coherence (``maneuver.json``).

Across groups: ⟨κ⟩ vs σ per delay with the response slope α (``response.csv``, from the bias
groups) and t_R vs τ (``relaxation.csv``, from the kick groups).
"""
from __future__ import annotations

import math
import os

from ...analysis import response_slope
from ..claims import fmt, pm
from ..ensemble import (READINGS, curvature_analysis, maneuver_ensemble, relaxation_analysis,
                        signal_ensemble)
from .registry import CrossTable, GroupContext, RuleAnalysis, register, register_cross, write_csv


# ------------------------------------------------------------------------------ kick
def _kick(ctx: GroupContext) -> dict:
    rel = relaxation_analysis(ctx.runs, ctx.params.delay, n_boot=100)
    out = {k: v for k, v in rel.items() if k not in ("t", "mean", "sem")}
    ctx.dump("relaxation.json", out)
    return out


def _describe_kick(r: dict, p: dict) -> str:
    return ("; t_R " + ", ".join(f"{k}: {pm(r[f't_R_{k}'], r[f't_R_{k}_err'])}"
                                 for k in READINGS)
            + f"; spike period {fmt(r['spike_period'])}")


# ------------------------------------------------------------------------------ bias
def _bias(ctx: GroupContext) -> dict:
    p = ctx.params
    k = curvature_analysis(ctx.runs, p.bias_strength)
    keep = {x: v for x, v in k.items() if x not in ("gaussian",)}
    gauss = k["gaussian"]
    if gauss is not None:
        keep["gaussian"] = {x: v for x, v in gauss.items()
                            if x not in ("bin_centers", "density", "fitted", "bin_edges")}
    keep["transient"] = p.leader_start
    ctx.dump("kappa.json", keep)
    if ctx.gdir is not None and gauss is not None:
        ctx.csv("kappa_hist.csv", ["kappa", "density", "gaussian"],
                zip(gauss["bin_centers"], gauss["density"], gauss["fitted"]))
        if ctx.plots:
            _plot_hist(gauss, ctx.path("kappa_hist.png"), p)
    return keep


def _describe_bias(k: dict, p: dict) -> str:
    head = (f"; σ = {fmt(k['sigma'])}, ⟨κ⟩ = {pm(k['mean'], k['mean_err'])}, "
            f"Var κ = {pm(k['var'], k['var_err'])} (t ≥ t_I = {p['leader_start']})")
    if k["sigma"]:
        head += f", ⟨κ⟩/σ = {pm(k['response'], k['response_err'])}"
    return head


# ------------------------------------------------------------------------------ hold
def _hold(ctx: GroupContext) -> dict:
    runs = ctx.runs
    sig = signal_ensemble(runs, window=ctx.window, n_boot=0 if len(runs) < 3 else 20)
    disp = sig["dispersion"]
    out = {
        "window": sig["window"], "time_at": sig["time_at"],
        "fits": {n: {"slope": d["slope"], "slope_err": d["slope_err"],
                     "exponent": d["exponent"], "exponent_err": d["exponent_err"]}
                 for n, d in disp.items() if not n.startswith("hist")},
        "front": dict(zip(map(int, sig["profiles"]["steps"]), sig["front_max"]))}
    ctx.dump("signal.json", out)
    if ctx.gdir is not None:
        pr = sig["profiles"]
        rows = []
        for half in ("all", "upper", "lower"):
            h = pr[half]
            for j, s in enumerate(pr["steps"]):
                for dd, th, ra in zip(h["distance"], h["theta"][:, j], h["rate"][:, j]):
                    rows.append((half, int(s), dd, th, ra))
        ctx.csv("profiles.csv", ["half_plane", "step", "distance_nn", "theta_nn", "rate_nn"],
                rows)
        drows = []
        for n, d in disp.items():
            if n.startswith("hist"):
                continue
            drows += [(n, t, x) for t, x in zip(d["times"], d["distances"])]
        ctx.csv("dispersion.csv", ["relation", "time_nn", "distance_nn"], drows)
        ctx.csv("mean_rate.csv", ["step", "mean_rate", "sem"],
                zip(sig["rate_steps"], sig["mean_rate"], sig["mean_rate_sem"]))
        if ctx.plots:
            _plot_signal(sig, ctx.gdir, ctx.params)
    return out


def _describe_hold(s: dict, p: dict) -> str:
    f = s["fits"]["total"]
    return (f"; dispersion slope {pm(f['slope'], f['slope_err'])} R/step, exponent "
            f"{pm(f['exponent'], f['exponent_err'])}")


# ------------------------------------------------------------------------------ turn
def _turn(ctx: GroupContext) -> dict:
    m = maneuver_ensemble(ctx.runs)
    out = {k: v for k, v in m.items() if k not in ("phi", "steps")}
    ctx.dump("maneuver.json", out)
    return out


def _describe_turn(m: dict, p: dict) -> str:
    return (f"; dwell {pm(m['dwell'], m['dwell_err'])}, turn taken up "
            f"{pm(m['impact'], m['impact_err'])} rad")


register(RuleAnalysis("kick", "relaxation", _kick, _describe_kick,
                      "relaxation time t_R under every reading, delay-spike period (Sec. IV)"))
register(RuleAnalysis("bias", "kappa", _bias, _describe_bias,
                      "⟨κ⟩, Var κ after t_I, ⟨κ⟩/σ, P(κ) and its Gaussian fit (Sec. VI)"))
register(RuleAnalysis("hold", "signal", _hold, _describe_hold,
                      "signal profiles θ_i, θ̇_i vs d_i, dispersion relations (Sec. V)"))
register(RuleAnalysis("turn", "maneuver", _turn, _describe_turn,
                      "leader dwell time, take-up of the turn, coherence (Sec. III)"))


# --------------------------------------------------------------------- across groups
def _cross_response(groups: list) -> dict:
    pts = []
    for g in groups:
        if g["rule"] == "bias":
            k = g["kappa"]
            pts.append({"delay": g["params"]["delay"], "sigma": k["sigma"], "mean": k["mean"],
                        "mean_err": k["mean_err"], "var": k["var"], "var_err": k["var_err"],
                        "response": k["response"], "runs": g["runs"]})
    if not pts:
        return {}
    slopes = {}
    for tau in sorted({p["delay"] for p in pts}):
        sel = [p for p in pts if p["delay"] == tau and p["sigma"] != 0]
        if sel:
            errs = [p["mean_err"] for p in sel]
            ok = all(math.isfinite(e) and e > 0 for e in errs)
            a = response_slope([p["sigma"] for p in sel], [p["mean"] for p in sel],
                               errs if ok else None)
            slopes[tau] = {"alpha": a.alpha, "alpha_err": a.alpha_error,
                           "one_over_1_plus_tau": 1 / (1 + tau), "points": a.n_points}
    return {"points": sorted(pts, key=lambda p: (p["delay"], p["sigma"])), "alpha": slopes}


def _write_response(out: str, value: dict) -> None:
    write_csv(os.path.join(out, "response.csv"),
              ["delay", "sigma", "mean_kappa", "mean_err", "var_kappa", "var_err",
               "response", "runs"],
              ([r["delay"], r["sigma"], r["mean"], r["mean_err"], r["var"],
                r["var_err"], r["response"], r["runs"]] for r in value["points"]))


def _cross_relaxation(groups: list) -> list:
    rows = []
    for g in groups:
        if g["rule"] == "kick":
            r = g["relaxation"]
            rows.append({"delay": g["params"]["delay"], "runs": g["runs"],
                         "spike_period": r["spike_period"],
                         **{k: r[k] for k in r if k.startswith("t_R_")}})
    return sorted(rows, key=lambda r: r["delay"])


def _write_relaxation(out: str, rows: list) -> None:
    keys = [f"t_R_{k}" for k in READINGS]
    write_csv(os.path.join(out, "relaxation.csv"), ["delay"] + keys +
              [k + "_err" for k in keys] + ["spike_period", "runs"],
              ([r["delay"]] + [r[k] for k in keys] + [r[k + "_err"] for k in keys]
               + [r["spike_period"], r["runs"]] for r in rows))


register_cross(CrossTable("response", _cross_response, _write_response,
                          "⟨κ⟩ vs σ per delay, response slope α (bias groups)"))
register_cross(CrossTable("relaxation", _cross_relaxation, _write_relaxation,
                          "t_R vs τ (kick groups)"))


# ------------------------------------------------------------------------- plots
def _plot_hist(g, path, p) -> None:
    from ..plotting import panels, save

    fig, (ax,) = panels(1, 1, width=5, height=3.4)
    ax.step(g["bin_centers"], g["density"], where="mid", label="P(κ)")
    ax.plot(g["bin_centers"], g["fitted"], "k--", lw=1,
            label=f"Gaussian, mean {fmt(g['mean'])}, std {fmt(g['std'])}")
    ax.set_xlabel("κ")
    ax.set_ylabel("density")
    ax.set_title(f"τ = {p.delay}, σ = {fmt(p.bias_strength)}", fontsize=9)
    ax.legend(fontsize=7)
    save(fig, path)


def _plot_signal(sig, gdir, p) -> None:
    from ..plotting import COLORS, panels, save

    fig, axes = panels(1, 2, width=10, height=3.6)
    pr = sig["profiles"]
    for c, j in zip(COLORS, range(min(5, len(pr["steps"])))):
        axes[0].plot(pr["all"]["distance"], pr["all"]["theta"][:, j], color=c, lw=1,
                     label=f"t = {pr['steps'][j]}")
        axes[1].plot(pr["all"]["distance"], pr["all"]["rate"][:, j], color=c, lw=1)
    for ax, lab in zip(axes, ("⟨θ_i⟩_nn", "⟨θ̇_i⟩_nn")):
        ax.set_xlabel("⟨d_i⟩_nn [R]")
        ax.set_ylabel(lab)
        ax.set_yscale("symlog", linthresh=1e-6)
    axes[0].legend(fontsize=7)
    save(fig, os.path.join(gdir, "profiles.png"))
    fig, (ax,) = panels(1, 1, width=5, height=3.6)
    for name, c in (("total", "tab:blue"), ("upper", "tab:red"), ("lower", "gold"),
                    ("total_smooth", "tab:green")):
        d = sig["dispersion"][name]
        ax.plot(d["times"], d["distances"], color=c, lw=1, label=name)
    ax.set_xlabel("⟨T_i⟩_nn")
    ax.set_ylabel("⟨d_i⟩_nn [R]")
    ax.set_title(f"τ = {p.delay}, v0 = {p.speed:g}", fontsize=9)
    ax.legend(fontsize=7)
    save(fig, os.path.join(gdir, "dispersion.png"))

