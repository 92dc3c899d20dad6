"""Write an MCAP file as the ``mcap`` package's ``Writer`` does, with a faster message path.

``legged-terrain process`` writes every derived message into its output bag: a few hundred per
second of a HADE bag, most of them provisional impedance estimates. Through ``mcap``'s
``Writer.add_message`` each one builds a ``Message`` record object and writes it field by
field (about 3.7 us); at the end of a chunk its message index is written entry by entry.
:class:`McapWriter` appends each message record with one ``struct`` call to the chunk being
built and writes the message indexes with one call per channel. Everything else (the header,
schemas, channels, chunks, metadata, the summary and the footer) is written with ``mcap``'s
own record classes, in its order, so that the file is byte for byte the one ``mcap``'s
``Writer`` writes for the same calls with the same options (chunks of ``chunk_size``,
uncompressed or zstd, every index, statistics and summary offsets, CRCs of the chunks and of
the summary, no data section CRC): ``test/legged_terrain/test_mcap_writer.py`` compares both.

Pure Python (``mcap``, ``zstandard``), no ROS.
"""

from collections.abc import Mapping
import struct
from typing import IO, Any
import zlib

from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)
from mcap.writer import LIBRARY_IDENTIFIER, MCAP0_MAGIC
import zstandard

_MESSAGE = struct.Struct('<BQHIQQ')
"""A message record's opcode, length and fixed fields: channel, sequence, log and publish time."""
_INDEX_HEAD = struct.Struct('<BQHI')
"""A message index record's opcode, length, channel and byte length of its entries."""


class McapWriter:
    """Write MCAP to a binary ``stream``, chunked (uncompressed or zstd) with every index.

    The methods ``mcap.writer.Writer`` has for these, with the same arguments and results:
    ``start``, ``register_schema``, ``register_channel``, ``add_message``, ``add_metadata``,
    ``flush`` (ends the chunk being built) and ``finish`` (does not close ``stream``).
    """

    def __init__(self, stream: IO[bytes], chunk_size: int = 1024 * 1024,
                 compress: bool = False) -> None:
        self._stream = stream
        self._chunk_size = chunk_size
        self._compress = compress
        self._schemas: dict[int, Schema] = {}
        self._channels: dict[int, Channel] = {}
        self._chunk_indexes: list[ChunkIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._message_count = 0
        self._channel_counts: dict[int, int] = {}
        self._start_time = 0
        self._end_time = 0
        self._chunk_count = 0
        self._metadata_count = 0
        # The chunk being built: its records, and each channel's (log time, offset) pairs.
        self._chunk = bytearray()
        self._chunk_messages = 0
        self._chunk_start = 0
        self._chunk_end = 0
        self._indexes: dict[int, list[int]] = {}

    # -- as mcap.writer.Writer

    def start(self, profile: str = '', library: str = LIBRARY_IDENTIFIER) -> None:
        """Write the magic and the header."""
        self._stream.write(MCAP0_MAGIC)
        self._write_record(Header(profile, library))

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        """Add a schema (written into the chunk being built); return its id (1, 2, ...)."""
        schema = Schema(id=len(self._schemas) + 1, data=data, encoding=encoding, name=name)
        self._schemas[schema.id] = schema
        self._chunk += _record(schema)
        self._maybe_finish_chunk()
        return schema.id

    def register_channel(self, topic: str, message_encoding: str, schema_id: int,
                         metadata: Mapping[str, str] | None = None) -> int:
        """Add a channel (written into the chunk being built); return its id (1, 2, ...)."""
        channel = Channel(id=len(self._channels) + 1, topic=topic,
                          message_encoding=message_encoding, schema_id=schema_id,
                          metadata=dict(metadata or {}))
        self._channels[channel.id] = channel
        self._chunk += _record(channel)
        self._maybe_finish_chunk()
        return channel.id

    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int,
                    sequence: int = 0) -> None:
        """Append one message record to the chunk being built."""
        if self._message_count == 0:
            self._start_time = log_time
        elif log_time < self._start_time:
            self._start_time = log_time
        if log_time > self._end_time:
            self._end_time = log_time
        self._channel_counts[channel_id] = self._channel_counts.get(channel_id, 0) + 1
        self._message_count += 1
        chunk = self._chunk
        if self._chunk_messages == 0:
            self._chunk_start = log_time
        elif log_time < self._chunk_start:
            self._chunk_start = log_time
        if log_time > self._chunk_end:
            self._chunk_end = log_time
        entries = self._indexes.get(channel_id)
        if entries is None:
            entries = self._indexes[channel_id] = []
        entries += (log_time, len(chunk))
        self._chunk_messages += 1
        chunk += _MESSAGE.pack(Opcode.MESSAGE, 22 + len(data), channel_id, sequence, log_time,
                               publish_time)
        chunk += data
        if len(chunk) > self._chunk_size:
            self._finish_chunk()

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        """Write a metadata record (after the chunks written so far) and index it."""
        self._metadata_count += 1
        offset = self._stream.tell()
        record = _record(Metadata(name=name, metadata=dict(data)))
        self._stream.write(record)
        self._metadata_indexes.append(MetadataIndex(offset=offset, length=len(record),
                                                    name=name))

    def flush(self) -> None:
        """Write the chunk being built, if it holds messages, and flush the stream."""
        self._finish_chunk()
        self._stream.flush()

    def finish(self) -> None:
        """Write the last chunk, the data end, the summary, the footer and the magic."""
        self._finish_chunk()
        self._write_record(DataEnd(0))
        summary_start = self._stream.tell()
        summary = bytearray()
        offsets = []

        def group(opcode: int, records) -> None:
            start = len(summary)
            for item in records:
                summary.extend(_record(item))
            offsets.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + start,
                                         group_length=len(summary) - start))

        group(Opcode.SCHEMA, self._schemas.values())
        group(Opcode.CHANNEL, self._channels.values())
        group(Opcode.STATISTICS, [Statistics(
            attachment_count=0, channel_count=len(self._channels),
            channel_message_counts=dict(self._channel_counts), chunk_count=self._chunk_count,
            message_count=self._message_count, metadata_count=self._metadata_count,
            message_start_time=self._start_time, message_end_time=self._end_time,
            schema_count=len(self._schemas))])
        group(Opcode.CHUNK_INDEX, self._chunk_indexes)
        group(Opcode.ATTACHMENT_INDEX, [])
        group(Opcode.METADATA_INDEX, self._metadata_indexes)
        summary_offset_start = summary_start + len(summary)
        for offset in offsets:
            summary.extend(_record(offset))
        crc = zlib.crc32(summary)
        crc = zlib.crc32(struct.pack('<BQQQ', Opcode.FOOTER, 8 + 8 + 4,
                                     summary_start if summary else 0, summary_offset_start), crc)
        self._stream.write(summary)
        self._write_record(Footer(summary_start=summary_start if summary else 0,
                                  summary_offset_start=summary_offset_start, summary_crc=crc))
        self._stream.write(MCAP0_MAGIC)

    # -- chunks

    def _maybe_finish_chunk(self) -> None:
        if len(self._chunk) > self._chunk_size:
            self._finish_chunk()

    def _finish_chunk(self) -> None:
        if self._chunk_messages == 0:
            return
        self._chunk_count += 1
        data = bytes(self._chunk)
        compressed = zstandard.compress(data) if self._compress else data
        chunk = Chunk(compression='zstd' if self._compress else '', data=compressed,
                      message_start_time=self._chunk_start, message_end_time=self._chunk_end,
                      uncompressed_crc=zlib.crc32(data), uncompressed_size=len(data))
        chunk_start = self._stream.tell()
        chunk_record = _record(chunk)
        self._stream.write(chunk_record)
        index_start = chunk_start + len(chunk_record)
        indexes = bytearray()
        index_offsets = {}
        for channel_id, entries in self._indexes.items():
            index_offsets[channel_id] = index_start + len(indexes)
            indexes += _INDEX_HEAD.pack(Opcode.MESSAGE_INDEX, 2 + 4 + 8 * len(entries),
                                        channel_id, 8 * len(entries))
            indexes += struct.pack(f'<{len(entries)}Q', *entries)
        self._stream.write(indexes)
        self._chunk_indexes.append(ChunkIndex(
            message_start_time=self._chunk_start, message_end_time=self._chunk_end,
            chunk_start_offset=chunk_start, chunk_length=len(chunk_record),
            message_index_offsets=index_offsets, message_index_length=len(indexes),
            compression=chunk.compression, compressed_size=len(compressed),
            uncompressed_size=len(data)))
        self._chunk = bytearray()
        self._chunk_messages = 0
        self._chunk_start = self._chunk_end = 0
        self._indexes = {}

    def _write_record(self, record: Any) -> None:
        self._stream.write(_record(record))


def _record(record: Any) -> bytes:
    """Return the bytes of one of ``mcap.records``' records (its own ``write``)."""
    builder = RecordBuilder()
    record.write(builder)
    return builder.end()


__all__ = ['McapWriter']
