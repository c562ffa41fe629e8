"""``delay-vicsek analyze``: offline analysis of recorded bags (no ROS graph).

Each bag is one realization. Bags are opened through ``msg_tools`` (message counts checked against
``metadata.yaml``), their parameters come from the provenance JSON, and each is reduced by the
same :class:`~.summaries.RunSummarizer` the experiments use. Bags whose parameters agree except
for the seed form an ensemble (a *group*); each group is analysed with the functions of
:mod:`.ensemble` according to its leader rule:

* every group: Φ(t) averaged over runs (``phi.csv``, ``polarization.png``), decay time Φ = 1/e;
* ``kick``: relaxation time t_R under every reading, delay-spike period (``relaxation.json``);
* ``bias``: ⟨κ⟩, Var κ after t_I (from the provenance), ⟨κ⟩/σ, P(κ) with its Gaussian fit
  (``kappa.json``, ``kappa_hist.csv``, ``kappa_hist.png``);
* ``hold``: θ_i(t), θ̇_i(t) vs d_i with ⟨·⟩_nn (``profiles.csv``, ``profiles.png``), T_i,
  dispersion relations — total and per half-plane, raw and with the Sec. V.B smoothing
  (``dispersion.csv``, ``dispersion.png``, fits in ``signal.json``);
* ``turn``: leader dwell time, take-up of the turn, coherence (``maneuver.json``).

Across groups: ⟨κ⟩ vs σ per delay with the response slope α (``response.csv``) and t_R vs τ
(``relaxation.csv``). ``summary.json`` collects everything; a short text summary goes to stdout.
"""
from __future__ import annotations

import csv
import math
import os
from typing import Any, Iterable, Sequence

import numpy as np

from ..analysis import response_slope
from .claims import dumps, fmt, pm
from .ensemble import (EnsembleError, READINGS, curvature_analysis, decay_analysis,
                       maneuver_ensemble, polarization_curve, relaxation_analysis,
                       signal_ensemble)
from .summaries import bag_frames, read_bag_run, summarize

__all__ = ["analyze", "AnalyzeError", "group_key"]


class AnalyzeError(ValueError):
    """Bags that cannot be analysed together (e.g. none given, mixed N in one group)."""


def group_key(params) -> tuple:
    d = params.to_dict()
    d.pop("seed")
    return tuple(sorted(d.items()))


def _group_name(p) -> str:
    parts = [p.leader_rule, f"N{p.n_particles}", f"tau{p.delay}", f"v{p.speed:g}",
             f"eta{p.noise:g}"]
    if p.leader_rule != "none":
        parts.append(f"phi{p.turn_angle:g}")
    from ..engine.composed import PAPER_PATH   # a model variant names its parts

    parts += [f"{getattr(p, k)}" for k, v in PAPER_PATH.items() if getattr(p, k) != v]
    return "_".join(parts)


def _write_csv(path: str, header: Sequence[str], rows: Iterable[Sequence[Any]]) -> None:
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for r in rows:
            w.writerow([f"{x:.10g}" if isinstance(x, (float, np.floating)) else x for x in r])


def analyze(bags: Sequence[str], out: str | None = None, *, window: int | None = None,
            plots: bool = True, log=print) -> dict:
    """Analyse bags (each a realization); write tables/plots to ``out`` (None: nothing written).

    ``window``: the ⟨·⟩_nn window (default N_runs of the group, the paper's choice).
    Returns the summary dict (what ``summary.json`` holds).
    """
    if not bags:
        raise AnalyzeError("no bag given")
    if out is not None and os.path.exists(out) and not os.path.isdir(out):
        raise AnalyzeError(f"output directory --out {out!r} exists and is not a directory; "
                           "choose another path")
    try:
        return _analyze(bags, out, window, plots, log)
    except OSError as exc:
        target = os.path.abspath(os.fspath(exc.filename)) if exc.filename else ""
        if out is None or not target.startswith(os.path.abspath(out)):
            raise
        raise AnalyzeError(f"cannot write the analysis into --out {out!r}: {exc.strerror} "
                           f"({exc.filename}); the bags are unchanged") from None


def _analyze(bags, out, window, plots, log) -> dict:
    groups: dict[tuple, dict] = {}
    for path in bags:
        run = read_bag_run(path)
        summ = summarize(run.params, run.leaders, bag_frames(run))
        g = groups.setdefault(group_key(run.params), {"params": run.params, "runs": [],
                                                      "bags": [], "seeds": []})
        if run.params.seed in g["seeds"]:
            raise AnalyzeError(f"bag '{path}' repeats seed {run.params.seed} of bag "
                               f"'{g['bags'][g['seeds'].index(run.params.seed)]}': the runs "
                               "of an ensemble must be independent realizations")
        g["runs"].append(summ)
        g["bags"].append(os.fspath(path))
        g["seeds"].append(run.params.seed)
        if run.provenance.get("interrupted_at_step") is not None:
            log(f"note: bag '{path}' was interrupted at step "
                f"{run.provenance['interrupted_at_step']}")
    names: dict[str, int] = {}
    report: dict[str, Any] = {"groups": []}
    for g in groups.values():
        name = _group_name(g["params"])
        names[name] = names.get(name, 0) + 1
        if names[name] > 1:
            name += f"_{names[name]}"
        gdir = os.path.join(out, name) if out is not None else None
        if gdir is not None:
            os.makedirs(gdir, exist_ok=True)
        res = _analyze_group(g, gdir, window, plots)
        res["name"] = name
        report["groups"].append(res)
        log(_describe(res))
    report["response"] = _cross_response(report["groups"])
    report["relaxation"] = _cross_relaxation(report["groups"])
    if out is not None:
        os.makedirs(out, exist_ok=True)
        if report["response"]:
            _write_csv(os.path.join(out, "response.csv"),
                       ["delay", "sigma", "mean_kappa", "mean_err", "var_kappa", "var_err",
                        "response", "runs"],
                       ([r["delay"], r["sigma"], r["mean"], r["mean_err"], r["var"],
                         r["var_err"], r["response"], r["runs"]] for r in
                        report["response"]["points"]))
        if report["relaxation"]:
            keys = [f"t_R_{k}" for k in READINGS]
            _write_csv(os.path.join(out, "relaxation.csv"), ["delay"] + keys +
                       [k + "_err" for k in keys] + ["spike_period", "runs"],
                       ([r["delay"]] + [r[k] for k in keys] + [r[k + "_err"] for k in keys]
                        + [r["spike_period"], r["runs"]] for r in report["relaxation"]))
        with open(os.path.join(out, "summary.json"), "w", encoding="utf-8") as fh:
            fh.write(dumps(report))
        log(f"tables and plots: {os.path.abspath(out)}")
    return report


def _analyze_group(g: dict, gdir: str | None, window: int | None, plots: bool) -> dict:
    p, runs = g["params"], g["runs"]
    res: dict[str, Any] = {"params": p.to_dict(), "seeds": g["seeds"], "bags": g["bags"],
                           "runs": len(runs), "rule": p.leader_rule}
    try:
        curve = polarization_curve(runs)
    except EnsembleError as exc:
        raise AnalyzeError(f"bags {g['bags']}: {exc}") from None
    res["phi_final"] = float(curve["mean"][-1])
    res["phi_final_err"] = float(curve["sem"][-1])
    dec = decay_analysis(runs, n_boot=100)
    res["decay_time"], res["decay_time_err"] = dec["decay_time"], dec["decay_time_err"]
    if gdir is not None:
        _write_csv(os.path.join(gdir, "phi.csv"), ["step", "phi_mean", "phi_sem", "runs"],
                   ((int(s), m, e, len(runs)) for s, m, e in
                    zip(curve["steps"], curve["mean"], curve["sem"])))
        if plots:
            _plot_phi(curve, os.path.join(gdir, "polarization.png"), p)
    if p.leader_rule == "kick":
        rel = relaxation_analysis(runs, p.delay, n_boot=100)
        res["relaxation"] = {k: v for k, v in rel.items() if k not in ("t", "mean", "sem")}
        _dump(gdir, "relaxation.json", res["relaxation"])
    elif p.leader_rule == "bias":
        k = curvature_analysis(runs, p.bias_strength)
        keep = {x: v for x, v in k.items() if x not in ("gaussian",)}
        gauss = k["gaussian"]
        if gauss is not None:
            keep["gaussian"] = {x: v for x, v in gauss.items()
                                if x not in ("bin_centers", "density", "fitted", "bin_edges")}
        keep["transient"] = p.leader_start
        res["kappa"] = keep
        _dump(gdir, "kappa.json", keep)
        if gdir is not None and gauss is not None:
            _write_csv(os.path.join(gdir, "kappa_hist.csv"), ["kappa", "density", "gaussian"],
                       zip(gauss["bin_centers"], gauss["density"], gauss["fitted"]))
            if plots:
                _plot_hist(gauss, os.path.join(gdir, "kappa_hist.png"), p)
    elif p.leader_rule == "hold":
        sig = signal_ensemble(runs, window=window, n_boot=0 if len(runs) < 3 else 20)
        disp = sig["dispersion"]
        res["signal"] = {
            "window": sig["window"], "time_at": sig["time_at"],
            "fits": {n: {"slope": d["slope"], "slope_err": d["slope_err"],
                         "exponent": d["exponent"], "exponent_err": d["exponent_err"]}
                     for n, d in disp.items() if not n.startswith("hist")},
            "front": dict(zip(map(int, sig["profiles"]["steps"]), sig["front_max"]))}
        _dump(gdir, "signal.json", res["signal"])
        if gdir is not None:
            pr = sig["profiles"]
            rows = []
            for half in ("all", "upper", "lower"):
                h = pr[half]
                for j, s in enumerate(pr["steps"]):
                    for dd, th, ra in zip(h["distance"], h["theta"][:, j], h["rate"][:, j]):
                        rows.append((half, int(s), dd, th, ra))
            _write_csv(os.path.join(gdir, "profiles.csv"),
                       ["half_plane", "step", "distance_nn", "theta_nn", "rate_nn"], rows)
            drows = []
            for n, d in disp.items():
                if n.startswith("hist"):
                    continue
                drows += [(n, t, x) for t, x in zip(d["times"], d["distances"])]
            _write_csv(os.path.join(gdir, "dispersion.csv"),
                       ["relation", "time_nn", "distance_nn"], drows)
            _write_csv(os.path.join(gdir, "mean_rate.csv"), ["step", "mean_rate", "sem"],
                       zip(sig["rate_steps"], sig["mean_rate"], sig["mean_rate_sem"]))
            if plots:
                _plot_signal(sig, gdir, p)
    elif p.leader_rule == "turn":
        m = maneuver_ensemble(runs)
        res["maneuver"] = {k: v for k, v in m.items() if k not in ("phi", "steps")}
        _dump(gdir, "maneuver.json", res["maneuver"])
    return res


def _dump(gdir, name, obj) -> None:
    if gdir is not None:
        with open(os.path.join(gdir, name), "w", encoding="utf-8") as fh:
            fh.write(dumps(obj))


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


def _cross_relaxation(groups: list) -> list:
    rows = []
    for g in groups:
        if g["rule"] == "kick":
            r = g["relaxation"]
            rows.append({"delay": g["params"]["delay"], "runs": g["runs"],
                         "spike_period": r["spike_period"],
                         **{k: r[k] for k in r if k.startswith("t_R_")}})
    return sorted(rows, key=lambda r: r["delay"])


def _describe(res: dict) -> str:
    p = res["params"]
    head = (f"{res['name']}: {res['runs']} run(s), seeds {res['seeds'][:5]}"
            f"{'...' if len(res['seeds']) > 5 else ''}; Φ(end) = "
            f"{pm(res['phi_final'], res['phi_final_err'])}")
    if res["rule"] == "kick":
        r = res["relaxation"]
        head += "; t_R " + ", ".join(f"{k}: {pm(r[f't_R_{k}'], r[f't_R_{k}_err'])}"
                                     for k in READINGS)
        head += f"; spike period {fmt(r['spike_period'])}"
    elif res["rule"] == "bias":
        k = res["kappa"]
        head += (f"; σ = {fmt(k['sigma'])}, ⟨κ⟩ = {pm(k['mean'], k['mean_err'])}, "
                 f"Var κ = {pm(k['var'], k['var_err'])} (t ≥ t_I = {p['leader_start']})")
        if k["sigma"]:
            head += f", ⟨κ⟩/σ = {pm(k['response'], k['response_err'])}"
    elif res["rule"] == "hold":
        f = res["signal"]["fits"]["total"]
        head += (f"; dispersion slope {pm(f['slope'], f['slope_err'])} R/step, exponent "
                 f"{pm(f['exponent'], f['exponent_err'])}")
    elif res["rule"] == "turn":
        m = res["maneuver"]
        head += (f"; dwell {pm(m['dwell'], m['dwell_err'])}, turn taken up "
                 f"{pm(m['impact'], m['impact_err'])} rad")
    if math.isfinite(res["decay_time"]):
        head += f"; decay time (Φ = 1/e) {pm(res['decay_time'], res['decay_time_err'])}"
    return head


# ------------------------------------------------------------------------- plots
def _plot_phi(curve, path, p) -> None:
    from .plotting import panels, save

    fig, (ax,) = panels(1, 1, width=5, height=3.4)
    ax.plot(curve["steps"], curve["mean"], lw=1.1)
    if curve["runs"].shape[0] > 1:
        ax.fill_between(curve["steps"], curve["mean"] - curve["sem"],
                        curve["mean"] + curve["sem"], alpha=0.3)
    ax.set_xlabel("step")
    ax.set_ylabel("Φ(t)")
    ax.set_title(f"{p.leader_rule}, τ = {p.delay}, {curve['runs'].shape[0]} run(s)", fontsize=9)
    save(fig, path)


def _plot_hist(g, path, p) -> None:
    from .plotting import panels, save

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
    from .plotting import COLORS, panels, save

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
