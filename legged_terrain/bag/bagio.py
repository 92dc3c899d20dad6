"""Read and write rosbag2 bags (MCAP, sqlite3) through rosbags', mcap's public APIs; no rclpy.

- ``make_typestore()``: the ROS 2 Jazzy types plus the project's ``legged_terrain_msgs`` types,
  registered from their ``.msg`` text (found in the source tree's ``msg_defs/msg`` and in the
  installed share of ``legged_terrain_msgs`` through the ament index).
- ``BagReader``: opens a bag directory (metadata.yaml + storage files, split bags included) or a
  bare ``.mcap``/``.db3`` file with rosbags' ``Reader`` and explains in one ``BagError`` what
  is wrong when it cannot be read. Topics whose type cannot be decoded are listed with the
  reason. ``messages`` yields CDR bytes in bag-time order, read per storage file: MCAP by
  reading the chunks the summary indexes (``method='chunks'``, per the MCAP specification) or
  with mcap's ``iter_messages``, sqlite3 with rosbags (``method='rosbags'``); every MCAP chunk's
  CRC is checked by both methods, a mismatch is the same ``BagError``.
- ``BagWriter``: writes a rosbag2 bag (MCAP by default through mcap's ``Writer``, sqlite3 by
  rosbags' ``Writer``; metadata version 9) with the message definitions of every type inside,
  so that the real ``ros2 bag`` tools and any MCAP reader can open and decode it; ``flush``
  makes what was written survive the death of the process (MCAP chunk written, sqlite3 commit).
- ``recover``: what a killed writer left (no metadata.yaml, an MCAP file without its summary,
  an sqlite3 transaction left open) into a new, closed bag, read record by record.

rosbags' ``Reader.messages`` matches a storage's connections to metadata.yaml's on the offered
QoS too, which the real rosbag2 tools write differently in the two places (the talker bags of
ros2/rosbag2 yield no message through it); ``BagReader`` reads each storage file on its own
and matches on the topic only.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
import heapq
import os
from pathlib import Path
import re
import struct
from typing import Any, BinaryIO, NamedTuple
import zlib

from mcap.reader import make_reader
from mcap.records import ChunkIndex
from rosbags.interfaces import (
    MessageDefinitionFormat,
    Nodetype,
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.rosbag2.metadata import dump_qos_v9
from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg
from rosbags.typesys import get_typestore as _rosbags_typestore
import yaml

CUSTOM_PACKAGE = 'legged_terrain_msgs'
SOURCE_MSG_DIR = Path(__file__).resolve().parents[1] / 'msg_defs' / 'msg'
LATCHED_TOPICS = frozenset({'terrain/estimate', 'gait/parameters', 'ground_truth/terrain'})
"""Topics replayed as latched even when the bag's metadata does not say so."""
STORAGES = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}
BAG_VERSION = 9
READ_METHODS = ('auto', 'chunks', 'rosbags')


class BagError(ValueError):
    """A path that is not a readable bag, or a bag operation that cannot be done."""


# --------------------------------------------------------------------------- types


def msg_definition_dirs() -> list[Path]:
    """Return the folders holding ``legged_terrain_msgs``' ``.msg`` files, installed first."""
    dirs: list[Path] = []
    try:
        from ament_index_python.packages import (
            PackageNotFoundError,
            get_package_share_directory,
        )
        try:
            dirs.append(Path(get_package_share_directory(CUSTOM_PACKAGE)) / 'msg')
        except (PackageNotFoundError, ValueError, KeyError, OSError):
            pass
    except ImportError:
        pass
    dirs.append(SOURCE_MSG_DIR)
    return [d for d in dirs if d.is_dir()]


def custom_type_definitions() -> dict[str, Any]:
    """Return the rosbags field definitions of every ``legged_terrain_msgs`` message."""
    types: dict[str, Any] = {}
    for folder in reversed(msg_definition_dirs()):  # installed definitions win
        for path in sorted(folder.glob('*.msg')):
            name = f'{CUSTOM_PACKAGE}/msg/{path.stem}'
            types.update(get_types_from_msg(path.read_text(encoding='utf-8'), name))
    return types


def make_typestore() -> Any:
    """Return a new typestore with the ROS 2 Jazzy types and the custom types registered."""
    store = _rosbags_typestore(Stores.ROS2_JAZZY)
    store.register(custom_type_definitions())
    return store


# --------------------------------------------------------------------------- QoS


def make_qos(reliable: bool = True, transient_local: bool = False, depth: int = 10,
             keep_all: bool = False) -> Qos:
    """Return a rosbags QoS record (what rosbag2 stores as a topic's offered QoS)."""
    zero = QosTime(0, 0)
    return Qos(
        history=QosHistory.KEEP_ALL if keep_all else QosHistory.KEEP_LAST, depth=int(depth),
        reliability=QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
        durability=QosDurability.TRANSIENT_LOCAL if transient_local else QosDurability.VOLATILE,
        deadline=zero, lifespan=zero, liveliness=QosLiveliness.AUTOMATIC,
        liveliness_lease_duration=zero, avoid_ros_namespace_conventions=False)


def is_latched(topic: str, qos: Sequence[Qos] = ()) -> bool:
    """Return True when ``topic`` is latched: offered transient local, or a known latched name."""
    if topic.lstrip('/') in LATCHED_TOPICS:
        return True
    return any(q.durability == QosDurability.TRANSIENT_LOCAL for q in qos)


# --------------------------------------------------------------------------- reading


@dataclass(frozen=True)
class BagTopic:
    """One topic of a bag: type, message count, QoS and whether its type can be decoded."""

    name: str
    msgtype: str
    count: int
    serialization_format: str
    qos: tuple[Qos, ...]
    latched: bool
    decodable: bool
    reason: str = ''
    definition_differs: bool = False
    """True when the bag's definition of the type differs from the ROS 2 Jazzy one."""


class BagMessage(NamedTuple):
    """One message: topic, type, bag timestamp (ns), CDR bytes, and the decoded object."""

    topic: str
    msgtype: str
    timestamp_ns: int
    data: bytes
    decoded: Any = None


@dataclass(frozen=True)
class BagInfo:
    """What ``legged-terrain bag info`` prints."""

    path: str
    storage: str
    files: tuple[str, ...]
    message_count: int
    start_ns: int
    end_ns: int
    topics: tuple[BagTopic, ...] = field(default_factory=tuple)

    @property
    def duration_s(self) -> float:
        """Return the time between the first and the last message, s (0 when empty)."""
        return max(0, self.end_ns - self.start_ns) / 1e9


def count_inconsistency(info: BagInfo, metadata: dict[str, Any] | None = None) -> str:
    """Return what is inconsistent in a bag's counts and times, or '' when nothing is.

    ``info`` is what the reader found (rosbags reads the counts from metadata.yaml when there is
    one); ``metadata`` is metadata.yaml's rosbag2_bagfile_information, when there is one.
    Counts are never negative; the topics' counts add up to the bag's, and so do the files'
    in metadata.yaml; the end is not before the start.
    """
    counts = [(f'topic {t.name}', t.count) for t in info.topics]
    for what, count in [('message count', info.message_count), *counts]:
        if not isinstance(count, int) or count < 0:
            return f'{what} is {count!r}, expected a count >= 0'
    if info.topics and sum(c for _, c in counts) != info.message_count:
        return (f"message count {info.message_count} differs from the sum of the topics' "
                f'{sum(c for _, c in counts)}')
    if info.message_count and info.end_ns < info.start_ns:
        return f'the end ({info.end_ns} ns) is before the start ({info.start_ns} ns)'
    if not isinstance(metadata, dict):
        return ''
    declared = metadata.get('message_count')
    if declared is not None and declared != info.message_count:
        return (f'metadata.yaml says message_count {declared!r}, its topics hold '
                f'{info.message_count}')
    files = metadata.get('files')
    if isinstance(files, list) and files and all(isinstance(f, dict) for f in files):
        per_file = [f.get('message_count') for f in files]
        if any(not isinstance(c, int) or c < 0 for c in per_file):
            return f'metadata.yaml file message counts {per_file} are not counts >= 0'
        if sum(per_file) != info.message_count:
            return (f"metadata.yaml files' message counts add up to {sum(per_file)}, its "
                    f'topics hold {info.message_count}')
    return ''


def _parse_definition(msgdef: Any, msgtype: str) -> dict[str, Any]:
    if msgdef.format == MessageDefinitionFormat.MSG:
        return dict(get_types_from_msg(msgdef.data, msgtype))
    separator = '=' * 80 + '\n'
    types: dict[str, Any] = {}
    if msgdef.data.startswith(f'{separator}IDL: '):
        for part in msgdef.data.split(separator)[1:]:
            types.update(get_types_from_idl(part.split('\n', 1)[1]))
    else:
        types.update(get_types_from_idl(msgdef.data))
    return types


def with_dependencies(types: dict[str, Any], known: dict[str, Any]) -> dict[str, Any]:
    """Return rosbags field definitions ``types`` plus those of ``known`` they refer to.

    Every message type a field of ``types`` names (directly, or as the element of an array or
    sequence) and that ``types`` does not define is taken from ``known``, transitively.
    """
    out = dict(types)
    todo = list(out)
    while todo:
        _, fields = out[todo.pop()]
        for _, (kind, detail) in fields:
            while kind in (Nodetype.ARRAY, Nodetype.SEQUENCE):
                kind, detail = detail[0]
            if kind == Nodetype.NAME and detail not in out and detail in known:
                out[detail] = known[detail]
                todo.append(detail)
    return out


# -- MCAP chunks, read as the MCAP specification lays them out (https://mcap.dev/spec)

_CHUNK_FIELDS = struct.Struct('<QQQI')
"""Chunk record (op 0x06) after its opcode and length: message_start_time, message_end_time,
uncompressed_size, uncompressed_crc; then compression (string) and records (byte array)."""
_MESSAGE_FIELDS = struct.Struct('<QHIQQ')
"""Message record (op 0x05) after its opcode: record length, channel_id, sequence, log_time,
publish_time; the data fills the rest of the record."""
_LENGTH = struct.Struct('<Q')
Item = tuple[int, int, int, bytes]
"""A message of a chunk: log_time ns, order, channel_id, data."""
_MESSAGE_OP = 0x05
_CHUNK_OP = 0x06
_MCAP_MAGIC = b'\x89MCAP0\r\n'


_FOOTER_RECORD_SIZE = 1 + 8 + 20
"""Footer record (opcode, length, summary_start, summary_offset_start, summary_crc), which ends
an MCAP file before its closing magic."""


def check_summary_crc(path: Path, bag: str | os.PathLike[str] | None = None) -> None:
    """Check the CRC of the summary section of MCAP file ``path`` (the footer's summary_crc).

    The footer is read by mcap's record reader. The CRC covers the summary section and the
    footer up to the CRC itself; 0 means not computed, and a file without a summary or without a
    footer (truncated: rosbags' reader says so) is not checked. A bad byte there (a chunk index,
    a channel, the statistics) would otherwise be read as if it were so, or fail as a decoding
    error that names no file (mcap's ``get_summary`` does not check this CRC). ``bag`` names
    the bag to recover in the error (default ``path``).

    Raises:
        BagError: the summary section fails its CRC check, or the footer points outside the
            file.
    """
    from mcap.records import Footer
    from mcap.stream_reader import StreamReader

    where = path.stat().st_size - len(_MCAP_MAGIC) - _FOOTER_RECORD_SIZE
    if where < len(_MCAP_MAGIC):
        return
    with path.open('rb') as stream:
        stream.seek(where)
        try:
            footer = next(StreamReader(stream, skip_magic=True).records)
        except Exception:  # noqa: BLE001 - no footer there: a truncated file, said elsewhere
            return
        if not isinstance(footer, Footer) or footer.summary_start == 0 or (
                footer.summary_crc == 0):
            return
        start = footer.summary_start
        hint = f'; `legged-terrain bag recover {bag or path}` reads its messages without it'
        if not len(_MCAP_MAGIC) <= start <= where:
            raise BagError(f'{path}: its footer points to a summary section at byte {start}, '
                           f'outside the file: the file is corrupt{hint}')
        stream.seek(start)
        covered = stream.read(where + _FOOTER_RECORD_SIZE - 4 - start)  # up to the CRC itself
    if zlib.crc32(covered) != footer.summary_crc:
        raise BagError(f'{path}: its summary section (the index at its end) fails its CRC '
                       f'check: the file is corrupt{hint}')


def read_chunk(stream: BinaryIO, index: ChunkIndex, name: str) -> bytes:
    """Return the uncompressed records of the chunk that ``index`` points to in ``stream``.

    The chunk's CRC32 of its uncompressed records is checked when it is not 0 (0 = not
    computed). ``name`` names the file in errors.

    Raises:
        BagError: a truncated or corrupt chunk, or an unknown compression.
    """
    where = f'{name}: the chunk at byte {index.chunk_start_offset}'
    stream.seek(index.chunk_start_offset)
    record = stream.read(index.chunk_length)
    if len(record) != index.chunk_length or record[0] != _CHUNK_OP:
        raise BagError(f'{where} is truncated or no chunk record (the file is corrupt)')
    try:
        _, _, size, crc = _CHUNK_FIELDS.unpack_from(record, 9)
        offset = 9 + _CHUNK_FIELDS.size
        (length,) = struct.unpack_from('<I', record, offset)
        compression = record[offset + 4:offset + 4 + length].decode()
        offset += 4 + length
        (length,) = _LENGTH.unpack_from(record, offset)
        payload = record[offset + 8:offset + 8 + length]
        if compression == '':
            data = payload
        elif compression == 'zstd':
            import zstandard

            data = zstandard.ZstdDecompressor().decompress(payload, max_output_size=size)
        elif compression == 'lz4':
            import lz4.frame

            data = lz4.frame.decompress(payload)
        else:
            raise BagError(f'{where} has an unknown compression {compression!r}')
    except BagError:
        raise
    except Exception as error:  # noqa: BLE001 - a corrupt chunk becomes one BagError
        raise BagError(f'{where} cannot be read ({error}): the file is corrupt') from error
    if len(data) != size:
        raise BagError(f'{where} holds {len(data)} bytes instead of {size}: the file is corrupt')
    if crc and zlib.crc32(data) != crc:
        raise BagError(f'{where} fails its CRC check: the file is corrupt')
    return data


def chunk_messages(data: bytes, channels: Iterable[int], rank: int,
                   start_ns: int = 0, stop_ns: int = 2**64) -> list[Item]:
    """Return the Message records of ``channels`` in a chunk's uncompressed ``data``.

    Each is (log_time ns, order, channel_id, data), sorted; order is ``rank`` << 32 plus the
    record's place in the chunk, so that equal log times keep the file's record order.
    Only log times in [``start_ns``, ``stop_ns``) are kept.

    Raises:
        BagError: a record that runs past the end of the chunk.
    """
    wanted = set(channels)
    found = []
    offset, end, place = 0, len(data), rank << 32
    unpack = _MESSAGE_FIELDS.unpack_from
    while offset < end:
        if offset + 9 > end:
            raise BagError('a chunk ends inside a record header: the file is corrupt')
        if data[offset] == _MESSAGE_OP:
            length, channel, _, log_time, _ = unpack(data, offset + 1)
            if channel in wanted and start_ns <= log_time < stop_ns:
                found.append((log_time, place, channel, data[offset + 31:offset + 9 + length]))
        else:
            (length,) = _LENGTH.unpack_from(data, offset + 1)
        offset += 9 + length
        place += 1
    if offset != end:
        raise BagError('a record runs past the end of its chunk: the file is corrupt')
    found.sort()
    return found


def _merge_runs(runs: Iterable[tuple[tuple[int, int], Any]]) -> Iterator[Item]:
    """Yield the items of sorted runs in order, loading each run only when it is needed.

    ``runs`` yields (lower bound of its items' (log_time, order), loader), in the bound's
    order; a loader returns its sorted items. Chunks may overlap in time; a run is taken whole
    while nothing loaded or still to load can come before its next item.
    """
    heap: list[tuple[Any, int, list[Any]]] = []

    def drain(bound: tuple[int, int] | None) -> Iterator[Item]:
        while heap and (bound is None or heap[0][0] < bound):
            _, position, items = heapq.heappop(heap)
            limit = heap[0][0] if heap else bound
            if bound is not None and limit is not None and bound < limit:
                limit = bound
            end = len(items)
            while position < end and (limit is None or items[position] < limit):
                yield items[position]
                position += 1
            if position < end:
                heapq.heappush(heap, (items[position][:2], position, items))

    for bound, load in runs:
        yield from drain(bound)
        items = load()
        if items:
            heapq.heappush(heap, (items[0][:2], 0, items))
    yield from drain(None)


# --------------------------------------------------------------------------- reading


class BagReader:
    """Read one rosbag2 bag (directory or bare storage file).

    Use as a context manager; ``open`` raises ``BagError`` saying why a bag cannot be read:
    missing path, no metadata.yaml (not a bag, or one still being written), unknown storage or
    serialization format, truncated or corrupt storage files, counts that do not add up
    (``count_inconsistency``: every command reading a bag refuses the same bags).
    """

    def __init__(self, path: str | os.PathLike[str], typestore: Any = None) -> None:
        self.path = Path(path)
        self.typestore = typestore if typestore is not None else make_typestore()
        self._reader: Reader | None = None
        self._topics: dict[str, BagTopic] = {}
        self._files: list[Path] = []
        self._stores: list[Any] = [self.typestore]
        self.decode_errors: dict[str, int] = {}
        """Messages skipped by ``messages(decode=True)`` because they did not decode, by topic."""

    # -- opening

    def open(self) -> None:
        """Open and check the bag; raise ``BagError`` with the reason when it is unusable."""
        path = self.path
        if not path.exists():
            raise BagError(f'{path}: no such file or directory')
        if path.is_dir() and not (path / 'metadata.yaml').is_file():
            files = sorted(p.name for p in path.iterdir() if p.suffix in ('.mcap', '.db3'))
            hint = (f'; to read the storage file alone pass its path ({path / files[0]})'
                    if files else '')
            raise BagError(f'{path} has no metadata.yaml: not a rosbag2 bag, a bag still being '
                           f'written, or one whose recorder did not close it (recover it with '
                           f'`legged-terrain bag recover {path}`){hint}')
        if path.is_file() and path.suffix not in ('.mcap', '.db3'):
            raise BagError(f'{path} is not a bag: expected a bag directory or a .mcap or .db3 '
                           f'file, got a {path.suffix or "suffix-less"} file')
        try:
            information = self._metadata()
            files: list[Path] | None = self._storage_files(information)
        except Exception:  # noqa: BLE001 - rosbags' reader says what is wrong with it
            information, files = None, None
        for file in files or []:
            if file.suffix == '.mcap' and file.is_file():
                check_summary_crc(file, self.path)
        try:
            reader = Reader(path)
            reader.open()
        except Exception as error:  # noqa: BLE001 - every reader failure becomes one BagError
            raise BagError(self._explain(error)) from error
        self._reader = reader
        if reader.compression_mode == 'file':
            self.close()
            raise BagError(f'cannot read bag {path}: its storage files are compressed whole '
                           "(compression mode 'file'); decompress them first")
        if files is None:  # read by rosbags but not by pyyaml: its error, as before
            information = self._metadata()
            files = self._storage_files(information)
        self._files = files
        self._topics = self._check_topics(reader)
        problem = count_inconsistency(self.info(), information)
        if problem:
            self.close()
            raise BagError(f'{path}: the bag metadata is inconsistent: {problem}')

    def _metadata(self) -> dict[str, Any] | None:
        """Return metadata.yaml's rosbag2_bagfile_information, None for a bare storage file."""
        if self.path.is_file():
            return None
        text = (self.path / 'metadata.yaml').read_text(encoding='utf-8')
        return yaml.safe_load(text)['rosbag2_bagfile_information']

    def _storage_files(self, information: dict[str, Any] | None) -> list[Path]:
        """Return the storage files, in metadata.yaml's order (split bags)."""
        if information is None:
            return [self.path]
        files = []
        for relative in information.get('relative_file_paths') or []:
            candidate = self.path / relative
            if not candidate.exists():  # before version 4 the paths hold the bag's name
                candidate = self.path / Path(relative).name
            files.append(candidate)
        return files

    def _explain(self, error: Exception) -> str:
        # One line: a YAML error's own text spans several, with a caret under the column.
        text = (str(error).strip().splitlines() or [type(error).__name__])[0].strip()
        if isinstance(error, (MemoryError, OverflowError, TypeError, IndexError,
                              UnicodeDecodeError)):
            # What a reader trips over in garbage: a length field of gigabytes, a record cut
            # short (a cut file, random bytes in its summary).
            return (f'cannot read bag {self.path}: its storage file is corrupt or truncated '
                    f'({type(error).__name__} while reading it)')
        if 'Serialization format' in text:
            return (f'cannot read bag {self.path}: {text} Only CDR-serialized bags (ROS 2) '
                    'can be read')
        if isinstance(error, (struct.error, EOFError)) or 'truncat' in text.lower() \
                or 'magic' in text.lower() or 'footer' in text.lower():
            return (f'cannot read bag {self.path}: {text} (the storage file is truncated, '
                    'corrupt, or still being written)')
        return f'cannot read bag {self.path}: {type(error).__name__}: {text}'

    def _check_topics(self, reader: Reader) -> dict[str, BagTopic]:
        # Decode with the definitions stored in the bag (what it was written with), falling
        # back to the Jazzy and custom types; a definition that cannot be parsed skips its topic.
        # Only the bag's types and what they reference are registered: registering every Jazzy
        # type again costs 0.2 s of start-up.
        base = self.typestore
        merged: dict[str, Any] = {}
        failed: dict[str, str] = {}
        parsed: set[tuple[str, str]] = set()  # one parse per definition (legs share types)
        for connection in reader.connections:
            msgdef = connection.msgdef
            if msgdef.format == MessageDefinitionFormat.NONE or not msgdef.data:
                if connection.msgtype in base.fielddefs:
                    merged.setdefault(connection.msgtype, base.fielddefs[connection.msgtype])
                continue
            if (connection.msgtype, msgdef.data) in parsed:
                continue
            parsed.add((connection.msgtype, msgdef.data))
            try:
                merged.update(_parse_definition(msgdef, connection.msgtype))
            except Exception as error:  # noqa: BLE001 - an unparsable definition skips a topic
                first = str(error).strip().splitlines()[0] if str(error).strip() else ''
                failed[connection.msgtype] = (
                    f'its definition in the bag cannot be parsed ({first})')
        store = _rosbags_typestore(Stores.EMPTY)
        store.register(with_dependencies(merged, base.fielddefs))
        self.typestore = store
        self._stores = [store, base]
        topics: dict[str, BagTopic] = {}
        for connection in reader.connections:
            ext = connection.ext
            fmt = getattr(ext, 'serialization_format', 'cdr')
            qos = tuple(getattr(ext, 'offered_qos_profiles', ()) or ())
            msgtype = connection.msgtype
            reason = failed.get(msgtype, '')
            if not reason and msgtype not in store.fielddefs:
                reason = f'type {msgtype} is unknown and the bag carries no definition of it'
            differs = False
            if not reason and msgtype in base.fielddefs:
                try:
                    differs = base.hash_rihs01(msgtype) != store.hash_rihs01(msgtype)
                except Exception:  # noqa: BLE001
                    differs = False
            previous = topics.get(connection.topic)
            count = connection.msgcount + (previous.count if previous else 0)
            topics[connection.topic] = BagTopic(
                name=connection.topic, msgtype=msgtype, count=count,
                serialization_format=fmt, qos=qos, latched=is_latched(connection.topic, qos),
                decodable=not reason, reason=reason, definition_differs=differs)
        return topics

    def close(self) -> None:
        """Close the bag."""
        if self._reader is not None:
            reader, self._reader = self._reader, None
            reader.close()

    def __enter__(self) -> BagReader:
        """Open the bag."""
        self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        """Close the bag."""
        self.close()

    # -- what is inside

    def _opened(self) -> Reader:
        if self._reader is None:
            raise BagError(f'bag {self.path} is not open')
        return self._reader

    @property
    def topics(self) -> dict[str, BagTopic]:
        """Return the topics by name."""
        self._opened()
        return dict(self._topics)

    @property
    def storage(self) -> str:
        """Return the storage identifier, 'mcap' or 'sqlite3'."""
        self._opened()
        suffixes = {f.suffix for f in self._files}
        return 'mcap' if suffixes == {'.mcap'} else 'sqlite3' if suffixes == {'.db3'} else (
            'unknown')

    @property
    def files(self) -> tuple[Path, ...]:
        """Return the storage files, in their order (several for a split bag)."""
        self._opened()
        return tuple(self._files)

    def info(self) -> BagInfo:
        """Return the bag's summary."""
        reader = self._opened()
        count = reader.message_count
        start = reader.start_time if count else 0
        end = max(start, reader.end_time - 1) if count else 0
        return BagInfo(path=str(self.path), storage=self.storage,
                       files=tuple(str(f) for f in self._files), message_count=count,
                       start_ns=start, end_ns=end,
                       topics=tuple(self._topics[k] for k in sorted(self._topics)))

    def deserialize(self, data: bytes, msgtype: str) -> Any:
        """Return the rosbags object of CDR ``data`` of type ``msgtype``.

        Uses the bag's own definition of the type, or the Jazzy one when that is the one that
        decodes (some storages carry incomplete definitions).
        """
        error: Exception | None = None
        for store in self._stores:
            if msgtype not in store.fielddefs:
                continue
            try:
                return store.deserialize_cdr(data, msgtype)
            except Exception as failure:  # noqa: BLE001 - try the other definition
                error = failure
        raise BagError(f'cannot decode a {msgtype} message: {error}')

    def can_read_chunks(self) -> bool:
        """Return True when every storage file is MCAP with a summary indexing its chunks.

        Raises:
            BagError: a summary that cannot be read (the file is corrupt).
        """
        self._opened()
        if self.storage != 'mcap':
            return False
        for path in self._files:
            with path.open('rb') as stream:
                summary = _read_summary(make_reader(stream), path)
                if summary is None or (summary.statistics is not None
                                       and summary.statistics.message_count
                                       and not summary.chunk_indexes):
                    return False
        return True

    def messages(self, topics: Iterable[str] | None = None, start_ns: int | None = None,
                 stop_ns: int | None = None, decode: bool = False,
                 method: str = 'auto') -> Iterator[BagMessage]:
        """Yield the messages of ``topics`` (all when None) in bag-timestamp order.

        Equal timestamps keep the order of the storage files and of the records in them.
        ``start_ns``/``stop_ns`` bound the bag timestamps (start inclusive, stop exclusive).
        With ``decode`` only decodable topics are read and ``BagMessage.decoded`` is set.
        ``method``: 'chunks' reads MCAP chunks through their summary's index (``BagError``
        when the bag is not MCAP with a summary), 'rosbags' the libraries' message readers
        (mcap's ``iter_messages``, rosbags' sqlite3 reader), 'auto' chunks when possible.
        Every method checks the CRC of each MCAP chunk it reads (one not computed, 0, is not):
        a mismatch is a ``BagError`` naming the file and the chunk.
        """
        self._opened()
        if method not in READ_METHODS:
            raise BagError(f'unknown read method {method!r}: expected one of {READ_METHODS}')
        if method == 'auto':
            method = 'chunks' if self.can_read_chunks() else 'rosbags'
        elif method == 'chunks' and not self.can_read_chunks():
            raise BagError(f'cannot read {self.path} by chunks: not an MCAP bag whose files '
                           'have a summary indexing their chunks')
        wanted = set(self._topics) if topics is None else set(topics) & set(self._topics)
        if decode:
            wanted = {t for t in wanted if self._topics[t].decodable}
        if not wanted:
            return
        start = 0 if start_ns is None else max(0, start_ns)
        stop = 2**64 if stop_ns is None else stop_ns
        read = self._file_chunks if method == 'chunks' else self._file_messages
        streams = [read(path, wanted, start, stop) for path in self._files]
        merged = streams[0] if len(streams) == 1 else heapq.merge(
            *streams, key=lambda m: m.timestamp_ns)
        try:
            if not decode:
                yield from merged
                return
            for message in merged:
                try:
                    decoded = self.deserialize(message.data, message.msgtype)
                except BagError:  # one bad message is a counted drop
                    self.decode_errors[message.topic] = (
                        self.decode_errors.get(message.topic, 0) + 1)
                    continue
                yield message._replace(decoded=decoded)
        except BagError:
            raise
        except Exception as error:  # noqa: BLE001 - a storage failing mid-read becomes BagError
            raise BagError(self._explain(error)) from error

    def _file_chunks(self, path: Path, wanted: set[str], start: int,
                     stop: int) -> Iterator[BagMessage]:
        """Yield the messages of one MCAP file by its chunks, in (log_time, record) order."""
        with path.open('rb') as stream:
            summary = make_reader(stream).get_summary()
            assert summary is not None  # checked by can_read_chunks
            names = {cid: (c.topic, self._topics[c.topic].msgtype)
                     for cid, c in summary.channels.items() if c.topic in wanted}
            ranked = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
            chunks = sorted(
                ((index.message_start_time, rank << 32), rank, index)
                for rank, index in enumerate(ranked)
                if index.message_start_time < stop and index.message_end_time >= start
                and (not index.message_index_offsets
                     or any(cid in names for cid in index.message_index_offsets)))

            def loader(rank: int, index: ChunkIndex) -> Any:
                return lambda: chunk_messages(read_chunk(stream, index, str(path)), names,
                                              rank, start, stop)

            runs = ((bound, loader(rank, index)) for bound, rank, index in chunks)
            for log_time, _, channel, data in _merge_runs(runs):
                topic, msgtype = names[channel]
                yield BagMessage(topic, msgtype, log_time, data)

    def _file_messages(self, path: Path, wanted: set[str], start: int,
                       stop: int) -> Iterator[BagMessage]:
        """Yield the messages of one storage file through the libraries' message readers."""
        if path.suffix == '.mcap':
            yield from self._mcap_messages(path, wanted, start, stop)
            return
        decompress = None
        if self._opened().compression_mode == 'message':
            import zstandard

            decompress = zstandard.ZstdDecompressor().decompress
        with Reader(path) as reader:  # the file's own connections: no QoS to match
            connections = [c for c in reader.connections if c.topic in wanted]
            if not connections:
                return
            for connection, timestamp, data in reader.messages(
                    connections, start, stop if stop < 2**63 else None):
                yield BagMessage(connection.topic, self._topics[connection.topic].msgtype,
                                 timestamp, decompress(data) if decompress else bytes(data))

    def _mcap_messages(self, path: Path, wanted: set[str], start: int,
                       stop: int) -> Iterator[BagMessage]:
        """Yield the messages of one MCAP file through mcap's reader, every CRC checked.

        mcap's seeking reader checks the CRC of each chunk it reads when asked to; without a
        summary indexing the chunks it reads the file from its start with a non-seeking
        reader that it does not ask to: that one is made here, checking the chunks' and the
        data section's CRCs. A CRC that does not match, or a chunk that does not decompress, is
        a ``BagError`` worded as ``read_chunk``'s.
        """
        from mcap.reader import NonSeekingReader
        from mcap.stream_reader import CRCValidationError
        import zstandard

        ending = stop if stop < 2**63 else None
        with path.open('rb') as stream:
            reader: Any = make_reader(stream, validate_crcs=True)
            summary = _read_summary(reader, path)
            if summary is None or not summary.chunk_indexes:
                stream.seek(0)
                reader = NonSeekingReader(stream, validate_crcs=True)
            try:
                for _, channel, message in reader.iter_messages(
                        topics=sorted(wanted), starting_at=start, ending_before=ending,
                        log_time_order=True):
                    yield BagMessage(channel.topic, self._topics[channel.topic].msgtype,
                                     message.log_time, message.data)
            except CRCValidationError as error:
                raise BagError(_crc_failure(path, error.record, summary)) from error
            except zstandard.ZstdError as error:
                raise BagError(f'{path}: a chunk cannot be read ({error}): the file is '
                               'corrupt') from error


def _read_summary(reader: Any, path: Path) -> Any:
    """Return the summary of mcap's ``reader`` of file ``path`` (None when it has none).

    Raises:
        BagError: the summary cannot be read: garbage in it that its CRC (0, not computed) did
            not reveal when the bag was opened (``check_summary_crc``).
    """
    try:
        return reader.get_summary()
    except Exception as error:  # noqa: BLE001 - every summary failure becomes one BagError
        raise BagError(f'{path}: its summary section (the index at its end) cannot be read '
                       f'({type(error).__name__}): the file is corrupt') from error


def _crc_failure(path: Path, record: Any, summary: Any) -> str:
    """Return the one-line error of an MCAP ``record`` (Chunk, DataEnd) failing its CRC check.

    A chunk is named by its offset, as ``read_chunk`` names it, when ``summary`` indexes one
    chunk of the same times and size.
    """
    from mcap.records import Chunk

    if not isinstance(record, Chunk):
        return f'{path}: its data section fails its CRC check: the file is corrupt'
    offsets = [index.chunk_start_offset for index in (summary.chunk_indexes if summary else [])
               if (index.message_start_time, index.message_end_time, index.uncompressed_size)
               == (record.message_start_time, record.message_end_time,
                   record.uncompressed_size)]
    where = f'the chunk at byte {offsets[0]}' if len(offsets) == 1 else 'a chunk'
    return f'{path}: {where} fails its CRC check: the file is corrupt'


def inspect(path: str | os.PathLike[str]) -> BagInfo:
    """Return the summary of the bag at ``path``; ``BagError`` when it is not a readable bag."""
    with BagReader(path) as reader:
        return reader.info()


# --------------------------------------------------------------------------- writing

MCAP_CHUNK_BYTES = 2**20
"""An MCAP chunk is closed once its records exceed this many bytes (as rosbags and ros2 bag)."""
_IDL_PREFIX = '=' * 80 + '\nIDL: '


def message_definition(typestore: Any, msgtype: str) -> tuple[str, str]:
    """Return the ROS 2 message definition text and the RIHS01 hash of ``msgtype``.

    What rosbags' writer stores for a connection.
    """
    return (typestore.generate_msgdef(msgtype, ros_version=2)[0],
            typestore.hash_rihs01(msgtype))


class _MetadataDumper(yaml.SafeDumper):
    """pyyaml's safe dumper that writes no alias and quotes YAML 1.2's numbers.

    rosbags reads metadata.yaml as YAML 1.2 (ruamel.yaml), as does ros2 bag (yaml-cpp): a
    string they read as a number (1e3, 0o17, ...) must be quoted, which YAML 1.1 does not do.
    """

    def ignore_aliases(self, data: Any) -> bool:
        """Write every value out where it is used (rosbag2 metadata has no alias)."""
        return True


_MetadataDumper.add_implicit_resolver(
    'tag:yaml.org,2002:int', re.compile(r'[-+]?[0-9_]+\Z|0o[0-7_]+\Z|0x[0-9a-fA-F_]+\Z'),
    list('-+0123456789'))
_MetadataDumper.add_implicit_resolver(
    'tag:yaml.org,2002:float',
    re.compile(r'[-+]?(\.[0-9_]+|[0-9_]+(\.[0-9_]*)?)([eE][-+]?[0-9_]+)?\Z'),
    list('-+0123456789.'))


def dump_yaml(document: Any) -> str:
    """Return ``document`` as block-style YAML (pyyaml's safe dumper, keys sorted)."""
    return yaml.dump(document, Dumper=_MetadataDumper, default_flow_style=False,
                     allow_unicode=True)


@dataclass
class _Connection:
    """A topic's connection as rosbag2's metadata lists it."""

    id: int
    topic: str
    msgtype: str
    qos: list[Qos]
    digest: str
    count: int = 0


class BagWriter:
    """Write a rosbag2 bag with the message definitions of every type inside.

    ``storage`` is 'mcap' (default) or 'sqlite3'; ``compress`` enables zstd (MCAP chunks,
    sqlite3 messages). Topics are added with ``add_topic`` (type and offered QoS, stored in
    metadata.yaml and in the MCAP channel) and written with ``write`` (CDR bytes and a
    timestamp in ns). ``close`` writes metadata.yaml; a bag without it is not finished.

    An MCAP bag is written by mcap's ``Writer`` as rosbag2 lays it out: profile 'ros2'; one
    schema per type (its definition, 'ros2msg' or 'ros2idl'); one channel per topic with its
    offered QoS and type hash in the channel metadata ('offered_qos_profiles',
    'topic_type_hash'); chunks of about ``MCAP_CHUNK_BYTES`` with their CRC32; at close the
    'rosbag2' metadata record (serialized_metadata), the summary and the footer. metadata.yaml
    (version 9) holds what rosbags' ``Writer`` puts there. A sqlite3 bag is written by rosbags'
    ``Writer``.

    Misuse raises ``BagError``: adding a topic before ``open``, adding a topic twice with the
    same type and QoS, writing to a closed bag, and in MCAP writing a stamp outside
    0 .. 2**64 - 1; writing to a topic never added raises ``KeyError``.
    """

    def __init__(self, path: str | os.PathLike[str], storage: str = 'mcap',
                 typestore: Any = None, compress: bool = False,
                 chunk_bytes: int = MCAP_CHUNK_BYTES) -> None:
        if storage not in STORAGES:
            raise BagError(f'unknown storage {storage!r}: expected one of {sorted(STORAGES)}')
        if chunk_bytes < 1:
            raise BagError(f'chunk_bytes must be at least 1, got {chunk_bytes}')
        self.chunk_bytes = int(chunk_bytes)
        self.path = Path(path)
        if self.path.exists():
            raise BagError(f'{self.path} exists already: a recorder never overwrites a bag')
        self.storage = storage
        self.typestore = typestore if typestore is not None else make_typestore()
        self.compress = bool(compress)
        self._writer: Writer | None = None
        if storage == 'sqlite3':
            self._writer = Writer(self.path, version=BAG_VERSION,
                                  storage_plugin=STORAGES[storage])
            if compress:
                from rosbags.rosbag2 import CompressionFormat, CompressionMode

                self._writer.set_compression(CompressionMode.MESSAGE, CompressionFormat.ZSTD)
        self._mcap: Any = None
        self._stream: Any = None
        self._schemas: dict[str, int] = {}
        self._channels: dict[int, _Connection] = {}
        self._start_ns = 2**63 - 1  # rosbags' start of a bag without messages
        self._end_ns = 0
        self._connections: dict[str, Any] = {}
        self.counts: dict[str, int] = {}
        self.unflushed = 0
        """Messages written since the last :meth:`flush` (lost if the process dies now)."""
        self._open = False

    @property
    def _mcap_path(self) -> Path:
        return self.path / f'{self.path.name}.mcap'

    def open(self) -> None:
        """Create the bag directory and its storage file."""
        try:
            if self._writer is not None:
                self._writer.open()
                # Until a commit the database file keeps the last committed state, which a
                # reader of a killed recorder's file then sees whole (no page written early).
                self._writer.storage.conn.execute('PRAGMA cache_spill=OFF')
            else:
                from mcap.writer import CompressionType
                from mcap.writer import Writer as McapWriter

                self.path.mkdir(mode=0o755, parents=True)
                self._stream = self._mcap_path.open('xb')
                compression = CompressionType.ZSTD if self.compress else CompressionType.NONE
                self._mcap = McapWriter(self._stream, chunk_size=self.chunk_bytes,
                                        compression=compression)
                self._mcap.start(profile='ros2', library='legged_terrain')
        except Exception as error:  # noqa: BLE001
            if self._stream is not None:
                self._stream.close()
                self._stream = None
            raise BagError(f'cannot create bag {self.path}: {error}') from error
        self._open = True

    @property
    def is_open(self) -> bool:
        """Return True between ``open`` and ``close``."""
        return self._open

    def has_topic(self, topic: str) -> bool:
        """Return True when ``topic`` was added."""
        return topic in self._connections

    def add_topic(self, topic: str, msgtype: str, qos: Sequence[Qos] = (),
                  definition: tuple[str, str] | None = None) -> None:
        """Add ``topic`` of ``msgtype`` (e.g. 'sensor_msgs/msg/JointState') with offered QoS.

        ``definition`` (message definition text, RIHS01 hash) is stored as given, for a type
        the typestore does not know (a bag's own definition, copied); by default both come
        from the typestore.
        """
        if definition is None and msgtype not in self.typestore.fielddefs:
            raise BagError(f'cannot record {topic}: type {msgtype} is not known to the '
                           'typestore (no definition to store in the bag)')
        if not self._open:
            raise BagError(f'cannot add {topic}: bag {self.path} is not open')
        msgdef, digest = definition or message_definition(self.typestore, msgtype)
        qos = list(qos)
        if self._writer is not None:
            from rosbags.rosbag2 import WriterError

            try:
                self._connections[topic] = self._writer.add_connection(
                    topic, msgtype, msgdef=msgdef, rihs01=digest, offered_qos_profiles=qos)
            except WriterError as error:
                raise BagError(f'cannot add {topic} ({msgtype}) twice with the same QoS: '
                               f'{error}') from error
            self.counts[topic] = 0
            return
        for other in self._channels.values():
            if other.topic == topic and other.msgtype == msgtype and other.qos == qos:
                raise BagError(f'cannot add {topic} ({msgtype}) twice with the same QoS')
        schema_id = self._schemas.get(msgtype)
        if schema_id is None:
            encoding = 'ros2idl' if msgdef.startswith(_IDL_PREFIX) else 'ros2msg'
            schema_id = self._schemas[msgtype] = self._mcap.register_schema(
                msgtype, encoding, msgdef.encode())
        # The channel metadata rosbag2 writes and reads back (rosbags reads the QoS).
        channel_id = self._mcap.register_channel(topic, 'cdr', schema_id, {
            'offered_qos_profiles': dump_yaml(dump_qos_v9(qos)).strip(),
            'topic_type_hash': digest})
        self._channels[channel_id] = _Connection(channel_id, topic, msgtype, qos, digest)
        self._connections[topic] = channel_id
        self.counts[topic] = 0

    def write(self, topic: str, timestamp_ns: int, data: bytes) -> None:
        """Write the CDR bytes of one message of ``topic`` at ``timestamp_ns``."""
        connection = self._connections[topic]
        stamp = int(timestamp_ns)
        if not self._open:
            raise BagError(f'cannot write to bag {self.path}: it is not open')
        if self._writer is not None:
            self._writer.write(connection, stamp, data)
        else:
            if not 0 <= stamp < 2**64:
                raise BagError(f'cannot write a message at {stamp} ns: a bag timestamp is an '
                               'unsigned 64-bit count of ns')
            self._mcap.add_message(connection, stamp, bytes(data), stamp)
            self._channels[connection].count += 1
            self._start_ns = min(self._start_ns, stamp)
            self._end_ns = max(self._end_ns, stamp)
        self.counts[topic] += 1
        self.unflushed += 1

    def flush(self) -> None:
        """Make every message written so far survive the death of this process.

        MCAP: the chunk in progress is finished (records, CRC, message indexes) and the file
        stream flushed, so a reader of the file without its summary (:func:`recover`) finds
        it; sqlite3: the transaction is committed. Neither syncs to the disk (a power loss can
        still lose what the system had not written). Each flush ends an MCAP chunk: flushing
        much more often than the chunks fill makes the file bigger and compress less.
        """
        if not self._open:
            return
        if self._writer is not None:
            self._writer.storage.conn.commit()
        else:
            self._mcap.flush()
        self.unflushed = 0

    def write_many(self, topic: str, stamps: Sequence[int], datas: Sequence[bytes]) -> None:
        """Do :meth:`write` of each (timestamp ns, CDR bytes) of ``topic``, in order."""
        for stamp, data in zip(stamps, datas, strict=True):
            self.write(topic, stamp, data)

    def close(self) -> None:
        """Finish the bag (index, summary and metadata.yaml); idempotent."""
        if not self._open:
            return
        self._open = False
        self.unflushed = 0
        if self._writer is not None:
            self._writer.close()
            return
        writer, stream, self._mcap, self._stream = self._mcap, self._stream, None, None
        information = self._information()
        try:
            writer.add_metadata('rosbag2', {'serialized_metadata': dump_yaml(information)})
            writer.finish()
        finally:
            stream.close()  # after an error without summary: readers refuse it as truncated
        metadata = self.path / 'metadata.yaml'
        temporary = metadata.with_suffix('.yaml.tmp')
        temporary.write_text(dump_yaml({'rosbag2_bagfile_information': information}), 'utf8')
        temporary.replace(metadata)

    def _information(self) -> dict[str, Any]:
        """Return metadata.yaml's rosbag2_bagfile_information, as rosbags' writer fills it."""
        start = self._start_ns
        duration = max(0, self._end_ns - start)
        connections = list(self._channels.values())
        count = sum(c.count for c in connections)
        name = self._mcap_path.name
        return {
            'version': BAG_VERSION,
            'storage_identifier': 'mcap',
            'relative_file_paths': [name],
            'duration': {'nanoseconds': duration},
            'starting_time': {'nanoseconds_since_epoch': start},
            'message_count': count,
            'topics_with_message_count': [
                {'topic_metadata': {'name': c.topic, 'type': c.msgtype,
                                    'serialization_format': 'cdr',
                                    'offered_qos_profiles': dump_qos_v9(c.qos),
                                    'type_description_hash': c.digest},
                 'message_count': c.count}
                for c in connections],
            'compression_format': '',
            'compression_mode': '',
            'files': [{'path': name, 'starting_time': {'nanoseconds_since_epoch': start},
                       'duration': {'nanoseconds': duration}, 'message_count': count}],
            'custom_data': None,
            'ros_distro': 'rosbags',
        }

    def __enter__(self) -> BagWriter:
        """Open the bag."""
        self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        """Close the bag, also on error (what was written is kept)."""
        self.close()


# --------------------------------------------------------------------------- recovering


@dataclass(frozen=True)
class Recovery:
    """What :func:`recover` found in a bag's storage file and wrote to the new bag."""

    source: str
    """The storage file read."""
    out: str
    """The bag written (a directory with metadata.yaml)."""
    storage: str
    counts: dict[str, int]
    """Messages recovered, by topic."""
    chunks: int = 0
    """MCAP chunks read whole."""
    bad_chunks: int = 0
    """MCAP chunks skipped: corrupt (CRC, compression)."""
    orphans: int = 0
    """MCAP messages left out: their channel or schema was in no readable record."""
    tail_bytes: int = 0
    """Bytes at the end of the file that hold no complete record (cut by the crash)."""
    complete: bool = False
    """True when the file was finished (its footer found): nothing was cut off at its end
    (corrupt chunks and orphans may still have been left out)."""

    @property
    def message_count(self) -> int:
        """Return the number of messages recovered."""
        return sum(self.counts.values())


def storage_file(path: str | os.PathLike[str]) -> Path:
    """Return the one storage file (.mcap or .db3) of a bag directory, or ``path`` itself.

    Raises:
        BagError: no such path, not a storage file, or a directory with none or several.
    """
    path = Path(path)
    if not path.exists():
        raise BagError(f'{path}: no such file or directory')
    if path.is_file():
        if path.suffix not in ('.mcap', '.db3'):
            raise BagError(f'{path} is not a bag storage file: expected a .mcap or .db3 file')
        return path
    files = sorted(p for p in path.iterdir() if p.suffix in ('.mcap', '.db3') and p.is_file())
    if len(files) != 1:
        found = ', '.join(p.name for p in files) or 'none'
        raise BagError(f'{path}: expected one .mcap or .db3 storage file, found {found}')
    return files[0]


def recover(path: str | os.PathLike[str], out: str | os.PathLike[str] | None = None,
            typestore: Any = None) -> Recovery:
    """Write what a killed recorder left in bag ``path`` into the new, closed bag ``out``.

    ``path`` is a bag directory (its metadata.yaml may be missing) or a bare storage file;
    ``out`` defaults to ``<path>_recovered`` beside it and must not exist; ``path`` is never
    changed. MCAP: the file is read record by record from its start, as the MCAP
    specification lays it out (mcap's ``StreamReader``, no summary needed); every chunk that
    is complete and passes its CRC gives its schemas, channels and messages; the records cut
    by the crash at the end are counted as ``tail_bytes`` and left out. sqlite3: a copy of
    the database with its journal is opened by sqlite, which rolls back the transaction the
    crash left open, and every committed message is copied. The new bag is written beside
    ``out`` under a temporary name and renamed when complete.

    Raises:
        BagError: ``path`` holds no storage file, is not MCAP or sqlite3, ``out`` exists, or
            not one message of the file can be read (then nothing is written).
    """
    import shutil

    source = storage_file(path)
    base = Path(path)
    if out is None:
        bag = base if base.is_dir() else base.with_suffix('')
        out = bag.with_name(f'{bag.name}_recovered')
    out = Path(out)
    if out.exists():
        raise BagError(f'{out} exists already; remove it or choose another output')
    staging = out.with_name(f'{out.name}.partial-{os.getpid()}')
    target = staging / out.name  # the storage file takes the final bag's name
    store = typestore if typestore is not None else make_typestore()
    try:
        staging.mkdir(parents=True)
        if source.suffix == '.mcap':
            result = _recover_mcap(source, target, store)
        else:
            result = _recover_sqlite3(source, target, staging, store)
        if not any(result['counts'].values()):   # an empty bag would look like a recovery
            found = (f' ({result["bad_chunks"]} corrupt chunks, {result["orphans"]} messages '
                     f'without their channel, {result["tail_bytes"]} bytes cut short at the '
                     'end)' if result['storage'] == 'mcap' else '')
            raise BagError(f'cannot recover {source}: not one message in it is readable{found}')
        target.replace(out)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    shutil.rmtree(staging, ignore_errors=True)
    return Recovery(source=str(source), out=str(out), **result)


def _recover_mcap(source: Path, target: Path, store: Any) -> dict[str, Any]:
    """Copy the complete records of MCAP file ``source`` into a new MCAP bag ``target``."""
    from mcap.exceptions import InvalidMagic, McapError
    from mcap.records import Channel, Chunk, Footer, Message, Schema
    from mcap.stream_reader import StreamReader, breakup_chunk
    from rosbags.rosbag2.metadata import parse_qos

    schemas: dict[int, Any] = {}
    channels: dict[int, Any] = {}
    topics: dict[int, str | None] = {}  # channel id -> topic added, None = cannot be added
    chunks = bad_chunks = 0
    lost = [0]
    complete = False
    size = source.stat().st_size
    with source.open('rb') as stream, BagWriter(target, storage='mcap', typestore=store) as w:

        def add(channel: Any) -> str | None:
            schema = schemas.get(channel.schema_id)
            if schema is None or channel.message_encoding != 'cdr':
                return None
            qos = parse_qos(channel.metadata.get('offered_qos_profiles', ''))
            w.add_topic(channel.topic, schema.name, qos, definition=(
                schema.data.decode(), channel.metadata.get('topic_type_hash', '')))
            return channel.topic

        def take(record: Any) -> None:
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record
            elif isinstance(record, Message):
                if record.channel_id not in topics and record.channel_id in channels:
                    topics[record.channel_id] = add(channels[record.channel_id])
                topic = topics.get(record.channel_id)
                if topic is None:
                    lost[0] += 1
                else:
                    w.write(topic, record.log_time, record.data)

        good_end = len(_MCAP_MAGIC)  # where the next record starts
        reader = StreamReader(stream, emit_chunks=True, record_size_limit=size)
        try:
            for record in reader.records:
                # A record the crash cut short is read short: its length field tells.
                header = os.pread(stream.fileno(), 9, good_end)
                end = good_end + 9 + _LENGTH.unpack_from(header, 1)[0]
                if end > size or stream.tell() != end:
                    break
                if isinstance(record, Chunk):
                    try:
                        inner = breakup_chunk(record, validate_crc=True)
                    except Exception:  # noqa: BLE001 - a corrupt chunk is skipped, counted
                        bad_chunks += 1
                        inner = []
                    else:
                        chunks += 1
                    for item in inner:
                        take(item)
                elif isinstance(record, Footer):
                    complete = True
                else:
                    take(record)
                good_end = end
        except InvalidMagic as error:
            raise BagError(f'cannot recover {source}: not an MCAP file ({error})') from None
        except (McapError, struct.error, ValueError, UnicodeDecodeError, EOFError):
            pass  # the end of what is readable
        tail = 0 if complete else max(0, size - good_end)
    return {'storage': 'mcap', 'counts': {t: n for t, n in w.counts.items() if n},
            'chunks': chunks, 'bad_chunks': bad_chunks, 'orphans': lost[0], 'tail_bytes': tail,
            'complete': complete}


def _recover_sqlite3(source: Path, target: Path, staging: Path, store: Any) -> dict[str, Any]:
    """Copy the committed messages of sqlite3 file ``source`` into a new sqlite3 bag."""
    import shutil
    import sqlite3

    copy = staging / source.name
    shutil.copyfile(source, copy)
    journal = source.with_name(source.name + '-journal')
    if journal.is_file():
        shutil.copyfile(journal, copy.with_name(copy.name + '-journal'))
    try:
        connection = sqlite3.connect(copy)
        try:  # the first read rolls back the transaction a crash left in the journal
            connection.execute('SELECT count(*) FROM messages').fetchone()
        finally:
            connection.close()
    except sqlite3.Error as error:
        raise BagError(f'cannot recover {source}: not a rosbag2 sqlite3 file ({error})') from None
    with BagReader(copy, typestore=store) as reader, BagWriter(
            target, storage='sqlite3', typestore=store) as writer:
        bag_topics = reader.topics
        for name, topic in bag_topics.items():
            if topic.decodable:
                writer.add_topic(name, topic.msgtype, topic.qos, definition=message_definition(
                    reader.typestore, topic.msgtype))
        for message in reader.messages(topics=list(writer.counts)):
            writer.write(message.topic, message.timestamp_ns, message.data)
    return {'storage': 'sqlite3', 'counts': {t: n for t, n in writer.counts.items() if n},
            'complete': False}


CONTRACT_TYPES = {
    'joint_states': 'sensor_msgs/msg/JointState',
    'joint_commands': 'sensor_msgs/msg/JointState',
    'foot_wrench': 'geometry_msgs/msg/WrenchStamped',
    'ground_truth': 'legged_terrain_msgs/msg/TerrainGroundTruth',
}


def add_contract_topics(writer: BagWriter, legs: Sequence[str], namespace: str = '',
                        ground_truth: bool = False) -> None:
    """Add the source contract's topics for ``legs`` to ``writer`` (absolute names)."""
    prefix = '/' + namespace.strip('/') if namespace.strip('/') else ''
    sensor = [make_qos(reliable=True, depth=200)]
    writer.add_topic(f'{prefix}/joint_states', CONTRACT_TYPES['joint_states'], sensor)
    writer.add_topic(f'{prefix}/joint_commands', CONTRACT_TYPES['joint_commands'], sensor)
    for leg in legs:
        writer.add_topic(f'{prefix}/{leg}/foot_wrench', CONTRACT_TYPES['foot_wrench'], sensor)
    if ground_truth:
        writer.add_topic(f'{prefix}/ground_truth/terrain', CONTRACT_TYPES['ground_truth'],
                         [make_qos(reliable=True, transient_local=True, depth=1)])


def write_sample(writer: BagWriter, sample: Any, joints: Sequence[str], legs: Sequence[str],
                 namespace: str = '', commanded: Sequence[str] | None = None) -> None:
    """Write one ``telemetry.TelemetrySample`` as the contract's messages of one tick.

    Every message carries the sample's stamp as header stamp and as bag timestamp;
    joint_commands holds the ``commanded`` joints (all when None).
    """
    store = writer.typestore
    types = store.types
    prefix = '/' + namespace.strip('/') if namespace.strip('/') else ''
    stamp_ns = int(sample.stamp_ns)
    stamp = types['builtin_interfaces/msg/Time'](sec=stamp_ns // 1_000_000_000,
                                                 nanosec=stamp_ns % 1_000_000_000)
    header = types['std_msgs/msg/Header'](stamp=stamp, frame_id='')
    joint_state = types['sensor_msgs/msg/JointState']
    names = list(joints)
    import numpy as np

    states = joint_state(header=header, name=names,
                         position=np.asarray(sample.position, dtype=np.float64),
                         velocity=np.asarray(sample.velocity, dtype=np.float64),
                         effort=np.asarray(sample.current, dtype=np.float64))
    writer.write(f'{prefix}/joint_states', stamp_ns,
                 bytes(store.serialize_cdr(states, joint_state.__msgtype__)))
    if getattr(sample, 'command_valid', True):
        chosen = list(commanded) if commanded else names
        index = [names.index(j) for j in chosen]
        commands = joint_state(header=header, name=chosen,
                               position=np.asarray(sample.command, dtype=np.float64)[index],
                               velocity=np.zeros(0), effort=np.zeros(0))
        writer.write(f'{prefix}/joint_commands', stamp_ns,
                     bytes(store.serialize_cdr(commands, joint_state.__msgtype__)))
    vector = types['geometry_msgs/msg/Vector3']
    wrench_type = types['geometry_msgs/msg/WrenchStamped']
    force = np.asarray(sample.force, dtype=np.float64).reshape(-1, 3)
    for index, leg in enumerate(legs):
        wrench = wrench_type(
            header=types['std_msgs/msg/Header'](stamp=stamp, frame_id=f'{leg}_foot'),
            wrench=types['geometry_msgs/msg/Wrench'](
                force=vector(x=float(force[index, 0]), y=float(force[index, 1]),
                             z=float(force[index, 2])),
                torque=vector(x=0.0, y=0.0, z=0.0)))
        writer.write(f'{prefix}/{leg}/foot_wrench', stamp_ns,
                     bytes(store.serialize_cdr(wrench, wrench_type.__msgtype__)))


def write_ground_truth(writer: BagWriter, stamp_ns: int, label: str, stiffness_n_per_m: float,
                       damping_n_s_per_m: float, compliance_m_per_n: float = float('nan'),
                       hunt_crossley_damping: float = float('nan'),
                       mu_kinetic: float = float('nan'), mu_viscous: float = float('nan'),
                       mu_static: float = float('nan'), namespace: str = '') -> None:
    """Write one legged_terrain_msgs/TerrainGroundTruth on ground_truth/terrain."""
    store = writer.typestore
    types = store.types
    prefix = '/' + namespace.strip('/') if namespace.strip('/') else ''
    stamp = types['builtin_interfaces/msg/Time'](sec=stamp_ns // 1_000_000_000,
                                                 nanosec=stamp_ns % 1_000_000_000)
    message = types[CONTRACT_TYPES['ground_truth']](
        header=types['std_msgs/msg/Header'](stamp=stamp, frame_id=''), label=label,
        stiffness_n_per_m=float(stiffness_n_per_m), damping_n_s_per_m=float(damping_n_s_per_m),
        compliance_m_per_n=float(compliance_m_per_n),
        hunt_crossley_damping=float(hunt_crossley_damping), mu_kinetic=float(mu_kinetic),
        mu_viscous=float(mu_viscous), mu_static=float(mu_static))
    writer.write(f'{prefix}/ground_truth/terrain', stamp_ns,
                 bytes(store.serialize_cdr(message, CONTRACT_TYPES['ground_truth'])))


def header_stamp_ns(data: bytes) -> int:
    """Return the header stamp (ns) of CDR ``data`` of a type whose first field is a Header.

    The CDR encapsulation takes 4 bytes, then builtin_interfaces/Time: int32 sec, uint32 nanosec.
    """
    little = data[1] == 1
    sec, nanosec = struct.unpack_from('<iI' if little else '>iI', data, 4)
    return sec * 1_000_000_000 + nanosec


def starts_with_header(typestore: Any, msgtype: str) -> bool:
    """Return True when the first field of ``msgtype`` is a std_msgs/msg/Header."""
    try:
        fields = typestore.get_msgdef(msgtype).fields
    except Exception:  # noqa: BLE001
        return False
    if not fields:
        return False
    first = fields[0]
    kind = first[1]
    return 'std_msgs/msg/Header' in repr(kind)


__all__ = [
    'BAG_VERSION', 'CONTRACT_TYPES', 'add_contract_topics', 'write_ground_truth',
    'write_sample', 'BagError', 'BagInfo', 'BagMessage', 'BagReader', 'BagTopic', 'BagWriter',
    'CUSTOM_PACKAGE', 'LATCHED_TOPICS', 'MCAP_CHUNK_BYTES', 'READ_METHODS', 'STORAGES',
    'check_summary_crc', 'chunk_messages', 'count_inconsistency', 'custom_type_definitions',
    'dump_yaml', 'header_stamp_ns', 'inspect', 'is_latched', 'make_qos', 'make_typestore',
    'message_definition', 'msg_definition_dirs', 'read_chunk', 'recover', 'Recovery',
    'starts_with_header', 'storage_file', 'with_dependencies',
]
