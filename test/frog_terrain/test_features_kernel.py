"""The batch path of the extractor is the per-sample path, bit for bit.

``StepWindowExtractor.add_samples`` and ``TouchdownDetector.update_many`` (vectorised) against
``add_sample`` / ``update`` of this code and of the reference copy of the code before the batch
path (``reference_features.py``): every result (float64 bit patterns, NaN included), every
refused row and the whole observable state (the buffer arrays in full, the open windows, the
step counts, the detector), over hand-made and random traces cut into batches at arbitrary
points.
"""

from pathlib import Path

import numpy as np
import pytest
from support.references import load_reference

from frog_terrain.features import (
    ExtractorConfig,
    FeatureConfig,
    StepWindowExtractor,
    TouchdownConfig,
    TouchdownDetector,
)
from frog_terrain.fsr import FsrCalibration

PERIOD = 2_000_000

# Radians of +-1e308 make infinite degrees (a refused row) in both paths, with numpy's warning.
pytestmark = pytest.mark.filterwarnings('ignore:overflow encountered:RuntimeWarning')


def _reference(name: str):
    """Return test/frog_terrain/<name>.py (the reference copy) as a module."""
    return load_reference(Path(__file__).with_name(f'{name}.py'))


REF = _reference('reference_features')


def _bits(x) -> list:
    return np.asarray(x, dtype=np.float64).view(np.int64).tolist()


def _result(r) -> tuple:
    return (r.leg, r.step_index, r.touchdown_ns, r.start_ns, r.end_ns, r.closed_ns,
            r.sample_count, None if r.values is None else _bits(r.values), r.drop_reason)


def _state(ex) -> tuple:
    det = ex._detector
    return (ex._stamps.tolist(), _bits(ex._data), ex._count, ex._last_ns, list(ex._pending),
            sorted(ex._seen), dict(ex._step_counts), ex.open_windows, ex.last_stamp_ns,
            None if det is None else (list(det._in_air), list(det._air_since_ns)))


def _ref_config(cfg: ExtractorConfig):
    """The same configuration for the reference module's classes."""
    fsr = cfg.features.fsr
    return REF.ExtractorConfig(
        legs=cfg.legs, joints=cfg.joints, window_s=cfg.window_s,
        sample_rate_hz=cfg.sample_rate_hz, min_sample_fraction=cfg.min_sample_fraction,
        touchdown_source=cfg.touchdown_source,
        features=REF.FeatureConfig(cfg.features.force_threshold_v,
                                   cfg.features.error_threshold_deg,
                                   REF.FsrCalibration(fsr.supply_v, fsr.half_force_n)),
        touchdown=REF.TouchdownConfig(cfg.touchdown.on_n, cfg.touchdown.off_n,
                                      cfg.touchdown.min_air_s))


def _forces(rng, n: int, n_legs: int) -> np.ndarray:
    """Walking feet: stance (~150 N) and swing (~5 N) of random lengths, bounces, exact edges."""
    force = np.empty((n, n_legs))
    for leg in range(n_legs):
        i = -int(rng.integers(0, 400))
        while i < n:
            stance, swing = int(rng.integers(50, 500)), int(rng.integers(20, 300))
            a, b = np.clip([i, i + stance], 0, n)
            force[a:b, leg] = rng.normal(150.0, 50.0, b - a)
            a, b = np.clip([i + stance, i + stance + swing], 0, n)
            force[a:b, leg] = np.abs(rng.normal(5.0, 6.0, b - a))
            i += stance + swing
    bounce = rng.random((n, n_legs)) < 0.01
    force[bounce] = rng.uniform(0.0, 60.0, int(bounce.sum()))
    edges = rng.random((n, n_legs)) < 0.005
    force[edges] = rng.choice([15.0, 40.0, np.nextafter(15.0, 0.0), np.nextafter(40.0, 0.0),
                               -0.0, 0.0, -3.0], int(edges.sum()))
    return force


def _trace(rng, n: int, cfg: ExtractorConfig, *, period: int = PERIOD, bad: float = 0.01,
           gaps: float = 0.001, back: float = 0.004) -> tuple:
    """Stamps (with gaps, repeats and steps back), forces, positions, commands, currents."""
    nl, nj = len(cfg.legs), len(cfg.joint_names)
    steps = np.full(n, period, dtype=np.int64)
    gap = rng.random(n) < gaps
    steps[gap] *= rng.integers(6, 12, int(gap.sum()))
    jitter = rng.random(n) < 0.02
    steps[jitter] = rng.integers(1, period, int(jitter.sum()))
    stamps = 1_000_000_000 + np.cumsum(steps)
    repeat = np.flatnonzero(rng.random(n) < back)
    stamps[repeat] = stamps[np.maximum(repeat - rng.integers(0, 4, len(repeat)), 0)]
    force = _forces(rng, n, nl)
    position = rng.normal(0.0, 0.02, (n, nj))
    command = position + rng.normal(0.0, 0.02, (n, nj))
    command[rng.random((n, nj)) < 0.01] = 0.0  # -0.0 - 0.0 and friends: signed zeros
    position[rng.random((n, nj)) < 0.01] = -0.0
    current = rng.normal(1.0, 0.5, (n, nj))
    for rows in np.array_split(np.flatnonzero(rng.random(n) < bad), 5):
        if not len(rows):
            continue
        kind = int(rng.integers(0, 5))
        if kind == 0:
            force[rows, int(rng.integers(0, nl))] = np.nan
        elif kind == 1:
            force[rows, int(rng.integers(0, nl))] = -np.inf  # reads 0 V, still refused
        elif kind == 2:
            current[rows, int(rng.integers(0, nj))] = np.inf
        elif kind == 3:  # finite radians, infinite degrees
            position[rows, 0], command[rows, 0] = -1e308, 1e308
        else:
            command[rows, int(rng.integers(0, nj))] = np.nan
    return stamps, force, position, command, current


def _cuts(rng, n: int, extra=()) -> list[int]:
    """Batch bounds: 0, random cut points (some repeated: empty batches), ``extra``, n."""
    cuts = rng.integers(0, n + 1, int(rng.integers(0, 12))).tolist()
    cuts += [c + 1 for c in cuts[:2]]  # one-row batches
    return sorted({0, n, *[min(c, n) for c in cuts], *extra})


def _run_reference(cfg, trace, touchdowns=None):
    """The reference per-sample run: results (row, result), refused rows, final state."""
    ex = REF.StepWindowExtractor(_ref_config(cfg))
    return _per_sample(ex, trace, touchdowns, REF.FrogTerrainError)


def _per_sample(ex, trace, touchdowns, error):
    results, refused, reasons = [], [], []
    for i in range(len(trace[0])):
        for leg, index, td in (touchdowns or {}).get(i, ()):
            reasons.append(ex.add_touchdown(leg, index, td))
        try:
            out = ex.add_sample(*(x[i] for x in trace))
        except error:
            refused.append(i)
            continue
        results += [(i, _result(r)) for r in out]
    return results, refused, reasons, _state(ex)


def _run_batches(cfg, trace, bounds, touchdowns=None):
    ex = StepWindowExtractor(cfg)
    results, refused, reasons = [], [], []
    for a, b in zip(bounds[:-1], bounds[1:], strict=True):
        for leg, index, td in (touchdowns or {}).get(a, ()):
            reasons.append(ex.add_touchdown(leg, index, td))
        out, bad = ex.add_samples(*(x[a:b] for x in trace))
        assert bad.dtype == np.int64
        results += [(a + row, _result(r)) for row, r in out]
        refused += (a + bad).tolist()
    return results, refused, reasons, _state(ex)


def _check(cfg, trace, rng, touchdowns=None):
    """Reference per sample == this code per sample == this code in batches (several cuts)."""
    from frog_terrain.errors import FrogTerrainError
    expected = _run_reference(cfg, trace, touchdowns)
    assert _per_sample(StepWindowExtractor(cfg), trace, touchdowns,
                       FrogTerrainError) == expected
    n = len(trace[0])
    whole = sorted({0, n, *(touchdowns or ())})  # contact touchdowns go between batches
    for bounds in (whole, _cuts(rng, n, touchdowns or ()), _cuts(rng, n, touchdowns or ())):
        assert _run_batches(cfg, trace, bounds, touchdowns) == expected
    return expected


CONFIGS = {
    'default': ExtractorConfig(),
    'two_legs_short_window': ExtractorConfig(legs=('rf', 'lf'), joints=('hip', 'knee'),
                                             window_s=0.4),
    'tiny_window_no_minimum': ExtractorConfig(window_s=0.05, min_sample_fraction=0.0),
    'every_sample_needed': ExtractorConfig(window_s=0.3, min_sample_fraction=1.0),
    # Nominal 50 Hz for 500 Hz samples: a buffer of 0.5 s that compacts by the quarter rule,
    # through open windows.
    'buffer_shorter_than_windows': ExtractorConfig(window_s=1.0, sample_rate_hz=50.0,
                                                   min_sample_fraction=0.0),
    'no_air_time': ExtractorConfig(legs=('a', 'b', 'c'), joints=('j',), window_s=0.2,
                                   touchdown=TouchdownConfig(on_n=20.0, off_n=19.5,
                                                             min_air_s=0.0)),
    'other_thresholds': ExtractorConfig(
        window_s=0.5, features=FeatureConfig(force_threshold_v=1.0, error_threshold_deg=0.5,
                                             fsr=FsrCalibration(4.7, 97.3)),
        touchdown=TouchdownConfig(on_n=60.0, off_n=10.0, min_air_s=0.1)),
}


@pytest.mark.parametrize('name', sorted(CONFIGS))
@pytest.mark.parametrize('seed', range(4))
def test_batches_equal_the_reference_on_random_walks(name, seed):
    cfg = CONFIGS[name]
    rng = np.random.default_rng(1000 * seed + sorted(CONFIGS).index(name))
    trace = _trace(rng, int(rng.integers(1500, 6000)), cfg)
    results, refused, _, _ = _check(cfg, trace, rng)
    assert refused  # NaN, inf, repeated and backward stamps all happen


def test_the_random_walks_reach_every_branch():
    # Published windows, incomplete ones and touchdowns in input gaps, in one trace.
    cfg = CONFIGS['default']
    rng = np.random.default_rng(2)
    results = _check(cfg, _trace(rng, 6000, cfg, gaps=0.02), rng)[0]
    assert {r[1][-1] for r in results} == {'', 'window_incomplete', 'touchdown_in_input_gap'}


def test_compactions_inside_one_batch_and_windows_across_batches():
    cfg = ExtractorConfig(legs=('rf', 'lf'), joints=('hip', 'knee'), window_s=0.4)
    rng = np.random.default_rng(7)
    n = 20_000  # 40 s: the 2.9 s buffer compacts about 20 times inside the one batch
    trace = _trace(rng, n, cfg, bad=0.0, gaps=0.0, back=0.0)
    ex = StepWindowExtractor(cfg)
    counts = []
    for a in range(0, n, 2500):
        ex.add_samples(*(x[a:a + 2500] for x in trace))
        counts.append(ex._count)
    assert max(counts) < 2500 and ex._capacity < 2500
    expected = _check(cfg, trace, rng)
    # Batches of 1 to 7 rows: every window spans many batches.
    bounds = list(range(0, n, 1 + int(rng.integers(0, 7))))
    assert _run_batches(cfg, trace, [*bounds, n]) == expected
    assert len(expected[0]) > 30


def test_touchdown_after_an_input_gap_inside_and_at_the_start_of_a_batch():
    cfg = ExtractorConfig(legs=('rf', 'lf'), joints=('hip', 'knee'), window_s=1.0)
    keep = [i for i in range(1000) if not 280 <= i < 310]  # rf lands at 300, in the gap
    n = len(keep)
    stamps = np.array(keep, dtype=np.int64) * PERIOD
    force = np.array([[0.0 if 50 <= i < 300 else 150.0, 150.0] for i in keep])
    zeros = np.zeros((n, 4))
    trace = (stamps, force, zeros, zeros, zeros)
    rng = np.random.default_rng(0)
    expected = _check(cfg, trace, rng)
    assert [r[1][-1] for r in expected[0]] == ['touchdown_in_input_gap']
    first = keep.index(310)
    for bounds in ([0, n], [0, first, n], [0, first + 1, n], [0, first - 1, n]):
        assert _run_batches(cfg, trace, bounds) == expected


def test_contact_touchdowns_between_batches():
    cfg = ExtractorConfig(legs=('rf', 'lf'), joints=('hip', 'knee'), window_s=0.5,
                          touchdown_source='contact')
    rng = np.random.default_rng(3)
    n = 6000
    trace = _trace(rng, n, cfg)
    stamps = trace[0]
    touchdowns: dict[int, list] = {}
    previous = None
    for k, i in enumerate(sorted(rng.choice(np.arange(1, n), 60, replace=False).tolist())):
        leg = ('rf', 'lf', 'xx')[k % 2 if k % 10 else 2]
        when = int(stamps[i]) + int(rng.choice([-2, -1, 0, 1, 3]) * PERIOD * 100)
        if k % 7 == 0:
            when = 0  # older than every buffered sample once the buffer compacted
        touchdown = previous if k % 5 == 4 else (leg, k, when)  # every 5th a duplicate
        touchdowns.setdefault(i, []).append(touchdown)
        previous = touchdown
    expected = _check(cfg, trace, rng, touchdowns)
    assert {'', 'unknown_leg', 'duplicate_touchdown', 'touchdown_too_old'} <= set(expected[2])
    assert {r[1][-1] for r in expected[0]} >= {''}


@pytest.mark.parametrize('variant', ['wrong_width', 'broadcast_width', 'one_d_force', 'lists',
                                     'float_stamps', 'int_values', 'huge_stamps'])
def test_other_inputs_take_add_sample_row_by_row(variant):
    cfg = ExtractorConfig(legs=('rf', 'lf'), joints=('hip', 'knee'), window_s=0.2)
    rng = np.random.default_rng(11)
    stamps, force, position, command, current = _trace(rng, 800, cfg)
    if variant == 'wrong_width':
        force = np.concatenate([force, force[:, :1]], axis=1)  # every row refused
    elif variant == 'broadcast_width':
        force = force[:, :1]  # add_sample broadcasts one force to every leg
    elif variant == 'one_d_force':
        force = force[:, 0]
    elif variant == 'lists':
        force, position = force.tolist(), position.tolist()
    elif variant == 'float_stamps':
        stamps = stamps.astype(np.float64)
    elif variant == 'int_values':
        force = np.nan_to_num(np.round(force), posinf=1e6, neginf=-1e6).astype(np.int64)
        current = np.round(current).astype(np.int32)
    else:
        stamps = stamps + 2 ** 62
    trace = (stamps, force, position, command, current)
    expected = _check(cfg, trace, rng)
    if variant == 'wrong_width':
        assert expected[1] == list(range(800)) and not expected[0]


def test_mismatched_row_counts_and_empty_batches():
    from frog_terrain.errors import FrogTerrainError
    ex = StepWindowExtractor(ExtractorConfig(legs=('rf',), joints=('hip',)))
    with pytest.raises(FrogTerrainError, match='same number of rows'):
        ex.add_samples(np.zeros(3, dtype=np.int64), np.zeros((2, 1)), np.zeros((3, 1)),
                       np.zeros((3, 1)), np.zeros((3, 1)))
    results, refused = ex.add_samples(np.zeros(0, dtype=np.int64), np.zeros((0, 1)),
                                      np.zeros((0, 1)), np.zeros((0, 1)), np.zeros((0, 1)))
    assert results == [] and refused.tolist() == [] and ex.last_stamp_ns is None
    one = [np.array([[1.0]])] * 4
    assert ex.add_samples(np.array([5]), *one)[1].tolist() == []
    assert ex.add_samples(np.array([5, 4, 6]), *[np.ones((3, 1))] * 4)[1].tolist() == [0, 1]
    assert ex.last_stamp_ns == 6


def _update_trace(rng, n, n_legs):
    force = _forces(rng, n, n_legs)
    force[rng.random((n, n_legs)) < 0.01] = np.nan  # neither air nor ground
    force[rng.random((n, n_legs)) < 0.002] = np.inf
    force[rng.random((n, n_legs)) < 0.002] = -np.inf
    stamps = np.cumsum(rng.choice([0, PERIOD, 3 * PERIOD, 200 * PERIOD], n,
                                  p=[0.02, 0.9, 0.06, 0.02])).astype(np.int64)
    return stamps, force


@pytest.mark.parametrize('seed', range(12))
def test_update_many_equals_update(seed):
    rng = np.random.default_rng(seed)
    n_legs = int(rng.integers(1, 6))
    cfg = [TouchdownConfig(), TouchdownConfig(on_n=40.0, off_n=15.0, min_air_s=0.0),
           TouchdownConfig(on_n=20.0, off_n=19.0, min_air_s=0.01)][seed % 3]
    n = int(rng.integers(1, 5000))
    stamps, force = _update_trace(rng, n, n_legs)
    ref = REF.TouchdownDetector(n_legs, REF.TouchdownConfig(cfg.on_n, cfg.off_n, cfg.min_air_s))
    expected = [(i, leg) for i in range(n) for leg in ref.update(int(stamps[i]), force[i])]
    for bounds in ([0, n], _cuts(rng, n), _cuts(rng, n)):
        det = TouchdownDetector(n_legs, cfg)
        got = []
        for a, b in zip(bounds[:-1], bounds[1:], strict=True):
            # Forces as the extractor passes them: a transposed channel-major array.
            rows, legs = det.update_many(stamps[a:b], np.ascontiguousarray(force[a:b].T).T)
            assert rows.dtype == legs.dtype == np.int64
            got += list(zip((a + rows).tolist(), legs.tolist(), strict=True))
        assert got == expected
        assert (det._in_air, det._air_since_ns) == (ref._in_air, ref._air_since_ns)
        live = TouchdownDetector(n_legs, cfg)
        assert [(i, leg) for i in range(n)
                for leg in live.update(int(stamps[i]), force[i])] == expected


def test_fsr_volts_into_an_array_are_the_volts_bit_for_bit():
    fsr = FsrCalibration(supply_v=4.7, half_force_n=97.3)
    forces = np.array([0.0, -0.0, -5.0, 1e-300, 3.3, 120.0, 179.99, 1e6, 1e300, np.inf,
                       -np.inf, np.nan])
    forces = np.concatenate([forces, np.random.default_rng(1).normal(80.0, 90.0, 200)])
    out = np.full(forces.shape, 7.0)
    assert fsr.volts(forces, out=out) is out
    assert _bits(out) == _bits(fsr.volts(forces))
    kept = forces.copy()
    fsr.volts(forces, out=np.empty_like(forces))
    assert _bits(kept) == _bits(forces)  # the forces are left alone
