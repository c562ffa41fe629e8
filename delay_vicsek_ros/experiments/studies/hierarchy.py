"""Study 5: leadership hierarchies (Outlook, paragraph 2).

The Sec. VI setup (``linear_response``) with the N_L leaders' headings weighted w_L in their
neighbours' sums, w_L ∈ {1, 2, 5, 10} (w_L = 1: the paper), at τ ∈ {0, 5}: α from ⟨κ⟩ = α σ
and Var κ at σ = 0 (``ensemble.curvature_analysis``, ``analysis.response_slope``); and the
sudden-turn t_R of Fig. 3 with a weighted kicked leader (readings of REPRODUCTION.md). Against
the naive weighted-consensus estimate α(w_L)/α(1) = w_L/(1 + f(w_L − 1)), f = N_L/N; the fitness
measure, fixed before the runs, is F = α/√Var κ (the response to the bias in units of the
flock's own curvature fluctuation). Verdicts by z tests (Bonferroni).
"""
from __future__ import annotations

import math

from ...params import load_config
from ..claims import Claim, fmt, pm
from ..ensemble import READINGS, curvature_analysis, relaxation_analysis
from ..plotting import COLORS, label_panels, panels, save
from ..tasks import Task
from .registry import StudyDef, register
from .distributed_response import alpha_of
from .reductions import REVISED, critical_z, z_test
from .variants import leader_weights

SIGMAS = (0.0, 0.00125, 0.0025)
SIZES = {
    "smoke": {"n": 200, "delays": (0,), "weights": (1.0, 10.0), "sigmas": SIGMAS,
              "realizations": 2, "t_i": 500, "steps": 2000, "linear_max": 0.0025,
              "kick_delay": 5, "kick_runs": 6, "kick_steps": 200, "n_boot": 10},
    "quick": {"n": 1000, "delays": (0, 5), "weights": (1.0, 2.0, 5.0, 10.0), "sigmas": SIGMAS,
              "realizations": 2, "t_i": 2000, "steps": 4500, "linear_max": 0.0025,
              "kick_delay": 5, "kick_runs": 100, "kick_steps": 600, "n_boot": 100},
    "full": {"n": 1000, "delays": (0, 5), "weights": (1.0, 2.0, 5.0, 10.0), "sigmas": SIGMAS,
             "realizations": 10, "t_i": 10000, "steps": 30000, "linear_max": 0.0025,
             "kick_delay": 5, "kick_runs": 1000, "kick_steps": 600, "n_boot": 200},
}

EXPECTATION = ("“information spreading in more complex interaction networks, e.g., with "
               "distributed individual weights for the flock members. Such leadership "
               "hierarchies are often observed in natural groups, and it has been argued that "
               "they increase the group fitness”")


def _bias(cfg, tau, w, sigma, seed):
    n = cfg["n"]
    n_l = max(1, int(round(0.05 * n)))
    return load_config("linear_response", leader_weights(w) | {
        "n_particles": n, "n_leaders": n_l, "delay": tau, "seed": seed,
        "turn_angle": sigma * n / n_l, "leader_start": cfg["t_i"], "steps": cfg["steps"]})


def tasks(cfg) -> dict:
    out = {("bias", tau, w, sg, r): Task.of(_bias(cfg, tau, w, sg, r))
           for tau in cfg["delays"] for w in cfg["weights"] for sg in cfg["sigmas"]
           for r in range(cfg["realizations"])}
    for w in cfg["weights"]:
        for s in range(cfg["kick_runs"]):
            out[("kick", w, s)] = Task.of(load_config("sudden_turn", leader_weights(w) | {
                "delay": cfg["kick_delay"], "seed": s, "steps": cfg["kick_steps"]}))
    return out


def compute(cfg, runs) -> dict:
    n = cfg["n"]
    out = {"delays": list(cfg["delays"]), "weights": list(cfg["weights"]), "alpha": {},
           "var": {}, "t_R": {}, "leader_fraction": max(1, int(round(0.05 * n))) / n}
    for tau in cfg["delays"]:
        for w in cfg["weights"]:
            st = {sg: curvature_analysis([runs[("bias", tau, w, sg, r)]
                                          for r in range(cfg["realizations"])], sg)
                  for sg in cfg["sigmas"]}
            out["alpha"][(tau, w)] = alpha_of(st, cfg["sigmas"], cfg["linear_max"])
            out["var"][(tau, w)] = (st[0.0]["var"], st[0.0]["var_err"])
    for w in cfg["weights"]:
        rel = relaxation_analysis([runs[("kick", w, s)] for s in range(cfg["kick_runs"])],
                                  cfg["kick_delay"], n_boot=cfg["n_boot"])
        out["t_R"][w] = {r: (rel[f"t_R_{r}"], rel[f"t_R_{r}_err"]) for r in READINGS}
    return out


LEVEL = 0.05             # family-wise level of the z tests (Bonferroni)

ALPHA_CRITERION = (f"one-sided z test of α(largest w_L) − α(1) at every τ, Bonferroni at "
                   f"{LEVEL:g}: supported if it is significantly positive at every τ; not "
                   "supported if significantly negative at some τ; inconclusive "
                   "otherwise") + REVISED
NAIVE_CRITERION = (f"two-sided z test of α(w_L)/α(1) against w_L/(1 + f(w_L − 1)) at every "
                   f"(τ, w_L > 1), Bonferroni at {LEVEL:g}: supported if no |z| exceeds the "
                   "critical value; not supported if one does (effect: the excess "
                   "ratio/naive − 1); "
                   "inconclusive if an error is missing") + REVISED
FITNESS_CRITERION = (f"fitness F = α/√Var κ (response over fluctuation), fixed before the runs; "
                     f"one-sided z test of F(largest w_L) − F(1) at every τ, Bonferroni at "
                     f"{LEVEL:g}: supported if significantly positive at every τ; not supported "
                     "if significantly negative at some τ; inconclusive otherwise") + REVISED
TR_CRITERION = (f"z tests of t_R(largest w_L) − t_R(1) under the readings recovery (99 % of the "
                f"dip, first crossing) and recovery_settle (stays within 1 %), Bonferroni at "
                f"{LEVEL:g} over the two: supported if t_R falls significantly under both; not "
                "supported if it rises significantly under one; inconclusive otherwise") + REVISED


def naive_ratio(weight: float, leader_fraction: float) -> float:
    """α(w_L)/α(1) of the naive weighted consensus: the leaders' share of the weighted heading
    sum, w f/(1 + f(w − 1)), over its value f at w = 1 (f = N_L/N)."""
    return weight / (1.0 + leader_fraction * (weight - 1.0))


def ratio(a: tuple[float, float], b: tuple[float, float]) -> tuple[float, float]:
    """a/b with its first-order error (relative errors in quadrature)."""
    r = a[0] / b[0]
    return r, abs(r) * math.hypot(a[1] / a[0], b[1] / b[0])


def fitness(alpha: tuple[float, float], var: tuple[float, float]) -> tuple[float, float]:
    """F = α/√Var κ ± first-order error: the steady turn per step bought by the bias, in units
    of the flock's own curvature fluctuation."""
    f = alpha[0] / math.sqrt(var[0])
    return f, abs(f) * math.hypot(alpha[1] / alpha[0], 0.5 * var[1] / var[0])


def _one_sided(zs: list[float], zc: float) -> str:
    if any(not math.isfinite(z) for z in zs):
        return "inconclusive"
    if all(z > zc for z in zs):
        return "supported"
    return "not supported" if any(z < -zc for z in zs) else "inconclusive"


def claims(cfg, res) -> list:
    ws, taus = res["weights"], res["delays"]
    a = res["alpha"]
    zc1 = critical_z(len(taus), 2 * LEVEL)          # one-sided at LEVEL: two-sided at 2 LEVEL
    za = [z_test(a[(t, ws[-1])][0], a[(t, ws[-1])][1], a[(t, ws[0])][0], a[(t, ws[0])][1]).z
          for t in taus]
    out = [Claim(
        "Do weighted leaders (a leadership hierarchy) steer the flock more: does α grow with "
        "w_L?", "hierarchies “increase the group fitness”",
        "; ".join(f"τ={t}: " + ", ".join(f"w_L={w:g}: α {pm(*a[(t, w)])}" for w in ws)
                  + f" (z = {fmt(z, 3)})" for t, z in zip(taus, za)),
        _one_sided(za, zc1),
        f"N_L = 5 % of N random leaders; weighted fit ⟨κ⟩ = α σ over σ ≤ {cfg['linear_max']:g}",
        {"alpha": {f"{t},{w:g}": v for (t, w), v in a.items()}}, ALPHA_CRITERION)]
    f = res["leader_fraction"]
    cases = [(t, w) for t in taus for w in ws if w != ws[0]]
    zc = critical_z(max(1, len(cases)), LEVEL)
    rows, zs = [], []
    for t, w in cases:
        r = ratio(a[(t, w)], a[(t, ws[0])])
        nv = naive_ratio(w, f)
        zt = z_test(r[0], r[1], nv)
        zs.append(zt.z)
        rows.append(f"τ={t}, w_L={w:g}: {pm(*r)} vs {fmt(nv, 3)} (excess "
                    f"{fmt(100 * zt.relative, 2)} %, z = {fmt(zt.z, 2)})")
    nverdict = ("inconclusive" if any(not math.isfinite(z) for z in zs) else
                ("not supported" if any(abs(z) > zc for z in zs) else "supported"))
    out.append(Claim(
        "Is α(w_L)/α(1) the naive weighted-consensus estimate w_L/(1 + f(w_L − 1))?",
        f"naive estimate: the leaders' share of the weighted heading sum (f = N_L/N = {fmt(f)})",
        "; ".join(rows) + f"; critical |z| = {fmt(zc, 3)}", nverdict,
        "ratio errors to first order", {"z": zs}, NAIVE_CRITERION))
    fit = {k: fitness(a[k], res["var"][k]) for k in a}
    zf = [z_test(fit[(t, ws[-1])][0], fit[(t, ws[-1])][1], fit[(t, ws[0])][0],
                 fit[(t, ws[0])][1]).z for t in taus]
    out.append(Claim(
        "Does a hierarchy raise the fitness F = α/√Var κ (response over fluctuation)?",
        "hierarchies “increase the group fitness”",
        "; ".join(f"τ={t}: " + ", ".join(f"w_L={w:g}: F {pm(*fit[(t, w)])}" for w in ws)
                  + f" (z = {fmt(z, 3)})" for t, z in zip(taus, zf)),
        _one_sided(zf, zc1), "Var κ at σ = 0 (SEM over realizations); F defined in the code "
        "before the runs", {"fitness": {f"{t},{w:g}": v for (t, w), v in fit.items()}},
        FITNESS_CRITERION))
    out.append(Claim(
        "Var κ at σ = 0 against w_L", "(no expectation stated)",
        "; ".join(f"τ={t}: " + ", ".join(f"w_L={w:g}: {pm(*res['var'][(t, w)])}" for w in ws)
                  for t in taus), "info", "(Δκ)² after t_I, SEM over realizations", {}))
    tr = res["t_R"]
    zc2 = critical_z(2, LEVEL)
    zt = {r: z_test(tr[ws[-1]][r][0], tr[ws[-1]][r][1], tr[ws[0]][r][0], tr[ws[0]][r][1]).z
          for r in ("recovery", "recovery_settle")}
    if any(not math.isfinite(z) for z in zt.values()):
        tv = "inconclusive"
    elif any(z > zc2 for z in zt.values()):
        tv = "not supported"
    else:
        tv = "supported" if all(z < -zc2 for z in zt.values()) else "inconclusive"
    out.append(Claim(
        f"Does a weighted kicked leader make the flock relax faster (sudden turn, τ = "
        f"{cfg['kick_delay']})?", "superspreaders: “a rapid increase in ... spreading”",
        "; ".join(f"w_L={w:g}: " + ", ".join(f"{r} {pm(*tr[w][r])}" for r in READINGS)
                  for w in ws) + "; z (largest w_L − 1): " + ", ".join(
            f"{r} {fmt(z, 3)}" for r, z in zt.items()),
        tv, f"{cfg['kick_runs']} runs per w_L, bootstrap errors", {"z": zt}, TR_CRITERION))
    return out


def plot(cfg, res, path) -> str:
    fig, axes = panels(1, 3, width=13, height=3.6)
    ws = res["weights"]
    for c, t in zip(COLORS, res["delays"]):
        for ax, key in ((axes[0], "alpha"), (axes[1], "var")):
            ax.errorbar(ws, [res[key][(t, w)][0] for w in ws], [res[key][(t, w)][1] for w in ws],
                        fmt="o-", ms=4, capsize=2, color=c, label=f"τ = {t}")
    for ax, lab in ((axes[0], "α"), (axes[1], "Var κ (σ = 0)"), (axes[2], "t_R")):
        ax.set_xscale("log")
        ax.set_xlabel("leader weight w_L")
        ax.set_ylabel(lab)
    for c, (r, m) in zip(COLORS, zip(READINGS, "os^")):
        axes[2].errorbar(ws, [res["t_R"][w][r][0] for w in ws], [res["t_R"][w][r][1] for w in ws],
                         fmt=m + "-", ms=4, capsize=2, color=c, label=r)
    axes[2].set_title(f"sudden turn, τ = {cfg['kick_delay']}", fontsize=9)
    for ax in axes:
        ax.legend(fontsize=7)
    label_panels(axes)
    return save(fig, path)


STUDY = register(StudyDef(
    "hierarchy", 5, "Leadership hierarchies: weighted leaders", "Outlook (Sec. VII, paragraph 2)",
    EXPECTATION, SIZES, tasks, compute, claims, plot,
    "Sec. VI setup (N = 10³, ρ0 = 4, η = 0.1, N_L = 50) with the leaders weighted w_L ∈ {1, 2, 5, "
    "10} in their neighbours' sums, τ = 0 and 5: α from ⟨κ⟩ = α σ, Var κ at σ = 0; sudden-turn "
    "t_R (Fig. 3 setup, τ = 5) with a weighted kicked leader under the readings of "
    "REPRODUCTION.md (the settle reading reported beside the first crossing). α(w_L)/α(1) "
    "against the naive weighted-consensus estimate w_L/(1 + f(w_L − 1)), f = N_L/N; fitness "
    "F = α/√Var κ, defined before the runs; z tests with Bonferroni over the cases."))
