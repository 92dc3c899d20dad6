"""The batch join is the message-by-message join, bit for bit, and so is join + extraction.

``SampleJoiner.add_many`` against ``add_joint_state`` / ``add_joint_command`` / ``add_force``
of the reference copy of the joiner before the batch path (``reference_join.py``) fed message
by message: the samples (stamps, float64 bit patterns), the message that completed each, the
drops and the pending samples after every batch, on random streams cut at arbitrary points
(a batch it refuses changes nothing and is fed message by message). Then the whole chain:
``add_many`` + ``StepWindowExtractor.add_samples`` against the reference joiner +
``add_sample``, on synthetic walks and on a sample bag.
"""

from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from support.references import load_reference

from frog_terrain.errors import FrogTerrainError
from frog_terrain.features import ExtractorConfig, StepWindowExtractor
from frog_terrain.join import JoinBatch, SampleJoiner

LEGS = ('rf', 'lf', 'rh', 'lh')
JOINTS = tuple(f'{leg}_{j}' for leg in LEGS for j in ('hip', 'knee'))
PERIOD = 2_000_000

pytestmark = pytest.mark.filterwarnings('ignore:overflow encountered:RuntimeWarning')


def _reference(name: str):
    """Return test/frog_terrain/<name>.py (the reference copy) as a module."""
    return load_reference(Path(__file__).with_name(f'{name}.py'))


REF = _reference('reference_join')
REF_FEATURES = _reference('reference_features')


def _bits(x) -> list:
    return np.asarray(x, dtype=np.float64).view(np.int64).tolist()


def _stream(rng, ticks, *, names=None, lose=0.0, jitter=0, nan=0.0, disorder=False,
            values=None, legs=LEGS):
    """Messages (topic, stamp, payload) in bag order: 2 + legs per tick, interleaved.

    ``jitter`` ticks of interleaving across topics (each topic keeps its own order unless
    ``disorder``); ``lose`` the share of messages lost; ``values`` per tick (forces,
    positions, commands, currents) in JOINTS order, else random.
    """
    names = list(JOINTS[::-1]) + ['extra'] if names is None else list(names)
    order = [names.index(j) for j in JOINTS]
    messages, keys = [], []
    for t in range(ticks):
        stamp = 1_000_000_000 + t * PERIOD
        if values is None:
            force, position = rng.normal(100.0, 50.0, len(legs)), rng.normal(size=len(names))
            command, current = rng.normal(size=len(names)), rng.normal(size=len(names))
        else:
            force, *joint = (np.asarray(v[t], dtype=np.float64) for v in values)
            position, command, current = (np.zeros(len(names)) for _ in range(3))
            for full, v in zip((position, command, current), joint, strict=True):
                full[order] = v
        payloads = [('joint_states', (names, position, current)),
                    ('joint_commands', (names, command))]
        payloads += [(leg, float('nan') if rng.random() < nan else float(force[i]))
                     for i, leg in enumerate(legs)]
        for topic, payload in payloads:
            if rng.random() < lose:
                continue
            messages.append((topic, stamp, payload))
            keys.append(t * 6 + rng.integers(0, 6 * jitter + 1))
    keys = np.array(keys, dtype=np.float64)
    if not disorder:
        topics = np.array([m[0] for m in messages])
        for topic in set(topics.tolist()):
            mine = np.flatnonzero(topics == topic)
            keys[mine] = np.sort(keys[mine])
    return [messages[i] for i in np.argsort(keys, kind='stable')]


def _feed(joiner, message):
    topic, stamp, payload = message
    if topic == 'joint_states':
        return joiner.add_joint_state(stamp, payload[0], payload[1], payload[2])
    if topic == 'joint_commands':
        return joiner.add_joint_command(stamp, payload[0], payload[1])
    return joiner.add_force(topic, stamp, payload)


def _columns(messages, first: int, legs=LEGS, strided=False):
    """The add_many arguments of ``messages`` (indexes from ``first``)."""
    def pick(topic):
        return [(first + k, m) for k, m in enumerate(messages) if m[0] == topic]

    def joint(topic, arrays):
        rows = pick(topic)
        names = tuple(rows[0][1][2][0]) if rows else JOINTS
        out = [np.array([k for k, _ in rows], dtype=np.int64),
               np.array([m[1] for _, m in rows], dtype=np.int64), names]
        out += [np.array([m[2][1 + a] for _, m in rows]).reshape(-1, len(names))
                for a in range(arrays)]
        return tuple(out)

    forces = {}
    for leg in {m[0] for m in messages} - {'joint_states', 'joint_commands'} | set(legs):
        rows = pick(leg)
        force = np.array([m[2] for _, m in rows], dtype=np.float64)
        if strided:  # a column of (n, 6) wrench values, as the bag reader gives it
            wrench = np.zeros((len(force), 6))
            wrench[:, 2] = force
            force = wrench[:, 2]
        forces[leg] = (np.array([k for k, _ in rows], dtype=np.int64),
                       np.array([m[1] for _, m in rows], dtype=np.int64), force)
    return joint('joint_states', 2), joint('joint_commands', 1), forces


def _sample(trigger, s) -> tuple:
    return (trigger, s.stamp_ns, _bits(s.force_n), _bits(s.position_rad), _bits(s.command_rad),
            _bits(s.current_a))


def _batch_samples(out: JoinBatch) -> list:
    assert out.trigger.dtype == out.stamp_ns.dtype == np.int64
    m = len(out.trigger)
    assert out.force_n.shape[0] == out.position_rad.shape[0] == m
    return [_sample(int(out.trigger[r]), type('S', (), dict(
        stamp_ns=int(out.stamp_ns[r]), force_n=out.force_n[r], position_rad=out.position_rad[r],
        command_rad=out.command_rad[r], current_a=out.current_a[r]))) for r in range(m)]


def _state(joiner) -> tuple:
    pending = [(stamp, _bits(slot['force']), slot['n_force'], sorted(slot),
                *(_bits(slot.get(k, [])) for k in ('position', 'current', 'command')))
               for stamp, slot in joiner._pending.items()]
    return +joiner.drops, dict(joiner.drops), joiner._last_complete, pending


def _bounds(rng, n, count=None):
    count = int(rng.integers(0, 8)) if count is None else count
    return sorted({0, n, *rng.integers(0, n + 1, count).tolist()})


def _check_join(messages, bounds, max_pending=400, legs=LEGS, strided=False):
    """add_many over ``bounds`` == the reference message by message; return the fast count."""
    ref = REF.SampleJoiner(legs, JOINTS, max_pending=max_pending)
    new = SampleJoiner(legs, JOINTS, max_pending=max_pending)
    fast = 0
    for a, b in zip(bounds[:-1], bounds[1:], strict=True):
        expected = [_sample(a + k, s) for k in range(b - a) for s in _feed(ref, messages[a + k])]
        before = _state(new)
        out = new.add_many(*_columns(messages[a:b], a, legs, strided))
        if out is None:
            assert _state(new) == before  # refused: nothing changed
            got = [_sample(a + k, s) for k in range(b - a) for s in _feed(new, messages[a + k])]
        else:
            fast += 1
            got = _batch_samples(out)
        assert got == expected
        assert _state(new) == _state(ref)
    return fast


@pytest.mark.parametrize('seed', range(40))
def test_add_many_equals_the_reference_message_by_message(seed):
    rng = np.random.default_rng(seed)
    options = dict(lose=float(rng.choice([0.0, 0.0, 0.01, 0.1])),
                   jitter=int(rng.choice([0, 1, 3, 30])), nan=float(rng.choice([0.0, 0.02])),
                   disorder=bool(rng.random() < 0.15))
    if seed % 4 == 0:
        options['names'] = JOINTS  # the expected order: slices, no column gather
    messages = _stream(rng, int(rng.integers(1, 700)), **options)
    max_pending = int(rng.choice([400, 400, 30, 5]))
    for bounds in ([0, len(messages)], _bounds(rng, len(messages)),
                   _bounds(rng, len(messages), 30)):
        _check_join(messages, bounds, max_pending, strided=bool(seed % 2))


def test_clean_streams_cut_anywhere_always_take_the_fast_path():
    # Topics interleaved but each in its order, nothing lost: every batch is joined at once,
    # including those that start with the pending samples of the cut before.
    for seed in range(10):
        rng = np.random.default_rng(seed)
        messages = _stream(rng, 500, jitter=int(rng.choice([0, 1, 5])))
        bounds = _bounds(rng, len(messages), 20)
        assert _check_join(messages, bounds) == len(bounds) - 1


def test_lost_parts_drop_samples_and_the_tail_stays_pending():
    rng = np.random.default_rng(4)
    messages = _stream(rng, 400, lose=0.05, jitter=2)[:-1]
    bounds = _bounds(rng, len(messages), 10)
    assert _check_join(messages, bounds) >= len(bounds) - 2
    ref = REF.SampleJoiner(LEGS, JOINTS)
    for m in messages:
        _feed(ref, m)
    assert ref.drops['incomplete_sample'] > 50 and ref._pending


def test_late_parts_after_the_previous_batch_completed_newer_stamps():
    rng = np.random.default_rng(1)
    first = _stream(rng, 3)  # stamps of ticks 0..2, all complete
    late = [m for m in _stream(rng, 2) if m[0] == 'rf']  # rf of ticks 0 and 1 again
    messages = first + late + [m for m in _stream(rng, 6) if m[1] > first[-1][1]]
    assert _check_join(messages, [0, len(first), len(messages)]) == 2
    joiner = SampleJoiner(LEGS, JOINTS)
    joiner.add_many(*_columns(first, 0))
    out = joiner.add_many(*_columns(messages[len(first):], len(first)))
    assert joiner.drops == Counter(late_message=2) and len(out.trigger) == 3


def test_unknown_legs_missing_legs_and_empty_batches():
    rng = np.random.default_rng(2)
    messages = _stream(rng, 50, legs=(*LEGS, 'xx'))
    assert _check_join(messages, [0, 60, len(messages)]) == 2
    joiner = SampleJoiner(LEGS, JOINTS)
    joiner.add_many(*_columns(messages, 0))
    assert joiner.drops == Counter(unknown_leg=50)
    # A leg that never comes: nothing completes, every stamp pends (up to max_pending).
    only_three = [m for m in _stream(rng, 40) if m[0] != 'lh']
    assert _check_join(only_three, [0, 77, len(only_three)], max_pending=40) == 2
    empty = SampleJoiner(LEGS, JOINTS).add_many(*_columns([], 0))
    assert len(empty.trigger) == 0 and empty.force_n.shape == (0, 4)
    assert empty.position_rad.shape == (0, 8)


def test_max_pending_is_exactly_the_limit():
    rng = np.random.default_rng(5)
    messages = [m for m in _stream(rng, 30) if m[0] != 'lh']
    messages += [m for m in _stream(rng, 30) if m[0] == 'lh']  # every lh force comes last
    # 30 stamps pending at once: fast with max_pending 30, refused (evictions) with 29.
    assert _check_join(messages, [0, len(messages)], max_pending=30) == 1
    assert _check_join(messages, [0, len(messages)], max_pending=29) == 0
    assert _check_join(messages, [0, 100, len(messages)], max_pending=29) == 1


@pytest.mark.parametrize('case', ['stamps_back', 'same_stamp_twice', 'index_back',
                                  'missing_joint', 'wrong_width', 'pending_nan_force',
                                  'part_already_pending', 'float_index'])
def test_refused_batches_change_nothing(case):
    rng = np.random.default_rng(9)
    messages = _stream(rng, 20)
    joiner = SampleJoiner(LEGS, JOINTS)
    states, commands, forces = _columns(messages, 0)
    if case == 'stamps_back':
        stamps = states[1].copy()
        stamps[5], stamps[6] = stamps[6], stamps[5]
        states = (states[0], stamps, *states[2:])
    elif case == 'same_stamp_twice':
        idx, st, f = forces['rf']
        forces['rf'] = (idx, np.concatenate([st[:3], st[2:3], st[4:]]), f)
    elif case == 'index_back':
        idx = commands[0][::-1].copy()
        commands = (idx, *commands[1:])
    elif case == 'missing_joint':
        states = (states[0], states[1], ('rf_hip',) * len(states[2]), *states[3:])
    elif case == 'wrong_width':
        states = (*states[:4], states[4][:, :-1])
    elif case == 'float_index':
        forces['lf'] = (forces['lf'][0].astype(float), *forces['lf'][1:])
    else:
        # A pending sample from before: its rf force NaN (which leg was counted is then not
        # known), or the same rf force again in the batch.
        _feed(joiner, ('rf', messages[0][1] - PERIOD,
                       float('nan') if case == 'pending_nan_force' else 1.0))
        idx, st, f = forces['rf']
        forces['rf'] = (np.concatenate([[-1], idx]), np.concatenate([[st[0] - PERIOD], st]),
                        np.concatenate([[2.0], f]))
        if case == 'pending_nan_force':
            forces['rf'] = tuple(x[1:] for x in forces['rf'])
    before = _state(joiner)
    assert joiner.add_many(states, commands, forces) is None
    assert _state(joiner) == before


def _extract_reference(messages, cfg):
    """Reference joiner + extractor, message by message: results keyed by message index."""
    joiner = REF.SampleJoiner(cfg.legs, cfg.joint_names)
    extractor = REF_FEATURES.StepWindowExtractor(REF_FEATURES.ExtractorConfig(
        legs=cfg.legs, joints=cfg.joints, window_s=cfg.window_s))
    results, invalid = [], 0
    for k, m in enumerate(messages):
        for s in _feed(joiner, m):
            try:
                out = extractor.add_sample(s.stamp_ns, s.force_n, s.position_rad, s.command_rad,
                                           s.current_a)
            except FrogTerrainError:
                invalid += 1
                continue
            results += [(k, _result(r)) for r in out]
    return results, invalid, _state(joiner), _extractor_state(extractor)


def _extract_batches(messages, cfg, bounds):
    """add_many + add_samples per batch (message by message + add_sample when refused)."""
    joiner = SampleJoiner(cfg.legs, cfg.joint_names)
    extractor = StepWindowExtractor(cfg)
    results, invalid, fast = [], 0, 0
    for a, b in zip(bounds[:-1], bounds[1:], strict=True):
        out = joiner.add_many(*_columns(messages[a:b], a, cfg.legs))
        if out is not None:
            fast += 1
            got, bad = extractor.add_samples(out.stamp_ns, out.force_n, out.position_rad,
                                             out.command_rad, out.current_a)
            invalid += len(bad)
            results += [(int(out.trigger[row]), _result(r)) for row, r in got]
            continue
        for k in range(a, b):
            for s in _feed(joiner, messages[k]):
                try:
                    got = extractor.add_sample(s.stamp_ns, s.force_n, s.position_rad,
                                               s.command_rad, s.current_a)
                except FrogTerrainError:
                    invalid += 1
                    continue
                results += [(k, _result(r)) for r in got]
    return (results, invalid, _state(joiner), _extractor_state(extractor)), fast


def _result(r) -> tuple:
    return (r.leg, r.step_index, r.touchdown_ns, r.start_ns, r.end_ns, r.closed_ns,
            r.sample_count, None if r.values is None else _bits(r.values), r.drop_reason)


def _extractor_state(ex) -> tuple:
    return (ex._stamps.tolist(), _bits(ex._data), ex._count, ex._last_ns, list(ex._pending),
            dict(ex._step_counts), ex._detector._in_air, ex._detector._air_since_ns)


def _walk_values(rng, ticks):
    """Per tick: walking forces (4 feet), positions, commands, currents (8 joints), some NaN."""
    force = np.empty((ticks, 4))
    for leg in range(4):
        phase = (np.arange(ticks) + rng.integers(0, 600)) % 600
        force[:, leg] = np.where(phase < 180, np.abs(rng.normal(4.0, 3.0, ticks)),
                                 rng.normal(160.0, 40.0, ticks))
    position = rng.normal(0.0, 0.02, (ticks, 8))
    command = position + rng.normal(0.0, 0.02, (ticks, 8))
    current = rng.normal(1.0, 0.5, (ticks, 8))
    current[rng.random(ticks) < 0.003, 3] = np.nan  # invalid samples
    return force, position, command, current


@pytest.mark.parametrize('seed', range(6))
def test_join_and_extract_in_batches_equal_the_message_by_message_path(seed):
    rng = np.random.default_rng(seed)
    cfg = ExtractorConfig(window_s=(0.4, 1.0, 2.2)[seed % 3])
    ticks = 4000
    messages = _stream(rng, ticks, jitter=int(rng.choice([0, 2])), lose=(0.0, 0.002)[seed % 2],
                       values=_walk_values(rng, ticks))
    expected = _extract_reference(messages, cfg)
    assert expected[0] and expected[1]  # windows and invalid samples
    for bounds in ([0, len(messages)], _bounds(rng, len(messages), 5),
                   _bounds(rng, len(messages), 40)):
        got, fast = _extract_batches(messages, cfg, bounds)
        assert got == expected
        assert fast >= 1


def test_a_sample_bag_in_batches_equals_the_message_by_message_path():
    pytest.importorskip('rosbags')
    from legged_terrain import bagio
    bag = Path(__file__).resolve().parents[2] / 'bags' / 'frog_ps3'
    if not (bag / 'metadata.yaml').is_file():
        pytest.skip(f'{bag} is absent')
    messages = []
    with bagio.BagReader(bag) as reader:
        wanted = [t for t in reader.topics if t.endswith('/foot_wrench')
                  or t in ('/joint_states', '/joint_commands')]
        for m in reader.messages(topics=wanted, decode=True):
            msg = m.decoded
            stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            if m.topic == '/joint_states':
                payload = (tuple(msg.name), np.array(msg.position), np.array(msg.effort))
            elif m.topic == '/joint_commands':
                payload = (tuple(msg.name), np.array(msg.position))
            else:
                payload = float(msg.wrench.force.z)
            messages.append((m.topic.strip('/').split('/')[0], stamp, payload))
    cfg = ExtractorConfig()
    expected = _extract_reference(messages, cfg)
    assert len(expected[0]) == 3
    rng = np.random.default_rng(0)
    for bounds in ([0, len(messages)], _bounds(rng, len(messages), 12)):
        got, fast = _extract_batches(messages, cfg, bounds)
        assert got == expected and fast == len(bounds) - 1
