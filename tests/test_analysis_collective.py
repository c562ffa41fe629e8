"""Reductions of the transition / memory / superspreader studies on synthetic input with a known
answer: Binder cumulant, susceptibility, eta_c, autocovariance, integrated time, equilibration."""
import math

import numpy as np
import pytest

from delay_vicsek_ros.analysis import (AnalysisError, autocovariance, binder_cumulant, crossing,
                                       equilibration_time, integrated_time, order_stats,
                                       peak_location, signal_times, susceptibility)


def test_binder_cumulant_known_values():
    rng = np.random.default_rng(0)
    assert binder_cumulant(np.full(100, 0.7)) == pytest.approx(2 / 3)          # a delta
    v = rng.normal(size=(400_000, 2))                                          # disorder: 2-D
    assert binder_cumulant(np.hypot(v[:, 0], v[:, 1])) == pytest.approx(1 / 3, abs=0.005)
    assert binder_cumulant(rng.normal(size=400_000)) == pytest.approx(0.0, abs=0.01)  # 1-D
    # bimodal P(Phi), rare ordered peak (coexistence at a discontinuous transition): G < 0
    mix = np.where(rng.random(100_000) < 0.2, 0.8, 0.05)
    m2, m4 = 0.8 * 0.05 ** 2 + 0.2 * 0.8 ** 2, 0.8 * 0.05 ** 4 + 0.2 * 0.8 ** 4
    assert binder_cumulant(mix) == pytest.approx(1 - m4 / (3 * m2 * m2), abs=0.05)
    assert binder_cumulant(mix) < 0


def test_susceptibility_and_order_stats():
    x = np.array([0.2, 0.4] * 50)
    assert susceptibility(x, 1000) == pytest.approx(1000 * 0.01)
    rng = np.random.default_rng(1)
    runs = 0.5 + 0.1 * rng.normal(size=(40, 500))
    st = order_stats(runs, 100)
    assert st.phi == pytest.approx(0.5, abs=3 * st.phi_err)
    assert st.phi_err == pytest.approx(0.1 / math.sqrt(20000), rel=0.3)        # iid samples
    assert st.chi == pytest.approx(100 * 0.01, abs=3 * st.chi_err)
    with pytest.raises(AnalysisError, match="n_particles"):
        susceptibility(x, 0)


def test_eta_c_from_peak_and_crossing():
    eta = np.linspace(1.0, 2.0, 11)
    chi = 5 - 40 * (eta - 1.437) ** 2                                          # a parabola
    assert peak_location(eta, chi) == pytest.approx(1.437, abs=1e-9)
    g1, g2 = 0.6 - 0.5 * (eta - 1.53), 0.6 - 0.9 * (eta - 1.53)                # cross at 1.53
    assert crossing(eta, g1, g2) == pytest.approx(1.53, abs=1e-9)
    assert math.isnan(crossing(eta, g1, g1 + 1))


def test_ar1_autocovariance_and_integrated_time():
    rng = np.random.default_rng(2)
    a, n = 0.8, 200_000
    x = np.zeros((4, n))
    e = rng.normal(size=(4, n))
    for t in range(1, n):
        x[:, t] = a * x[:, t - 1] + e[:, t]
    c = autocovariance(x, 20)
    exact = a ** np.arange(21) / (1 - a * a)                                   # C(0) = variance
    assert np.allclose(c, exact, atol=0.05 * exact[0])
    assert integrated_time(a ** np.arange(200)) == pytest.approx((1 + a) / (1 - a), rel=1e-9)
    assert integrated_time(c) == pytest.approx((1 + a) / (1 - a), rel=0.08)


def test_equilibration_time_of_a_relaxation():
    t = np.arange(5000.0)
    x = 0.3 * np.exp(-t / 200.0)                                               # T_r ln(A/delta)
    eq = equilibration_time(x, t, block=10, tolerance=1e-3)
    assert eq.time == pytest.approx(200 * math.log(0.3 / 1e-3), abs=10)
    rng = np.random.default_rng(3)
    noisy = x + 0.002 * rng.normal(size=(20, t.size))
    eq2 = equilibration_time(noisy, t, block=50)
    assert eq2.time == pytest.approx(200 * math.log(0.3 / eq2.band), abs=3 * 50)


def test_arrival_times_of_a_synthetic_front():
    # theta_dot_i(t) peaks when a front of speed c passes d_i: T_i = d_i / c (+ first step)
    d = np.linspace(0, 9, 40)
    steps = np.arange(1, 200)
    rates = np.exp(-0.5 * ((steps[:, None] - 1 - d[None, :] / 0.1) / 3.0) ** 2)
    ti = signal_times(rates, first_step=1)
    assert np.allclose(ti, 1 + np.round(d / 0.1), atol=1)
