"""The compiled identification pipeline against the pure-Python reference, bit for bit.

``reference_identification.py`` (on ``reference_contact.py`` and ``reference_rls.py``) is the
LegIdentifier as it was before the numba port. Every stream runs through it sample by sample
and through the compiled identifier, per sample (``push``), whole (``push_many``) and cut into
batches at arbitrary points (random, at touchdowns, inside lift-off runs being confirmed),
batches and single pushes mixed. Compared: every code, every estimate (all fields, floats by
bit pattern, the StepTrace arrays, the field order), the order of the estimates, the counters
(with their order), the detector's and the RLS's observable state and the identifier's hidden
state, and ``finish``. Streams: the HADE sample bag, the simulated experiments on the four
grounds (also started mid-experiment), spring-damper recordings with the rate given or not,
hand-made contacts with NaN, inf, stamps repeated or going back, input gaps (one at the
touchdown), a touchdown at the first samples, contacts longer than the touchdown ring and than
the first point arrays; every configuration variant (model forms, U-D and covariance, mean and
decimate, warm start, traces, provisional estimates, no re-referencing, max_points, the
rejection reasons, debounce, long steady windows that grow the detector's windows).
"""

import copy
from dataclasses import fields, replace
import math
from pathlib import Path
import pickle

import numpy as np
import pytest
from support.references import load_reference

from hade_impedance import identification as idn
from hade_impedance.contact import ContactConfig
from hade_impedance.identification import IdentificationConfig, LegIdentifier


def _sibling(name: str):
    """Return the reference module ``name`` beside this file."""
    return load_reference(Path(__file__).with_name(f'{name}.py'))


ref = _sibling('reference_identification')

DT = 0.0005
PROJECT_CONTACT = ContactConfig(initial_phase='contact', initial_load_n=98.1)
CONFIGS = {
    'default': {},
    'project': dict(emit_provisional=True, contact=PROJECT_CONTACT),
    'force_covariance': dict(model_form='force', algorithm='covariance', emit_provisional=True,
                             keep_trace=True),
    'velocity_decimate': dict(model_form='velocity', resample='decimate',
                              emit_provisional=True),
    'displacement_covariance_decimate': dict(algorithm='covariance', resample='decimate',
                                             emit_provisional=True, keep_trace=True),
    'warm_start': dict(warm_start=True, keep_trace=True, emit_provisional=True,
                       contact=PROJECT_CONTACT),
    'fast_rate': dict(rate_hz=5000.0, emit_provisional=True, forgetting_factor=0.98),
    'slow_rate': dict(rate_hz=37.0, emit_provisional=True, convergence_band=0.3),
    'no_rereference': dict(rereference=False, emit_provisional=True, keep_trace=True),
    'max_points': dict(max_points=10, emit_provisional=True, keep_trace=True),
    'strict': dict(min_samples=50, min_contact_s=0.3, convergence_min_points=20,
                   convergence_hold_s=0.0, max_gap_factor=1.5, max_gap_share=0.0,
                   emit_provisional=True),
    'lenient': dict(forgetting_factor=1.0, initial_variance=1e3, convergence_band=0.5,
                    convergence_hold_s=0.2, min_samples=2, min_contact_s=0.0,
                    max_gap_share=1.0, emit_provisional=True),
    'debounce1': dict(emit_provisional=True,
                      contact=ContactConfig(debounce_samples=1, hysteresis=1.0, settle_s=0.0)),
    'debounce6': dict(emit_provisional=True, contact=ContactConfig(debounce_samples=6)),
    'long_window': dict(emit_provisional=True,
                        contact=ContactConfig(initial_phase='swing', steady_window_s=0.8,
                                              steady_tol_n=2.0)),
}


# -- comparison helpers ---------------------------------------------------------------------------
def _bits(x):
    return np.asarray(x, dtype=np.float64).reshape(-1).view(np.int64).tolist()


def _value(v):
    if isinstance(v, float):
        return ('float', _bits(v))
    if isinstance(v, np.ndarray):
        return ('array', v.shape, v.dtype.str, v.flags['C_CONTIGUOUS'], _bits(v))
    if isinstance(v, tuple):
        return ('tuple', [_value(x) for x in v])
    if v is None or isinstance(v, (bool, int, str)):
        return (type(v).__name__, v)
    if hasattr(v, '__dataclass_fields__'):     # StepTrace
        return ('trace', [(f.name, _value(getattr(v, f.name))) for f in fields(v)])
    raise AssertionError(f'unexpected value {v!r}')


def _estimate(e):
    """An Estimate as comparable data: every field, its type and bits, in __dict__ order."""
    return [(name, _value(value)) for name, value in vars(e).items()]


def _emissions(items):
    return [(i, _estimate(e), r) for i, e, r in items]


def _hidden(ident, is_ref):
    """The identifier's hidden state that decides the samples to come."""
    if is_ref:
        out = {'dt_nominal': _bits(ident._dt_nominal), 't_prev': _bits(ident._t_prev),
               'active': ident._active,
               'last_theta': None if ident._last_theta is None else _bits(ident._last_theta),
               'pending': len(ident._pending),
               'buffer': [_bits(s) for s in list(ident._buffer)[-40:]]}
        if hasattr(ident, '_t0'):
            b = ident._bin
            out.update(
                d_ref=_bits(ident._d_ref), t0=_bits(ident._t0), bin_end=_bits(ident._bin_end),
                bin=(b[0], _bits(b[1:])), n_points=ident._n_points,
                prev=None if ident._prev is None else _bits(ident._prev),
                sums=_bits([ident._sum_e2, ident._sum_y2, ident._t_last, ident._gap_s]),
                gap_at_touchdown=bool(ident._gap_at_touchdown), t_hist=_bits(ident._t))
        return out
    fs, ist, smp = ident._fs, ident._ist, ident._smp
    out = {'dt_nominal': _bits(fs[idn.F_DT_NOMINAL]), 't_prev': _bits(fs[idn.F_T_PREV]),
           'active': bool(ist[idn.I_ACTIVE]),
           'last_theta': (_bits(fs[[idn.F_LAST_TH1, idn.F_LAST_TH2]])
                          if ist[idn.I_HAS_LAST_THETA] else None),
           'pending': int(ist[idn.I_PENDING])}
    head, length = int(ist[idn.I_RING_HEAD]), int(ist[idn.I_RING_LEN])
    rows = [(head + j) % idn.RING for j in range(max(0, length - 40), length)]
    out['buffer'] = [_bits(smp[r]) for r in rows]
    n = int(ist[idn.I_N_POINTS])
    out.update(
        d_ref=_bits(fs[idn.F_D_REF]), t0=_bits(fs[idn.F_T0]), bin_end=_bits(fs[idn.F_BIN_END]),
        bin=(int(ist[idn.I_BIN_N]),
             _bits(fs[[idn.F_BIN_T, idn.F_BIN_F, idn.F_BIN_D, idn.F_BIN_V]])),
        n_points=n,
        prev=(_bits(fs[[idn.F_PREV_T, idn.F_PREV_F, idn.F_PREV_D, idn.F_PREV_V]])
              if ist[idn.I_HAS_PREV] else None),
        sums=_bits(fs[[idn.F_SUM_E2, idn.F_SUM_Y2, idn.F_T_LAST, idn.F_GAP_S]]),
        gap_at_touchdown=bool(ist[idn.I_GAP_AT_TOUCHDOWN]),
        t_hist=_bits(ident._pts[:n, 0]))
    return out


def _state(ident, is_ref):
    det, rls = ident.detector, ident.rls
    state = {
        'counts': list(ident.counts.items()), 'rls_counts': list(ident.rls_counts.items()),
        'in_contact': ident.in_contact,
        'detector': [(name, _value(getattr(det, name))) for name in (
            'state', 'phase', 'in_contact', 'offset_n', 'threshold_n', 'offset_learned',
            'step_index', 'touchdown_t', 'liftoff_t', 'touchdown_back', 'liftoff_back',
            'liftoff_pending', 'peak_n', 'last_force_n')],
        'detector_counts': list(det.counts.items()),
        'rls': (_bits(rls.theta), list(rls.counts.items()), rls.updates,
                _bits([rls.sum_sq_residual, rls.effective_n]), _bits(rls.covariance())),
        'hidden': _hidden(ident, is_ref),
    }
    return state


def _comparable(new_state, ref_state):
    """Drop the contact attributes of the new state where the reference has none yet."""
    if 't0' not in ref_state['hidden']:
        for key in list(new_state['hidden']):
            if key not in ref_state['hidden']:
                del new_state['hidden'][key]
    return new_state


def _ref_config(config):
    """The reference's own config objects with the same values."""
    c = config.contact
    contact = ref.ContactConfig(**{f.name: getattr(c, f.name) for f in fields(c)})
    values = {f.name: getattr(config, f.name) for f in fields(config)}
    values['contact'] = contact
    return ref.IdentificationConfig(**values)


def _push_ref(r, t, f, d, v, i):
    if v is None:
        return r.push(float(t[i]), float(f[i]), float(d[i]))
    return r.push(float(t[i]), float(f[i]), float(d[i]), float(v[i]))


def _reference(config, t, f, d, v):
    """Run the reference per sample; return it, the codes and the emissions."""
    r = ref.LegIdentifier(_ref_config(config), leg='hade')
    codes, emissions = [], []
    for i in range(len(t)):
        codes.append(_push_ref(r, t, f, d, v, i))
        emissions += [(i, e, False) for e in r.provisional]
        emissions += [(i, e, True) for e in r.results]
        r.provisional.clear()
        r.results.clear()
    return r, codes, _emissions(emissions)


def _finish_of(ident, is_ref, reference=None):
    """finish(): what it returns, the lists, the state (comparable with ``reference``'s)."""
    est = ident.finish()
    lists = (_emissions([(0, e, False) for e in ident.provisional]),
             _emissions([(0, e, True) for e in ident.results]))
    state = _state(ident, is_ref)
    if reference is not None:
        state = _comparable(state, reference[2])
    return (None if est is None else _estimate(est)), lists, state


def _check(config, t, f, d, v=None, cuts=(), seed=0, per_sample=True):
    """Compare the compiled identifier with the reference on one stream, every way."""
    t, f, d = (np.asarray(x, dtype=np.float64) for x in (t, f, d))
    if v is not None:
        v = np.asarray(v, dtype=np.float64)
    n = len(t)
    r, codes, expected = _reference(config, t, f, d, v)
    ref_state = _state(r, True)
    ref_finish = _finish_of(copy.deepcopy(r), True)

    # Per sample, compared after every sample (the state every 50 samples and at events).
    if per_sample:
        r2 = ref.LegIdentifier(_ref_config(config), leg='hade')
        new = LegIdentifier(config, leg='hade')
        got = []
        for i in range(n):
            a = (new.push(float(t[i]), float(f[i]), float(d[i])) if v is None
                 else new.push(float(t[i]), float(f[i]), float(d[i]), float(v[i])))
            b = _push_ref(r2, t, f, d, v, i)
            assert a == b == codes[i], (i, a, b)
            got += [(i, e, False) for e in new.provisional] + [(i, e, True) for e in new.results]
            new.provisional.clear()
            new.results.clear()
            r2.provisional.clear()
            r2.results.clear()
            if i % 50 == 0 or a not in (0, 1):
                assert _comparable(_state(new, False), _state(r2, True)) == _state(r2, True), i
        assert _emissions(got) == expected
        assert _comparable(_state(new, False), ref_state) == ref_state
        assert _finish_of(new, False, ref_finish) == ref_finish

    # Whole, then cut into batches (single pushes in between), then a last finish.
    rng = np.random.default_rng(seed)
    cut_sets = [[]]
    random_cuts = sorted(set(rng.integers(1, max(n, 2), size=min(8, n)).tolist()))
    cut_sets.append([c for c in random_cuts if 0 < c < n])
    cut_sets.append(sorted(c for c in set(cuts) if 0 < c < n))
    for cut in cut_sets:
        new = LegIdentifier(config, leg='hade')
        got_codes, got = [], []
        bounds = [0, *cut, n]
        for k, (lo, hi) in enumerate(zip(bounds[:-1], bounds[1:], strict=True)):
            if k % 3 == 2 and hi - lo >= 1:     # a single push at the start of some batches
                code = (new.push(float(t[lo]), float(f[lo]), float(d[lo])) if v is None
                        else new.push(float(t[lo]), float(f[lo]), float(d[lo]), float(v[lo])))
                got_codes.append(code)
                got += [(lo, e, False) for e in new.provisional]
                got += [(lo, e, True) for e in new.results]
                new.provisional.clear()
                new.results.clear()
                lo += 1
            batch = new.push_many(t[lo:hi], f[lo:hi], d[lo:hi],
                                  None if v is None else v[lo:hi])
            assert batch.codes.dtype == np.int64 and batch.codes.shape == (hi - lo,)
            assert new.provisional == [] and new.results == []
            got_codes += batch.codes.tolist()
            got += [(lo + i, e, is_result) for i, e, is_result in batch.emissions]
        assert got_codes == codes
        assert _emissions(got) == expected
        assert _comparable(_state(new, False), ref_state) == ref_state
        assert _finish_of(new, False, ref_finish) == ref_finish
    return r, codes, expected


def _reasons(expected):
    return [dict(e)['reason'][1] for _, e, is_result in expected if is_result]


def _liftoff_pending_cuts(config, t, f, d):
    """Sample indexes inside lift-off runs being confirmed, and around touchdowns."""
    r = ref.LegIdentifier(_ref_config(config))
    out = []
    for i in range(len(t)):
        ev = r.push(float(t[i]), float(f[i]), float(d[i]))
        if r.detector.liftoff_pending or ev in (2, 3):
            out += [i, i + 1]
    return out[:40:3] + out[-12:]


# -- streams --------------------------------------------------------------------------------------
def _hops(k=3000.0, b=30.0, hops=3, air=400, contact=600, amp=0.02, noise=0.3, offset=5.0,
          start_load=0.0, start=200, seed=0, d_offset=0.01):
    """Air and spring-damper contacts: times, raw forces (with an offset), d (with a zero)."""
    rng = np.random.default_rng(seed)
    f, d = [start_load] * start, [0.0] * start
    for h in range(hops):
        f += [0.0] * air
        d += [0.0] * air
        tau = np.arange(contact) * DT
        w = math.pi / (contact * DT)
        delta = amp * (1 + 0.2 * h) * (np.sin(w * tau) + 0.1 * np.sin(5 * w * tau))
        rate = amp * (1 + 0.2 * h) * w * (np.cos(w * tau) + 0.5 * np.cos(5 * w * tau))
        f += list(np.maximum(k * (1 + 0.3 * h) * delta + b * rate, 0.0))
        d += list(delta)
    f += [0.0] * air
    d += [0.0] * air
    f = np.array(f) + offset + noise * rng.normal(size=len(f))
    d = np.array(d) + d_offset + 1e-5 * rng.normal(size=len(d))
    return 1.0 + np.arange(len(f)) * DT, f, d


def _long_contact(samples=12000, k=4000.0, b=40.0, seed=0):
    """Air, one long contact (a fast touchdown, then a wobbling stance), air."""
    rng = np.random.default_rng(seed)
    tau = np.arange(samples) * DT
    rise = 1.0 - np.exp(-tau / 0.01)
    delta = 0.02 * rise * (1.0 + 0.2 * np.sin(2 * np.pi * 3.0 * tau))
    rate = np.gradient(delta, DT)
    f = np.r_[np.zeros(600), np.maximum(k * delta + b * rate, 0.0), np.zeros(400)]
    d = np.r_[np.zeros(600), delta, np.zeros(400)] + 0.003
    f = f + 0.2 * rng.normal(size=len(f))
    return 1.0 + np.arange(len(f)) * DT, f, d


@pytest.fixture(scope='module')
def experiments():
    """The simulated HADE experiments (the leg's protocol) on the four grounds."""
    from hade_impedance.simulator import simulate_experiment

    out = {}
    for seed, ground in enumerate(('box', 'rigid', 'rocks', 'sand')):
        sim = simulate_experiment(ground, seed=seed)
        out[ground] = (np.asarray(sim.t, dtype=np.float64),
                       np.asarray(sim.force, dtype=np.float64),
                       np.asarray(sim.delta_measured(), dtype=np.float64))
    return out


@pytest.fixture(scope='module')
def hade_bag():
    """The joined samples of bags/hade_box: stamps s, force.z N, d from the graph's gains."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    path = Path(__file__).resolve().parents[2] / 'bags' / 'hade_box'
    force, disp = {}, {}
    gains = {'hade_rail': -1.0, 'hade_hip': 0.5, 'hade_knee': 0.5}   # config/graph.yaml
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        conns = [c for c in reader.connections if c.topic in ('/hade/foot_wrench',
                                                              '/joint_states')]
        for conn, _, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            if conn.topic == '/joint_states':
                pos = dict(zip(msg.name, msg.position, strict=True))
                disp[ns] = sum(g * pos[j] for j, g in gains.items())
            else:
                force[ns] = msg.wrench.force.z
    rows = np.array([(ns / 1e9, force[ns], disp[ns]) for ns in sorted(force) if ns in disp])
    return rows[:, 0].copy(), rows[:, 1].copy(), rows[:, 2].copy()


# -- tests ----------------------------------------------------------------------------------------
def test_sample_bag(hade_bag):
    t, f, d = hade_bag
    assert len(t) > 8000
    config = IdentificationConfig(**CONFIGS['project'])
    cuts = _liftoff_pending_cuts(config, t, f, d)
    _, codes, expected = _check(config, t, f, d, cuts=cuts, seed=1)
    assert codes.count(2) >= 1 and sum(r for _, _, r in expected) >= 1
    assert len(expected) > 300


@pytest.mark.parametrize('name', sorted(CONFIGS))
def test_configurations_on_hops(name):
    config = IdentificationConfig(**CONFIGS[name])
    load = config.contact.initial_load_n if config.contact.initial_phase == 'contact' else 0.0
    t, f, d = _hops(start_load=load, seed=len(name))
    cuts = _liftoff_pending_cuts(config, t, f, d)
    r, codes, expected = _check(config, t, f, d, cuts=cuts, seed=len(name))
    assert codes.count(2) >= 2, codes.count(2)


@pytest.mark.parametrize('name', ['project', 'force_covariance', 'velocity_decimate',
                                  'warm_start', 'no_rereference', 'strict'])
def test_simulated_experiments(experiments, name):
    base = CONFIGS[name]
    contact = base.get('contact', PROJECT_CONTACT)
    config = IdentificationConfig(**{**base, 'contact': replace(
        contact, initial_phase='contact', initial_load_n=PROJECT_CONTACT.initial_load_n)})
    for ground, (t, f, d) in experiments.items():
        _check(config, t, f, d, seed=len(ground), per_sample=ground == 'box')
    # Started mid-experiment (a node restarted): whatever the detector makes of it.
    t, f, d = experiments['sand']
    _check(config, t[3100:9000], f[3100:9000], d[3100:9000], seed=5, per_sample=False)


@pytest.mark.parametrize('form', ['displacement', 'force', 'velocity'])
@pytest.mark.parametrize('algorithm', ['ud', 'covariance'])
def test_spring_damper_with_and_without_the_rate(recording, form, algorithm):
    t, f, d, v = recording(noise_n=0.5, steps=3)
    config = IdentificationConfig(model_form=form, algorithm=algorithm, emit_provisional=True,
                                  keep_trace=True)
    _check(config, t, f, d, v, seed=3)
    _check(replace(config, resample='decimate'), t, f, d, seed=4, per_sample=False)
    # A rate with NaN here and there: estimated at those points.
    v2 = v.copy()
    v2[::37] = math.nan
    _check(config, t, f, d, v2, seed=5, per_sample=False)


def test_bad_samples():
    """NaN and inf in every input, stamps repeated and going back, inside and outside contacts."""
    config = IdentificationConfig(**CONFIGS['project'])
    t, f, d = _hops(start_load=98.1, seed=7)
    v = np.full(len(t), math.nan)
    rng = np.random.default_rng(7)
    for i in rng.choice(np.arange(10, len(t)), size=120, replace=False):
        what = int(rng.integers(7))
        if what == 0:
            f[i] = math.nan
        elif what == 1:
            d[i] = math.inf
        elif what == 2:
            t[i] = t[i - 1]                # repeated stamp
        elif what == 3:
            t[i] = t[i - 5]                # going back
        elif what == 4:
            v[i] = math.inf                # a non-finite rate refuses the sample
        elif what == 5:
            t[i] = math.nan
        else:
            v[i] = 0.1                     # a measured rate
    r, codes, _ = _check(config, t, f, d, v, seed=7)
    assert -1 in codes and -2 in codes
    assert r.counts['non_finite'] and r.counts['stamp_not_increasing']


def test_input_gaps():
    """Lost samples: a gap at a touchdown, gaps inside contacts, a gap between contacts."""
    config = IdentificationConfig(**CONFIGS['project'])
    t, f, d = _hops(start_load=98.1, seed=8, hops=4)
    r = ref.LegIdentifier(_ref_config(config))
    touchdowns = [i for i in range(len(t)) if r.push(t[i], f[i], d[i]) == 2]
    keep = np.ones(len(t), dtype=bool)
    keep[touchdowns[0] - 6:touchdowns[0]] = False              # at the touchdown
    keep[touchdowns[1] + 100:touchdowns[1] + 140] = False      # inside a contact
    keep[touchdowns[2] + 50:touchdowns[2] + 58] = False        # a short one
    keep[touchdowns[2] - 300:touchdowns[2] - 250] = False      # in the air
    r, codes, expected = _check(config, t[keep], f[keep], d[keep], seed=8)
    assert r.counts['input_gap'] >= 3
    assert any('gap' in reason for reason in _reasons(expected)), _reasons(expected)


def test_touchdown_at_the_first_samples():
    """Offset known, swing: the force is above the threshold from the start."""
    contact = ContactConfig(initial_phase='swing', offset_known=True, init_duration_s=0.001,
                            debounce_samples=1)
    config = IdentificationConfig(emit_provisional=True, keep_trace=True, contact=contact)
    t, f, d = _hops(start=0, air=0, hops=2, offset=0.0, noise=0.0, seed=9)
    f[:3] = 50.0
    _, codes, _ = _check(config, t, f, d, cuts=[1, 2, 3, 4, 5], seed=9)
    assert 2 in codes[:10]
    # No re-reference, delta <= 0 at the start of the contact.
    config = replace(config, rereference=False)
    d2 = d - 0.005
    _check(config, t, f, d2, cuts=[1, 2, 3], seed=10)


def test_long_contacts_grow_the_point_arrays():
    """Contacts with more points than the ring and than the first point arrays (traces kept)."""
    for extra in (dict(rate_hz=5000.0), dict(rate_hz=5000.0, resample='decimate'),
                  dict(rate_hz=5000.0, max_points=6000)):
        config = IdentificationConfig(keep_trace=True, emit_provisional=True,
                                      forgetting_factor=0.999, **extra)
        t, f, d = _long_contact(seed=11)
        _, codes, expected = _check(config, t, f, d, cuts=[5000, 9000, 12000], seed=11,
                                    per_sample=extra.get('resample') == 'decimate')
        results = [e for _, e, is_result in expected if is_result]
        assert results


def test_rejection_reasons():
    config = IdentificationConfig(min_samples=20, min_contact_s=0.25, emit_provisional=True)
    t, f, d = _hops(contact=300, hops=2, seed=12)      # too short
    _, _, expected = _check(config, t, f, d, seed=12, per_sample=False)
    assert any('too short' in reason for reason in _reasons(expected))
    t, f, d = _hops(contact=2000, hops=1, offset=0.0, seed=13)
    _, _, expected = _check(IdentificationConfig(emit_provisional=True), t, f, -d, seed=13,
                            per_sample=False)                   # k < 0
    assert any('non-physical' in reason for reason in _reasons(expected))
    # Data ending mid-contact: finish() rejects it (compared in _check).
    t, f, d = _hops(hops=1, air=300, offset=0.0, seed=14)
    _check(IdentificationConfig(), t[:900], f[:900], d[:900], seed=14)


def test_random_configurations():
    rng = np.random.default_rng(21)
    for case in range(10):
        contact = ContactConfig(
            initial_phase=str(rng.choice(['auto', 'swing'])),
            threshold_sigma=float(rng.uniform(2.0, 8.0)),
            min_threshold_n=float(rng.uniform(0.5, 4.0)),
            hysteresis=float(rng.uniform(0.2, 1.0)),
            debounce_samples=int(rng.integers(1, 6)),
            lookback_s=float(rng.uniform(0.0, 0.1)))
        config = IdentificationConfig(
            rate_hz=float(rng.uniform(50.0, 3000.0)),
            forgetting_factor=float(rng.uniform(0.95, 1.0)),
            model_form=str(rng.choice(['displacement', 'force', 'velocity'])),
            algorithm=str(rng.choice(['ud', 'covariance'])),
            resample=str(rng.choice(['mean', 'decimate'])),
            warm_start=bool(rng.random() < 0.5),
            initial_variance=float(10.0 ** rng.uniform(0, 8)),
            convergence_band=float(rng.uniform(0.01, 0.3)),
            convergence_hold_s=float(rng.uniform(0.0, 0.1)),
            convergence_min_points=int(rng.integers(1, 10)),
            min_samples=int(rng.integers(2, 20)),
            min_contact_s=float(rng.uniform(0.0, 0.2)),
            max_points=int(rng.integers(10, 400)),
            keep_trace=bool(rng.random() < 0.5),
            emit_provisional=bool(rng.random() < 0.7),
            contact=contact)
        t, f, d = _hops(seed=100 + case, noise=float(rng.uniform(0.0, 2.0)),
                        k=float(rng.uniform(500.0, 20000.0)), b=float(rng.uniform(0.0, 100.0)),
                        contact=int(rng.integers(80, 900)), air=int(rng.integers(150, 500)))
        _check(config, t, f, d, seed=case, per_sample=case % 3 == 0)


def test_detector_windows_grow_inside_a_batch():
    """A steady window longer than the detector's window capacity: EV_WINDOW_FULL mid-batch."""
    config = IdentificationConfig(**CONFIGS['long_window'])
    t, f, d = _hops(air=4000, contact=600, hops=2, noise=0.05, seed=15)
    new = LegIdentifier(config)
    cap = new.detector.kernel_state()[2].shape[2]
    assert cap < 0.8 / DT                         # the window outgrows the first capacity
    _check(config, t, f, d, seed=15, per_sample=False)


def test_exceptions_where_python_raises():
    """An overflowing force difference in the detector raises on the same sample, both ways."""
    config = IdentificationConfig(emit_provisional=True)
    t, f, d = _hops(seed=16)
    f[2250:2350] = 1e200 * (-1.0) ** np.arange(100)
    r = ref.LegIdentifier(_ref_config(config))
    failed = None
    for i in range(len(t)):
        try:
            r.push(float(t[i]), float(f[i]), float(d[i]))
        except (OverflowError, ValueError) as error:
            failed = (i, type(error))
            break
    assert failed is not None
    new = LegIdentifier(config)
    for i in range(failed[0]):
        new.push(float(t[i]), float(f[i]), float(d[i]))
    with pytest.raises(failed[1]):
        new.push(float(t[failed[0]]), float(f[failed[0]]), float(d[failed[0]]))
    assert _comparable(_state(new, False), _state(r, True)) == _state(r, True)
    batch = LegIdentifier(config)
    with pytest.raises(failed[1]):
        batch.push_many(t, f, d)
    assert _comparable(_state(batch, False), _state(r, True)) == _state(r, True)
    # The estimates of the samples pushed went where push puts them.
    assert ([_estimate(e) for e in batch.provisional]
            == [_estimate(e) for e in new.provisional])
    rows = LegIdentifier(config)   # also when the provisional ones come as columns
    with pytest.raises(failed[1]):
        rows.push_many(t, f, d, provisional_rows=True)
    assert [_estimate(e) for e in rows.provisional] == [_estimate(e) for e in new.provisional]
    assert [_estimate(e) for e in rows.results] == [_estimate(e) for e in new.results]


def _from_fields(fields, i):
    """The provisional Estimate that row i of ProvisionalFields stands for."""
    return idn.Estimate(
        leg=fields.leg, step=int(fields.step[i]), status=idn.STATUS_IDENTIFYING, reason='',
        t_start=float(fields.t_start[i]), t_end=float(fields.t_end[i]),
        stiffness=float(fields.stiffness[i]), damping=float(fields.damping[i]),
        stiffness_std=float(fields.stiffness_std[i]), damping_std=float(fields.damping_std[i]),
        normalized_error=float(fields.normalized_error[i]),
        converged=bool(fields.converged[i]), convergence_time=float(fields.convergence_time[i]),
        n_samples=int(fields.n_samples[i]), model_form=fields.model_form,
        theta=(math.nan, math.nan))


_MESSAGE_FIELDS = ('leg', 'step', 'status', 'reason', 't_start', 't_end', 'stiffness',
                   'damping', 'stiffness_std', 'damping_std', 'normalized_error', 'converged',
                   'convergence_time', 'n_samples', 'model_form')
"""What an ImpedanceEstimate carries of an Estimate (not theta, mean square error, trace)."""


@pytest.mark.parametrize('name', ['project', 'force_covariance', 'warm_start'])
def test_provisional_rows_are_the_provisional_estimates(name):
    """push_many(provisional_rows=True): the same codes and results, and columns holding every
    field a message carries of the provisional Estimates, in the same places."""
    t, f, d = _hops(seed=21, hops=4)
    config = IdentificationConfig(**{**CONFIGS[name], 'emit_provisional': True})
    plain, rows = LegIdentifier(config, leg='hade'), LegIdentifier(config, leg='hade')
    for lo, hi in ((0, 1700), (1700, 1701), (1701, len(t))):   # cut inside a contact too
        a = plain.push_many(t[lo:hi], f[lo:hi], d[lo:hi])
        b = rows.push_many(t[lo:hi], f[lo:hi], d[lo:hi], provisional_rows=True)
        assert a.provisional is None and a.codes.tolist() == b.codes.tolist()
        assert len(a.emissions) == len(b.emissions)
        k = 0
        for (i, e, result), (j, g, result_b) in zip(a.emissions, b.emissions, strict=True):
            assert (i, result) == (j, result_b)
            if result:
                assert _estimate(g) == _estimate(e)
                continue
            assert g is None and e.status == idn.STATUS_IDENTIFYING and e.reason == ''
            got = _from_fields(b.provisional, k)
            assert [_value(getattr(got, n)) for n in _MESSAGE_FIELDS] == [
                _value(getattr(e, n)) for n in _MESSAGE_FIELDS]
            k += 1
        assert k == len(b.provisional.t_end) and (k > 0 or hi - lo == 1)


def test_push_arrays_and_api():
    t, f, d = _hops(seed=17)
    config = IdentificationConfig(emit_provisional=True, keep_trace=True)
    new, old = LegIdentifier(config), ref.LegIdentifier(_ref_config(config))
    a = new.push_arrays(t, f, d)
    b = old.push_arrays(t, f, d)
    assert [_estimate(e) for e in a] == [_estimate(e) for e in b]
    assert [_estimate(e) for e in new.provisional] == [_estimate(e) for e in old.provisional]
    assert type(new.counts).__name__ == 'Counter' and type(new.rls_counts).__name__ == 'Counter'
    assert new.in_contact is False
    # Ints are taken as floats by push.
    new2 = LegIdentifier(config)
    assert new2.push(1, 0, 0) == ref.LegIdentifier(_ref_config(config)).push(1, 0, 0)
    with pytest.raises(idn.InputFormatError):
        new2.push_many(t, f[:-1], d)
    empty = new2.push_many(t[:0], f[:0], d[:0])
    assert empty.codes.shape == (0,) and empty.emissions == []


def test_copies_and_pickles_continue_alike():
    t, f, d = _hops(seed=18)
    config = IdentificationConfig(**CONFIGS['warm_start'])
    new = LegIdentifier(config)
    new.push_many(t[:1500], f[:1500], d[:1500])
    twins = [copy.deepcopy(new), pickle.loads(pickle.dumps(new))]
    rest = new.push_many(t[1500:], f[1500:], d[1500:])
    for twin in twins:
        other = twin.push_many(t[1500:], f[1500:], d[1500:])
        assert other.codes.tolist() == rest.codes.tolist()
        assert _emissions(other.emissions) == _emissions(rest.emissions)
        assert _state(twin, False) == _state(new, False)
