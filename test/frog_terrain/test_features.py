"""Feature extraction (eqs. 15-18) on hand-made traces, touchdown detection, streaming windows."""

import numpy as np
import pytest

from frog_terrain.errors import FrogTerrainError
from frog_terrain.features import (
    ExtractorConfig,
    FeatureConfig,
    StepWindowExtractor,
    TouchdownConfig,
    TouchdownDetector,
    feature_names,
    step_features,
)
from frog_terrain.fsr import FsrCalibration

NS = 1_000_000_000


def test_fsr_calibration_round_trip_and_3v():
    fsr = FsrCalibration()
    assert float(fsr.volts(120.0)) == pytest.approx(2.5)
    assert float(fsr.newtons(3.0)) == pytest.approx(180.0)
    f = np.array([0.0, 10.0, 100.0, 500.0])
    np.testing.assert_allclose(fsr.newtons(fsr.volts(f)), f)
    assert float(fsr.volts(-5.0)) == 0.0
    with pytest.raises(FrogTerrainError):
        FsrCalibration(supply_v=0.0)


def test_names_follow_eq15_order():
    names = feature_names(['rf', 'lf'], ['hip', 'knee'])
    assert len(names) == 2 * 5 + 4 * 6 + 4 * 4
    assert names[:5] == ('force_rf_mean', 'force_rf_std', 'force_rf_min', 'force_rf_max',
                         'force_rf_count_above')
    assert names[10] == 'error_rf_hip_mean'
    assert names[15] == 'error_rf_hip_count_below'
    assert names[34] == 'current_rf_hip_mean'
    assert names[-1] == 'current_lf_knee_max'


def test_features_of_hand_made_trace():
    cfg = FeatureConfig()
    fsr = cfg.fsr
    volts = np.array([1.0, 2.0, 3.5, 4.0])  # two samples above 3 V
    force = fsr.newtons(volts)[:, None]
    error = np.array([[0.5], [1.5], [-2.0], [-0.5]])  # 1 above +1 deg, 1 below -1 deg
    current = np.array([[1.0], [2.0], [3.0], [4.0]])
    v = step_features(force, error, current, cfg)
    np.testing.assert_allclose(v[:5], [2.625, np.std(volts), 1.0, 4.0, 2.0])
    np.testing.assert_allclose(v[5:11], [-0.125, np.std(error), -2.0, 1.5, 1.0, 1.0])
    np.testing.assert_allclose(v[11:], [2.5, np.std([1, 2, 3, 4]), 1.0, 4.0])
    # Thresholds are parameters.
    v2 = step_features(force, error, current, FeatureConfig(force_threshold_v=1.5,
                                                            error_threshold_deg=0.4))
    assert v2[4] == 3.0 and v2[9] == 2.0 and v2[10] == 2.0


@pytest.mark.parametrize('kwargs', [dict(force_threshold_v=0.0), dict(force_threshold_v=6.0),
                                    dict(error_threshold_deg=-1.0),
                                    dict(error_threshold_deg=float('nan'))])
def test_invalid_feature_config(kwargs):
    with pytest.raises(FrogTerrainError):
        FeatureConfig(**kwargs)


def test_step_features_shape_errors():
    cfg = FeatureConfig()
    with pytest.raises(FrogTerrainError):
        step_features(np.zeros((0, 1)), np.zeros((0, 1)), np.zeros((0, 1)), cfg)
    with pytest.raises(FrogTerrainError):
        step_features(np.zeros((3, 1)), np.zeros((2, 1)), np.zeros((3, 1)), cfg)


def test_touchdown_detector_needs_a_real_swing():
    det = TouchdownDetector(1, TouchdownConfig(on_n=40.0, off_n=15.0, min_air_s=0.25))
    events = []
    forces = [100] * 10 + [5] * 200 + [50] * 50 + [5] * 50 + [60] * 10  # 0.4 s air, then 0.1 s
    for i, f in enumerate(forces):
        if det.update(i * 2_000_000, [f]):
            events.append(i)
    assert events == [210]  # the bounce after 0.1 s in the air opens no window
    with pytest.raises(FrogTerrainError):
        TouchdownConfig(on_n=10.0, off_n=20.0)


def _feed(ex, n, force_fn, t0=0):
    out = []
    for i in range(n):
        stamp = t0 + i * 2_000_000
        f = force_fn(i)
        out += ex.add_sample(stamp, [f, 100.0], [0.0] * 4, [np.radians(0.5)] * 4, [1.0] * 4)
    return out


def test_streaming_window_opens_at_touchdown_and_closes_past_its_end():
    cfg = ExtractorConfig(legs=('rf', 'lf'), joints=('hip', 'knee'), window_s=1.0)
    ex = StepWindowExtractor(cfg)
    # rf: contact, 0.5 s air, touchdown at sample 300 (0.6 s), then contact.
    results = _feed(ex, 1000, lambda i: 0.0 if 50 <= i < 300 else 150.0)
    assert len(results) == 1
    r = results[0]
    assert r.leg == 'rf' and r.step_index == 1 and r.drop_reason == ''
    assert r.touchdown_ns == 300 * 2_000_000
    assert r.start_ns == r.touchdown_ns
    assert r.end_ns == r.touchdown_ns + NS  # inclusive window end
    assert r.closed_ns == r.end_ns + 2_000_000  # closed by the first sample past the end
    assert r.sample_count == 501
    names = cfg.names
    values = dict(zip(names, r.values, strict=True))
    assert values['error_rf_hip_mean'] == pytest.approx(0.5)
    assert values['current_lf_knee_mean'] == pytest.approx(1.0)
    assert values['force_rf_mean'] == pytest.approx(float(FsrCalibration().volts(150.0)))


def test_open_windows_are_listed_until_they_close():
    cfg = ExtractorConfig(legs=('rf', 'lf'), joints=('hip', 'knee'), window_s=1.0)
    ex = StepWindowExtractor(cfg)
    _feed(ex, 500, lambda i: 0.0 if 50 <= i < 300 else 150.0)   # touchdown at 0.6 s, then 0.4 s
    assert ex.open_windows == (('rf', 1, 300 * 2_000_000),)
    _feed(ex, 400, lambda i: 150.0, t0=500 * 2_000_000)
    assert ex.open_windows == ()


def _walk_with_gap(lost: range) -> list:
    """rf in the air for samples 50-299 of 1000 at 500 Hz, with the samples ``lost`` missing."""
    cfg = ExtractorConfig(legs=('rf', 'lf'), joints=('hip', 'knee'), window_s=1.0)
    ex = StepWindowExtractor(cfg)
    results = []
    for i in range(1000):
        if i in lost:
            continue
        f = 0.0 if 50 <= i < 300 else 150.0
        results += ex.add_sample(i * 2_000_000, [f, 150.0], [0.0] * 4, [0.0] * 4, [0.0] * 4)
    return results


def test_touchdown_first_seen_after_an_input_gap_opens_no_window():
    # Samples 280-309 are lost and the foot is down at 310: the touchdown happened somewhere in
    # the gap, so the window cannot start at it.
    results = _walk_with_gap(range(280, 310))
    assert [(r.leg, r.step_index, r.values, r.drop_reason) for r in results] == [
        ('rf', 1, None, 'touchdown_in_input_gap')]
    # A gap of a few periods is no gap: the touchdown after it is dated as usual.
    results = _walk_with_gap(range(297, 300))
    assert [(r.touchdown_ns, r.drop_reason) for r in results] == [(300 * 2_000_000, '')]


def test_contact_source_windows_and_reasons():
    cfg = ExtractorConfig(legs=('rf', 'lf'), joints=('hip', 'knee'), window_s=0.5,
                          touchdown_source='contact')
    ex = StepWindowExtractor(cfg)
    assert ex.add_touchdown('zz', 1, 0) == 'unknown_leg'
    assert ex.add_touchdown('lf', 7, 100_000_000) == ''
    assert ex.add_touchdown('lf', 7, 100_000_000) == 'duplicate_touchdown'
    results = _feed(ex, 400, lambda i: 0.0)  # force-based detection is off
    assert [(r.leg, r.step_index, r.touchdown_ns) for r in results] == [('lf', 7, 100_000_000)]
    assert results[0].sample_count == 251
    # After the buffer has been compacted, a touchdown older than every kept sample is refused.
    _feed(ex, 4000, lambda i: 0.0, t0=400 * 2_000_000)
    assert ex.add_touchdown('rf', 1, 0) == 'touchdown_too_old'


def test_incomplete_window_is_dropped_with_reason():
    cfg = ExtractorConfig(legs=('rf', 'lf'), joints=('hip', 'knee'), window_s=1.0,
                          touchdown_source='contact')
    ex = StepWindowExtractor(cfg)
    ex.add_sample(0, [0.0, 0.0], [0.0] * 4, [0.0] * 4, [0.0] * 4)
    ex.add_touchdown('rf', 1, 0)
    # Only every 4th sample arrives: 25 % of the expected count.
    res = []
    for i in range(1, 200):
        res += ex.add_sample(i * 8_000_000, [0.0, 0.0], [0.0] * 4, [0.0] * 4, [0.0] * 4)
    assert len(res) == 1 and res[0].values is None and res[0].drop_reason == 'window_incomplete'


def test_bad_samples_raise():
    ex = StepWindowExtractor(ExtractorConfig(legs=('rf',), joints=('hip',)))
    ex.add_sample(10, [0.0], [0.0], [0.0], [0.0])
    with pytest.raises(FrogTerrainError, match='not after'):
        ex.add_sample(10, [0.0], [0.0], [0.0], [0.0])
    with pytest.raises(FrogTerrainError, match='wrong number'):
        ex.add_sample(20, [0.0, 1.0], [0.0], [0.0], [0.0])
    with pytest.raises(FrogTerrainError, match='non-finite'):
        ex.add_sample(30, [np.nan], [0.0], [0.0], [0.0])


@pytest.mark.parametrize('kwargs', [dict(window_s=0.0), dict(legs=()), dict(joints=('a', 'a')),
                                    dict(touchdown_source='vision'),
                                    dict(min_sample_fraction=1.5), dict(sample_rate_hz=-1.0)])
def test_invalid_extractor_config(kwargs):
    with pytest.raises(FrogTerrainError):
        ExtractorConfig(**kwargs)


def test_same_samples_same_features_whatever_the_chunking():
    cfg = ExtractorConfig(legs=('rf', 'lf'), joints=('hip', 'knee'), window_s=0.4)
    rng = np.random.default_rng(0)
    force = np.where((np.arange(900) % 300) < 150, 0.0, 200.0) + rng.normal(0, 1, 900)

    def run():
        ex = StepWindowExtractor(cfg)
        return _feed(ex, 900, lambda i: float(force[i]))
    a, b = run(), run()
    assert len(a) == 2
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x.values, y.values)


def test_streaming_windows_equal_step_features_of_their_samples_bit_for_bit():
    # The extractor keeps its samples channel-major with forces already in volts, and compacts
    # its buffer as it goes; each window must still equal step_features of its own samples.
    cfg = ExtractorConfig(legs=('rf', 'lf'), joints=('hip', 'knee'), window_s=0.4,
                          touchdown_source='contact')
    rng = np.random.default_rng(5)
    n, period = 4000, 2_000_000  # 8 s at 500 Hz: several compactions of a 2.8 s buffer
    stamps = np.arange(n, dtype=np.int64) * period
    force = rng.normal(60.0, 40.0, (n, 2))  # some negative: the FSR reads 0 V
    position = rng.normal(0.0, 0.02, (n, 4))
    command = rng.normal(0.0, 0.02, (n, 4))
    current = rng.normal(1.0, 0.5, (n, 4))
    ex = StepWindowExtractor(cfg)
    touchdowns = {int(i): ('rf', 'lf')[k % 2] for k, i in enumerate(range(100, n - 300, 370))}
    results = []
    for i in range(n):
        if i in touchdowns:
            ex.add_touchdown(touchdowns[i], i, int(stamps[i]))
        results += ex.add_sample(int(stamps[i]), force[i], position[i], command[i], current[i])
    assert len(results) == len(touchdowns)
    for r in results:
        assert r.values is not None
        rows = (stamps >= r.touchdown_ns) & (stamps <= r.touchdown_ns + 400_000_000)
        expected = step_features(force[rows], np.degrees(command[rows] - position[rows]),
                                 current[rows], cfg.features)
        np.testing.assert_array_equal(r.values, expected)
