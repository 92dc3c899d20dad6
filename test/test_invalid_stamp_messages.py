"""Message-object inputs with a nanosec field of 10^9, over real DDS: counted, not raised.

The impedance estimator's ``<leg>/foot_position`` (penetration_source 'topic') and the
feature extractor's ``<leg>/contact`` (touchdown_source 'contact', header and touchdown stamps)
are rclpy messages, converted with ``stamp_to_ns``: a stamp it refuses is the drop
'invalid_stamp', and a callback never raises (it would raise out of ``spin_once``).
"""

import time

from builtin_interfaces.msg import Time
from geometry_msgs.msg import PointStamped
from legged_terrain_msgs.msg import ContactState
import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

from frog_terrain.nodes.feature_extractor import FeatureExtractorNode
from hade_impedance.nodes.impedance_estimator import ImpedanceEstimatorNode
from legged_terrain.ros import qos

pytestmark = pytest.mark.ros


def _deliver(context, node: Node, publisher_node: Node, messages: list[tuple[str, object]],
             qos_profile) -> None:
    """Publish (topic, message) to ``node`` over DDS and spin it until they are handled."""
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        publishers = {topic: publisher_node.create_publisher(type(msg), topic, qos_profile)
                      for topic, msg in messages}
        deadline = time.monotonic() + 15.0
        while any(p.get_subscription_count() < 1 for p in publishers.values()):
            assert time.monotonic() < deadline, 'the node never subscribed'
            time.sleep(0.01)
        for topic, msg in messages:
            publishers[topic].publish(msg)
        for publisher in publishers.values():
            assert publisher.wait_for_all_acked()
        for _ in range(10):
            executor.spin_once(timeout_sec=0.05)
    finally:
        executor.shutdown()


def test_foot_position_stamp_past_a_second_is_counted(rclpy_context):
    namespace = '/lt_invalid_stamp_position'
    node = ImpedanceEstimatorNode(namespace=namespace, context=rclpy_context,
                                  parameter_overrides=[
                                      Parameter('penetration_source', value='topic'),
                                      Parameter('reliable_sensors', value=True)])
    publisher_node = Node('lt_invalid_stamp_pub', namespace=namespace, context=rclpy_context)
    try:
        messages = []
        for nanosec in (0, 10**9, 2 * 10**6, 2**32 - 1):
            msg = PointStamped()
            msg.header.stamp = Time(sec=1, nanosec=nanosec)
            msg.point.z = -0.001
            messages.append(('hade/foot_position', msg))
        _deliver(rclpy_context, node, publisher_node, messages, qos.SENSOR_RELIABLE)
        assert node.drops.counts.get('invalid_stamp') == 2, node.drops.counts
    finally:
        node.destroy_node()
        publisher_node.destroy_node()


def test_contact_stamps_past_a_second_are_counted(rclpy_context):
    namespace = '/lt_invalid_stamp_contact'
    node = FeatureExtractorNode(namespace=namespace, context=rclpy_context,
                                parameter_overrides=[
                                    Parameter('touchdown_source', value='contact')])
    publisher_node = Node('lt_invalid_stamp_pub', namespace=namespace, context=rclpy_context)
    leg = node.config.legs[0]
    try:
        messages = []
        for header_ns, touchdown_ns in ((10**9, 5), (5, 10**9), (2**32 - 1, 2**32 - 1)):
            msg = ContactState(phase=ContactState.PHASE_COLLIDING, step_index=1)
            msg.header.stamp = Time(sec=2, nanosec=header_ns)
            msg.touchdown_stamp = Time(sec=2, nanosec=touchdown_ns)
            messages.append((f'{leg}/contact', msg))
        _deliver(rclpy_context, node, publisher_node, messages, qos.EVENTS)
        assert node.drops.counts.get('invalid_stamp') == 3, node.drops.counts
    finally:
        node.destroy_node()
        publisher_node.destroy_node()
