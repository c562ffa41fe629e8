"""Ensemble analysis: lists of per-run summaries (:mod:`.summaries`) in, numbers out.

The same functions serve ``delay-vicsek analyze`` (summaries of bags) and ``reproduce`` (summaries
of engine runs). They call the array functions of :mod:`delay_vicsek_ros.analysis`; error bars
always come from the spread over independent realizations — the standard error of the mean over
runs, or a bootstrap over runs (resampling whole runs with replacement, fixed seed) for quantities
defined on the run-averaged curve (t_R, decay time, dispersion slopes).
"""
from __future__ import annotations

import math
import warnings
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from ..errors import UserError
from ..analysis import (curvature_stats, decay_time, diffusive_exponent, dispersion_relation,
                        dispersion_slope, gaussian_fit, integrated_time, nn_average,
                        relaxation_time, spike_period)

__all__ = ["stack", "bootstrap", "polarization_curve", "relaxation_analysis",
           "decay_analysis", "curvature_analysis", "signal_ensemble", "maneuver_ensemble",
           "spike_amplitudes", "fit_line", "EnsembleError", "READINGS"]

Summary = Mapping[str, np.ndarray]

#: The readings of "Φ(t_R) = 0.99 Φ(∞)" (Sec. IV) computed side by side:
#: name -> (relaxation_time measure, rule, description).
READINGS = {
    "literal": ("plateau", "first", "first time Φ ≥ 0.99 Φ(∞) (the paper's words)"),
    "recovery": ("recovery", "first", "first time 99 % of the dip Φ(∞) − Φ_min is recovered"),
    "recovery_settle": ("recovery", "settle",
                        "time after which Φ stays within 1 % of the dip from Φ(∞)"),
}


class EnsembleError(UserError):
    """Summaries that cannot be analysed together (different steps, missing fields...)."""


def stack(summaries: Sequence[Summary], name: str) -> np.ndarray:
    """(R, ...) array of field ``name`` of every summary; the shapes must agree."""
    if not summaries:
        raise EnsembleError("no runs to analyse")
    try:
        arrs = [np.asarray(s[name]) for s in summaries]
    except KeyError:
        raise EnsembleError(f"summaries lack the field {name!r} (wrong scenario?)") from None
    shapes = {a.shape for a in arrs}
    if len(shapes) > 1:
        raise EnsembleError(f"field {name!r} has different shapes across runs: "
                            f"{sorted(shapes)}; runs of one ensemble must record the same steps")
    return np.stack(arrs)


def bootstrap(stat: Callable[[np.ndarray], Any], runs: np.ndarray, n_boot: int = 200,
              seed: int = 12345) -> tuple[np.ndarray, np.ndarray]:
    """Statistic of the full ensemble and its bootstrap standard error over runs.

    ``stat`` maps an (R', ...) array of runs to a float or array; resamples of R runs with
    replacement; NaN resamples are ignored. Returns (value, error) as arrays.
    """
    value = np.asarray(stat(runs), dtype=float)
    r = runs.shape[0]
    if r < 2 or n_boot < 2:
        return value, np.full_like(value, np.nan)
    rng = np.random.default_rng(seed)
    samples = np.array([np.asarray(stat(runs[rng.integers(0, r, r)]), dtype=float)
                        for _ in range(n_boot)])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)      # all-NaN resamples
        err = np.nanstd(samples, axis=0, ddof=1)
    return value, err


# ------------------------------------------------------------------------- Φ(t), Sec. III-IV
def polarization_curve(summaries: Sequence[Summary]) -> dict[str, np.ndarray]:
    """Φ(t) averaged over runs: steps (T,), mean (T,), sem (T,), runs (R, T)."""
    steps = stack(summaries, "phi_steps")
    if not np.all(steps == steps[0]):
        raise EnsembleError("runs were recorded at different steps")
    phi = stack(summaries, "polarization")
    r = phi.shape[0]
    sem = phi.std(axis=0, ddof=1) / math.sqrt(r) if r > 1 else np.full(phi.shape[1], np.nan)
    return {"steps": steps[0], "mean": phi.mean(axis=0), "sem": sem, "runs": phi}


def spike_amplitudes(t: np.ndarray, phi: np.ndarray, delay: int, count: int = 3) -> np.ndarray:
    """Heights of the first ``count`` delay spikes of a kicked Φ(t) (Sec. IV): the drop
    Φ(k(τ+1) − 1) − Φ(k(τ+1)), k = 1..count, with t measured from the kick (NaN if outside)."""
    out = np.full(count, np.nan)
    for k in range(1, count + 1):
        a, b = k * (delay + 1) - 1, k * (delay + 1)
        ia, ib = np.searchsorted(t, a), np.searchsorted(t, b)
        if ib < len(t) and t[ia] == a and t[ib] == b:
            out[k - 1] = phi[ia] - phi[ib]
    return out


def fit_line(x, y, e) -> tuple[float, float, float]:
    """Line y = a + b x, weighted by 1/e when every error is positive; returns (a, b, b_err).
    The slope error is scaled by the scatter of the residuals (np.polyfit ``cov=True``); with
    fewer than 4 finite points it is NaN. Non-finite y are dropped."""
    x, y, e = (np.asarray(v, dtype=float) for v in (x, y, e))
    ok = np.isfinite(y)
    x, y, e = x[ok], y[ok], e[ok]
    if len(x) < 2:
        return math.nan, math.nan, math.nan
    w = 1.0 / e if np.all(np.isfinite(e) & (e > 0)) else None
    if len(x) < 4:
        b, a = np.polyfit(x, y, 1, w=w)
        return float(a), float(b), math.nan
    (b, a), cov = np.polyfit(x, y, 1, w=w, cov=True)
    return float(a), float(b), float(math.sqrt(cov[0, 0]))


def relaxation_analysis(summaries: Sequence[Summary], delay: int, *, n_boot: int = 200
                        ) -> dict[str, Any]:
    """Sec. IV, Fig. 3a,c: relaxation of Φ after the kick at t_s, under every reading of t_R.

    Returns the mean curve (t from the kick), for each reading in :data:`READINGS` t_R ± its
    bootstrap error, the spike period of the mean curve (τ ≥ 1) and the first spike heights.
    """
    curve = polarization_curve(summaries)
    start = int(np.asarray(summaries[0]["start"]))
    keep = curve["steps"] >= start
    t = (curve["steps"][keep] - start).astype(float)
    runs = curve["runs"][:, keep]
    out: dict[str, Any] = {"t": t, "mean": runs.mean(axis=0), "sem": curve["sem"][keep],
                           "n_runs": runs.shape[0], "delay": int(delay)}
    for name, (measure, rule, _) in READINGS.items():
        def stat(x, measure=measure, rule=rule):
            return relaxation_time(x.mean(axis=0), t, measure=measure, rule=rule).time
        v, e = bootstrap(stat, runs, n_boot)
        res = relaxation_time(runs.mean(axis=0), t, measure=measure, rule=rule)
        out[f"t_R_{name}"] = float(v)
        out[f"t_R_{name}_err"] = float(e)
        out[f"level_{name}"] = float(res.level)
    out["plateau"] = float(relaxation_time(runs.mean(axis=0), t).plateau)
    mean = runs.mean(axis=0)
    if len(mean) >= 8:
        sp = spike_period(mean, t, min_period=2, max_period=min(max(3 * (delay + 1), 4),
                                                                len(mean) - 3))
        out["spike_period"], out["spike_strength"] = float(sp.period), float(sp.strength)
    else:
        out["spike_period"] = out["spike_strength"] = math.nan
    out["spike_heights"] = spike_amplitudes(t, mean, delay)
    if delay >= 1 and len(mean) >= 8:
        mp = min(max(3 * (delay + 1), 4), len(mean) - 3)
        per = np.array([spike_period(x, t, min_period=2, max_period=mp).period for x in runs])
        out["run_periods"] = np.array([np.mean(per == delay + 1), np.mean(per == delay + 2)])
    else:
        out["run_periods"] = np.full(2, np.nan)
    return out


def decay_analysis(summaries: Sequence[Summary], *, n_boot: int = 200) -> dict[str, Any]:
    """Sec. IV, Fig. 3b,d: decay time Φ(t_R) = 1/e of the run-averaged Φ(t), ± bootstrap."""
    curve = polarization_curve(summaries)
    t = curve["steps"].astype(float)
    v, e = bootstrap(lambda x: decay_time(x.mean(axis=0), t).time, curve["runs"], n_boot)
    return {"t": t, "mean": curve["mean"], "sem": curve["sem"], "n_runs": curve["runs"].shape[0],
            "decay_time": float(v), "decay_time_err": float(e),
            "final": float(curve["mean"][-1])}


# ------------------------------------------------------------------------- κ, Sec. VI
def _corr_time(x: np.ndarray) -> float:
    """Integrated autocorrelation time (steps) of the rows of x (R, T), summed up to the first
    non-positive lag of the run-averaged autocorrelation."""
    x = x - x.mean(axis=1, keepdims=True)
    n = x.shape[1]
    nfft = 1 << (2 * n - 1).bit_length()
    f = np.fft.rfft(x, nfft, axis=1)
    acf = np.fft.irfft(f * np.conj(f), nfft, axis=1)[:, :n].mean(axis=0)
    if acf[0] <= 0:
        return 1.0
    return max(1.0, integrated_time(acf / acf[0]))


def curvature_analysis(summaries: Sequence[Summary], sigma: float, *, transient: float | None
                       = None, bins: int = 60) -> dict[str, Any]:
    """Sec. VI, Fig. 8: ⟨κ⟩ and (Δκ)² after t_I over R runs (± SEM over runs), ⟨κ⟩/σ, and P(κ).

    ``transient``: t_I (default: the runs' leader start). P(κ) pools every κ sample; the Gaussian
    tests use samples thinned to one per integrated autocorrelation time (independent samples).
    """
    kappa = stack(summaries, "kappa")
    ks = stack(summaries, "kappa_steps")[0]
    t_i = float(np.asarray(summaries[0]["start"])) if transient is None else float(transient)
    cs = curvature_stats(kappa, transient=t_i, steps=ks)
    keep = ks >= t_i
    x = kappa[:, keep]
    tau_int = _corr_time(x)
    thin = max(1, int(math.ceil(tau_int)))
    thinned = x[:, ::thin].ravel()
    out: dict[str, Any] = {
        "sigma": float(sigma), "n_runs": kappa.shape[0], "n_samples": cs.n,
        "mean": cs.mean, "mean_err": cs.mean_error, "var": cs.var, "var_err": cs.var_error,
        "run_means": cs.run_means, "run_vars": cs.run_vars, "corr_time": tau_int,
        "kappa_spacing": int(np.asarray(summaries[0].get("kappa_spacing", 1))),
    }
    out["response"] = cs.mean / sigma if sigma else math.nan
    out["response_err"] = cs.mean_error / abs(sigma) if sigma else math.nan
    try:
        g = gaussian_fit(x.ravel(), bins=bins)
        gt = gaussian_fit(thinned, bins=bins) if thinned.size >= 20 else None
        out["gaussian"] = {"mean": g.mean, "std": g.std, "ks": g.ks_statistic,
                           "ks_thinned": gt.ks_statistic if gt else math.nan,
                           "pvalue_thinned": gt.pvalue if gt else math.nan,
                           "n_thinned": int(thinned.size), "skew": float(_moment(x, 3)),
                           "excess_kurtosis": float(_moment(x, 4) - 3.0),
                           "bin_centers": g.bin_centers, "density": g.density,
                           "fitted": g.fitted, "bin_edges": g.bin_edges}
    except ValueError:
        out["gaussian"] = None
    return out


def _moment(x: np.ndarray, k: int) -> float:
    z = x.ravel() - x.mean()
    s = z.std()
    return float(np.mean(z ** k) / s ** k) if s > 0 else math.nan


# ------------------------------------------------------------------------- Sec. V
def _fit(times: np.ndarray, dist: np.ndarray, fit_d: tuple[float, float]):
    sel = (dist >= fit_d[0]) & (dist <= fit_d[1]) & (times > 0)
    if np.count_nonzero(sel) < 3:
        return math.nan, math.nan
    return (dispersion_slope(times[sel], dist[sel]).slope,
            diffusive_exponent(times[sel], dist[sel]).exponent)


def signal_ensemble(summaries: Sequence[Summary], *, window: int | None = None,
                    fit_d: tuple[float, float] = (2.0, 8.0), n_boot: int = 50
                    ) -> dict[str, Any]:
    """Sec. V, Figs. 4-7 from hold runs: profiles, dispersion relations, fits, ⟨θ̇⟩(t).

    * ``profiles``: ⟨θ_i(t)⟩_nn and ⟨θ̇_i(t)⟩_nn vs ⟨d_i⟩_nn at the snapshot steps (window
      N_runs by default, the paper's choice), also per half-plane.
    * ``dispersion[name]`` for name in total/upper/lower/path (path: the strip |x_i − x_L| < R,
      y_i > y_L the leader moves through), raw; and ``total_smooth`` (Sec. V.B smoothing),
      ``total_mean5`` (sliding mean only): (⟨T_i⟩_nn, ⟨d_i⟩_nn) with the leader and the particles
      the signal never reached (θ̇_i ≡ 0, ``unreached_fraction``) left out; ``slope``
      (R/step) and ``exponent`` β of ⟨d⟩ ∝ ⟨T⟩^β fitted where fit_d[0] ≤ ⟨d⟩_nn ≤ fit_d[1] (beyond ≈ 8 R the flock's rim
      flattens the curves), each ± bootstrap over runs.
    * ``mean_rate``: ⟨θ̇⟩_{N, runs}(t) with its spike period; ``front``: largest d_i with
      θ̇_i ≠ 0 at each snapshot (static-network front), averaged over runs.
    """
    d = stack(summaries, "distances")
    r = d.shape[0]
    w = r if window is None else int(window)
    upper, lower = stack(summaries, "upper"), stack(summaries, "lower")
    # the leader (d = 0) and particles the signal never reached (θ̇ ≡ 0: argmax would say t = 1)
    got = stack(summaries, "signal_peak") > 1e-12
    not_leader = (d > 0) & got
    out: dict[str, Any] = {"n_runs": r, "window": w, "fit_d": list(fit_d),
                           "unreached_fraction": float(1.0 - got[d > 0].mean())}
    snaps = stack(summaries, "snap_steps")[0]
    ang, rat = stack(summaries, "snap_angles"), stack(summaries, "snap_rates")   # (R, K, N)
    prof: dict[str, Any] = {"steps": snaps}
    for half, mask in (("all", None), ("upper", upper), ("lower", lower)):
        sel = np.ones_like(d, bool) if mask is None else mask
        avg_a = nn_average(d[sel], np.moveaxis(ang, 1, -1)[sel], w)
        avg_r = nn_average(d[sel], np.moveaxis(rat, 1, -1)[sel], w)
        prof[half] = {"distance": avg_a.keys, "theta": avg_a.values, "rate": avg_r.values}
    out["profiles"] = prof
    eps = 1e-13
    reached = np.abs(rat) > eps
    front = np.where(reached, d[:, None, :], 0.0).max(axis=2)          # (R, K)
    out["front"] = front.mean(axis=0)
    out["front_max"] = front.max(axis=0)
    # dispersion relations
    off = stack(summaries, "offsets") if "offsets" in summaries[0] else None
    masks = {"total": not_leader, "upper": upper & not_leader, "lower": lower & not_leader}
    if off is not None:     # the leader's path through the flock: the strip |x| < R, y > 0
        masks["path"] = (np.abs(off[..., 0]) < 1.0) & (off[..., 1] > 0) & got
    disp: dict[str, Any] = {}
    for kind in ("", "_smooth", "_mean5"):
        if "signal_time" + kind not in summaries[0]:
            continue
        times = stack(summaries, "signal_time" + kind).astype(float)
        for name, mask in masks.items():
            if kind and name not in ("total",):
                continue
            if np.count_nonzero(mask) < w:
                continue
            rel = dispersion_relation(d, times, window=w, mask=mask)
            slope, beta = _fit(rel.times, rel.distances, fit_d)

            def stat(idx, mask=mask, times=times):
                ii = idx[:, 0].astype(int)
                rr = dispersion_relation(d[ii], times[ii], window=w, mask=mask[ii])
                return _fit(rr.times, rr.distances, fit_d)
            if n_boot >= 2:
                _, err = bootstrap(stat, np.arange(r)[:, None].astype(float), n_boot)
            else:
                err = np.full(2, np.nan)
            disp[name + kind] = {"times": rel.times, "distances": rel.distances,
                                 "slope": slope, "slope_err": float(err[0]),
                                 "exponent": beta, "exponent_err": float(err[1])}
        disp["hist" + kind] = np.bincount(times[not_leader].astype(np.int64))
    out["dispersion"] = disp
    # time at given distances (signal slows with τ)
    tot = disp["total"]
    out["time_at"] = {f"{x:g}": float(np.interp(x, tot["distances"], tot["times"]))
                      for x in (1.0, 2.0, 5.0, 8.0)}
    mr = stack(summaries, "mean_rate")
    out["rate_steps"] = stack(summaries, "rate_steps")[0]
    out["mean_rate"] = mr.mean(axis=0)
    out["mean_rate_sem"] = mr.std(axis=0, ddof=1) / math.sqrt(r) if r > 1 else np.nan * mr[0]
    out["probe_rates"] = stack(summaries, "probe_rates")[0]
    out["probe_distances"] = d[0, np.asarray(summaries[0]["probe_index"])]
    return out


def rate_spike_period(steps: np.ndarray, rate: np.ndarray, delay: int, t_max: int | None = None
                      ) -> tuple[float, float]:
    """Period of the oscillation of ⟨θ̇⟩(t) (Sec. V.B: τ + 1), from its autocorrelation."""
    sel = steps <= (t_max if t_max is not None else steps[-1])
    x = rate[sel]
    if len(x) < 10:
        return math.nan, math.nan
    sp = spike_period(x, steps[sel], min_period=2, max_period=min(3 * (delay + 1) + 2,
                                                                  len(x) - 3),
                      detrend="diff")
    return float(sp.period), float(sp.strength)


# ------------------------------------------------------------------------- Sec. III
def maneuver_ensemble(summaries: Sequence[Summary]) -> dict[str, Any]:
    """Sec. III, Fig. 1: leader dwell time, take-up of the turn, coherence of the flock.

    ``dwell``: steps until the leader last had a follower within R (censored at the run length);
    ``escaped``: fraction of runs whose leader has no follower within R at the end;
    ``impact``: the followers' mean heading angle at the end (rad) — how much of the leader's turn
    the flock took up; ``clusters``, ``largest``, ``gyration``, ``spread`` at the end.
    Each with the standard error over runs.
    """
    contacts = stack(summaries, "leader_contacts")
    steps = stack(summaries, "steps")[0]
    has = contacts > 0
    last = np.where(has.any(axis=1), steps[np.maximum(has.shape[1] - 1 - np.argmax(
        has[:, ::-1], axis=1), 0)], 0)
    vals = {
        "dwell": last.astype(float),
        "escaped": (contacts[:, -1] == 0).astype(float),
        "impact": stack(summaries, "follower_angle")[:, -1],
        "clusters": stack(summaries, "final_clusters").astype(float),
        "largest": stack(summaries, "final_largest").astype(float),
        "gyration": stack(summaries, "final_gyration").astype(float),
        "spread": stack(summaries, "final_spread").astype(float),
    }
    r = contacts.shape[0]
    out: dict[str, Any] = {"n_runs": r, "steps": steps}
    for k, v in vals.items():
        out[k] = float(v.mean())
        out[k + "_err"] = float(v.std(ddof=1) / math.sqrt(r)) if r > 1 else math.nan
    out["phi"] = polarization_curve(summaries)
    return out
