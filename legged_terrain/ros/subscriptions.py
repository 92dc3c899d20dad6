"""Raw sensor subscriptions that take every sample queued behind the one delivered.

At 2 kHz the cost of a sample in a Python node is mostly rclpy's executor, not the node: each
delivery is one wait on the wait set and one task: on a busy 2-core machine 180 to 195 us of CPU
per message, against 16 to 31 us when the callback takes the queued messages itself (``python
benchmarks/sensor_callback_benchmark.py``). A node that falls behind then never catches up and its
best-effort queue overflows: samples lost, input gaps. :func:`create_sensor_subscription` gives the
node one callback per burst instead: the executor delivers one message, and the callback takes up
to ``batch - 1`` more that already wait in the subscription's queue, through the subscription's
public handle (``Subscription.handle.take_message``, as rclpy's own ``wait_for_message`` takes its
message), each handed to the same handler in arrival order.

``batch`` bounds the work of one callback, so that the node's other subscriptions and timers
still run between bursts, and the skew between two streams taken this way stays below a join
window (the impedance estimator joins its two 2 kHz streams within ``join_window_s``: 200
samples, against a batch of 50).

On the in-process bus of ``legged-terrain process`` the node is in no executor and the bus hands
every message to the callback itself: nothing is taken then.
"""

from collections.abc import Callable

from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.subscription import Subscription

SENSOR_BATCH = 50
"""Most samples one callback handles (the delivered one and those queued behind it)."""


def create_sensor_subscription(node: Node, msg_type: type, topic: str,
                               handler: Callable[[bytes], None], qos_profile: QoSProfile,
                               batch: int = SENSOR_BATCH) -> Subscription:
    """Subscribe ``topic`` raw (CDR bytes); each callback handles up to ``batch`` samples.

    Args:
        node: the subscribing node.
        msg_type: the message class of the topic.
        topic: the topic name (relative names resolve in the node's namespace).
        handler: called with the CDR bytes of each sample, in arrival order.
        qos_profile: the subscription's QoS (qos.SENSOR or qos.SENSOR_RELIABLE).
        batch: most samples per callback, >= 1.
    """
    if batch < 1:
        raise ValueError(f'batch must be >= 1, got {batch}')
    subscription: Subscription | None = None

    def callback(data: bytes) -> None:
        handler(data)
        if node.executor is None or subscription is None:
            return      # the in-process bus delivers every message itself
        handle = subscription.handle
        for _ in range(batch - 1):
            with handle:
                taken = handle.take_message(msg_type, True)
            if taken is None:
                return
            handler(taken[0])

    subscription = node.create_subscription(msg_type, topic, callback, qos_profile, raw=True)
    return subscription


__all__ = ['SENSOR_BATCH', 'create_sensor_subscription']
