import math

import numpy as np
import pytest

from hade_impedance.errors import ConfigError
from hade_impedance.simulator import (
    GROUNDS,
    HadeLegSimulator,
    LegConfig,
    secant_stiffness,
    simulate_experiment,
    simulate_force_rig,
    theoretical_impedance,
)


def test_theoretical_values():
    leg = LegConfig()
    assert leg.sea_stiffness == pytest.approx(15 * 3113.0)
    k_rigid, _ = theoretical_impedance(leg, GROUNDS['rigid'])
    assert k_rigid == pytest.approx(1 / (1 / 3113.0 + 1 / (15 * 3113.0)))
    assert theoretical_impedance(leg, GROUNDS['box'])[0] == pytest.approx(2639.0)
    assert math.isnan(theoretical_impedance(leg, GROUNDS['sand'])[0])
    assert secant_stiffness(leg, GROUNDS['sand']) == pytest.approx(1181.0, rel=0.05)
    assert secant_stiffness(leg, GROUNDS['rocks']) == pytest.approx(2437.0, rel=0.05)


def test_protocol_of_section_4():
    sim = HadeLegSimulator('rigid', single_experiment=True)
    lg = sim.leg
    assert sim.leg_command(0.1) == lg.extended_length_m
    hold_air = lg.initial_hold_s + lg.move_s + 0.25
    assert sim.leg_command(hold_air) == pytest.approx(lg.extended_length_m - lg.lift_m)
    contact_hold = lg.initial_hold_s + 2 * lg.move_s + lg.hold_air_s + 0.25
    assert sim.leg_command(contact_hold) == lg.extended_length_m
    assert lg.hold_air_s == 0.5 and lg.hold_contact_s == 0.5 and lg.cycles == 2


@pytest.mark.parametrize('ground', list(GROUNDS))
def test_experiment_has_two_contacts_and_quantized_sensors(ground):
    r = simulate_experiment(ground, seed=2)
    lg = LegConfig()
    assert np.allclose(np.diff(r.t), 1 / lg.control_rate_hz)
    c = r.in_contact.astype(int)
    assert np.count_nonzero(np.diff(c) == 1) == 2          # two touchdowns
    # Encoder quantization (Sec. 4): rail/SEA 50.8 um, ankle 224 um = 0.69 N per count.
    counts = r.position[:, :3] / lg.position_resolution_m
    assert np.allclose(counts, np.round(counts), atol=1e-6)
    assert np.allclose(r.force / (lg.ankle_resolution_m * lg.ankle_stiffness),
                       np.round(r.force / (lg.ankle_resolution_m * lg.ankle_stiffness)),
                       atol=1e-6)
    # Incremental ankle encoder: zero at rest on the ground, -m g in the air.
    assert abs(np.median(r.force[:400])) < 2.0
    air = ~r.in_contact
    assert np.median(r.force[air]) == pytest.approx(-lg.mass_kg * lg.gravity, abs=2.0)
    assert np.all(r.true_force >= 0.0)


def test_continuous_run_and_invalid_ground():
    sim = HadeLegSimulator('box', seed=1)
    a = sim.run(100)
    b = sim.run(100)
    assert b.t[0] == pytest.approx(a.t[-1] + 0.0005)
    with pytest.raises(ConfigError):
        HadeLegSimulator('lava')


def test_force_rig():
    r = simulate_force_rig('box', seed=0, scale=0.05)
    assert r.force.max() > 80.0 and r.delta.max() > 0.002
    with pytest.raises(ConfigError):
        simulate_force_rig('rigid', scale=0.05)
