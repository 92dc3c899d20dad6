"""The fast CDR readers of the feature extractor agree with rclpy's deserialisation."""

import numpy as np
import pytest
from rclpy.serialization import serialize_message

from legged_terrain.conversions.frog_sensors import (
    foot_force_from_cdr,
    foot_wrench_msg,
    joint_state_from_cdr,
    joint_state_msg,
)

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
