"""The adaptive contact detector on hand-made traces with real-sensor artefacts, and on the
synthetic foot-force sessions (recall, precision, touchdown timing)."""

import math

import numpy as np
import pytest

from hade_impedance.contact import (
    EV_LIFTOFF,
    EV_NON_FINITE,
    EV_NOT_INCREASING,
    EV_TOUCHDOWN,
    PHASE_STANCE,
    PHASE_SWING,
    ContactConfig,
    ContactDetector,
)
from hade_impedance.errors import ConfigError
from hade_impedance.foot_force_traces import (
    SessionConfig,
    make_session,
    score_contacts,
)

ADAPTIVE = ContactConfig(mode='adaptive')


def _pulse(t, t0, duration, peak, rise=0.01, fall=0.02):
    """Return a trapezoid contact force: 0 before t0, ``peak`` in the middle, 0 after."""
    up = np.clip((t - t0) / rise, 0.0, 1.0)
    down = np.clip((t0 + duration - t) / fall, 0.0, 1.0)
    return peak * np.minimum(up, down)


def _hand_trace(rate_hz=500.0, air=100.0, stand=300.0, duration=5.0, drift=0.0,
                contacts=None, noise=0.0, seed=0):
    """Standing until 1 s (``stand`` above ``air``), then the contacts (t0, duration, peak)."""
    t = np.arange(int(duration * rate_hz)) / rate_hz
    f = stand * np.clip((1.0 - t) / 0.03, 0.0, 1.0)
    for t0, d, peak in contacts:
        f = f + _pulse(t, t0, d, peak)
    reading = air + drift * t + f + noise * np.random.default_rng(seed).normal(size=len(t))
    return t, reading


def _detect(t, values, config=ADAPTIVE):
    det = ContactDetector(config)
    touchdowns, liftoffs = [], []
    for ti, v in zip(t, values, strict=True):
        ev = det.step(float(ti), float(v))
        if ev == EV_TOUCHDOWN:
            touchdowns.append(det.touchdown_t)
        elif ev == EV_LIFTOFF and det.step_index:
            liftoffs.append(det.liftoff_t)
    return det, np.array(touchdowns), np.array(liftoffs)


TROT = [(1.35, 0.09, 150.0)] + [(1.6 + 0.6 * k, 0.35, 500.0) for k in range(5)]


def test_tap_right_after_standing_is_a_contact_and_not_the_in_air_level():
    t, values = _hand_trace(contacts=TROT)
    det, td, lo = _detect(t, values)
    # The 0.09 s tap 0.35 s after standing, and every stance after it.
    assert td == pytest.approx([c[0] for c in TROT], abs=0.01)
    assert lo == pytest.approx([c[0] + c[1] for c in TROT], abs=0.012)
    assert det.offset_n == pytest.approx(100.0, abs=1.0)
    assert det.range_n > 300.0 and det.threshold_n < 150.0


@pytest.mark.parametrize('drift', [12.0, -12.0])
def test_drifting_in_air_level_is_followed(drift):
    # 60 units of drift over the log: more than the lift-off threshold (0.08 * 500 = 40).
    contacts = [(1.6 + 0.6 * k, 0.35, 500.0) for k in range(6)]
    t, values = _hand_trace(duration=5.5, drift=drift, contacts=contacts, noise=2.0)
    det, td, lo = _detect(t, values)
    assert td == pytest.approx([c[0] for c in contacts], abs=0.01)
    assert lo == pytest.approx([c[0] + c[1] for c in contacts], abs=0.012)
    assert det.offset_n == pytest.approx(100.0 + drift * 5.5, abs=3.0)


def test_sample_and_hold_touchdown_dated_where_the_held_value_rose():
    # 500 Hz stream, value held for 10 samples (50 Hz): a linear 30 ms rise that starts at
    # 2.005 s; the held values change at 2.00, 2.02, 2.04 ... The touchdown is dated back
    # before the first risen value (2.02 s, half-way up), within 10 ms of the true start.
    rate = 500.0
    t = np.arange(int(4.0 * rate)) / rate
    f = 300.0 * np.clip((1.0 - t) / 0.03, 0.0, 1.0) + _pulse(t, 2.005, 0.4, 500.0, rise=0.03)
    held = (np.arange(len(t)) // 10) * 10
    values = 100.0 + f[held]
    det, td, lo = _detect(t, values)
    assert len(td) == 1
    first_risen = t[np.argmax((values > 100.0) & (t > 1.5))]
    assert first_risen == pytest.approx(2.02)
    assert td[0] < first_risen
    assert abs(td[0] - 2.005) <= 0.01
    assert abs(lo[0] - 2.405) <= 0.01


def test_500_hz_and_2_khz_streams_give_the_same_contacts():
    results = []
    for rate in (500.0, 2000.0):
        t, values = _hand_trace(rate_hz=rate, contacts=TROT, noise=2.0)
        _, td, lo = _detect(t, values)
        results.append((td, lo))
    (td5, lo5), (td2, lo2) = results
    assert len(td5) == len(td2) == len(TROT)
    assert td5 == pytest.approx(td2, abs=0.004)
    assert lo5 == pytest.approx(lo2, abs=0.004)


def test_a_bounce_after_the_impact_is_one_contact_dated_at_the_first_rise():
    t, values = _hand_trace(contacts=[(2.0, 0.35, 500.0)])
    bounce = (t >= 2.015) & (t < 2.035)      # 20 ms with no force right after the impact
    values[bounce] = 100.0
    det, td, lo = _detect(t, values)
    assert len(td) == 1 and len(lo) == 1
    assert td[0] == pytest.approx(2.0, abs=0.004)
    assert lo[0] == pytest.approx(2.35, abs=0.01)
    assert det.counts['relearned_blind'] == 0


def test_a_leg_blind_in_contact_relearns_its_in_air_level():
    # The in-air reading steps up by 120 (a re-zeroed amplifier) during a stance: above the
    # lift-off threshold, so the leg would stay in contact for ever. It swings between the new
    # in-air level and its stances: the detector re-learns and sees the later contacts.
    contacts = [(1.6 + 0.6 * k, 0.35, 500.0) for k in range(10)]
    t, values = _hand_trace(duration=8.0, contacts=contacts)
    values[t > 2.5] += 120.0
    det, td, lo = _detect(t, values)
    assert det.counts['relearned_blind'] == 1
    assert det.offset_n == pytest.approx(220.0, abs=2.0)
    # Contacts from the fourth on (after two swings were seen) are detected again.
    later = [c[0] for c in contacts[4:]]
    assert [any(abs(x - y) < 0.01 for x in td) for y in later] == [True] * len(later)
    assert det.phase == PHASE_SWING


def test_a_leg_blind_in_swing_relearns_its_range():
    # Three large contacts, then contacts at a tenth of their peak (under the touchdown
    # threshold of 0.15 x range): three rises without a touchdown re-learn the range.
    contacts = [(1.6 + 0.6 * k, 0.35, 1000.0) for k in range(3)]
    contacts += [(3.4 + 0.6 * k, 0.35, 100.0) for k in range(7)]
    t, values = _hand_trace(duration=8.0, contacts=contacts)
    det, td, _ = _detect(t, values)
    assert det.counts['relearned_blind'] == 1
    assert det.range_n == pytest.approx(100.0, rel=0.05)
    assert td[-4:] == pytest.approx([c[0] for c in contacts[-4:]], abs=0.01)


def test_bad_samples_are_counted_and_change_nothing():
    t, values = _hand_trace(contacts=TROT, noise=2.0)
    clean = _detect(t, values)
    det = ContactDetector(ADAPTIVE)
    touchdowns = []
    for k, (ti, v) in enumerate(zip(t, values, strict=True)):
        if k % 300 == 7:
            assert det.step(float(ti), math.nan) == EV_NON_FINITE
            assert det.step(float(ti), math.inf) == EV_NON_FINITE
            assert det.step(math.nan, float(v)) == EV_NON_FINITE
        ev = det.step(float(ti), float(v))
        if k % 300 == 8:
            assert det.step(float(ti) - 0.5, float(v)) == EV_NOT_INCREASING
            assert det.step(float(ti), float(v)) == EV_NOT_INCREASING
        if ev == EV_TOUCHDOWN:
            touchdowns.append(det.touchdown_t)
    n = len(range(7, len(t), 300))
    assert det.counts['non_finite'] == 3 * n and det.counts['not_increasing'] == 2 * n
    assert touchdowns == pytest.approx(list(clean[1]), abs=1e-9)
    assert det.offset_n == pytest.approx(clean[0].offset_n)


def test_standing_start_is_a_contact_until_the_foot_is_lifted():
    t, values = _hand_trace(contacts=TROT)
    det = ContactDetector(ADAPTIVE)
    events = []
    for ti, v in zip(t, values, strict=True):
        ev = det.step(float(ti), float(v))
        if ev in (EV_TOUCHDOWN, EV_LIFTOFF):
            events.append((ev, det.liftoff_t if ev == EV_LIFTOFF else det.touchdown_t))
        if ti == pytest.approx(0.5):
            assert det.phase == PHASE_STANCE and det.in_contact
    assert events[0][0] == EV_LIFTOFF and events[0][1] == pytest.approx(1.0, abs=0.01)
    assert events[1] == (EV_TOUCHDOWN, pytest.approx(1.35, abs=0.01))


@pytest.mark.parametrize('field,value', [('mode', 'magic'), ('on_fraction', 1.5),
                                         ('off_fraction', 0.5), ('liftoff_confirm_s', 0.0),
                                         ('air_window_s', -1.0)])
def test_bad_adaptive_parameters_name_the_field(field, value):
    with pytest.raises(ConfigError, match=field):
        ContactConfig(mode='adaptive', **{field: value}) if field != 'mode' else (
            ContactConfig(mode=value))


# Seeds 0-5 were used while developing the detector; these are not tuned to.
@pytest.mark.parametrize('seed,surface,legs', [
    (101, 'stiff', ('FR', 'FL', 'RR', 'RL')),
    (102, 'soft', ('FR', 'FL', 'RR', 'RL')),
    (103, 'damped', ('FR', 'FL', 'RR', 'RL')),
    (104, 'stiff', ('FR',)),
])
def test_synthetic_sessions_reach_recall_precision_and_timing(seed, surface, legs):
    session = make_session(seed, SessionConfig(surface=surface, legs=legs, duration_s=10.0))
    total = None
    for trace in session.values():
        det = ContactDetector(ADAPTIVE)
        td, lo = [], []
        for ti, v in zip(trace.t_s, trace.counts, strict=True):
            ev = det.step(float(ti), float(v))
            if ev == EV_TOUCHDOWN:
                td.append(det.touchdown_t)
                lo.append(math.nan)
            elif ev == EV_LIFTOFF and td:
                lo[-1] = det.liftoff_t
        score = score_contacts(trace.touchdown_s, trace.liftoff_s, np.array(td), np.array(lo),
                               true_seen_s=trace.touchdown_seen_s)
        total = score if total is None else total + score
    assert total.recall >= 0.98 and total.precision >= 0.98
    # Timing against the true start of the force, where the 50 Hz sensor showed the contact
    # within one held value (an impact that bounced between two held values is seen only at
    # the second landing: the benchmark reports those too).
    shown = total.touchdown_errors_s - total.seen_errors_s <= 0.021
    errors = np.abs(total.touchdown_errors_s[shown])
    assert len(errors) >= 0.7 * total.matched
    # Half a held value (10 ms) is what the sensor leaves unknown: most are within it.
    assert np.median(errors) <= 0.008 and np.mean(errors <= 0.01) >= 0.85
    assert np.median(np.abs(total.touchdown_errors_s)) <= 0.01


def test_a_log_that_starts_in_the_air():
    # No standing: the foot hangs at the in-air level, then lands repeatedly. Taken as
    # standing ('auto'), the first contact is the one that shows the start was in the air
    # (counted, lost); told 'swing', every contact is found.
    contacts = [(1.0 + 0.6 * k, 0.35, 500.0) for k in range(6)]
    t, values = _hand_trace(duration=5.0, stand=0.0, contacts=contacts, noise=2.0)
    det, td, _ = _detect(t, values)
    assert det.counts['started_in_air'] == 1
    assert td == pytest.approx([c[0] for c in contacts[1:]], abs=0.01)
    det, td, _ = _detect(t, values, ContactConfig(mode='adaptive', initial_phase='swing'))
    assert td == pytest.approx([c[0] for c in contacts], abs=0.01)
    assert det.counts['started_in_air'] == 0


def test_a_glitch_while_standing_does_not_set_the_range():
    contacts = [(1.6 + 0.6 * k, 0.35, 500.0) for k in range(5)]
    t, values = _hand_trace(contacts=contacts, noise=2.0)
    values[100] = 1e6                  # one sample, 0.2 s into the standing
    det, td, _ = _detect(t, values)
    assert td == pytest.approx([c[0] for c in contacts], abs=0.01)
    assert det.range_n < 1000.0


def test_a_leg_blind_from_the_start_relearns_from_the_other_legs():
    # A glitch that lasts a held value (20 ms) while standing sets a range 100 times the real
    # one: no contact passes the threshold, and the leg's own rises stay under half of it. Its
    # force swings over more than half the other legs' range (500): after blind_after_s
    # (2 s) without a touchdown it re-learns, and sees the contacts after that.
    # (The node does this with the median range of its other legs.)
    contacts = [(1.6 + 0.6 * k, 0.35, 500.0) for k in range(10)]
    t, values = _hand_trace(duration=8.0, contacts=contacts, noise=2.0)
    values[(t >= 0.5) & (t < 0.52)] = 50_000.0
    det = ContactDetector(ADAPTIVE)
    touchdowns = []
    for k, (ti, v) in enumerate(zip(t, values, strict=True)):
        if det.step(float(ti), float(v)) == EV_TOUCHDOWN:
            touchdowns.append(det.touchdown_t)
        if k % 64 == 0:
            det.relearn_from_peers(float(ti), 500.0)
    assert det.counts['relearned_blind'] == 1
    assert det.offset_n == pytest.approx(100.0, abs=5.0)
    # Blind from 0.59 s, when the glitch was taken for a start in the air: re-learned at 2.6 s.
    assert touchdowns == pytest.approx([c[0] for c in contacts if c[0] > 2.6], abs=0.01)
    # The fig2 mode ignores the peers.
    fig2 = ContactDetector(ContactConfig())
    assert fig2.relearn_from_peers(5.0, 500.0) == 0
