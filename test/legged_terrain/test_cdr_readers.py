"""The CDR readers of the gait adapter's raw subscriptions read what rclpy reads.

``estimate_from_cdr`` (ImpedanceEstimate) and ``terrain_from_cdr`` (TerrainEstimate) are
checked against ``deserialize_message`` on messages that rclpy serialized: every string of
lengths 0 to 9 (each shifts the alignment of the fields after it, mod 4 and mod 8), non-ASCII
text, random field values with NaN and inf, the extremes of every integer, empty and full
sequences; read twice (the second read uses the strings kept from the first), alternating
streams, and big-endian bytes (rosbags' serializer). Malformed bytes raise ValueError.
"""

import functools
import itertools
import math
import random
import struct

from legged_terrain_msgs.msg import ImpedanceEstimate, TerrainEstimate
import pytest
from rclpy.serialization import deserialize_message, serialize_message

from legged_terrain import bagio
from legged_terrain.conversions.gait import (
    _impedance_arguments_from_cdr,
    _impedance_observation,
    _terrain_observation,
    _terrain_observation_from_cdr,
)
from legged_terrain.conversions.impedance import estimate_from_cdr
from legged_terrain.conversions.terrain import terrain_from_cdr, terrain_from_msg
from legged_terrain.conversions.time import NS_PER_S, stamp_to_ns

TEXTS = ('', 'r', 'rf', 'lhx', 'abcd', 'abcde', 'hade_f', 'é' + 'x' * 5, 'abcdefgh', 'ünïcødé!')
"""Strings of 0 to 9 UTF-8 bytes (with 'é' and 'ü' two bytes each), then a longer one."""
FLOATS = (0.0, -0.0, 1.5, -2918.4, 1e-310, 1.7976931348623157e308, math.nan, math.inf,
          -math.inf)
TYPES = {ImpedanceEstimate: 'legged_terrain_msgs/msg/ImpedanceEstimate',
         TerrainEstimate: 'legged_terrain_msgs/msg/TerrainEstimate'}


def _bits(value: float) -> bytes:
    """Return the bit pattern of a float64 (NaN compares too)."""
    return struct.pack('<d', value)


def _same_values(got: tuple, expected: tuple) -> None:
    """Assert two tuples equal item by item, floats bit for bit."""
    assert len(got) == len(expected)
    for index, (a, b) in enumerate(zip(got, expected, strict=True)):
        assert type(a) is type(b), (index, a, b)
        if isinstance(b, float):
            assert _bits(a) == _bits(b), (index, a, b)
        elif isinstance(b, tuple):
            _same_values(a, b)
        else:
            assert a == b, (index, a, b)


@functools.cache
def _typestore():
    return bagio.make_typestore()


def _big_endian(data: bytes, cls: type) -> bytes:
    """Return the big-endian CDR of the message in ``data`` (rclpy writes little endian)."""
    store = _typestore()
    message = store.deserialize_cdr(data, TYPES[cls])
    out = bytes(store.serialize_cdr(message, TYPES[cls], little_endian=False))
    assert out[1] == 0 and out != data
    return out


# --- ImpedanceEstimate ------------------------------------------------------------------------


def _estimate_fields(m: ImpedanceEstimate) -> tuple:
    """Return what estimate_from_cdr must give for the rclpy message ``m``."""
    return (stamp_to_ns(m.header.stamp), m.header.frame_id, m.leg, m.step_index, m.status,
            m.reason, m.stiffness_n_per_m, m.damping_n_s_per_m, m.stiffness_std_n_per_m,
            m.damping_std_n_s_per_m, m.normalized_error, m.converged, m.convergence_time_s,
            m.sample_count, stamp_to_ns(m.touchdown_stamp), m.contact_duration_s, m.model_form)


def _estimate(rng: random.Random, frame_id: str, leg: str, reason: str,
              model_form: str) -> ImpedanceEstimate:
    m = ImpedanceEstimate()
    m.header.stamp.sec = rng.choice([0, 1, 1_700_000_000, 2**31 - 1, -1, -2**31])
    m.header.stamp.nanosec = rng.choice([0, 1, 999_999_999, rng.randrange(NS_PER_S)])
    m.header.frame_id = frame_id
    m.leg = leg
    m.step_index = rng.choice([0, 1, 2**32 - 1, rng.randrange(2**32)])
    m.status = rng.choice([0, 1, 2, 255])
    m.reason = reason
    (m.stiffness_n_per_m, m.damping_n_s_per_m, m.stiffness_std_n_per_m,
     m.damping_std_n_s_per_m, m.normalized_error, m.convergence_time_s,
     m.contact_duration_s) = (rng.choice(FLOATS + (rng.uniform(-1e5, 1e5),))
                              for _ in range(7))
    m.converged = rng.random() < 0.5
    m.sample_count = rng.choice([0, 2**32 - 1, rng.randrange(2**32)])
    m.touchdown_stamp.sec = rng.choice([0, 12, -5, 2**31 - 1])
    m.touchdown_stamp.nanosec = rng.choice([0, 999_999_999, rng.randrange(NS_PER_S)])
    m.model_form = model_form
    return m


def test_estimate_reader_is_what_rclpy_reads():
    rng = random.Random(5)
    cases = 0
    for frame_id, leg, reason, form in itertools.chain(
            itertools.product(TEXTS, TEXTS[:6], TEXTS[:3], ('displacement',)),
            itertools.product(TEXTS[:3], ('hade',), TEXTS, TEXTS)):
        m = _estimate(rng, frame_id, leg, reason, form)
        data = serialize_message(m)
        got = deserialize_message(data, ImpedanceEstimate)
        expected = _estimate_fields(got)
        for _ in range(2):  # decoded, then with the frame_id and leg kept from the first read
            _same_values(estimate_from_cdr(data), expected)
        _same_values(estimate_from_cdr(_big_endian(data, ImpedanceEstimate)), expected)
        cases += 1
    assert cases == 480


def test_estimate_reader_keeps_streams_apart():
    # Two legs taking turns, and a frame_id whose bytes begin those of the other stream's.
    rng = random.Random(6)
    streams = [('hade_foot', 'hade'), ('rf_foot', 'rf'), ('rf_foot', 'rfx'), ('rf_foo', 't'),
               ('', '')]
    for index in range(200):
        frame_id, leg = streams[rng.randrange(len(streams))]
        m = _estimate(rng, frame_id, leg, rng.choice(TEXTS), rng.choice(TEXTS))
        data = serialize_message(m)
        _same_values(estimate_from_cdr(data),
                     _estimate_fields(deserialize_message(data, ImpedanceEstimate)))
        if index % 7 == 0:
            data = _big_endian(data, ImpedanceEstimate)
            _same_values(estimate_from_cdr(data),
                         _estimate_fields(deserialize_message(serialize_message(m),
                                                              ImpedanceEstimate)))


def test_estimate_reader_gives_what_the_gait_adapter_read_from_the_message():
    # The node hands these fields to GaitAdaptation.take_impedance as _impedance_observation
    # gave them from the message: stamps in s, the zero touchdown stamp as NaN.
    rng = random.Random(7)
    for touchdown in (0, 1, 12_345_678_901):
        m = _estimate(rng, 'rf_foot', 'rf', 'short', 'force')
        m.touchdown_stamp.sec, m.touchdown_stamp.nanosec = divmod(touchdown, NS_PER_S)
        obs = _impedance_observation(m)
        _same_values(_impedance_arguments_from_cdr(serialize_message(m)),
                     (obs.leg, obs.stamp_s, obs.status, obs.stiffness_n_per_m,
                      obs.stiffness_std_n_per_m, obs.converged, obs.touchdown_stamp_s,
                      obs.reason))
    with pytest.raises(ValueError):
        _impedance_arguments_from_cdr(b'\x00\x01\x00\x00' + bytes(8))


def _refused(reader, data: bytes) -> None:
    with pytest.raises(ValueError):
        reader(data)


def _same_classification(got, expected) -> None:
    """Assert two TerrainClassification equal field by field, floats bit for bit."""
    names = type(expected).__dataclass_fields__
    _same_values(tuple(getattr(got, name) for name in names),
                 tuple(getattr(expected, name) for name in names))


def _terrain(rng: random.Random, frame_id: str, label: str, names: tuple[str, ...], leg: str,
             model_id: str) -> TerrainEstimate:
    m = TerrainEstimate()
    m.header.stamp.sec = rng.choice([0, 5, 1_700_000_000, -1])
    m.header.stamp.nanosec = rng.choice([0, 999_999_999, rng.randrange(NS_PER_S)])
    m.header.frame_id = frame_id
    m.label = label
    m.status = rng.choice([0, 1, 2, 3, 255])
    m.confidence = rng.choice(FLOATS + (rng.random(),))
    m.class_names = list(names)
    m.class_scores = [rng.choice(FLOATS + (rng.random(),)) for _ in names]
    m.leg = leg
    m.step_index = rng.choice([0, 2**32 - 1, rng.randrange(2**32)])
    m.stiffness_n_per_m = rng.choice(FLOATS)
    m.damping_n_s_per_m = rng.choice(FLOATS)
    m.model_id = model_id
    return m


NAME_SETS = ((), ('ESBR',), ('ESBR', 'PS1', 'PS2', 'PS3', 'PS4'), ('a', 'bb', 'ccc', 'dddd'),
             tuple(TEXTS[1:]))


def test_terrain_reader_is_what_rclpy_reads():
    rng = random.Random(9)
    cases = 0
    for frame_id, label, names, leg, model_id in itertools.chain(
            itertools.product(TEXTS[:4], TEXTS, NAME_SETS, ('rf',), ('f7958f87eecd',)),
            itertools.product(('',), ('PS1',), NAME_SETS[1:3], TEXTS, TEXTS)):
        m = _terrain(rng, frame_id, label, names, leg, model_id)
        data = serialize_message(m)
        got = deserialize_message(data, TerrainEstimate)
        expected = terrain_from_msg(got)
        for _ in range(2):  # decoded, then with the class names kept from the first read
            _same_classification(terrain_from_cdr(data), expected)
        _same_classification(terrain_from_cdr(_big_endian(data, TerrainEstimate)), expected)
        # The gait adapter's view, as it read it from the message object.
        a, b = _terrain_observation_from_cdr(data), _terrain_observation(got)
        _same_values(tuple(getattr(a, n) for n in type(b).__dataclass_fields__),
                     tuple(getattr(b, n) for n in type(b).__dataclass_fields__))
        cases += 1
    assert cases > 300


def test_terrain_reader_keeps_class_names_apart():
    # Name sets that begin with the bytes of another, taking turns.
    rng = random.Random(10)
    sets = (('ESBR', 'PS1'), ('ESBR', 'PS1', 'PS2'), ('ESBR',), (), ('ESBRx', 'PS1'))
    for _ in range(100):
        names = sets[rng.randrange(len(sets))]
        data = serialize_message(_terrain(rng, '', 'PS1', names, 'rf', ''))
        _same_classification(terrain_from_cdr(data),
                             terrain_from_msg(deserialize_message(data, TerrainEstimate)))


def test_terrain_reader_refuses_malformed_bytes():
    m = _terrain(random.Random(11), '', 'PS2', ('ESBR', 'PS1', 'PS2'), 'rf', 'abc')
    data = serialize_message(m)
    terrain_from_cdr(data)
    for end in range(len(data)):  # every truncation, with and without the names kept
        _refused(terrain_from_cdr, data[:end])
        if end % 3 == 0:
            terrain_from_cdr(serialize_message(_terrain(random.Random(end), 'f', 'x', ('q',),
                                                        'lh', '')))
    for text in (b'PS2\x00', b'PS1\x00', b'rf\x00', b'abc\x00'):
        at = data.rindex(text) if text == b'PS2\x00' else data.index(text)
        broken = bytearray(data)
        broken[at + len(text) - 1] = ord('x')  # without its NUL
        _refused(terrain_from_cdr, bytes(broken))
        broken = bytearray(data)
        broken[at] = 0xFF  # not UTF-8
        _refused(terrain_from_cdr, bytes(broken))
    scores_count = (data.rindex(b'PS2\x00') + 4 + 3) & -4  # after the last class name
    assert struct.unpack_from('<I', data, scores_count)[0] == 3
    huge = data[:scores_count] + struct.pack('<I', 2**32 - 1) + data[scores_count + 4:]
    _refused(terrain_from_cdr, huge)
    for junk in (b'', b'\x00\x01\x00\x00', b'\x00\x01\x00\x00not a terrain estimate',
                 b'\x00\x01\x00\x00' + b'\xff' * 40):
        _refused(terrain_from_cdr, junk)
