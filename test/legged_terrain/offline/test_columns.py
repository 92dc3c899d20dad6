"""The chunks of an MCAP bag read into columns: the per-message readers' values, bit for bit.

Bags written in tmp_path with rclpy's serializer (little endian) and big-endian copies made
here, small chunks (so that a stream spans many), and defects: a truncated message, another
encapsulation (XCDR2), a NaN force, another frame id length (another layout), another joint
order. Decoded rows must equal what ``legged_terrain.ros.cdr`` reads; every other row keeps its
bytes for the per-message path. Bags the columns cannot read are refused (None), and
``process`` by columns gives the general path's output and drops.
"""

import math
from pathlib import Path
import struct

from geometry_msgs.msg import WrenchStamped
from mcap.writer import IndexType, Writer
import numpy as np
import pytest
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from support.bags import read_records, write_records

from legged_terrain.bag import bagio
from legged_terrain.offline.columns import read_columns
from legged_terrain.offline.process import process
from legged_terrain.ros.cdr import JointStateReader
from legged_terrain.ros.sensors import SampleError, foot_force_from_raw

BAGS = Path(__file__).resolve().parents[3] / 'bags'
WRENCH = 'geometry_msgs/msg/WrenchStamped'
JOINT_STATE = 'sensor_msgs/msg/JointState'


def _wrench(ns: int, fz: float, frame: str = 'foot') -> bytes:
    msg = WrenchStamped()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 10**9)
    msg.header.frame_id = frame
    msg.wrench.force.x, msg.wrench.force.z, msg.wrench.torque.y = 0.25, fz, -3.0
    return serialize_message(msg)


def _joints(ns: int, names: list[str], position: list[float], effort: list[float]) -> bytes:
    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 10**9)
    msg.name, msg.position, msg.effort = names, position, effort
    msg.velocity = [0.5] * len(names)
    return serialize_message(msg)


def _swap(data: bytes, words: list[tuple[int, str]]) -> bytes:
    """Return little-endian CDR ``data`` as big endian: header 00 00 00 00, ``words`` swapped."""
    out = bytearray(b'\x00\x00\x00\x00' + data[4:])
    for offset, code in words:
        (value,) = struct.unpack_from('<' + code, data, offset)
        struct.pack_into('>' + code, out, offset, value)
    return bytes(out)


def _big_endian_wrench(data: bytes) -> bytes:
    end = 16 + struct.unpack_from('<I', data, 12)[0]
    first = 4 + (end - 4 + 7) // 8 * 8
    return _swap(data, [(4, 'i'), (8, 'I'), (12, 'I')] + [(first + 8 * i, 'd') for i in range(6)])


def _big_endian_joints(data: bytes, names: int) -> bytes:
    """Swap a JointState of ``names`` names, the CDR walk written out for this test's layout."""
    words = [(4, 'i'), (8, 'I'), (12, 'I')]
    offset = 16 + struct.unpack_from('<I', data, 12)[0]
    offset = 4 + (offset - 4 + 3) // 4 * 4
    words.append((offset, 'I'))
    offset += 4
    for _ in range(names):
        offset = 4 + (offset - 4 + 3) // 4 * 4
        words.append((offset, 'I'))
        offset += 4 + struct.unpack_from('<I', data, offset)[0]
    for _ in range(3):
        offset = 4 + (offset - 4 + 3) // 4 * 4
        (n,) = struct.unpack_from('<I', data, offset)
        words.append((offset, 'I'))
        offset += 4
        if n:
            offset = 4 + (offset - 4 + 7) // 8 * 8
        words += [(offset + 8 * i, 'd') for i in range(n)]
        offset += 8 * n
    return _swap(data, words)


def _streams(seed: int) -> dict[str, list[tuple[int, bytes]]]:
    """Return topic -> (log ns, CDR bytes): clean streams in both byte orders, and defects."""
    rng = np.random.default_rng(seed)
    names = ['a_rail', 'a_hip', 'a_knee']
    streams: dict[str, list[tuple[int, bytes]]] = {'/le/foot_wrench': [], '/be/foot_wrench': [],
                                                  '/le/joint_states': [], '/be/joint_states': []}
    for i in range(600):
        ns = 10**9 + i * 500_000
        fz = float(rng.normal(50.0, 30.0))
        streams['/le/foot_wrench'].append((ns, _wrench(ns, fz)))
        streams['/be/foot_wrench'].append((ns, _big_endian_wrench(_wrench(ns, -fz))))
        position = rng.normal(0.0, 1.0, 3).tolist()
        effort = rng.normal(0.0, 2.0, 3).tolist()
        streams['/le/joint_states'].append((ns, _joints(ns, names, position, effort)))
        streams['/be/joint_states'].append(
            (ns, _big_endian_joints(_joints(ns, names, effort, position), 3)))
    defects = rng.choice(np.arange(1, 599), size=6, replace=False).tolist()
    wrenches, joints = streams['/le/foot_wrench'], streams['/le/joint_states']
    ns, data = wrenches[defects[0]]
    wrenches[defects[0]] = (ns, data[:30])                            # truncated
    ns, data = wrenches[defects[1]]
    wrenches[defects[1]] = (ns, b'\x00\x07\x00\x00' + data[4:])       # XCDR2: refused
    ns, _ = wrenches[defects[2]]
    wrenches[defects[2]] = (ns, _wrench(ns, math.nan))                # the reader's drop
    ns, _ = wrenches[defects[3]]
    wrenches[defects[3]] = (ns, _wrench(ns, 1.0, frame='foot_frame'))  # another layout
    ns, _ = joints[defects[4]]
    joints[defects[4]] = (ns, _joints(ns, names[::-1], [1.0, 2.0, 3.0], [4.0, 5.0, 6.0]))
    ns, _ = joints[defects[5]]
    joints[defects[5]] = (ns, _joints(ns, names[:2], [1.0, 2.0], [0.0, 0.0]))  # another size
    return streams


def _write(path: Path, streams: dict[str, list[tuple[int, bytes]]]) -> Path:
    with bagio.BagWriter(path, chunk_bytes=20_000) as writer:
        for topic in streams:
            writer.add_topic(topic, WRENCH if topic.endswith('wrench') else JOINT_STATE)
        merged = sorted((ns, topic, data) for topic, rows in streams.items()
                        for ns, data in rows)
        for ns, topic, data in merged:
            writer.write(topic, ns, data)
    return path


def _wrench_value(data: bytes) -> tuple[int, float] | None:
    try:
        return foot_force_from_raw(data)
    except SampleError:
        return None


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_decoded_rows_are_the_readers_values_and_the_rest_keep_their_bytes(tmp_path, seed):
    streams = _streams(seed)
    with bagio.BagReader(_write(tmp_path / 'bag', streams)) as reader:
        columns = read_columns(reader, dict.fromkeys(streams, True))
    assert columns is not None
    by_topic = {c.topic: c for c in columns}
    assert set(by_topic) == set(streams)
    for topic, rows in streams.items():
        got = by_topic[topic]
        assert got.log_ns.tolist() == [ns for ns, _ in rows]
        assert np.all(np.diff(got.place) > 0)   # file order
        for r, (_, data) in enumerate(rows):
            if not got.decoded[r]:
                assert got.raw[r] == data
                continue
            if topic.endswith('wrench'):
                stamp, force = foot_force_from_raw(data)
                assert got.stamp_ns[r] == stamp
                # force x, y, z: z is what the per-message reader gives
                assert struct.pack('<d', got.values[r, 2]) == struct.pack('<d', force)
            else:
                stamp, names, position, effort = JointStateReader().read(data)
                assert got.stamp_ns[r] == stamp
                assert list(got.layout.names) == names
                assert got.values[r].tobytes() == np.array(position + effort).tobytes()
        # Only the defects take the per-message path; readable ones are read the same there.
        undecoded = np.flatnonzero(~got.decoded).tolist()
        if topic == '/le/foot_wrench':
            assert len(undecoded) == 4
            assert sum(_wrench_value(rows[r][1]) is None for r in undecoded) == 3
        elif topic == '/le/joint_states':
            assert len(undecoded) == 2
        else:
            assert undecoded == []


def test_bags_the_columns_cannot_read_are_left_to_the_per_message_readers(tmp_path):
    streams = {'/le/foot_wrench': _streams(0)['/le/foot_wrench'][:50]}
    sqlite = tmp_path / 'sqlite'
    with bagio.BagWriter(sqlite, storage='sqlite3') as writer:
        writer.add_topic('/le/foot_wrench', WRENCH)
        for ns, data in streams['/le/foot_wrench']:
            writer.write('/le/foot_wrench', ns, data)
    unindexed = tmp_path / 'unindexed.mcap'
    with unindexed.open('wb') as stream:
        writer = Writer(stream, index_types=IndexType.NONE, chunk_size=2000)
        writer.start(profile='ros2', library='test')
        schema = writer.register_schema(WRENCH, 'ros2msg', b'')
        channel = writer.register_channel('/le/foot_wrench', 'cdr', schema)
        for ns, data in streams['/le/foot_wrench']:
            writer.add_message(channel, ns, data, ns)
        writer.finish()
    for path in (sqlite, unindexed):
        with bagio.BagReader(path) as reader:
            assert read_columns(reader, {'/le/foot_wrench': True}) is None
            assert len(list(reader.messages())) == 50


def _defective_sample_bag(path: Path) -> Path:
    """Write hade_rigid with one wrench in big endian, one in XCDR2, one of another layout."""
    topics, messages = read_records(BAGS / 'hade_rigid')
    wrenches = [i for i, m in enumerate(messages) if m[0] == '/hade/foot_wrench']
    for kind, i in zip(('big_endian', 'xcdr2', 'layout'), wrenches[1000::1500], strict=False):
        topic, stamp, data = messages[i]
        if kind == 'big_endian':
            data = _big_endian_wrench(data)
        elif kind == 'xcdr2':
            data = b'\x00\x07\x00\x00' + data[4:]
        else:
            ns, force = foot_force_from_raw(data)
            data = _wrench(ns, force, frame='another_frame_id')
        messages[i] = (topic, stamp, data)
    write_records(path, topics, messages)
    return path


@pytest.mark.ros
def test_process_by_columns_gives_the_general_paths_output_and_drops(tmp_path):
    bag = _defective_sample_bag(tmp_path / 'in')
    outputs, drops = [], []
    for index, (method, fast) in enumerate((('rosbags', False), ('columns', True))):
        out = tmp_path / f'out{index}'
        stats = process(str(bag), str(out), progress=False, method=method, fast=fast)
        drops.append(stats['drops'])
        with bagio.BagReader(out) as reader:
            outputs.append([(m.topic, m.timestamp_ns, repr(m.decoded))
                            for m in reader.messages(decode=True) if m.topic != '/diagnostics'])
    assert drops[0] == drops[1]
    assert drops[0]['hade_contact_detector'] == {'unsupported_encoding': 1}
    assert len(outputs[0]) > 10 and outputs[0] == outputs[1]
