"""bagio.recover and BagWriter.flush: what a killed writer leaves is recovered up to its last
flush, never more, never an invented message; bad input is one BagError.

A recorder killed by SIGKILL leaves the bytes its writer had handed to the system: a copy of the
storage files taken while the writer is still open, after a flush and more writes, is that state.
"""

import random
import shutil

import pytest

from legged_terrain.bag import bagio
from legged_terrain.bag.bagio import BagError, BagReader, BagWriter

GT = 'legged_terrain_msgs/msg/TerrainGroundTruth'
STATE = 'sensor_msgs/msg/JointState'
LATCHED = [bagio.make_qos(transient_local=True, depth=1)]


def _messages(store, count):
    """Return ``count`` (topic, stamp ns, CDR) of a JointState stream and a ground truth."""
    types = store.types
    out = []
    for i in range(count):
        stamp = types['builtin_interfaces/msg/Time'](sec=10 + i // 1000, nanosec=i % 1000 * 10**6)
        header = types['std_msgs/msg/Header'](stamp=stamp, frame_id='')
        if i % 100 == 0:
            message = types[GT](header=header, label=f'step{i}', stiffness_n_per_m=float(i),
                                damping_n_s_per_m=1.0, compliance_m_per_n=0.0,
                                hunt_crossley_damping=0.0, mu_kinetic=0.0, mu_viscous=0.0,
                                mu_static=0.0)
            out.append(('/ground_truth/terrain', 10**10 + i * 10**6,
                        bytes(store.serialize_cdr(message, GT))))
        import numpy as np

        message = types[STATE](header=header, name=['a'], position=np.array([0.001 * i]),
                               velocity=np.zeros(1), effort=np.zeros(1))
        out.append(('/joint_states', 10**10 + i * 10**6, bytes(store.serialize_cdr(message,
                                                                                  STATE))))
    return out


def _crashed(tmp_path, storage, flushed, more, chunk_bytes=4096):
    """Write ``flushed`` messages and flush, write ``more``, and copy the bag's files as a
    killed process leaves them (the writer still open). Return (crashed bag, messages)."""
    store = bagio.make_typestore()
    messages = _messages(store, 2000)
    writer = BagWriter(tmp_path / 'live', storage=storage, typestore=store,
                       chunk_bytes=chunk_bytes)
    writer.open()
    writer.add_topic('/ground_truth/terrain', GT, LATCHED)
    writer.add_topic('/joint_states', STATE, [bagio.make_qos(depth=200)])
    for i, message in enumerate(messages[:flushed + more]):
        writer.write(*message)
        if i + 1 == flushed:
            writer.flush()
            assert writer.unflushed == 0
    crashed = tmp_path / 'crashed'
    crashed.mkdir()
    for path in (tmp_path / 'live').iterdir():
        shutil.copyfile(path, crashed / path.name.replace('live', 'crashed'))
    writer.close()
    return crashed, messages


def _read(path):
    with BagReader(path) as reader:
        return [(m.topic, m.timestamp_ns, m.data) for m in reader.messages()], reader.topics


def test_mcap_recovered_up_to_the_last_flush_with_types_and_qos(tmp_path):
    crashed, messages = _crashed(tmp_path, 'mcap', flushed=1200, more=300)
    assert not (crashed / 'metadata.yaml').exists()
    before = (crashed / 'crashed.mcap').read_bytes()
    result = bagio.recover(crashed)
    assert result.out == str(tmp_path / 'crashed_recovered')
    assert result.storage == 'mcap' and not result.complete and result.bad_chunks == 0
    # Every flushed message; of the 300 after, those of the chunks that filled meanwhile.
    count = result.message_count
    assert result.chunks > 10 and 1200 <= count < 1500
    assert (crashed / 'crashed.mcap').read_bytes() == before   # the input is never changed
    read, topics = _read(result.out)
    assert sorted(read) == sorted(messages[:count])
    assert topics['/ground_truth/terrain'].latched and topics['/ground_truth/terrain'].decodable
    assert topics['/joint_states'].qos[0].depth == 200
    with BagReader(result.out) as reader:   # the custom type decodes from the bag's schema
        labels = [m.decoded.label for m in reader.messages(['/ground_truth/terrain'],
                                                           decode=True)]
    assert labels[:12] == [f'step{i}' for i in range(0, 1200, 100)]
    assert sorted(p.name for p in tmp_path.iterdir()) == ['crashed', 'crashed_recovered', 'live']


def test_mcap_cut_anywhere_gives_a_prefix_of_the_flushed_messages(tmp_path):
    crashed, messages = _crashed(tmp_path, 'mcap', flushed=2000, more=0, chunk_bytes=2048)
    data = (crashed / 'crashed.mcap').read_bytes()
    written = [(t, s) for t, s, _ in messages]
    rng = random.Random(19)
    store = bagio.make_typestore()
    read = []
    for index, cut in enumerate(sorted(rng.sample(range(9, len(data)), 10)) + [len(data)]):
        cut_bag = tmp_path / f'cut{index}'
        cut_bag.mkdir()
        (cut_bag / f'cut{index}.mcap').write_bytes(data[:cut])
        result = bagio.recover(cut_bag, typestore=store)
        with BagReader(result.out, typestore=store) as reader:
            read = [(m.topic, m.timestamp_ns, m.data) for m in reader.messages()]
        # MCAP keeps the records in the order written: the bag's order is by timestamp.
        assert sorted((t, s) for t, s, _ in read) == sorted(written[:len(read)])
        assert result.tail_bytes <= len(data) - 8 and result.message_count == len(read)
    assert len(read) == 2000


def test_a_corrupt_chunk_is_skipped_and_counted_the_rest_recovered(tmp_path):
    from mcap.reader import make_reader

    crashed, messages = _crashed(tmp_path, 'mcap', flushed=2000, more=0)
    path = tmp_path / 'live' / 'live.mcap'   # closed: its summary locates the chunks
    with path.open('rb') as stream:
        chunks = make_reader(stream).get_summary().chunk_indexes
    middle = chunks[len(chunks) // 2]
    data = bytearray(path.read_bytes())
    data[middle.chunk_start_offset + middle.chunk_length - 10] ^= 0xFF   # in its records
    path.write_bytes(bytes(data))
    result = bagio.recover(path, tmp_path / 'out')
    assert result.bad_chunks == 1 and result.chunks == len(chunks) - 1 and result.complete
    read, _ = _read(result.out)
    assert 1900 < len(read) < 2000
    assert set(read) < set(messages[:2000])


def test_a_closed_bag_is_recovered_whole_and_marked_complete(tmp_path):
    _, messages = _crashed(tmp_path, 'mcap', flushed=10, more=0)
    result = bagio.recover(tmp_path / 'live', tmp_path / 'copy')
    assert result.complete and result.tail_bytes == 0 and result.message_count == 10
    assert sorted(_read(tmp_path / 'copy')[0]) == sorted(messages[:10])


def test_sqlite3_keeps_the_committed_transactions(tmp_path):
    crashed, messages = _crashed(tmp_path, 'sqlite3', flushed=900, more=400)
    read, _ = _read(crashed / 'crashed.db3')   # readable as is, by its file
    assert sorted(read) == sorted(messages[:900])
    result = bagio.recover(crashed)
    assert result.storage == 'sqlite3' and result.message_count == 900
    recovered, topics = _read(result.out)
    assert sorted(recovered) == sorted(messages[:900])
    assert topics['/ground_truth/terrain'].latched


def test_bad_input_is_one_bag_error(tmp_path):
    with pytest.raises(BagError, match='no such file'):
        bagio.recover(tmp_path / 'absent')
    (tmp_path / 'empty').mkdir()
    with pytest.raises(BagError, match='expected one .mcap or .db3 storage file, found none'):
        bagio.recover(tmp_path / 'empty')
    (tmp_path / 'text').mkdir()
    (tmp_path / 'text' / 'text.mcap').write_bytes(b'hello, this is no mcap file at all')
    with pytest.raises(BagError, match='not an MCAP file'):
        bagio.recover(tmp_path / 'text')
    (tmp_path / 'db').mkdir()
    (tmp_path / 'db' / 'db.db3').write_bytes(b'SQLite format 3\x00 but nothing else' * 10)
    with pytest.raises(BagError, match='not a rosbag2 sqlite3 file'):
        bagio.recover(tmp_path / 'db')
    crashed, _ = _crashed(tmp_path, 'mcap', flushed=10, more=0)
    with pytest.raises(BagError, match='exists already'):
        bagio.recover(crashed, tmp_path / 'empty')
    leftovers = [p.name for p in tmp_path.iterdir() if '.partial-' in p.name]
    assert leftovers == []
    with pytest.raises(BagError, match='chunk_bytes'):
        BagWriter(tmp_path / 'x', chunk_bytes=0)
