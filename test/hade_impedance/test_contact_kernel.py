"""The numba contact kernel against the pure-Python reference (reference_contact.py), bit for bit.

Every trace runs through the reference detector and through the compiled one, per sample
(``step``) and in batches (``step_many``, whole and cut at arbitrary points), and every output
and every observable attribute is compared after each sample, floats by their bit patterns (so
that NaN compares too). Exceptions that the reference raises (overflowing squares, ints) must
be raised by the kernel on the same sample, leaving the same state.
"""

import copy
from dataclasses import replace
import math
from pathlib import Path
import pickle

import numpy as np
import pytest
from support.references import load_reference

from hade_impedance import contact
from hade_impedance.contact import (
    EV_WINDOW_FULL,
    HIST,
    I_LEN0,
    I_LEN1,
    I_WIN,
    ContactConfig,
    ContactDetector,
    contact_step,
)


def _sibling(name: str):
    """Return the reference module ``name`` beside this file."""
    return load_reference(Path(__file__).with_name(f'{name}.py'))


ref = _sibling('reference_contact')

DT = 0.0005
FLOATS = ('offset_n', 'threshold_n', 'touchdown_t', 'liftoff_t', 'peak_n', 'last_force_n',
          'transition_t', 'transition_force_n')
INTS = ('phase', 'step_index', 'touchdown_back', 'liftoff_back')
BOOLS = ('in_contact', 'offset_learned', 'liftoff_pending')
PROJECT_HADE = dict(initial_phase='contact', initial_load_n=98.1, init_duration_s=0.05,
                    threshold_sigma=5.0, min_threshold_n=2.0, hysteresis=0.5,
                    debounce_samples=3, settle_s=0.02, steady_window_s=0.05)
PROJECT_FROG = dict(initial_phase='auto', offset_known=True, initial_offset_n=0.0,
                    init_duration_s=0.05, threshold_sigma=5.0, min_threshold_n=10.0,
                    hysteresis=0.5, debounce_samples=3, settle_s=0.05, steady_window_s=0.1)
CONFIGS = {
    'default': {},
    'hade': PROJECT_HADE,
    'frog': PROJECT_FROG,
    'swing': dict(initial_phase='swing'),
    'swing_known': dict(initial_phase='swing', offset_known=True, initial_offset_n=1.5),
    'contact_known': dict(initial_phase='contact', initial_load_n=50.0, offset_known=True),
    'auto_offset': dict(initial_offset_n=-3.0, min_threshold_n=0.5, threshold_sigma=3.0),
    'debounce1': dict(debounce_samples=1, hysteresis=1.0, settle_s=0.0, lookback_s=0.0),
    'debounce_float': dict(debounce_samples=2.5, collide_drop=0.5, recover_fraction=0.9),
    'long_window': dict(initial_phase='contact', initial_load_n=20.0, steady_window_s=0.8,
                        steady_tol_n=0.05, colliding_max_s=0.01),
    'huge_lookback': dict(initial_phase='swing', lookback_s=1e300),
    'int_params': dict(initial_phase='contact', initial_load_n=40, min_threshold_n=3,
                       threshold_sigma=4, init_duration_s=0.01),
}


def _snapshot(det):
    """Return the observable state: float bit patterns, ints, state name.

    The kernel's attributes are Python floats, ints and bools. (Where a configuration is given
    ints, the reference's float attributes may hold those ints: the values are compared.)
    """
    floats = [getattr(det, name) for name in FLOATS]
    ints = [getattr(det, name) for name in INTS] + [int(getattr(det, name)) for name in BOOLS]
    if isinstance(det, ContactDetector):
        assert all(type(value) is float for value in floats)
        assert all(type(getattr(det, name)) is int for name in INTS)
        assert all(type(getattr(det, name)) is bool for name in BOOLS)
    return np.array(floats, dtype=np.float64).view(np.int64).tolist() + ints + [det.state]


def _hidden(det):
    """Return the reference detector's hidden state in the kernel's terms."""
    return dict(i=det._i, wn=det._wn, wmean=det._wmean, wm2=det._wm2, run=det._run,
                lzi=det._last_zero_i, init_n=det._init_n, init_sum=det._init_sum,
                lth=det._learned_threshold_n, hist=len(det._hist_t), win=len(det._win),
                below=len(det._below), rose=det._rose, min_force=det._min_force_n)


def _hidden_kernel(det):
    fs, ist, _ = det.kernel_state()
    c = contact
    w = int(ist[I_WIN])
    return dict(i=int(ist[c.I_SAMPLE]), wn=int(ist[c.I_WN]), wmean=float(fs[c.F_WMEAN]),
                wm2=float(fs[c.F_WM2]), run=int(ist[c.I_RUN]), lzi=int(ist[c.I_LAST_ZERO_I]),
                init_n=int(ist[c.I_INIT_N]), init_sum=float(fs[c.F_INIT_SUM]),
                lth=float(fs[c.F_LEARNED_THRESHOLD]), hist=int(ist[c.I_HIST_LEN]),
                win=int(ist[I_LEN0 + 2 * w]), below=int(ist[I_LEN0 + 2 * (1 - w)]),
                rose=bool(ist[c.I_ROSE]), min_force=float(fs[c.F_MIN_FORCE]))


def _bits_equal(a, b):
    return all(x == y or (isinstance(x, float) and np.float64(x).view(np.int64)
                          == np.float64(y).view(np.int64)) for x, y in zip(a, b, strict=True))


def _step(det, t, f):
    try:
        return det.step(t, f)
    except (OverflowError, ValueError) as error:
        return type(error).__name__


def _reference(kw, t, f):
    """Run the reference; return codes, per-sample snapshots, events, final detector."""
    det = ref.ContactDetector(ContactConfig(**kw))
    codes, snaps, events = [], [], []
    for ti, fi in zip(t.tolist(), f.tolist(), strict=True):
        ev = _step(det, ti, fi)
        codes.append(ev)
        snaps.append(_snapshot(det))
        if isinstance(ev, int) and ev > 0:
            e = det.event('leg')
            events.append((e.phase, e.step_index, e.t, e.touchdown_t, e.force_n, e.threshold_n))
    return codes, snaps, events, det


def _check_per_sample(kw, t, f, expected):
    codes, snaps, events, rdet = expected
    det = ContactDetector(ContactConfig(**kw))
    got_events = []
    for k, (ti, fi) in enumerate(zip(t.tolist(), f.tolist(), strict=True)):
        ev = _step(det, ti, fi)
        assert ev == codes[k], f'sample {k}: code {ev} != {codes[k]}'
        assert _snapshot(det) == snaps[k], f'sample {k}: state differs'
        if isinstance(ev, int) and ev > 0:
            e = det.event('leg')
            assert type(e.phase) is int and type(e.t) is float
            got_events.append((e.phase, e.step_index, e.t, e.touchdown_t, e.force_n,
                               e.threshold_n))
    assert len(got_events) == len(events)
    for a, b in zip(got_events, events, strict=True):
        assert _bits_equal(a, b)
    assert det.counts == rdet.counts
    assert _bits_equal(list(_hidden_kernel(det).values()), list(_hidden(rdet).values()))
    return det


def _check_batches(kw, t, f, expected, cuts):
    """step_many over the pieces between cuts == the reference per sample."""
    codes, snaps, events, rdet = expected
    raising = [k for k, c in enumerate(codes) if isinstance(c, str)]
    if raising:
        # The batch raises at the first sample where the reference raised, in its state.
        det = ContactDetector(ContactConfig(**kw))
        k = raising[0]
        with pytest.raises((OverflowError, ValueError)) as error:
            det.step_many(t, f)
        assert type(error.value).__name__ == codes[k]
        assert _snapshot(det) == snaps[k]
        return
    det = ContactDetector(ContactConfig(**kw))
    bounds = [0, *sorted(cuts), len(t)]
    all_codes, ev_rows, idx = [], [], []
    for a, b in zip(bounds[:-1], bounds[1:], strict=True):
        batch = det.step_many(t[a:b], f[a:b])
        assert batch.codes.dtype == np.int64 and batch.index.dtype == np.int64
        for name in ('phase', 'step_index'):
            assert getattr(batch, name).dtype == np.int64
        for name in ('t', 'touchdown_t', 'force_n', 'threshold_n'):
            assert getattr(batch, name).dtype == np.float64
        assert batch.codes.shape == (b - a,)
        all_codes += batch.codes.tolist()
        idx += (batch.index + a).tolist()
        ev_rows += list(zip(batch.phase.tolist(), batch.step_index.tolist(), batch.t.tolist(),
                            batch.touchdown_t.tolist(), batch.force_n.tolist(),
                            batch.threshold_n.tolist(), strict=True))
        if b > a:
            assert _snapshot(det) == snaps[b - 1], f'state after batch ending at {b} differs'
    assert all_codes == codes
    assert idx == [k for k, c in enumerate(codes) if c > 0]
    assert len(ev_rows) == len(events)
    for x, y in zip(ev_rows, events, strict=True):
        assert _bits_equal(x, y)
    assert det.counts == rdet.counts
    assert _bits_equal(list(_hidden_kernel(det).values()), list(_hidden(rdet).values()))


def _check(kw, t, f, seed=0, cuts=None):
    t = np.asarray(t, dtype=np.float64)
    f = np.asarray(f, dtype=np.float64)
    expected = _reference(kw, t, f)
    _check_per_sample(kw, t, f, expected)
    _check_batches(kw, t, f, expected, [])
    rng = np.random.default_rng(seed)
    if cuts is None:
        n = len(t)
        cuts = sorted(set(rng.integers(0, n + 1, size=min(6, n + 1)).tolist()) | {1})
        cuts = [c for c in cuts if 0 < c < n]
    _check_batches(kw, t, f, expected, cuts)
    return expected


# -- traces ------------------------------------------------------------------------------------
def _hops(offset=0.0, load=0.0, hops=3, air=300, contact=500, peak=80.0, noise=0.5, seed=0,
          start_contact=100):
    """Resting under load, then hops: air, half-sine contact (raw force, with an offset)."""
    rng = np.random.default_rng(seed)
    f = [load] * start_contact
    for h in range(hops):
        f += [0.0] * air
        p = peak * (1.0 + 0.3 * h)
        f += list(p * np.sin(np.pi * np.arange(contact) / contact)
                  + 0.2 * p * np.sin(5 * np.pi * np.arange(contact) / contact))
    f += [0.0] * air
    f = np.array(f) + offset + noise * rng.normal(size=len(f))
    return np.arange(len(f)) * DT + 1.0, f


@pytest.fixture(scope='module')
def box():
    """The simulated HADE box experiment: times and raw foot forces (15000 samples)."""
    from hade_impedance.simulator import simulate_experiment

    r = simulate_experiment('box', seed=1)
    return np.asarray(r.t, dtype=np.float64), np.asarray(r.force, dtype=np.float64)


@pytest.fixture(scope='module')
def hade_bag():
    """The foot force of the sample bag bags/hade_box (stamps in s, force.z in N)."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    path = Path(__file__).resolve().parents[2] / 'bags' / 'hade_box'
    t, f = [], []
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        conns = [c for c in reader.connections if c.topic == '/hade/foot_wrench']
        for conn, _, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            t.append(msg.header.stamp.sec + msg.header.stamp.nanosec / 1e9)
            f.append(msg.wrench.force.z)
    return np.array(t), np.array(f)


@pytest.mark.parametrize('config', sorted(CONFIGS))
@pytest.mark.parametrize('seed', [0, 1])
def test_hops(config, seed):
    kw = CONFIGS[config]
    load = float(kw.get('initial_load_n', 0.0))
    t, f = _hops(offset=-7.0 + 3.0 * seed, load=load, seed=seed, noise=0.3 + seed)
    _check(kw, t, f, seed)


@pytest.mark.parametrize('config', sorted(CONFIGS))
def test_random_walks(config):
    """Random forces that wander across every threshold, random steps of time."""
    kw = CONFIGS[config]
    rng = np.random.default_rng(sorted(CONFIGS).index(config))
    n = 3000
    level = np.repeat(rng.choice([0.0, 5.0, 30.0, 120.0, -20.0], size=n // 100), 100)
    f = level + np.cumsum(rng.normal(0.0, 0.5, n)) * 0.2 + rng.normal(0.0, 1.0, n)
    dt = rng.choice([DT, DT, DT, 2 * DT, 1e-6, 0.03], size=n)
    t = np.cumsum(dt)
    _check(kw, t, f, seed=3)


@pytest.mark.parametrize('config', ['default', 'hade', 'frog', 'swing'])
def test_bad_samples(config):
    """NaN, inf, repeated and backward stamps, -0.0 and huge times mixed into a trace."""
    kw = CONFIGS[config]
    t, f = _hops(load=float(kw.get('initial_load_n', 0.0)), hops=2, seed=5)
    t = t.copy()
    f = f.copy()
    f[[10, 400, 700, 1100]] = [math.nan, math.inf, -math.inf, math.nan]
    t[[20, 500, 900]] = [math.nan, math.inf, -math.inf]
    t[30] = t[29]              # repeated
    t[800] = t[790]            # backward
    t[801:803] = t[799]        # backward twice
    f[1200] = -0.0
    _check(kw, t, f, seed=4)


def test_huge_values_raise_where_python_raises():
    """Squares that overflow (OverflowError) in the steady test and the offset learning."""
    kw = dict(initial_phase='contact', initial_load_n=98.1)
    rng = np.random.default_rng(11)
    for case in range(6):
        f = [100.0] * 120 + [0.0] * 10
        scale = [1e300, 1e154, 1.4e154, 1e200, 1e308, 1.7e308][case]
        f += (scale * rng.choice([-1.0, 1.0, 0.5], size=400)).tolist()
        f += [0.0] * 200
        t = np.arange(len(f)) * DT
        codes = _check(kw, t, np.array(f), seed=case)[0]
        if case in (0, 3, 4, 5):
            assert 'OverflowError' in codes


def test_welford_with_huge_values():
    """In-air mean and variance updated with values that overflow (inf, -inf, NaN)."""
    for sign in (1.0, -1.0):
        f = [0.0] * 120 + (sign * np.array([1e308, -1e308, 1.7e308, -1.7e308] * 50)).tolist()
        t = np.arange(len(f)) * DT
        _check(dict(initial_phase='swing', min_threshold_n=1e300), t, np.array(f))
        _check(dict(initial_phase='swing', offset_known=True), t, np.array(f))


def test_negative_variance_raises_value_error_as_python():
    """A mean that overflows makes the in-air variance -inf: math.sqrt raises ValueError."""
    kw = dict(initial_phase='swing', offset_known=True, min_threshold_n=1.7e308,
              init_duration_s=0.001)
    f = np.array([0.0] * 3 + [-1.7e308, 1.7e308, 3.0, 1.7e308, -1.0, 0.0, 2.0] * 3)
    t = np.arange(len(f)) * DT
    codes = _check(kw, t, f)[0]
    assert 'ValueError' in codes


def test_windows_wrap_around_their_rings():
    """In-air force that drifts for longer than a ring: the windows slide past its end."""
    f = np.concatenate([np.full(120, 98.1), np.zeros(10), np.linspace(0.0, 60.0, 5000),
                        np.full(400, 60.0), 30.0 + 30.0 * np.cos(np.linspace(0, 80, 5000)),
                        np.full(400, 60.0), 120 * np.sin(np.pi * np.arange(600) / 600) + 60.0,
                        np.full(300, 60.0), np.linspace(60.0, -30.0, 4000), np.full(400, -30.0)])
    f = f + 0.02 * np.random.default_rng(6).normal(size=len(f))
    t = np.arange(len(f)) * DT
    _check(PROJECT_HADE, t, f, cuts=[1000, 2047, 2048, 7000, 7001, 15000])
    _check(dict(initial_phase='contact', initial_load_n=20.0, steady_window_s=0.3), t,
           f - 78.1 * (np.arange(len(f)) < 120))


def test_lookback_int_overflow():
    """int(lookback_s / dt) beyond int64 (Python: a big int), and inf (Python raises)."""
    t, f = _hops(hops=2, noise=0.0)
    _check(dict(initial_phase='swing', lookback_s=1e300), t, f)
    codes = _check(dict(initial_phase='swing', lookback_s=1.7e308), t, f)[0]
    assert 'OverflowError' in codes
    # Sample periods below 1e-9 s (the period used is at least 1e-9 s).
    tt = 1e-3 + np.arange(len(t)) * 1e-10
    _check(dict(initial_phase='swing', lookback_s=1e-8, init_duration_s=1e-9, settle_s=0.0,
                steady_window_s=1e-8, colliding_max_s=1e-8), tt, f)
    tt = np.cumsum(np.full(len(t), 1e-9))
    _check(dict(initial_phase='swing', lookback_s=1e300, init_duration_s=1e-7,
                settle_s=0.0, steady_window_s=1e-8, colliding_max_s=1e-7), tt, f)


def test_squares_that_pow_rounds_differently_from_x_times_x():
    """The steady test and the offset's variance use C pow like Python's ``** 2``."""
    rng = np.random.default_rng(2)
    xs = rng.uniform(-10, 10, 200000) * 10.0 ** rng.integers(-5, 6, 200000)
    py = np.array([x ** 2 for x in xs.tolist()])
    two = 2.0
    special = [math.nan, -math.nan, math.inf, -math.inf, 0.0, -0.0, 1.0, -1.0, 5e-324, -1e-160,
               1.3e154, 1.35e154, -1.4e154, 1e300]
    for x in special:
        try:
            want = x ** 2
        except OverflowError:
            want = -1.0        # the kernel's mark for the squares where Python raises
        assert np.float64(contact._square(x, two)).view(np.int64) == np.float64(want).view(
            np.int64), x
    got = np.array([contact._square.py_func(x, two) for x in xs[:2000].tolist()])
    assert np.array_equal(got.view(np.int64), py[:2000].view(np.int64))
    mism = np.nonzero(py != xs * xs)[0]
    assert len(mism) > 10       # the case exists on this libm
    compiled = np.array([contact._square(x, two) for x in xs[mism].tolist()])
    assert np.array_equal(compiled.view(np.int64), py[mism].view(np.int64))


def test_a_trace_where_pow_and_x_times_x_learn_different_thresholds():
    """A window whose variance differs in the last bit if squared as x * x (found by search)."""
    kw = dict(initial_phase='contact', initial_load_n=98.1, steady_window_s=0.0026,
              settle_s=0.0, steady_tol_n=100.0)
    f = np.array([98.1] * 100 + [0.0] * 4 + np.random.default_rng(554).normal(0, 20, 12).tolist()
                 + [0.0] * 50)
    t = np.arange(len(f)) * DT
    det = ref.ContactDetector(ContactConfig(**kw))
    times_itself = ref.ContactDetector(ContactConfig(**kw))
    square = ref.ContactDetector._learn_offset

    def learn_with_x_times_x():
        values = [v for _, v in times_itself._win]
        mean = sum(values) / len(values)
        square(times_itself)
        times_itself._wm2 = sum((v - mean) * (v - mean) for v in values)

    times_itself._learn_offset = learn_with_x_times_x
    for ti, fi in zip(t.tolist(), f.tolist(), strict=True):
        det.step(ti, fi)
        times_itself.step(ti, fi)
    assert det._wm2 != times_itself._wm2        # the trace tells the two apart
    _check(kw, t, f)


def test_hist_ring_and_long_traces():
    """More than HIST samples between touchdowns, a touchdown dated far back (lookback)."""
    n_air = HIST + 1500
    f = [0.0] * (n_air + 200)
    f += list(60.0 * np.sin(np.pi * np.arange(800) / 800))
    f += [0.0] * (3 * HIST)
    f += list(np.linspace(0.0, 30.0, 3000))        # a slow rise: dated back lookback_s
    f += [0.0] * 500
    rng = np.random.default_rng(8)
    f = np.array(f) + 0.01 * rng.normal(size=len(f))
    t = np.arange(len(f)) * DT
    _check(dict(initial_phase='swing', lookback_s=10.0), t, f)
    _check(dict(initial_phase='swing', lookback_s=0.3, min_threshold_n=20.0), t, f)
    _check(PROJECT_HADE, t, f + 98.1 * (np.arange(len(f)) < 200))
    # More than HIST samples between the last zero and the crossing: dated at the crossing.
    g = np.concatenate([np.zeros(300), np.linspace(0.1, 2.6, 8000), np.full(300, 40.0),
                        np.zeros(500)]) + 0.01 * rng.normal(size=9100)
    t = np.arange(len(g)) * DT
    kw = dict(initial_phase='swing', offset_known=True, threshold_sigma=0.5, lookback_s=10.0)
    codes, snaps, _, rdet = _check(kw, t, g)
    assert rdet.step_index >= 1


def test_window_growth_is_invisible():
    """A steady window longer than its capacity: grown by step and step_many alike."""
    kw = dict(initial_phase='contact', initial_load_n=20.0, steady_window_s=2.0, settle_s=0.0)
    f = np.concatenate([np.full(200, 20.0), np.zeros(6000)])
    f = f + 0.01 * np.random.default_rng(1).normal(size=len(f))
    t = np.arange(len(f)) * DT
    _check(kw, t, f, cuts=[150, 1200, 1201, 3000])
    det = ContactDetector(ContactConfig(**kw))
    det.step_many(t, f)
    assert det.kernel_state()[2].shape[2] >= 4096


def test_window_full_changes_nothing_and_resumes():
    """contact_step returns EV_WINDOW_FULL untouched; grow_windows and again gives step()."""
    kw = dict(initial_phase='contact', initial_load_n=20.0, steady_window_s=2.0, settle_s=0.0)
    f = np.concatenate([np.full(200, 20.0), np.zeros(3000)])
    t = np.arange(len(f)) * DT
    a = ContactDetector(ContactConfig(**kw))
    b = ContactDetector(ContactConfig(**kw))
    full = 0
    for ti, fi in zip(t.tolist(), f.tolist(), strict=True):
        fs, ist, win = b.kernel_state()
        before = (fs.copy(), ist.copy(), win.copy())
        ev = contact_step(fs, ist, win, ti, fi)
        if ev == EV_WINDOW_FULL:
            full += 1
            assert np.array_equal(before[0].view(np.int64), fs.view(np.int64))
            assert np.array_equal(before[1], ist) and np.array_equal(before[2], win)
            assert max(ist[I_LEN0], ist[I_LEN1]) == win.shape[2]
            b.grow_windows()
            ev = contact_step(*b.kernel_state(), ti, fi)
        assert ev == a.step(ti, fi)
        assert _snapshot(a) == _snapshot(b)
    assert full >= 1


@pytest.mark.parametrize('config', ['default', 'hade', 'frog'])
def test_box_experiment_and_restarts(box, config):
    """The simulated HADE box experiment, started at several points (mid-step restarts)."""
    t, f = box
    kw = CONFIGS[config]
    for start in (0, 700, 2500):
        _check(kw, t[start:start + 5000], f[start:start + 5000], seed=start)


def test_sample_bag(hade_bag):
    """The HADE sample bag's force, as recorded and with noise and an offset jump."""
    t, f = hade_bag
    assert len(t) > 8000
    rng = np.random.default_rng(3)
    for kw in (PROJECT_HADE, {}):
        _check(kw, t, f, seed=1)
        g = f + rng.normal(0.0, 2.0, len(f))
        g[:400] += 60.0
        _check(kw, t, g, seed=2)
        _check(kw, t[2000:], f[2000:], seed=3)      # started in the air
    # Long: the hop of the bag (in air, contact, in air) ten times over, with noise.
    hop = f[1800:9000]
    g = np.concatenate([f[:1800], np.tile(hop, 10)]) + rng.normal(0.0, 1.0, 1800 + 10 * len(hop))
    codes = _check(PROJECT_HADE, 1.0 + np.arange(len(g)) * DT, g, seed=5)[0]
    assert codes.count(contact.EV_TOUCHDOWN) >= 10


def test_started_in_air_and_relearned_offset():
    """The two recoveries of a detector started mid-step (counts and their branches)."""
    # Told 'contact' but in the air: a landing, back to the lowest reading, steady.
    f = [0.0] * 300 + list(70 * np.sin(np.pi * np.arange(400) / 400)) + [0.0] * 600
    f += list(70 * np.sin(np.pi * np.arange(400) / 400)) + [0.0] * 400
    rng = np.random.default_rng(4)
    f = np.array(f) + 0.05 * rng.normal(size=len(f))
    t = np.arange(len(f)) * DT
    codes, _, _, rdet = _check(PROJECT_HADE, t, f)
    assert rdet.counts['started_in_air'] == 1
    # Started mid-stance under part of the load: a partial unloading taken for the lift-off,
    # the offset learned on the ground (65 N), then relearned in the air (0 N).
    g = np.concatenate([np.full(300, 80.0), np.full(400, 65.0), np.full(600, 0.0),
                        60 * np.sin(np.pi * np.arange(400) / 400),
                        np.zeros(400)]) + 0.05 * rng.normal(size=2100)
    t = np.arange(len(g)) * DT
    codes, _, _, rdet = _check(dict(initial_phase='contact', initial_load_n=20.0), t, g)
    assert rdet.counts['offset_relearned'] >= 1


def test_random_configs():
    """Random valid configurations over random hop traces."""
    rng = np.random.default_rng(21)
    for case in range(12):
        kw = dict(
            initial_phase=str(rng.choice(['auto', 'contact', 'swing'])),
            initial_load_n=float(rng.uniform(5.0, 120.0)),
            initial_offset_n=float(rng.normal(0, 5)),
            offset_known=bool(rng.random() < 0.3),
            init_duration_s=float(rng.uniform(0.001, 0.1)),
            threshold_sigma=float(rng.uniform(1.0, 8.0)),
            min_threshold_n=float(rng.uniform(0.5, 4.0)),
            hysteresis=float(rng.uniform(0.1, 1.0)),
            debounce_samples=int(rng.integers(1, 6)),
            settle_s=float(rng.uniform(0.0, 0.05)),
            steady_window_s=float(rng.uniform(0.005, 0.1)),
            steady_tol_n=float(rng.uniform(0.05, 1.0)),
            initial_liftoff_fraction=float(rng.uniform(0.1, 0.9)),
            lookback_s=float(rng.uniform(0.0, 0.1)),
            colliding_max_s=float(rng.uniform(0.005, 0.3)),
            collide_drop=float(rng.uniform(0.01, 0.5)),
            recover_fraction=float(rng.uniform(0.1, 0.8)))
        if kw['initial_phase'] == 'contact':
            kw['initial_load_n'] = max(kw['initial_load_n'], kw['min_threshold_n'] + 1.0)
        load = kw['initial_load_n'] if rng.random() < 0.7 else 0.0
        t, f = _hops(offset=float(rng.normal(0, 10)), load=load, hops=2,
                     noise=float(rng.uniform(0.0, 3.0)), seed=case,
                     peak=float(rng.uniform(5.0, 150.0)))
        _check(kw, t, f, seed=case)


def test_public_api():
    det = ContactDetector(ContactConfig(**PROJECT_HADE))
    r = ref.ContactDetector(ContactConfig(**PROJECT_HADE))
    assert _snapshot(det) == _snapshot(r)
    assert det.counts == r.counts == {}
    assert det.config == ContactConfig(**PROJECT_HADE)
    det.offset_n = 1.25           # attributes stay writable
    det.state = contact.IDLE
    det.liftoff_pending = True
    assert det.offset_n == 1.25 and det.state == 'idle' and det.liftoff_pending is True
    fs, ist, win = det.kernel_state()
    assert fs is det.kernel_state()[0] and ist.dtype == np.int64 and win.ndim == 3
    with pytest.raises(TypeError):
        det.step('a', 1.0)
    with pytest.raises(ValueError):
        det.step_many(np.zeros(3), np.zeros(4))
    batch = det.step_many([], [])
    assert batch.codes.shape == (0,) and batch.index.shape == (0,)
    assert replace(ContactConfig(), min_threshold_n=3.0).min_threshold_n == 3.0


def test_copies_and_pickles_continue_alike():
    t, f = _hops(load=98.1, hops=2, seed=9)
    det = ContactDetector(ContactConfig(**PROJECT_HADE))
    det.step_many(t[:900], f[:900])
    twins = [copy.deepcopy(det), pickle.loads(pickle.dumps(det))]
    assert twins[0].kernel_state()[0] is not det.kernel_state()[0]
    want = det.step_many(t[900:], f[900:])
    for twin in twins:
        got = twin.step_many(t[900:], f[900:])
        for a, b in zip(got, want, strict=True):
            assert np.array_equal(a.view(np.int64), b.view(np.int64))
        assert _snapshot(twin) == _snapshot(det)
