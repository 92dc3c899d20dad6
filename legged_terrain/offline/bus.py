"""Move messages between the graph's real rclpy nodes in one process, without DDS.

The offline processor and the demo build the same node objects as the live graph
(``legged_terrain.graph``) and connect them here: each message is handed to the callbacks of
the subscriptions on its topic, in their order, and what a callback publishes is queued and
handed on after it, breadth first, as a SingleThreadedExecutor runs the callbacks one after the
other. As over DDS, a publication is serialized once (so a node that reuses a message object
after publishing cannot change what others received): raw subscriptions (``raw=True``) get
those CDR bytes, typed subscriptions one deserialized copy shared by all of them.

Nothing is spun and timers never fire: the nodes compute on message time.
"""

from collections import deque
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager

from rclpy.node import Node
from rclpy.serialization import deserialize_message, serialize_message

INFRASTRUCTURE_TOPICS = frozenset({'/parameter_events', '/rosout'})
"""Topics every rclpy node publishes on its own: never captured nor routed."""


class Published:
    """One publication on the bus: the message and its CDR bytes, each made once when needed.

    Attributes:
        topic: fully qualified topic name, e.g. ``/hade/impedance``.
        message_type: the rclpy message class.
        publisher_node: fully qualified name of the publishing node ('' when injected).
    """

    __slots__ = ('topic', 'message_type', 'publisher_node', '_data', '_message')

    def __init__(self, topic: str, message_type: type, message: object | None = None,
                 data: bytes | None = None, publisher_node: str = '') -> None:
        if message is None and data is None:
            raise ValueError(f'a publication on {topic} needs a message or its CDR bytes')
        self.topic = topic
        self.message_type = message_type
        self.publisher_node = publisher_node
        self._message = message
        self._data = data

    @property
    def data(self) -> bytes:
        """Return the CDR bytes, serialized from the message on first use."""
        if self._data is None:
            self._data = serialize_message(self._message)
        return self._data

    @property
    def message(self) -> object:
        """Return the message, deserialized from the CDR bytes on first use (then shared)."""
        if self._message is None:
            self._message = deserialize_message(self._data, self.message_type)
        return self._message


class InProcessBus:
    """Deliver messages between rclpy nodes synchronously, in order, breadth first."""

    def __init__(self, nodes: Iterable[Node] = (),
                 on_publish: Callable[[Published], None] | None = None) -> None:
        """Attach ``nodes``; call ``on_publish`` with every publication of theirs (to record it).

        ``undecodable`` counts, by (node name, topic), the messages its typed subscriptions did
        not get because their bytes could not be deserialized (a corrupt message in a bag).
        """
        self.on_publish = on_publish
        self.undecodable: dict[tuple[str, str], int] = {}
        self._routes: dict[str, list[tuple[Callable, bool, Node]]] = {}
        self._captured: set[int] = set()
        self._queue: deque[Published] = deque()
        self._draining = False
        for node in nodes:
            self.attach(node)

    def attach(self, node: Node) -> None:
        """Route ``node``'s subscriptions (after those attached before) and capture its publishers.

        Serialize each publication (call ``on_publish`` once, then deliver it) from now on.
        """
        for subscription in node.subscriptions:
            self._routes.setdefault(subscription.topic_name, []).append(
                (subscription.callback, bool(subscription.raw), node))
        for publisher in node.publishers:
            self._capture(node, publisher)

    def detach(self, node: Node) -> None:
        """Stop delivering to ``node`` (before destroying it); its publishers stay captured."""
        for routes in self._routes.values():
            routes[:] = [route for route in routes if route[2] is not node]

    @contextmanager
    def capturing(self) -> Iterator[None]:
        """Capture the publishers of the nodes built inside this block from their creation.

        A node may publish in its constructor (the gait adapter's latched safe default): built
        inside ``with bus.capturing():`` that message is captured too. Attach the nodes
        afterwards to route their subscriptions.
        """
        original = Node.create_publisher

        def create_publisher(node: Node, *args, **kwargs):
            publisher = original(node, *args, **kwargs)
            self._capture(node, publisher)
            return publisher

        Node.create_publisher = create_publisher
        try:
            yield
        finally:
            Node.create_publisher = original

    def _capture(self, node: Node, publisher) -> None:
        topic = publisher.topic_name
        if id(publisher) in self._captured or topic in INFRASTRUCTURE_TOPICS:
            return
        self._captured.add(id(publisher))
        message_type, name = publisher.msg_type, node.get_fully_qualified_name()

        def publish(message) -> None:
            # Serialized now, as DDS does: the node may reuse the object. Bytes are taken too.
            data = message if isinstance(message, bytes) else serialize_message(message)
            published = Published(topic, message_type, data=data, publisher_node=name)
            if self.on_publish is not None:
                self.on_publish(published)
            self._queue.append(published)
            self._drain()

        # An instance attribute shadows Publisher.publish for this publisher only.
        publisher.publish = publish

    def subscribed_topics(self) -> set[str]:
        """Return the fully qualified topics some attached node subscribes to."""
        return {topic for topic, routes in self._routes.items() if routes}

    def inject(self, topic: str, message: object | None = None, data: bytes | None = None,
               message_type: type | None = None) -> None:
        """Deliver a message on ``topic``, and everything it causes, before returning.

        Give the message object, its CDR bytes ``data`` with its ``message_type``, or both;
        raw subscriptions get the bytes, typed ones the object (each made from the other only
        when needed).
        """
        message_type = message_type or type(message)
        self._queue.append(Published(topic, message_type, message, data))
        self._drain()

    def subscribers(self, topic: str) -> list[tuple[Callable, bool, Node]]:
        """Return (callback, raw, node) of each subscription on ``topic``, in delivery order."""
        return list(self._routes.get(topic, ()))

    def call(self, handlers: Iterable[Callable[..., None]], *values: object) -> None:
        """Run ``handler(*values)`` for each of ``handlers`` as the subscribers of one message.

        As ``inject`` runs them: in order, and what they publish is delivered after the last
        of them. The offline processor's fast path: the handlers take a message's decoded values.
        """
        if self._draining:
            raise RuntimeError('InProcessBus.call from inside a callback')
        self._draining = True
        try:
            for handler in handlers:
                handler(*values)
        finally:
            self._draining = False
        if self._queue:
            self._drain()

    def _drain(self) -> None:
        """Run the subscribers of every queued publication, breadth first; not re-entrant."""
        if self._draining:
            return  # a callback published: the running drain delivers it after the callback
        self._draining = True
        try:
            while self._queue:
                published = self._queue.popleft()
                for callback, raw, node in self._routes.get(published.topic, ()):
                    if raw:
                        callback(published.data)
                        continue
                    try:
                        message = published.message
                    except Exception:  # noqa: BLE001 - a corrupt message is a counted drop
                        key = (node.get_name(), published.topic)
                        self.undecodable[key] = self.undecodable.get(key, 0) + 1
                        continue
                    callback(message)
        finally:
            self._draining = False
            self._queue.clear()


__all__ = ['INFRASTRUCTURE_TOPICS', 'InProcessBus', 'Published']
