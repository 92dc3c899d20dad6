import math

import numpy as np
import pytest

from hade_impedance.contact import ContactConfig
from hade_impedance.errors import ConfigError
from hade_impedance.identification import (
    STATUS_FINAL,
    STATUS_IDENTIFYING,
    STATUS_REJECTED,
    STATUS_TRUNCATED,
    IdentificationConfig,
    LegIdentifier,
    TrailingRun,
    convergence,
)
from hade_impedance.rls import batch_least_squares


def _identify(t, f, d, v=None, **kw):
    kw.setdefault('contact', ContactConfig(initial_phase='auto'))
    ident = LegIdentifier(IdentificationConfig(**kw))
    ident.push_arrays(t, f, d, v)
    ident.finish()
    return ident


@pytest.mark.parametrize('fs,rate', [(2000.0, 200.0), (1000.0, 200.0), (200.0, 200.0),
                                     (100.0, 200.0), (2000.0, 50.0)])
@pytest.mark.parametrize('resample', ['mean', 'decimate'])
def test_known_spring_damper(recording, fs, rate, resample):
    t, f, d, _ = recording(k=3000.0, b=20.0, fs=fs)
    ident = _identify(t, f, d, rate_hz=rate, resample=resample)
    finals = [e for e in ident.results if e.status == STATUS_FINAL]
    assert len(finals) == 3
    for e in finals:
        assert e.stiffness == pytest.approx(3000.0, rel=0.01)
        assert e.damping == pytest.approx(20.0, rel=0.1)
        assert e.converged and 0.0 <= e.convergence_time < 0.1
        assert e.stiffness_std < 30.0 and e.damping_std < 5.0
        assert e.t_end > e.t_start and e.normalized_error < 0.01


@pytest.mark.parametrize('phase', [0, 3, 7])
def test_a_force_sensor_that_holds_its_value_gives_the_true_damping(recording, phase):
    # A 500 Hz stream whose force value changes at 50 Hz (sample-and-hold), 8 N in the air,
    # in 0.1 N counts, and the displacement of every sample. Paired with the displacement of
    # the moment, a held force lags it by 10 ms on average: b would read about
    # 60 - 6000 * 0.01 = 0 N s/m. Only the samples where the value changed are measurements.
    t, f, d, _ = recording(k=6000.0, b=60.0, fs=500.0, steps=6, noise_n=0.3, air_s=0.5,
                           amplitude_m=0.015, seed=phase)
    held = np.maximum((np.arange(len(t)) - phase) // 10 * 10 + phase, 0)
    counts = np.round((8.0 + f)[held] * 10.0) / 10.0
    ident = _identify(t, counts, d, contact=ContactConfig(mode='adaptive'))
    assert ident.detector.hold_period_s == pytest.approx(0.02, rel=0.01)
    # The first contact teaches the detector the contact range (started_in_air): 5 of 6.
    assert [e.status for e in ident.results] == [STATUS_FINAL] * 5
    for e in ident.results:
        # k: the touchdown is dated within the hold period, up to 10 ms after the true one at
        # some phases, where the foot has already sunk by 1 mm of its 15 (the reference of
        # delta): up to 8 % high. That is the dating's, not the hold's: b takes none of it.
        assert e.stiffness == pytest.approx(6000.0, rel=0.1)
        assert e.damping == pytest.approx(60.0, rel=0.1)
        assert 'gap' not in e.reason   # the repeats left out are no lost input


@pytest.mark.parametrize('form', ['displacement', 'force', 'velocity'])
def test_every_form_identifies(recording, form):
    t, f, d, v = recording(k=5000.0, b=50.0)
    ident = _identify(t, f, d, v, model_form=form)
    for e in ident.results:
        assert e.status == STATUS_FINAL
        assert e.stiffness == pytest.approx(5000.0, rel=0.01)
        assert e.damping == pytest.approx(50.0, rel=0.02)


def test_measured_delta_dot_and_air_delta(recording):
    # delta as foot height below the surface in the air (negative), delta_dot given.
    t, f, d, v = recording(k=8000.0, b=80.0, air_delta=-0.01)
    d = np.where(f > 0.0, d, np.minimum(d, -0.01))
    ident = _identify(t, f, d, v, rereference=False)
    for e in ident.results:
        assert e.stiffness == pytest.approx(8000.0, rel=0.01)
        assert e.damping == pytest.approx(80.0, rel=0.03)


def test_noisy_force(recording):
    t, f, d, _ = recording(k=3000.0, b=20.0, noise_n=0.5)
    ident = _identify(t, f, d)
    for e in ident.results:
        assert e.status == STATUS_FINAL
        assert e.stiffness == pytest.approx(3000.0, rel=0.02)


def test_rls_at_liftoff_equals_batch_least_squares(recording):
    t, f, d, _ = recording(k=3000.0, b=20.0, noise_n=0.3)
    for lam in (1.0, 0.996):
        ident = _identify(t, f, d, forgetting_factor=lam, keep_trace=True)
        for e in ident.results:
            tr = e.trace
            batch = batch_least_squares(tr.phi, tr.y, lam)
            assert 1 / e.theta[1] == pytest.approx(1 / batch[1], rel=1e-3)
            assert len(tr.t) == e.n_samples


def test_ud_and_covariance_pipelines_agree(recording):
    t, f, d, _ = recording(noise_n=0.3)
    a = _identify(t, f, d, algorithm='ud').results
    b = _identify(t, f, d, algorithm='covariance').results
    for ea, eb in zip(a, b, strict=True):
        assert ea.stiffness == pytest.approx(eb.stiffness, rel=1e-9)
        assert ea.damping == pytest.approx(eb.damping, rel=1e-6)


def test_warm_start_keeps_previous_estimate(recording):
    t, f, d, _ = recording()
    ident = _identify(t, f, d, warm_start=True, keep_trace=True)
    first_k_of_second = ident.results[1].trace.stiffness[0]
    assert first_k_of_second == pytest.approx(3000.0, rel=0.05)
    reset = _identify(t, f, d, keep_trace=True)
    assert abs(reset.results[1].trace.stiffness[0] - 3000.0) > abs(first_k_of_second - 3000.0)


def test_provisional_estimates_at_identification_rate(recording):
    t, f, d, _ = recording(steps=1)
    ident = LegIdentifier(IdentificationConfig(emit_provisional=True,
                                               contact=ContactConfig(initial_phase='auto')))
    ident.push_arrays(t, f, d)
    prov = ident.provisional
    assert len(prov) == ident.results[0].n_samples
    assert all(p.status == STATUS_IDENTIFYING for p in prov)
    assert np.all(np.diff([p.t_end for p in prov])[:-1] == pytest.approx(0.005, abs=6e-4))
    assert prov[-1].converged and math.isfinite(prov[-1].convergence_time)
    assert not prov[0].converged


def test_short_contact_is_rejected():
    t = np.arange(2000) * 0.0005
    f = np.zeros_like(t)
    f[1000:1012] = 50.0     # 6 ms
    d = np.where(f > 0, 0.01, 0.0)
    ident = _identify(t, f, d)
    assert len(ident.results) == 1
    e = ident.results[0]
    assert e.status == STATUS_REJECTED and 'too short' in e.reason
    assert math.isnan(e.stiffness) and math.isnan(e.damping)


def test_contact_cut_by_the_end_of_the_data_is_truncated_with_its_estimate(recording):
    t, f, d, _ = recording(k=3000.0, b=20.0, steps=1)
    cut = int(0.5 / (t[1] - t[0]))      # 0.2 s into the 0.4 s contact
    ident = _identify(t[:cut], f[:cut], d[:cut])
    e = ident.results[-1]
    assert e.status == STATUS_TRUNCATED and e.reason == 'data ended before lift-off'
    assert e.stiffness == pytest.approx(3000.0, rel=0.01)
    assert e.damping == pytest.approx(20.0, rel=0.1)
    assert e.converged and e.t_end == pytest.approx(t[cut - 1])


def test_contact_cut_too_early_is_rejected_with_both_reasons(recording):
    t, f, d, _ = recording(steps=1)
    cut = int(0.305 / (t[1] - t[0]))    # 5 ms into the contact
    e = _identify(t[:cut], f[:cut], d[:cut]).results[-1]
    assert e.status == STATUS_REJECTED and math.isnan(e.stiffness)
    assert e.reason.startswith('data ended before lift-off; contact too short')


def test_never_leaves_the_ground():
    t = np.arange(6000) * 0.0005
    f = 60.0 + 10 * np.sin(t * 6)
    ident = _identify(t, f, f / 3000.0)
    assert ident.results == []


def test_bad_samples_are_dropped_not_crashing(recording):
    t, f, d, _ = recording()
    f = f.copy()
    d = d.copy()
    f[900] = np.nan
    d[950] = np.inf
    t2 = t.copy()
    t2[1000] = t2[999]          # duplicate stamp
    t2[1001] = t2[998]          # backwards
    ident = _identify(t2, f, d)
    assert ident.counts['non_finite'] == 2
    assert ident.counts['stamp_not_increasing'] == 2
    for e in ident.results:
        assert e.status == STATUS_FINAL
        assert e.stiffness == pytest.approx(3000.0, rel=0.01)


def test_gap_at_touchdown_rejects_the_contact(recording):
    t, f, d, _ = recording(steps=2)
    keep = np.ones(len(t), bool)
    keep[590:640] = False       # 25 ms lost around the touchdown at 0.3 s
    ident = _identify(t[keep], f[keep], d[keep])
    assert ident.results[0].status == STATUS_REJECTED
    assert 'gap' in ident.results[0].reason
    assert ident.results[1].status == STATUS_FINAL


@pytest.mark.parametrize('lost', [(598, 606), (596, 612), (600, 616)])   # 4 to 8 ms
def test_a_short_gap_at_touchdown_is_bridged_and_reported(recording, lost):
    # The foot approaches the ground at 0.2 m/s: the displacement reference must be taken
    # where the touchdown was, inside the gap, not at the last sample before it.
    for seed in (0, 1, 2):
        t, f, d, _ = recording(steps=2, fs=2000.0, noise_n=0.1, seed=seed)
        d = d.copy()
        for start in (0, 1400):
            d[start:start + 600] = -0.2 * (t[start + 600] - t[start:start + 600])
        config = IdentificationConfig(contact=ContactConfig(initial_phase='swing'))
        clean = LegIdentifier(config)
        clean.push_arrays(t, f, d)
        keep = np.ones(len(t), bool)
        keep[lost[0]:lost[1]] = False
        ident = LegIdentifier(config)
        ident.push_arrays(t[keep], f[keep], d[keep])
        first = ident.results[0]
        assert first.status == STATUS_FINAL
        assert first.reason.startswith('input gaps bridged: 0.00')
        assert first.stiffness == pytest.approx(clean.results[0].stiffness, rel=0.02)
        assert first.damping == pytest.approx(clean.results[0].damping, rel=0.03)
        assert ident.results[1].reason == ''


def test_convergence_helper():
    t = np.arange(10) * 0.01
    k = [0, 50, 90, 99, 101, 100, 100, 100, 100, 100]
    run, tc = convergence(t, k, 100.0, 0.05, 0.0)
    assert run == 7 and tc == pytest.approx(0.03)
    assert convergence(t, [0.0] * 10, 100.0, 0.05, 0.0) == (0, pytest.approx(math.nan,
                                                                          nan_ok=True))


def test_trailing_run_is_the_convergence_walk_to_the_bit():
    """After every point of random histories (steps, noise, values exactly on the band's edges,
    repeats, NaN and inf), the run against a moving reference is the one the walk finds."""
    rng = np.random.default_rng(7)
    for trial in range(200):
        n = int(rng.integers(1, 120))
        level = float(rng.choice([1.0, 3000.0, 1e-3]))
        k = level * (1.0 + rng.normal(0.0, float(rng.choice([1e-4, 1e-2, 0.1])), n))
        k[rng.random(n) < 0.1] = level  # repeats
        if trial % 5 == 0:
            k[int(rng.integers(n))] = math.nan
        if trial % 7 == 0:
            k[int(rng.integers(n))] = math.inf
        t = np.cumsum(rng.uniform(0.001, 0.01, n))
        band = float(rng.choice([0.01, 0.05]))
        run = TrailingRun()
        for i in range(n):
            run.append(float(k[i]))
            refs = [float(k[i]), level, float(k[i]) * (1.0 + band), float(k[i]) * (1.0 - band)]
            for ref in refs:
                if not math.isfinite(ref):
                    continue
                expected = convergence(t[:i + 1], k[:i + 1].tolist(), ref, band, 0.0)[0]
                assert len(run) - run.start(ref, band * abs(ref)) == expected, (trial, i, ref)


@pytest.mark.parametrize('kwargs', [
    {'rate_hz': 0.0}, {'rate_hz': -5.0}, {'forgetting_factor': 0.0},
    {'forgetting_factor': 1.01}, {'model_form': 'x'}, {'algorithm': 'qr'},
    {'resample': 'spline'}, {'convergence_band': 0.0}, {'min_samples': 1},
    {'initial_variance': 0.0}])
def test_invalid_identification_config(kwargs):
    with pytest.raises(ConfigError):
        IdentificationConfig(**kwargs)
