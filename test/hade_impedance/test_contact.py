import math

import numpy as np
import pytest

from hade_impedance.contact import (
    COMPUTE_COM,
    EV_LIFTOFF,
    EV_NON_FINITE,
    EV_NOT_INCREASING,
    EV_TOUCHDOWN,
    IDENTIFY,
    IDLE,
    INITIALIZATION,
    PHASE_COLLIDING,
    PHASE_RECOVERING,
    PHASE_STANCE,
    PHASE_SWING,
    ContactConfig,
    ContactDetector,
)
from hade_impedance.errors import ConfigError

DT = 0.0005


def _run(det, forces, t0=0.0):
    events = []
    for i, f in enumerate(forces):
        ev = det.step(t0 + i * DT, f)
        if ev in (EV_TOUCHDOWN, EV_LIFTOFF):
            events.append((ev, i, det.touchdown_back if ev == EV_TOUCHDOWN else det.liftoff_back))
    return events


def _trace(offset=0.0, air=400, contact=600, peak=80.0, noise=0.0, seed=0):
    rng = np.random.default_rng(seed)
    f = [0.0] * air
    f += list(peak * np.sin(np.pi * np.arange(contact) / contact))
    f += [0.0] * air
    return np.array(f) + offset + noise * rng.normal(size=len(f))


def test_touchdown_and_liftoff_from_swing_start():
    det = ContactDetector(ContactConfig(initial_phase='swing'))
    events = _run(det, _trace())
    assert [e[0] for e in events] == [EV_TOUCHDOWN, EV_LIFTOFF]
    (_, i_td, back), (_, i_lo, lo_back) = events
    # The touchdown is dated back to the last zero-force sample (index 400: sin(0) = 0).
    assert i_td - back == 400
    assert det.touchdown_t == pytest.approx(400 * DT)
    # Lift-off dated to the first sample of the confirming run (force < hysteresis*threshold).
    assert det.liftoff_t == pytest.approx((i_lo - lo_back) * DT)
    assert 950 < i_lo < 1005
    assert det.step_index == 1
    assert det.state == COMPUTE_COM and det.phase == PHASE_SWING   # offset learned again


def test_phases_colliding_stance_recovering():
    det = ContactDetector(ContactConfig(initial_phase='swing'))
    phases = []
    for i, f in enumerate(_trace()):
        det.step(i * DT, f)
        if not phases or phases[-1] != det.phase:
            phases.append(det.phase)
    assert phases[-4:] == [PHASE_COLLIDING, PHASE_STANCE, PHASE_RECOVERING, PHASE_SWING]


def test_hysteresis_and_debounce_against_chatter():
    # The force dithers around the touchdown threshold: single samples above it or short dips
    # must not toggle the contact.
    det = ContactDetector(ContactConfig(initial_phase='swing', min_threshold_n=2.0,
                                        debounce_samples=3))
    forces = [0.0] * 200 + [2.5, 0.0, 2.5, 0.0, 2.5, 2.5, 0.0] * 20   # never 3 in a row
    assert _run(det, forces) == []
    forces = [0.0] * 200 + [5.0] * 50 + [1.5, 0.5, 1.5, 0.5] * 20 + [5.0] * 20
    det = ContactDetector(ContactConfig(initial_phase='swing', min_threshold_n=2.0,
                                        debounce_samples=3))
    events = _run(det, forces)
    # 1.5 N is above the lift-off level 1 N (hysteresis 0.5), 0.5 N single dips: no lift-off.
    assert [e[0] for e in events] == [EV_TOUCHDOWN]


def test_threshold_learned_from_in_air_noise():
    det = ContactDetector(ContactConfig(initial_phase='swing', threshold_sigma=5.0,
                                        min_threshold_n=0.1))
    _run(det, _trace(noise=1.0))
    assert det.threshold_n == pytest.approx(5.0, rel=0.25)
    assert det.step_index == 1


@pytest.mark.parametrize('glitch_at', [150, 300, 1050, 1100])
def test_a_single_glitch_in_the_air_loses_no_contact(glitch_at):
    # Two contacts (touchdowns at samples 400 and 1800), 0.2 N of noise; one -300 N sample in
    # the first swing after the initialization window (150, 300) or in the window that learns
    # the offset again after the first lift-off (1050, 1100). It inflated the in-air noise, and
    # the threshold (5 sigma) ended near 180 N, above every contact: none was detected again.
    forces = np.concatenate([_trace(noise=0.2, seed=3), _trace(noise=0.2, seed=4)])
    clean = ContactDetector(ContactConfig())
    reference = _run(clean, forces)
    assert [(ev, i - back) for ev, i, back in reference][::2] == [
        (EV_TOUCHDOWN, 400), (EV_TOUCHDOWN, 1800)]
    forces[glitch_at] -= 300.0
    det = ContactDetector(ContactConfig())
    assert _run(det, forces) == reference
    assert det.threshold_n == clean.threshold_n == 2.0
    assert det.offset_n == pytest.approx(clean.offset_n, abs=0.05)
    assert det.counts['air_glitch'] == 1


@pytest.mark.parametrize('glitch_at', [720, 760])
def test_a_glitch_in_the_first_offset_window_loses_no_contact(glitch_at):
    # HADE at power-up: the encoder reads 0 with the leg resting under 98 N; lifted, it reads
    # -98 N from sample 700, where the first in-air offset is learned. One -300 N sample in
    # that window made it steady early and set the threshold near 150 N: the contact that
    # follows (touchdown at 1300, 80 N) was never detected.
    load = 98.1
    forces = [0.0] * 300 + list(np.linspace(0, -load, 400)) + [-load] * 600
    forces += list(-load + 80 * np.sin(np.pi * np.arange(600) / 600)) + [-load] * 400
    forces = np.array(forces) + 0.05 * np.random.default_rng(1).normal(size=len(forces))
    forces[glitch_at] -= 300.0
    det = ContactDetector(ContactConfig(initial_phase='contact', initial_load_n=load))
    events = [(ev, i - back) for ev, i, back in _run(det, forces)]
    assert [ev for ev, _ in events] == [EV_LIFTOFF, EV_TOUCHDOWN, EV_LIFTOFF]
    assert events[1][1] == pytest.approx(1300, abs=3)
    assert det.offset_n == pytest.approx(-load, abs=0.1) and det.threshold_n == 2.0
    assert det.counts['air_glitch'] == 1


def test_initial_contact_with_incremental_offset():
    # HADE: the encoder is zeroed with the leg resting under 98 N; in the air it reads -98 N.
    load = 98.1
    forces = [0.0] * 300 + list(np.linspace(0, -load, 400)) + [-load] * 600
    forces += list(-load + 80 * np.sin(np.pi * np.arange(600) / 600)) + [-load] * 400
    det = ContactDetector(ContactConfig(initial_phase='contact', initial_load_n=load * 1.03))
    assert det.state == INITIALIZATION
    events = _run(det, np.array(forces) + 0.05 * np.random.default_rng(1).normal(
        size=len(forces)))
    kinds = [e[0] for e in events]
    assert kinds == [EV_LIFTOFF, EV_TOUCHDOWN, EV_LIFTOFF]
    assert det.offset_n == pytest.approx(-load, abs=0.1)
    assert det.step_index == 1


def test_auto_initial_phase():
    det = ContactDetector(ContactConfig(initial_phase='auto'))
    _run(det, [50.0] * 200)
    assert det.in_contact
    det = ContactDetector(ContactConfig(initial_phase='auto'))
    _run(det, [0.0] * 300)
    assert not det.in_contact and det.state == COMPUTE_COM


def test_states_of_fig2():
    det = ContactDetector(ContactConfig(initial_phase='swing'))
    seen = []
    for i, f in enumerate(_trace()):
        det.step(i * DT, f)
        if not seen or seen[-1] != det.state:
            seen.append(det.state)
    assert seen == [INITIALIZATION, COMPUTE_COM, IDENTIFY, IDLE, COMPUTE_COM]


def test_foot_that_never_leaves_the_ground():
    det = ContactDetector(ContactConfig(initial_phase='auto'))
    assert _run(det, [60.0 + math.sin(i / 30) for i in range(4000)]) == []
    assert det.step_index == 0 and det.in_contact


def test_bad_samples_are_refused_and_counted():
    det = ContactDetector()
    assert det.step(0.0, 1.0) == 0
    assert det.step(0.001, math.nan) == EV_NON_FINITE
    assert det.step(math.inf, 1.0) == EV_NON_FINITE
    assert det.step(0.0, 1.0) == EV_NOT_INCREASING      # duplicate stamp
    assert det.step(-1.0, 1.0) == EV_NOT_INCREASING     # backwards
    assert det.counts == {'non_finite': 2, 'not_increasing': 2}


@pytest.mark.parametrize('kwargs', [
    {'initial_phase': 'maybe'}, {'hysteresis': 0.0}, {'hysteresis': 1.5},
    {'debounce_samples': 0}, {'min_threshold_n': 0.0}, {'init_duration_s': 0.0},
    {'initial_phase': 'contact', 'initial_load_n': 0.0}, {'threshold_sigma': math.nan}])
def test_invalid_contact_config(kwargs):
    with pytest.raises(ConfigError):
        ContactConfig(**kwargs)


def _standing_then_steps():
    """A hand-made FSR trace (reads 0 N in the air), 2 ms samples: standing at 130 N, a 30 ms
    lift (too short to learn an in-air offset), back on the ground, then a 0.3 s swing and a
    last touchdown."""
    return np.array([130.0] * 250 + [0.0] * 15 + [130.0] * 250 + [0.0] * 150 + [130.0] * 250)


@pytest.mark.parametrize('known, touchdowns', [(True, [264, 664]), (False, [664])])
def test_known_offset_detects_touchdowns_after_a_short_first_lift(known, touchdowns):
    # FROG-I's FSRs read 0 N in the air: with offset_known the detector never needs to see the
    # foot in the air long enough to learn an offset. Without it, the 30 ms lift is too short to
    # learn one and the steady force on the ground is then taken as the offset: the next
    # touchdown is missed, until a long swing shows a force far below that offset and the offset
    # is learned again. HADE's ankle spring needs that; an FSR need not lose a step.
    config = ContactConfig(initial_phase='auto', offset_known=known, min_threshold_n=10.0,
                           settle_s=0.05, steady_window_s=0.1)
    det = ContactDetector(config)
    events = []
    for i, f in enumerate(_standing_then_steps()):
        ev = det.step(i * 0.002, f)
        if ev in (EV_TOUCHDOWN, EV_LIFTOFF):
            t = det.touchdown_t if ev == EV_TOUCHDOWN else det.liftoff_t
            events.append((ev, round(t / 0.002)))
    # Touchdowns dated to the last sample of zero force, lift-offs to the first in the air.
    assert [i for ev, i in events if ev == EV_TOUCHDOWN] == touchdowns
    if known:
        assert [i for ev, i in events if ev == EV_LIFTOFF] == [250, 515]
        assert det.offset_n == 0.0


@pytest.fixture(scope='module')
def box_experiment():
    from hade_impedance.simulator import simulate_experiment

    return simulate_experiment('box', seed=1)   # air 0.94-2.16 s and 3.94-5.16 s


@pytest.mark.parametrize('start_s', [1.5, 2.5, 3.0, 3.5])
def test_a_detector_started_mid_step_finds_the_offset_again(box_experiment, start_s):
    # A node restarted while the robot runs is told that the leg rests on the ground (HADE's
    # incremental encoder reads 0 there at power-up), but it may start in the air (1.5 s) or in
    # a stance under a partial load (2.5-3.5 s). It must find the in-air offset again and
    # detect the next contact at its true touchdown, not stay lost for ever.
    r = box_experiment
    config = ContactConfig(initial_phase='contact', initial_load_n=98.1, settle_s=0.02,
                           steady_window_s=0.05)
    det = ContactDetector(config)
    first = int(start_s / DT)
    touchdowns = []
    for t, f in zip(r.t[first:], r.force[first:], strict=True):
        if det.step(float(t), float(f)) == EV_TOUCHDOWN:
            touchdowns.append(det.touchdown_t)
    assert touchdowns and touchdowns[-1] == pytest.approx(5.16, abs=0.01)
    in_air = r.force[int(4.5 / DT):int(5.0 / DT)]
    assert det.offset_n == pytest.approx(float(np.mean(in_air)), abs=1.0)
    if start_s == 1.5:
        assert det.counts['started_in_air'] == 1


def test_a_normal_start_needs_no_recovery(box_experiment):
    r = box_experiment
    det = ContactDetector(ContactConfig(initial_phase='contact', initial_load_n=98.1))
    events = [det.step(float(t), float(f)) for t, f in zip(r.t, r.force, strict=True)]
    assert events.count(EV_TOUCHDOWN) == 2
    assert 'started_in_air' not in det.counts and 'offset_relearned' not in det.counts


def _dated_touchdowns(det, forces):
    dated = []
    for i, f in enumerate(forces):
        if det.step(i * DT, f) == EV_TOUCHDOWN:
            dated.append(round(det.touchdown_t / DT))
    return dated


def test_fig2_touchdown_not_dated_onto_an_old_noise_tick():
    # Quantized in-air force (steps of 0.7 N) reading 0 but for one -0.7 N tick 20 ms (40
    # samples) before the rise: the learned offset (the mean) is a hair below 0, so the in-air
    # samples read a hair above it. The rise starts after sample 999 (0.7 N at 1000).
    forces = [0.0] * 1000 + [0.7 * k for k in range(1, 100)]
    forces[960] = -0.7
    det = ContactDetector(ContactConfig(initial_phase='swing'))
    assert _dated_touchdowns(det, forces) == [999]


def test_fig2_touchdown_not_dated_before_a_biased_in_air_level():
    # The in-air force alternates between two quantization levels, mostly the upper one, so
    # the in-air samples sit above the offset: the rise (after sample 1000) is the touchdown,
    # not the last sample of the lower level 30 ms before.
    forces = [0.19 if k % 7 else -0.5 for k in range(1000)]
    forces[940:1001] = [0.19] * 61
    forces += [0.19 + 0.7 * k for k in range(1, 100)]
    det = ContactDetector(ContactConfig(initial_phase='swing'))
    assert _dated_touchdowns(det, forces) == [1000]


def test_fig2_touchdown_not_dated_onto_the_previous_contacts_tail():
    # Lift-off, then the force stays above the old offset by 0.6 N (the spring settled a bit
    # higher); a new contact 20 ms after the lift-off is dated where its own rise starts.
    air = [0.0] * 400
    contact = list(80.0 * np.sin(np.pi * np.arange(1, 400) / 400))
    tail = [0.6] * 40
    forces = air + contact + tail + [0.6 + 0.7 * k for k in range(1, 100)]
    det = ContactDetector(ContactConfig(initial_phase='swing'))
    dated = _dated_touchdowns(det, forces)
    assert dated[0] == 399
    # Dated within one sample of the rise (the last 0.6 N sample is index 838).
    assert abs(dated[1] - 838) <= 1
