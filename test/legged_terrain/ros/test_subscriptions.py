"""Sensor subscriptions take a burst of queued samples in a few callbacks (real DDS)."""

import time

from geometry_msgs.msg import WrenchStamped
import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

from frog_terrain.nodes.feature_extractor import FeatureExtractorNode
from legged_terrain.ros import qos
from legged_terrain.ros.subscriptions import SENSOR_BATCH, create_sensor_subscription
from legged_terrain.ros.time import ns_to_stamp

pytestmark = pytest.mark.ros

BURST = 4 * SENSOR_BATCH   # 200 samples: 4 callbacks of SENSOR_BATCH
SPINS = 8                   # executor rounds allowed: one per sample would take 200


def _wrench(index: int) -> WrenchStamped:
    msg = WrenchStamped()
    msg.header.stamp = ns_to_stamp(10**9 + index * 2_000_000)
    msg.wrench.force.z = float(index)
    return msg


def _queue_burst(node: Node, topic: str, count: int) -> None:
    """Publish ``count`` wrenches reliably to ``topic`` and wait until they sit acknowledged in
    the subscriber's queue (nobody spins it meanwhile)."""
    publisher = node.create_publisher(WrenchStamped, topic, qos.SENSOR_RELIABLE)
    deadline = time.monotonic() + 15.0
    while publisher.get_subscription_count() < 1:
        assert time.monotonic() < deadline, f'no subscriber matched on {topic}'
        time.sleep(0.01)
    for index in range(count):
        publisher.publish(_wrench(index))
    assert publisher.wait_for_all_acked()


def _spin(executor: SingleThreadedExecutor, rounds: int) -> None:
    for _ in range(rounds):
        executor.spin_once(timeout_sec=0.2)


@pytest.mark.parametrize('batch, expected', [(SENSOR_BATCH, BURST), (1, SPINS)])
def test_a_queued_burst_is_taken_in_a_few_callbacks(rclpy_context, batch, expected):
    """SPINS executor rounds take the whole burst in batches; with batch 1, one per round."""
    from legged_terrain.ros.sensors import foot_force_from_raw

    node = Node('lt_burst_sub', namespace='/lt_subscriptions', context=rclpy_context)
    publisher_node = Node('lt_burst_pub', namespace='/lt_subscriptions', context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    try:
        forces: list[float] = []
        create_sensor_subscription(node, WrenchStamped, 'burst',
                                   lambda data: forces.append(foot_force_from_raw(data)[1]),
                                   qos.SENSOR_RELIABLE, batch=batch)
        executor.add_node(node)
        _queue_burst(publisher_node, 'burst', BURST)
        _spin(executor, SPINS)
        assert len(forces) == expected
        assert forces == [float(i) for i in range(expected)]   # in arrival order
    finally:
        executor.shutdown()
        node.destroy_node()
        publisher_node.destroy_node()


def test_batch_below_one_is_refused(rclpy_context):
    node = Node('lt_batch_zero', context=rclpy_context)
    try:
        with pytest.raises(ValueError, match='batch must be >= 1, got 0'):
            create_sensor_subscription(node, WrenchStamped, 'x', lambda data: None,
                                       qos.SENSOR, batch=0)
    finally:
        node.destroy_node()


def test_feature_extractor_takes_a_queued_burst(rclpy_context):
    """The FROG-I feature extractor takes every queued wrench of a burst in a few rounds."""
    extractor = FeatureExtractorNode(
        namespace='/lt_subscriptions_frog', context=rclpy_context,
        parameter_overrides=[Parameter('reliable_sensors', Parameter.Type.BOOL, True)])
    publisher_node = Node('lt_burst_pub', namespace='/lt_subscriptions_frog',
                          context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    try:
        executor.add_node(extractor)
        _queue_burst(publisher_node, 'rf/foot_wrench', BURST)
        _spin(executor, SPINS)
        assert extractor.received['rf/foot_wrench'] == BURST
    finally:
        executor.shutdown()
        extractor.destroy_node()
        publisher_node.destroy_node()
