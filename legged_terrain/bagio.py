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
  MCAP reader can open and decode it.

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


class BagWriter:
    """Write a rosbag2 bag with the message definitions of every type inside.

    ``storage`` is 'mcap' (default) or 'sqlite3'; ``compress`` enables zstd. Topics are added
    with ``add_topic`` (type and offered QoS, stored in metadata.yaml and in the MCAP channel)
    and written with ``write`` (CDR bytes and a timestamp in ns). ``close`` writes
    metadata.yaml; a bag without it is not finished.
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
        self._writer = Writer(self.path, version=BAG_VERSION, storage_plugin=STORAGES[storage])
        if compress:
            # zstd inside the storage (MCAP chunks / sqlite3 rows): readable by ros2 bag, rosbags
            # and mcap (with the zstandard package).
            from rosbags.rosbag2 import CompressionFormat, CompressionMode

            mode = CompressionMode.STORAGE if storage == 'mcap' else CompressionMode.MESSAGE
            self._writer.set_compression(mode, CompressionFormat.ZSTD)
        self._connections: dict[str, Any] = {}
        self.counts: dict[str, int] = {}
        self._open = False

    def open(self) -> None:
        """Create the bag directory and its storage file."""
        try:
            self._writer.open()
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
        self._connections[topic] = self._writer.add_connection(
            topic, msgtype, typestore=self.typestore, offered_qos_profiles=list(qos))
        self.counts[topic] = 0

    def write(self, topic: str, timestamp_ns: int, data: bytes) -> None:
        """Write the CDR bytes of one message of ``topic`` at ``timestamp_ns``."""
        self._writer.write(self._connections[topic], int(timestamp_ns), data)
        self.counts[topic] += 1

    def close(self) -> None:
        """Finish the bag (index, summary and metadata.yaml); idempotent."""
        if self._open:
            self._open = False
            self._writer.close()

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
    'CUSTOM_PACKAGE', 'LATCHED_TOPICS', 'STORAGES', 'custom_type_definitions', 'header_stamp_ns',
    'inspect', 'is_latched', 'make_qos', 'make_typestore', 'msg_definition_dirs',
    'starts_with_header',
]
