"""The offline fast path of the sensor streams: each message read once for every node.

Over the bus (``legged_terrain.offline.bus``) each raw subscription of a 2 kHz sensor topic gets
the CDR bytes and reads them itself: a foot wrench that two nodes take is read twice. Here the
bytes are read once, by the readers the nodes use (``legged_terrain.ros.cdr``,
``legged_terrain.ros.sensors``), and the values are handed to each node's handler of that
topic (its ``sample_handlers``, what its raw callback calls after reading), in the bus's
delivery order, with what they publish delivered after the last of them, as the bus does. So
the output is the same. A topic takes the bus's path when a subscriber has no handler, and a
message does when its bytes cannot be read (the node's raw callback then counts the drop).
"""

from collections.abc import Callable
from typing import Any

from legged_terrain.offline.bus import InProcessBus
from legged_terrain.ros.cdr import JointStateReader
from legged_terrain.ros.sensors import foot_wrench_from_raw

DECODERS: dict[str, Callable[[], Callable[[bytes], tuple[Any, ...]]]] = {
    'sensor_msgs/msg/JointState': lambda: JointStateReader().read,
    'geometry_msgs/msg/WrenchStamped': lambda: foot_wrench_from_raw,
}
"""A new reader of each sensor type (one per topic); its values are what the handlers take
(a wrench: stamp and force x, y, z in the sensor's unit, which each node's handler converts
with its ``legged_terrain.ros.sensors.ForceReading``)."""


class SampleRouter:
    """Deliver sensor messages to the nodes' handlers of decoded values, others to the bus.

    Attributes:
        routes: topic -> (reader, handlers in delivery order) for each topic on the fast path.
    """

    def __init__(self, bus: InProcessBus, msgtypes: dict[str, str]) -> None:
        """Plan the topics of ``msgtypes`` (topic -> ROS type name) of the nodes on ``bus``."""
        self.bus = bus
        self.routes: dict[str, tuple[Callable[[bytes], tuple[Any, ...]],
                                     list[Callable[..., None]]]] = {}
        for topic, msgtype in msgtypes.items():
            reader = DECODERS.get(msgtype)
            subscribers = bus.subscribers(topic)
            nodes = [node for _, _, node in subscribers]
            handlers = [getattr(node, 'sample_handlers', {}).get(topic) if raw else None
                        for _, raw, node in subscribers]
            if (reader is not None and handlers and all(handlers)
                    and len(set(map(id, nodes))) == len(nodes)):
                self.routes[topic] = (reader(), handlers)

    def deliver(self, topic: str, data: bytes, message_type: type) -> None:
        """Deliver the CDR ``data`` of one message on ``topic``, and all it causes."""
        route = self.routes.get(topic)
        if route is not None:
            decoder, handlers = route
            try:
                values = decoder(data)
            except Exception:  # noqa: BLE001 - unreadable: the nodes' raw callbacks count it
                pass
            else:
                self.bus.call(handlers, *values)
                return
        self.bus.inject(topic, data=data, message_type=message_type)


__all__ = ['DECODERS', 'SampleRouter']
