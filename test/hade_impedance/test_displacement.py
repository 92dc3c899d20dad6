import pytest

from hade_impedance.displacement import DisplacementModel
from hade_impedance.errors import ConfigError


def test_hade_default_is_leg_length_minus_com_height():
    m = DisplacementModel()
    assert m.joints == ('hade_rail', 'hade_hip', 'hade_knee')
    # L = L0 + 0.5 (q_hip + q_knee); d = L - z (up to L0).
    assert m.evaluate([0.55, 0.2, 0.2]) == pytest.approx(0.2 - 0.55)
    assert m.evaluate_named({'hade_rail': 0.5, 'hade_hip': 0.1, 'hade_knee': 0.3,
                             'other': 9.0}) == pytest.approx(0.2 - 0.5)


def test_custom_robot_and_errors():
    m = DisplacementModel(joints=('rf_leg',), gains=(1.0,))
    assert m.evaluate([0.01]) == 0.01
    assert DisplacementModel.for_leg('rf').joints == ('rf_rail', 'rf_hip', 'rf_knee')
    with pytest.raises(ConfigError):
        DisplacementModel(joints=('a', 'b'), gains=(1.0,))
    with pytest.raises(ConfigError):
        DisplacementModel(joints=('a', 'a'), gains=(1.0, 1.0))
    with pytest.raises(ConfigError):
        DisplacementModel(joints=(), gains=())
    with pytest.raises(ConfigError):
        m.evaluate([1.0, 2.0])
    with pytest.raises(KeyError):
        m.evaluate_named({'x': 1.0})

