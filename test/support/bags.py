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


def flipped_copy(bag, out, rank: int = 2):
    """Copy the MCAP bag directory ``bag`` to ``out`` with one bit flipped in its chunk
    ``rank`` (in file order); return (``out``, the chunk's offset).

    The bit is the first from the chunk's middle whose flip its compression does not detect
    (a zstd frame carries no checksum): only the chunk's CRC tells, as with the audit's copy
    of bags/hade_box (one bit of chunk 3 flipped, issue 19).
    """
    import io
    import shutil

    from mcap.reader import make_reader

    shutil.copytree(bag, out)
    (storage,) = out.glob('*.mcap')
    with storage.open('rb') as stream:
        chunk = sorted(make_reader(stream).get_summary().chunk_indexes,
                       key=lambda c: c.chunk_start_offset)[rank]
    data = bytearray(storage.read_bytes())
    for where in range(chunk.chunk_start_offset + chunk.chunk_length // 2,
                       chunk.chunk_start_offset + chunk.chunk_length):
        data[where] ^= 0x08
        try:
            bagio.read_chunk(io.BytesIO(bytes(data)), chunk, 'copy')
        except bagio.BagError as error:
            if 'fails its CRC check' in str(error):
                storage.write_bytes(bytes(data))
                return out, chunk.chunk_start_offset
        data[where] ^= 0x08
    raise AssertionError(f'no bit of chunk {rank} of {bag} flips undetected by its compression')
