"""Mean-field ⟨κ⟩ for distributed delays (theory/distributed_delays.py, NOTES.md section 10):
the point distribution is the single-delay formula exactly, and the prediction equals direct
iterations of the mean-field recursion (D)."""
import math

import numpy as np
import pytest

from delay_vicsek_ros.analysis import batch_means_error
from delay_vicsek_ros.params import ParameterError
from delay_vicsek_ros.theory import distributed_delays as dd
from delay_vicsek_ros.theory import mean_field as mf
from delay_vicsek_ros.theory.mean_field_simulation import mean_field_curvature_from_noise


@pytest.mark.parametrize("n,tau,phi", [(2, 0, 0.5), (5, 1, 0.3), (30, 7, -0.2), (1000, 20, 3.0)])
def test_point_distribution_is_the_single_delay_formula_exactly(n, tau, phi):
    assert dd.curvature_mean_per_particle([tau] * n, phi) == mf.curvature_mean(n, tau, phi)
    kernel = np.zeros(tau + 3)
    kernel[tau] = 1.0
    assert dd.curvature_mean_kernel(n, kernel, phi) == mf.curvature_mean(n, tau, phi)
    assert dd.curvature_mean_distribution(n, tau, phi) == mf.curvature_mean(n, tau, phi)
    assert dd.response_distributed(n, tau) == pytest.approx(
        mf.curvature_mean(n, tau, phi) / (phi / n), rel=1e-14)


def _exp_kernel(mean, cutoff):
    k = np.arange(cutoff + 1, dtype=float)
    a = mean / (1.0 + mean)                      # geometric weights (1 − a) a^k have mean a/(1−a)
    w = (1 - a) * a ** k
    return w / w.sum()


@pytest.mark.parametrize("kernels", [
    dd.delay_kernels([0, 1, 2, 5, 3, 1]),
    dd.delay_kernels([3, 3, 3, 3, 3, 3]),
    dd.delay_kernels([0, 0, 0, 9, 9, 0, 3]),
    np.tile(_exp_kernel(2.0, 12), (5, 1)),
])
def test_noiseless_recursion_drifts_at_the_predicted_rate(kernels):
    """η = 0: after the transient κ(t) is the prediction to rounding (a strong oracle)."""
    n = kernels.shape[0]
    b = dd.leader_biases(n, 0.3, n_leaders=2)
    kappa = dd.simulate_distributed_mean_field(kernels, b, 0.0, 50, np.random.default_rng(0),
                                               burn_in=20000)
    np.testing.assert_allclose(kappa, dd.curvature_mean_kernels(kernels, b), rtol=1e-10)


def test_only_the_mean_delay_matters():
    """Same mean, different spread: the same drift; another mean: a different one."""
    rng = np.random.default_rng(0)
    b = dd.leader_biases(6, 0.2)
    runs = {}
    for name, d in {"point": [2] * 6, "spread": [0, 4, 1, 3, 2, 2], "other": [3] * 6}.items():
        runs[name] = dd.simulate_distributed_mean_field(dd.delay_kernels(d), b, 0.0, 10, rng,
                                                        burn_in=20000)[-1]
    assert runs["spread"] == pytest.approx(runs["point"], rel=1e-10)
    assert abs(runs["other"] - runs["point"]) > 0.1 * runs["point"]


@pytest.mark.parametrize("kernels", [dd.delay_kernels([0, 1, 2, 5, 3, 1, 8, 4]),
                                     np.tile(_exp_kernel(3.0, 25), (8, 1))])
def test_noisy_recursion_mean_matches_within_error_bars(kernels):
    n = kernels.shape[0]
    b = dd.leader_biases(n, 0.3)
    kappa = dd.simulate_distributed_mean_field(kernels, b, 0.2, 400_000,
                                               np.random.default_rng(7))
    bm = batch_means_error(kappa, 40)
    pred = dd.curvature_mean_kernels(kernels, b)
    assert abs(bm.mean - pred) < 4 * bm.error
    assert bm.error < 0.05 * abs(pred)           # the test resolves the prediction


def test_uniform_delay_recursion_is_the_appendix_mean():
    """One τ for all: (D) and (A1)-(A2) drift at the same rate (noise aside, they coincide)."""
    n, tau, phi = 5, 4, 0.25
    kappa = dd.simulate_distributed_mean_field(dd.delay_kernels([tau] * n),
                                               dd.leader_biases(n, phi), 0.0, 5,
                                               np.random.default_rng(0), burn_in=5000)
    ref = mean_field_curvature_from_noise(n, tau, phi, np.zeros((5000, 2)))[-1]
    assert kappa[-1] == pytest.approx(ref, rel=1e-10)
    assert ref == pytest.approx(mf.curvature_mean(n, tau, phi), rel=1e-10)


def test_mean_delay_and_kernels():
    w = dd.delay_kernels([1, 2, 3, 6])
    assert w.shape == (4, 7) and dd.mean_delay(w) == 3.0
    assert dd.mean_delay(np.tile(_exp_kernel(2.0, 200), (3, 1))) == pytest.approx(2.0, rel=1e-9)


@pytest.mark.parametrize("call,match", [
    (lambda: dd.delay_kernels([1, -1]), "delays"),
    (lambda: dd.delay_kernels([1.5, 2]), "delays"),
    (lambda: dd.curvature_mean_kernels([[0.5, 0.4], [1, 0]], [0.1, 0]), "row 0 sums to 0.9"),
    (lambda: dd.curvature_mean_kernels([[1, 0], [1, 0]], [0.1]), "biases"),
    (lambda: dd.leader_biases(3, 0.1, 4), "n_leaders"),
    (lambda: dd.curvature_mean_distribution(3, -1.0, 0.1), "mean"),
    (lambda: dd.simulate_distributed_mean_field([[1.0], [1.0]], [0, 0], 4.0, 10,
                                                np.random.default_rng(0)), "noise"),
])
def test_bad_input_names_the_parameter(call, match):
    with pytest.raises(ParameterError, match=match):
        call()


@pytest.mark.parametrize("n,tau,eta", [(2, 1, 0.3), (5, 3, 0.2), (1000, 5, 0.1), (30, 0, 0.4)])
def test_variance_of_one_delay_is_the_closed_form(n, tau, eta):
    """The Lyapunov solution of the κ recursion with w_k = δ_kτ, a = 1/N and the appendix's
    ⟨ξ̂²⟩ is §4's closed form N(1 + τ(N−1))/(N + τ(N−1)) ⟨ξ̂²⟩."""
    w = np.zeros(tau + 3)
    w[tau] = 1.0
    got = dd.curvature_variance_kernel(w, 1.0 / n, mf.noise_variance(n, eta))
    assert got == pytest.approx(mf.curvature_variance(n, tau, eta), rel=1e-9)


def test_variance_of_a_common_kernel_matches_the_recursion():
    """With one kernel for all particles (D) closes in O exactly (a = 1/N, ⟨ξ̂²⟩ = η²/(3N)):
    the Lyapunov variance equals the variance of κ from iterating (D) within 4 batch-means
    errors, and differs from the one-delay variance at the same mean (the spread matters)."""
    n, eta = 4, 0.3
    w = np.array([0.0, 0.1, 0.2, 0.4, 0.2, 0.1])                    # mean 3, no lag 0
    kappa = dd.simulate_distributed_mean_field(np.tile(w, (n, 1)), np.zeros(n), eta, 300_000,
                                               np.random.default_rng(3))
    bm = batch_means_error((kappa - kappa.mean()) ** 2, 40)
    pred = dd.curvature_variance_kernel(w, 1.0 / n, eta ** 2 / (3 * n))
    assert abs(bm.mean - pred) < 4 * bm.error and bm.error < 0.03 * pred
    one = np.zeros(4)
    one[3] = 1.0
    assert dd.curvature_variance_kernel(one, 1.0 / n, eta ** 2 / (3 * n)) > 1.2 * pred


def test_variance_rejects_bad_kernels():
    with pytest.raises(ParameterError, match="'kernel'"):
        dd.curvature_variance_kernel([0.5, 0.6], 0.1, 1.0)
    with pytest.raises(ParameterError, match="'own_weight'"):
        dd.curvature_variance_kernel([0.0, 1.0], 1.0, 1.0)
