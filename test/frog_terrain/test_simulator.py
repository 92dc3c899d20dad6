"""FROG-I simulator: it walks, contacts follow Hunt-Crossley, it is deterministic per seed."""

import numpy as np
import pytest

from frog_terrain.errors import FrogTerrainError
from frog_terrain.simulator import (
    JOINT_NAMES,
    FrogConfig,
    FrogSimulator,
    leg_inverse_kinematics,
    leg_kinematics,
)
from frog_terrain.substrates import SUBSTRATE_NAMES, get_substrate


def test_tab1_parameters():
    assert SUBSTRATE_NAMES == ('ESBR', 'PS1', 'PS2', 'PS3', 'PS4')
    ps4 = get_substrate('PS4')
    assert ps4.compliance_m_per_n == 1.667e-4 and ps4.hunt_crossley_damping == 12000.0
    assert ps4.stiffness_n_per_m == pytest.approx(1 / 1.667e-4)
    with pytest.raises(FrogTerrainError, match='unknown substrate'):
        get_substrate('sand')


def test_kinematics_round_trip():
    q1 = np.radians([15.0, 5.0, -10.0])
    q2 = np.radians([28.0, 40.0, 20.0])
    x, z, jac = leg_kinematics(q1, q2, 0.39, 0.39)
    r1, r2 = leg_inverse_kinematics(x, z, 0.39, 0.39)
    np.testing.assert_allclose(r1, q1, atol=1e-9)
    np.testing.assert_allclose(r2, q2, atol=1e-9)
    # Jacobian against finite differences.
    h = 1e-7
    x2, z2, _ = leg_kinematics(q1 + h, q2, 0.39, 0.39)
    np.testing.assert_allclose((x2 - x) / h, jac[:, 0, 0], rtol=1e-5)
    np.testing.assert_allclose((z2 - z) / h, jac[:, 1, 0], rtol=1e-5)


def test_robot_walks_and_feet_carry_its_weight():
    sim = FrogSimulator(['ESBR', 'PS4'], seed=3)
    s = sim.run(int(6.0 * 500))
    assert s.position_rad.shape == (3000, 2, len(JOINT_NAMES))
    assert s.force_n.shape == (3000, 2, 4)
    # Forward speed about 0.06 m/s once the gait runs (gait starts at 2 s).
    speed = sim.x / (6.0 - 2.0)
    assert np.all((speed > 0.03) & (speed < 0.09))
    # The true ground forces carry the weight on average (within 10 %).
    weight = sim._mass * 9.81
    mean_total = s.true_force_n[1000:].sum(axis=2).mean(axis=0)
    np.testing.assert_allclose(mean_total, weight, rtol=0.1)
    # Softer PS4 (c 15x ESBR): the feet sink deeper.
    assert sim.tip_z[1].mean() < sim.tip_z[0].mean()
    # Position errors and currents arise from the loads (not zero).
    err = np.degrees(s.command_rad - s.position_rad)
    assert np.abs(err[1000:]).mean() > 0.05
    assert np.abs(s.current_a[1000:]).mean() > 0.5


def test_same_seed_same_samples_other_seed_differs():
    a = FrogSimulator(['PS1'], seed=5).run(400)
    b = FrogSimulator(['PS1'], seed=5).run(400)
    c = FrogSimulator(['PS1'], seed=6).run(400)
    np.testing.assert_array_equal(a.force_n, b.force_n)
    assert not np.array_equal(a.force_n, c.force_n)


def test_invalid_inputs():
    with pytest.raises(FrogTerrainError):
        FrogSimulator([])
    with pytest.raises(FrogTerrainError, match='unknown substrate'):
        FrogSimulator(['mud'])
    with pytest.raises(FrogTerrainError):
        FrogConfig(swing_s=5.0)
    with pytest.raises(FrogTerrainError):
        FrogConfig(body_mass_kg=-1.0)
    sim = FrogSimulator(['PS1'])
    with pytest.raises(FrogTerrainError):
        sim.set_substrates(['PS1', 'PS2'])
    with pytest.raises(FrogTerrainError):
        sim.run(-1)


def test_applied_gait_sets_the_stance_pose_from_the_next_lift_off():
    # One robot on ESBR: before set_gait the stance foot level is the built-in pose's (hip 15,
    # knee 28 deg); a cycle after it every leg stands at the new pose's level (hip 12, knee 22).
    from frog_terrain.simulator import FootTrajectory, FrogConfig, FrogSimulator, leg_kinematics
    cfg = FrogConfig()

    def stance_level(samples):
        q = samples.command_rad[:, 0, :]
        _, fz, _ = leg_kinematics(q[:, 0::2], q[:, 1::2], cfg.thigh_m, cfg.shank_m)
        return fz.min(axis=0)  # per leg: the stance level is the lowest commanded foot height

    def level(hip_deg, knee_deg):
        return float(leg_kinematics(np.radians(hip_deg), np.radians(knee_deg), cfg.thigh_m,
                                    cfg.shank_m)[1])

    sim = FrogSimulator(['ESBR'], seed=5)
    before = stance_level(sim.run(int((2.0 + cfg.gait_period_s) * cfg.sample_rate_hz)))
    assert before == pytest.approx(np.full(4, level(15.0, 28.0)), abs=1e-6)
    sim.set_gait(FootTrajectory(np.radians(12.0), np.radians(22.0), np.radians(9.0), 0.2, 0.2,
                                0.06))
    sim.run(int(1.1 * cfg.gait_period_s * cfg.sample_rate_hz))
    sim.reset_costs()
    after = stance_level(sim.run(int(cfg.gait_period_s * cfg.sample_rate_hz)))
    assert after == pytest.approx(np.full(4, level(12.0, 22.0)), abs=1e-6)
    costs = sim.costs()
    assert costs.steps[0] >= 4 and costs.sinkage_m[0] > 0.0 and costs.peak_current_a[0] > 0.0
