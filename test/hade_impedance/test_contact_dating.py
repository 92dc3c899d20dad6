"""Touchdown dating of the adaptive contact detector on hand-made held signals with a known
true touchdown (a 500 Hz stream whose value changes at 50 Hz, as a real foot sensor's)."""

import numpy as np
import pytest

from hade_impedance.contact import EV_TOUCHDOWN, ContactConfig, ContactDetector
from hade_impedance.foot_force_traces import SessionConfig, make_session

RATE = 500.0
HOLD = 10          # samples per held value: 50 Hz
AIR = 1000.0       # in-air reading, counts
# Contacts (touchdown s, duration s): the first ones teach the detector its range.
TOUCHDOWNS = [0.5 + 0.7 * k for k in range(6)]


def _held(force, phase, noise=3.0):
    """Return the stream as the sensor shows it: every 10th sample's value held (phase 0-9).

    With Gaussian noise of ``noise`` counts (a real sensor's; the detector learns it).
    """
    noisy = force + noise * np.random.default_rng(phase).normal(size=len(force))
    index = np.maximum((np.arange(len(force)) - phase) // HOLD * HOLD + phase, 0)
    return noisy[index]


def _dates(t, reading):
    det = ContactDetector(ContactConfig(mode='adaptive', initial_phase='swing'))
    dates = []
    for ti, v in zip(t.tolist(), reading.tolist(), strict=True):
        if det.step(ti, v) == EV_TOUCHDOWN:
            dates.append(det.touchdown_t)
    return np.array(dates)


def _session(shape, touchdowns=TOUCHDOWNS, duration=0.35, extra=None):
    """Return times and the true force (counts above the in-air reading) of the contacts."""
    t = np.arange(int(5.0 * RATE)) / RATE
    force = np.zeros_like(t)
    for td in touchdowns:
        tau = t - td
        on = (tau > 0.0) & (tau < duration)
        force[on] += shape(tau[on])
    if extra is not None:
        force += extra(t)
    return t, force


@pytest.mark.parametrize('phase', range(0, HOLD, 3))
def test_a_held_linear_rise_is_dated_at_its_true_start(phase):
    # 500 counts in 60 ms: three held values on the rise; the line through the first two risen
    # values meets the in-air level where the force left it. The touchdowns lie between
    # samples; the noise (3 counts on a rise of 167 counts per held value) moves the line's
    # foot by 0.8 ms (one standard deviation): within 2 ms.
    touchdowns = [td + 0.0003 for td in TOUCHDOWNS]
    t, force = _session(lambda tau: np.minimum(tau / 0.06, 1.0) * 500.0, touchdowns)
    dates = _dates(t, AIR + _held(force, phase))
    assert dates == pytest.approx(touchdowns, abs=0.002)


@pytest.mark.parametrize('phase', range(0, HOLD, 3))
def test_a_rise_faster_than_the_hold_is_dated_in_the_middle_of_its_window(phase):
    # The force is at its peak 2 ms after touchdown: the first risen value says only that the
    # rise began after the last in-air value, one hold period (20 ms) before; the middle of that
    # window is within 10 ms of the truth, and 10 ms before the first risen value.
    t, force = _session(lambda tau: np.minimum(tau / 0.002, 1.0) * 500.0)
    reading = AIR + _held(force, phase)
    dates = _dates(t, reading)
    assert len(dates) == len(TOUCHDOWNS)
    changes = t[1:][np.diff(reading) > 0]
    first_risen = np.array([changes[changes > td][0] for td in TOUCHDOWNS])
    assert dates == pytest.approx(first_risen - 0.01, abs=1e-6)
    assert np.all(np.abs(dates - np.array(TOUCHDOWNS)) <= 0.0101)


def test_a_plateau_above_the_in_air_level_is_not_the_rise():
    # 40 ms before the last touchdown the in-air reading steps up by 30 counts (a zero that
    # moved, above the in-air margin but below the touchdown threshold): the touchdown is where
    # the force leaves that plateau, not where the plateau began.
    td = TOUCHDOWNS[-1] + 0.0003
    t, force = _session(lambda tau: np.minimum(tau / 0.06, 1.0) * 500.0,
                        TOUCHDOWNS[:-1] + [td],
                        extra=lambda t: np.where((t > td - 0.04) & (t < td + 0.5), 30.0, 0.0))
    dates = _dates(t, AIR + _held(force, 3))
    assert dates[-1] == pytest.approx(td, abs=0.002)


def test_an_impact_seen_by_one_held_value_before_a_bounce_dates_the_touchdown():
    # The last contact: an impact of 2 ms (its held value 35 counts: twice the in-air margin,
    # below the lift-off threshold), 20 ms with no force (a bounce), then the landing. The
    # touchdown is the impact's, in the middle of its window, not the landing 25 ms later.
    def last(tau):
        return np.where(tau < 0.004, 35.0, np.where(tau < 0.025, 0.0,
                                                     np.minimum((tau - 0.025) / 0.002, 1.0)
                                                     * 500.0))
    td = TOUCHDOWNS[-1]
    t, force = _session(lambda tau: np.minimum(tau / 0.002, 1.0) * 500.0, TOUCHDOWNS[:-1])
    on = (t > td) & (t < td + 0.35)
    force[on] = last(t[on] - td)
    # Held at phase 1: the value of 0.502 s after each touchdown is held until 0.522 s.
    dates = _dates(t, AIR + _held(force, 1))
    assert len(dates) == len(TOUCHDOWNS)
    assert abs(dates[-1] - td) <= 0.0101


@pytest.mark.parametrize('seed', [3, 17, 42])
def test_the_visible_rise_is_the_touchdown_or_a_bounces_landing(seed):
    held = make_session(seed, SessionConfig(surface='stiff', duration_s=5.0))
    unheld = make_session(seed, SessionConfig(surface='stiff', duration_s=5.0, hold_hz=0.0))
    for trace in held.values():
        late = trace.touchdown_visible_s - trace.touchdown_s
        assert np.all(late >= 0.0) and np.all(late < 0.05)
        # Where the rise shown is a landing, the force was zero at some sample before it.
        for td, vis in zip(trace.touchdown_s[late > 0], trace.touchdown_visible_s[late > 0],
                           strict=True):
            between = (trace.t_s > td) & (trace.t_s < vis)
            assert np.any(trace.force_n[between] == 0.0)
    for trace in unheld.values():
        # Every sample is shown: the rise shown is the true one.
        assert trace.touchdown_visible_s == pytest.approx(trace.touchdown_s)
