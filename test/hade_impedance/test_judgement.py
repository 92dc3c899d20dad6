"""The identification judges its own estimates: faults injected into known spring-dampers."""

import argparse
import json
import math

import numpy as np
import pytest

from hade_impedance import offline
from hade_impedance.contact import ContactConfig
from hade_impedance.identification import (
    STATUS_FINAL,
    STATUS_REJECTED,
    STATUS_UNRELIABLE,
    ContactSignals,
    IdentificationConfig,
    LegIdentifier,
    judge,
)
from legged_terrain.cli import identify as cli

K, B = 3000.0, 20.0


def _identify(t, f, d, v=None, **kw):
    """Identify as `legged-terrain identify` does (delta as given, adaptive threshold)."""
    contact = ContactConfig(min_threshold_n=offline.auto_threshold_n(f))
    ident = LegIdentifier(IdentificationConfig(rereference=False, contact=contact, **kw))
    ident.push_arrays(t, f, d, v)
    ident.finish()
    return ident


@pytest.fixture()
def clean(recording):
    return recording(k=K, b=B, fs=1000.0, noise_n=0.2)


def test_the_clean_recording_passes_every_check(clean):
    ident = _identify(*clean[:3])
    assert [e.status for e in ident.results] == [STATUS_FINAL] * 3
    assert all(e.reason == '' and e.converged for e in ident.results)
    assert all(e.stiffness == pytest.approx(K, rel=0.01) for e in ident.results)


def test_a_saturated_force_sensor_is_flagged_never_converged(clean):
    t, f, d, _ = clean
    ident = _identify(t, np.minimum(f, 30.0), d)      # peak about 95 N, clipped at 30 N
    assert len(ident.results) == 3
    for e in ident.results:
        assert e.status == STATUS_UNRELIABLE and not e.converged
        assert math.isnan(e.convergence_time)
        assert e.reason.startswith('force saturated at 30')
        assert e.stiffness < 0.6 * K                   # the wrong number is kept, flagged


@pytest.mark.parametrize('stuck_from', [0, 50])        # samples into each 400-sample contact
def test_a_stuck_displacement_is_flagged(clean, stuck_from):
    t, f, d, _ = clean
    d = d.copy()
    for start in (300, 1000, 1700):                    # the contacts' first samples
        d[start + stuck_from:start + 400] = d[start + stuck_from] if stuck_from else 0.01
    ident = _identify(t, f, d)
    assert len(ident.results) == 3
    for e in ident.results:
        assert e.status == STATUS_UNRELIABLE and not e.converged
        assert 'displacement does not move' in e.reason


def test_a_single_glitch_early_in_a_contact_loses_nothing(clean):
    t, f, d, _ = clean
    f = f.copy()
    f[320] = -500.0           # 20 ms into the first contact
    ident = _identify(t, f, d)
    assert ident.counts['force_glitch'] == 1
    assert [e.status for e in ident.results] == [STATUS_FINAL] * 3
    assert all(e.stiffness == pytest.approx(K, rel=0.01) for e in ident.results)
    assert all(e.damping == pytest.approx(B, rel=0.05) for e in ident.results)


@pytest.mark.parametrize('where', [320, 450, 690])   # 20 ms in, mid-contact, 10 ms before lift-off
def test_a_single_positive_spike_in_contact_is_dropped_and_counted(recording, where):
    for seed in (0, 1, 2):
        t, f, d, _ = recording(k=K, b=B, fs=1000.0, noise_n=0.2, seed=seed)
        f = f.copy()
        f[where] += 500.0
        ident = _identify(t, f, d)
        assert ident.counts['force_spike'] == 1
        assert [e.status for e in ident.results] == [STATUS_FINAL] * 3
        assert all(e.stiffness == pytest.approx(K, rel=0.01) for e in ident.results)
        assert all(e.damping == pytest.approx(B, rel=0.05) for e in ident.results)


def test_a_single_positive_spike_in_the_air_makes_no_touchdown(clean):
    t, f, d, _ = clean
    f = f.copy()
    f[850] += 500.0           # 150 ms into the air between the first two contacts
    ident = _identify(t, f, d)
    assert [e.status for e in ident.results] == [STATUS_FINAL] * 3
    assert [e.step for e in ident.results] == [1, 2, 3]
    assert all(e.stiffness == pytest.approx(K, rel=0.01) for e in ident.results)


def test_a_real_fast_change_is_no_spike(recording):
    # A stiff ground whose force doubles from one sample to the next at each contact's peak
    # region is kept: the neighbours do not agree with each other there.
    t, f, d, _ = recording(k=50 * K, b=B, fs=1000.0, noise_n=0.2)
    ident = _identify(t, f, d)
    assert ident.counts['force_spike'] == 0
    assert [e.status for e in ident.results] == [STATUS_FINAL] * 3
    assert all(e.stiffness == pytest.approx(50 * K, rel=0.01) for e in ident.results)


def test_a_single_glitch_in_the_initialization_window_loses_nothing(clean):
    t, f, d, _ = clean
    f = f.copy()
    f[20] = -500.0            # the first 50 ms measure the initial force
    ident = _identify(t, f, d)
    assert ident.detector.counts['initialization_glitch'] == 1
    assert [e.status for e in ident.results] == [STATUS_FINAL] * 3
    assert all(e.stiffness == pytest.approx(K, rel=0.01) for e in ident.results)


@pytest.mark.parametrize('at', [60, 100, 290, 720])
def test_a_single_glitch_in_the_air_loses_nothing(clean, at):
    # After the initialization window (60-290 ms: the first swing; 720: the window after the
    # first lift-off that learns the offset again) one -300 N sample inflated the in-air noise
    # and set the threshold near 180 N, above every contact: 0 contacts, exit 0.
    t, f, d, _ = clean
    f = f.copy()
    f[at] -= 300.0
    ident = _identify(t, f, d)
    assert ident.detector.counts['air_glitch'] == 1
    assert [e.status for e in ident.results] == [STATUS_FINAL] * 3
    assert all(e.stiffness == pytest.approx(K, rel=0.01) for e in ident.results)


def test_sparse_negative_glitches_lose_nothing(clean):
    t, f, d, _ = clean
    f = f.copy()
    # 0.5 % of the samples, in the air and in contact: 31 (initialization), 88, 112, 204 ms
    # (the first swing), 540, 550 ms (the first contact), ...
    hit = np.random.default_rng(5).random(len(f)) < 0.005
    assert np.nonzero(hit)[0][:4].tolist() == [31, 88, 112, 204]
    f[hit] -= 300.0
    ident = _identify(t, f, d)
    assert [e.status for e in ident.results] == [STATUS_FINAL] * 3
    assert all(e.stiffness == pytest.approx(K, rel=0.01) for e in ident.results)


def test_extreme_scales_are_never_published_as_final(clean):
    t, f, d, _ = clean
    huge = _identify(t, f * 1e290, d)                  # beyond any force sensor: refused
    assert huge.results == [] and huge.counts['out_of_range'] == len(t)
    tiny_delta = _identify(t, f, d * 1e-290)           # k about 3e293 N/m
    assert tiny_delta.results and all(e.status == STATUS_UNRELIABLE
                                      for e in tiny_delta.results)
    assert all('outside the plausible' in e.reason for e in tiny_delta.results)
    tiny_force = _identify(t, f * 1e-12, d)            # the prior swamps the data
    assert tiny_force.results and all(e.status != STATUS_FINAL for e in tiny_force.results)
    assert all('normalized error' in e.reason for e in tiny_force.results)


def test_a_displacement_in_mm_is_flagged_not_final(clean):
    """Issue 19: delta in mm gave k = 3 N/m for 3000, final and converged (inside the
    plausible stiffness window)."""
    t, f, d, _ = clean
    ident = _identify(t, f, d * 1000.0)
    assert ident.results and all(e.status == STATUS_UNRELIABLE and not e.converged
                                 for e in ident.results)
    assert all('more than a foot penetrates (0.5 m): is it in m?' in e.reason
               for e in ident.results)
    assert all(e.stiffness == pytest.approx(K / 1000.0, rel=0.01) for e in ident.results)


def _signals(**kw):
    return ContactSignals(**{'force_span_n': 100.0, 'delta_span_m': 0.03, 'force_max_n': 100.0,
                             'at_max': 1, **kw})


@pytest.mark.parametrize('values,expected', [
    ({'normalized_error': 0.7}, 'normalized error 0.7 above 0.5'),
    ({'normalized_error': math.nan}, 'normalized error nan above 0.5'),
    ({'stiffness': -10.0}, 'non-physical stiffness estimate (-10 N/m)'),
    ({'stiffness': 0.0}, 'non-physical stiffness estimate (0 N/m)'),
    ({'damping': -9.0}, 'negative damping (-9 N s/m)'),
    ({'damping': -9.0, 'damping_std': 0.0}, 'negative damping (-9 N s/m)'),
    ({'damping_std': math.nan}, 'uncertainty unknown (std of k 1.0, of b nan)'),
    ({'stiffness_std': -1.0}, 'uncertainty unknown (std of k -1.0, of b 1.0)'),
    ({'stiffness': 7.8e291}, 'stiffness 7.8e+291 N/m outside the plausible 0.001 to 1e+10'),
    ({'signals': _signals(delta_span_m=30.0)}, 'delta moved 30 m in the contact'),
])
def test_judge_names_each_failed_check(values, expected):
    good = {'stiffness': K, 'damping': B, 'stiffness_std': 1.0, 'damping_std': 1.0,
            'normalized_error': 0.01}
    config = IdentificationConfig()
    assert judge(signals=_signals(), config=config, **good) == []
    reasons = judge(**{'signals': _signals(), 'config': config, **good, **values})
    assert len(reasons) == 1 and reasons[0].startswith(expected)


def test_a_damping_within_its_uncertainty_or_resolution_of_zero_is_not_negative():
    # An undamped spring's b scatters around 0: -8 +/- 3 N s/m is 0, not an active ground.
    good = {'stiffness': K, 'stiffness_std': 1.0, 'normalized_error': 0.01,
            'signals': _signals(), 'config': IdentificationConfig()}
    assert judge(damping=-8.0, damping_std=3.0, **good) == []
    # Below 3 std but within k T / 2 (7.5 N s/m for 3000 N/m at 200 Hz): half a sample of skew
    # between force and displacement, or a stiffening spring, is no active ground either.
    assert judge(damping=-7.4, damping_std=0.1, **good) == []
    assert judge(damping=-7.6, damping_std=0.1, **good) == ['negative damping (-7.6 N s/m)']
    fast = IdentificationConfig(rate_hz=1000.0)            # k T / 2 = 1.5 N s/m
    assert judge(damping=-1.6, damping_std=0.1, **{**good, 'config': fast}) == [
        'negative damping (-1.6 N s/m)']
    # No uncertainty: only the resolution counts (and the std is flagged on its own).
    assert judge(damping=-7.6, damping_std=math.nan, **good) == [
        'negative damping (-7.6 N s/m)', 'uncertainty unknown (std of k 1.0, of b nan)']


def test_an_undamped_spring_is_final_on_every_contact(recording):
    # b = 0 with one count of noise and the HADE encoders' quantization: the estimates of b
    # fall on both sides of 0 (3 of these 6 below it), and every contact stays FINAL.
    t, f, d, _ = recording(k=K, b=0.0, fs=2000.0, steps=6, noise_n=0.69, seed=0)
    ident = _identify(t, np.round(f / 0.69) * 0.69, np.round(d / 50.8e-6) * 50.8e-6)
    assert [e.status for e in ident.results] == [STATUS_FINAL] * 6
    assert sum(e.damping < 0.0 for e in ident.results) >= 2
    assert all(e.stiffness == pytest.approx(K, rel=0.02) for e in ident.results)
    assert all(abs(e.damping) <= 3.0 * e.damping_std for e in ident.results)


def test_a_quantized_force_plateau_at_the_peak_is_not_saturation(recording):
    # HADE's ankle encoder: 0.69 N per count. The peak of each contact reads one count for
    # tens of samples while delta barely moves: not a saturated sensor.
    t, f, d, _ = recording(k=K, b=B, fs=2000.0)
    ident = _identify(t, np.round(f / 0.69) * 0.69, np.round(d / 50.8e-6) * 50.8e-6)
    assert [e.status for e in ident.results] == [STATUS_FINAL] * 3
    assert all(e.stiffness == pytest.approx(K, rel=0.02) for e in ident.results)


@pytest.mark.parametrize('missing_s,status', [(0.12, STATUS_FINAL), (0.24, STATUS_REJECTED)])
def test_short_input_gaps_are_bridged_and_reported(recording, missing_s, status):
    # A 0.4 s contact at 2 kHz loses runs of 30 ms (best-effort subscriptions under load).
    t, f, d, _ = recording(k=K, b=B, fs=2000.0, steps=1)
    keep = np.ones(len(t), bool)
    runs = int(round(missing_s / 0.03))
    for i in range(runs):
        start = 600 + 40 + i * int(0.36 / runs * 2000)
        keep[start:start + 60] = False
    ident = _identify(t[keep], f[keep], d[keep])
    (e,) = ident.results
    if status == STATUS_FINAL:
        assert e.status == STATUS_FINAL and e.converged
        assert e.stiffness == pytest.approx(K, rel=0.01)
        assert e.damping == pytest.approx(B, rel=0.1)
        # Each lost run of 60 samples is a step of 30.5 ms between the samples kept.
        assert e.reason == (f'input gaps bridged: {runs * 0.0305:.3f} s of {e.duration:.3f} s '
                            f'of contact missing ({runs} gap(s))')
    else:
        # Beyond the bound (max_gap_share 0.5: more than half of the contact missing).
        assert e.status == STATUS_REJECTED and math.isnan(e.stiffness)
        assert e.reason == (f'input gaps: {runs * 0.0305:.3f} s of {e.duration:.3f} s of '
                            'contact lost (more than 50%)')


def _run_cli(argv, capsys):
    parser = argparse.ArgumentParser()
    cli.register(parser.add_subparsers())
    args = parser.parse_args(argv)
    status = args.func(args)
    out = capsys.readouterr()
    return status, out.out, out.err


def _write(path, t, f, d, v=None):
    cols = [t, f, d] + ([v] if v is not None else [])
    with open(path, 'w', encoding='utf-8') as stream:
        stream.write('t,force,delta' + (',delta_dot' if v is not None else '') + '\n')
        for row in zip(*cols, strict=True):
            stream.write(','.join(repr(float(x)) for x in row) + '\n')


def test_identify_flags_saturation_and_reports_truncated_contacts(tmp_path, capsys, clean):
    t, f, d, _ = clean
    cut = 1850                            # 0.15 s into the third contact
    path = tmp_path / 'c.csv'
    _write(path, t[:cut], np.minimum(f[:cut], 30.0), d[:cut])
    status, out, err = _run_cli(['identify', str(path), '--format', 'json'], capsys)
    assert status == 0
    records = json.loads(out)
    assert [r['status'] for r in records] == ['unreliable'] * 3
    assert records[-1]['reason'].startswith('data ended before lift-off; force saturated at 30')
    assert all(r['converged'] is False for r in records)
    assert '3 contacts (3 unreliable)' in err
    _write(path, t[:cut], f[:cut], d[:cut])
    status, out, err = _run_cli(['identify', str(path), '--format', 'json'], capsys)
    records = json.loads(out)
    assert [r['status'] for r in records] == ['final', 'final', 'truncated']
    assert records[-1]['reason'] == 'data ended before lift-off'
    assert records[-1]['stiffness'] == pytest.approx(K, rel=0.01)
    assert '(2 final, 1 truncated)' in err


def test_identify_counts_a_nan_delta_dot(tmp_path, capsys, recording):
    t, f, d, v = recording(k=K, b=B, fs=1000.0)
    v = v.copy()
    v[[320, 321, 1100]] = np.nan
    path = tmp_path / 'c.csv'
    _write(path, t, f, d, v)
    status, out, err = _run_cli(['identify', str(path), '--format', 'json'], capsys)
    assert status == 0 and 'nan_delta_dot=3' in err
    records = json.loads(out)
    assert [r['status'] for r in records] == ['final'] * 3
    assert all(r['damping'] == pytest.approx(B, rel=0.02) for r in records)
