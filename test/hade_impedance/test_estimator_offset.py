"""The offset regressor of the identification (IdentificationConfig.offset_regressor)."""

import math

import numpy as np
import pytest

from hade_impedance.contact import ContactConfig
from hade_impedance.identification import STATUS_FINAL, IdentificationConfig, LegIdentifier

K, B = 3000.0, 20.0


def contact_trace(offset_n: float, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return (t, F, delta) at 2 kHz: 0.1 s in the air, then a 1 s contact of known k and b.

    In contact ``F = K delta + B delta_dot + offset_n`` (a force already carried at touchdown,
    as the foot's weight or friction), delta a smooth loading with a small random ripple.
    """
    rng = np.random.default_rng(seed)
    dt = 1.0 / 2000.0
    tc = np.arange(0.0, 1.0, dt)
    ripple = 0.0005 * np.sin(2 * math.pi * rng.uniform(3.0, 6.0) * tc + rng.uniform(0, 6))
    delta = 0.02 * (1.0 - np.cos(math.pi * np.minimum(tc / 0.4, 1.0))) / 2.0 + ripple * (tc > 0.4)
    delta += 1e-3   # 3 N at touchdown: a clear step for the contact detector
    v = np.gradient(delta, dt)
    force = K * delta + B * v + offset_n
    t = np.r_[np.arange(200) * dt, 0.1 + tc, 1.1 + np.arange(1, 41) * dt]
    f = np.r_[np.zeros(200), force, np.zeros(40)]
    d = np.r_[np.zeros(200), delta, np.zeros(40)]
    return t, f, d


def identify(t, f, d, **changes) -> list:
    config = IdentificationConfig(rereference=False, contact=ContactConfig(initial_phase='swing'),
                                  **changes)
    ident = LegIdentifier(config)
    ident.push_arrays(t, f, d)
    ident.finish()
    return [e for e in ident.results if e.status == STATUS_FINAL]


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_offset_regressor_recovers_k_with_a_force_at_touchdown(seed):
    t, f, d = contact_trace(8.0, seed)
    (paper,) = identify(t, f, d)
    (offset,) = identify(t, f, d, offset_regressor=True)
    # The paper's form puts the 8 N through the origin into k; the offset takes it.
    assert abs(paper.stiffness - K) / K > 0.02
    assert offset.stiffness == pytest.approx(K, rel=0.005)
    assert offset.damping == pytest.approx(B, rel=0.1)
    assert math.isfinite(offset.stiffness_std) and offset.stiffness_std > 0.0


@pytest.mark.parametrize('seed', [0, 3])
def test_offset_regressor_agrees_with_the_paper_form_without_an_offset(seed):
    t, f, d = contact_trace(0.0, seed)
    (paper,) = identify(t, f, d)
    (offset,) = identify(t, f, d, offset_regressor=True)
    assert paper.stiffness == pytest.approx(K, rel=0.005)
    assert offset.stiffness == pytest.approx(paper.stiffness, rel=0.002)


def test_paper_form_is_the_default():
    config = IdentificationConfig()
    assert not config.offset_regressor and config.n_params == 2
    assert LegIdentifier(config).rls.n == 2
    assert LegIdentifier(IdentificationConfig(offset_regressor=True)).rls.n == 3


def test_offset_regressor_with_the_covariance_form_and_the_force_form():
    t, f, d = contact_trace(8.0, 4)
    for changes in ({'algorithm': 'covariance'}, {'model_form': 'force'}):
        (est,) = identify(t, f, d, offset_regressor=True, **changes)
        assert est.stiffness == pytest.approx(K, rel=0.005)


def test_node_parameter_switches_the_offset_on(rclpy_context):
    pytest.importorskip('legged_terrain_msgs')
    from rclpy.parameter import Parameter

    from hade_impedance.nodes.impedance_estimator import ImpedanceEstimatorNode

    default = ImpedanceEstimatorNode(context=rclpy_context)
    node = ImpedanceEstimatorNode(context=rclpy_context, parameter_overrides=[
        Parameter('offset_regressor', Parameter.Type.BOOL, True)])
    try:
        assert not default.get_parameter('offset_regressor').value
        assert not default._config.offset_regressor
        assert node._config.offset_regressor and node._config.n_params == 3
    finally:
        default.destroy_node()
        node.destroy_node()
