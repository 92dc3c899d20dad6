"""The FROG-I messages: the raw sensor readers agree with rclpy, step features round-trip."""

import numpy as np
import pytest
from rclpy.serialization import serialize_message

from frog_terrain.nodes.sensor_msgs_frog import foot_wrench_msg, joint_state_msg
from legged_terrain.ros.cdr import foot_force_from_cdr, joint_state_from_cdr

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
    js = serialize_message(joint_state_msg(1, ['a', 'b'], [1.0, 2.0], [0.0, 0.0], [3.0, 4.0]))
    joint_state_from_cdr(js)
    with pytest.raises(ValueError):  # a known layout does not hide a truncated message
        joint_state_from_cdr(js[:-9])


def test_step_features_message_round_trip_through_rclpy():
    """What the feature extractor publishes is what the classifier reads: every field kept,
    NaN included, for legs and names of any length; a dropped window has nothing to publish."""
    from legged_terrain_msgs.msg import StepFeatures
    from rclpy.serialization import deserialize_message

    from frog_terrain.features import StepResult
    from frog_terrain.nodes.features_msgs import step_features_from_msg, step_features_to_msg

    for leg, names in (('', ()), ('rf', ('a',)), ('abcde', tuple(f'f{i}' for i in range(100)))):
        values = np.arange(len(names)) * 1.5 - 3.25
        if len(values):
            values[0] = np.nan
        result = StepResult(leg, 4_000_000_000, 1_500_000_001, 1_600_000_002, 3_700_000_003,
                            3_800_000_004, 1101, values)
        msg = deserialize_message(serialize_message(step_features_to_msg(result, names)),
                                  StepFeatures)
        got = step_features_from_msg(msg)
        assert (got.stamp_ns, got.leg, got.step_index, got.window_start_ns, got.window_end_ns,
                got.names, got.force_sample_count, got.joint_sample_count) == (
            3_800_000_004, leg, 4_000_000_000, 1_600_000_002, 3_700_000_003, names, 1101, 1101)
        np.testing.assert_array_equal(got.values, values)
    dropped = StepResult('rf', 1, 0, 0, 0, 0, 3, None, 'window_incomplete')
    with pytest.raises(ValueError, match='dropped'):
        step_features_to_msg(dropped, ('a',))
