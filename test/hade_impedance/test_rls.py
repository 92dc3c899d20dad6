import math

import numpy as np
import pytest

from hade_impedance.errors import ConfigError, HadeImpedanceError
from hade_impedance.rls import (
    NON_FINITE,
    PD_RESET,
    UNEXCITED,
    UPDATED,
    CovarianceRls,
    RlsConfig,
    UdRls,
    batch_least_squares,
)


def _data(n=400, n_params=2, noise=0.01, seed=0):
    rng = np.random.default_rng(seed)
    phi = rng.normal(size=(n, n_params))
    theta = rng.normal(size=n_params)
    y = phi @ theta + noise * rng.normal(size=n)
    return phi, y, theta


@pytest.mark.parametrize('n_params', [1, 2, 3, 5])
@pytest.mark.parametrize('lam', [1.0, 0.99, 0.95])
def test_ud_and_covariance_forms_agree(n_params, lam):
    phi, y, _ = _data(n_params=n_params)
    cfg = RlsConfig(n_params=n_params, forgetting_factor=lam, initial_variance=1e4,
                    max_covariance_trace=1e12)
    ud, cov = UdRls(cfg), CovarianceRls(cfg)
    h_ud, h_cov = ud.update_many(phi, y), cov.update_many(phi, y)
    np.testing.assert_allclose(h_ud, h_cov, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(ud.covariance(), cov.covariance(), rtol=1e-7, atol=1e-14)


@pytest.mark.parametrize('lam', [1.0, 0.996, 0.97])
def test_rls_equals_weighted_batch_least_squares(lam):
    phi, y, theta = _data(n=300)
    rls = UdRls(RlsConfig(forgetting_factor=lam, initial_variance=1e8,
                          max_covariance_trace=1e20))
    rls.update_many(phi, y)
    batch = batch_least_squares(phi, y, lam)
    np.testing.assert_allclose(rls.theta, batch, rtol=1e-6)
    np.testing.assert_allclose(batch, theta, atol=0.01)


def test_ud_stays_positive_definite_on_ill_conditioned_data():
    # Nearly collinear regressors over many samples: the covariance form loses symmetry and
    # definiteness in floating point long before the U-D form does.
    rng = np.random.default_rng(3)
    x = rng.normal(size=5000)
    phi = np.column_stack([x, x * (1 + 1e-9 * rng.normal(size=5000))])
    y = phi @ [1.0, 2.0]
    rls = UdRls(RlsConfig(forgetting_factor=0.999, initial_variance=1e6))
    rls.update_many(phi, y)
    assert np.all(np.linalg.eigvalsh(rls.covariance()) > 0)
    assert np.all(np.isfinite(rls.theta))


def test_non_finite_samples_are_skipped_and_counted():
    rls = UdRls()
    assert rls.update([math.nan, 1.0], 2.0) == NON_FINITE
    assert rls.update([1.0, math.inf], 2.0) == NON_FINITE
    assert rls.update([1.0, 1.0], math.nan) == NON_FINITE
    assert rls.theta == [0.0, 0.0]
    assert rls.counts[NON_FINITE] == 3
    cov = CovarianceRls()
    assert cov.update([math.nan, 1.0], 2.0) == NON_FINITE


def test_windup_guard_bounds_the_covariance_at_equilibrium():
    # Only the first parameter is excited (the second regressor is zero, as delta_dot at
    # equilibrium): without the guard P_22 would grow as lambda^-k.
    lam = 0.9
    rls = UdRls(RlsConfig(forgetting_factor=lam, initial_variance=10.0))
    for _ in range(2000):
        assert rls.update([1.0, 0.0], 3.0) == UPDATED
    assert rls.trace() <= 2 * 10.0 / lam * (1 + 1e-6)
    assert rls.theta[0] == pytest.approx(3.0, rel=1e-3)
    cov = CovarianceRls(RlsConfig(forgetting_factor=lam, initial_variance=10.0))
    for _ in range(2000):
        cov.update([1.0, 0.0], 3.0)
    assert cov.trace() <= 2 * 10.0 / lam * (1 + 1e-6)


def test_zero_regressor_is_unexcited():
    rls = UdRls()
    assert rls.update([0.0, 0.0], 1.0) == UNEXCITED
    assert rls.counts[UNEXCITED] == 1


def test_loss_of_positive_definiteness_resets_the_covariance():
    rls = UdRls(RlsConfig(initial_variance=1.0))
    rls._d[1] = -1.0   # corrupt the factorization as round-off could
    assert rls.update([1.0, 1.0], 1.0) == PD_RESET
    np.testing.assert_allclose(rls.covariance(), np.eye(2))
    cov = CovarianceRls(RlsConfig(initial_variance=1.0))
    cov._p = np.array([[1.0, 2.0], [2.0, 1.0]])   # indefinite
    assert cov.update([1.0, 0.5], 1.0) == PD_RESET
    cov._p = np.array([[-1.0, 0.0], [0.0, 1.0]])
    assert cov.update([0.0, 1.0], 1.0) == PD_RESET
    big = UdRls(RlsConfig(n_params=3))
    big._d[2] = -1.0
    assert big.update([1.0, 1.0, 1.0], 1.0) == PD_RESET


def test_residual_variance_and_parameter_covariance():
    phi, y, _ = _data(n=2000, noise=0.1)
    rls = UdRls(RlsConfig(forgetting_factor=1.0, initial_variance=1e6,
                          max_covariance_trace=1e12))
    rls.update_many(phi, y)
    assert rls.residual_variance() == pytest.approx(0.01, rel=0.1)
    std = np.sqrt(np.diag(rls.parameter_covariance()))
    assert np.all(std < 0.01) and np.all(std > 0)


@pytest.mark.parametrize('kwargs', [
    {'forgetting_factor': 0.0}, {'forgetting_factor': 1.5}, {'forgetting_factor': math.nan},
    {'n_params': 0}, {'initial_variance': -1.0}, {'initial_theta': (1.0,)},
    {'max_covariance_trace': 0.0}])
def test_invalid_config(kwargs):
    with pytest.raises(ConfigError):
        RlsConfig(**kwargs)
    assert issubclass(ConfigError, HadeImpedanceError)
    assert issubclass(HadeImpedanceError, ValueError)


def test_batch_rejects_bad_shapes():
    with pytest.raises(ConfigError):
        batch_least_squares(np.zeros((3, 2)), np.zeros(4))


@pytest.mark.parametrize('n', [1, 2, 3, 5])
def test_covariance_form_is_eqs_2_to_4_in_numpy(n):
    """The covariance form's loops equal eqs. (2)-(4) written with numpy, to 1e-9."""
    rng = np.random.default_rng(42 + n)
    lam = 0.99
    rls = CovarianceRls(RlsConfig(n_params=n, forgetting_factor=lam, max_covariance_trace=1e12))
    p, theta, true = np.eye(n), np.zeros(n), rng.normal(size=n)
    for _ in range(500):
        x = rng.normal(size=n)
        y = float(x @ true + 0.01 * rng.normal())
        assert rls.update(x.tolist(), y) == UPDATED
        px = p @ x
        denom = lam + x @ px
        theta = theta + px / denom * (y - x @ theta)
        p = (p - np.outer(px, px) / denom) / lam
        p = 0.5 * (p + p.T)
        for got, want in ((rls.theta_array(), theta), (rls.covariance(), p)):
            assert np.max(np.abs(got - want)) <= 1e-9 * np.max(np.abs(want))
    assert rls.trace() == pytest.approx(np.trace(p), rel=1e-9)


@pytest.mark.parametrize('cls', [UdRls, CovarianceRls])
def test_regressor_of_the_wrong_length_is_refused(cls):
    rls = cls(RlsConfig(n_params=3))
    with pytest.raises(ConfigError):
        rls.update([1.0, 2.0], 1.0)
    with pytest.raises(ConfigError):
        rls.update_many(np.zeros((4, 2)), np.zeros(4))
