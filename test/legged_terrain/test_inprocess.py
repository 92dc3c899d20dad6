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


def test_emit_groups_hands_quiet_runs_to_the_handler_with_the_same_effect(rclpy_context):
    """Groups of one message each, on a topic whose only reader has a quiet handler: the
    handler takes the leading quiet ones, the others go through the callback; recorded
    messages, the reader's state, its outputs and the delivery count as with emit()."""
    from rclpy.node import Node
    from rclpy.serialization import deserialize_message, serialize_message
    from std_msgs.msg import String

    from legged_terrain.inprocess import InProcessBus

    def text(data: bytes) -> str:
        return deserialize_message(data, String).data

    class Source(Node):
        def __init__(self, name):
            super().__init__(name, context=rclpy_context)
            self.out = self.create_publisher(String, 'a', 10)

    class Reader(Node):
        """'q...' only moves its clock on; anything else is echoed on /b."""

        def __init__(self, name):
            super().__init__(name, context=rclpy_context)
            self.clock, self.calls, self.handled = '', 0, 0
            self.out = self.create_publisher(String, 'b', 10)
            self.create_subscription(String, 'a', self.on_a, 10, raw=True)

        def on_a(self, data):
            self.calls += 1
            value = text(data)
            if value.startswith('q'):
                self.clock = value
            else:
                self.out.publish(String(data=value.upper()))

        def offline_quiet_runs(self):
            return {'/a': self.take}

        def take(self, datas, start):
            for k in range(start, len(datas)):
                value = text(datas[k])
                if not value.startswith('q'):
                    return k - start
                self.clock = value
                self.handled += 1
            return len(datas) - start

    words = [['q1'], ['q2'], ['x'], ['q3'], ['q4', 'q5'], ['q6'], ['y'], ['z']]
    results = []
    runs = []
    for way in ('emit', 'emit_groups', 'timed', 'runs'):
        source, reader = Source(f'source_{way}'), Reader(f'reader_{way}')
        captured = []

        class Recorded:   # what on_publish_run is given, as on_publish's Published
            def __init__(self, topic, data):
                self.topic, self.data = topic, data

        def on_run(topic, message_type, datas, captured=captured):
            assert message_type is String
            runs.append(len(datas))
            captured.extend(Recorded(topic, data) for data in datas)

        bus = InProcessBus([source, reader], on_publish=captured.append, timed=way == 'timed',
                           on_publish_run=on_run if way == 'runs' else None)
        groups = [[(source.out, serialize_message(String(data=w))) for w in group]
                  for group in words]
        if way == 'emit':
            for group in groups:
                bus.emit(group)
        else:
            bus.emit_groups(groups)
        results.append(([(p.topic, text(p.data)) for p in captured], reader.clock,
                         bus.delivered))
        if way in ('emit_groups', 'runs'):
            # q1 q2 taken at once, x by the callback, q3 taken, q4 q5 (one group) by the
            # callback, q6 taken, y and z by the callback.
            assert (reader.handled, reader.calls) == (4, 5)
        else:
            assert reader.handled == 0  # never without the handler, nor when timed
        source.destroy_node()
        reader.destroy_node()
    assert results[0] == results[1] == results[2] == results[3]
    assert runs == [2, 1, 1]   # q1 q2, q3, q6: one call a run taken
    recorded, clock, delivered = results[0]
    assert [t for _, t in recorded] == ['q1', 'q2', 'x', 'X', 'q3', 'q4', 'q5', 'q6', 'y', 'Y',
                                        'z', 'Z']
    assert clock == 'q6' and delivered == 9  # every message of /a (/b has no reader)


def test_a_topic_with_two_readers_has_no_quiet_runs(rclpy_context):
    from rclpy.node import Node
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String

    from legged_terrain.inprocess import InProcessBus

    class Reader(Node):
        def __init__(self, name):
            super().__init__(name, context=rclpy_context)
            self.seen = []
            self.pub = self.create_publisher(String, 'a', 10)
            self.create_subscription(String, 'a', self.seen.append, 10, raw=True)

        def offline_quiet_runs(self):
            return {'/a': self.take}

        def take(self, datas, start):
            raise AssertionError('a run handed over although the topic has two readers')

    first, second = Reader('first'), Reader('second')
    bus = InProcessBus([first, second])
    bus.emit_groups([[(first.pub, serialize_message(String(data='q')))]] * 3)
    assert len(first.seen) == len(second.seen) == 3   # each through its callback
    first.destroy_node()
    second.destroy_node()
