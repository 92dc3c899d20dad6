"""Run the graph's real nodes on recorded messages, in one process, without DDS.

The offline processor (``legged-terrain process``) must give exactly what the live graph gives
on the same bag. Rather than a second implementation of every node's glue, it builds the same
node objects and moves messages between them through an :class:`InProcessBus`: each message is
handed to the callbacks of the subscriptions on its topic, in order, and what a node publishes
is captured and handed on in turn, breadth first (as a single-threaded executor would run the
callbacks one after the other). Published messages are copied through CDR serialization, as DDS
would copy them, so a node that reuses a message object after publishing cannot change what
others received.

Nothing is spun: timers never fire (the nodes compute on message time, so no estimate depends
on them; their wall-time diagnostics are not needed offline).
"""

from collections import defaultdict, deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass

from rclpy.node import Node
from rclpy.serialization import deserialize_message, serialize_message

# Topics every rclpy node publishes on its own; never routed or captured.
_INFRASTRUCTURE = frozenset({'/parameter_events', '/rosout'})


@dataclass(frozen=True)
class Published:
    """One message published by a node on the bus.

    Attributes:
        topic: fully qualified topic name, e.g. ``/hade/impedance``.
        message: the message as subscribers received it (a deserialized copy).
        data: its CDR serialization (what a recorder would write).
        publisher_node: fully qualified name of the node that published it.
    """

    topic: str
    message: object
    data: bytes
    publisher_node: str


class InProcessBus:
    """Deliver messages between rclpy nodes synchronously and in order, without DDS."""

    def __init__(self, nodes: Iterable[Node],
                 on_publish: Callable[[Published], None] | None = None) -> None:
        """Attach to ``nodes``: route their subscriptions and capture their publishers.

        Args:
            nodes: the nodes of the graph, constructed but not spinning.
            on_publish: called with every message a node publishes (besides delivery to the
                subscribers on its topic), e.g. to record it.
        """
        self._subscriptions: dict[str, list] = defaultdict(list)
        self._queue: deque[tuple[str, object]] = deque()
        self._on_publish = on_publish
        self._draining = False
        self.delivered = 0
        for node in nodes:
            self.attach(node)

    def attach(self, node: Node) -> None:
        """Route ``node``'s subscriptions and capture its publishers from now on."""
        for subscription in node.subscriptions:
            self._subscriptions[subscription.topic_name].append(subscription)
        for publisher in node.publishers:
            if publisher.topic_name not in _INFRASTRUCTURE:
                self._capture(node, publisher)

    def detach(self, node: Node) -> None:
        """Stop delivering to ``node`` (before destroying it); its publishers stay captured."""
        handles = {id(subscription) for subscription in node.subscriptions}
        for topic, subscriptions in self._subscriptions.items():
            self._subscriptions[topic] = [s for s in subscriptions if id(s) not in handles]

    def _capture(self, node: Node, publisher) -> None:
        topic = publisher.topic_name
        message_type = publisher.msg_type
        node_name = node.get_fully_qualified_name()

        def publish(message) -> None:
            data = serialize_message(message)
            copy = deserialize_message(data, message_type)
            if self._on_publish is not None:
                self._on_publish(Published(topic, copy, data, node_name))
            self._queue.append((topic, copy))
            self._drain()

        # An instance attribute shadows Publisher.publish for this publisher only.
        publisher.publish = publish

    def subscribed_topics(self) -> set[str]:
        """Return the fully qualified topics some node of the bus subscribes to."""
        return set(self._subscriptions)

    def inject(self, topic: str, message: object) -> None:
        """Deliver ``message`` on ``topic`` and everything it causes, before returning."""
        self._queue.append((topic, message))
        self._drain()

    def _drain(self) -> None:
        """Run the subscribers of every queued message, breadth first; not re-entrant."""
        if self._draining:
            return  # a callback published: the running drain delivers it after the callback
        self._draining = True
        try:
            while self._queue:
                current_topic, current = self._queue.popleft()
                for subscription in self._subscriptions.get(current_topic, ()):
                    self.delivered += 1
                    subscription.callback(current)
        finally:
            self._draining = False


__all__ = ['InProcessBus', 'Published']
