"""Tests of delay_vicsek_ros.analysis against analytic answers and brute-force oracles.

Everything is synthetic (no simulation, no ROS) and seeded; each tolerance is stated next to the
assertion it belongs to.
"""
from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
from scipy.signal import lfilter

from delay_vicsek_ros.analysis import (
    AnalysisError, RunningStats, batch_means_error, curvature_stats, decay_time,
    diffusive_exponent, dispersion_relation, dispersion_slope, gaussian_fit, half_plane_masks,
    initial_distances, nn_average, plateau_value, profile_vs_distance, relaxation_time,
    response_slope, signal_times, smooth_rates, spike_period)


# =========================================================================== Sec. IV time series
def relaxing(t, tau=0, amplitude=0.3, t_relax=10.0, plateau=1.0):
    """Φ(t) = Φ∞ (1 − A e^{−(t−τ)/T}) for t ≥ τ, flat at its dip before (the delay lag)."""
    return plateau * (1 - amplitude * np.exp(-np.maximum(t - tau, 0) / t_relax))


def analytic_tR(tau=0, amplitude=0.3, t_relax=10.0, fraction=0.99):
    # A e^{-(t-τ)/T} = 1 − fraction
    return tau + t_relax * math.log(amplitude / (1 - fraction))


class TestRelaxationTime:
    @pytest.mark.parametrize("t_relax", [3.0, 10.0, 40.0])
    def test_exponential_relaxation_analytic(self, t_relax):
        t = np.arange(0, 20 * t_relax + 100)
        phi = relaxing(t, t_relax=t_relax)
        res = relaxation_time(phi, plateau=1.0)
        # linear interpolation of an exponential between integer steps: error < 1/(8 T) steps
        assert res.time == pytest.approx(analytic_tR(t_relax=t_relax), abs=1 / (8 * t_relax))
        est = relaxation_time(phi)                      # plateau from the tail median
        assert est.plateau == pytest.approx(1.0, abs=1e-8)
        assert est.time == pytest.approx(res.time, abs=1e-6)

    @pytest.mark.parametrize("tau", [1, 5, 20, 37])
    def test_delay_shifts_tR_by_tau(self, tau):
        """The paper's t_R(τ) = t_R(0) + τ, for a curve lagged by τ steps."""
        t = np.arange(0, 400)
        t0 = relaxation_time(relaxing(t)).time
        tt = relaxation_time(relaxing(t, tau=tau)).time
        assert tt - t0 == pytest.approx(tau, abs=1e-9)
        assert tt == pytest.approx(analytic_tR(tau=tau), abs=0.02)

    def test_dip_after_kick_with_pre_kick_samples_and_spikes(self):
        """Φ = 1 before the kick, dips, relaxes to Φ∞ = 0.8 with downward delay spikes of period
        τ+1 in the tail: the plateau (tail median) ignores the spikes, time is from the kick."""
        tau = 5
        steps = np.arange(-20, 500)
        t = steps.astype(float)
        phi = np.where(t < 0, 1.0, relaxing(t, amplitude=0.4, t_relax=15, plateau=0.8))
        spike = (steps > 0) & (steps % (tau + 1) == 0)
        phi = phi - np.where(spike, 0.05 * np.exp(-t / 400), 0.0)
        res = relaxation_time(phi, steps=steps, plateau_window=200)
        assert res.plateau == pytest.approx(0.8, abs=1e-6)
        assert res.level == pytest.approx(0.99 * 0.8, abs=1e-6)
        # first crossing after the minimum; a spike at a multiple of 6 may delay it by <= 1 step
        expected = analytic_tR(amplitude=0.4, t_relax=15)
        assert expected - 0.05 <= res.time <= expected + 1.05
        # 'settle' = after the last spike below the level, which is strictly later here
        settle = relaxation_time(phi, steps=steps, plateau_window=200, rule="settle")
        assert settle.time > res.time + 100
        assert np.all(phi[settle.index:] >= settle.level)
        assert phi[settle.index - 1] < settle.level

    @pytest.mark.parametrize("amplitude,tau", [(0.015, 0), (0.3, 0), (0.015, 7)])
    def test_recovery_measure(self, amplitude, tau):
        """99 % of the recovery from the dip: A e^{-(t-τ)/T} = 0.01 A, i.e. t = τ + T ln 100 for
        any dip depth A — while the literal 0.99 Φ(∞) level of a 1.5 % dip is crossed at once."""
        t = np.arange(0, 400.0)
        phi = relaxing(t, tau=tau, amplitude=amplitude, t_relax=10)
        res = relaxation_time(phi, measure="recovery")
        assert res.time == pytest.approx(tau + 10 * math.log(100), abs=0.02)
        if amplitude < 0.01:
            assert relaxation_time(phi).time <= tau + 10 * math.log(1.5) + 0.02

    def test_relaxation_from_above(self):
        t = np.arange(300.0)
        phi = 0.5 * (1 + 0.3 * np.exp(-t / 10))
        res = relaxation_time(phi, plateau=0.5)
        # 0.3 e^{-t/10} = 0.01
        assert res.time == pytest.approx(10 * math.log(30), abs=0.02)

    def test_never_reached_is_nan(self):
        t = np.arange(50.0)
        res = relaxation_time(relaxing(t, t_relax=100), plateau=1.0)
        assert math.isnan(res.time) and res.index == -1


class TestDecayTime:
    @pytest.mark.parametrize("phi0,t_decay", [(1.0, 7.0), (0.9, 25.0), (1.0, 120.0)])
    def test_exponential_decay_1_over_e(self, phi0, t_decay):
        t = np.arange(1000.0)
        res = decay_time(phi0 * np.exp(-t / t_decay))
        # Φ0 e^{-t/T} = 1/e  <=>  t = T (1 + ln Φ0)
        assert res.time == pytest.approx(t_decay * (1 + math.log(phi0)), abs=1 / (8 * t_decay))

    def test_linear_interpolation_is_exact_for_a_line_and_uses_steps(self):
        steps = 1000 + 4 * np.arange(50)               # recorded every 4 steps from step 1000
        phi = 1.0 - 0.01 * (steps - 1000)               # crosses 1/e at steps - 1000 = 63.21
        res = decay_time(phi, steps=steps)
        assert res.time == pytest.approx(1000 + 100 * (1 - 1 / math.e), abs=1e-9)
        assert res.index == 16

    def test_not_reached(self):
        assert math.isnan(decay_time(np.full(10, 0.9)).time)


class TestSpikePeriod:
    @pytest.mark.parametrize("tau", [1, 2, 4, 5, 10, 20])
    def test_polarization_spikes_period_tau_plus_one(self, tau):
        rng = np.random.default_rng(100 + tau)
        t = np.arange(600.0)
        phi = relaxing(t, amplitude=0.05, t_relax=30)
        spikes = (t > 0) & (t % (tau + 1) == 0)
        phi = phi - np.where(spikes, 0.02 * np.exp(-t / 200), 0.0) + rng.normal(0, 0.002, t.size)
        res = spike_period(phi)
        assert res.period == tau + 1
        assert res.strength > 0.3

    @pytest.mark.parametrize("tau", [1, 3, 7])
    def test_damped_oscillating_rate(self, tau):
        """⟨θ̇⟩(t) of Fig. 6d: a decaying envelope times an oscillation of period τ+1, plus noise;
        with steps recorded every 2 steps the period comes out in steps."""
        rng = np.random.default_rng(tau)
        k = np.arange(400.0)
        rate = np.exp(-k / 80) * (1 + np.cos(2 * np.pi * k / (tau + 1))) + rng.normal(0, .02, k.size)
        assert spike_period(rate, detrend="linear").period == tau + 1
        assert spike_period(rate, steps=2 * k, detrend="constant").period == 2 * (tau + 1)

    def test_white_noise_has_no_strong_period(self):
        x = np.random.default_rng(0).normal(size=2000)
        res = spike_period(x, detrend="constant")
        assert math.isnan(res.period) or res.strength < 0.1


# =========================================================================== streaming statistics
class TestRunningStats:
    def test_equals_numpy_one_by_one_and_in_batches(self):
        rng = np.random.default_rng(1)
        x = rng.normal(3.0, 2.0, 1001)
        one = RunningStats()
        for v in x:
            one.update(v)
        batch = RunningStats()
        for chunk in np.array_split(x, [1, 10, 300, 301, 800]):
            batch.update(chunk)
        for s in (one, batch):
            assert s.count == x.size
            assert s.mean == pytest.approx(x.mean(), rel=1e-13)
            assert s.variance == pytest.approx(x.var(), rel=1e-12)
            assert s.sample_variance == pytest.approx(x.var(ddof=1), rel=1e-12)
            assert s.sem == pytest.approx(x.std(ddof=1) / math.sqrt(x.size), rel=1e-12)
        merged = RunningStats().update(x[:400]).merge(RunningStats().update(x[400:]))
        assert merged.variance == pytest.approx(x.var(), rel=1e-12)

    def test_stable_for_large_offset(self):
        x = 1e9 + np.random.default_rng(2).normal(0, 1, 5000)
        s = RunningStats()
        for v in x[:2500]:
            s.update(v)
        s.update(x[2500:])
        assert s.variance == pytest.approx(np.var(x - 1e9), rel=1e-6)

    def test_vector_samples(self):
        x = np.random.default_rng(3).normal(size=(200, 3))
        s = RunningStats(shape=3)
        s.update(x[0])
        s.update(x[1:])
        np.testing.assert_allclose(s.mean, x.mean(axis=0), rtol=1e-13)
        np.testing.assert_allclose(s.variance, x.var(axis=0), rtol=1e-12)

    def test_empty_and_bad_values(self):
        s = RunningStats()
        assert s.count == 0 and math.isnan(s.mean) and math.isnan(s.variance)
        s.update([])                                       # empty batch: no-op
        s.update([1.0, 2.0])
        with pytest.raises(AnalysisError, match="non-finite"):
            s.update([3.0, float("nan")])
        assert s.count == 2 and s.mean == 1.5            # unchanged by the rejected batch
        with pytest.raises(ValueError, match="cannot take a value of shape"):
            s.update(np.ones((2, 2)))


class TestBatchMeans:
    def test_iid_matches_sigma_over_sqrt_n(self):
        rng = np.random.default_rng(4)
        n, reps = 20_000, 100
        errs = [batch_means_error(rng.normal(0, 2.0, n), 40).error for _ in range(reps)]
        # each estimate scatters by 1/sqrt(2·39) ≈ 11 %; the mean of 100 by ≈ 1.2 %
        assert np.mean(errs) == pytest.approx(2.0 / math.sqrt(n), rel=0.05)

    @pytest.mark.parametrize("rho", [0.5, 0.8])
    def test_ar1_error_larger_by_known_ratio(self, rho):
        rng = np.random.default_rng(5)
        n, reps = 40_000, 60
        ratios = []
        for _ in range(reps):
            x = lfilter([1.0], [1.0, -rho], rng.normal(size=n))   # x_t = ρ x_{t-1} + ξ_t
            naive = x.std() / math.sqrt(n)
            ratios.append(batch_means_error(x, 40).error / naive)
        # batches of 1000 ≫ correlation time; finite-batch bias < 1 %, scatter of the mean ≈ 1.5 %
        assert np.mean(ratios) == pytest.approx(math.sqrt((1 + rho) / (1 - rho)), rel=0.05)

    def test_remainder_dropped(self):
        res = batch_means_error(np.r_[np.zeros(10), 99.0], 5)
        assert res.batch_size == 2 and res.mean == 0.0 and res.error == 0.0


# =========================================================================== Sec. VI response
class TestCurvatureStats:
    def test_transient_is_dropped_and_statistics_are_numpy(self):
        rng = np.random.default_rng(6)
        t_i = 1000
        kappa = np.r_[np.full(t_i - 1, 5.0), rng.normal(0.01, 0.1, 4000)]   # steps 1..
        res = curvature_stats(kappa, transient=t_i)
        tail = kappa[t_i - 1:]
        assert res.n == tail.size
        assert res.mean == pytest.approx(tail.mean(), rel=1e-12)
        assert res.var == pytest.approx(tail.var(), rel=1e-12)
        # iid: batch-means error ≈ σ/√n within its ~25 % scatter (10 batches)
        assert res.mean_error == pytest.approx(0.1 / math.sqrt(tail.size), rel=0.5)

    def test_runs_error_is_spread_of_run_means(self):
        rng = np.random.default_rng(7)
        kappa = rng.normal(0.002, 0.05, (10, 3000))
        steps = np.arange(1, 3001) + 500
        res = curvature_stats(kappa, transient=1000, steps=steps)
        keep = steps >= 1000
        means = kappa[:, keep].mean(axis=1)
        assert res.mean == pytest.approx(means.mean(), rel=1e-12)
        assert res.mean_error == pytest.approx(means.std(ddof=1) / math.sqrt(10), rel=1e-12)
        assert res.var == pytest.approx(kappa[:, keep].var(axis=1).mean(), rel=1e-12)

    def test_constant_rotation_has_kappa_sin_omega(self):
        """κ(t) = Φ̄(t−1) × Φ̄(t) for a mean heading rotating at ω per step is sin ω, var 0."""
        omega = 0.03
        th = omega * np.arange(200)
        h = np.stack([np.cos(th), np.sin(th)], axis=1)
        kappa = h[:-1, 0] * h[1:, 1] - h[:-1, 1] * h[1:, 0]
        res = curvature_stats(kappa, transient=50)
        assert res.mean == pytest.approx(math.sin(omega), rel=1e-12)
        assert res.var == pytest.approx(0.0, abs=1e-20)


class TestResponseSlope:
    def test_recovers_alpha_with_errors(self):
        rng = np.random.default_rng(8)
        tau = 4
        alpha = 1 / (1 + tau)                               # the paper's α ≈ 1/(1+τ)
        sig = np.linspace(0.0, 0.01, 11)
        err = np.full(sig.size, 2e-5)
        kap = alpha * sig + rng.normal(0, err)
        res = response_slope(sig, kap, err)
        assert res.alpha_error == pytest.approx(2e-5 / math.sqrt(np.sum(sig ** 2)), rel=1e-12)
        assert abs(res.alpha - alpha) < 4 * res.alpha_error
        assert 0.2 < res.chi2_reduced < 3.0

    def test_linear_max_sigma_excludes_saturation(self):
        rng = np.random.default_rng(9)
        alpha, s0 = 0.5, 0.02
        sig = np.r_[np.linspace(0.0005, 0.002, 4), np.linspace(0.01, 0.2, 20)]
        kap = alpha * s0 * np.tanh(sig / s0) + rng.normal(0, 1e-6, sig.size)  # linear for σ ≪ s0
        full = response_slope(sig, kap)
        lin = response_slope(sig, kap, linear_max_sigma=0.002)
        assert full.alpha < 0.5 * alpha                    # saturation spoils the all-points fit
        assert lin.alpha == pytest.approx(alpha, rel=0.01)  # tanh(x)/x ≥ 0.997 for x ≤ 0.1
        assert lin.n_points == 4 and math.isnan(lin.chi2_reduced)   # no errors given
        assert abs(lin.alpha - alpha) < 0.01 * alpha and 0 < lin.alpha_error < 1e-2


class TestGaussianFit:
    def test_normal_samples_are_accepted(self):
        # over 20 seeds a valid test rejects at the 5 % level in ~1 of them
        accepted = 0
        for seed in range(20):
            x = np.random.default_rng(seed).normal(0.0, 0.003, 5000)
            g = gaussian_fit(x, bins=40)
            accepted += g.pvalue > 0.05
            assert g.ks_statistic < 0.025                  # ≈ 0.9/√n = 0.013 typical
        assert accepted >= 16
        g = gaussian_fit(np.random.default_rng(0).normal(0.0, 0.003, 5000), bins=40)
        assert g.std == pytest.approx(0.003, rel=0.03)
        assert np.sum(g.density * np.diff(g.bin_edges)) == pytest.approx(1.0, rel=1e-12)
        # the fitted curve matches the histogram: L1 distance of the densities < 0.1
        assert np.sum(np.abs(g.density - g.fitted) * np.diff(g.bin_edges)) < 0.1

    @pytest.mark.parametrize("kind", ["uniform", "bimodal"])
    def test_non_gaussian_rejected(self, kind):
        rng = np.random.default_rng(11)
        if kind == "uniform":
            x = rng.uniform(-1, 1, 5000)
        else:
            x = np.r_[rng.normal(-2, 0.7, 2500), rng.normal(2, 0.7, 2500)]
        g = gaussian_fit(x, bins=40)
        assert g.pvalue < 1e-10
        assert g.ks_statistic > 0.04


# =========================================================================== Sec. V signal
def brute_nn(keys, values, window):
    order = sorted(range(len(keys)), key=lambda i: (keys[i], i))
    ks = [keys[i] for i in order]
    vs = [values[i] for i in order]
    out_k, out_v = [], []
    for j in range(len(keys) - window + 1):
        out_k.append(sum(ks[j:j + window]) / window)
        out_v.append(sum(np.asarray(vs[j:j + window])) / window)
    return np.array(out_k), np.array(out_v)


class TestNNAverage:
    @pytest.mark.parametrize("seed,m,window", [(0, 50, 1), (1, 50, 7), (2, 137, 20), (3, 30, 30)])
    def test_equals_brute_force(self, seed, m, window):
        rng = np.random.default_rng(seed)
        keys = np.round(rng.uniform(0, 10, m), 1)          # many ties
        vals = rng.normal(size=m)
        res = nn_average(keys, vals, window)
        bk, bv = brute_nn(list(keys), list(vals), window)
        np.testing.assert_allclose(res.keys, bk, rtol=0, atol=1e-12)
        np.testing.assert_allclose(res.values, bv, rtol=0, atol=1e-12)
        vals2 = rng.normal(size=(m, 4))
        res2 = nn_average(keys, vals2, window)
        bk2, bv2 = brute_nn(list(keys), list(vals2), window)
        np.testing.assert_allclose(res2.values, bv2, rtol=0, atol=1e-12)

    def test_full_window_is_global_mean(self):
        rng = np.random.default_rng(12)
        k, v = rng.uniform(size=40), rng.normal(size=40)
        res = nn_average(k, v, 40)
        assert res.keys[0] == pytest.approx(k.mean()) and res.values[0] == pytest.approx(v.mean())


class TestSignalTimes:
    def test_offset_convention_step_in_angle(self):
        """Headings jump between steps s−1 and s: rates = diff(angles) peak at index s−1 and
        signal_times reports step s (rates[k] is θ̇ at step k+1)."""
        jump = np.array([3, 1, 10, 7])
        steps = np.arange(20)
        angles = 0.1 * (steps[:, None] >= jump[None, :])    # (T, N)
        rates = np.diff(angles, axis=0)
        np.testing.assert_array_equal(signal_times(rates), jump)
        np.testing.assert_array_equal(signal_times(np.stack([rates, rates]), axis=1),
                                      np.stack([jump, jump]))
        np.testing.assert_array_equal(signal_times(-rates, absolute=True), jump)
        rates[:, 2] = 0.0                                   # never reached (or a held leader)
        np.testing.assert_array_equal(signal_times(rates, threshold=0.0), [3, 1, -1, 7])

    def test_ballistic_pulses_recover_speed_and_half_planes(self):
        """Upper half-plane: pulses travel ballistically, d = c T (c = 0.4, the paper's slope for
        v0 = 0.5); lower half: 2-D diffusion kernel, peak at T = d²/(4D) so d = √(4D) T^{1/2}."""
        rng = np.random.default_rng(13)
        runs, n, c, diff = 30, 300, 0.4, 0.5
        r = 10 * np.sqrt(rng.uniform(0.02, 1, (runs, n)))
        ang = rng.uniform(0, 2 * np.pi, (runs, n))
        pos = np.stack([r * np.cos(ang), r * np.sin(ang)], axis=-1)
        pos[:, 0] = 0.0                                     # the leader at the origin
        dist = initial_distances(pos, leader_index=0)
        np.testing.assert_allclose(dist, np.hypot(pos[..., 0], pos[..., 1]), atol=1e-12)
        halves = half_plane_masks(pos, leader_index=0)
        assert not halves.upper[:, 0].any() and not halves.lower[:, 0].any()
        steps = np.arange(1, 200, dtype=float)[:, None, None]   # rates[k] is step k+1
        ballistic = np.exp(-(steps - dist / c) ** 2 / (2 * 2.0 ** 2))
        kernel = np.exp(-dist ** 2 / (4 * diff * steps)) / (4 * np.pi * diff * steps)
        rates = np.where(halves.upper[None], ballistic, kernel)   # (T, R, N)
        t_sig = signal_times(rates)                         # (R, N)

        up = dispersion_relation(dist, t_sig, mask=halves.upper)
        fit = dispersion_slope(up.times, up.distances)
        assert fit.slope == pytest.approx(c, rel=0.02)

        low = dispersion_relation(dist, t_sig, mask=halves.lower)
        beta = diffusive_exponent(low.times, low.distances, fit_range=(5, None))
        assert beta.exponent == pytest.approx(0.5, abs=0.02)
        assert beta.prefactor == pytest.approx(math.sqrt(4 * diff), rel=0.05)
        lin = diffusive_exponent(up.times, up.distances, fit_range=(5, None))
        assert lin.exponent == pytest.approx(1.0, abs=0.03)

    def test_half_planes_follow_normal_and_box(self):
        pos = np.array([[0.0, 0.0], [1.0, 0.5], [2.0, -0.1], [-1.0, 0.0], [0.3, 4.8]])
        h = half_plane_masks(pos, leader_position=[0.0, 0.0])
        np.testing.assert_array_equal(h.upper, [False, True, False, False, True])
        np.testing.assert_array_equal(h.lower, [False, False, True, False, False])
        h2 = half_plane_masks(pos, leader_index=0, normal=(0, -3.0))   # φ < 0 turns to −y
        np.testing.assert_array_equal(h2.upper, h.lower)
        hp = half_plane_masks(pos, leader_index=0, box_length=10.0)   # minimum image
        assert hp.upper[4] and not hp.lower[4]
        hb = half_plane_masks(pos, leader_index=0, box_length=9.0)    # 4.8 -> -4.2
        assert hb.lower[4]
        d = initial_distances(pos, leader_index=0, box_length=9.0)
        assert d[4] == pytest.approx(math.hypot(0.3, 4.2))


class TestSmoothing:
    def test_injected_spike_is_removed(self):
        rng = np.random.default_rng(14)
        t = np.arange(100.0)
        bump = np.exp(-(t - 45) ** 2 / (2 * 12.0 ** 2))     # peak / time average ≈ 2.7 < 5
        raw = bump + rng.normal(0, 0.01, t.size)
        raw[15] += 40.0                                     # a "resonance" spike
        assert signal_times(raw[:, None], first_step=0)[0] == 15
        sm = smooth_rates(raw)
        assert abs(signal_times(sm[:, None], first_step=0)[0] - 45) <= 2
        assert np.max(np.abs(sm - bump)) < 0.05             # the spike is gone everywhere

    def test_moving_average_oracle_and_ramp(self):
        rng = np.random.default_rng(15)
        x = rng.normal(1.0, 0.1, (60, 3))
        sm = smooth_rates(x, width=5, outlier_factor=None)
        for k in range(60):
            lo, hi = max(k - 2, 0), min(k + 3, 60)
            np.testing.assert_allclose(sm[k], x[lo:hi].mean(axis=0), rtol=1e-13)
        ramp = np.linspace(0.5, 2.0, 40)
        np.testing.assert_allclose(smooth_rates(ramp)[2:-2], ramp[2:-2], rtol=1e-12)
        # time along axis 1 for a stack (R, T, N) gives the same as run by run
        stack = rng.normal(1.0, 0.3, (2, 30, 4))
        np.testing.assert_allclose(smooth_rates(stack, axis=1)[1], smooth_rates(stack[1]))


class TestProfiles:
    def test_linear_profile_is_exact_and_layouts_agree(self):
        """q_i(t) = a(t) d_i + b(t): ⟨q⟩_nn = a(t) ⟨d⟩_nn + b(t) exactly (the average is linear)."""
        rng = np.random.default_rng(16)
        runs, n, n_t = 8, 50, 6
        d = rng.uniform(0, 10, (runs, n))
        a, b = rng.normal(size=n_t), rng.normal(size=n_t)
        q = a * d[..., None] + b                            # (R, N, T)
        prof = profile_vs_distance(d, q, steps=[1, 4])
        np.testing.assert_array_equal(prof.steps, [1, 4])
        np.testing.assert_allclose(prof.values, prof.distances[:, None] * a[[1, 4]] + b[[1, 4]],
                                   atol=1e-12)
        assert prof.distances.size == runs * n - runs + 1   # window defaults to N_runs
        # (R, T, N) layout, addressed by physical step with first_step=1 (rates)
        q_rtn = np.moveaxis(q, -1, 1)
        prof2 = profile_vs_distance(d, q_rtn, steps=[2, 5], first_step=1, time_axis=1)
        np.testing.assert_allclose(prof2.values, prof.values, atol=1e-12)
        # time-independent quantity with a mask
        p3 = profile_vs_distance(d, 2 * d, window=5, mask=d > 5)
        np.testing.assert_allclose(p3.values, 2 * p3.distances, atol=1e-12)
        assert p3.distances.min() > 5


# =========================================================================== errors and isolation
BAD_INPUTS = [
    (lambda: nn_average([1, 2, 3], [1, 2], 2), "rows but keys"),
    (lambda: nn_average([1, 2, 3], [1, 2, 3], 0), "must be >= 1"),
    (lambda: nn_average([1, 2, 3], [1, 2, 3], 4), "exceeds the number of data points 3"),
    (lambda: nn_average([], [], 1), "empty"),
    (lambda: nn_average([1, np.nan], [1, 2], 1), "non-finite"),
    (lambda: relaxation_time([]), "empty"),
    (lambda: relaxation_time([0.5, np.nan, 1.0]), "non-finite"),
    (lambda: relaxation_time([0.5, 0.9, 1.0], steps=[0, 1]), "2 entries"),
    (lambda: relaxation_time([0.5, 0.9, 1.0], steps=[0, 2, 1]), "strictly increasing"),
    (lambda: relaxation_time([0.5, 0.9, 1.0], fraction=1.5), "fraction"),
    (lambda: relaxation_time([0.5, 0.9, 1.0], plateau=0.0), "must be > 0"),
    (lambda: relaxation_time([0.5, 0.9, 1.0], measure="half"), "measure"),
    (lambda: plateau_value([1.0, 2.0], plateau_window=3), "plateau_window"),
    (lambda: decay_time(np.ones((3, 3))), "dimension"),
    (lambda: spike_period([1.0, 2.0]), "at least 4"),
    (lambda: spike_period(np.arange(50.0), detrend="cubic"), "detrend"),
    (lambda: batch_means_error(np.ones(5), 6), "n_batches"),
    (lambda: curvature_stats(np.ones(10), transient=100), "at or after the transient"),
    (lambda: response_slope([0.1, 0.2], [0.1]), "shape"),
    (lambda: response_slope([0.0, 0.0], [0.1, 0.2]), "sigma != 0"),
    (lambda: response_slope([0.1, 0.2], [0.1, 0.2], [0.1, -1]), "errors must all be > 0"),
    (lambda: gaussian_fit(np.ones(100)), "zero spread"),
    (lambda: gaussian_fit(np.arange(5.0)), "at least 20"),
    (lambda: signal_times(np.ones((4, 3)), axis=2), "axis"),
    (lambda: smooth_rates(np.ones((4, 3)), width=0), "width"),
    (lambda: smooth_rates(np.ones((4, 3)), width=5), "exceeds"),
    (lambda: dispersion_relation(np.ones((2, 3)), np.ones((3, 2))), "does not match"),
    (lambda: dispersion_relation(np.ones(6), np.ones(6)), "window is required"),
    (lambda: dispersion_relation(np.ones((2, 3)), np.ones((2, 3)), mask=np.zeros((2, 3), bool)),
     "selects no data"),
    (lambda: dispersion_relation(np.ones((2, 3)), np.ones((2, 3)), mask=np.ones((2, 3))),
     "boolean"),
    (lambda: profile_vs_distance(np.ones((2, 3)), np.ones((2, 3, 4)), steps=[4]), "out of range"),
    (lambda: dispersion_slope([1, 1, 1], [1, 2, 3]), "all times in the fit range are equal"),
    (lambda: dispersion_slope([1, 2, 3], [1, 2, 3], fit_range=(5, 9)), "at least 2 points"),
    (lambda: diffusive_exponent([1, 2], [1, 2, 3]), "shape"),
    (lambda: half_plane_masks(np.ones((3, 2))), "exactly one of"),
    (lambda: half_plane_masks(np.ones((3, 2)), leader_index=3), "out of range"),
    (lambda: half_plane_masks(np.ones((3, 2)), leader_index=0, normal=(0, 0)), "non-zero"),
    (lambda: initial_distances(np.ones((3, 3)), leader_index=0), "axis of 2"),
]


@pytest.mark.parametrize("call,match", BAD_INPUTS, ids=[m for _, m in BAD_INPUTS])
def test_bad_input_raises_value_error(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_array_code_does_not_import_matplotlib():
    """Importing the analysis package (beyond what delay_vicsek_ros itself loads) pulls in no
    matplotlib: only analysis/plots.py may."""
    code = ("import sys, delay_vicsek_ros; before = set(sys.modules); "
            "import delay_vicsek_ros.analysis; "
            "new = [m for m in set(sys.modules) - before if m.startswith('matplotlib')]; "
            "sys.exit(1 if new else 0)")
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0


def test_plots_write_png(tmp_path):
    from delay_vicsek_ros.analysis import plots

    t = np.arange(100.0)
    g = gaussian_fit(np.random.default_rng(0).normal(size=500), bins=20)
    from delay_vicsek_ros.theory.saturation import fit_saturation, saturation_model

    fit = fit_saturation([1, 2, 5, 10], saturation_model(np.array([1, 2, 5, 10.0]), 5.57, 0.5))
    d = np.linspace(0, 10, 50)
    paths = [
        plots.plot_polarization({"τ=0": relaxing(t), "τ=5": (t, relaxing(t, 5))},
                                tmp_path / "phi", marks={"τ=0": 34.0}),
        plots.plot_curvature_distribution(g, tmp_path / "pk.png"),
        plots.plot_response({"τ=0": ([0, 0.01], [0, 0.01], [1e-4, 1e-4])}, tmp_path / "r.png",
                            slopes={"τ=0": 1.0}),
        plots.plot_saturation([1, 2, 5, 10], [3.7, 4.5, 5.0, 5.3], tmp_path / "s.png", fit=fit),
        plots.plot_dispersion({"total": (d / 0.4, d)}, tmp_path / "sub" / "disp.png",
                              guides={"0.4 T": lambda x: 0.4 * x}),
        plots.plot_profiles(profile_vs_distance(np.ones((2, 3)) * [1, 2, 3],
                                                np.ones((2, 3, 4)), window=2), tmp_path / "p"),
    ]
    for p in paths:
        with open(p, "rb") as fh:
            assert fh.read(8) == b"\x89PNG\r\n\x1a\n"
