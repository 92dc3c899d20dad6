"""The synthetic sessions' kinematics: a foot that sinks into a known ground, identified back."""

import numpy as np
import pytest

from hade_impedance.contact import ContactConfig
from hade_impedance.displacement import PlanarLegModel
from hade_impedance.foot_force_traces import (
    LINK_LENGTHS_M,
    SURFACES,
    SessionConfig,
    ground_penetration,
    leg_joint_angles,
    make_session,
)
from hade_impedance.identification import STATUS_FINAL, IdentificationConfig, LegIdentifier

# The generic quadruped's sagittal chain (robots/generic_quadruped.yaml): thigh, calf.
LEG = PlanarLegModel(joints=('thigh', 'calf'), link_lengths_m=LINK_LENGTHS_M)


@pytest.mark.parametrize('surface', sorted(SURFACES))
def test_the_penetration_obeys_the_grounds_kelvin_voigt_law(surface):
    trace = make_session(3, SessionConfig(surface=surface, duration_s=6.0))['FR']
    x = ground_penetration(trace, surface)
    ground = SURFACES[surface]
    # F = k x + b dx/dt at every sample, to the implicit Euler step's order.
    rate = np.diff(x) / np.diff(trace.t_s)
    model = ground.stiffness_n_per_m * x[1:] + ground.damping_n_s_per_m * rate
    assert np.max(np.abs(model - trace.force_n[1:])) < 1e-9 * trace.force_n.max()
    assert x.min() >= 0.0 and x.max() > 0.002   # millimetres deep under tens of newtons


@pytest.mark.parametrize('surface', sorted(SURFACES))
def test_the_legs_extension_is_the_body_height_plus_the_penetration_on_the_ground(surface):
    trace = make_session(4, SessionConfig(surface=surface, duration_s=6.0))['RL']
    positions, rates = leg_joint_angles(trace, surface)
    d = LEG.evaluate_array(positions[:, 1:])
    x = ground_penetration(trace, surface)
    on = trace.force_n > 0.0
    np.testing.assert_allclose(d[on], 0.30 + x[on], atol=1e-12)
    assert (d[~on] <= 0.30 + x[~on] + 1e-12).all()      # in the air the foot is lifted
    assert np.isfinite(rates).all() and positions[:, 2].max() < 0.0  # knee bent backwards


def test_the_estimator_identifies_the_ground_of_a_soft_session_read_through_the_hold():
    # Counts of 0.1 N, an unknown drifting in-air level, a 50 Hz hold in a 500 Hz stream; the
    # displacement from the joint angles (rounded as a bag stores them) by the product's model.
    ground = SURFACES['soft']
    ks, bs, stances = [], [], 0
    for seed in (11, 12):
        for trace in make_session(seed, SessionConfig(surface='soft', duration_s=8.0)).values():
            positions, _ = leg_joint_angles(trace, 'soft')
            d = LEG.evaluate_array(np.round(positions[:, 1:], 5))
            ident = LegIdentifier(IdentificationConfig(contact=ContactConfig(mode='adaptive')))
            ident.push_arrays(trace.t_s, trace.counts / 10.0, d)
            ident.finish()
            finals = [e for e in ident.results if e.status == STATUS_FINAL]
            # A tap (0.08-0.1 s) shows 4 or 5 held values: too short to identify, rejected.
            stances += int((~trace.is_tap).sum())
            ks += [e.stiffness for e in finals]
            bs += [e.damping for e in finals]
    assert len(ks) >= 0.9 * stances
    assert float(np.median(ks)) == pytest.approx(ground.stiffness_n_per_m, rel=0.05)
    assert float(np.median(bs)) == pytest.approx(ground.damping_n_s_per_m, rel=0.1)


def test_with_an_offset_the_damped_ground_is_identified_through_the_hold():
    # A damped ground (b / k = 75 ms) read through a 20 ms hold: the displacement rate of each
    # held force's sample comes from the displacement around it (not held), not from the
    # difference of two held values 20 ms apart, which smeared it and put k 14 % high with
    # an offset regressor (a quarter of the FINAL estimates off by more than 25 %).
    ground = SURFACES['damped']
    ks = []
    for seed in (21, 22):
        for trace in make_session(seed, SessionConfig(surface='damped', duration_s=8.0)).values():
            positions, _ = leg_joint_angles(trace, 'damped')
            d = LEG.evaluate_array(np.round(positions[:, 1:], 5))
            ident = LegIdentifier(IdentificationConfig(contact=ContactConfig(mode='adaptive'),
                                                       offset_regressor=True))
            ident.push_arrays(trace.t_s, trace.counts / 10.0, d)
            ident.finish()
            ks += [e.stiffness for e in ident.results if e.status == STATUS_FINAL]
    k = np.array(ks)
    assert float(np.median(k)) == pytest.approx(ground.stiffness_n_per_m, rel=0.05)
    assert np.mean(np.abs(k / ground.stiffness_n_per_m - 1.0) > 0.25) < 0.1
