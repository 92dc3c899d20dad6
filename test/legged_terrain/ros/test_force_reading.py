"""A foot's normal force is read in one place (legged_terrain.ros.sensors.ForceReading): the
description's axis, sign and N per unit, applied by every node that reads foot forces."""

import math
import struct
import time

import pytest

rclpy = pytest.importorskip('rclpy')
pytest.importorskip('legged_terrain_msgs')

from geometry_msgs.msg import WrenchStamped  # noqa: E402
from legged_terrain_msgs.msg import ContactState  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402

from hade_impedance.nodes.contact_detector import ContactDetectorNode  # noqa: E402
from legged_terrain.ros import qos  # noqa: E402
from legged_terrain.ros.sensors import (  # noqa: E402
    ForceReading,
    SampleError,
    foot_force_from_raw,
    foot_wrench_from_raw,
    force_readings,
)
from legged_terrain.ros.time import ns_to_stamp  # noqa: E402


def _wrench(ns: int, x: float, y: float, z: float) -> WrenchStamped:
    msg = WrenchStamped()
    msg.header.stamp = ns_to_stamp(ns)
    msg.wrench.force.x, msg.wrench.force.y, msg.wrench.force.z = x, y, z
    return msg


def test_a_reading_takes_its_axis_sign_and_scale_and_the_identity_is_force_z_bit_for_bit():
    assert ForceReading('x', -1, 0.01).normal_n(-2500.0, 7.0, 99.0) == pytest.approx(25.0)
    assert ForceReading('y', 1, 0.5).normal_n(1.0, 30.0, 2.0) == 15.0
    z = 0.1 + 0.2  # not a round number
    assert struct.pack('<d', ForceReading().normal_n(1.0, 2.0, z)) == struct.pack('<d', z)
    data = serialize_message(_wrench(5_000_000_123, -2500.0, 7.0, 99.0))
    assert foot_force_from_raw(data) == (5_000_000_123, 99.0)
    stamp, force = foot_force_from_raw(data, ForceReading('x', -1, 0.01))
    assert stamp == 5_000_000_123 and force == pytest.approx(25.0)
    assert foot_wrench_from_raw(data) == (5_000_000_123, -2500.0, 7.0, 99.0)
    with pytest.raises(SampleError, match=r'foot force\.x is nan') as caught:
        foot_force_from_raw(serialize_message(_wrench(1, math.nan, 0.0, 1.0)),
                            ForceReading('x'))
    assert caught.value.reason == 'non_finite'


def test_bad_readings_are_one_line_naming_the_parameter_and_the_leg():
    with pytest.raises(ValueError, match=r"^parameter force_axis: expected one of x, y, z, "
                                         r"got 'q' \(leg FR\)$"):
        force_readings({'force_axis': ['q']}, ['FR'])
    with pytest.raises(ValueError, match=r'^parameter force_sign: expected 1 or -1, got 2 '
                                         r'\(leg FL\)$'):
        force_readings({'force_sign': [1, 2]}, ['FR', 'FL'])
    with pytest.raises(ValueError, match=r'^parameter force_scale: expected one value or one per '
                                         r'leg \(2: FR, FL\), got 3$'):
        force_readings({'force_scale': [1.0, 2.0, 3.0]}, ['FR', 'FL'])
    with pytest.raises(ValueError, match=r'force_scale: expected a finite number > 0'):
        force_readings({'force_scale': [0.0]}, ['FR'])
    readings = force_readings({'force_axis': ['z', 'x'], 'force_scale': [0.1]}, ['FR', 'FL'])
    assert readings == {'FR': ForceReading('z', 1, 0.1), 'FL': ForceReading('x', 1, 0.1)}


def test_a_node_refuses_a_bad_force_parameter_naming_it(rclpy_context):
    with pytest.raises(ValueError, match=r"parameter force_axis: expected one of x, y, z, got "
                                         r"'up' \(leg hade\)"):
        ContactDetectorNode(context=rclpy_context, parameter_overrides=[
            Parameter('force_axis', Parameter.Type.STRING_ARRAY, ['up'])])


def _force_n(t_s: float) -> float:
    """Three stances of 0.3 s (half sines of 100 N) after 0.2 s in the air, 0.2 s apart."""
    for start in (0.2, 0.7, 1.2):
        if start <= t_s < start + 0.3:
            return 100.0 * math.sin(math.pi * (t_s - start) / 0.3)
    return 0.0


def test_a_foot_on_minus_x_in_centinewtons_gives_the_contacts_of_a_foot_on_z_in_newtons(
        rclpy_context):
    # Over DDS: leg 'a' publishes newtons on +z, leg 'b' the same force in 0.01 N counts on -x
    # (with a tangential force on z); the detector reads each with its own reading.
    common = [Parameter('legs', Parameter.Type.STRING_ARRAY, ['a', 'b']),
              Parameter('force_axis', Parameter.Type.STRING_ARRAY, ['z', 'x']),
              Parameter('force_sign', Parameter.Type.INTEGER_ARRAY, [1, -1]),
              Parameter('force_scale', Parameter.Type.DOUBLE_ARRAY, [1.0, 0.01]),
              Parameter('initial_phase', Parameter.Type.STRING, 'swing'),
              Parameter('offset_known', Parameter.Type.BOOL, True),
              Parameter('min_threshold_n', Parameter.Type.DOUBLE, 10.0),
              Parameter('reliable_sensors', Parameter.Type.BOOL, True)]
    node = ContactDetectorNode(context=rclpy_context, parameter_overrides=common)
    driver = rclpy.create_node('force_reading_driver', context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    executor.add_node(driver)
    got = {'a': [], 'b': []}
    for leg in got:
        driver.create_subscription(ContactState, f'{leg}/contact',
                                   lambda m, leg=leg: got[leg].append(m), qos.EVENTS)
    pubs = {leg: driver.create_publisher(WrenchStamped, f'{leg}/foot_wrench',
                                         qos.SENSOR_RELIABLE) for leg in got}
    try:
        end = time.monotonic() + 10.0
        while time.monotonic() < end and not all(
                p.get_subscription_count() for p in pubs.values()):
            executor.spin_once(timeout_sec=0.01)
        for i in range(int(1.7 * 500)):
            ns = 1_000_000_000 + i * 2_000_000
            f = _force_n(i / 500.0)
            pubs['a'].publish(_wrench(ns, 0.2 * f, 0.0, f))
            pubs['b'].publish(_wrench(ns, -f / 0.01, 0.0, 0.3 * f + 40.0))
            if i % 20 == 0:
                executor.spin_once(timeout_sec=0.0)
        # until both legs have seen their three touchdowns and nothing came for 0.5 s
        end, quiet, seen = time.monotonic() + 15.0, time.monotonic() + 0.5, (0, 0)
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.01)
            if (len(got['a']), len(got['b'])) != seen:
                seen, quiet = (len(got['a']), len(got['b'])), time.monotonic() + 0.5
            touchdowns = [sum(m.phase == ContactState.PHASE_COLLIDING for m in got[leg])
                          for leg in got]
            if time.monotonic() > quiet and min(touchdowns) >= 3:
                break
    finally:
        executor.shutdown()
        node.destroy_node()
        driver.destroy_node()
    events = {leg: [(m.phase, m.header.stamp.sec, m.header.stamp.nanosec) for m in msgs]
              for leg, msgs in got.items()}
    assert sum(phase == ContactState.PHASE_COLLIDING for phase, _, _ in events['a']) == 3
    assert events['b'] == events['a']
