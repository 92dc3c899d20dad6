"""Read an MCAP bag in bulk, for offline processing; Python, numpy and numba, no rclpy.

``legged-terrain process`` spends most of its time, message by message, in rosbags' reader
(a Python loop over the records of each chunk) and in rclpy's ``deserialize_message``
(building the ROS message objects). :class:`BulkMcap` does both a batch of chunks at a time
(consecutive groups of chunks, up to ``BulkMcap.BATCH_BYTES``):

- **Reading.** Each chunk is decompressed (zstd with zstandard, anything else and any failure
  by rosbags; rosbags' checks of size and CRC either way) and its message records are located
  from the chunk's message indexes instead of a record walk, in a thread of its own ahead of
  the caller (up to ``BulkMcap.READ_AHEAD_BYTES``; file reads, zstd, crc32, joining a batch's
  chunks and the reading kernels release the interpreter lock, so on two cores reading overlaps
  processing; it may start before the caller knows what it needs, :func:`prefetch`). The
  indexes are checked against the records they point to (opcode, channel, log time, lengths; a
  numba kernel), and the records must tile the chunk: every byte of it is an indexed message
  record or one of the other records a chunk may hold. A chunk that does not pass is walked
  record by record instead. The messages come out in exactly the order of
  ``bagio.BagReader.messages`` (rosbags: by log time, then chunk offset, then position in the
  chunk), with rosbags' filters (a chunk whose index counts none of the topics is skipped; a
  record outside its chunk's time range is left out).
- **Decoding.** Topics of the two source types of the contract, ``geometry_msgs/WrenchStamped``
  and ``sensor_msgs/JointState``, are decoded column-wise when every message of the topic in a
  group of chunks has one fixed layout: the same length and the same bytes everywhere but in the
  stamp and the float64 fields (so the same frame_id, joint names and array lengths), little
  endian. They come out as light immutable messages (:data:`LIGHT_TYPES`) with the attribute
  names and value types of the rclpy messages (int stamps, str, list of str, float, and
  ``array.array('d')`` for float64 sequences). Any other topic, or a group whose layout is not
  fixed, is left to the caller's general decoder, message by message (``None`` in the batch).
- **Columns.** :meth:`Batch.columns` gives a topic of such a fixed layout as arrays instead
  (:class:`Columns`: positions in the batch's order, stamps, float64 views of the chunk's
  bytes), for the nodes that take a whole batch at once (``cli_process._run_batched``).

The node callbacks that receive these messages are the ones used live; they only read
attributes of their input (a light message cannot be changed: a callback that tried would fail
loudly, not differ silently). ``test/legged_terrain/test_bulkbag.py`` checks that both paths
give the same output bags on every sample bag.
"""

from __future__ import annotations

from array import array
from collections import deque, namedtuple
from collections.abc import Iterable, Iterator, Mapping
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from itertools import repeat
import os
import struct
import sys
import time
from typing import Any
from zlib import crc32

from numba import njit
import numpy as np
from rosbags.rosbag2 import storage_mcap
import zstandard

Time = namedtuple('Time', ['sec', 'nanosec'])
Header = namedtuple('Header', ['stamp', 'frame_id'])
Vector3 = namedtuple('Vector3', ['x', 'y', 'z'])
Wrench = namedtuple('Wrench', ['force', 'torque'])
WrenchStamped = namedtuple('WrenchStamped', ['header', 'wrench'])
JointState = namedtuple('JointState', ['header', 'name', 'position', 'velocity', 'effort'])

LIGHT_TYPES = {'geometry_msgs/msg/WrenchStamped': WrenchStamped,
               'sensor_msgs/msg/JointState': JointState}
"""The types decoded column-wise, and their light message classes."""

_OP_MESSAGE = 0x05
_MESSAGE_PREFIX = 1 + 8 + 22  # opcode, record length, channel, sequence, log and publish time
_CDR_LITTLE = b'\x00\x01\x00\x00'
_new = tuple.__new__
_UNKNOWN = object()  # a layout not looked at yet


@dataclass(frozen=True)
class TopicNeed:
    """What the caller needs of one topic's messages: message objects, CDR bytes, or both."""

    msgtype: str
    objects: bool
    data: bool


class Batch:
    """Messages of groups of chunks, in reading order: (topic, timestamp, message, data).

    ``message`` is the light message, or None when the topic's objects are not needed or were
    not decoded in bulk (decode ``data`` then); ``data`` is the CDR bytes when they are needed
    or the message was not decoded in bulk, else None. The messages are made a slice at a time
    as the iteration reaches them, so that few exist at once (less work for the garbage
    collector, less memory).
    """

    SLICE = 512

    def __init__(self, channel: np.ndarray, log_time: np.ndarray, topics: Mapping[int, str],
                 sources: Mapping[int, _Source], group_starts: tuple[int, ...] = (0,)) -> None:
        self.channel = channel
        self.log_time = log_time
        self.topics = topics
        self.sources = sources
        self.group_starts = group_starts
        """The position at which each group of chunks of the batch starts (the first is 0)."""
        self.decode_s = 0.0
        """Time spent making the messages of the slices, s."""
        self.last = False
        """True for the last batch of ``BulkMcap.batches``."""

    def __len__(self) -> int:
        return len(self.channel)

    def __iter__(self) -> Iterator[tuple[str, int, Any, bytes | None]]:
        return self.messages(0, len(self.channel))

    def messages(self, low: int, high: int) -> Iterator[tuple[str, int, Any, bytes | None]]:
        """Yield the messages at positions ``low`` to ``high`` (excluded), as ``iter`` does."""
        channel = self.channel
        for cid, source in self.sources.items():
            source.cursor = int(np.count_nonzero(channel[:low] == cid))
        topics = self.topics
        clock = time.perf_counter
        for first in range(low, high, self.SLICE):
            began = clock()
            part = channel[first:min(first + self.SLICE, high)]
            count = len(part)
            messages: list[Any] = [None] * count
            datas: list[bytes | None] = [None] * count
            for cid in np.unique(part).tolist():
                where = np.flatnonzero(part == cid).tolist()
                taken, data = self.sources[cid].take(len(where))
                if taken is not None:
                    for index, message in zip(where, taken, strict=True):
                        messages[index] = message
                if data is not None:
                    for index, item in zip(where, data, strict=True):
                        datas[index] = item
            self.decode_s += clock() - began
            yield from zip([topics[cid] for cid in part.tolist()],
                           self.log_time[first:first + count].tolist(), messages, datas,
                           strict=True)

    def columns(self, topic: str, low: int = 0, high: int | None = None) -> Columns | None:
        """Return some messages of ``topic`` in this batch as columns, None when not possible.

        Those at positions ``low`` to ``high`` (excluded; default: the whole batch). Possible
        for the types of :data:`LIGHT_TYPES` when every message of the topic there has one
        fixed layout (see the module docstring); the topic must be in the batch.
        """
        began = time.perf_counter()
        try:
            cid = next((c for c, t in self.topics.items() if t == topic
                        and c in self.sources), None)
            if cid is None:
                return None
            position = np.flatnonzero(self.channel == cid)
            if low == 0 and (high is None or high >= len(self.channel)):
                return self.sources[cid].columns(position)
            first, last = np.searchsorted(position, (low, len(self.channel) if high is None
                                                     else high)).tolist()
            return self.sources[cid].columns(position[first:last], slice(first, last))
        finally:
            self.decode_s += time.perf_counter() - began


@dataclass(frozen=True)
class Columns:
    """The messages of one topic of a batch, one fixed layout, decoded column-wise.

    Attributes:
        position: int64 (n,), each message's position in the batch's reading order.
        stamp_ns: int64 (n,), header stamps, ns.
        frame_id: the header frame_id (the same in every message).
        names: JointState names (the same in every message); () for a WrenchStamped.
        values: float64 arrays (n, count): WrenchStamped (force x y z, torque x y z);
            JointState (position, velocity, effort).
    """

    position: np.ndarray
    stamp_ns: np.ndarray
    frame_id: str
    names: tuple[str, ...]
    values: tuple[np.ndarray, ...]

    def select(self, keep: np.ndarray | slice) -> Columns:
        """Return the messages selected by ``keep`` (a boolean mask or a slice)."""
        return Columns(self.position[keep], self.stamp_ns[keep], self.frame_id, self.names,
                       tuple(v[keep] for v in self.values))


class _Source:
    """The messages of one topic in a batch, made ``take(count)`` at a time, in order."""

    def __init__(self, msgtype: str, buffer: bytes, starts: np.ndarray, lengths: np.ndarray,
                 objects: bool, data: bool, fixed: Any = _UNKNOWN) -> None:
        # ``fixed``: what ``_fixed_rows`` gives for these records, when the reading thread
        # found it (``_Located.fixed``).
        self.msgtype = msgtype
        self.buffer = buffer
        self.starts = starts
        self.ends = starts + lengths
        if fixed is _UNKNOWN and objects and msgtype in LIGHT_TYPES:
            fixed = _fixed_rows(msgtype, buffer, starts, lengths)
        self._fixed_known = fixed is not _UNKNOWN
        self.fixed = None if fixed is _UNKNOWN else fixed
        self.objects = objects and self.fixed is not None
        self.data = data or (objects and self.fixed is None)
        self.cursor = 0

    def take(self, count: int) -> tuple[list[Any] | None, list[bytes] | None]:
        low, high = self.cursor, self.cursor + count
        self.cursor = high
        messages = None
        if self.objects:
            constants, rows, regions = self.fixed
            messages = _materialize(self.msgtype, constants, rows[low:high], regions)
        datas = None
        if self.data:
            datas = list(map(self.buffer.__getitem__,
                             map(slice, self.starts[low:high].tolist(),
                                 self.ends[low:high].tolist())))
        return messages, datas


    def columns(self, position: np.ndarray, part: slice | None = None) -> Columns | None:
        """Return this topic's messages (at ``position`` in the batch) as Columns, or None.

        ``part``: only those messages of the topic (its messages in order), for which
        ``position`` is given; their layout is then checked on its own.
        """
        if self.msgtype not in LIGHT_TYPES:
            return None
        if part is not None:
            starts, ends = self.starts[part], self.ends[part]
            fixed = _fixed_rows(self.msgtype, self.buffer, starts, ends - starts) \
                if len(starts) else None
        else:
            if not self._fixed_known:
                self.fixed = _fixed_rows(self.msgtype, self.buffer, self.starts,
                                         self.ends - self.starts)
                self._fixed_known = True
            fixed = self.fixed
        if fixed is None:
            return None
        constants, rows, regions = fixed
        sec = rows[:, 4:8].view('<i4')[:, 0].astype(np.int64)
        nanosec = rows[:, 8:12].view('<u4')[:, 0].astype(np.int64)
        # Views of the chunk's bytes (read-only, maybe unaligned): no copy of unused fields.
        values = [rows[:, offset:offset + 8 * count].view('<f8') for offset, count in regions]
        names = tuple(constants[1]) if len(constants) > 1 else ()
        return Columns(position, sec * 1_000_000_000 + nanosec, constants[0], names,
                       tuple(values))


def unusable_reason(reader: Any) -> str:
    """Return why an opened ``bagio.BagReader``'s bag cannot be read in bulk ('' when it can).

    It can when it is one indexed MCAP file (chunks with message indexes), its messages not
    compressed one by one, on a little-endian machine.
    """
    if sys.byteorder != 'little':
        return 'big-endian machine'
    if reader._compressed_messages:
        return 'messages compressed one by one'
    storages = reader._storages
    if len(storages) != 1:
        return f'{len(storages)} storage files'
    storage = storages[0]
    if not isinstance(storage, storage_mcap.McapReader):
        return 'not an MCAP storage'
    if not storage.chunks:
        return 'MCAP file without a chunk index'
    return ''


class BulkMcap:
    """The messages of some topics of one MCAP storage file, a batch of chunks at a time.

    Args:
        reader: an opened ``bagio.BagReader`` whose bag can be read in bulk
            (:func:`unusable_reason`); the index rosbags read is used, the file is read through
            a handle of its own. A storage that fails while read raises ``bagio.BagError`` with
            the reader's explanation, as ``BagReader.messages`` does.
        needs: what is needed of each wanted topic (topics of other types than the storage's
            connection of that name are not read, as in ``BagReader.messages``).
    """

    def __init__(self, reader: Any, needs: Mapping[str, TopicNeed],
                 ahead: ChunkPrefetch | None = None) -> None:
        reason = unusable_reason(reader)
        if reason:
            if ahead is not None:
                ahead.close()
            raise ValueError(f'{reader.path} cannot be read in bulk: {reason}')
        self.reader = reader
        self.storage = storage = reader._storages[0]
        self.channels: dict[int, str] = {}
        self.needs: dict[int, TopicNeed] = {}
        for connection in storage.connections:
            need = needs.get(connection.topic)
            if need is not None and need.msgtype == connection.msgtype:
                self.channels[connection.id] = connection.topic
                self.needs[connection.id] = need
        # Channel ids are uint16: a table says which are wanted (faster than numpy's isin).
        self._wanted = np.zeros(2**16, dtype=bool)
        self._wanted[list(self.channels)] = True
        self.walked_chunks = 0
        """Chunks whose indexes could not be used (walked record by record)."""
        self.general: dict[str, int] = {}
        """Messages left to the general decoder although their objects are needed, by topic."""
        self._ahead: ChunkPrefetch | None = None
        if ahead is not None:
            # Reading started before the needs were known (:func:`prefetch`): kept when it
            # reads the same batches of chunks and locates the records of these channels
            # (maybe of more), else stopped and started again by batches().
            if (_same_units(ahead.units, self._units())
                    and self.channels.keys() <= ahead.msgtypes.keys()):
                self._ahead = ahead
            else:
                ahead.close()

    BATCH_BYTES = 8 * 1024 * 1024
    """The most uncompressed chunk bytes of one batch (besides its first group).

    Consecutive groups of chunks are merged into one batch up to it: the work a caller does per
    batch has a part that does not depend on its size (``process``'s batch plans: numpy calls
    and loops over the legs, about 1.4 ms a batch on a FROG-I bag), which fewer, larger batches
    spread; the limit keeps the memory of a long bag bounded. 0: one group per batch."""

    READ_AHEAD_BYTES = 32 * 1024 * 1024
    """The most uncompressed chunk bytes read ahead of the caller (besides one batch)."""

    # -- reading

    def batches(self) -> Iterator[Batch]:
        """Yield the messages in batches, in reading order.

        A batch is one or more consecutive groups of chunks (chunks that overlap in time are
        one group), up to :attr:`BATCH_BYTES`.
        """
        from legged_terrain.bagio import BagError

        try:
            yield from self._batches()
        except BagError:
            raise
        except Exception as error:  # noqa: BLE001 - as BagReader.messages: one BagError
            raise BagError(self.reader._explain(error)) from error

    def _units(self) -> list[tuple[list[Any], list[int]]]:
        """Return the wanted chunks as batches: (chunks, each one's group number)."""
        return _batch_units(_chunk_groups(self.storage, set(self.channels)), self.BATCH_BYTES)

    def start(self) -> None:
        """Start reading ahead in the thread now; :meth:`batches` goes on from there.

        For a caller with other work to do before its first batch: the first chunks are then
        read meanwhile, on the other core (a caller that must read before it knows its needs
        has :func:`prefetch`). Without it the thread starts with the first batch asked for.
        Call :meth:`close` when the batches are not read to their end.
        """
        if self._ahead is None:
            self._ahead = ChunkPrefetch(
                self.storage.path, self._units(), self.READ_AHEAD_BYTES,
                {cid: need.msgtype for cid, need in self.needs.items()})

    def close(self) -> None:
        """Stop reading ahead: the batches queued are cancelled, the one being read waited for."""
        ahead, self._ahead = self._ahead, None
        if ahead is not None:
            ahead.close()

    def _batches(self) -> Iterator[Batch]:
        self.start()
        ahead = self._ahead
        exact = ahead.msgtypes.keys() == self.channels.keys()
        try:
            for number in range(len(ahead.units)):
                batch = self._batch(ahead.take(number), exact)
                batch.last = number + 1 == len(ahead.units)
                yield batch
        finally:
            self.close()

    def _batch(self, located: _Located, exact: bool) -> Batch:
        """Return the batch of the records the reading thread located.

        ``exact``: they are the records of this reader's channels; else of more channels,
        and those others are left out (the order of the records kept is the same).
        """
        channel, log_time, start, length, group = (
            located.channel, located.log_time, located.start, located.length, located.group)
        positions = located.positions
        if not exact:
            keep = self._wanted[channel]
            channel, log_time, start, length, group = (
                column[keep] for column in (channel, log_time, start, length, group))
            positions = {cid: np.flatnonzero(channel == cid)
                         for cid in np.flatnonzero(np.bincount(channel)).tolist()}
        self.walked_chunks += located.walked
        # The groups do not overlap in time: each is a run of positions in that order.
        group_starts = tuple([0] + (np.flatnonzero(np.diff(group)) + 1).tolist())
        sources = {}
        for cid, where in positions.items():   # the channels present
            need = self.needs[cid]
            source = _Source(need.msgtype, located.buffer, start[where], length[where],
                             need.objects, need.data, located.fixed.get(cid, _UNKNOWN))
            if need.objects and not source.objects:
                topic = self.channels[cid]
                self.general[topic] = self.general.get(topic, 0) + len(where)
            sources[cid] = source
        return Batch(channel, log_time, self.channels, sources, group_starts)


@dataclass(frozen=True)
class _Located:
    """The records of some channels in one batch of chunks, found by :func:`_locate`.

    In rosbags' order: each record's channel id, log time, the start and length of its CDR
    data in ``buffer`` (the batch's chunks' records one after the other) and its chunk's group
    number. ``positions``: each channel's positions in that order (the channels present, by
    id, ascending); ``fixed``: ``_fixed_rows`` of each present channel of a type of
    :data:`LIGHT_TYPES` (its records in that order); ``walked``: the chunks whose message
    indexes could not be used.
    """

    buffer: bytes
    channel: np.ndarray
    log_time: np.ndarray
    start: np.ndarray
    length: np.ndarray
    group: np.ndarray
    positions: dict[int, np.ndarray]
    fixed: dict[int, Any]
    walked: int


def _locate(chunks: list[Any], fetched: list[tuple[bytes, bytes]], group_of: list[int],
            buffer: bytes, msgtypes: Mapping[int, str], wanted: np.ndarray) -> _Located:
    """Locate the records of the channels ``msgtypes`` (id: type) in a batch of chunks.

    ``fetched``: each chunk's records and message index records; ``buffer``: the records of
    every chunk, one after the other; ``group_of`` numbers each chunk's group (0, 1, ...:
    consecutive groups, in order); ``wanted``: True at the ids of ``msgtypes`` (2**16 bools).
    A record outside its chunk's time range is left out, as rosbags does.
    """
    parts = []
    base = walked = 0
    for chunk, (data, index), group in zip(chunks, fetched, group_of, strict=True):
        (channel, log_time, start, length), was_walked = _records(index, data)
        walked += was_walked
        keep = wanted[channel]
        keep &= (log_time >= chunk.message_start_time) & (log_time <= chunk.message_end_time)
        kept = int(keep.sum())
        order_chunk = np.full(kept, chunk.chunk_start_offset, dtype=np.int64)
        parts.append((channel[keep], log_time[keep], order_chunk, start[keep] + base,
                      length[keep], np.full(kept, group, dtype=np.int64)))
        base += len(data)
    channel, log_time, order_chunk, start, length, group = (
        np.concatenate(column) for column in zip(*parts, strict=True))
    # rosbags' order: log time, then chunk offset, then position in the chunk. The records
    # come by chunk and position; already in that order (a recorder's), they stay.
    if len(log_time) > 1 and not ((np.diff(log_time) >= 0).all()
                                  and (np.diff(order_chunk) >= 0).all()):
        order = np.lexsort((start, order_chunk, log_time))
        channel, log_time, start, length, group = (
            channel[order], log_time[order], start[order], length[order], group[order])
    positions = {cid: np.flatnonzero(channel == cid)
                 for cid in np.flatnonzero(np.bincount(channel)).tolist()}
    fixed = {cid: _fixed_rows(msgtypes[cid], buffer, start[where], length[where])
             for cid, where in positions.items() if msgtypes[cid] in LIGHT_TYPES}
    return _Located(buffer, channel, log_time, start, length, group, positions, fixed, walked)


def _records(index: bytes, data: bytes):
    """Return the messages of a chunk, and whether its records had to be walked.

    (channel, log time, data start, data length) of every message record; ``data`` is the
    chunk's uncompressed records, ``index`` its message index records.
    """
    try:
        records = _indexed_records(index, data)
    except (ValueError, struct.error, IndexError):
        records = None
    if records is None:
        return _walk_records(data), True
    return records, False


def _indexed_records(index: bytes, data: bytes):
    """Locate the message records from the chunk's message indexes; None if they disagree."""
    channels, offsets = [], []
    position = 0
    while position < len(index):
        opcode = index[position]
        (size,) = struct.unpack_from('<Q', index, position + 1)
        body = position + 9
        position = body + size
        if opcode != 0x07:
            continue
        channel_id, entries_size = struct.unpack_from('<HI', index, body)
        entries = np.frombuffer(index, dtype='<u8', count=entries_size // 8,
                                offset=body + 6).reshape(-1, 2)
        offsets.append(entries)
        channels.append(np.full(len(entries), channel_id, dtype=np.int64))
    if position != len(index):
        return None
    if not offsets:
        return None if data else _empty_records()
    raw = np.frombuffer(data, dtype=np.uint8)
    sizes = []
    for entries, ids in zip(offsets, channels, strict=True):
        size = _checked_sizes(raw, entries, int(ids[0]) if len(ids) else 0)
        if size is None:
            return None
        sizes.append(size)
    entries = np.concatenate(offsets)
    channel = np.concatenate(channels)
    offset = entries[:, 1].astype(np.int64)
    log_time = entries[:, 0].astype(np.int64)
    size = np.concatenate(sizes)
    order = np.argsort(offset, kind='stable')
    offset, channel, log_time, size = (offset[order], channel[order], log_time[order],
                                       size[order])
    end = offset + 9 + size
    # The records must tile the chunk: between messages only records of other kinds.
    gaps = [(0, int(offset[0]))] if len(offset) else [(0, len(data))]
    following = np.flatnonzero(offset[1:] != end[:-1])
    gaps += [(int(end[i]), int(offset[i + 1])) for i in following.tolist()]
    gaps.append((int(end[-1]), len(data)))
    for low, high in gaps:
        if high < low or not _only_other_records(data, low, high):
            return None
    start = offset + _MESSAGE_PREFIX
    return channel, log_time, start, size - 22


def prefetch(reader: Any, topics: Iterable[str] | None = None) -> ChunkPrefetch:
    """Start reading the chunks that hold ``topics`` (default: every topic) now.

    Before the needs are known, for ``legged-terrain process``, which knows what its nodes
    need only once it has built them: the first chunks are read, and their records located,
    meanwhile, on the other core. Give the result to :class:`BulkMcap` (``ahead``), which keeps
    it when its own topics are among ``topics`` and in the same chunk batches (a recorder's
    bag: every chunk holds every topic) and stops it otherwise; or ``close()`` it. ``reader``
    must be readable in bulk (:func:`unusable_reason`); its storage open is enough
    (``BagReader.open(storage_opened=...)``).
    """
    storage = reader._storages[0]
    names = None if topics is None else set(topics)
    msgtypes = {c.id: c.msgtype for c in storage.connections
                if names is None or c.topic in names}
    return ChunkPrefetch(storage.path,
                         _batch_units(_chunk_groups(storage, set(msgtypes)),
                                      BulkMcap.BATCH_BYTES),
                         BulkMcap.READ_AHEAD_BYTES, msgtypes)


def _same_units(first: list[tuple[list[Any], list[int]]],
                second: list[tuple[list[Any], list[int]]]) -> bool:
    """Return True when two batchings are the same chunks in the same groups and batches."""
    def offsets(units):
        return [([chunk.chunk_start_offset for chunk in chunks], groups)
                for chunks, groups in units]

    return offsets(first) == offsets(second)


def _batch_units(groups: list[list[Any]], limit: int) -> list[tuple[list[Any], list[int]]]:
    """Merge consecutive ``groups`` into batches of up to ``limit`` uncompressed bytes.

    The first group of a batch aside (one group larger than ``limit`` is a batch). Return each
    batch's chunks, and each chunk's group number in the batch (0, 1, ...).
    """
    units: list[tuple[list[Any], list[int]]] = []
    size = 0
    for group in groups:
        group_size = sum(chunk.uncompressed_size for chunk in group)
        if units and size + group_size <= limit:
            chunks, numbers = units[-1]
            numbers += [numbers[-1] + 1] * len(group)
            chunks += group
            size += group_size
        else:
            units.append((list(group), [0] * len(group)))
            size = group_size
    return units


def _chunk_groups(storage: Any, channels: set[int]) -> list[list[Any]]:
    """Return the chunks of ``storage`` holding ``channels``, in groups that overlap in time."""
    chunks = [c for c in storage.chunks if any(c.channel_count.get(cid, 0) for cid in channels)]
    chunks.sort(key=lambda c: (c.message_start_time, c.chunk_start_offset))
    groups: list[list[Any]] = []
    group_end = group_offset = 0
    for chunk in chunks:
        # A chunk that starts after the group ends, or at its last stamp but further in the
        # file (rosbags orders equal stamps by chunk offset: the group's first), starts a
        # new group; so a recorder's chunks, which share the stamp of the tick they split,
        # are read one at a time however long the bag.
        if not groups or (chunk.message_start_time > group_end
                          or (chunk.message_start_time == group_end
                              and chunk.chunk_start_offset > group_offset)):
            groups.append([])
            group_end, group_offset = chunk.message_end_time, chunk.chunk_start_offset
        else:
            group_end = max(group_end, chunk.message_end_time)
            group_offset = max(group_offset, chunk.chunk_start_offset)
        groups[-1].append(chunk)
    return groups


class ChunkPrefetch:
    """Read, check, decompress and locate the records of batches of chunks in a thread.

    Ahead of the caller. Each batch's records of the channels ``msgtypes`` (id: message type)
    are located (:func:`_locate`: the message indexes checked, rosbags' order, the fixed
    layouts of the types of :data:`LIGHT_TYPES` checked), so that the caller only builds the
    batch. File reads, zstd, crc32, the join of a batch's chunks into one buffer and the
    reading kernels release the interpreter lock, so on a machine with two cores reading and
    processing overlap. The thread reads up to ``limit`` uncompressed bytes ahead (at least
    one batch), so that it keeps ahead even when it waits for the interpreter lock between its
    calls. The file is read through a handle of its own (``os.pread``). ``units``: each batch's
    chunks, and each chunk's group number (:func:`_batch_units`).
    """

    def __init__(self, path: Any, units: list[tuple[list[Any], list[int]]], limit: int,
                 msgtypes: Mapping[int, str]) -> None:
        self.units = units
        self.limit = limit
        self.msgtypes = dict(msgtypes)
        self._wanted = np.zeros(2**16, dtype=bool)
        self._wanted[list(self.msgtypes)] = True
        self.sizes = [sum(chunk.uncompressed_size for chunk in chunks) for chunks, _ in units]
        self.stream = open(path, 'rb')  # noqa: SIM115 - closed by close()
        self.pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix='bulkbag-reader')
        self.decompressor = zstandard.ZstdDecompressor()  # not shared: the thread's only
        self.pending: deque[Any] = deque()
        self.submitted = self.ahead = 0
        self._submit(0)

    def _fetch(self, chunks: list[Any], group_of: list[int]) -> _Located:
        descriptor = self.stream.fileno()
        read = _region_reader(descriptor, chunks)
        fetched = [_chunk_data(read, chunk, self.decompressor) for chunk in chunks]
        buffer = fetched[0][0] if len(fetched) == 1 else b''.join(data for data, _ in fetched)
        return _locate(chunks, fetched, group_of, buffer, self.msgtypes, self._wanted)

    def _submit(self, number: int) -> None:
        """Queue the batches up to ``number`` and those that fit in ``limit`` after it."""
        units, sizes = self.units, self.sizes
        while self.submitted < len(units) and (
                self.submitted <= number or self.ahead + sizes[self.submitted] <= self.limit):
            self.pending.append(self.pool.submit(self._fetch, *units[self.submitted]))
            self.ahead += sizes[self.submitted]
            self.submitted += 1

    def take(self, number: int) -> _Located:
        """Return the records of batch ``number`` (the batches are taken in order)."""
        self._submit(number)
        located = self.pending.popleft().result()
        self.ahead -= self.sizes[number]
        return located

    def close(self) -> None:
        """Cancel the batches not started, wait for the one being read, close the file."""
        try:
            self.pool.shutdown(wait=True, cancel_futures=True)
        finally:
            self.stream.close()


def _read_at(descriptor: int, offset: int, size: int) -> bytes:
    """Return ``size`` bytes of the file at ``offset`` (rosbags' error when it ends before)."""
    data = os.pread(descriptor, size, offset)
    if len(data) != size:
        raise storage_mcap.ReaderError(f'Truncated record at offset {offset}: expected {size} '
                                       f'bytes, got {len(data)}.')
    return data


def _region_reader(descriptor: int, chunks: list[Any]) -> Any:
    """Return ``read(offset, size) -> bytes-like`` for the records of ``chunks``.

    Chunks that lie one after the other in the file, with their message indexes (a recorder's),
    are read at once (one ``os.pread``: one wait for the interpreter lock, not three a chunk);
    otherwise, or when the file ends before, each read is its own (:func:`_read_at`: rosbags'
    error).
    """
    first = min(chunk.chunk_start_offset for chunk in chunks)
    end = max(chunk.chunk_start_offset + chunk.chunk_length + chunk.message_index_length
              for chunk in chunks)
    needed = sum(chunk.chunk_length + chunk.message_index_length for chunk in chunks)
    if end - first == needed:
        region = os.pread(descriptor, end - first, first)
        if len(region) == end - first:
            view = memoryview(region)
            return lambda offset, size: view[offset - first:offset - first + size]
    return lambda offset, size: _read_at(descriptor, offset, size)


def _chunk_data(read: Any, chunk: Any, decompressor: Any) -> tuple[bytes, bytes]:
    """Return the uncompressed records of ``chunk`` and its message index records.

    ``read(offset, size)`` gives the file's bytes (:func:`_region_reader`). The records are
    checked as rosbags checks them (size and CRC).
    """
    (crc,) = struct.unpack('<I', read(chunk.chunk_start_offset + 9 + 24, 4))
    compressed = read(chunk.chunk_start_offset + 9 + 40 + len(chunk.compression),
                      chunk.compressed_size)
    index = bytes(read(chunk.chunk_start_offset + chunk.chunk_length,
                       chunk.message_index_length))
    size = chunk.uncompressed_size
    if chunk.compression == 'zstd':
        # zstandard (mcap's) sized to the chunk: in this loop about half the time of the
        # decompressor rosbags uses. Whatever it cannot do, rosbags does, with its errors.
        try:
            raw = decompressor.decompress(compressed, max_output_size=size)
        except zstandard.ZstdError:
            raw = None
        if raw is not None and len(raw) == size and not (crc and crc32(raw) != crc):
            return raw, index
    return storage_mcap.decompress(bytes(compressed), chunk.compression, size, crc), index


@njit(cache=True, nogil=True)
def _u64(raw: np.ndarray, at: int) -> int:
    """The little-endian 8 bytes at ``at``, as an int64 bit pattern."""
    value = 0
    for k in range(8):
        value |= np.int64(raw[at + k]) << np.int64(8 * k)
    return value


@njit(cache=True, nogil=True)
def _record_sizes(raw: np.ndarray, log_time: np.ndarray, offset: np.ndarray, channel_id: int,
                  sizes: np.ndarray) -> bool:
    """Fill ``sizes`` with the record sizes at ``offset``; False if a record disagrees.

    Each record must be a message record of ``channel_id`` at ``log_time`` (int64 bit
    patterns), its prefix inside the chunk, its size at least the message's fixed fields.
    """
    total = raw.shape[0]
    for i in range(offset.shape[0]):
        at = offset[i]
        if at < 0 or at > total - _MESSAGE_PREFIX or raw[at] != _OP_MESSAGE:
            return False
        size = _u64(raw, at + 1)
        if size < 22 or (np.int64(raw[at + 9]) | np.int64(raw[at + 10]) << 8) != channel_id:
            return False
        if _u64(raw, at + 15) != log_time[i]:
            return False
        sizes[i] = size
    return True


@njit(cache=True, nogil=True)
def _same_bytes(raw: np.ndarray, starts: np.ndarray, runs: np.ndarray) -> bool:
    """Return True when every row (at ``starts``) has the first row's bytes in ``runs``.

    ``runs`` holds [low, high) byte ranges of a row, (n, 2). No early exit inside a run, so
    that the compiler can vectorise the comparison.
    """
    first = starts[0]
    for r in range(runs.shape[0]):
        low, high = runs[r, 0], runs[r, 1]
        expected = raw[first + low:first + high]
        differ = np.uint8(0)
        for i in range(1, starts.shape[0]):
            # Slices indexed from 0: no wraparound check, so the loop vectorises.
            row = raw[starts[i] + low:starts[i] + high]
            for j in range(high - low):
                differ |= row[j] ^ expected[j]
        if differ:
            return False
    return True


def warm_up() -> None:
    """Compile the reading kernels, or load them from numba's cache.

    Called with the argument types reading passes them, on a two-record chunk
    (``scripts/compile_cores.py``).
    """
    record = bytes([_OP_MESSAGE]) + struct.pack('<QHIQQ', 22 + 8, 1, 0, 7, 7) + bytes(8)
    data = record * 2
    index = struct.pack('<QQQQ', 7, 0, 7, len(record))
    raw = np.frombuffer(data, dtype=np.uint8)
    entries = np.frombuffer(index, dtype='<u8').reshape(-1, 2)
    starts = np.array([_MESSAGE_PREFIX, len(record) + _MESSAGE_PREFIX], dtype=np.int64)
    if (_checked_sizes(raw, entries, 1) is None
            or not _same_bytes(raw, starts, np.array([[0, 8]], dtype=np.int64))):
        raise RuntimeError('the reading kernels disagree with a well-formed chunk')


def _checked_sizes(raw: np.ndarray, entries: np.ndarray, channel_id: int) -> np.ndarray | None:
    """Return the record sizes of one channel's index entries, None if the records disagree.

    Each entry (log time, offset) must point at a message record of that channel and log
    time, its fixed fields inside the chunk (checked by ``_record_sizes``).
    """
    sizes = np.empty(len(entries), dtype=np.int64)
    signed = entries.view(np.int64)
    if not _record_sizes(raw, signed[:, 0], signed[:, 1], channel_id, sizes):
        return None
    return sizes


def _empty_records():
    empty = np.zeros(0, dtype=np.int64)
    return empty, empty, empty, empty


def _only_other_records(data: bytes, low: int, high: int) -> bool:
    """Return True when ``data[low:high]`` is whole records, none of them a message."""
    position = low
    while position < high:
        if data[position] == _OP_MESSAGE or position + 9 > high:
            return False
        (size,) = struct.unpack_from('<Q', data, position + 1)
        position += 9 + size
    return position == high


def _walk_records(data: bytes):
    """Return the message records of an uncompressed chunk, walked one by one (as rosbags)."""
    channels, times, starts, lengths = [], [], [], []
    position, end = 0, len(data)
    while position < end:
        opcode = data[position]
        (size,) = struct.unpack_from('<Q', data, position + 1)
        body = position + 9
        if body + size > end:
            raise storage_mcap.ReaderError(f'Truncated record at offset {position}.')
        if opcode == _OP_MESSAGE:
            channel_id, _, log_time, _ = struct.unpack_from('<HIQQ', data, body)
            channels.append(channel_id)
            times.append(log_time)
            starts.append(body + 22)
            lengths.append(size - 22)
        position = body + size
    return (np.asarray(channels, dtype=np.int64), np.asarray(times, dtype=np.int64),
            np.asarray(starts, dtype=np.int64), np.asarray(lengths, dtype=np.int64))


# --------------------------------------------------------------------------- column decoding


def _align(offset: int, size: int) -> int:
    """Align ``offset`` to ``size`` relative to the CDR payload (after the 4-byte header)."""
    return 4 + (offset - 4 + size - 1) // size * size


def _string(data: bytes, offset: int) -> tuple[str, int]:
    offset = _align(offset, 4)
    (length,) = struct.unpack_from('<I', data, offset)
    if length == 0 or offset + 4 + length > len(data) or data[offset + 3 + length] != 0:
        raise ValueError('bad CDR string')
    return data[offset + 4:offset + 3 + length].decode('utf-8'), offset + 4 + length


def _doubles(data: bytes, offset: int) -> tuple[int, int, int]:
    """Return (count, offset of the values, offset after them) of a float64 sequence."""
    offset = _align(offset, 4)
    (count,) = struct.unpack_from('<I', data, offset)
    offset += 4
    if count:
        offset = _align(offset, 8)
    return count, offset, offset + 8 * count


def _layout(msgtype: str, first: bytes):
    """Return (constant fields, float64 regions [(offset, count)]) of one message's layout."""
    if first[:4] != _CDR_LITTLE:
        raise ValueError('not little-endian CDR')
    frame_id, offset = _string(first, 12)
    if msgtype == 'geometry_msgs/msg/WrenchStamped':
        offset = _align(offset, 8)
        return (frame_id,), [(offset, 6)], offset + 48
    (count,) = struct.unpack_from('<I', first, _align(offset, 4))
    offset = _align(offset, 4) + 4
    names = []
    for _ in range(count):
        name, offset = _string(first, offset)
        names.append(name)
    regions = []
    for _ in range(3):
        count, values, offset = _doubles(first, offset)
        regions.append((values, count))
    return (frame_id, names), regions, offset


def _fixed_rows(msgtype: str, buffer: bytes, starts: np.ndarray, lengths: np.ndarray):
    """Return (constant fields, rows, float64 regions) of one layout, None if it varies."""
    length = int(lengths[0])
    if not (lengths == length).all():
        return None
    first_start = int(starts[0])
    first = buffer[first_start:first_start + length]
    try:
        constants, regions, end = _layout(msgtype, first)
    except (ValueError, struct.error, UnicodeDecodeError):
        return None
    if end != length:
        return None
    raw = np.frombuffer(buffer, dtype=np.uint8)
    if starts.min() < 0 or int(starts.max()) + length > len(raw):
        return None  # never from a checked chunk; the kernel below does not check bounds
    steps = np.diff(starts)
    if len(steps) and (steps == steps[0]).all() and steps[0] >= length:
        # Records at a fixed stride (one topic of a regular tick): a view, no copy.
        rows = np.lib.stride_tricks.as_strided(raw[first_start:], shape=(len(starts), length),
                                               strides=(int(steps[0]), 1), writeable=False)
    else:
        rows = raw[starts[:, None] + np.arange(length)]
    # The bytes that must be the same in every message: all but the stamp and the values.
    variable = sorted([(4, 12)] + [(offset, offset + 8 * count) for offset, count in regions])
    runs, low = [], 0
    for start, end in variable + [(length, length)]:
        if start > low:
            runs.append((low, start))
        low = max(low, end)
    if not _same_bytes(raw, starts, np.array(runs, dtype=np.int64).reshape(-1, 2)):
        return None
    return constants, rows, regions


def _materialize(msgtype: str, constants: tuple, rows: np.ndarray, regions) -> list[Any]:
    """Return the light messages of ``rows`` (messages of one fixed layout)."""
    sec = rows[:, 4:8].copy().view('<i4').ravel().tolist()
    nanosec = rows[:, 8:12].copy().view('<u4').ravel().tolist()
    stamps = map(_new, repeat(Time), zip(sec, nanosec, strict=True))
    frame_id = constants[0]
    headers = map(_new, repeat(Header), zip(stamps, repeat(frame_id)))
    if msgtype == 'geometry_msgs/msg/WrenchStamped':
        offset = regions[0][0]
        values = rows[:, offset:offset + 48].copy().view('<f8')
        force = map(_new, repeat(Vector3), values[:, 0:3].tolist())
        torque = map(_new, repeat(Vector3), values[:, 3:6].tolist())
        wrenches = map(_new, repeat(Wrench), zip(force, torque, strict=True))
        return list(map(_new, repeat(WrenchStamped), zip(headers, wrenches, strict=True)))
    names = constants[1]
    columns = []
    for offset, count in regions:
        if not count:
            columns.append(list(map(array, repeat('d', len(rows)))))
            continue
        # One array of all the rows' values, cut into one array per message (C slicing).
        values = array('d', rows[:, offset:offset + 8 * count].tobytes())
        starts = range(0, len(rows) * count, count)
        columns.append(list(map(values.__getitem__,
                                map(slice, starts, range(count, len(values) + 1, count)))))
    # One list of names per message, as rclpy gives (never shared between messages).
    return list(map(_new, repeat(JointState),
                    zip(headers, map(list, repeat(names, len(rows))), *columns,
                        strict=True)))


__all__ = ['LIGHT_TYPES', 'Batch', 'BulkMcap', 'Columns', 'Header', 'JointState', 'Time',
           'TopicNeed', 'Vector3', 'Wrench', 'WrenchStamped', 'unusable_reason']
