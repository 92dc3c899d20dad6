"""Run the graph's real nodes on recorded messages, in one process, without DDS.

The offline processor (``legged-terrain process``) must give exactly what the live graph gives
on the same bag. Rather than a second implementation of every node's glue, it builds the same
node objects and moves messages between them through an :class:`InProcessBus`: each message is
handed to the callbacks of the subscriptions on its topic, in order, and what a node publishes
is captured and handed on in turn, breadth first (as a single-threaded executor would run the
callbacks one after the other). Published messages are serialized to CDR when published, as DDS
does, so a node that reuses a message object after publishing cannot change what others
received; the copy is deserialized once, on first use, and shared by its readers.

Nothing is spun: timers never fire (the nodes compute on message time, so no estimate depends
on them; their wall-time diagnostics are not needed offline).
"""

from collections import defaultdict, deque
from collections.abc import Callable, Iterable, Iterator, Sequence
from contextlib import contextmanager
import time

from rclpy.node import Node
from rclpy.serialization import deserialize_message, serialize_message

# Topics every rclpy node publishes on its own; never routed or captured.
_INFRASTRUCTURE = frozenset({'/parameter_events', '/rosout'})


class Published:
    """One message published by a node on the bus.

    Attributes:
        topic: fully qualified topic name, e.g. ``/hade/impedance``.
        data: its CDR serialization (what a recorder would write).
        message_type: the rclpy message class.
        publisher_node: fully qualified name of the node that published it ('' when injected).
        message: the message as subscribers receive it: a copy deserialized from ``data`` on
            first use (shared by every reader of this publication; none of ours mutates input).
    """

    __slots__ = ('topic', 'data', 'message_type', 'publisher_node', '_message')

    def __init__(self, topic: str, data: bytes | None, message_type: type,
                 publisher_node: str = '', message: object | None = None) -> None:
        self.topic = topic
        self.data = data
        self.message_type = message_type
        self.publisher_node = publisher_node
        self._message = message

    @property
    def message(self) -> object:
        """Return the message, deserialized from ``data`` on first use."""
        if self._message is None:
            self._message = deserialize_message(self.data, self.message_type)
        return self._message

    def serialized(self) -> bytes:
        """Return ``data``, serializing the message on first use when it was injected."""
        if self.data is None:
            self.data = serialize_message(self._message)
        return self.data


class InProcessBus:
    """Deliver messages between rclpy nodes synchronously and in order, without DDS."""

    def __init__(self, nodes: Iterable[Node] = (),
                 on_publish: Callable[[Published], None] | None = None,
                 timed: bool = False,
                 on_publish_run: Callable[[str, type, list[bytes]], None] | None = None) -> None:
        """Attach to ``nodes``: route their subscriptions and capture their publishers.

        Args:
            nodes: the nodes of the graph, constructed but not spinning.
            on_publish: called with every message a node publishes (besides delivery to the
                subscribers on its topic), e.g. to record it.
            on_publish_run: called instead of ``on_publish`` for each run of messages taken
                at once (:meth:`emit_groups`) with (topic, message type, their CDR bytes);
                default: ``on_publish`` for each.
            timed: measure each subscription's callbacks (``callback_times``); for benchmarks,
                it costs two clock reads per delivery.
        """
        self._subscriptions: dict[str, list] = defaultdict(list)
        self._owners: dict[int, Node] = {}   # each subscription's node, by id
        self.timed = timed
        self.callback_times: dict[tuple[str, str], list[float]] = {}
        """With ``timed``: (topic, node name) -> [calls, seconds in the callback and what it
        published on the way (serializing, recording; not the readers of what it published)]."""
        self._routes: dict[str, tuple[tuple[Callable, bool], ...]] = {}
        self._quiet: dict[str, Callable] = {}
        self._publishing: dict[int, tuple[str, type, str]] = {}
        self._queue: deque[Published] = deque()
        self._on_publish = on_publish
        self._on_publish_run = on_publish_run
        self._draining = False
        self._captured: set[int] = set()
        self.delivered = 0
        for node in nodes:
            self.attach(node)

    def attach(self, node: Node) -> None:
        """Route ``node``'s subscriptions and capture its publishers from now on."""
        for subscription in node.subscriptions:
            self._subscriptions[subscription.topic_name].append(subscription)
            self._owners[id(subscription)] = node
        self._route()
        for publisher in node.publishers:
            if publisher.topic_name not in _INFRASTRUCTURE:
                self._capture(node, publisher)

    def detach(self, node: Node) -> None:
        """Stop delivering to ``node`` (before destroying it); its publishers stay captured."""
        handles = {id(subscription) for subscription in node.subscriptions}
        for topic, subscriptions in self._subscriptions.items():
            self._subscriptions[topic] = [s for s in subscriptions if id(s) not in handles]
        self._route()

    def _route(self) -> None:
        # (callback, raw) of each topic's subscriptions, in order, looked up once per message.
        self._routes = {topic: tuple((self._timer(topic, s), bool(s.raw)) for s in subscriptions)
                        for topic, subscriptions in self._subscriptions.items()}
        # The topics whose only reader takes runs of messages quietly (see emit_groups); not
        # when timed: every message then goes through its callback.
        self._quiet = {}
        for topic, subscriptions in self._subscriptions.items():
            if self.timed or len(subscriptions) != 1 or not subscriptions[0].raw:
                continue
            node = self._owners[id(subscriptions[0])]
            handler = (node.offline_quiet_runs().get(topic)
                       if hasattr(node, 'offline_quiet_runs') else None)
            if handler is not None:
                self._quiet[topic] = handler

    def _timer(self, topic: str, subscription) -> Callable:
        callback = subscription.callback
        if not self.timed:
            return callback
        tally = self.callback_times.setdefault(
            (topic, self._owners[id(subscription)].get_name()), [0, 0.0])
        clock = time.perf_counter

        def timed(message) -> None:
            began = clock()
            try:
                callback(message)
            finally:
                tally[0] += 1
                tally[1] += clock() - began

        return timed

    @contextmanager
    def capturing(self) -> Iterator[None]:
        """Capture the publishers of nodes constructed inside this block from their creation.

        A node may publish in its constructor (a latched initial state, as the gait adapter's
        safe default): built inside ``with bus.capturing():`` that message is captured too.
        Attach the nodes afterwards to route their subscriptions.
        """
        original = Node.create_publisher
        bus = self

        def create_publisher(node, *args, **kwargs):
            publisher = original(node, *args, **kwargs)
            if publisher.topic_name not in _INFRASTRUCTURE:
                bus._capture(node, publisher)
            return publisher

        Node.create_publisher = create_publisher
        try:
            yield
        finally:
            Node.create_publisher = original

    def _capture(self, node: Node, publisher) -> None:
        if id(publisher) in self._captured:
            return
        self._captured.add(id(publisher))
        topic = publisher.topic_name
        message_type = publisher.msg_type
        node_name = node.get_fully_qualified_name()
        self._publishing[id(publisher)] = (topic, message_type, node_name)

        def publish(message) -> None:
            # Serialized at once: what subscribers get cannot change if the node reuses the
            # message object after publishing. A node may publish CDR bytes, as over DDS.
            data = message if isinstance(message, bytes) else serialize_message(message)
            published = Published(topic, data, message_type, node_name)
            if self._on_publish is not None:
                self._on_publish(published)
            self._queue.append(published)
            self._drain()

        # An instance attribute shadows Publisher.publish for this publisher only.
        publisher.publish = publish

    def subscribed_topics(self) -> set[str]:
        """Return the fully qualified topics some node of the bus subscribes to."""
        return set(self._subscriptions)

    def readers(self, topic: str) -> tuple[bool, bool]:
        """Return whether ``topic`` has (message readers, raw readers taking CDR bytes)."""
        routes = self._routes.get(topic, ())
        return any(not raw for _, raw in routes), any(raw for _, raw in routes)

    def inject(self, topic: str, message: object, data: bytes | None = None) -> None:
        """Deliver ``message`` on ``topic`` and everything it causes, before returning.

        ``data``, the message's CDR bytes when known, goes to raw subscriptions (those created
        with ``raw=True`` take serialized messages); it is serialized when needed otherwise.
        """
        self._queue.append(Published(topic, data, type(message), '', message))
        self._drain()

    def deliver(self, topic: str, message: object | None, data: bytes | None) -> None:
        """Do what ``inject(topic, message, data)`` does, without queueing the message itself.

        For the offline processor's loop: when the bus is idle, the injected message would be
        the first taken from the queue, so its subscribers are called here directly, then what
        they published is drained. ``message`` may be None when the topic has only raw readers
        (see :meth:`readers`); ``data`` is serialized from ``message`` when a raw reader needs
        it and it is None.
        """
        if self._draining or self._queue:
            self.inject(topic, message, data)
            return
        routes = self._routes.get(topic)
        if not routes:
            return
        self._draining = True
        try:
            for callback, raw in routes:
                self.delivered += 1
                if not raw:
                    callback(message)
                else:
                    if data is None:
                        data = serialize_message(message)
                    callback(data)
        finally:
            self._draining = False
        if self._queue:
            self._drain()

    def emit(self, items: Iterable[tuple[object, object]]) -> None:
        """Publish ``items`` ((publisher, message or CDR bytes), ...) as one callback would.

        For the offline processor's batches: what the callbacks of one input message published,
        computed for a whole batch at once, is handed on here, message by message, in the
        order the callbacks would have published it; the publications are queued together and
        then drained breadth first, as :meth:`deliver` does after an input's callbacks.
        """
        if self._draining or self._queue:
            raise RuntimeError('emit() is called only when the bus is idle')
        self._draining = True
        try:
            for publisher, message in items:
                publisher.publish(message)
        finally:
            self._draining = False
        if self._queue:
            self._drain()

    def emit_groups(self, groups: Sequence[Sequence[tuple[object, object]]]) -> None:
        """Do :meth:`emit` of each of ``groups`` in turn, taking quiet runs at once.

        A run of groups of one message each, CDR bytes from one publisher, on a topic whose one
        reader takes runs (a raw subscription whose node's ``offline_quiet_runs()`` has a
        handler ``take(datas, start) -> count`` for it: it takes, as its callback would, the
        leading messages that change nothing but its message time, and publishes nothing for
        them) is handed to that handler: the messages it takes are recorded (``on_publish``)
        and counted as delivered, without a callback each; the one it stops at is emitted as
        usual, and the handler is given the rest. The same effect as emitting each group.
        """
        if self._draining or self._queue:
            raise RuntimeError('emit_groups() is called only when the bus is idle')
        quiet, publishing = self._quiet, self._publishing
        i, count = 0, len(groups)
        while i < count:
            group = groups[i]
            if quiet and len(group) == 1:
                publisher, message = group[0]
                info = publishing.get(id(publisher))
                if info is not None and info[0] in quiet and isinstance(message, bytes):
                    end = i + 1
                    while (end < count and len(groups[end]) == 1
                           and groups[end][0][0] is publisher
                           and isinstance(groups[end][0][1], bytes)):
                        end += 1
                    self._emit_quiet(publisher, info, [g[0][1] for g in groups[i:end]])
                    i = end
                    continue
            self.emit(group)
            i += 1

    def _emit_quiet(self, publisher, info: tuple[str, type, str], datas: list[bytes]) -> None:
        topic, message_type, node_name = info
        take = self._quiet[topic]
        on_publish = self._on_publish
        done, count = 0, len(datas)
        while done < count:
            taken = take(datas, done)
            if taken:
                if self._on_publish_run is not None:
                    self._on_publish_run(topic, message_type, datas[done:done + taken])
                elif on_publish is not None:
                    for data in datas[done:done + taken]:
                        on_publish(Published(topic, data, message_type, node_name))
            self.delivered += taken
            done += taken
            if done < count:
                self.emit([(publisher, datas[done])])
                done += 1

    def _drain(self) -> None:
        """Run the subscribers of every queued message, breadth first; not re-entrant."""
        if self._draining:
            return  # a callback published: the running drain delivers it after the callback
        self._draining = True
        try:
            while self._queue:
                published = self._queue.popleft()
                for callback, raw in self._routes.get(published.topic, ()):
                    self.delivered += 1
                    if raw:
                        callback(published.serialized())
                    else:
                        callback(published.message)
        finally:
            self._draining = False


__all__ = ['InProcessBus', 'Published']
