"""The in-process bus delivers in order, breadth first, with copy semantics, and no DDS."""

import pytest

pytestmark = pytest.mark.ros


def test_bus_routes_captures_and_copies(rclpy_context):
    from rclpy.node import Node
    from std_msgs.msg import String

    from legged_terrain.offline.bus import InProcessBus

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
    bus.detach(sink)
    bus.inject('/a', String(data='z'))
    assert sink.seen == ['a:x', 'X', 'a:y', 'Y'] and len(captured) == 3
    relay.destroy_node()
    sink.destroy_node()


def test_raw_readers_get_bytes_typed_readers_one_shared_copy(rclpy_context):
    """As over DDS, and whether a node publishes a message or CDR bytes."""
    from rclpy.node import Node
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String

    from legged_terrain.offline.bus import InProcessBus

    data = serialize_message(String(data='raw'))
    node = Node('bytes_node', context=rclpy_context)
    out = node.create_publisher(String, 'b', 10)
    typed, raw = [], []
    node.create_subscription(String, 'a', lambda _: out.publish(data), 10)
    node.create_subscription(String, 'b', typed.append, 10)
    node.create_subscription(String, 'b', typed.append, 10)
    node.create_subscription(String, 'b', raw.append, 10, raw=True)
    captured = []
    bus = InProcessBus([node], on_publish=captured.append)
    bus.inject('/a', data=serialize_message(String(data='go')), message_type=String)
    assert [m.data for m in typed] == ['raw', 'raw'] and typed[0] is typed[1]
    assert raw == [data]
    assert captured[0].data == data and captured[0].message.data == 'raw'
    node.destroy_node()


def test_undecodable_bytes_are_counted_for_typed_readers_and_raw_readers_still_get_them(
        rclpy_context):
    from rclpy.node import Node
    from std_msgs.msg import String

    from legged_terrain.offline.bus import InProcessBus

    node = Node('reader', context=rclpy_context)
    typed, raw = [], []
    node.create_subscription(String, 'a', typed.append, 10)
    node.create_subscription(String, 'a', raw.append, 10, raw=True)
    bus = InProcessBus([node])
    garbage = b'\x00\x01\x00\x00\xff\xff'
    bus.inject('/a', data=garbage, message_type=String)
    assert typed == [] and raw == [garbage]
    assert bus.undecodable == {('reader', '/a'): 1}
    with pytest.raises(ValueError, match='needs a message'):
        bus.inject('/a', message_type=String)
    node.destroy_node()


def test_capturing_records_what_a_node_publishes_while_it_is_built(rclpy_context):
    from rclpy.node import Node
    from std_msgs.msg import String

    from legged_terrain.offline.bus import InProcessBus

    class Latched(Node):
        def __init__(self):
            super().__init__('latched', context=rclpy_context)
            self.create_publisher(String, 'state', 1).publish(String(data='initial'))

    captured = []
    bus = InProcessBus(on_publish=captured.append)
    original = Node.create_publisher
    with bus.capturing():
        node = Latched()
    bus.attach(node)   # the publisher is not captured twice
    assert [(p.topic, p.message.data) for p in captured] == [('/state', 'initial')]
    assert Node.create_publisher is original   # given back
    node.destroy_node()
