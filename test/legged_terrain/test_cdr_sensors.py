"""The 2 kHz input readers (foot_force_from_cdr, joint_state_from_cdr) read what rclpy wrote.

Every frame_id of 0 to 9 bytes (each shifts the alignment of what follows, mod 4 and mod 8),
names of varied lengths, empty and full position/velocity/effort, NaN values, big-endian
copies built here from rclpy's little-endian bytes, truncated bytes and other encapsulations.
"""

import math
import struct

from geometry_msgs.msg import WrenchStamped
import numpy as np
import pytest
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from legged_terrain.ros.cdr import JointStateReader, foot_force_from_cdr, joint_state_from_cdr
from legged_terrain.ros.sensors import SampleError, foot_force_from_raw

FRAMES = ['x' * n for n in range(10)]
NAMES = [[], ['a'], ['rf_hip', 'rf_knee'], ['j', 'joint_12345', 'é', 'abcd']]


def _wrench(frame: str, fz: float) -> WrenchStamped:
    msg = WrenchStamped()
    msg.header.stamp.sec, msg.header.stamp.nanosec = 12, 345_678_901
    msg.header.frame_id = frame
    msg.wrench.force.x, msg.wrench.force.y, msg.wrench.force.z = 1.0, -2.0, fz
    msg.wrench.torque.z = 7.0
    return msg


def _joint_state(frame: str, names: list[str], velocity: bool, effort: bool) -> JointState:
    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = 3, 7
    msg.header.frame_id = frame
    msg.name = names
    msg.position = [0.5 * i - 1.0 for i in range(len(names))]
    if names:
        msg.position[0] = math.nan
    msg.velocity = [float(i) for i in range(len(names))] if velocity else []
    msg.effort = [-1.5 * i for i in range(len(names))] if effort else []
    return msg


def _big_endian(data: bytes, words: list[tuple[int, str]]) -> bytes:
    """Return ``data`` with header 00 00 00 00 and each (offset, struct code) word swapped."""
    out = bytearray(b'\x00\x00\x00\x00' + data[4:])
    for offset, code in words:
        (value,) = struct.unpack_from('<' + code, data, offset)
        struct.pack_into('>' + code, out, offset, value)
    return bytes(out)


def _align(offset: int, size: int) -> int:
    return 4 + (offset - 4 + size - 1) // (size) * size


def _joint_state_words(data: bytes) -> list[tuple[int, str]]:
    """Return the (offset, code) of every number in little-endian JointState ``data``."""
    words = [(4, 'i'), (8, 'I'), (12, 'I')]
    offset = 16 + struct.unpack_from('<I', data, 12)[0]
    offset = _align(offset, 4)
    (count,) = struct.unpack_from('<I', data, offset)
    words.append((offset, 'I'))
    offset += 4
    for _ in range(count):
        offset = _align(offset, 4)
        words.append((offset, 'I'))
        offset += 4 + struct.unpack_from('<I', data, offset)[0]
    for _ in range(3):
        offset = _align(offset, 4)
        (n,) = struct.unpack_from('<I', data, offset)
        words.append((offset, 'I'))
        offset += 4
        if n:
            offset = _align(offset, 8)
        words += [(offset + 8 * i, 'd') for i in range(n)]
        offset += 8 * n
    return words


@pytest.mark.parametrize('frame', FRAMES)
@pytest.mark.parametrize('fz', [0.0, 123.25, -4.5e9, math.nan])
def test_foot_force_reads_what_rclpy_wrote_in_both_byte_orders(frame, fz):
    data = serialize_message(_wrench(frame, fz))
    offset = _align(16 + struct.unpack_from('<I', data, 12)[0], 8)
    words = [(4, 'i'), (8, 'I'), (12, 'I')] + [(offset + 8 * i, 'd') for i in range(6)]
    for raw in (data, _big_endian(data, words)):
        stamp, force = foot_force_from_cdr(raw)
        assert stamp == 12_345_678_901
        assert struct.pack('<d', force) == struct.pack('<d', fz)


@pytest.mark.parametrize('frame', FRAMES)
@pytest.mark.parametrize('names', NAMES)
@pytest.mark.parametrize('velocity, effort', [(False, False), (True, False), (False, True),
                                              (True, True)])
def test_joint_state_reads_what_rclpy_wrote_in_both_byte_orders(frame, names, velocity, effort):
    msg = _joint_state(frame, names, velocity, effort)
    data = serialize_message(msg)
    for raw in (data, _big_endian(data, _joint_state_words(data))):
        stamp, got_names, position, got_effort = joint_state_from_cdr(raw)
        assert stamp == 3_000_000_007
        assert got_names == names
        np.testing.assert_array_equal(position, np.array(msg.position))
        np.testing.assert_array_equal(got_effort, np.array(msg.effort))
        assert isinstance(position, tuple) and isinstance(got_effort, tuple)


def test_truncated_bytes_raise_value_error():
    wrench = serialize_message(_wrench('rf_foot', 1.0))
    state = serialize_message(_joint_state('', ['a', 'bc'], True, True))
    for cut in range(len(wrench)):
        with pytest.raises(ValueError):
            foot_force_from_cdr(wrench[:cut])
    for cut in range(len(state) - 8 + 1):  # the effort's last value is the last 8 bytes
        with pytest.raises(ValueError):
            joint_state_from_cdr(state[:cut])


@pytest.mark.parametrize('encapsulation', [b'\x00\x03\x00\x00', b'\x00\x02\x00\x00',
                                           b'\x00\x07\x00\x00', b'\x00\x0b\x00\x00',
                                           b'\x01\x01\x00\x00', b'\x00\x01\x00\x01'])
def test_other_encapsulations_are_refused(encapsulation):
    data = serialize_message(_wrench('', 5.0))
    state = serialize_message(_joint_state('', ['a'], True, True))
    with pytest.raises(ValueError, match='unsupported CDR encapsulation'):
        foot_force_from_cdr(encapsulation + data[4:])
    with pytest.raises(ValueError, match='unsupported CDR encapsulation'):
        joint_state_from_cdr(encapsulation + state[4:])
    with pytest.raises(SampleError) as caught:
        foot_force_from_raw(encapsulation + data[4:])
    assert caught.value.reason == 'unsupported_encoding'


def test_foot_force_from_raw_names_malformed_and_non_finite():
    data = serialize_message(_wrench('lf_foot', 42.0))
    assert foot_force_from_raw(data) == (12_345_678_901, 42.0)
    with pytest.raises(SampleError) as caught:
        foot_force_from_raw(data[:30])
    assert caught.value.reason == 'malformed_message'
    with pytest.raises(SampleError) as caught:
        foot_force_from_raw(serialize_message(_wrench('', math.inf)))
    assert caught.value.reason == 'non_finite'


def test_joint_state_reader_gives_what_the_full_reader_gives_on_a_changing_stream():
    """A stream whose layout stays, changes (names, frame id, lengths, byte order) and breaks."""
    stream = []
    for frame in ('', 'odd', 'x' * 8):
        for names in NAMES:
            for velocity, effort in ((False, True), (True, True), (False, False)):
                msg = _joint_state(frame, names, velocity, effort)
                for sec in (1, 2, 3):  # the same layout three times, other stamps and values
                    msg.header.stamp.sec = sec
                    msg.position = [sec + 0.25 * i for i in range(len(names))]
                    stream.append(serialize_message(msg))
                stream.append(_big_endian(stream[-1], _joint_state_words(stream[-1])))
    same = serialize_message(_joint_state('ab', ['a', 'bc'], True, True))
    renamed = serialize_message(_joint_state('ab', ['a', 'bd'], True, True))
    stream += [same, renamed, same, same[:-8], same[:-1] + b'\x01', b'\x00\x03' + same[2:]]
    reader = JointStateReader()
    for data in stream:
        try:
            expected = joint_state_from_cdr(data)
        except ValueError as error:
            with pytest.raises(ValueError, match=str(error)[:20]):
                reader.read(data)
            continue
        got = reader.read(data)
        assert got[0] == expected[0] and got[1] == expected[1]
        assert struct.pack(f'{len(got[2])}d', *got[2]) == struct.pack(
            f'{len(expected[2])}d', *expected[2])  # NaN equals NaN bit for bit
        assert got[3] == expected[3] and isinstance(got[2], tuple)
