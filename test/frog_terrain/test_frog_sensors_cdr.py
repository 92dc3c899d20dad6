"""The fast CDR readers of the feature extractor agree with rclpy's deserialisation."""

import numpy as np
import pytest
from rclpy.serialization import serialize_message

from legged_terrain.conversions.cdr import foot_force_from_cdr, joint_state_from_cdr
from legged_terrain.conversions.frog_sensors import foot_wrench_msg, joint_state_msg

pytestmark = pytest.mark.ros


@pytest.mark.parametrize('names', [['rf_hip'], ['rf_hip', 'lf_knee_with_a_long_name', 'x'],
                                   [f'j{i}' for i in range(8)]])
def test_joint_state_cdr(names):
    n = len(names)
    msg = joint_state_msg(1_234_567_890_123, names, np.arange(n) + 0.5, np.arange(n) * 2.0,
                          np.arange(n) - 3.25)
    msg.header.frame_id = 'odd'  # a frame id whose length breaks 8-byte alignment
    stamp, got_names, position, effort = joint_state_from_cdr(serialize_message(msg))
    assert stamp == 1_234_567_890_123 and got_names == names
    np.testing.assert_array_equal(position, np.arange(n) + 0.5)
    np.testing.assert_array_equal(effort, np.arange(n) - 3.25)
    # Empty velocity and effort (joint_commands).
    cmd = joint_state_msg(7, names, np.ones(n))
    _, _, position, effort = joint_state_from_cdr(serialize_message(cmd))
    np.testing.assert_array_equal(position, np.ones(n))
    assert len(effort) == 0


def test_wrench_cdr_and_malformed_bytes():
    msg = foot_wrench_msg(99_000_000_007, 'lh', 123.25)
    msg.wrench.force.x = 5.0
    msg.wrench.torque.z = -1.0
    assert foot_force_from_cdr(serialize_message(msg)) == (99_000_000_007, 123.25)
    data = serialize_message(msg)
    with pytest.raises(ValueError):
        foot_force_from_cdr(data[:20])
    with pytest.raises(ValueError):
        joint_state_from_cdr(b'\x00\x01\x00\x00')
    js = serialize_message(joint_state_msg(1, ['a', 'b'], [1.0, 2.0], [0.0, 0.0], [3.0, 4.0]))
    with pytest.raises(ValueError):
        joint_state_from_cdr(js[:-9])


def test_joint_state_cdr_layouts_kept_by_length_never_mix():
    """Messages of one length but another layout are read field by field, not misread."""
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState

    rng = np.random.default_rng(3)
    messages = []
    for names in (['ab', 'cd'], ['ef', 'gh'], ['abc', 'd']):  # same lengths, other names
        messages.append(joint_state_msg(5, names, [1.0, 2.0], [3.0, 4.0], [5.0, 6.0]))
    # Same total length, the doubles shared out otherwise between the three arrays.
    messages.append(joint_state_msg(6, ['ab', 'cd'], [1.0, 2.0, 7.0], [3.0], [5.0, 6.0]))
    messages.append(joint_state_msg(7, ['ab', 'cd'], [1.0, 2.0], [3.0, 4.0, 8.0], [5.0]))
    messages.append(joint_state_msg(8, ['ab', 'cd'], [], [], [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]))
    for _ in range(200):
        n = int(rng.integers(0, 5))
        names = [f'j{int(rng.integers(0, 99))}' for _ in range(n)]
        msg = joint_state_msg(int(rng.integers(0, 10**12)), names, rng.normal(size=n),
                              rng.normal(size=int(rng.integers(0, 3))) if n else [],
                              rng.normal(size=n) if rng.random() < 0.7 else [])
        msg.header.frame_id = 'x' * int(rng.integers(0, 4))
        messages.append(msg)
    for _ in range(2):  # the second time, every layout is known
        for msg in messages:
            data = serialize_message(msg)
            reference = deserialize_message(data, JointState)
            stamp, names, position, effort = joint_state_from_cdr(data)
            assert stamp == reference.header.stamp.sec * 10**9 + reference.header.stamp.nanosec
            assert names == list(reference.name)
            np.testing.assert_array_equal(position, np.asarray(reference.position))
            np.testing.assert_array_equal(effort, np.asarray(reference.effort))
            assert position.flags.writeable and effort.flags.writeable
    js = serialize_message(joint_state_msg(1, ['a', 'b'], [1.0, 2.0], [0.0, 0.0], [3.0, 4.0]))
    joint_state_from_cdr(js)
    with pytest.raises(ValueError):  # a known layout does not hide a truncated message
        joint_state_from_cdr(js[:-9])


def _step_features(leg, names, values, frame_id=''):
    from legged_terrain_msgs.msg import StepFeatures

    msg = StepFeatures()
    msg.header.stamp.sec, msg.header.stamp.nanosec = 12, 345
    msg.header.frame_id = frame_id
    msg.leg = leg
    msg.step_index = 4_000_000_000
    msg.window_start.sec, msg.window_start.nanosec = 10, 7
    msg.window_end.sec, msg.window_end.nanosec = 11, 999_999_999
    msg.names = list(names)
    msg.values = [float(v) for v in values]
    msg.force_sample_count, msg.joint_sample_count = 1100, 1099
    return msg


def _same_vector(a, b):
    assert (a.stamp_ns, a.leg, a.step_index, a.window_start_ns, a.window_end_ns, a.names,
            a.force_sample_count, a.joint_sample_count) == (
        b.stamp_ns, b.leg, b.step_index, b.window_start_ns, b.window_end_ns, b.names,
        b.force_sample_count, b.joint_sample_count)
    np.testing.assert_array_equal(a.values, b.values)


def test_step_features_cdr_agrees_with_rclpy_across_layouts():
    """Legs and frame ids of every length (each shifts the names and the values' alignment),
    names that change between messages, and NaN and empty vectors, read as rclpy reads them."""
    from legged_terrain.conversions.features import (
        step_features_from_cdr,
        step_features_from_msg,
    )

    names = [f'force_{i}_mean' * (1 + i % 3) for i in range(100)]
    values = np.linspace(-3.0, 7.0, 100)
    values[5] = np.nan
    cases = [(leg, frame, names, values) for leg in ('', 'rf', 'lhx', 'rfxy', 'abcde')
             for frame in ('', 'odd')]
    cases += [('rf', '', names[:-1], values[:-1]), ('rf', '', names[::-1], values[::-1]),
              ('rf', '', [], []), ('rf', '', names, values)]
    for leg, frame, n, v in cases:
        msg = _step_features(leg, n, v, frame)
        for _ in range(2):  # read once, then with the names kept from the first read
            _same_vector(step_features_from_cdr(serialize_message(msg)),
                         step_features_from_msg(msg))


def test_step_features_cdr_refuses_malformed_bytes():
    from legged_terrain.conversions.features import step_features_from_cdr

    data = serialize_message(_step_features('rf', ['a', 'bb', 'ccc'], [1.0, 2.0, 3.0]))
    step_features_from_cdr(data)
    for end in range(len(data)):  # every truncation, with and without the names kept
        with pytest.raises(ValueError):
            step_features_from_cdr(data[:end])
    unterminated = bytearray(data)
    unterminated[data.index(b'rf') + 2] = ord('x')  # the leg string without its NUL
    with pytest.raises(ValueError):
        step_features_from_cdr(bytes(unterminated))
    broken = bytearray(data)
    broken[data.index(b'bb')] = 0xFF  # not UTF-8
    with pytest.raises(ValueError):
        step_features_from_cdr(bytes(broken))
    with pytest.raises(ValueError):
        step_features_from_cdr(b'\x00\x01\x00\x00not a StepFeatures message')


def test_step_features_cdr_writer_is_what_rclpy_reads():
    """The bytes the feature extractor publishes decode, with rclpy and with our reader, into
    the message it would otherwise build; legs and names of every length shift the alignment."""
    from legged_terrain_msgs.msg import StepFeatures
    from rclpy.serialization import deserialize_message

    from frog_terrain.features import StepResult
    from legged_terrain.conversions.features import (
        step_features_from_cdr,
        step_features_from_msg,
        step_features_to_cdr,
        step_features_to_msg,
    )

    for leg in ('', 'r', 'rf', 'lhx', 'abcd', 'abcde'):
        for names in ((), ('a',), ('ab', 'c', 'defgh'),
                      tuple(f'f{i}_' * (i % 4) + 'x' for i in range(100))):
            values = np.arange(len(names)) * 1.5 - 3.25
            if len(values):
                values[0] = np.nan
            result = StepResult(leg, 4_000_000_000, 1_500_000_001, 1_600_000_002,
                                3_700_000_003, 3_800_000_004, 1101, values)
            data = step_features_to_cdr(result, names)
            expected = step_features_to_msg(result, names)
            got = deserialize_message(data, StepFeatures)
            assert got.header == expected.header and got.names == expected.names
            assert (got.leg, got.step_index, got.window_start, got.window_end,
                    got.force_sample_count, got.joint_sample_count) == (
                expected.leg, expected.step_index, expected.window_start, expected.window_end,
                expected.force_sample_count, expected.joint_sample_count)
            np.testing.assert_array_equal(got.values, expected.values)
            _same_vector(step_features_from_cdr(data), step_features_from_msg(expected))
    dropped = StepResult('rf', 1, 0, 0, 0, 0, 3, None, 'window_incomplete')
    with pytest.raises(ValueError, match='dropped'):
        step_features_to_cdr(dropped, ('a',))
