"""Tests of the rosbags-based bag reader and writer (pure, no rclpy)."""

from pathlib import Path
import shutil

import pytest
from support.bags import flipped_copy

from legged_terrain.bag import bagio
from legged_terrain.bag.bagio import BagError, BagReader, BagWriter

REAL = Path('rosbag2-real')


def _ground_truth(store, label='sand', sec=3):
    types = store.types
    header = types['std_msgs/msg/Header'](
        stamp=types['builtin_interfaces/msg/Time'](sec=sec, nanosec=5), frame_id='')
    return types['legged_terrain_msgs/msg/TerrainGroundTruth'](
        header=header, label=label, stiffness_n_per_m=1181.0, damping_n_s_per_m=float('nan'),
        compliance_m_per_n=1e-3, hunt_crossley_damping=2.0, mu_kinetic=0.1, mu_viscous=0.2,
        mu_static=0.3)


GT = 'legged_terrain_msgs/msg/TerrainGroundTruth'


def _write(path, storage='mcap', count=3):
    store = bagio.make_typestore()
    with BagWriter(path, storage=storage) as writer:
        writer.add_topic('/ground_truth/terrain', GT, [bagio.make_qos(transient_local=True)])
        for i in range(count):
            raw = bytes(store.serialize_cdr(_ground_truth(store, sec=3 + i), GT))
            writer.write('/ground_truth/terrain', bagio.header_stamp_ns(raw), raw)
    return path


def test_custom_types_are_registered_from_the_msg_files():
    names = set(bagio.custom_type_definitions())
    assert f'{bagio.CUSTOM_PACKAGE}/msg/TerrainEstimate' in names
    assert len([n for n in names if n.startswith('legged_terrain_msgs/')]) == 6


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_written_bag_reads_back_with_qos_and_stamps(tmp_path, storage):
    path = _write(tmp_path / 'bag', storage)
    with BagReader(path) as reader:
        info = reader.info()
        assert info.storage == storage and info.message_count == 3
        topic = reader.topics['/ground_truth/terrain']
        assert topic.latched and topic.decodable and not topic.definition_differs
        messages = list(reader.messages(decode=True))
    assert [m.timestamp_ns for m in messages] == [3_000_000_005, 4_000_000_005, 5_000_000_005]
    assert messages[0].decoded.label == 'sand'


def test_mcap_bag_is_decoded_by_the_independent_mcap_reader(tmp_path):
    from mcap_ros2.reader import read_ros2_messages

    path = _write(tmp_path / 'bag')
    files = sorted(path.glob('*.mcap'))
    decoded = list(read_ros2_messages(str(files[0])))
    assert [m.ros_msg.label for m in decoded] == ['sand'] * 3
    assert decoded[0].schema.name == GT


def test_writer_refuses_existing_path_and_unknown_storage(tmp_path):
    with pytest.raises(BagError, match='exists already'):
        BagWriter(tmp_path)
    with pytest.raises(BagError, match='unknown storage'):
        BagWriter(tmp_path / 'x', storage='rosbag1')


def test_missing_path_is_a_clear_error(tmp_path):
    with pytest.raises(BagError, match='no such file'):
        bagio.inspect(tmp_path / 'absent')


def test_directory_without_metadata_is_refused(tmp_path):
    path = _write(tmp_path / 'bag')
    (path / 'metadata.yaml').unlink()
    with pytest.raises(BagError, match='no metadata.yaml'):
        bagio.inspect(path)


def test_truncated_bag_is_refused(tmp_path):
    path = _write(tmp_path / 'bag', count=50)
    storage = next(path.glob('*.mcap'))
    data = storage.read_bytes()
    storage.write_bytes(data[:len(data) // 2])
    with pytest.raises(BagError, match='cannot read bag'):
        with BagReader(path) as reader:
            list(reader.messages())


def test_a_storage_file_cut_after_its_magic_or_bad_metadata_is_one_clear_line(tmp_path):
    """Issue 19: these said 'TypeError: ord() expected a character...' and spread a YAML
    error over six lines."""
    path = _write(tmp_path / 'bag')
    storage = next(path.glob('*.mcap'))
    storage.write_bytes(storage.read_bytes()[:8])   # the magic alone
    with pytest.raises(BagError, match='its storage file is corrupt or truncated'):
        bagio.inspect(path)
    path = _write(tmp_path / 'meta')
    (path / 'metadata.yaml').write_text('rosbag2_bagfile_information: [1,2\n', encoding='utf-8')
    with pytest.raises(BagError, match='Could not load YAML') as raised:
        bagio.inspect(path)
    assert '\n' not in str(raised.value)


def test_bag_being_written_is_refused_while_open(tmp_path):
    writer = BagWriter(tmp_path / 'bag')
    writer.open()
    writer.add_topic('/ground_truth/terrain', GT)
    try:
        with pytest.raises(BagError, match='still being written'):
            bagio.inspect(tmp_path / 'bag')
    finally:
        writer.close()
    assert bagio.inspect(tmp_path / 'bag').message_count == 0


def test_not_a_bag_file_is_refused(tmp_path):
    path = tmp_path / 'notes.txt'
    path.write_text('hello')
    with pytest.raises(BagError, match='not a bag'):
        bagio.inspect(path)


def test_unknown_type_without_definition_is_listed_not_decoded(tmp_path):
    path = _write(tmp_path / 'bag', storage='sqlite3')
    meta = path / 'metadata.yaml'
    meta.write_text(meta.read_text().replace(GT, 'acme_msgs/msg/Mystery'))
    store = bagio.make_typestore()
    # The sqlite3 storage keeps its own type name; match it so the topic is found.
    import sqlite3
    db = next(path.glob('*.db3'))
    with sqlite3.connect(db) as con:
        con.execute("update topics set type='acme_msgs/msg/Mystery'")
        tables = [r[0] for r in con.execute("select name from sqlite_master where type='table'")]
        if 'message_definitions' in tables:
            con.execute('delete from message_definitions')
    del store
    with BagReader(path) as reader:
        topic = reader.topics['/ground_truth/terrain']
        assert not topic.decodable and 'unknown' in topic.reason
        assert list(reader.messages(decode=True)) == []
        assert len(list(reader.messages())) == 3


# ---------------------------------------------------------------- real rosbag2 bags


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_real_talker_bags_yield_every_message(shared_data, storage):
    with BagReader(shared_data / REAL / storage / 'talker') as reader:
        messages = list(reader.messages(decode=True))
        assert reader.info().storage == storage
    assert len(messages) == 20
    strings = [m.decoded.data for m in messages if m.topic == '/topic']
    assert len(strings) == 10 and strings[0] == 'Hello, world! 0'


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_real_split_bags_are_read_whole(shared_data, storage):
    with BagReader(shared_data / REAL / storage / 'wbag') as reader:
        assert len(reader.info().files) == 5
        stamps = [m.timestamp_ns for m in reader.messages()]
    assert len(stamps) == 6074 and stamps == sorted(stamps)


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_real_wrong_serialization_format_is_refused(shared_data, storage):
    with pytest.raises(BagError, match='wrong_format'):
        bagio.inspect(shared_data / REAL / storage / 'wrong_rmw_test')


def test_real_empty_bag_is_read_as_empty(shared_data, tmp_path):
    source = shared_data / REAL / 'sqlite3' / 'empty_bag'
    copy = tmp_path / 'empty_bag'
    shutil.copytree(source, copy)  # sqlite may touch -shm/-wal files: read a copy in tmp_path
    info = bagio.inspect(copy)
    assert info.message_count == 0 and info.duration_s == 0.0
    assert {t.name for t in info.topics} == {'/rosout', '/parameter_events'}


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_real_cdr_test_bags_with_types_unknown_to_jazzy(shared_data, storage):
    with BagReader(shared_data / REAL / storage / 'cdr_test') as reader:
        topics = reader.topics
        assert topics['/test_topic'].msgtype == 'test_msgs/msg/BasicTypes'
        assert len(list(reader.messages())) == 7


def test_real_bare_mcap_without_metadata(shared_data):
    folder = shared_data / REAL / 'mcap' / 'topics_and_services'
    with pytest.raises(BagError, match='no metadata.yaml'):
        bagio.inspect(folder)
    with BagReader(folder / 'topics_and_services.mcap') as reader:
        undecodable = [t for t in reader.topics.values() if not t.decodable]
        assert undecodable and all('cannot be parsed' in t.reason for t in undecodable)
        decoded = list(reader.messages(decode=True))
    assert decoded


@pytest.mark.parametrize('name', ['test_bag_mcap', 'test_bag_sqlite3'])
def test_rosbags_written_joint_state_and_wrench(shared_data, name):
    topics = ['/test/sensor_msgs/joint_state', '/test/geometry_msgs/wrench_stamped']
    with BagReader(shared_data / 'rosbags-written' / name) as reader:
        messages = list(reader.messages(topics=topics, decode=True))
    assert len(messages) == 4
    joint = next(m.decoded for m in messages if m.topic == topics[0])
    assert len(joint.name) == len(joint.position)


# ---------------------------------------------------------------- reading by chunks

SAMPLE_DIR = Path(__file__).resolve().parents[3] / 'bags'
SAMPLE_BAGS = sorted(p for p in SAMPLE_DIR.iterdir() if (p / 'metadata.yaml').is_file())
ROBOT_BAGS = [next(p for p in SAMPLE_BAGS if p.name.startswith(robot))
              for robot in ('frog', 'generic', 'hade')]
"""One sample bag per robot: the bags of one robot come from one writer with the same topics,
QoS and chunk size (scripts/make_sample_bags.py), so the readers meet the same records."""


def _sequence(reader, method, **kwargs):
    return [(m.topic, m.msgtype, m.timestamp_ns, m.data)
            for m in reader.messages(method=method, **kwargs)]


@pytest.mark.parametrize('path', ROBOT_BAGS, ids=lambda p: p.name)
def test_both_methods_yield_the_same_sequence_of_each_robots_bag(path):
    with BagReader(path) as reader:
        chunks = _sequence(reader, 'chunks')
        assert chunks == _sequence(reader, 'rosbags') == _sequence(reader, 'auto')
        assert len(chunks) == reader.info().message_count
        some = sorted(reader.topics)[:2]
        start, stop = chunks[100][2], chunks[-100][2]
        window = _sequence(reader, 'chunks', topics=some, start_ns=start, stop_ns=stop)
        assert window == _sequence(reader, 'rosbags', topics=some, start_ns=start, stop_ns=stop)
    assert window == [m for m in chunks if m[0] in some and start <= m[2] < stop]


def _split_bag(tmp_path, monkeypatch):
    """Write a bag of two MCAP files whose times overlap, with small overlapping chunks."""
    import yaml

    monkeypatch.setattr(bagio, 'MCAP_CHUNK_BYTES', 200)
    stamps = [5, 1, 5, 3, 9, 2, 5, 5, 7, 1, 8, 5] * 10  # out of order: chunks overlap
    for part in ('a', 'b'):
        with BagWriter(tmp_path / part, compress=part == 'b') as writer:
            writer.add_topic('/t', GT)
            writer.add_topic('/u', GT)
            for index, stamp in enumerate(stamps):
                writer.write('/t' if index % 3 else '/u', stamp,
                             b'\0\1\0\0' + part.encode() + bytes([index]))
    (tmp_path / 'b' / 'b.mcap').rename(tmp_path / 'a' / 'b.mcap')
    metadata = tmp_path / 'a' / 'metadata.yaml'
    document = yaml.safe_load(metadata.read_text())
    document['rosbag2_bagfile_information']['relative_file_paths'].append('b.mcap')
    metadata.write_text(yaml.safe_dump(document))
    return tmp_path / 'a', stamps


def test_split_bag_with_overlapping_chunks_is_merged_in_time_then_file_order(
        tmp_path, monkeypatch):
    path, stamps = _split_bag(tmp_path, monkeypatch)
    with BagReader(path) as reader:
        assert len(reader.files) == 2
        chunks = _sequence(reader, 'chunks')
        assert chunks == _sequence(reader, 'rosbags')
    expected = sorted(
        ((stamp, part, index) for part in 'ab' for index, stamp in enumerate(stamps)))
    assert [(m[2], chr(m[3][4]), m[3][5]) for m in chunks] == expected


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_real_split_bags_read_the_same_by_both_methods(shared_data, storage):
    with BagReader(shared_data / REAL / storage / 'wbag') as reader:
        if storage == 'sqlite3':
            with pytest.raises(BagError, match='by chunks'):
                next(reader.messages(method='chunks'))
        else:
            assert _sequence(reader, 'chunks') == _sequence(reader, 'rosbags')


def test_unknown_read_method_is_refused(tmp_path):
    with BagReader(_write(tmp_path / 'bag')) as reader, \
            pytest.raises(BagError, match='unknown read method'):
        next(reader.messages(method='fast'))


@pytest.mark.parametrize('compress', [False, True])
def test_a_corrupt_chunk_is_a_bag_error_naming_file_and_chunk(tmp_path, compress):
    from mcap.reader import make_reader

    path = tmp_path / 'bag'
    store = bagio.make_typestore()
    with BagWriter(path, compress=compress) as writer:
        writer.add_topic('/ground_truth/terrain', GT)
        for i in range(50):
            raw = bytes(store.serialize_cdr(_ground_truth(store, sec=3 + i), GT))
            writer.write('/ground_truth/terrain', i, raw)
    storage = path / 'bag.mcap'
    with storage.open('rb') as stream:
        (chunk,) = make_reader(stream).get_summary().chunk_indexes
    data = bytearray(storage.read_bytes())
    assert int.from_bytes(data[chunk.chunk_start_offset + 33:][:4], 'little') != 0  # its CRC
    data[chunk.chunk_start_offset + chunk.chunk_length - 20] ^= 0x55
    storage.write_bytes(bytes(data))
    with BagReader(path) as reader, pytest.raises(BagError) as caught:
        list(reader.messages(method='chunks'))
    text = str(caught.value)
    assert str(storage) in text and f'chunk at byte {chunk.chunk_start_offset}' in text
    assert 'corrupt' in text and (compress or 'CRC' in text)


@pytest.mark.parametrize('method', bagio.READ_METHODS)
def test_a_bit_flipped_sample_bag_fails_its_crc_check_by_every_read_method(tmp_path, method):
    """Issue 19: with one bit of a chunk of bags/hade_box flipped, the 'rosbags' method (mcap's
    reader) read it without a word and gave other estimates; every method now says so."""
    bag, offset = flipped_copy(SAMPLE_DIR / 'hade_box', tmp_path / 'flipped')
    with BagReader(bag) as reader, pytest.raises(BagError) as caught:
        for _ in reader.messages(method=method):
            pass
    assert str(caught.value) == (f'{bag / "hade_box.mcap"}: the chunk at byte {offset} fails '
                                 'its CRC check: the file is corrupt')


def _summary_flipped(tmp_path, from_end, zero_crc=False):
    """Return a copy of bags/hade_box with the 4 bytes from ``from_end`` bytes before its end
    inverted (199: in its summary section, as the audit's m_flipend200), its summary CRC
    zeroed if asked."""
    bag = tmp_path / 'flipped'
    shutil.copytree(SAMPLE_DIR / 'hade_box', bag)
    storage = bag / 'hade_box.mcap'
    data = bytearray(storage.read_bytes())
    for where in range(len(data) - from_end, len(data) - from_end + 4):
        data[where] ^= 0xFF
    if zero_crc:
        data[-12:-8] = bytes(4)  # the footer's summary_crc, before the closing magic
    storage.write_bytes(bytes(data))
    return bag, storage


@pytest.mark.parametrize('from_end', [199, 20, 28])
def test_a_corrupt_summary_section_fails_its_crc_check_when_the_bag_opens(tmp_path, from_end):
    """Issue 19: bytes of the summary inverted (199 bytes before the end: a metadata index's
    name) failed as "UnicodeDecodeError: 'utf-8' codec can't decode byte" naming no file;
    20 bytes before the end is the footer's summary_offset_start, which nothing read, 28 its
    summary_start."""
    bag, storage = _summary_flipped(tmp_path, from_end)
    with pytest.raises(BagError) as caught:
        bagio.inspect(bag)
    problem = ('its summary section (the index at its end) fails its CRC check'
               if from_end != 28 else 'its footer points to a summary section at byte ')
    assert str(caught.value).startswith(f'{storage}: {problem}')
    assert str(caught.value).endswith(
        f': the file is corrupt; `legged-terrain bag recover {bag}` reads its messages without '
        'it')
    recovered = bagio.recover(bag, tmp_path / 'recovered')
    assert recovered.message_count == 27001 and recovered.bad_chunks == 0


def test_a_corrupt_summary_section_without_its_crc_is_named_by_every_read_method(tmp_path):
    bag, storage = _summary_flipped(tmp_path, 199, zero_crc=True)
    for method in bagio.READ_METHODS:
        with BagReader(bag) as reader, pytest.raises(BagError) as caught:
            list(reader.messages(method=method))
        assert str(caught.value) == (
            f'{storage}: its summary section (the index at its end) cannot be read '
            '(UnicodeDecodeError): the file is corrupt'), method


def _unindexed_mcap(path, count=5):
    """Write a bare MCAP file of ``count`` ground truths without chunk indexes in its summary."""
    from mcap.writer import CompressionType, IndexType, Writer

    store = bagio.make_typestore()
    definition, digest = bagio.message_definition(store, GT)
    with path.open('wb') as stream:
        writer = Writer(stream, index_types=IndexType.NONE, compression=CompressionType.NONE)
        writer.start(profile='ros2', library='test')
        schema = writer.register_schema(GT, 'ros2msg', definition.encode())
        channel = writer.register_channel('/ground_truth/terrain', 'cdr', schema,
                                          {'topic_type_hash': digest})
        for i in range(count):
            raw = bytes(store.serialize_cdr(_ground_truth(store, sec=3 + i), GT))
            writer.add_message(channel, i, raw, i)
        writer.finish()
    return path


@pytest.mark.parametrize('method', ['auto', 'rosbags'])
def test_an_mcap_without_chunk_indexes_has_its_crcs_checked_too(tmp_path, method):
    """mcap's reader reads such a file from its start without checking the CRCs it was asked
    to check; the reader checks them there too."""
    path = _unindexed_mcap(tmp_path / 'bare.mcap')
    with BagReader(path) as reader:
        assert not reader.can_read_chunks()
        assert len(list(reader.messages(method=method))) == 5
    data = bytearray(path.read_bytes())
    data[data.index(b'sand')] ^= 0x01
    path.write_bytes(bytes(data))
    with BagReader(path) as reader, pytest.raises(BagError) as caught:
        list(reader.messages(method=method))
    assert str(caught.value) == f'{path}: a chunk fails its CRC check: the file is corrupt'
