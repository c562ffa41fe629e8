"""Collective memory of the mean heading in the mean-field recursion (theory/memory.py, NOTES §11)."""
import numpy as np
import pytest

from delay_vicsek_ros.analysis import antithetic_response, autocovariance, increment_variance
from delay_vicsek_ros.theory import mean_field as mf
from delay_vicsek_ros.theory import memory as m


@pytest.mark.parametrize("n,tau", [(13, 1), (13, 5), (1000, 5), (13, 20)])
def test_kernel_autocovariance_is_the_yule_walker_solution(n, tau):
    # two derivations: C = q r*r (kernel) and the Yule-Walker equations of the AR(tau) of kappa
    c = m.curvature_autocovariance_kernel(n, tau, 1.0, 3 * tau + 5)
    yw = mf.curvature_autocovariance(n, tau, 0.3, 3 * tau + 5) / mf.noise_variance(n, 0.3)
    assert np.allclose(c, yw, rtol=1e-10, atol=1e-12)


def test_response_limit_and_exact_tau0():
    # W = O + g sum O(t-j) is a random walk: a kick is kept, reduced by 1 + g tau
    assert m.heading_response(13, 5, 4000)[-1] == pytest.approx(1 / (1 + 5 * 12 / 13), rel=1e-9)
    h0 = m.heading_response(13, 0, 50)
    assert h0[0] == 0 and np.all(h0[1:] == 1.0)          # tau = 0: a random walk, R = 1
    c0 = m.curvature_autocovariance_kernel(13, 0, 0.7, 5)
    assert c0[0] == pytest.approx(0.7) and np.all(c0[1:] == 0)      # kappa white
    d0 = m.heading_increment_variance(c0)
    assert np.allclose(d0, 0.7 * np.arange(6))           # D(t) = q t
    # Einstein form R = dD/q holds at tau = 0, and at long times fails by h(inf) for tau >= 1
    c5 = m.curvature_autocovariance_kernel(13, 5, 1.0, 3000)   # 20 relaxation times
    d5 = m.heading_increment_variance(c5)
    assert d5[-1] - d5[-2] == pytest.approx(m.response_limit(13, 5) ** 2, rel=1e-6)
    assert 2 * m.heading_diffusion(13, 5, 1.0) == pytest.approx(m.response_limit(13, 5) ** 2)


def test_fluctuation_response_holds_for_ar1_cases_only():
    assert np.allclose(m.fluctuation_response_ratio(13, 1, 8), 1 / 13)   # kappa is AR(1), a = -g
    r5 = m.fluctuation_response_ratio(13, 5, 12)
    fin = r5[np.isfinite(r5)]
    assert np.ptp(fin) > 1.0                                             # not constant: fails


def test_simulated_recursion_matches_theory():
    rng = np.random.default_rng(4)
    n, tau, q = 13, 5, 1e-4
    o = np.stack([m.simulate_heading(n, tau, q, 20000, rng, burn_in=500) for _ in range(4)])
    kappa = np.diff(o, axis=1)
    c = autocovariance(kappa, 12)
    th = m.curvature_autocovariance_kernel(n, tau, q, 12)
    assert np.max(np.abs(c - th)) < 0.06 * th[0]
    d = increment_variance(o, 200)
    assert d[200] == pytest.approx(m.heading_increment_variance(
        m.curvature_autocovariance_kernel(n, tau, q, 200))[200], rel=0.15)
    # the step response of kappa to a bias is h(t): antithetic pairs recover it exactly
    def run(bias):
        r = np.random.default_rng(9)
        x = np.zeros(300 + tau + 1)
        xi = r.normal(0, np.sqrt(q), 300)
        for t in range(300):
            k = t + tau
            x[k + 1] = x[k] / n + (n - 1) / n * x[k - tau] + xi[t] + (bias if t >= 100 else 0)
        return np.diff(x[tau:])[100:]          # kappa(t) from the bias onset t = 100 + 1
    resp, _ = antithetic_response(run(1e-3), run(-1e-3), 1e-3)
    assert np.allclose(resp, m.heading_response(n, tau, resp.size)[1:], atol=1e-9)


def test_kernel_response_reduces_to_one_delay_and_keeps_the_mean_delay():
    one_hot = np.zeros(6)
    one_hot[5] = 1.0
    assert np.allclose(m.kernel_response(13, one_hot, 300), m.heading_response(13, 5, 300))
    w = np.array([0.1, 0.2, 0.3, 0.4])                          # mean delay 2
    assert m.kernel_response(13, w, 3000)[-1] == pytest.approx(m.response_limit(13, 2.0),
                                                               rel=1e-9)
