"""Read and write rosbag2 bags (MCAP, sqlite3) with rosbags, mcap, pyyaml; no rclpy.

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
  MCAP reader can open and decode it. MCAP storage files are written as the ``mcap`` package's
  ``Writer`` writes them (chunked, indexed, the records and channel metadata rosbag2 writes and
  reads; byte for byte, by ``legged_terrain.mcap_writer``, whose message path is faster) and
  metadata.yaml with pyyaml, holding what rosbags' ``Writer`` puts there for the same calls;
  sqlite3 bags are written by rosbags' ``Writer``. Writing a processed sample bag's 90-370
  derived messages and closing it take 1.5-2.0 ms (``graph_benchmark.py``'s write column)
  instead of rosbags' 10-16 ms (ruamel.yaml, definitions generated per topic); closing is about
  half of it, pyyaml's metadata most of that.
- ``dump_yaml``: bag metadata as YAML through pyyaml's safe dumper (libyaml's C emitter when
  available), read as the same data by pyyaml and by ruamel.yaml (YAML 1.2, rosbags' reader);
  ``message_definition``: a type's definition text and RIHS01 hash, cached on its content.

rosbags' own ``Reader.messages`` matches a storage's connections to metadata.yaml's on the
offered QoS too, which the real rosbag2 tools write differently in the two places (the talker
bags of ros2/rosbag2 yield no message through it); ``BagReader`` reads each storage file itself
and matches on topic and type only.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
import functools
import heapq
import os
from pathlib import Path
import re
import struct
import textwrap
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

    def open(self, storage_opened: Callable[[BagReader], None] | None = None) -> None:
        """Open and check the bag; raise ``BagError`` with the reason when it is unusable.

        ``storage_opened(self)``, when given, is called as soon as the storage files and
        their indexes are open, before the topics' definitions are parsed (about 0.1 s for a
        sample bag): for a caller that starts reading the storage meanwhile
        (``bulkbag.prefetch``). ``topics`` is not known yet then. Close the reader when
        ``open`` raises after it was called.
        """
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
        if storage_opened is not None:
            storage_opened(self)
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
"""An MCAP chunk is closed once its records exceed this many bytes (as rosbags and ros2 bag)."""
_IDL_PREFIX = '=' * 80 + '\nIDL: '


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


# -- metadata YAML (pyyaml's safe dumper, libyaml's C emitter when the wheel has it)


@functools.cache
def _yaml_dumper() -> Any:
    """Return pyyaml's safe dumper (C emitter if built with libyaml) for bag metadata.

    Imported on first use (pyyaml takes about 10 ms to import). It writes no alias, so that an
    offered QoS used by several topics is written out at each place as in every rosbag2
    metadata file, and it remembers which tag each plain scalar resolves to (the same few
    values, 'keep_last', '0', 'false', ..., fill a metadata file; resolving them again is most
    of what the C emitter spends).
    """
    try:
        from yaml import CSafeDumper as SafeDumper
    except ImportError:  # a pyyaml built without libyaml
        from yaml import SafeDumper  # type: ignore[assignment]
    from yaml.nodes import ScalarNode

    tags: dict[tuple[str, tuple[bool, bool]], str] = {}

    class MetadataDumper(SafeDumper):  # type: ignore[misc, valid-type]
        """pyyaml's safe dumper, with no alias and remembered scalar tags."""

        def ignore_aliases(self, data: Any) -> bool:
            """Never write an alias."""
            return True

        def resolve(self, kind: Any, value: Any, implicit: Any) -> str:
            """Return the tag pyyaml resolves ``value`` to, remembered for scalars."""
            if kind is not ScalarNode:
                return str(super().resolve(kind, value, implicit))
            key = (value, implicit)
            tag = tags.get(key)
            if tag is None:
                tag = str(super().resolve(kind, value, implicit))
                if len(tags) < 4096:
                    tags[key] = tag
            return tag

    # pyyaml resolves plain scalars as YAML 1.1; rosbags reads metadata.yaml with ruamel.yaml
    # as YAML 1.2, and yaml-cpp (ros2 bag) also knows 1.2's numbers: a string that any of them
    # reads as a number (1e3, 1.0e3, +.5, 09, 0o17; ruamel also takes underscores between the
    # digits) is quoted, not written plain.
    digits = list('-+0123456789')
    MetadataDumper.add_implicit_resolver(
        'tag:yaml.org,2002:int',
        re.compile(r'[-+]?[0-9_]+\Z|0o[0-7_]+\Z|0x[0-9a-fA-F_]+\Z'), digits)
    MetadataDumper.add_implicit_resolver(
        'tag:yaml.org,2002:float',
        re.compile(r'[-+]?(\.[0-9_]+|[0-9_]+(\.[0-9_]*)?)([eE][-+]?[0-9_]+)?\Z'),
        [*digits, '.'])
    return MetadataDumper


def dump_yaml(document: Any) -> str:
    """Return ``document`` as block-style YAML (pyyaml's safe dumper, keys sorted).

    What bag metadata is written with: metadata.yaml, the MCAP 'rosbag2' record and each
    channel's offered QoS. The text differs from rosbags' (ruamel.yaml) in layout only, e.g. a
    long scalar stays on its key's line; YAML readers get the same data from both.
    """
    import yaml

    return yaml.dump(document, Dumper=_yaml_dumper(), default_flow_style=False,
                     allow_unicode=True)


def _metadata_yaml(information: dict[str, Any]) -> tuple[str, str]:
    """Return the rosbag2_bagfile_information as YAML, and metadata.yaml's text.

    The two texts of ``dump_yaml(information)`` and ``dump_yaml({'rosbag2_bagfile_information':
    information})``, from one representation of the document.
    """
    from io import StringIO

    import yaml
    from yaml.nodes import MappingNode, ScalarNode

    dumper = _yaml_dumper()
    node = dumper(StringIO(), default_flow_style=False).represent_data(information)
    text = yaml.serialize(node, Dumper=dumper, allow_unicode=True)
    if not text.startswith(('{', '[')) and _unbroken(information):
        # Block style, and no string the emitter could break over lines (it breaks only at
        # whitespace): the document under one key is the same lines, two spaces in. Half of
        # a bag's closing time otherwise.
        return text, 'rosbag2_bagfile_information:\n' + textwrap.indent(text, '  ')
    wrapped = MappingNode('tag:yaml.org,2002:map', [
        (ScalarNode('tag:yaml.org,2002:str', 'rosbag2_bagfile_information'), node)])
    return text, yaml.serialize(wrapped, Dumper=dumper, allow_unicode=True)


def _unbroken(value: Any) -> bool:
    """Return True when no string in ``value`` (keys too, nested) holds whitespace."""
    if isinstance(value, str):
        return not any(c.isspace() for c in value)
    if isinstance(value, dict):
        return all(_unbroken(k) and _unbroken(v) for k, v in value.items())
    if isinstance(value, (list, tuple)):
        return all(_unbroken(v) for v in value)
    return True


_QOS_TEXTS: dict[tuple[Qos, ...], str] = {}


def _qos_text(qos: Sequence[Qos]) -> str:
    """Return the offered QoS as rosbag2 (metadata version 9) writes it in an MCAP channel."""
    key = tuple(qos)
    text = _QOS_TEXTS.get(key)
    if text is None:
        text = dump_yaml(dump_qos_v9(list(qos))).strip()
        if len(_QOS_TEXTS) < 1024:
            _QOS_TEXTS[key] = text
    return text


@dataclass
class _Connection:
    """A topic's connection as rosbag2's metadata lists it."""

    id: int
    topic: str
    msgtype: str
    qos: list[Qos]
    digest: str
    serialization_format: str = 'cdr'
    count: int = 0


class BagWriter:
    """Write a rosbag2 bag with the message definitions of every type inside.

    ``storage`` is 'mcap' (default) or 'sqlite3'; ``compress`` enables zstd. Topics are added
    with ``add_topic`` (type and offered QoS, stored in metadata.yaml and in the MCAP channel)
    and written with ``write`` (CDR bytes and a timestamp in ns). ``close`` writes
    metadata.yaml; a bag without it is not finished.

    An MCAP bag is written as the ``mcap`` package's ``Writer`` writes it (byte for byte, by
    ``legged_terrain.mcap_writer.McapWriter``: the same records, a faster message path), as
    rosbag2 lays it out: profile
    'ros2'; one schema per type (its message definition, 'ros2msg' or 'ros2idl'); one channel per
    topic with its offered QoS and type hash in the channel metadata ('offered_qos_profiles',
    'topic_type_hash'); chunks of about ``MCAP_CHUNK_BYTES`` written to the file as they fill
    (zstd-compressed with ``compress``), so a long recording is never held in memory; at close
    the 'rosbag2' metadata record (serialized_metadata: the bag's rosbag2_bagfile_information),
    the summary (schemas, channels, statistics, chunk indexes, metadata index) and the footer.
    metadata.yaml holds what rosbags' ``Writer`` (version 9) puts there for the same calls;
    both YAML texts come from pyyaml (``dump_yaml``) and the definitions from the cache of
    ``message_definition``. ``test_bagio_writer`` checks that rosbags' reader, the mcap
    package's ROS 2 decoder and YAML readers get from these bags what they get from rosbags'.
    A sqlite3 bag is written by rosbags' ``Writer``, with the cached definitions. Nothing is
    fsynced.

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
        # zstd MCAP chunks are readable by ros2 bag, rosbags and mcap.
        self._mcap: Any = None
        self._stream: Any = None
        self._schemas: dict[str, int] = {}
        self._mcap_connections: dict[int, _Connection] = {}
        self._start_ns = 2**63 - 1  # rosbags' start of a bag without messages
        self._end_ns = 0
        self._connections: dict[str, Any] = {}
        self.counts: dict[str, int] = {}
        self._open = False

    @property
    def _mcap_path(self) -> Path:
        return self.path / f'{self.path.name}.mcap'

    def open(self) -> None:
        """Create the bag directory and its storage file."""
        try:
            if self._writer is not None:
                self._writer.open()
            else:
                from legged_terrain.mcap_writer import McapWriter

                self.path.mkdir(mode=0o755, parents=True)
                self._stream = self._mcap_path.open('xb')
                self._mcap = McapWriter(self._stream, chunk_size=MCAP_CHUNK_BYTES,
                                        compress=self.compress)
                self._mcap.start(profile='ros2')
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
        for other in self._mcap_connections.values():
            if other.topic == topic and other.msgtype == msgtype and other.qos == qos:
                raise BagError(f'cannot add {topic} ({msgtype}) twice with the same QoS')
        writer = self._mcap
        schema_id = self._schemas.get(msgtype)
        if schema_id is None:
            encoding = 'ros2idl' if msgdef.startswith(_IDL_PREFIX) else 'ros2msg'
            schema_id = self._schemas[msgtype] = writer.register_schema(
                msgtype, encoding, msgdef.encode())
        # The channel metadata rosbag2 writes and reads back (rosbags reads the QoS).
        channel_id = writer.register_channel(topic, 'cdr', schema_id, {
            'offered_qos_profiles': _qos_text(qos), 'topic_type_hash': digest})
        self._mcap_connections[channel_id] = _Connection(channel_id, topic, msgtype, qos, digest)
        self._connections[topic] = channel_id
        self.counts[topic] = 0

    def write(self, topic: str, timestamp_ns: int, data: bytes) -> None:
        """Write the CDR bytes of one message of ``topic`` at ``timestamp_ns``."""
        if self._mcap is not None:
            self.write_many(topic, [int(timestamp_ns)], [data])
            return
        connection = self._connections[topic]
        if self._writer is not None and self._open:
            self._writer.write(connection, int(timestamp_ns), data)
        else:
            raise BagError(f'cannot write to bag {self.path}: it is not open')
        self.counts[topic] += 1

    def write_many(self, topic: str, stamps: Sequence[int], datas: Sequence[bytes]) -> None:
        """Do :meth:`write` of each (timestamp ns, CDR bytes) of ``topic``, in order.

        Nothing is written when a stamp is out of range (a ``BagError``). An MCAP bag's
        messages are written here (``write`` is one of them), a sqlite3 bag's by ``write``.
        """
        writer = self._mcap
        if writer is None or not stamps:
            for stamp, data in zip(stamps, datas, strict=True):
                self.write(topic, stamp, data)
            return
        connection = self._connections[topic]
        low, high = min(stamps), max(stamps)
        if not (0 <= low and high < 2**64):
            bad = low if low < 0 else high
            raise BagError(f'cannot write a message at {bad} ns: a bag timestamp is an '
                           'unsigned 64-bit count of ns')
        add = writer.add_message
        for stamp, data in zip(stamps, datas, strict=True):
            add(connection, stamp, data, stamp)
        self._mcap_connections[connection].count += len(datas)
        self._start_ns = min(self._start_ns, low)
        self._end_ns = max(self._end_ns, high)
        self.counts[topic] += len(datas)

    def close(self) -> None:
        """Finish the bag (index, summary and metadata.yaml); idempotent."""
        if not self._open:
            return
        self._open = False
        if self._writer is not None:
            self._writer.close()
            return
        writer, stream, self._mcap, self._stream = self._mcap, self._stream, None, None
        try:
            serialized, text = _metadata_yaml(self._information())
            writer.flush()  # the last chunk first: the metadata record follows the data
            writer.add_metadata('rosbag2', {'serialized_metadata': serialized})
            writer.finish()
        finally:
            stream.close()  # after an error without summary: readers refuse it as truncated
        metadata = self.path / 'metadata.yaml'
        temporary = metadata.with_suffix('.yaml.tmp')
        temporary.write_text(text, 'utf8')
        temporary.replace(metadata)

    def _information(self) -> dict[str, Any]:
        """Return metadata.yaml's rosbag2_bagfile_information, as rosbags' writer fills it."""
        start = self._start_ns
        duration = max(0, self._end_ns - start)
        connections = list(self._mcap_connections.values())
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
                                    'serialization_format': c.serialization_format,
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
