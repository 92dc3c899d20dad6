"""The in-process bus delivers in order, breadth first, with copy semantics, and no DDS."""

import pytest

pytestmark = pytest.mark.ros


def test_bus_routes_captures_and_copies(rclpy_context):
    from rclpy.node import Node
    from std_msgs.msg import String

    from legged_terrain.inprocess import InProcessBus

    class Relay(Node):
        def __init__(self):
            super().__init__('relay', context=rclpy_context)
            self.out = self.create_publisher(String, 'b', 10)
            self.scratch = String()
            self.create_subscription(String, 'a', self.on_a, 10)

        def on_a(self, message):
            # Reuse one message object and change it after publishing: receivers keep copies.
            self.scratch.data = message.data.upper()
            self.out.publish(self.scratch)
            self.scratch.data = 'mutated'

    class Sink(Node):
        def __init__(self):
            super().__init__('sink', context=rclpy_context)
            self.seen = []
            self.create_subscription(String, 'b', lambda m: self.seen.append(m.data), 10)
            self.create_subscription(String, 'a', lambda m: self.seen.append('a:' + m.data), 10)

    relay, sink = Relay(), Sink()
    captured = []
    bus = InProcessBus([relay, sink], on_publish=captured.append)
    assert bus.subscribed_topics() == {'/a', '/b'}
    for text in ('x', 'y'):
        bus.inject('/a', String(data=text))
    # Breadth first: both subscribers of /a run before the relay's output reaches /b.
    assert sink.seen == ['a:x', 'X', 'a:y', 'Y']
    assert [(p.topic, p.message.data, p.publisher_node) for p in captured] == [
        ('/b', 'X', '/relay'), ('/b', 'Y', '/relay')]
    assert all(isinstance(p.data, bytes) and p.data for p in captured)
    relay.destroy_node()
    sink.destroy_node()
