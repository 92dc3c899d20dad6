"""Read a bag's 2 kHz sensor streams into numpy columns, one per field, without a loop per message.

The offline processor's fastest reading path (``legged_terrain.offline.process``). For an MCAP
bag whose chunks are indexed by its summary (mcap's public ``get_summary()``):

1. every chunk is read once with plain file reads and decompressed (``bagio.read_chunk``: the
   ``zstandard``/``lz4`` packages, its CRC checked), and the MessageIndex records that follow it
   (MCAP specification: channel id, then (log time, offset in the chunk) pairs, all u64) give
   the place of each message of each channel, read with ``numpy.frombuffer``;
2. each message record at those places is checked (opcode 0x05, its channel, its log time) and
   its CDR bytes cut out as the rows of one (messages, bytes) array per message size;
3. the rows of a topic whose bytes follow its stream's layout are read as columns: the layout
   is learnt from one message read in full by the strict readers of ``legged_terrain.ros.cdr``
   (plain CDR, little or big endian, nothing else), and a row follows it when it has the same
   size and the same bytes in every field that fixes where the values lie (encapsulation,
   string lengths, joint names, sequence lengths); its stamp and float64 values are then read
   at the layout's offsets, for all rows at once.

Every other message (another layout, another encapsulation, a truncated one, a non-finite foot
force) keeps its CDR bytes and takes the per-message path, whose readers count it as a drop as
they do today. So the values handed on are those of the per-message readers, bit for bit.
Bags this cannot read (sqlite3, no summary or no statistics in it, chunks without message
indexes, indexes that disagree with the records or with the statistics' message counts) are
left to the per-message readers: :func:`read_columns` returns None.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
import struct
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from legged_terrain.ros import cdr
from legged_terrain.ros.time import NS_PER_S

if TYPE_CHECKING:
    from legged_terrain.bag.bagio import BagReader

MESSAGE_INDEX_OP = 0x07
MESSAGE_OP = 0x05
RECORD_HEADER = 9
"""Opcode (u8) and content length (u64) of every MCAP record."""
MESSAGE_HEADER = 22
"""channel_id u16, sequence u32, log_time u64, publish_time u64 before a message's data."""
WRENCH = 'geometry_msgs/msg/WrenchStamped'
JOINT_STATE = 'sensor_msgs/msg/JointState'
DECODED_TYPES = (WRENCH, JOINT_STATE)
MESSAGE_RECORD = np.dtype({'names': ['opcode', 'length', 'channel_id', 'log_time'],
                           'formats': ['u1', '<u8', '<u2', '<u8'], 'offsets': [0, 1, 9, 15],
                           'itemsize': RECORD_HEADER + MESSAGE_HEADER})
"""The start of a Message record (MCAP specification), up to its data."""

Int64Array = npt.NDArray[np.int64]
FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class Layout:
    """Where the values of one stream's messages lie (every message of it the same size).

    Attributes:
        size: bytes of a message (encapsulation header included).
        order: ``struct``/numpy byte order, '<' or '>'.
        fixed: byte spans (start, end) that must equal the template's for a row to follow it.
        fixed_bytes: the template's bytes in those spans, concatenated.
        offsets: byte offsets of the float64 values read, in order.
        names: the joint names (JointState) or ().
        positions: how many of the values are positions (JointState; the rest are efforts).
    """

    size: int
    order: str
    fixed: tuple[tuple[int, int], ...]
    fixed_bytes: bytes
    offsets: tuple[int, ...]
    names: tuple[str, ...] = ()
    positions: int = 0

    def dtype(self) -> np.dtype:
        """Return the numpy structured type of a message: fixed spans, stamp, values."""
        fields = {f'fixed{i}': (f'V{b - a}', a) for i, (a, b) in enumerate(self.fixed)}
        fields['sec'] = (self.order + 'i4', 4)
        fields['nanosec'] = (self.order + 'u4', 8)
        fields.update({f'value{i}': (self.order + 'f8', offset)
                       for i, offset in enumerate(self.offsets)})
        return np.dtype({'names': list(fields), 'formats': [f for f, _ in fields.values()],
                         'offsets': [o for _, o in fields.values()], 'itemsize': self.size})


def wrench_layout(template: bytes) -> Layout:
    """Return the layout of a WrenchStamped stream from one message of it (force x, y, z read).

    Raises:
        ValueError: ``template`` is not a well-formed plain-CDR WrenchStamped.
    """
    order, _, offset = cdr.header(template)
    cdr.foot_force_from_cdr(template)  # the strict reader's checks
    force_x = cdr.align(offset, 8)
    fixed = ((0, 4), (12, 16))  # encapsulation, frame_id length
    return Layout(size=len(template), order=order, fixed=fixed,
                  fixed_bytes=b''.join(template[a:b] for a, b in fixed),
                  offsets=(force_x, force_x + 8, force_x + 16))


def joint_state_layout(template: bytes) -> Layout:
    """Return the layout of a JointState stream from one message of it (positions, efforts).

    Raises:
        ValueError: ``template`` is not a well-formed plain-CDR JointState.
    """
    stamp, names, position, effort = cdr.JointStateReader().read(template)  # strict checks
    order, _, offset = cdr.header(template)
    fixed = [(0, 4), (12, 16)]
    offset = cdr.align(offset, 4)
    fixed.append((offset, offset + 4))  # number of names
    offset += 4
    for _ in names:
        start = cdr.align(offset, 4)
        _, offset = cdr.string(template, order, start)
        fixed.append((start, offset))   # length and bytes of the name
    spans = []
    for _ in range(3):  # position, velocity, effort
        start = cdr.align(offset, 4)
        fixed.append((start, start + 4))  # sequence length
        values, offset = cdr.doubles(template, order, start)
        first = offset - 8 * len(values)
        spans.append(tuple(range(first, offset, 8)))
    return Layout(size=len(template), order=order, fixed=tuple(fixed),
                  fixed_bytes=b''.join(template[a:b] for a, b in fixed),
                  offsets=spans[0] + spans[2], names=tuple(names), positions=len(position))


LAYOUTS = {WRENCH: wrench_layout, JOINT_STATE: joint_state_layout}
"""The layout reader of each type read into columns."""


@dataclass
class TopicColumns:
    """One topic's messages, in file order; decoded rows as columns, the others as bytes.

    Attributes:
        topic: the topic name.
        msgtype: its ROS type name.
        log_ns: bag time of each message, ns, shape (N,).
        place: file, chunk and record order of each message, shape (N,) (ties of log_ns).
        decoded: whether the row was read into the columns, shape (N,).
        stamp_ns: header stamp of each decoded row, ns, shape (N,) (0 elsewhere).
        values: the float64 values of each decoded row, shape (N, len(layout.offsets)).
        raw: row -> CDR bytes of each row not decoded.
        layout: the stream's layout (None: nothing decoded).
    """

    topic: str
    msgtype: str
    log_ns: Int64Array
    place: Int64Array
    decoded: npt.NDArray[np.bool_]
    stamp_ns: Int64Array
    values: FloatArray
    raw: dict[int, bytes] = field(default_factory=dict)
    layout: Layout | None = None

    def __len__(self) -> int:
        return len(self.log_ns)


class _Builder:
    """Gather one topic's messages chunk by chunk."""

    def __init__(self, topic: str, msgtype: str, decode: bool) -> None:
        self.topic, self.msgtype = topic, msgtype
        self.decode = decode and msgtype in LAYOUTS
        self.layout: Layout | None = None
        self.parts: list[tuple[Int64Array, Int64Array, npt.NDArray[np.bool_], Int64Array,
                               FloatArray]] = []
        self.raw: dict[int, bytes] = {}
        self.count = 0

    def width(self) -> int:
        return len(self.layout.offsets) if self.layout is not None else 0

    def add(self, chunk: npt.NDArray[np.uint8], log_ns: Int64Array, start: Int64Array,
            size: Int64Array, place: Int64Array) -> None:
        """Add the messages whose CDR bytes are ``chunk[start:start + size]``."""
        n = len(start)
        decoded = np.zeros(n, dtype=bool)
        stamp = np.zeros(n, dtype=np.int64)
        if self.decode and self.layout is None:
            try:
                self.layout = LAYOUTS[self.msgtype](chunk[start[0]:start[0] + size[0]].tobytes())
            except (ValueError, struct.error):
                pass    # the first message is unreadable: the next chunk's may teach the layout
        values = np.zeros((n, self.width()))
        layout = self.layout
        if layout is not None:
            rows_of_size = np.flatnonzero(size == layout.size)
            if len(rows_of_size):
                records = _records(chunk, start[rows_of_size], layout.dtype())
                ok = np.ones(len(rows_of_size), dtype=bool)
                at = 0
                for i, (a, b) in enumerate(layout.fixed):
                    ok &= records[f'fixed{i}'] == np.void(layout.fixed_bytes[at:at + b - a])
                    at += b - a
                taken = np.stack([records[f'value{i}'] for i in range(len(layout.offsets))],
                                 axis=1)
                # a stamp outside the sane window is the readers' drop 'invalid_stamp'
                # (legged_terrain.ros.time.checked_ns): left to them, as a node counts it
                ok &= records['nanosec'] < NS_PER_S
                if self.msgtype == WRENCH:
                    # a non-finite force is the reader's drop (foot_wrench_from_raw)
                    ok &= np.isfinite(taken).all(axis=1)
                decoded[rows_of_size] = ok
                stamp[rows_of_size] = (records['sec'].astype(np.int64) * NS_PER_S
                                       + records['nanosec'])
                values[rows_of_size] = taken
        for row in np.flatnonzero(~decoded).tolist():
            self.raw[self.count + row] = chunk[start[row]:start[row] + size[row]].tobytes()
        self.parts.append((log_ns, place, decoded, stamp, values))
        self.count += n

    def build(self) -> TopicColumns:
        width = self.width()
        parts = [(a, b, c, d, v if v.shape[1] == width else np.zeros((len(a), width)))
                 for a, b, c, d, v in self.parts]
        if not parts:
            empty = np.zeros(0, dtype=np.int64)
            return TopicColumns(self.topic, self.msgtype, empty, empty, np.zeros(0, bool),
                                empty, np.zeros((0, width)), {}, self.layout)
        log_ns, place, decoded, stamp, values = (np.concatenate(column)
                                                 for column in zip(*parts, strict=True))
        return TopicColumns(self.topic, self.msgtype, log_ns, place, decoded, stamp, values,
                            self.raw, self.layout)


def _records(chunk: npt.NDArray[np.uint8], start: Int64Array, dtype: np.dtype) -> npt.NDArray:
    """Return the ``dtype`` records at byte offsets ``start`` of ``chunk``, shape (len(start),).

    A view when the starts are evenly spaced (a stream of one size between others of fixed
    sizes, the usual case), else a copy.
    """
    if len(start) > 1:
        step = int(start[1] - start[0])
        if step >= dtype.itemsize and (np.diff(start) == step).all():
            return np.ndarray((len(start),), dtype, chunk, int(start[0]), (step,))
    elif len(start) == 1:
        return np.ndarray((1,), dtype, chunk, int(start[0]))
    rows = chunk[start[:, None] + np.arange(dtype.itemsize)]
    return rows.view(dtype)[:, 0]


def _message_indexes(block: bytes) -> dict[int, npt.NDArray[np.uint64]]:
    """Return channel id -> (log_time, offset) pairs, shape (M, 2), of MessageIndex records.

    Raises:
        ValueError: ``block`` holds anything but whole MessageIndex records.
    """
    out = {}
    offset = 0
    while offset < len(block):
        if offset + RECORD_HEADER + 6 > len(block) or block[offset] != MESSAGE_INDEX_OP:
            raise ValueError('not a MessageIndex record')
        (length,) = struct.unpack_from('<Q', block, offset + 1)
        channel, entries = struct.unpack_from('<HI', block, offset + RECORD_HEADER)
        begin = offset + RECORD_HEADER + 6
        if entries % 16 or begin + entries > offset + RECORD_HEADER + length or (
                offset + RECORD_HEADER + length > len(block)):
            raise ValueError('a MessageIndex record of the wrong length')
        out[channel] = np.frombuffer(block, '<u8', entries // 8, begin).reshape(-1, 2)
        offset += RECORD_HEADER + length
    return out


def read_columns(reader: BagReader, topics: dict[str, bool]) -> list[TopicColumns] | None:
    """Read the messages of ``topics`` (topic -> read into columns) of ``reader``'s bag.

    Return one TopicColumns per topic that has messages, or None when the bag cannot be read
    this way (not MCAP, no summary, a chunk without message indexes, indexes that do not match
    the records): the per-message readers then read it.

    Raises:
        legged_terrain.bag.bagio.BagError: a truncated or corrupt chunk.
    """
    from mcap.reader import make_reader

    from legged_terrain.bag.bagio import read_chunk

    if reader.storage != 'mcap':
        return None
    bag_topics = reader.topics
    builders = {topic: _Builder(topic, bag_topics[topic].msgtype, decode)
                for topic, decode in topics.items() if topic in bag_topics}
    chunk_rank = 0
    for path in reader.files:
        with Path(path).open('rb') as stream:
            try:
                summary = make_reader(stream).get_summary()
            except Exception:  # noqa: BLE001 - no readable summary: the per-message readers
                return None
            if summary is None or summary.statistics is None:
                return None   # without the statistics no message count checks the indexes
            channels = {cid: builders[c.topic] for cid, c in summary.channels.items()
                        if c.topic in builders}
            found = dict.fromkeys(channels, 0)
            for index in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
                wanted = [cid for cid in channels if cid in index.message_index_offsets]
                if not index.message_index_offsets:
                    return None   # a chunk without message indexes: its messages unlocated
                if not wanted:
                    chunk_rank += 1
                    continue
                stream.seek(index.chunk_start_offset + index.chunk_length)
                try:
                    indexes = _message_indexes(stream.read(index.message_index_length))
                except ValueError:
                    return None
                chunk = np.frombuffer(read_chunk(stream, index, str(path)), np.uint8)
                for cid in wanted:
                    entries = indexes.get(cid)
                    if entries is None or not len(entries):
                        continue
                    located = _locate(chunk, entries, cid)
                    if located is None:
                        return None
                    log_ns, start, size = located
                    place = (np.int64(chunk_rank) << 32) + start
                    channels[cid].add(chunk, log_ns, start, size, place)
                    found[cid] += len(start)
                chunk_rank += 1
            counts = summary.statistics.channel_message_counts
            if any(counts.get(cid, 0) != n for cid, n in found.items()):
                return None   # the indexes miss messages the statistics count
    return [builder.build() for builder in builders.values() if builder.count]


def _locate(chunk: npt.NDArray[np.uint8], entries: npt.NDArray[np.uint64],
            channel: int) -> tuple[Int64Array, Int64Array, Int64Array] | None:
    """Return (log_ns, data start, data size) of the indexed messages, in record order.

    None when an index entry does not point at a Message record of ``channel`` with its log
    time inside the chunk.
    """
    entries = entries[np.argsort(entries[:, 1], kind='stable')]
    offset = entries[:, 1].astype(np.int64)
    if len(offset) and (offset.min() < 0 or offset.max() + RECORD_HEADER + MESSAGE_HEADER
                        > len(chunk)):
        return None
    header = _records(chunk, offset, MESSAGE_RECORD)
    length = header['length'].astype(np.int64)
    ok = ((header['opcode'] == MESSAGE_OP) & (header['channel_id'] == channel)
          & (header['log_time'] == entries[:, 0]) & (length >= MESSAGE_HEADER)
          & (offset + RECORD_HEADER + length <= len(chunk)))
    if not ok.all():
        return None
    return (entries[:, 0].astype(np.int64), offset + RECORD_HEADER + MESSAGE_HEADER,
            length - MESSAGE_HEADER)


__all__ = ['DECODED_TYPES', 'JOINT_STATE', 'LAYOUTS', 'WRENCH', 'Layout', 'TopicColumns',
           'joint_state_layout', 'read_columns', 'wrench_layout']
