"""A stamp whose nanosec field is 10^9 or more is refused where stamps are converted.

Message objects (``stamp_to_ns``), the raw CDR readers of the 2 kHz inputs (header, the
JointStateReader's fast path for a repeated layout, the foot wrench readers) all raise one
line naming the field, a ``StampError`` whose reason is the drop-counter key 'invalid_stamp'.
"""

from builtin_interfaces.msg import Time
from geometry_msgs.msg import WrenchStamped
import pytest
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from legged_terrain.ros.cdr import JointStateReader, foot_force_from_cdr, header
from legged_terrain.ros.sensors import SampleError, foot_force_from_raw, foot_wrench_from_raw
from legged_terrain.ros.time import INVALID_STAMP, StampError, checked_ns, stamp_to_ns

BAD_NANOSEC = (10**9, 10**9 + 1, 2**32 - 1)


def _wrench(sec: int, nanosec: int) -> bytes:
    msg = WrenchStamped()
    msg.header.stamp = Time(sec=sec, nanosec=nanosec)
    msg.header.frame_id = 'foot'
    msg.wrench.force.z = 80.0
    return serialize_message(msg)


def _joints(sec: int, nanosec: int) -> bytes:
    msg = JointState(name=['hip', 'knee'], position=[0.1, 0.2], effort=[1.0, 2.0])
    msg.header.stamp = Time(sec=sec, nanosec=nanosec)
    return serialize_message(msg)


def test_valid_stamps_convert_exactly():
    assert stamp_to_ns(Time(sec=3, nanosec=999_999_999)) == 3_999_999_999
    assert checked_ns(-1, 0) == -10**9          # negative: the nodes' negative_stamp drop
    assert header(_wrench(2, 5))[1] == 2_000_000_005
    assert foot_force_from_raw(_wrench(2, 5)) == (2_000_000_005, 80.0)


@pytest.mark.parametrize('nanosec', BAD_NANOSEC)
def test_message_objects_refuse_it_naming_the_field(nanosec):
    with pytest.raises(StampError, match=rf'^touchdown_stamp\.nanosec: .* got {nanosec}$'):
        stamp_to_ns(Time(sec=1, nanosec=nanosec), 'touchdown_stamp')
    assert StampError.reason == INVALID_STAMP == 'invalid_stamp'


@pytest.mark.parametrize('nanosec', BAD_NANOSEC)
def test_raw_readers_refuse_it(nanosec):
    data = _wrench(1, nanosec)
    with pytest.raises(StampError, match=r'^header\.stamp\.nanosec: '):
        foot_force_from_cdr(data)
    for read in (foot_force_from_raw, foot_wrench_from_raw):
        with pytest.raises(SampleError) as caught:
            read(data)
        assert caught.value.reason == 'invalid_stamp'
        assert '\n' not in str(caught.value)


@pytest.mark.parametrize('nanosec', BAD_NANOSEC)
def test_joint_state_reader_refuses_it_on_both_paths(nanosec):
    reader = JointStateReader()
    with pytest.raises(StampError):            # a first message: read in full
        reader.read(_joints(1, nanosec))
    assert reader.read(_joints(1, 0))[0] == 10**9   # its layout remembered
    with pytest.raises(StampError):            # the same layout: the one-struct fast path
        reader.read(_joints(1, nanosec))
    assert reader.read(_joints(2, 7))[0] == 2_000_000_007
