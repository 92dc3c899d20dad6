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


def test_deliver_does_what_inject_does_and_callbacks_can_be_timed(rclpy_context):
    from rclpy.node import Node
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String

    from legged_terrain.inprocess import InProcessBus

    class Relay(Node):
        def __init__(self, name):
            super().__init__(name, context=rclpy_context)
            self.out = self.create_publisher(String, 'b', 10)
            self.seen = []
            self.create_subscription(String, 'a', self.on_a, 10)
            self.create_subscription(String, 'b', lambda m: self.seen.append(m.data), 10)
            self.create_subscription(String, 'a', lambda d: self.seen.append(('raw', d)), 10,
                                     raw=True)

        def on_a(self, message):
            self.seen.append('a:' + message.data)
            self.out.publish(String(data=message.data.upper()))

    runs = []
    for name, send in (('by_inject', 'inject'), ('by_deliver', 'deliver')):
        relay = Relay(name)
        captured = []
        bus = InProcessBus([relay], on_publish=lambda p, c=captured: c.append(p.message.data),
                           timed=send == 'deliver')
        assert bus.readers('/a') == (True, True) and bus.readers('/b') == (True, False)
        for text in ('x', 'y'):
            message = String(data=text)
            data = serialize_message(message) if text == 'x' else None  # serialized if needed
            getattr(bus, send)('/a', message, data)
        runs.append((relay.seen, captured, bus.delivered))
        if send == 'deliver':
            assert bus.callback_times[('/a', name)][0] == 4  # two subscriptions of /a, twice
            assert bus.callback_times[('/b', name)][0] == 2
            assert all(seconds >= 0.0 for _, seconds in bus.callback_times.values())
        relay.destroy_node()
    assert runs[0] == runs[1]
    seen = runs[0][0]  # breadth first: both readers of /a, then what the relay published
    assert [seen[0], seen[1][0], seen[2], seen[3], seen[4][0], seen[5]] == [
        'a:x', 'raw', 'X', 'a:y', 'raw', 'Y']
    assert isinstance(seen[1][1], bytes) and isinstance(seen[4][1], bytes)


def test_a_node_may_publish_cdr_bytes(rclpy_context):
    """As over DDS: message readers get the decoded message, raw readers the bytes."""
    from rclpy.node import Node
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String

    from legged_terrain.inprocess import InProcessBus

    data = serialize_message(String(data='raw'))
    node = Node('bytes_node', context=rclpy_context)
    out = node.create_publisher(String, 'b', 10)
    seen, raw = [], []
    node.create_subscription(String, 'a', lambda _: out.publish(data), 10)
    node.create_subscription(String, 'b', lambda m: seen.append(m.data), 10)
    node.create_subscription(String, 'b', raw.append, 10, raw=True)
    captured = []
    bus = InProcessBus([node], on_publish=captured.append)
    bus.inject('/a', String(data='go'))
    assert seen == ['raw'] and raw == [data]
    assert captured[0].data == data and captured[0].message.data == 'raw'
    node.destroy_node()
