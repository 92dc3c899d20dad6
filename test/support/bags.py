"""Reading a bag's records and writing them again (altered) as a new bag."""

from legged_terrain.bag import bagio


def read_records(path) -> tuple[dict, list[tuple[str, int, bytes]]]:
    """Return the bag's topics (name -> TopicInfo) and its (topic, bag time ns, CDR) messages."""
    with bagio.BagReader(path) as reader:
        return reader.topics, [(m.topic, m.timestamp_ns, m.data) for m in reader.messages()]


def write_records(path, topics: dict, messages, definitions: dict | None = None,
                  storage: str = 'mcap'):
    """Write ``messages`` (topic, bag time ns, CDR) under ``topics`` (name -> TopicInfo) to a
    bag of ``storage`` at ``path``; return ``path``.

    ``definitions``: name -> (msgtype, (definition text, RIHS01 hash)) for a topic written under
    another type than its TopicInfo's.
    """
    definitions = definitions or {}
    with bagio.BagWriter(path, storage=storage) as writer:
        for name, info in topics.items():
            msgtype, definition = definitions.get(name, (info.msgtype, None))
            writer.add_topic(name, msgtype, info.qos, definition=definition)
        for message in messages:
            writer.write(*message)
    return path
