"""The realistic world: its chain on known answers, its effects switchable, its small signal."""

import math

import numpy as np
import pytest

from hade_impedance.errors import ConfigError
from hade_impedance.simulator import (
    ANKLE_STIFFNESS,
    HadeLegSimulator,
    LegConfig,
    ground_named,
    paper_truth,
    simulate_experiment,
    small_signal_impedance,
)
from hade_impedance.world import (
    IDEAL,
    REALISTIC,
    ChainParams,
    SeriesChain,
    WorldConfig,
    ankle_compression,
    world_named,
)

H = 1.0 / 8000.0


def chain(**changes: float) -> SeriesChain:
    base = {'sea_stiffness': 15 * ANKLE_STIFFNESS, 'sea_damping': 0.0, 'coulomb_n': 0.0,
            'ankle_stiffness': ANKLE_STIFFNESS, 'kappa': 0.0, 'foot_weight_n': 0.0,
            'foot_stiffness': 0.0, 'foot_damping': 0.0}
    base.update(changes)
    return SeriesChain(ChainParams(**base), H)


def test_linear_chain_is_springs_in_series():
    ch = chain(foot_stiffness=1.5e5)
    delta = 0.02
    f = ch.solve(delta)
    k = 1 / (1 / ANKLE_STIFFNESS + 1 / (15 * ANKLE_STIFFNESS) + 1 / 1.5e5)
    assert f == pytest.approx(k * delta, rel=1e-9)
    ch.ground = ('kelvin_voigt', 2.0e4, 0.0, 1.0, 0.0)
    assert ch.solve(delta) == pytest.approx(delta / (1 / k + 1 / 2.0e4), rel=1e-9)


def test_foot_weight_hangs_on_the_ankle_in_the_air():
    ch = chain(foot_weight_n=2.0)
    assert ch.solve(-0.01) == -2.0
    assert ch.solve(0.01) > 0.0


def test_ankle_lever_arm_stiffens_with_compression():
    u, du = ankle_compression(100.0, 3000.0, 2.0)
    assert 3000.0 * u * (1 + 2.0 * u / 2) == pytest.approx(100.0)
    assert 1 / du == pytest.approx(3000.0 * (1 + 2.0 * u))       # tangent K (1 + kappa u)
    assert ankle_compression(-5.0, 3000.0, 2.0)[0] == pytest.approx(-5.0 / 3000.0)


def test_transmission_friction_sticks_within_its_band():
    ch = chain(coulomb_n=4.0, sea_damping=100.0)
    for _ in range(2000):
        ch.solve(0.03)
    x_loaded = ch.x_sea
    for _ in range(200):
        ch.solve(0.03 - 0.0005)            # about 1.4 N less: inside the 4 N band
    assert ch.x_sea == x_loaded
    for _ in range(2000):
        ch.solve(0.02)                     # far below: it slips back
    assert ch.x_sea < x_loaded


def test_world_config_is_validated_and_named():
    assert IDEAL.is_ideal and not REALISTIC.is_ideal
    assert world_named('realistic') is REALISTIC
    with pytest.raises(ConfigError, match='foot_mass_kg'):
        WorldConfig(foot_mass_kg=-1.0)
    with pytest.raises(ConfigError, match='spring_tolerance'):
        WorldConfig(spring_tolerance=1.5)
    with pytest.raises(ConfigError, match='unknown world'):
        world_named('mars')
    with pytest.raises(ConfigError, match='unknown ground'):
        ground_named('ice', 'realistic')


def test_ideal_world_is_the_default_and_unchanged():
    a = simulate_experiment('box', seed=3)
    b = simulate_experiment('box', seed=3, world='ideal')
    assert np.array_equal(a.position, b.position) and np.array_equal(a.force, b.force)


@pytest.mark.parametrize('seed', [0, 1])
def test_realistic_experiment(seed):
    lg = LegConfig()
    sim = HadeLegSimulator('rigid', seed=seed, single_experiment=True, world='realistic')
    assert abs(sim.ankle_true / lg.ankle_stiffness - 1) <= REALISTIC.spring_tolerance
    assert abs(sim.sea_true / lg.sea_stiffness - 1) <= REALISTIC.spring_tolerance
    r = sim.run(int(lg.protocol_duration_s * lg.control_rate_hz))
    assert np.count_nonzero(np.diff(r.in_contact.astype(int)) == 1) == 2
    # The motors follow their command with a lag: a tracking error of some mm while moving.
    err = np.abs(r.command[:, 1] - r.position[:, 1])
    assert 1e-3 < err.max() < 0.03
    # In the air the ankle carries the foot's weight too (force offset of -(m + m_foot) g).
    air = ~r.in_contact
    offset = np.median(r.force[air])
    assert offset == pytest.approx(-(lg.mass_kg + REALISTIC.foot_mass_kg) * lg.gravity, abs=4)
    assert np.all(r.true_force >= 0.0)


def test_each_effect_switches_off():
    only_foot = WorldConfig('foot only', spring_tolerance=0.0, transmission_coulomb_n=0.0,
                            transmission_viscous_n_s_per_m=0.0, ankle_stiffening_per_m=0.0,
                            contact_point_std=0.0, foot_mass_kg=0.0, foot_stiffness=1.0e5,
                            foot_damping=0.0, motor_bandwidth_hz=0.0)
    lg = LegConfig()
    ss = small_signal_impedance('box', only_foot)
    box = ground_named('box', 'realistic')
    # The joint-side displacement spans the ankle, the sole and the box, not the SEAs.
    k = 1 / (1 / lg.ankle_stiffness + 1 / 1.0e5 + 1 / box.stiffness)
    assert ss.stiffness == pytest.approx(k, rel=0.01)
    assert ss.damping > 0.0


def test_the_joint_encoders_leave_the_seas_above_the_measured_chain():
    # Sec. 3: the encoders measure the joints, so on rigid ground the displacement spans the
    # ankle spring alone: the paper's truth, 3,113 N/m, where the ideal world's motor-side
    # displacement spans the SEAs too (1 / (1/K_s + 1/(15 K_s)) = 2,918 N/m).
    sea_only = WorldConfig('SEA only', spring_tolerance=0.0, transmission_coulomb_n=0.0,
                           transmission_viscous_n_s_per_m=0.0, ankle_stiffening_per_m=0.0,
                           contact_point_std=0.0, foot_mass_kg=0.0, foot_stiffness=0.0,
                           foot_damping=0.0, motor_bandwidth_hz=0.0)
    assert small_signal_impedance('rigid', sea_only).stiffness == pytest.approx(
        ANKLE_STIFFNESS, rel=1e-3)
    assert small_signal_impedance('box', sea_only).stiffness == pytest.approx(2639.0, rel=1e-3)
    assert small_signal_impedance('rigid', 'ideal').stiffness == pytest.approx(
        ANKLE_STIFFNESS * 15 / 16, rel=1e-9)
    # In an experiment: the joints' positions are the motors' less the SEA deflection, which
    # the SEA force sensor shows (F / (15 K_s) at the leg's weight: 2.1 mm).
    r = simulate_experiment('rigid', seed=0, world=sea_only)
    rest = slice(0, 200)
    gap = r.command[rest, 1] - r.position[rest, 1]
    weight = LegConfig().mass_kg * LegConfig().gravity
    assert np.median(gap) == pytest.approx(weight / LegConfig().sea_stiffness, abs=60e-6)


def test_a_contact_is_measured_on_the_ground_it_stood_on():
    # Every touchdown of sand draws the step's ground; the experiment reports each draw, and
    # the small-signal experiment of a step measures that ground.
    r = simulate_experiment('sand', seed=3, world='realistic')
    touchdowns = r.t[1:][np.diff(r.in_contact.astype(int)) == 1]
    assert len(r.steps) == 1 + len(touchdowns) == 3
    assert [s.t for s in r.steps[1:]] == pytest.approx(list(touchdowns), abs=1e-9)
    first = small_signal_impedance('sand', seed=3)
    assert small_signal_impedance('sand', seed=3, step=r.steps[0]) == first
    others = [small_signal_impedance('sand', seed=3, step=s) for s in r.steps[1:]]
    assert len({s.ground[1] for s in r.steps}) == 3
    assert all(o.stiffness != first.stiffness for o in others)
    with pytest.raises(ConfigError, match='realistic'):
        HadeLegSimulator('sand', world='ideal').use_step(r.steps[0])


@pytest.mark.parametrize('seed', [0, 4])
def test_small_signal_of_the_realistic_grounds(seed):
    rigid = small_signal_impedance('rigid', seed=seed)
    sand = small_signal_impedance('sand', seed=seed)
    # The leg is within the tolerances of its springs; sand is softer and far more damped.
    assert 0.85 * ANKLE_STIFFNESS < rigid.stiffness < 1.15 * ANKLE_STIFFNESS
    assert sand.stiffness < rigid.stiffness and sand.damping > 5 * rigid.damping
    assert paper_truth('rigid') == ANKLE_STIFFNESS and paper_truth('box') == 2639.0
    assert math.isnan(paper_truth('sand'))
    with pytest.raises(ConfigError, match='realistic'):
        small_signal_impedance('sand', 'ideal')


def test_leg_stiffness_set_point_holds_the_total():
    """eq. (19): the set-point adds 1/k_leg - 1/K_s to the compliance of the chain."""
    from dataclasses import replace

    from hade_impedance.identification import STATUS_FINAL, LegIdentifier
    from hade_impedance.reproduce import hade_config
    k_leg = 2000.0
    world = replace(REALISTIC, name='nominal springs', spring_tolerance=0.0,
                    contact_point_std=0.0)
    sim = simulate_experiment('box', seed=2, world=world, leg_stiffness_n_per_m=k_leg)
    air = np.median(sim.force[~sim.in_contact])
    compliance = 1 / k_leg - 1 / ANKLE_STIFFNESS
    delta = sim.delta_measured() + compliance * np.maximum(sim.force - air, 0.0)
    ident = LegIdentifier(hade_config())
    ident.push_arrays(sim.t, sim.force, delta)
    ident.finish()
    ks = [e.stiffness for e in ident.results if e.status == STATUS_FINAL]
    lg = LegConfig()
    chain = (1 / lg.ankle_stiffness + 1 / world.foot_stiffness
             + 1 / ground_named('box', 'realistic').stiffness)
    assert len(ks) == 2
    assert np.mean(ks) == pytest.approx(1 / (compliance + chain), rel=0.04)
    with pytest.raises(ConfigError, match='realistic'):
        HadeLegSimulator('box').set_leg_stiffness(k_leg)
    with pytest.raises(ConfigError, match='set-point'):
        HadeLegSimulator('box', world='realistic').set_leg_stiffness(-1.0)
