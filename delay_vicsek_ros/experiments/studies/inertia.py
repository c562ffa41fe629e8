"""Study 3: delay versus inertia in collective turns (Sec. III).

Figs. 1-2 setup (``collective_turn``: N = 30, L_F = 3, v0 = 0.5, η = 0, the leader turning by
5·10⁻⁵ rad per step for 10³ steps) with the delay Vicsek model at τ ∈ {0, 1, 5, 20} and with the
inertial spin model (ISM, Cavagna et al. 2015; τ = 0) along a one-parameter family of inertias χ.
Measured, as the trajectories figure does (``ensemble.maneuver_ensemble``): the fraction of runs
whose leader still has a follower within R at t = 10³ steps, the followers' heading spread and
radius of gyration.

**Clock: the step.** The Vicsek model has no time but its step: τ, the leader's turn per step,
t = 10³ and t_R are all counted in steps, and the flock moves v0 = 0.5 per step. The ISM
advances positions by ``speed``·dt per step (dt = ``spin_time_step``), so at the same ``speed``
its flock would move dt times as far per step (10× less at dt = 0.1) and its "t = 10³" would be
another maneuver. We compare at **equal displacement per step and equal leader turn per step**:
ISM ``speed`` = v0/dt (the driven leader turns by ``turn_angle`` per step in both models), so the
leader circles with the same radius v0/φ_turn and the geometry of the turn, the kick and the
neighbourhoods is the same; "t" is the step in both. (Equal model time is not defined: the ISM's
time unit is arbitrary — J, η_f, χ, dt can be rescaled together without changing a single step.)

**The ISM per step.** With γ = η_f/χ and σ_n = dt s_n/χ (the turn of step n), the engine's scheme
is σ_{n+1} = β σ_n + α F_n, θ_{n+1} = θ_n + σ_{n+1}, F = Σ_j n_ij sin(θ_j − θ_i), where

    β = e^{−γ dt} (spin kept per step),    α = (J dt/η_f)(1 − e^{−γ dt}) (alignment gain per step).

Only (β, α) and the step length speed·dt matter. Linearised about the aligned flock, F = −L θ
(L the Laplacian of the neighbour graph, eigenvalues λ from 0 to λ_max), each mode obeys
z² − (1 + β − αλ) z + β = 0:

* overdamped, γ dt = η_f dt/χ ≫ 1: β → 0, α → J dt/η_f: θ_{n+1} = θ_n + (J dt/η_f) F — the
  alignment rate per step is (J dt/η_f) λ, about (J dt/η_f) n for a particle with n
  neighbours (the Vicsek average relaxes it at ≈ n/(n+1) per step);
* underdamped (spin waves: Jλ/χ > γ²/4, i.e. χ > η_f²/(4Jλ)): every mode oscillates with
  ω ≈ √(Jλ/χ) and |z| = √β, its amplitude decays as e^{−γ t/2} and the deficit 1 − Φ ∝ Σ θ² as
  e^{−γ t}, so 99 % of the dip is recovered after t_R ≈ ln(100)/(γ dt) = 4.6 χ/(η_f dt) steps
  (the envelope; the first crossing comes a little earlier, at a trough of the oscillation);
  inertia slows the recovery linearly in χ;
* stable iff αλ_max < 2(1 + β). The turn flock (L_F = 3) has n̄ ≈ 9 neighbours and λ_max up to
  ≈ 23, the kick flock (L_F = 6) n̄ ≈ 2.7 and λ_max ≤ 11, so a fast (large α) ISM that relaxes the
  kick quickly breaks the dense turn flock up. Unlike the Vicsek average the ISM's torque is a
  sum, not a mean: its stiffness grows with the number of neighbours.

**Family and match.** χ at fixed J = 1, η_f = 1, T = 0, dt = 0.1 (ISM speed 5), χ = 0.03 … 2.5.
J is fixed by the Vicsek model: J dt/η_f = 0.1 ≈ 1/(n̄ + 1) for the turn flock's n̄ ≈ 9, so the
overdamped end (χ → 0) is the Vicsek update linearised in that flock (``engine/dynamics/
inertial_spin.py``), and χ > 0 adds inertia to it as τ > 0 adds a delay. Along the family the
kick t_R rises monotonically from the overdamped floor ≈ 21.5 steps (χ = 0.03; the kick flock is
sparse, n̄ ≈ 2.7, so this ISM aligns it more slowly than the Vicsek average does) through the
underdamped ≈ 4.6 χ/(η_f dt) to ≈ 120 steps (χ = 2.5). Its stability bound 2(1 + β)/α rises from
21.5 (χ = 0.03) to > 100 (χ ≥ 0.3) against the turn flocks' λ_max ≈ 16 (23 at most). A faster
ISM needs a larger α, which breaks the dense turn flock up (J = 4 at χ = 0.1 does): no ISM
stable in both flocks relaxes the kick much faster than ≈ 18 steps. For every τ the delay
model's sudden-turn t_R (Fig. 3, φ = 1; 99 % of the dip recovered, first crossing,
``READINGS['recovery']``) is matched by :func:`match`: linear interpolation in χ between the first consecutive grid points whose t_R bracket it; the ISM's
observables at the match are the same linear interpolation of the two grid points', with
SE Σ w_k SE_k (the grid points share their seeds, so their errors are correlated: this is the
bound for any correlation). A t_R outside the family's range is matched to the nearest grid point and
flagged when the two t_R differ by more than 2 SE. The table shows both t_R with their errors.

**Fast turns.** At the paper's 5·10⁻⁵ rad/step the angular acceleration that χ multiplies is
essentially zero and the turn outcome follows J (the control keeps 0.99 at J = 4), so claim 2
cannot discriminate. The fast-turn scan (:data:`FAST`) turns the leader 10-40× faster, where
the followers must acquire and hold an angular velocity: it compares the family's inertial end
(χ = 1) with its overdamped end (χ = 0.03, the same J, η_f, dt and speed: χ alone changed) and
with the delay model at τ = 5, and adds an underdamped low-friction ISM as an info column.

**Control.** A t_R match fixes one combination of (χ, J, η_f): one ISM 4× stiffer, J = 4, χ = 0.3
(its kick t_R ≈ 20, near the family's floor and τ = 5's t_R) shows how much the turn outcome
depends on J at a similar t_R (an info row).
"""
from __future__ import annotations

import math

import numpy as np

from ...params import load_config
from ..claims import Claim, fmt, pm
from ..ensemble import maneuver_ensemble, relaxation_analysis
from ..plotting import COLORS, label_panels, panels, save
from ..tasks import Task
from .registry import StudyDef, register
from .reductions import REVISED, critical_z, two_proportion_z
from .variants import inertial_spin

TAU_COLORS = ("tab:green", "tab:purple", "tab:brown", "tab:gray")
V0 = 0.5                                        # the Vicsek speed of both setups (per step)
SPIN = {"coupling": 1.0, "friction": 1.0, "temperature": 0.0, "spin_time_step": 0.1}
CONTROL = {"inertia": 0.3, "coupling": 4.0}     # another J, at a similar kick t_R
#: the fast-turn scan, where the angular acceleration the ISM's χ multiplies is not ~0: the
#: leader turns at these rates (rad/step; the paper's 5·10⁻⁵ is where χ cannot matter); the
#: models: the delay model at τ = 0 and 5, the family's overdamped (χ = 0.03) and inertial
#: (χ = 1) ends at the same J, η_f (χ alone changed), and an underdamped low-friction ISM
#: (χ = 1, η_f = 0.1: spin kept 99 % per step, the regime of Cavagna et al. 2015)
FAST = {"rates": (5e-4, 2e-3), "delays": (0, 5), "inertias": (0.03, 1.0),
        "low_friction": {"inertia": 1.0, "friction": 0.1}}
SIZES = {
    "smoke": {"delays": (0, 5), "inertias": (0.3, 1.0), "runs": 4, "kick_runs": 6,
              "steps": 1000, "kick_steps": 300, "n_boot": 10, "spin": SPIN, "control": CONTROL,
              "fast": FAST | {"rates": (2e-3,)}},
    "quick": {"delays": (0, 1, 5, 20), "inertias": (0.03, 0.3, 1.0, 1.5, 2.0, 2.5), "runs": 30,
              "kick_runs": 40, "steps": 1000, "kick_steps": 600, "n_boot": 50, "spin": SPIN,
              "control": CONTROL, "fast": FAST},
    "full": {"delays": (0, 1, 5, 20),
             "inertias": (0.03, 0.1, 0.2, 0.3, 0.5, 0.7, 1.0, 1.25, 1.5, 1.75, 2.0, 2.5),
             "runs": 100, "kick_runs": 200, "steps": 1000, "kick_steps": 600, "n_boot": 100,
             "spin": SPIN, "control": CONTROL, "fast": FAST | {"rates": (2e-4, 5e-4, 2e-3)}},
}
LEVEL = 0.05             # family-wise level of the fast-turn z tests (Bonferroni)

EXPECTATION = ("“the inertia spin model allows for coherent collective turns where the leader "
               "stays inside the flock. Contrary to these findings, the time delay renders the "
               "ability of the VM to perform coherent turns even worse.”")


def spin_params(spin: dict, chi: float, coupling: float | None = None) -> dict:
    """The ISM's parameters at inertia χ, at the Vicsek model's displacement per step:
    ``speed`` = v0/dt, so that speed·dt = v0 (the docstring's clock)."""
    dt = spin["spin_time_step"]
    return inertial_spin(chi, spin["coupling"] if coupling is None else coupling,
                         spin["friction"], spin["temperature"], dt) | {"speed": V0 / dt}


def tasks(cfg) -> dict:
    out = {}

    def both(model, x, extra):
        for s in range(cfg["runs"]):
            out[("turn", model, x, s)] = Task.of(load_config(
                "collective_turn", extra | {"seed": s, "steps": cfg["steps"]}))
        for s in range(cfg["kick_runs"]):
            out[("kick", model, x, s)] = Task.of(load_config(
                "sudden_turn", extra | {"seed": s, "steps": cfg["kick_steps"]}))

    for tau in cfg["delays"]:
        both("delay", tau, {"delay": tau})
    for chi in cfg["inertias"]:
        both("spin", chi, spin_params(cfg["spin"], chi))
    c = cfg["control"]
    both("control", c["inertia"], spin_params(cfg["spin"], c["inertia"], c["coupling"]))
    for key, extra in fast_models(cfg).items():
        for rate in cfg["fast"]["rates"]:
            for s in range(cfg["runs"]):
                out[("fast", key, rate, s)] = Task.of(load_config(
                    "collective_turn", extra | {"seed": s, "steps": cfg["steps"],
                                                "turn_angle": rate}))
    return out


def fast_models(cfg) -> dict:
    """The fast-turn scan's models: name -> parameter keys (see FAST)."""
    f = cfg["fast"]
    out = {f"delay τ={t}": {"delay": t} for t in f["delays"]}
    for chi in f["inertias"]:
        out[f"ISM χ={fmt(chi)}"] = spin_params(cfg["spin"], chi)
    lf = f["low_friction"]
    out["ISM low friction"] = spin_params(cfg["spin"] | {"friction": lf["friction"]},
                                          lf["inertia"])
    return out


def nearest(t_target: float, candidates: dict) -> float:
    """The key of ``candidates`` ({χ: t_R}) whose t_R is nearest to ``t_target`` (ties: the
    smaller key; NaN-safe: NaN if nothing is finite)."""
    ok = {k: v for k, v in candidates.items() if math.isfinite(v)}
    if not ok or not math.isfinite(t_target):
        return math.nan
    return min(ok, key=lambda k: (abs(ok[k] - t_target), k))


def match(target: tuple[float, float], family: dict) -> dict:
    """Match a t_R ``target`` = (value, SE) in the ``family`` {χ: (t_R, SE)}.

    Rule: sort the grid by χ (points with a finite t_R only); the first consecutive pair
    χ_k < χ_{k+1} whose t_R bracket the target gives χ* = χ_k + w (χ_{k+1} − χ_k),
    w = (T − t_k)/(t_{k+1} − t_k), with t_R(χ*) = T ± ((1−w) e_k + w e_{k+1}) (the grid
    points share their seeds: the errors add linearly, the bound for any correlation) and
    χ* ± √(SE_T² + SE(χ*)²)/|slope|. Otherwise (the target is outside the family's range) the
    nearest grid point in t_R, weight 1. ``z`` = |t_R(χ*) − T| / √(SE_T² + SE(χ*)²) and
    ``flag`` = z > 2 (the match is off by more than 2 SE; never for a bracketed target).

    Returns {chi, chi_err, t_R, t_R_err, weights {χ: w}, bracketed, z, flag}; chi = NaN (and
    flag True) when nothing can be matched.
    """
    value, err = target
    pts = sorted((k, v) for k, v in family.items() if math.isfinite(v[0]))
    none = {"chi": math.nan, "chi_err": math.nan, "t_R": math.nan, "t_R_err": math.nan,
            "weights": {}, "bracketed": False, "z": math.nan, "flag": True}
    if not pts or not math.isfinite(value):
        return none
    err = err if math.isfinite(err) else 0.0
    for (c0, (t0, e0)), (c1, (t1, e1)) in zip(pts, pts[1:]):
        if t0 != t1 and (t0 - value) * (t1 - value) <= 0:
            w = (value - t0) / (t1 - t0)
            e = (1 - w) * _finite(e0) + w * _finite(e1)
            slope = abs((t1 - t0) / (c1 - c0))
            return {"chi": c0 + w * (c1 - c0), "chi_err": math.hypot(err, e) / slope,
                    "t_R": value, "t_R_err": e, "weights": {c0: 1 - w, c1: w},
                    "bracketed": True, "z": 0.0, "flag": False}
    chi = nearest(value, {k: v[0] for k, v in pts})
    t, e = family[chi]
    se = math.hypot(err, _finite(e))
    z = abs(t - value) / se if se > 0 else (0.0 if t == value else math.inf)
    return {"chi": chi, "chi_err": math.nan, "t_R": t, "t_R_err": e, "weights": {chi: 1.0},
            "bracketed": False, "z": z, "flag": z > 2}


def _finite(x: float) -> float:
    return x if math.isfinite(x) else 0.0


def at_match(m: dict, values: dict) -> tuple[float, float]:
    """An observable {χ: (value, SE)} at the match ``m``: Σ w v ± Σ w SE over its weights
    (correlated grid points: same seeds; NaN if there is no match)."""
    if not m["weights"]:
        return math.nan, math.nan
    v = sum(w * values[c][0] for c, w in m["weights"].items())
    e = sum(w * values[c][1] for c, w in m["weights"].items())
    return v, e


def compute(cfg, runs) -> dict:
    def turn(model, x):
        return maneuver_ensemble([runs[("turn", model, x, s)] for s in range(cfg["runs"])])

    def t_r(model, x, delay):
        rel = relaxation_analysis([runs[("kick", model, x, s)] for s in range(cfg["kick_runs"])],
                                  delay, n_boot=cfg["n_boot"])
        return rel["t_R_recovery"], rel["t_R_recovery_err"]

    chi_c = cfg["control"]["inertia"]
    out = {"delays": list(cfg["delays"]), "inertias": list(cfg["inertias"]),
           "delay": {tau: turn("delay", tau) for tau in cfg["delays"]},
           "spin": {chi: turn("spin", chi) for chi in cfg["inertias"]},
           "t_R_delay": {tau: t_r("delay", tau, tau) for tau in cfg["delays"]},
           "t_R_spin": {chi: t_r("spin", chi, 0) for chi in cfg["inertias"]},
           "control": {"turn": turn("control", chi_c), "t_R": t_r("control", chi_c, 0)}}
    out["match"] = {tau: match(out["t_R_delay"][tau], out["t_R_spin"]) for tau in cfg["delays"]}
    out["fast"] = {(key, rate): kept(maneuver_ensemble(
        [runs[("fast", key, rate, s)] for s in range(cfg["runs"])]))
        for key in fast_models(cfg) for rate in cfg["fast"]["rates"]}
    return out


def kept(ens) -> tuple[float, float]:
    """Fraction of runs whose leader still has a follower within R at the end, ± SE."""
    return 1.0 - ens["escaped"], ens["escaped_err"]


def _spread(ens) -> tuple[float, float]:
    return ens["spread"], ens["spread_err"]


def matched(res, tau, observable) -> tuple[float, float]:
    """``observable`` (a function of a maneuver ensemble -> (value, SE)) of the ISM matched
    to τ."""
    return at_match(res["match"][tau], {c: observable(e) for c, e in res["spin"].items()})


def compare(inertia: tuple[float, float], delay: tuple[float, float]) -> str:
    """'up' / 'down' if the inertia value exceeds / falls below the delay value by more than
    2 SE (combined), else 'same'."""
    diff, e = inertia[0] - delay[0], math.hypot(inertia[1], delay[1])
    return "up" if diff > 2 * e else ("down" if diff < -2 * e else "same")


def inertia_verdict(rows: list[tuple[str, bool]]) -> str:
    """Claim 2 from (comparison, flagged) of every τ ≥ 1: see INERTIA_CRITERION."""
    good = [c for c, flag in rows if not flag]
    if any(c == "down" for c in good):
        return "not supported"
    if rows and len(good) == len(rows) and all(c == "up" for c in good):
        return "supported"
    return "inconclusive"


DELAY_CRITERION = ("supported if the fraction of runs whose leader keeps a follower within R at "
                   "t = 10³ is lower at the largest τ than at τ = 0 by more than 2 SE; not "
                   "supported if it is higher by more than 2 SE; inconclusive otherwise")
# restated for the interpolated match (before the --full run of the matched family): a τ whose
# kick t_R the family cannot match within 2 SE counts in neither direction
INERTIA_CRITERION = ("supported if, for every τ ≥ 1, the ISM matched to τ (kick t_R within 2 SE) "
                     "keeps a follower in a fraction of runs that exceeds the delay model's by "
                     "more than 2 SE; not supported if for some τ ≥ 1 with a match within 2 SE "
                     "it is lower by more than 2 SE; inconclusive otherwise (also when some "
                     "τ ≥ 1 has no match within 2 SE)")


def _match_text(m: dict) -> str:
    if not math.isfinite(m["chi"]):
        return "no match"
    if m["bracketed"]:
        (c0, _), (c1, _) = sorted(m["weights"].items())
        how = f"χ = {pm(m['chi'], m['chi_err'])} (between {fmt(c0)} and {fmt(c1)})"
    else:
        how = f"χ = {fmt(m['chi'])} (end of the family)"
    flag = f", ⚠ t_R off by {fmt(m['z'], 2)} SE" if m["flag"] else ""
    return f"{how}, t_R {pm(m['t_R'], m['t_R_err'])}{flag}"


def claims(cfg, res) -> list:
    taus = res["delays"]
    d = {t: kept(res["delay"][t]) for t in taus}
    gap = d[taus[-1]][0] - d[taus[0]][0]
    err = math.hypot(d[taus[-1]][1], d[taus[0]][1])
    out = [Claim(
        "Does a delay make coherent turns worse (the leader loses the flock)?",
        "the delay “renders the ability of the VM to perform coherent turns even worse”",
        "fraction with a follower within R at t = 10³: " + ", ".join(
            f"τ={t}: {pm(*d[t])}" for t in taus),
        "supported" if gap < -2 * err else ("not supported" if gap > 2 * err else
                                            "inconclusive"),
        f"{cfg['runs']} runs per τ; SE over runs", {"kept": d}, DELAY_CRITERION)]
    rows, per_tau = [], []
    for tau in taus:
        m = res["match"][tau]
        s = matched(res, tau, kept)
        rows.append(f"τ={tau} (t_R {pm(*res['t_R_delay'][tau])}) ↔ {_match_text(m)}: delay "
                    f"{pm(*d[tau])}, inertia {pm(*s)}")
        if tau >= 1:
            per_tau.append((compare(s, d[tau]) if math.isfinite(s[0]) else "same", m["flag"]))
    sp = cfg["spin"]
    out.append(Claim(
        "At a matched kick relaxation time, does inertia keep the leader inside the flock where "
        "a delay does not?", "inertia: “coherent collective turns where the leader stays "
        "inside the flock”", "; ".join(rows), inertia_verdict(per_tau),
        f"ISM family: χ at J = {fmt(sp['coupling'])}, η_f = {fmt(sp['friction'])}, T = "
        f"{fmt(sp['temperature'])}, dt = {fmt(sp['spin_time_step'])}, speed = v0/dt (equal "
        "displacement and leader turn per step); match: linear interpolation in χ of the kick "
        "t_R (99 % of the dip recovered), nearest grid point outside the family's range; "
        f"{cfg['kick_runs']} kicks, {cfg['runs']} turns per point",
        {"match": {t: {k: v for k, v in res["match"][t].items() if k != "weights"}
                   for t in taus}}, INERTIA_CRITERION))

    def obs(e):
        k = kept(e)
        return (f"kept {pm(*k)}, spread {pm(*_spread(e))}, "
                f"R_g {pm(e['gyration'], e['gyration_err'])}")

    out.append(Claim(
        "The followers' heading spread and radius of gyration at t = 10³",
        "(coherent turn: small spread, compact flock)",
        "; ".join(f"τ={t}: {obs(res['delay'][t])}" for t in taus) + " | " + "; ".join(
            f"χ={fmt(c)} (t_R {pm(*res['t_R_spin'][c])}): {obs(res['spin'][c])}"
            for c in res["inertias"]), "info", "at the last frame, SE over runs", {}))
    out.append(_fast_claim(cfg, res))
    c = cfg["control"]
    ctl = res["control"]
    tau_near = min(taus, key=lambda t: abs(res["t_R_delay"][t][0] - ctl["t_R"][0])
                   if math.isfinite(res["t_R_delay"][t][0]) else math.inf)
    out.append(Claim(
        "Does the t_R match fix the turn? (control: another coupling J)",
        "(a match on t_R fixes one combination of χ, J, η_f)",
        f"ISM J = {fmt(c['coupling'])}, χ = {fmt(c['inertia'])}: kick t_R {pm(*ctl['t_R'])}, "
        f"{obs(ctl['turn'])}; the family's match to τ = {tau_near} (t_R "
        f"{pm(*res['t_R_delay'][tau_near])}): kept {pm(*matched(res, tau_near, kept))}, "
        f"spread {pm(*matched(res, tau_near, _spread))}", "info",
        "same η_f, T, dt, speed as the family", {}))
    return out


FAST_CRITERION = (f"two-proportion z tests (pooled SE) of kept(ISM χ = 1) − kept(X) at every "
                  "fast rate, for X = the "
                  "overdamped ISM χ = 0.03 (same J, η_f, dt, speed: χ alone changed) and the "
                  f"delay model at τ = 5, Bonferroni at {LEVEL:g}: supported if every difference "
                  "is significantly positive; not supported if one is significantly negative; "
                  "inconclusive otherwise") + REVISED


def _fast_claim(cfg, res) -> Claim:
    f = cfg["fast"]
    models = list(fast_models(cfg))
    inertial = f"ISM χ={fmt(f['inertias'][-1])}"
    refs = [f"ISM χ={fmt(f['inertias'][0])}", f"delay τ={f['delays'][-1]}"]
    rates = list(f["rates"])
    zc = critical_z(len(rates) * len(refs), LEVEL)
    k = res["fast"]
    n = cfg["runs"]
    zs = [two_proportion_z(k[(inertial, r)][0], k[(x, r)][0], n, n) for r in rates for x in refs]
    if any(not math.isfinite(z) for z in zs):
        verdict = "inconclusive"
    elif all(z > zc for z in zs):
        verdict = "supported"
    else:
        verdict = "not supported" if any(z < -zc for z in zs) else "inconclusive"
    sp = cfg["spin"]
    return Claim(
        "Where inertia can matter (a leader turning 10-40× faster than in Figs. 1-2), does "
        "inertia keep the leader inside the flock?",
        "inertia: “coherent collective turns where the leader stays inside the flock”",
        "; ".join(f"rate {fmt(r)} rad/step: " + ", ".join(f"{m} {pm(*k[(m, r)])}" for m in models)
                  for r in rates) + "; z (χ = 1 minus): " + ", ".join(
            f"{x} at {fmt(r)}: {fmt(z, 3)}" for (r, x), z in
            zip([(r, x) for r in rates for x in refs], zs)) + f"; critical z = {fmt(zc, 3)}",
        verdict,
        f"fraction of runs with a follower within R at t = 10³, {cfg['runs']} runs per point; "
        f"models matched by equal displacement and leader turn per step (ISM speed = v0/dt), "
        f"the ISMs at J = {fmt(sp['coupling'])}, dt = {fmt(sp['spin_time_step'])}, η_f = "
        f"{fmt(sp['friction'])} (low friction: η_f = {fmt(f['low_friction']['friction'])}, "
        f"χ = {fmt(f['low_friction']['inertia'])}, not matched in t_R: an info column)",
        {"kept": {f"{m},{r}": v for (m, r), v in k.items()}}, FAST_CRITERION)


def plot(cfg, res, path) -> str:
    fig, axes = panels(1, 3, width=13.5, height=3.8)
    taus, chis = res["delays"], res["inertias"]
    ax = axes[0]
    ax.errorbar(chis, [res["t_R_spin"][c][0] for c in chis],
                [res["t_R_spin"][c][1] for c in chis], fmt="s-", color=COLORS[1], capsize=2,
                label=f"ISM family (J = {fmt(cfg['spin']['coupling'])})")
    grid = np.geomspace(min(chis), max(chis), 50)
    ax.plot(grid, math.log(100) * grid / (cfg["spin"]["friction"] *
                                          cfg["spin"]["spin_time_step"]),
            ":", color=COLORS[1], lw=1, label="ln(100) χ/(η_f dt)")
    ctl = res["control"]
    ax.errorbar([cfg["control"]["inertia"]], [ctl["t_R"][0]], [ctl["t_R"][1]], fmt="D",
                color=COLORS[3], capsize=2,
                label=f"control J = {fmt(cfg['control']['coupling'])}")
    for i, tau in enumerate(taus):
        t, e = res["t_R_delay"][tau]
        col = TAU_COLORS[i % len(TAU_COLORS)]
        ax.axhspan(t - e, t + e, color=col, alpha=0.15, lw=0)
        ax.axhline(t, color=col, lw=0.8, label=f"delay τ = {tau}")
        m = res["match"][tau]
        if math.isfinite(m["chi"]):
            ax.plot([m["chi"]], [m["t_R"]], "o", color=col, mfc="none" if m["flag"] else col)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("χ (ISM)")
    ax.set_ylabel("kick t_R, steps (99 % recovered)")
    finite = [v for c in chis for v in (res["t_R_spin"][c][0],) if math.isfinite(v) and v > 0]
    if finite:
        ax.set_ylim(0.6 * min(finite + [10.0]), 1.5 * max(finite))
    ax.set_title("matching the relaxation times (open: off by > 2 SE)", fontsize=9)
    ax.legend(fontsize=6, ncol=2)
    for ax, observable, lab in ((axes[1], kept, "fraction with follower at t = 10³"),
                                (axes[2], _spread, "followers' heading spread (rad)")):
        y = [observable(res["delay"][t]) for t in taus]
        ax.errorbar(range(len(taus)), [a for a, _ in y], [b for _, b in y], fmt="o",
                    color=COLORS[0], capsize=2, label="delay τ")
        for i, t in enumerate(taus):
            a, b = matched(res, t, observable)
            flag = res["match"][t]["flag"]
            ax.errorbar([i + 0.15], [a], [b], fmt="s", color=COLORS[1], capsize=2,
                        mfc="none" if flag else COLORS[1],
                        label=None if i else "ISM matched to τ (open: t_R off > 2 SE)")
        ax.set_xticks(range(len(taus)))
        ax.set_xticklabels([f"τ={t}" for t in taus])
        ax.set_ylabel(lab)
        ax.legend(fontsize=7)
    axes[2].set_yscale("log")
    label_panels(axes)
    return save(fig, path)


STUDY = register(StudyDef(
    "inertia", 3, "Delay versus inertia in collective turns", "Sec. III", EXPECTATION, SIZES,
    tasks, compute, claims, plot,
    "Figs. 1-2 setup (N = 30, L_F = 3, v0 = 0.5, η = 0, leader turning 5·10⁻⁵ rad/step, 10³ "
    "steps): delay Vicsek model at τ = 0, 1, 5, 20 against the inertial spin model (ISM), "
    "both at equal displacement (0.5) and leader turn per step (ISM speed = v0/dt), the step "
    "being the clock of both. ISM family: χ from 0.03 to 2.5 at J = 1, η_f = 1, T = 0, "
    "dt = 0.1 (J dt/η_f = 1/(n̄ + 1) for the turn flock's n̄ ≈ 9 neighbours: the overdamped "
    "end is the Vicsek update linearised); per step it keeps β = e^{−η_f dt/χ} of its spin and gains α = (J dt/η_f)"
    "(1 − β) per unit torque: overdamped (η_f dt/χ ≫ 1) it aligns at (J dt/η_f)·n per step "
    "for n neighbours, underdamped (spin waves) the dip recovers on the envelope e^{−η_f t/χ}, "
    "t_R ≈ ln(100) χ/(η_f dt) steps; it is stable iff α λ_max < 2(1 + β) (λ_max of the "
    "neighbour graph's Laplacian, up to ≈ 23 in the dense turn flock), so no ISM stable in "
    "both flocks relaxes the kick much faster than ≈ 18 steps (this family: ≥ 21.5). Each τ is matched by linear interpolation in χ of the sudden-turn "
    "t_R (φ = 1; 99 % of the dip recovered), the ISM's observables interpolated alike; a τ "
    "outside the family's range takes the nearest point and is flagged when its t_R is off by "
    "more than 2 SE. Measured: fraction of runs whose leader keeps a follower within R at "
    "t = 10³, heading spread and radius of gyration of the followers, SE over runs; a control "
    "ISM with J = 4, χ = 0.3 at a similar t_R. Where inertia can matter: a fast-turn scan "
    "(leader turning 5·10⁻⁴ and 2·10⁻³ rad/step) of the delay model (τ = 0, 5), the family's "
    "overdamped (χ = 0.03) and inertial (χ = 1) ends at the same J, η_f (χ alone changed) and "
    "an underdamped low-friction ISM (χ = 1, η_f = 0.1), z tests with Bonferroni."))
