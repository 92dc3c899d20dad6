import math

import numpy as np
import pytest

from hade_impedance import contact_model as cm
from hade_impedance.errors import ConfigError
from hade_impedance.rls import batch_least_squares


def _spring_damper(k=3000.0, b=25.0, n=400, dt=0.005):
    t = np.arange(n) * dt
    d = 0.02 * np.sin(2 * np.pi * 1.3 * t) + 0.005 * np.sin(2 * np.pi * 7 * t)
    v = (0.02 * 2 * np.pi * 1.3 * np.cos(2 * np.pi * 1.3 * t)
         + 0.005 * 2 * np.pi * 7 * np.cos(2 * np.pi * 7 * t))
    return k * d + b * v, d, v


@pytest.mark.parametrize('form', cm.FORMS)
def test_each_form_recovers_k_and_b(form):
    f, d, v = _spring_damper()
    phi, y = cm.regression(form, f, d, v)
    theta = batch_least_squares(phi, y)
    k, b = cm.theta_to_kb(form, theta)
    assert k == pytest.approx(3000.0, rel=1e-9)
    assert b == pytest.approx(25.0, rel=1e-9)
    np.testing.assert_allclose(cm.kb_to_theta(form, k, b), theta, rtol=1e-9)
    row = cm.regression_row(form, f[3], d[3], v[3])
    np.testing.assert_allclose(row[:2], phi[3])
    assert row[2] == y[3]


def test_displacement_form_is_eq_5_to_7():
    phi, y = cm.regression('displacement', np.array([10.0]), np.array([0.003]),
                           np.array([0.2]))
    np.testing.assert_allclose(phi, [[-0.2, 10.0]])   # [-delta_dot, F]
    np.testing.assert_allclose(y, [0.003])
    k, b = cm.theta_to_kb('displacement', [0.01, 1 / 2000.0])   # [b/k, 1/k]
    assert (k, b) == pytest.approx((2000.0, 20.0))


def test_std_propagation_matches_monte_carlo():
    theta = np.array([0.01, 1 / 2000.0])
    cov = np.diag([1e-8, 1e-14])
    rng = np.random.default_rng(0)
    samples = rng.multivariate_normal(theta, cov, size=200000)
    ks = 1 / samples[:, 1]
    bs = samples[:, 0] / samples[:, 1]
    k_std, b_std = cm.kb_std('displacement', theta, cov)
    assert k_std == pytest.approx(np.std(ks), rel=0.02)
    assert b_std == pytest.approx(np.std(bs), rel=0.02)
    assert all(math.isnan(x) for x in cm.kb_std('displacement', theta, np.full((2, 2), np.nan)))


@pytest.mark.parametrize('form', ['displacement', 'force', 'velocity'])
def test_std_propagation_is_the_jacobian_product_and_nan_for_a_zero_parameter(form):
    theta = [0.013, 1 / 2300.0]
    cov = np.array([[2e-8, -3e-12], [-3e-12, 4e-14]])
    t1, t2 = theta
    jac = {'displacement': [[0.0, -1.0 / t2 ** 2], [1.0 / t2, -t1 / t2 ** 2]],
           'force': np.eye(2),
           'velocity': [[-t2 / t1 ** 2, 1.0 / t1], [-1.0 / t1 ** 2, 0.0]]}[form]
    jac = np.asarray(jac)
    expected = np.sqrt(np.diag(jac @ cov @ jac.T))
    np.testing.assert_allclose(cm.kb_std(form, theta, cov), expected, rtol=1e-12)
    zero = [0.0, 0.0]
    if form != 'force':
        assert all(math.isnan(x) for x in cm.kb_std(form, zero, cov))
    assert all(math.isnan(x) for x in cm.kb_std(form, theta, np.eye(3)))
    assert all(math.isnan(x) for x in cm.kb_std(form, theta, [[1.0, math.inf], [0.0, 1.0]]))


def test_normalized_error_eq_18():
    assert cm.normalized_error(np.array([1.0, 1.0]), np.array([2.0, 0.0])) == 0.5
    assert math.isnan(cm.normalized_error(np.array([1.0]), np.array([0.0])))


def test_unknown_form():
    with pytest.raises(ConfigError):
        cm.check_form('nope')
    with pytest.raises(ConfigError):
        cm.regression('nope', np.zeros(1), np.zeros(1), np.zeros(1))
