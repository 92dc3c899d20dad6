"""Read and write rosbag2 bags (MCAP and sqlite3) with rosbags; pure Python, no rclpy.

- ``make_typestore()``: the ROS 2 Jazzy types plus the project's ``legged_terrain_msgs`` types,
  registered from their ``.msg`` text (found in the source tree's ``msg_defs/msg`` and in the
  installed share of ``legged_terrain_msgs`` through the ament index).
- ``BagReader``: opens a bag directory (metadata.yaml + storage files, split bags included) or a
  bare ``.mcap``/``.db3`` file, checks it and explains in one ``BagError`` what is wrong when it
  cannot be read. Topics whose type cannot be decoded are listed with the reason and left out of
  decoding, never a crash. Messages come back as serialized CDR bytes, which an rclpy node can
  publish as they are (``Publisher.publish(bytes)``) or deserialize with
  ``rclpy.serialization.deserialize_message``; ``decode=True`` adds the rosbags object.
- ``BagWriter``: writes a rosbag2 bag (MCAP by default, sqlite3 on request, metadata version 9)
  with the message definitions of every type inside, so that the real ``ros2 bag`` tools and any
  MCAP reader can open and decode it. MCAP bags are written here, byte for byte the files of
  rosbags' ``Writer`` at a tenth of its cost (a processed bag's few hundred derived messages:
  under 1 ms instead of 10-15 ms, most of which went to ruamel.yaml); sqlite3 bags by rosbags.
- ``dump_yaml``: ruamel.yaml's safe block-style text of metadata-like documents, without it;
  ``message_definition``: a type's definition text and RIHS01 hash, cached on its content.

rosbags' own ``Reader.messages`` matches a storage's connections to metadata.yaml's on the
offered QoS too, which the real rosbag2 tools write differently in the two places (the talker
bags of ros2/rosbag2 yield no message through it); ``BagReader`` reads each storage file itself
and matches on topic and type only.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
import functools
import heapq
import os
from pathlib import Path
import re
import struct
from typing import Any

from rosbags.interfaces import (
    MessageDefinitionFormat,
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

CUSTOM_PACKAGE = 'legged_terrain_msgs'
SOURCE_MSG_DIR = Path(__file__).resolve().parents[1] / 'msg_defs' / 'msg'
LATCHED_TOPICS = frozenset({'terrain/estimate', 'gait/parameters', 'ground_truth/terrain'})
"""Topics replayed as latched even when the bag's metadata does not say so."""
STORAGES = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}
BAG_VERSION = 9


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


@functools.cache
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


@dataclass(frozen=True)
class BagMessage:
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


def _storage_name(storage: object) -> str:
    name = type(storage).__name__.lower()
    return 'mcap' if 'mcap' in name else 'sqlite3' if 'sqlite' in name else name


class BagReader:
    """Read one rosbag2 bag (directory or bare storage file) through rosbags.

    Use as a context manager; ``open`` raises ``BagError`` saying why a bag cannot be read:
    missing path, no metadata.yaml (not a bag, or one still being written), unknown storage or
    serialization format, truncated or corrupt storage files.
    """

    def __init__(self, path: str | os.PathLike[str], typestore: Any = None) -> None:
        self.path = Path(path)
        self.typestore = typestore if typestore is not None else make_typestore()
        self._reader: Reader | None = None
        self._topics: dict[str, BagTopic] = {}
        self._storages: list[Any] = []
        self._compressed_messages = False
        self.decode_errors: dict[str, int] = {}
        self._stores: list[Any] = [self.typestore]
        self._preferred: dict[str, list[Any]] = {}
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
                           f'written, or one whose recorder did not close it{hint}')
        if path.is_file() and path.suffix not in ('.mcap', '.db3'):
            raise BagError(f'{path} is not a bag: expected a bag directory or a .mcap or .db3 '
                           f'file, got a {path.suffix or "suffix-less"} file')
        try:
            reader = Reader(path)
            reader.open()
        except BagError:
            raise
        except Exception as error:  # noqa: BLE001 - every reader failure becomes one BagError
            raise BagError(self._explain(error)) from error
        self._reader = reader
        storage = reader.storage
        self._storages = list(getattr(storage, 'storages', [storage]))
        self._compressed_messages = reader.compression_mode == 'message'
        self._topics = self._check_topics(reader)

    def _explain(self, error: Exception) -> str:
        text = str(error) or type(error).__name__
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
        base = self.typestore
        merged = dict(base.fielddefs)
        failed: dict[str, str] = {}
        for connection in reader.connections:
            msgdef = connection.msgdef
            if msgdef.format == MessageDefinitionFormat.NONE or not msgdef.data:
                continue
            try:
                merged.update(_parse_definition(msgdef, connection.msgtype))
            except Exception as error:  # noqa: BLE001 - an unparsable definition skips a topic
                first = str(error).strip().splitlines()[0] if str(error).strip() else ''
                failed[connection.msgtype] = (
                    f'its definition in the bag cannot be parsed ({first})')
        store = _rosbags_typestore(Stores.EMPTY)
        store.register(merged)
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
        return _storage_name(self._storages[0]) if self._storages else 'unknown'

    def info(self) -> BagInfo:
        """Return the bag's summary."""
        reader = self._opened()
        count = reader.message_count
        start = reader.start_time if count else 0
        end = max(start, reader.end_time - 1) if count else 0
        files = tuple(str(getattr(s, 'path', self.path)) for s in self._storages)
        return BagInfo(path=str(self.path), storage=self.storage, files=files,
                       message_count=count, start_ns=start, end_ns=end,
                       topics=tuple(self._topics[k] for k in sorted(self._topics)))

    def deserialize(self, data: bytes, msgtype: str) -> Any:
        """Return the rosbags object of CDR ``data`` of type ``msgtype``.

        Uses the bag's own definition of the type, or the Jazzy one when that is the one that
        decodes (some storages carry incomplete definitions).
        """
        order = self._preferred.get(msgtype, self._stores)
        error: Exception | None = None
        for store in order:
            if msgtype not in store.fielddefs:
                continue
            try:
                message = store.deserialize_cdr(data, msgtype)
            except Exception as failure:  # noqa: BLE001 - try the other definition
                error = failure
                continue
            if store is not order[0]:
                self._preferred[msgtype] = [store] + [s for s in order if s is not store]
            return message
        raise BagError(f'cannot decode a {msgtype} message: {error}')

    def messages(self, topics: Iterable[str] | None = None, start_ns: int | None = None,
                 stop_ns: int | None = None, decode: bool = False) -> Iterator[BagMessage]:
        """Yield the messages of ``topics`` (all when None) in bag-timestamp order.

        ``start_ns``/``stop_ns`` bound the bag timestamps (start inclusive, stop exclusive).
        With ``decode`` only decodable topics are read and ``BagMessage.decoded`` is set.
        """
        self._opened()
        wanted = set(self._topics) if topics is None else set(topics)
        if decode:
            wanted = {t for t in wanted if t in self._topics and self._topics[t].decodable}
        generators = []
        for storage in self._storages:
            conns = [c for c in storage.connections
                     if c.topic in wanted and c.topic in self._topics
                     and self._topics[c.topic].msgtype == c.msgtype]
            if conns:
                generators.append(storage.messages(conns, start_ns, stop_ns))
        decompress = None
        if self._compressed_messages:
            from rosbags.rosbag2.reader import zstd
            decompress = zstd.decompress
        try:
            for connection, timestamp, data in heapq.merge(*generators, key=lambda m: m[1]):
                raw = bytes(decompress(data) if decompress else data)
                decoded = None
                if decode:
                    try:
                        decoded = self.deserialize(raw, connection.msgtype)
                    except Exception:  # noqa: BLE001 - one bad message is a counted drop
                        self.decode_errors[connection.topic] = (
                            self.decode_errors.get(connection.topic, 0) + 1)
                        continue
                yield BagMessage(connection.topic, connection.msgtype, timestamp, raw, decoded)
        except BagError:
            raise
        except Exception as error:  # noqa: BLE001 - a storage failing mid-read becomes BagError
            raise BagError(self._explain(error)) from error


def inspect(path: str | os.PathLike[str]) -> BagInfo:
    """Return the summary of the bag at ``path``; ``BagError`` when it is not a readable bag."""
    with BagReader(path) as reader:
        return reader.info()


# --------------------------------------------------------------------------- writing

MCAP_CHUNK_BYTES = 2**20
"""An MCAP chunk is closed once its records exceed this many bytes (rosbags' threshold)."""
_MCAP_MAGIC = b'\x89MCAP0\r\n'
_RECORD = struct.Struct('<BQ')  # opcode, record length
_MESSAGE = struct.Struct('<BQHIQQ')  # Message record: header, channel, sequence, log, publish
_UNSET_START = 2**63 - 1  # rosbags' start of a bag or chunk without messages
_YAML_WIDTH = 80  # ruamel's best_width: a plain scalar that passes it goes to its own line
_PLAIN = re.compile(r'[A-Za-z0-9_/][A-Za-z0-9_/.\-]*\Z')


@functools.cache
def _mcap_library() -> str:
    """Return the MCAP header's library field, the one rosbags' writer puts there."""
    from importlib.metadata import version

    return f'rosbags-{version("rosbags")}'


def _string(text: str) -> bytes:
    data = text.encode()
    return len(data).to_bytes(4, 'little') + data


def _record(opcode: int, body: bytes) -> bytes:
    return _RECORD.pack(opcode, len(body)) + body


# -- message definitions, cached on the definitions they are made of

_DEFINITIONS: dict[tuple[Any, ...], tuple[str, str]] = {}


def _definition_key(typestore: Any, msgtype: str) -> tuple[Any, ...]:
    """Return a hashable key of ``msgtype``'s field definitions and those of its field types."""
    from rosbags.interfaces import Nodetype

    nested = (Nodetype.ARRAY, Nodetype.SEQUENCE)
    defs = typestore.fielddefs
    seen: dict[str, tuple[Any, Any]] = {}
    todo = [msgtype]
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        consts, fields = defs[name]
        seen[name] = (tuple(consts), tuple(fields))
        for _, desc in fields:
            if desc[0] in nested:
                desc = desc[1][0]
            if desc[0] == Nodetype.NAME:
                todo.append(desc[1])
    return (msgtype, tuple(seen.items()))


def message_definition(typestore: Any, msgtype: str) -> tuple[str, str]:
    """Return the ROS 2 message definition text and the RIHS01 hash of ``msgtype``.

    What rosbags' writer stores (``typestore.generate_msgdef(msgtype, ros_version=2)[0]`` and
    ``typestore.hash_rihs01(msgtype)``), cached on the field definitions of the type and of every
    type it contains: a typestore made anew for each bag, or one where a type was registered
    again with another definition, gets the right text without generating it again (generating
    costs about 100 us per type).
    """
    try:
        key: tuple[Any, ...] | None = _definition_key(typestore, msgtype)
        cached = _DEFINITIONS.get(key)  # type: ignore[arg-type]
    except (KeyError, TypeError, IndexError):  # unknown field type or unhashable: uncached
        key, cached = None, None
    if cached is not None:
        return cached
    result = (typestore.generate_msgdef(msgtype, ros_version=2)[0],
              typestore.hash_rihs01(msgtype))
    if key is not None:
        if len(_DEFINITIONS) > 4096:
            _DEFINITIONS.clear()
        _DEFINITIONS[key] = result
    return result


# -- metadata YAML, as rosbags writes it (ruamel.yaml's safe dumper, block style)


class _NotPlainError(Exception):
    """A value the small YAML emitter does not write; ruamel.yaml writes the document."""


_PLAIN_STRINGS: dict[str, str] = {}


@functools.cache
def _yaml_resolver() -> Any:
    from ruamel.yaml.resolver import VersionedResolver

    return VersionedResolver()  # YAML 1.2, what the safe dumper resolves plain scalars with


def _yaml_string(text: str) -> str:
    """Return ``text`` as ruamel's safe dumper writes it, or raise ``_NotPlainError``."""
    written = _PLAIN_STRINGS.get(text)
    if written is not None:
        return written
    if text == '':
        return "''"
    if not _PLAIN.match(text):
        raise _NotPlainError(text)
    from ruamel.yaml.nodes import ScalarNode

    resolved = _yaml_resolver().resolve(ScalarNode, text, (True, False))
    # A name that would read back as another type (123, 1e3, 2024-01-01, null) is quoted.
    written = text if resolved == 'tag:yaml.org,2002:str' else f"'{text}'"
    if len(_PLAIN_STRINGS) < 65536:
        _PLAIN_STRINGS[text] = written
    return written


def _yaml_scalar(value: Any) -> tuple[str, bool]:
    """Return a scalar as written and whether it is plain (plain ones wrap at the width)."""
    if value is None:
        return 'null', True
    if value is True:
        return 'true', True
    if value is False:
        return 'false', True
    if type(value) is int:
        return str(value), True
    if type(value) is str:
        written = _yaml_string(value)
        return written, written[0] != "'"
    raise _NotPlainError(repr(value))


def _yaml_mapping(mapping: dict[str, Any], column: int, lines: list[str],
                  first: str | None = None) -> None:
    """Append the lines of a block mapping whose keys start at ``column``.

    ``first`` is the start of the first line (a sequence item's '- ') instead of the indent.
    """
    indent = ' ' * column
    for index, key in enumerate(sorted(mapping)):
        if type(key) is not str or _yaml_string(key) != key:
            raise _NotPlainError(repr(key))
        head = f'{first if index == 0 and first is not None else indent}{key}:'
        value = mapping[key]
        if isinstance(value, dict):
            if not value:
                raise _NotPlainError('empty mapping')
            lines.append(head)
            _yaml_mapping(value, column + 2, lines)
        elif isinstance(value, list):
            if value:
                lines.append(head)
                _yaml_sequence(value, column, lines)
            else:
                lines.append(f'{head} []')
        else:
            text, plain = _yaml_scalar(value)
            if plain and column + len(key) + 2 + len(text) > _YAML_WIDTH:
                lines.append(f'{head} ')  # ruamel leaves the space after the colon
                lines.append(f'{indent}  {text}')
            else:
                lines.append(f'{head} {text}')


def _yaml_sequence(sequence: list[Any], column: int, lines: list[str]) -> None:
    """Append the lines of a block sequence whose dashes stand at ``column``."""
    dash = ' ' * column + '- '
    for item in sequence:
        if isinstance(item, dict) and item:
            _yaml_mapping(item, column + 2, lines, first=dash)
        elif isinstance(item, (dict, list)):
            raise _NotPlainError('nested collection')
        else:
            text, _ = _yaml_scalar(item)
            if column + 2 + len(text) > _YAML_WIDTH:
                raise _NotPlainError(text)
            lines.append(dash + text)


def dump_yaml(document: Any) -> str:
    """Return ``document`` as rosbags writes its YAML: ruamel.yaml, safe, block style.

    Mappings, lists, strings, ints, bools and None, the text ruamel.yaml's safe dumper gives
    (``YAML(typ='safe')``, ``default_flow_style = False``): keys sorted, sequences not indented
    under their key, strings plain unless they would read back as another type, a plain scalar
    past column 80 moved to its own line. What the small emitter here does not cover (a string
    with spaces, quotes or non-ASCII characters, a float) is dumped by ruamel.yaml itself, at
    about 50 times the cost.
    """
    lines: list[str] = []
    try:
        if isinstance(document, dict) and document:
            _yaml_mapping(document, 0, lines)
        elif isinstance(document, list):
            if not document:
                return '[]\n'
            _yaml_sequence(document, 0, lines)
        else:
            raise _NotPlainError(repr(document))
    except _NotPlainError:
        from io import StringIO

        from ruamel.yaml import YAML

        yaml = YAML(typ='safe')
        yaml.default_flow_style = False
        stream = StringIO()
        yaml.dump(document, stream)
        return stream.getvalue()
    lines.append('')
    return '\n'.join(lines)


# -- MCAP storage


class _McapStorage:
    """One rosbag2 MCAP storage file, written record for record as rosbags' writer does.

    The same layout (rosbags 0.11.9's ``Writer`` with its ``McapWriter``): header; chunks of at
    most about ``MCAP_CHUNK_BYTES`` holding the schemas and channels added while they were open
    and the messages, each followed by its message indexes; the rosbag2 metadata record; the
    summary (schemas, channels, chunk indexes, metadata index, statistics, summary offsets) and
    the footer. No CRCs (zero, meaning not computed), as rosbags writes it.
    """

    def __init__(self, path: Path, compress: bool) -> None:
        self.path = path
        self._file = path.open('xb')
        header = _MCAP_MAGIC + _record(0x01, _string('ros2') + _string(_mcap_library()))
        self._file.write(header)
        self._position = len(header)
        self._compress = compress
        self.schemas: dict[str, int] = {}
        self._schema_records: list[bytes] = []
        self._channel_records: list[bytes] = []
        self._chunk_indexes: list[bytes] = []
        self.counts: list[int] = [0]  # by channel id (ids start at 1)
        self.start_ns = _UNSET_START
        self.end_ns = 0
        self._new_chunk()

    def _new_chunk(self) -> None:
        self._chunk = bytearray()
        self._index: dict[int, list[int]] = {}  # channel id -> [stamp, offset, stamp, ...]
        self._chunk_start = _UNSET_START
        self._chunk_end = 0

    def add_schema(self, msgtype: str, msgdef: str) -> None:
        """Add the schema of ``msgtype`` (its message definition)."""
        encoding = 'ros2idl' if msgdef.startswith('=' * 80 + '\nIDL: ') else 'ros2msg'
        schema_id = len(self.schemas) + 1
        self.schemas[msgtype] = schema_id
        record = _record(0x03, schema_id.to_bytes(2, 'little') + _string(msgtype)
                         + _string(encoding) + _string(msgdef))
        self._schema_records.append(record)
        self._chunk += record

    def add_channel(self, topic: str, msgtype: str, serialization_format: str,
                    qos_text: str) -> int:
        """Add a channel of ``topic`` (its schema added before); return its id."""
        channel_id = len(self.counts)
        self.counts.append(0)
        metadata = _string('offered_qos_profiles') + _string(qos_text)
        record = _record(0x04, channel_id.to_bytes(2, 'little')
                         + self.schemas[msgtype].to_bytes(2, 'little') + _string(topic)
                         + _string(serialization_format)
                         + len(metadata).to_bytes(4, 'little') + metadata)
        self._channel_records.append(record)
        self._chunk += record
        return channel_id

    def write(self, channel_id: int, timestamp_ns: int, data: bytes) -> None:
        """Write one message into the open chunk; close the chunk when it is full."""
        try:
            head = _MESSAGE.pack(0x05, 22 + len(data), channel_id, 0, timestamp_ns,
                                 timestamp_ns)
        except struct.error as error:
            raise BagError(f'cannot write a message at {timestamp_ns} ns: a bag timestamp is '
                           'an unsigned 64-bit count of ns') from error
        chunk = self._chunk
        offset = len(chunk)
        chunk += head
        chunk += data
        index = self._index.get(channel_id)
        if index is None:
            index = self._index[channel_id] = []
        index.append(timestamp_ns)
        index.append(offset)
        if timestamp_ns < self._chunk_start:
            self._chunk_start = timestamp_ns
        if timestamp_ns > self._chunk_end:
            self._chunk_end = timestamp_ns
        self.counts[channel_id] += 1
        if len(chunk) > MCAP_CHUNK_BYTES:
            self._close_chunk()

    def _emit(self, data: bytes) -> None:
        self._file.write(data)
        self._position += len(data)

    def _close_chunk(self) -> None:
        chunk = bytes(self._chunk)
        start, end = self._chunk_start, self._chunk_end
        self.start_ns = min(self.start_ns, start)
        self.end_ns = max(self.end_ns, end)
        if self._compress:
            from rosbags.rosbag2.storage_mcap import zstd  # the compressor rosbags uses

            compressed, compression = zstd.compress(chunk), 'zstd'
        else:
            compressed, compression = chunk, ''
        chunk_start = self._position
        self._emit(_record(0x06, struct.pack('<QQQI', start, end, len(chunk), 0)
                           + _string(compression) + len(compressed).to_bytes(8, 'little')
                           + compressed))
        chunk_end = self._position
        offsets = []
        for channel_id, entries in self._index.items():
            offsets.append(struct.pack('<HQ', channel_id, self._position))
            self._emit(_record(0x07, struct.pack(f'<HI{len(entries)}Q', channel_id,
                                                 len(entries) * 8, *entries)))
        self._chunk_indexes.append(_record(
            0x08, struct.pack('<QQQQI', start, end, chunk_start, chunk_end - chunk_start,
                              len(offsets) * 10)
            + b''.join(offsets) + (self._position - chunk_end).to_bytes(8, 'little')
            + _string(compression) + struct.pack('<QQ', len(compressed), len(chunk))))
        self._new_chunk()

    def finish_chunks(self) -> None:
        """Close the open chunk, when it holds a record (then the statistics are final)."""
        if self._chunk:
            self._close_chunk()

    def close(self, serialized_metadata: str) -> None:
        """Write the last chunk, the metadata record, the summary and the footer; close."""
        self.finish_chunks()
        out: list[bytes] = []
        position = self._position

        def put(record: bytes) -> int:
            nonlocal position
            out.append(record)
            position += len(record)
            return position

        metadata_start = position
        entry = _string('serialized_metadata') + _string(serialized_metadata)
        metadata_end = put(_record(0x0C, _string('rosbag2') + len(entry).to_bytes(4, 'little')
                                   + entry))
        schema_start = put(_record(0x0F, bytes(4)))
        for record in self._schema_records:
            put(record)
        channel_start = position
        for record in self._channel_records:
            put(record)
        chunk_start = position
        for record in self._chunk_indexes:
            put(record)
        metadata_index_start = position
        statistics_start = put(_record(0x0D, struct.pack(
            '<QQ', metadata_start, metadata_end - metadata_start) + _string('rosbag2')))
        channels = len(self.counts) - 1
        stats = struct.pack('<QHIIIIQQI', sum(self.counts), len(self.schemas), channels, 0, 1,
                            len(self._chunk_indexes), self.start_ns, self.end_ns, channels * 10)
        stats += b''.join(struct.pack('<HQ', channel_id, self.counts[channel_id])
                          for channel_id in range(1, channels + 1))
        summary_offset_start = put(_record(0x0B, stats))
        for opcode, group_start, group_end in (
                (0x03, schema_start, channel_start), (0x04, channel_start, chunk_start),
                (0x08, chunk_start, metadata_index_start)):
            if group_start != group_end:
                put(_record(0x0E, struct.pack('<BQQ', opcode, group_start,
                                              group_end - group_start)))
        put(_record(0x0E, struct.pack('<BQQ', 0x0D, metadata_index_start,
                                      statistics_start - metadata_index_start)))
        put(_record(0x0E, struct.pack('<BQQ', 0x0B, statistics_start,
                                      summary_offset_start - statistics_start)))
        put(_record(0x02, struct.pack('<QQI', schema_start, summary_offset_start, 0)))
        out.append(_MCAP_MAGIC)
        self._file.write(b''.join(out))
        self._file.close()

    def abort(self) -> None:
        """Close the file as it is (no summary: readers refuse it as truncated)."""
        self._file.close()


@dataclass
class _Connection:
    """A topic's connection as rosbag2's metadata lists it."""

    id: int
    topic: str
    msgtype: str
    qos: list[Qos]
    digest: str
    serialization_format: str = 'cdr'


class BagWriter:
    """Write a rosbag2 bag with the message definitions of every type inside.

    ``storage`` is 'mcap' (default) or 'sqlite3'; ``compress`` enables zstd. Topics are added
    with ``add_topic`` (type and offered QoS, stored in metadata.yaml and in the MCAP channel)
    and written with ``write`` (CDR bytes and a timestamp in ns). ``close`` writes
    metadata.yaml; a bag without it is not finished.

    An MCAP bag is written by this module (``_McapStorage``, ``dump_yaml``): byte for byte the
    storage file and the metadata.yaml that rosbags' ``Writer`` (0.11.9, version 9) writes for
    the same calls, so every reader of those (rosbags, ros2 bag, the mcap package,
    ``legged_terrain.bulkbag``) reads them as before; ``test_bagio_writer`` compares the bytes
    with rosbags' on random bags (types, QoS, topics added between messages, any stamps), bags
    of several chunks, compressed, empty, and with names that YAML quotes or wraps. It costs a
    fifteenth to a twenty-fifth of rosbags': a message is one record appended to the open chunk
    (under 1 us; rosbags 3 us), a topic a cached definition (``message_definition``; rosbags
    generates it, about 100 us, and dumps its QoS with ruamel.yaml), and ``close`` writes the
    summary and both YAML texts without ruamel.yaml (rosbags: 7-11 ms of ruamel.yaml for a
    processed bag's output). Nothing is fsynced, as with rosbags. A sqlite3 bag is written by
    rosbags' ``Writer``, with the cached definitions.

    Misuse raises ``BagError``: adding a topic before ``open``, adding a topic twice with the
    same type and QoS, writing to a closed bag, and in MCAP writing a stamp outside
    0 .. 2**64 - 1 (nothing is written); writing to a topic never added raises ``KeyError``.
    """

    def __init__(self, path: str | os.PathLike[str], storage: str = 'mcap',
                 typestore: Any = None, compress: bool = False) -> None:
        if storage not in STORAGES:
            raise BagError(f'unknown storage {storage!r}: expected one of {sorted(STORAGES)}')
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
                # zstd per message, readable by ros2 bag and rosbags.
                from rosbags.rosbag2 import CompressionFormat, CompressionMode

                self._writer.set_compression(CompressionMode.MESSAGE, CompressionFormat.ZSTD)
        # zstd MCAP chunks are readable by ros2 bag, rosbags and mcap (with zstandard).
        self._mcap: _McapStorage | None = None
        self._mcap_connections: list[_Connection] = []
        self._connections: dict[str, Any] = {}
        self.counts: dict[str, int] = {}
        self._open = False

    def open(self) -> None:
        """Create the bag directory and its storage file."""
        try:
            if self._writer is not None:
                self._writer.open()
            else:
                self.path.mkdir(mode=0o755, parents=True)
                self._mcap = _McapStorage(self.path / f'{self.path.name}.mcap', self.compress)
        except Exception as error:  # noqa: BLE001
            raise BagError(f'cannot create bag {self.path}: {error}') from error
        self._open = True

    @property
    def is_open(self) -> bool:
        """Return True between ``open`` and ``close``."""
        return self._open

    def has_topic(self, topic: str) -> bool:
        """Return True when ``topic`` was added."""
        return topic in self._connections

    def add_topic(self, topic: str, msgtype: str, qos: Sequence[Qos] = ()) -> None:
        """Add ``topic`` of ``msgtype`` (e.g. 'sensor_msgs/msg/JointState') with offered QoS."""
        if msgtype not in self.typestore.fielddefs:
            raise BagError(f'cannot record {topic}: type {msgtype} is not known to the '
                           'typestore (no definition to store in the bag)')
        if not self._open:
            raise BagError(f'cannot add {topic}: bag {self.path} is not open')
        msgdef, digest = message_definition(self.typestore, msgtype)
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
        storage = self._mcap
        assert storage is not None
        for other in self._mcap_connections:
            if other.topic == topic and other.msgtype == msgtype and other.qos == qos:
                raise BagError(f'cannot add {topic} ({msgtype}) twice with the same QoS')
        if msgtype not in storage.schemas:
            storage.add_schema(msgtype, msgdef)
        channel_id = storage.add_channel(topic, msgtype, 'cdr', dump_yaml(dump_qos_v9(qos))
                                         .strip())
        self._mcap_connections.append(_Connection(channel_id, topic, msgtype, qos, digest))
        self._connections[topic] = channel_id
        self.counts[topic] = 0

    def write(self, topic: str, timestamp_ns: int, data: bytes) -> None:
        """Write the CDR bytes of one message of ``topic`` at ``timestamp_ns``."""
        connection = self._connections[topic]
        storage = self._mcap
        if storage is not None:
            storage.write(connection, int(timestamp_ns), data)
        elif self._writer is not None and self._open:
            self._writer.write(connection, int(timestamp_ns), data)
        else:
            raise BagError(f'cannot write to bag {self.path}: it is not open')
        self.counts[topic] += 1

    def close(self) -> None:
        """Finish the bag (index, summary and metadata.yaml); idempotent."""
        if not self._open:
            return
        self._open = False
        if self._writer is not None:
            self._writer.close()
            return
        storage, self._mcap = self._mcap, None
        assert storage is not None
        try:
            storage.finish_chunks()
            information = self._information(storage)
            storage.close(dump_yaml(information).strip())
        except BaseException:
            storage.abort()
            raise
        metadata = self.path / 'metadata.yaml'
        temporary = metadata.with_suffix('.yaml.tmp')
        temporary.write_text(dump_yaml({'rosbag2_bagfile_information': information}), 'utf8')
        temporary.replace(metadata)

    def _information(self, storage: _McapStorage) -> dict[str, Any]:
        """Return metadata.yaml's rosbag2_bagfile_information, as rosbags' writer fills it."""
        start = storage.start_ns
        duration = max(0, storage.end_ns - start)
        count = sum(storage.counts)
        name = storage.path.name
        return {
            'version': BAG_VERSION,
            'storage_identifier': 'mcap',
            'relative_file_paths': [name],
            'duration': {'nanoseconds': duration},
            'starting_time': {'nanoseconds_since_epoch': start},
            'message_count': count,
            'topics_with_message_count': [
                {'topic_metadata': {'name': c.topic, 'type': c.msgtype,
                                    'serialization_format': c.serialization_format,
                                    'offered_qos_profiles': dump_qos_v9(c.qos),
                                    'type_description_hash': c.digest},
                 'message_count': storage.counts[c.id]}
                for c in self._mcap_connections],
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
    'CUSTOM_PACKAGE', 'LATCHED_TOPICS', 'MCAP_CHUNK_BYTES', 'STORAGES', 'custom_type_definitions',
    'dump_yaml', 'header_stamp_ns', 'inspect', 'is_latched', 'make_qos', 'make_typestore',
    'message_definition', 'msg_definition_dirs', 'starts_with_header',
]
