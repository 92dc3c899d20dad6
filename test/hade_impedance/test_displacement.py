import math

import numpy as np
import pytest

from hade_impedance.displacement import DisplacementModel, PlanarLegModel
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



# -- planar leg kinematics: known answers --------------------------------------------------------

def test_planar_two_links_straight_and_bent():
    model = PlanarLegModel(('thigh', 'calf'), (0.2, 0.25))
    assert model.evaluate([0.0, 0.0]) == pytest.approx(0.45)
    assert model.evaluate([0.0, math.pi / 2]) == pytest.approx(0.2)  # calf horizontal
    # thigh 30 deg forward, knee -60 deg: both links 30 deg from vertical
    assert model.evaluate([math.radians(30), math.radians(-60)]) == pytest.approx(
        0.45 * math.cos(math.radians(30)))
    assert model.evaluate_named({'calf': math.pi / 2, 'thigh': 0.0}) == pytest.approx(0.2)


def test_planar_three_links_known_answer():
    model = PlanarLegModel(('hip', 'knee', 'ankle'), (0.3, 0.3, 0.1), offset_m=-0.5)
    # links at 45, -45 and 0 deg from vertical: 0.3 cos45 + 0.3 cos45 + 0.1 - 0.5
    q = [math.radians(45), math.radians(-90), math.radians(45)]
    assert model.evaluate(q) == pytest.approx(0.6 * math.cos(math.radians(45)) + 0.1 - 0.5)
    # folding the foot link back up shortens the leg by twice its length
    assert model.evaluate([0.0, 0.0, math.pi]) == pytest.approx(0.6 - 0.1 - 0.5)


def test_planar_penetration_is_positive_into_the_ground():
    model = PlanarLegModel(('thigh', 'calf'), (0.213, 0.213))
    crouched = model.evaluate([0.8, -1.6])
    extended = model.evaluate([0.75, -1.5])  # the knee opens as the foot sinks in
    assert extended - crouched > 0.0


def test_planar_joint_signs_turn_a_joint_angle_the_other_way():
    # FROG-I: the knee angle is measured from the thigh backwards, the shank at q_hip - q_knee
    model = PlanarLegModel(('hip', 'knee'), (0.39, 0.39), joint_signs=(1.0, -1.0))
    hip, knee = math.radians(15), math.radians(28)
    assert model.evaluate([hip, knee]) == pytest.approx(
        0.39 * math.cos(hip) + 0.39 * math.cos(hip - knee))
    unsigned = PlanarLegModel(('hip', 'knee'), (0.39, 0.39))
    assert unsigned.signs == (1.0, 1.0)
    assert model.evaluate([hip, knee]) == pytest.approx(unsigned.evaluate([hip, -knee]))


def test_planar_evaluate_array_is_evaluate_row_by_row():
    model = PlanarLegModel(('hip', 'knee', 'ankle'), (0.3, 0.3, 0.1), offset_m=-0.5,
                           joint_signs=(1.0, -1.0, 1.0))
    q = np.random.default_rng(3).uniform(-1.5, 1.5, size=(50, 3))
    np.testing.assert_allclose(model.evaluate_array(q), [model.evaluate(row) for row in q],
                               rtol=0, atol=1e-12)
    with pytest.raises(ConfigError, match='samples x 3 positions'):
        model.evaluate_array(q[:, :2])


@pytest.mark.parametrize(('signs', 'match'), [
    ((1.0,), '2 joints but 1 joint signs'),
    ((1.0, 0.5), 'joint signs must be 1 or -1'),
    ((1.0, math.nan), 'joint signs must be 1 or -1')])
def test_planar_bad_joint_signs(signs, match):
    with pytest.raises(ConfigError, match=match):
        PlanarLegModel(('a', 'b'), (0.2, 0.2), joint_signs=signs)


@pytest.mark.parametrize(('joints', 'lengths', 'match'), [
    (('a',), (0.2,), 'expected 2 or 3 joints'),
    (('a', 'b', 'c', 'd'), (0.1,) * 4, 'expected 2 or 3 joints'),
    (('a', 'b'), (0.2,), '2 joints but 1 link lengths'),
    (('a', 'a'), (0.2, 0.2), 'duplicate'),
    (('a', 'b'), (0.2, -0.1), 'link lengths must be finite and > 0'),
    (('a', 'b'), (0.2, math.nan), 'link lengths must be finite and > 0')])
def test_planar_bad_configuration(joints, lengths, match):
    with pytest.raises(ConfigError, match=match):
        PlanarLegModel(joints, lengths)
