"""Tests of delay_vicsek_ros.theory: exact mean-field results vs long seeded iterations of
Eqs. (A1)-(A2), the paper's printed formulas vs the truth, and the Lambert-W dispersion relation.

Statistical tolerance: |estimate − exact| ≤ 4.5 standard errors, where the standard error comes
from ≥ 32 effectively independent blocks (each ≥ 10 relaxation times long, from independent
realisations); every check also requires the standard error to be small (a few per cent of the
value), so a pass is informative. Fixed seeds make the outcome deterministic.
"""
from __future__ import annotations

import math
import time
from fractions import Fraction

import numpy as np
import pytest

from delay_vicsek_ros import theory as th
from delay_vicsek_ros.params import ParameterError

Z_TOL = 4.5


def _literal_mean_field(n, tau, phi, xi, reduced=False):
    """Eqs. (A1)-(A2) (or MeanOrientation) with the full history, written as in the paper."""
    t_max = xi.shape[0]
    off = tau                                     # array index of time t is t + off
    tl = np.zeros(t_max + off + 1)
    t0 = np.zeros(t_max + off + 1)
    o = np.zeros(t_max + off + 1)
    for t in range(0, t_max):
        i = t + off
        if reduced:
            xh = (xi[t, 0] + (n - 1) * xi[t, 1]) / n
            o[i + 1] = (o[i] + (n - 1) * o[i - tau]) / n + phi / n + xh
        else:
            tl[i + 1] = (tl[i] + (n - 1) * t0[i - tau]) / n + phi + xi[t, 0]
            t0[i + 1] = (t0[i] + (n - 2) * t0[i - tau] + tl[i - tau]) / n + xi[t, 1]
            o[i + 1] = (tl[i + 1] + (n - 1) * t0[i + 1]) / n
    return np.diff(o[off:])                      # κ(1), …, κ(T)


# ----------------------------------------------------------------- reduced equation
@pytest.mark.parametrize("n", [2, 3, 4, 7, 30, 1000])
def test_mean_orientation_equation_follows_exactly(n):
    eq = th.mean_orientation_equation(n)
    assert eq.closes and eq.matches_paper
    assert eq.coef_now == Fraction(1, n) and eq.coef_delayed == Fraction(n - 1, n)
    assert eq.drift == Fraction(1, n)                       # σ = φ/N
    assert eq.noise_variance == Fraction(n * n - 2 * n + 2, n * n)   # × η²/3


@pytest.mark.parametrize("n,tau", [(2, 0), (2, 3), (5, 1), (5, 4), (30, 7)])
def test_kernel_equals_literal_equations(n, tau):
    rng = np.random.default_rng(10 * n + tau)
    xi = rng.uniform(-0.3, 0.3, size=(400, 2))
    for reduced in (False, True):
        got = th.mean_field_curvature_from_noise(n, tau, 0.2, xi, reduced=reduced)
        want = _literal_mean_field(n, tau, 0.2, xi, reduced=reduced)
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-13)


def test_full_model_and_reduced_equation_agree_to_rounding():
    # Same generator state -> same noise draws: (A1)-(A2) and (MeanOrientation) give the same
    # κ(t) up to rounding, over 10^6 steps (the reduction is exact, not approximate).
    args = (7, 4, 0.3, 0.5, 1_000_000)
    full = th.simulate_mean_field(*args, np.random.default_rng(3), burn_in=0)
    red = th.simulate_mean_orientation(*args, np.random.default_rng(3), burn_in=0)
    assert np.max(np.abs(full - red)) < 1e-12
    assert np.std(full) > 0.1


def test_simulation_is_deterministic_and_independent_of_threads_and_count():
    a = th.simulate_mean_field(5, 3, 0.2, 0.3, 100_000, np.random.default_rng(9),
                               realizations=4, workers=1, burn_in=50)
    b = th.simulate_mean_field(5, 3, 0.2, 0.3, 100_000, np.random.default_rng(9),
                               realizations=4, workers=2, burn_in=50)
    c = th.simulate_mean_field(5, 3, 0.2, 0.3, 100_000, np.random.default_rng(9),
                               realizations=2, workers=2, burn_in=50)
    assert a.shape == (4, 100_000)
    assert np.array_equal(a, b) and np.array_equal(a[:2], c)
    assert not np.allclose(a[0], a[1])             # realisations are independent paths
    single = th.simulate_mean_field(5, 3, 0.2, 0.3, 100_000, np.random.default_rng(9),
                                    burn_in=50)
    assert single.shape == (100_000,) and np.array_equal(single, a[0])


def test_burn_in_drops_the_first_steps():
    full = th.simulate_mean_field(5, 2, 0.2, 0.3, 3000, np.random.default_rng(1), burn_in=0)
    late = th.simulate_mean_field(5, 2, 0.2, 0.3, 1000, np.random.default_rng(1), burn_in=2000)
    np.testing.assert_allclose(late, full[2000:], rtol=0, atol=1e-13)


def test_million_steps_take_well_under_seconds():
    th.simulate_mean_field(30, 5, 0.1, 0.1, 1000, np.random.default_rng(0), burn_in=0)
    t0 = time.perf_counter()
    k = th.simulate_mean_field(30, 5, 0.1, 0.1, 1_000_000, np.random.default_rng(0), burn_in=0)
    assert time.perf_counter() - t0 < 3.0
    assert k.shape == (1_000_000,) and np.all(np.isfinite(k))


# ------------------------------------------------------------------------ τ = 0
def test_tau_zero_is_the_plain_mean_field_model():
    # Without delay every particle takes the mean orientation O(t) (plus its noise, the leader
    # plus φ), so κ(t+1) = σ + ξ̂(t) exactly: white noise around σ.
    n, phi = 9, 0.4
    xi = np.random.default_rng(5).uniform(-0.2, 0.2, size=(1000, 2))
    kappa = th.mean_field_curvature_from_noise(n, 0, phi, xi)
    np.testing.assert_allclose(kappa, phi / n + (xi[:, 0] + (n - 1) * xi[:, 1]) / n,
                               rtol=0, atol=1e-13)     # rounding of O(t) − O(t−1)
    assert th.curvature_mean(n, 0, phi) == pytest.approx(phi / n, rel=1e-15)
    assert th.curvature_variance(n, 0, 0.2) == pytest.approx(th.noise_variance(n, 0.2))
    assert th.noise_variance(n, 0.2) == pytest.approx((n * n - 2 * n + 2) * 0.04 / (3 * n * n))
    np.testing.assert_array_equal(th.curvature_autocovariance(n, 0, 0.2, 5)[1:], 0.0)
    np.testing.assert_array_equal(th.transition_matrix(n, 0), [[1.0]])
    assert th.relaxation_time(n, 0) == 0.0
    # the paper's mean formula fails already here: σ N/(N−1) instead of σ
    assert th.paper_curvature_mean(n, 0, phi) == pytest.approx(phi / (n - 1))


# -------------------------------------------------------------- exact vs simulation
def _stats(n, tau, phi, eta, seed, blocks=1000, realizations=4, min_steps=1_000_000):
    """Batch statistics over ``blocks`` × 10 relaxation times in total (≥ 32 blocks)."""
    trel = th.relaxation_time(n, tau)
    steps = max(min_steps, int(math.ceil(blocks / realizations * 10 * trel)))
    return th.curvature_statistics(n, tau, phi, eta, steps, np.random.default_rng(seed),
                                   realizations=realizations, batches=64)


CASES = [(2, 0), (2, 1), (2, 2), (2, 5), (2, 10), (2, 20), (5, 0), (5, 2), (5, 10), (5, 20),
         (30, 0), (30, 1), (30, 5), (30, 10), (30, 20), (1000, 0), (1000, 1), (1000, 2),
         (1000, 5)]


@pytest.mark.parametrize("n,tau", CASES)
def test_mean_and_variance_match_long_iterations(n, tau):
    phi, eta = (3.0 if n == 1000 else 0.5), 0.1
    st = _stats(n, tau, phi, eta, seed=1000 * n + tau)
    assert st.n_blocks >= 32
    mean, var = th.curvature_mean(n, tau, phi), th.curvature_variance(n, tau, eta)
    assert st.mean_stderr < 0.02 * abs(mean)
    assert st.variance_stderr < 0.02 * var
    assert abs(st.mean - mean) < Z_TOL * st.mean_stderr
    assert abs(st.variance - var) < Z_TOL * st.variance_stderr
    # The paper's printed formulas are rejected wherever they differ measurably.
    paper_mean = th.paper_curvature_mean(n, tau, phi)
    if abs(paper_mean - mean) > 10 * st.mean_stderr:
        assert abs(st.mean - paper_mean) > 5 * st.mean_stderr
    if tau >= 1:
        paper_var = th.paper_curvature_variance(n, tau, eta)
        assert abs(st.variance - paper_var) > 5 * st.variance_stderr


def test_mean_formula_of_the_paper_is_rejected_for_small_flocks():
    # N = 2, τ = 5: exact φ/(N + τ(N−1)) = φ/7, paper σ/((N−1)/N + τ) = φ/11.
    st = _stats(2, 5, 0.5, 0.1, seed=77)
    assert th.curvature_mean(2, 5, 0.5) == pytest.approx(0.5 / 7)
    assert th.paper_curvature_mean(2, 5, 0.5) == pytest.approx(0.5 / 11)
    assert abs(st.mean - 0.5 / 7) < Z_TOL * st.mean_stderr
    assert abs(st.mean - 0.5 / 11) > 100 * st.mean_stderr


def test_autocovariance_matches_iterations():
    n, tau, eta, lags = 5, 3, 0.2, 10
    k = th.simulate_mean_field(n, tau, 0.1, eta, 200_000, np.random.default_rng(21),
                               realizations=16)
    k = k - k.mean(axis=1, keepdims=True)
    est = np.array([[np.mean(r[:r.size - j] * r[j:]) for j in range(lags + 1)] for r in k])
    mean, se = est.mean(axis=0), est.std(axis=0, ddof=1) / math.sqrt(k.shape[0])
    exact = th.curvature_autocovariance(n, tau, eta, lags)
    assert np.all(np.abs(mean - exact) < Z_TOL * se)
    assert np.all(se < 0.02 * exact[0])
    # lags 1..τ share one value −g γ0 / (1 + g(τ−1))
    g = (n - 1) / n
    np.testing.assert_allclose(exact[1:tau + 1], -g * exact[0] / (1 + g * (tau - 1)))


# ----------------------------------------------------------------------- matrix forms
@pytest.mark.parametrize("n", [2, 3, 5, 30, 1000])
@pytest.mark.parametrize("tau", [0, 1, 2, 5, 10, 20])
def test_corrected_matrix_form_equals_closed_form(n, tau):
    assert th.curvature_variance_matrix_form(n, tau, 0.1) == pytest.approx(
        th.curvature_variance(n, tau, 0.1), rel=1e-8)


def test_r_matrix_equals_its_defining_series():
    # R = Σ_i D_iᵀ D_i with D_0 = I, D_i = M^i − M^{i−1}, summed by brute force.
    n, tau = 4, 3
    m = th.transition_matrix(n, tau)
    r, p_prev = np.eye(tau + 1), np.eye(tau + 1)
    for _ in range(3000):
        p = p_prev @ m
        r += (p - p_prev).T @ (p - p_prev)
        p_prev = p
    np.testing.assert_allclose(th.variance_r_matrix(n, tau), r, rtol=1e-10, atol=1e-12)
    # ... and equals the paper's expression with M_∞ -> M in the cross terms, as a limit of
    # partial sums: M_∞ᵀM_∞ + 2 S_K − MᵀS_K − S_K M (S_K itself grows ∝ K)
    np.testing.assert_allclose(th.variance_r_matrix(n, tau, terms=3000), r, rtol=1e-9,
                               atol=1e-9)


@pytest.mark.parametrize("tau", [1, 2, 5])
def test_stationary_matrix_is_the_limit_and_the_paper_one_is_not(tau):
    n = 5
    lim = np.linalg.matrix_power(th.transition_matrix(n, tau), 20_000)
    np.testing.assert_allclose(th.stationary_matrix(n, tau), lim, atol=1e-12)
    assert np.max(np.abs(th.paper_stationary_matrix(n, tau) - lim)) > 0.01
    # first column c = 1/(1 + τ(N−1)/N): the paper swaps the first-column and other weights
    c = 1 / (1 + tau * (n - 1) / n)
    np.testing.assert_allclose(lim[:, 0], c, atol=1e-12)
    np.testing.assert_allclose(lim[:, 1:], c * (n - 1) / n, atol=1e-12)


def test_paper_variance_formula_under_both_readings_is_wrong():
    # The literal sums converge to the "limit" reading (the divergent parts of S cancel) ...
    n, tau = 5, 2
    r_lim = th.paper_r_matrix(n, tau)
    np.testing.assert_allclose(th.paper_r_matrix(n, tau, terms=5000), r_lim, rtol=1e-9)
    # ... but neither reading gives the variance (τ = 0 is the only case they get right).
    for reading in ("limit", "regularised"):
        assert th.paper_curvature_variance(n, 0, 0.1, reading=reading) == pytest.approx(
            th.curvature_variance(n, 0, 0.1))
        for t in (1, 2, 5, 10):
            ratio = th.paper_curvature_variance(n, t, 0.1, reading=reading) / \
                th.curvature_variance(n, t, 0.1)
            assert abs(ratio - 1) > 0.15
    # large N: paper/exact -> (τ + 2)/6 (no saturation in τ)
    for t in (1, 5, 20):
        ratio = th.paper_curvature_variance(1000, t, 0.1) / th.curvature_variance(1000, t, 0.1)
        assert ratio == pytest.approx((t + 2) / 6, rel=2e-3)


def test_relaxation_time_matches_large_n_asymptote():
    n, tau = 1000, 20
    approx = n * (tau + 1) / (1 - math.cos(2 * math.pi / (tau + 1)))
    assert th.relaxation_time(n, tau) == pytest.approx(approx, rel=0.01)


# ------------------------------------------------------------------ saturation fit
def test_fit_saturation_recovers_parameters():
    taus = np.arange(0, 21)
    fit = th.fit_saturation(taus, th.saturation_model(taus, 0.17, 0.93))
    assert fit.a == pytest.approx(0.17, rel=1e-8) and fit.b == pytest.approx(0.93, rel=1e-8)
    assert fit.cov.shape == (2, 2)


def test_fit_of_exact_variance():
    taus = np.arange(0, 21)
    # N = 1000, η = 0.1: exact Var = a (τ + c)/(τ + b') with a = N⟨ξ̂²⟩, b' = N/(N−1)
    var = [th.curvature_variance(1000, int(t), 0.1) for t in taus]
    fit = th.fit_saturation(taus, var)
    assert fit.a == pytest.approx(1000 * th.noise_variance(1000, 0.1), rel=1e-3)
    assert fit.b == pytest.approx(0.999, abs=1e-3)
    # The paper's (a, b) = (0.17, 0.93) is reproduced by N = 11, η ≈ 0.236
    var = [th.curvature_variance(11, int(t), 0.2363) for t in taus]
    fit = th.fit_saturation(taus, var)
    assert fit.a == pytest.approx(0.17, abs=0.002) and fit.b == pytest.approx(0.93, abs=0.002)


def test_fit_saturation_recovers_the_paper_values_of_fig_6d():
    taus = np.array([0, 1, 2, 5, 10, 20, 50, 100], float)
    fit = th.fit_saturation(taus, th.saturation_model(taus, 5.57, 0.5))
    assert fit.a == pytest.approx(5.57, rel=1e-6) and fit.b == pytest.approx(0.5, rel=1e-6)


def test_fit_saturation_of_noisy_data_within_errors():
    rng = np.random.default_rng(10)
    taus = np.array([1, 2, 3, 5, 8, 12, 20, 35, 60, 100], float)
    err = 0.02 * th.saturation_model(taus, 5.57, 0.5)
    var = th.saturation_model(taus, 5.57, 0.5) + rng.normal(0, err)
    fit = th.fit_saturation(taus, var, err)
    assert abs(fit.a - 5.57) < 4 * fit.a_error
    assert abs(fit.b - 0.5) < 4 * fit.b_error
    assert fit.cov.shape == (2, 2) and fit.a_error > 0 and fit.b_error > 0


# ---------------------------------------------------------------------- Fig. 9 data
def test_analytical_model_data_and_plot(tmp_path):
    res = th.analytical_model(np.random.default_rng(4), n_particles=5, delays=range(0, 7),
                              turn_angle=0.5, noise=0.1, steps=400_000, realizations=4)
    assert res.delays.tolist() == list(range(7))
    assert np.all(np.abs(res.mean - res.mean_exact) < Z_TOL * res.mean_stderr)
    assert np.all(np.abs(res.variance - res.variance_exact) < Z_TOL * res.variance_stderr)
    a, b = res.fit_exact.a, res.fit_exact.b
    assert np.isfinite(a) and np.isfinite(b) and a > 0 and b > 0
    png = th.plot_analytical_model(res, tmp_path / "fig9.png")
    data = open(png, "rb").read()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000


# ----------------------------------------------------------------------- dispersion
P = th.SpinWaveParams(coupling=1.3, neighbours=4.0, damping=2.0, spacing=0.7, delay=1.0)
K = np.linspace(0.0, 3.0, 31)


def _rel_residual(om, k, p):
    jn = p.coupling * p.neighbours
    scale = p.damping * np.abs(om) + jn * (np.abs((k * k * p.spacing ** 2 - 1)
                                                  * np.exp(1j * om * p.delay)) + 1)
    return np.abs(th.transcendental_residual(om, k, p)) / scale


@pytest.mark.parametrize("tau", [0.05, 1.0, 7.5])
@pytest.mark.parametrize("branch", [-5, -2, -1, 0, 1, 2, 5])
def test_lambert_w_branches_solve_the_transcendental_equation(tau, branch):
    p = th.SpinWaveParams(coupling=1.3, neighbours=4.0, damping=2.0, spacing=0.7, delay=tau)
    k = K[np.abs(K * p.spacing - 1) > 1e-9]          # W_{n≠0}(0) = −∞ at k a = 1
    om = th.dispersion_relation(k, p, branch)
    assert np.all(np.isfinite(om))
    assert np.max(_rel_residual(om, k, p)) < 1e-10
    assert np.max(np.abs(th.transcendental_residual(om, k, p))) < 1e-10 * (1 + np.max(np.abs(om)))


def test_goldstone_mode_branch_symmetry_and_distinct_roots():
    assert th.dispersion_relation(np.array([0.0]), P, 0)[0] == pytest.approx(0, abs=1e-15)
    k = np.linspace(0.05, 1.3, 20)           # |k| a < 1: real Lambert argument
    for n in (1, 2, 4):
        np.testing.assert_allclose(th.dispersion_relation(k, P, -n),
                                   -np.conj(th.dispersion_relation(k, P, n)), atol=1e-12)
    om = np.stack([th.dispersion_relation(k, P, n) for n in range(-3, 4)])
    assert np.min(np.abs(om[:, None, :] - om[None, :, :]) + 10 * np.eye(7)[:, :, None]) > 0.1
    # branch 0 is purely damped (diffusive) and the least damped one for k a < 1
    np.testing.assert_allclose(om[3].real, 0, atol=1e-14)
    assert np.all(om[3].imag >= om.imag.max(axis=0) - 1e-14)


def test_small_delay_limit_and_the_missing_damping_factor():
    k = np.array([0.01, 0.5, 1.0, 1.3])
    errs = []
    for tau in (1e-2, 1e-4, 1e-6):
        p = th.SpinWaveParams(coupling=1.3, neighbours=4.0, damping=2.0, spacing=0.7,
                              delay=tau)
        errs.append(np.max(np.abs(th.dispersion_relation(k, p, 0) / th.dispersion_tau0(k, p) - 1)))
    assert errs[2] < 1e-5 and errs[0] / errs[1] == pytest.approx(100, rel=0.05)  # O(τ)
    p0 = th.SpinWaveParams(coupling=1.3, neighbours=4.0, damping=2.0, spacing=0.7, delay=0.0)
    om0 = th.dispersion_relation(k, p0, 0)
    assert np.max(np.abs(th.transcendental_residual(om0, k, p0))) < 1e-14
    # the paper's τ = 0 formula lacks 1/η̃: it is off by the factor η̃ = 2 and violates (transEQ)
    np.testing.assert_allclose(th.paper_dispersion_tau0(k, p0), 2.0 * om0)
    assert np.max(np.abs(th.transcendental_residual(th.paper_dispersion_tau0(k, p0), k, p0))) > 0.1


def test_group_velocity_equals_finite_differences_and_implicit_derivative():
    k, h = np.array([0.0, 0.3, 0.9, 1.2, 2.5]), 1e-6
    for n in (0, 1, -2):
        fd = (th.dispersion_relation(k + h, P, n) - th.dispersion_relation(k - h, P, n)) / (2 * h)
        vg = th.group_velocity(k, P, n)
        np.testing.assert_allclose(vg, fd, rtol=1e-6, atol=1e-8)
        om, jn = th.dispersion_relation(k, P, n), P.coupling * P.neighbours
        e = np.exp(1j * om * P.delay)
        implicit = -(2j * jn * k * P.spacing ** 2 * e) / (
            P.damping - jn * P.delay * (k * k * P.spacing ** 2 - 1) * e)
        np.testing.assert_allclose(vg, implicit, rtol=1e-10, atol=1e-14)


def test_effective_diffusivity_of_the_goldstone_branch():
    k = np.array([1e-3])
    d = th.effective_diffusivity(P)
    assert d == pytest.approx(P.rate * P.spacing ** 2 / (1 + P.reduced_coupling))
    om = th.dispersion_relation(k, P, 0)[0]
    assert (om / (-1j * k[0] ** 2)).real == pytest.approx(d, rel=1e-5)


@pytest.mark.parametrize("tau", [0.1, 1.0, 5.0])
def test_critical_wavenumber_marks_the_onset_of_instability(tau):
    p = th.SpinWaveParams(coupling=1.3, neighbours=4.0, damping=2.0, spacing=0.7, delay=tau)
    kc = th.critical_wavenumber(p)
    assert kc * p.spacing >= math.sqrt(2)
    below = np.linspace(0.0, kc * (1 - 1e-4), 300)
    ims = np.stack([th.dispersion_relation(below, p, n).imag for n in range(-6, 7)])
    assert abs(ims[6, 0]) < 1e-15                 # Goldstone mode ω_0(0) = 0 ...
    assert np.nanmax(ims[:, 1:]) < 0              # ... every other mode decays below k_c
    above = np.array([kc * (1 + 1e-4)])
    assert max(th.dispersion_relation(above, p, n).imag[0] for n in range(-3, 4)) > 0
    assert th.critical_wavenumber(th.SpinWaveParams(delay=0.0)) == math.inf


def test_dispersion_curves_grid():
    c = th.dispersion_curves(K, P, branches=(0, 1, -1))
    assert c.omega.shape == (3, K.size) and c.branches == (0, 1, -1)
    np.testing.assert_array_equal(c.real[1], th.dispersion_relation(K, P, 1).real)
    np.testing.assert_array_equal(c.imag[0], th.dispersion_relation(K, P, 0).imag)


# ------------------------------------------------------------------------ bad input
RNG = np.random.default_rng(0)
BAD_SIM = [
    (dict(n_particles=1), r"'n_particles' = 1 .*\[2, inf\]"),
    (dict(n_particles=2.5), r"'n_particles' must be an integer in \[2, inf\]"),
    (dict(delay=-1), r"'delay' = -1 .*\[0, inf\]"),
    (dict(delay=1.5), r"'delay' must be an integer in \[0, inf\]"),
    (dict(delay=float("nan")), r"'delay' must be an integer"),
    (dict(delay=True), r"'delay' must be an integer"),
    (dict(noise=4.0), r"'noise' = 4.0 .*\[0, pi\]"),
    (dict(noise=-0.1), r"'noise' = -0.1 .*\[0, pi\]"),
    (dict(noise=float("nan")), r"'noise' must be finite, in \[0, pi\]"),
    (dict(turn_angle=float("inf")), r"'turn_angle' must be finite, in \[-pi, pi\]"),
    (dict(steps=0), r"'steps' = 0 .*\[1, inf\]"),
    (dict(rng=123), r"'rng' must be a numpy.random.Generator"),
    (dict(burn_in=-5), r"'burn_in' = -5 .*\[0, inf\]"),
    (dict(realizations=0), r"'realizations' = 0 .*\[1, inf\]"),
]


@pytest.mark.parametrize("bad,match", BAD_SIM)
def test_bad_simulation_input_raises_naming_parameter_and_range(bad, match):
    kw = dict(n_particles=5, delay=2, turn_angle=0.1, noise=0.1, steps=10, rng=RNG) | bad
    for fn in (th.simulate_mean_field, th.simulate_mean_orientation):
        with pytest.raises(ValueError, match=match):
            fn(**kw)
    with pytest.raises(ParameterError, match=match):
        th.curvature_statistics(**kw, batches=2)


@pytest.mark.parametrize("fn,args,match", [
    (th.curvature_mean, (1, 0, 0.1), r"'n_particles' = 1 .*\[2, inf\]"),
    (th.curvature_mean, (5, -2, 0.1), r"'delay' = -2"),
    (th.curvature_variance, (5, 0.5, 0.1), r"'delay' must be an integer"),
    (th.curvature_variance, (5, 1, math.nan), r"'noise' must be finite"),
    (th.curvature_variance, (5, 1, 3.5), r"'noise' = 3.5 .*\[0, pi\]"),
    (th.transition_matrix, (0, 1), r"'n_particles' = 0"),
    (th.curvature_autocovariance, (5, 1, 0.1, -1), r"'max_lag' = -1"),
    (th.mean_orientation_equation, (1,), r"'n_particles' = 1"),
    (th.paper_r_matrix, (5, 1), None),
])
def test_bad_closed_form_input(fn, args, match):
    if match is None:
        with pytest.raises(ValueError, match=r"'reading' = 'x'"):
            fn(*args, reading="x")
    else:
        with pytest.raises(ValueError, match=match):
            fn(*args)


def test_bad_mean_field_noise_samples_and_fit_input():
    with pytest.raises(ValueError, match=r"'noise_samples' must have shape \(T, 2\)"):
        th.mean_field_curvature_from_noise(5, 1, 0.1, np.zeros((10, 3)))
    with pytest.raises(ValueError, match=r"'noise_samples' must be finite"):
        th.mean_field_curvature_from_noise(5, 1, 0.1, np.full((10, 2), np.nan))
    with pytest.raises(ValueError, match=r"'variances' must be finite"):
        th.fit_saturation([0, 1, 2], [0.0, np.nan, 1.0])
    with pytest.raises(ValueError, match=r"same length"):
        th.fit_saturation([0, 1, 2, 3], [0.0, 0.5, 1.0])
    with pytest.raises(ValueError, match=r"'taus' must be >= 0"):
        th.fit_saturation([-1, 1, 2], [0.0, 0.5, 1.0])
    with pytest.raises(ValueError, match=r"at least 3 points with tau > 0"):
        th.fit_saturation([1, 2], [1, 2])
    with pytest.raises(ValueError, match=r"'errors' must all be > 0"):
        th.fit_saturation([1, 2, 3], [1, 2, 3], [0.1, 0.0, 0.1])


@pytest.mark.parametrize("kw,match", [
    (dict(delay=-1.0), r"'delay' = -1.0 .*\[0, inf\]"),
    (dict(delay=math.nan), r"'delay' must be finite"),
    (dict(damping=0.0), r"'damping' = 0.0 .*\(0, inf\]"),
    (dict(coupling=-1.0), r"'coupling' = -1.0 .*\(0, inf\]"),
    (dict(spacing=math.inf), r"'spacing' must be finite"),
    (dict(neighbours="4"), r"'neighbours' must be a real number"),
])
def test_bad_spin_wave_parameters(kw, match):
    with pytest.raises(ValueError, match=match):
        th.SpinWaveParams(**kw)


def test_bad_dispersion_input():
    with pytest.raises(ValueError, match=r"'k' must be finite"):
        th.dispersion_relation([0.1, np.nan], P)
    with pytest.raises(ValueError, match=r"'branch' must be an integer"):
        th.dispersion_relation([0.1], P, 0.5)
    with pytest.raises(ValueError,
                       match=r"'branch' = 1 is out of range for delay = 0: valid range \[0, 0\]"):
        th.dispersion_relation([0.1], th.SpinWaveParams(delay=0.0), 1)
    with pytest.raises(ValueError, match=r"'params' must be a SpinWaveParams"):
        th.dispersion_relation([0.1], {"delay": 1.0})
