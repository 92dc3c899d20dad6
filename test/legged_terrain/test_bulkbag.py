"""Offline processing in bulk (legged_terrain.bulkbag) gives what the general path gives.

The general path reads message by message with rosbags and decodes each with rclpy, as the
live graph's subscriptions do; the bulk path reads a chunk at a time and decodes the source
topics column-wise. Both must give the same messages, in the same order, to the same node
callbacks, hence the same output bags: checked on every sample bag, on bags with bad input
(NaN, wrong lengths, stamps out of order, a frame_id that changes), with the chunk indexes not
used, and with corrupt chunks.
"""

from array import array
import math
from pathlib import Path

import pytest

from legged_terrain import bagio, bulkbag
from legged_terrain.cli_process import process

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parents[2]
SAMPLE_BAGS = sorted(p for p in (ROOT / 'bags').iterdir() if (p / 'metadata.yaml').is_file())


def canonical(value):
    """Return a message as nested tuples: fields by name, floats exact (hex), types kept."""
    if hasattr(value, 'get_fields_and_field_types'):
        return tuple((name, canonical(getattr(value, name)))
                     for name in value.get_fields_and_field_types())
    if hasattr(value, '_fields'):  # a light message of bulkbag
        return tuple((name, canonical(getattr(value, name))) for name in value._fields)
    if isinstance(value, float):
        return ('float', value.hex())
    if isinstance(value, (list, tuple, array)):
        return (type(value).__name__,) + tuple(canonical(item) for item in value)
    return (type(value).__name__, value)


def _output(path: Path) -> dict:
    """Return an output bag as {topic: (type, QoS, [(timestamp, canonical message)])}.

    /diagnostics is stamped with wall time (reporting only): its stamps are left out.
    """
    from rclpy.serialization import deserialize_message

    from legged_terrain.conversions.generic import message_class

    out = {}
    with bagio.BagReader(path) as reader:
        topics = reader.topics
        messages = {topic: [] for topic in topics}
        for item in reader.messages():
            message = deserialize_message(item.data, message_class(topics[item.topic].msgtype))
            stamp = item.timestamp_ns
            if item.topic == '/diagnostics':
                message.header.stamp.sec = message.header.stamp.nanosec = stamp = 0
            messages[item.topic].append((stamp, canonical(message)))
        for topic, info in topics.items():
            out[topic] = (info.msgtype, info.qos, messages[topic])
    return out


def _both(bag: Path, tmp_path: Path, **kwargs) -> tuple[dict, dict]:
    """Process ``bag`` by the general path, in bulk message by message, and in batches.

    In batches twice: as merged by default (``BulkMcap.BATCH_BYTES``; a sample bag is one
    batch) and one chunk group per batch (``BATCH_BYTES = 0``), whose boundaries split ticks.
    Return the general and the default batched statistics, after checking that the four output
    bags and their counts are the same.
    """
    general = process(str(bag), str(tmp_path / 'general'), progress=False, bulk=False, **kwargs)
    bulk = process(str(bag), str(tmp_path / 'bulk'), progress=False, batches=False, **kwargs)
    batched = process(str(bag), str(tmp_path / 'batched'), progress=False, **kwargs)
    default_bytes = bulkbag.BulkMcap.BATCH_BYTES
    bulkbag.BulkMcap.BATCH_BYTES = 0
    try:
        grouped = process(str(bag), str(tmp_path / 'grouped'), progress=False, **kwargs)
    finally:
        bulkbag.BulkMcap.BATCH_BYTES = default_bytes
    assert general['path'] == 'general' and bulk['path'] == batched['path'] == 'bulk'
    assert bulk['batch_reason'] == 'not asked' and batched['batch_reason'] == ''
    assert grouped['batch_reason'] == ''
    for key in ('in', 'out', 'copied', 'bag_s', 'drops'):
        assert general[key] == bulk[key] == batched[key] == grouped[key], key
    reference = _output(tmp_path / 'general')
    assert reference == _output(tmp_path / 'bulk')
    assert reference == _output(tmp_path / 'batched')
    assert reference == _output(tmp_path / 'grouped')
    return general, batched


@pytest.mark.slow
@pytest.mark.parametrize('bag', SAMPLE_BAGS, ids=[p.name for p in SAMPLE_BAGS])
def test_bulk_and_general_paths_give_the_same_output_bag(bag, tmp_path):
    _, bulk = _both(bag, tmp_path)
    assert sum(bulk['out'].values()) > 0
    # Nearly every source message went in batches (the rest: ticks split between batches).
    assert bulk['batched_messages'] > 0.95 * bulk['in']
    reader = bulk['bulk']
    # The fast path was taken for every source message: indexes used, layouts fixed.
    assert reader.walked_chunks == 0
    assert reader.general == {}


def _messages_in_bulk(path: Path) -> tuple[list, list, bulkbag.BulkMcap]:
    with bagio.BagReader(path) as reader:
        topics = {t: v for t, v in reader.topics.items() if v.decodable}
        expected = [(m.topic, m.timestamp_ns, m.data) for m in reader.messages(list(topics))]
        needs = {t: bulkbag.TopicNeed(v.msgtype, objects=True, data=True)
                 for t, v in topics.items()}
        bulk = bulkbag.BulkMcap(reader, needs)
        got, light = [], []
        for batch in bulk.batches():
            for topic, stamp, message, data in batch:
                got.append((topic, stamp, data))
                if message is not None:
                    light.append((topics[topic].msgtype, data, message))
    return expected, got, light, bulk


@pytest.mark.parametrize('bag', SAMPLE_BAGS[::4], ids=[p.name for p in SAMPLE_BAGS[::4]])
def test_bulk_reading_gives_the_messages_of_bag_reader_and_rclpy(bag):
    from rclpy.serialization import deserialize_message

    from legged_terrain.conversions.generic import message_class

    expected, got, light, bulk = _messages_in_bulk(bag)
    assert got == expected  # same topics, timestamps, bytes and order
    assert len(light) == sum(1 for topic, _, _ in got if topic != '/ground_truth/terrain')
    for msgtype, data, message in light:
        reference = deserialize_message(data, message_class(msgtype))
        assert canonical(message) == canonical(reference)
    js = next(m for t, _, m in light if t == 'sensor_msgs/msg/JointState')
    assert isinstance(js.position, array) and isinstance(js.name, list)
    with pytest.raises(AttributeError):
        js.header.stamp.sec = 0  # light messages cannot be changed by a callback


def _columns_match_messages(path: Path) -> int:
    """Check every topic's Columns in every batch against its messages; return topics seen."""
    seen = 0
    with bagio.BagReader(path) as reader:
        topics = {t: v for t, v in reader.topics.items() if v.decodable}
        needs = {t: bulkbag.TopicNeed(v.msgtype, objects=False, data=True)
                 for t, v in topics.items()}
        for batch in bulkbag.BulkMcap(reader, needs).batches():
            items = list(batch)
            for topic in set(batch.topics.values()):
                columns = batch.columns(topic)
                mine = [(i, item) for i, item in enumerate(items) if item[0] == topic]
                if topics[topic].msgtype not in bulkbag.LIGHT_TYPES:
                    assert columns is None
                    continue
                if columns is None:   # a layout that varies: the messages say so
                    assert len({len(item[3]) for _, item in mine}) > 1 or len(
                        {item[3][12:20] for _, item in mine}) > 1
                    continue
                seen += 1
                assert columns.position.tolist() == [i for i, _ in mine]
                for k, (_, item) in enumerate(mine):
                    message = reader.deserialize(item[3], topics[topic].msgtype)
                    stamp = message.header.stamp
                    assert columns.stamp_ns[k] == stamp.sec * 1_000_000_000 + stamp.nanosec
                    assert columns.frame_id == message.header.frame_id
                    if hasattr(message, 'wrench'):
                        w = message.wrench
                        expected = [w.force.x, w.force.y, w.force.z, w.torque.x, w.torque.y,
                                    w.torque.z]
                        assert columns.values[0][k].tolist() == expected
                    else:
                        assert list(columns.names) == list(message.name)
                        for values, field in zip(columns.values,
                                                 ('position', 'velocity', 'effort'),
                                                 strict=True):
                            assert values[k].tolist() == list(getattr(message, field))
    return seen


@pytest.mark.parametrize('bag', SAMPLE_BAGS[::4], ids=[p.name for p in SAMPLE_BAGS[::4]])
def test_columns_are_the_decoded_messages(bag):
    assert _columns_match_messages(bag) > 0


def test_columns_of_records_at_irregular_strides(tmp_path):
    """A lost message breaks the stride of a topic's records: the rows are gathered."""
    def change(topic, index, message):
        return None if topic == '/lf/foot_wrench' and index in (10, 11, 500) else message

    bag = tmp_path / 'irregular'
    _rewrite_dropping(ROOT / 'bags' / 'frog_ps1', bag, change)
    assert _columns_match_messages(bag) > 0


def test_bulk_reading_without_the_chunk_indexes_walks_the_records(monkeypatch):
    bag = SAMPLE_BAGS[-1]
    monkeypatch.setattr(bulkbag, '_indexed_records', lambda *a: None)
    expected, got, _, bulk = _messages_in_bulk(bag)
    assert got == expected
    assert bulk.walked_chunks > 0


def test_bulk_reading_of_real_rosbag2_mcap_files(shared_data):
    for path in (shared_data / 'rosbag2-real' / 'mcap' / 'talker',
                 shared_data / 'rosbags-written' / 'test_bag_mcap'):
        expected, got, _, bulk = _messages_in_bulk(path)
        assert got == expected and got
        assert bulk.walked_chunks == 0


def _rewrite(source: Path, target: Path, change) -> None:
    """Copy ``source`` to ``target``, message by message, through ``change(topic, i, msg)``."""
    with bagio.BagReader(source) as reader, bagio.BagWriter(target) as writer:
        store = reader.typestore
        for topic, info in reader.topics.items():
            writer.add_topic(topic, info.msgtype, info.qos)
        counts: dict[str, int] = {}
        for item in reader.messages(decode=True):
            index = counts[item.topic] = counts.get(item.topic, -1) + 1
            message = change(item.topic, index, item.decoded)
            writer.write(item.topic, item.timestamp_ns,
                         bytes(store.serialize_cdr(message, item.msgtype)))


def test_bad_input_gives_the_same_output_and_drops_in_both_paths(tmp_path):
    import numpy as np

    def change(topic, index, message):
        if topic == '/hade/foot_wrench':
            if index % 97 == 5:
                message.wrench.force.z = math.nan
            if index == 1200:
                message.header.frame_id = 'another_frame'  # a layout that is not fixed
            if index in (2000, 2001):  # a stamp that goes back
                stamp = message.header.stamp
                ns = stamp.sec * 1_000_000_000 + stamp.nanosec - 3_000_000
                stamp.sec, stamp.nanosec = divmod(ns, 1_000_000_000)
        if topic == '/joint_states' and index % 500 == 7:
            message.position = np.asarray(message.position[:3])  # wrong length
        if topic == '/joint_states' and index == 3000:
            message.position = np.asarray([math.nan] * len(message.name))
        return message

    bag = tmp_path / 'bad'
    _rewrite(ROOT / 'bags' / 'hade_box', bag, change)
    general, bulk = _both(bag, tmp_path)
    assert general['out']['/hade/impedance'] > 0
    # Counted drops, the same in both paths (compared in _both).
    drops = bulk['drops']
    assert drops['hade_contact_detector']['non_finite'] > 0
    assert drops['hade_contact_detector']['stamp_backwards'] > 0
    assert drops['hade_impedance_estimator']['bad_array_length'] > 0
    assert drops['hade_impedance_estimator']['non_finite'] > 0


def _rewrite_dropping(source: Path, target: Path, change) -> None:
    """As :func:`_rewrite`, leaving out the messages for which ``change`` returns None."""
    with bagio.BagReader(source) as reader, bagio.BagWriter(target) as writer:
        store = reader.typestore
        for topic, info in reader.topics.items():
            writer.add_topic(topic, info.msgtype, info.qos)
        counts: dict[str, int] = {}
        for item in reader.messages(decode=True):
            index = counts[item.topic] = counts.get(item.topic, -1) + 1
            message = change(item.topic, index, item.decoded)
            if message is not None:
                writer.write(item.topic, item.timestamp_ns,
                             bytes(store.serialize_cdr(message, item.msgtype)))


def test_bad_frog_input_gives_the_same_output_in_batches_and_one_by_one(tmp_path):
    """FROG-I: NaN, wrong lengths, a lost message, a stamp back; every path the same."""
    import numpy as np

    def change(topic, index, message):
        if topic == '/rf/foot_wrench' and index % 211 == 3:
            message.wrench.force.z = math.nan
        if topic == '/lh/foot_wrench' and index in (700, 2900):
            return None                        # a lost message: that tick never completes
        if topic == '/joint_commands' and index == 1500:
            message.position = np.asarray(message.position[:5])   # wrong length
        if topic == '/joint_states' and index == 2500:
            stamp = message.header.stamp           # a stamp that goes back 10 ms
            ns = stamp.sec * 1_000_000_000 + stamp.nanosec - 10_000_000
            stamp.sec, stamp.nanosec = divmod(ns, 1_000_000_000)
        return message

    bag = tmp_path / 'bad_frog'
    _rewrite_dropping(ROOT / 'bags' / 'frog_ps2', bag, change)
    general, batched = _both(bag, tmp_path)
    assert general['out']['/step_features'] > 0
    assert batched['batched_messages'] > 0   # the plain groups still went in batches
    drops = batched['drops']['frog_feature_extractor']
    assert drops['invalid_sample'] > 0 and drops['incomplete_sample'] > 0


@pytest.mark.parametrize('bad', ['nan', 'frame_id'])
def test_a_batch_that_cannot_go_at_once_goes_a_group_at_a_time(tmp_path, monkeypatch, bad):
    """One bad force message in the third chunk of a bag that is one batch: a NaN (the plans
    refuse it) or another frame_id (no fixed layout: no columns). That batch is tried again
    group by group, and every other group still goes in batches, as with one group a batch."""
    def change(topic, index, message):
        if topic == '/hade/foot_wrench' and index == 7000:
            if bad == 'nan':
                message.wrench.force.z = math.nan
            else:
                message.header.frame_id = 'another_frame'
        return message

    bag = tmp_path / 'one_bad'
    _rewrite(ROOT / 'bags' / 'hade_box', bag, change)
    with bagio.BagReader(bag) as reader:
        assert len(reader._storages[0].chunks) >= 4
    general, merged = _both(bag, tmp_path)   # the same output bags every way
    if bad == 'nan':
        assert merged['drops']['hade_contact_detector']['non_finite'] == 1
    monkeypatch.setattr(bulkbag.BulkMcap, 'BATCH_BYTES', 0)
    grouped = process(str(bag), str(tmp_path / 'by_group'), progress=False)
    assert merged['batched_messages'] == grouped['batched_messages']
    # The chunk with the bad message went message by message; the other three in batches.
    assert 0.6 * merged['in'] < merged['batched_messages'] < 0.8 * merged['in']


def test_a_graph_that_cannot_take_batches_gives_the_same_output(tmp_path):
    """Touchdowns from the contact topic: the extractor subscribes to a derived topic."""
    overrides = {'feature_extractor': {'touchdown_source': 'contact'}}
    bag = ROOT / 'bags' / 'frog_ps2'
    one_by_one = process(str(bag), str(tmp_path / 'one'), progress=False, batches=False,
                         overrides=overrides)
    default = process(str(bag), str(tmp_path / 'default'), progress=False,
                      overrides=overrides)
    assert 'derived topics' in default['batch_reason']
    assert default['batched_messages'] == 0
    assert one_by_one['out'] == default['out']
    assert _output(tmp_path / 'one') == _output(tmp_path / 'default')
    with pytest.raises(ValueError, match='in batches'):
        process(str(bag), str(tmp_path / 'forced'), progress=False, batches=True,
                overrides=overrides)
    # The reading thread, started during the set-up, stopped with the refusal.
    import threading
    assert not any(t.name.startswith('bulkbag-reader') for t in threading.enumerate())


def test_a_source_topic_taken_message_by_message_turns_batches_off(tmp_path):
    """The gait adapter on the joint_states clock takes a source topic one message at a time."""
    overrides = {'gait_adapter': {'joint_states_clock': True}}
    bag = ROOT / 'bags' / 'hade_box'
    default = process(str(bag), str(tmp_path / 'default'), progress=False, overrides=overrides)
    assert 'message by message' in default['batch_reason']
    assert default['batched_messages'] == 0
    reference = process(str(bag), str(tmp_path / 'one'), progress=False, batches=False,
                        overrides=overrides)
    assert reference['out'] == default['out']
    assert _output(tmp_path / 'one') == _output(tmp_path / 'default')


def _copy_bag(tmp_path: Path, name: str, change) -> Path:
    """Copy hade_box to ``tmp_path/name`` with ``change(bytearray, first chunk)`` applied."""
    source = ROOT / 'bags' / 'hade_box'
    bag = tmp_path / name
    bag.mkdir()
    (bag / 'metadata.yaml').write_bytes((source / 'metadata.yaml').read_bytes())
    data = bytearray((source / 'hade_box.mcap').read_bytes())
    with bagio.BagReader(source) as reader:
        change(data, reader._storages[0].chunks[0])
    (bag / 'hade_box.mcap').write_bytes(bytes(data))
    return bag


def _corrupt(tmp_path: Path, name: str, offsets) -> Path:
    def change(data, _):
        for offset in offsets:
            data[offset] ^= 0x5A

    return _copy_bag(tmp_path, name, change)


def _outcome(bag: Path, out: Path, mode) -> tuple:
    try:
        stats = process(str(bag), str(out), progress=False, bulk=mode)
    except bagio.BagError as error:
        return 'error', str(error)
    return 'done', stats['in'], stats['out'], _output(out)


def test_corrupt_chunk_is_a_clear_error_in_both_paths(tmp_path):
    # The first chunk's compressed data starts at 43 + 9 + 40 + len('zstd') = 96: a broken
    # zstd frame header cannot be decompressed.
    bag = _corrupt(tmp_path, 'corrupt', range(96, 100))
    outcomes = [_outcome(bag, tmp_path / f'out_{mode}', mode) for mode in (False, None)]
    assert outcomes[0][0] == 'error' and 'cannot read bag' in outcomes[0][1]
    assert outcomes[0] == outcomes[1]


def test_garbled_chunk_gives_the_same_outcome_in_both_paths(tmp_path):
    # Garbled compressed bytes inside a chunk (no CRC in these bags): whatever rosbags makes of
    # them, an error or garbled messages, the bulk path makes the same.
    bag = _corrupt(tmp_path, 'garbled', range(2000, 2400))
    outcomes = [_outcome(bag, tmp_path / f'out_{mode}', mode) for mode in (False, None)]
    assert outcomes[0] == outcomes[1]


def test_sqlite3_bag_takes_the_general_path(tmp_path):
    bag = tmp_path / 'sqlite'
    source = ROOT / 'bags' / 'hade_box'
    with bagio.BagReader(source) as reader, bagio.BagWriter(bag, storage='sqlite3') as writer:
        for topic, info in reader.topics.items():
            writer.add_topic(topic, info.msgtype, info.qos)
        for item in reader.messages():
            writer.write(item.topic, item.timestamp_ns, item.data)
    stats = process(str(bag), str(tmp_path / 'out'), progress=False)
    assert stats['path'] == 'general' and 'MCAP' in stats['path_reason']
    with pytest.raises(bagio.BagError, match='in bulk'):
        process(str(bag), str(tmp_path / 'out2'), progress=False, bulk=True)
    reference = process(str(source), str(tmp_path / 'ref'), progress=False)
    assert reference['out'] == stats['out']
    assert _output(tmp_path / 'out') == _output(tmp_path / 'ref')


def test_bulk_reading_merges_chunks_that_overlap_in_time(tmp_path):
    """Chunks whose times overlap (a bag written out of time order) merge as rosbags does."""
    store = bagio.make_typestore()
    types = store.types
    path = tmp_path / 'overlap'
    with bagio.BagWriter(path, typestore=store) as writer:
        writer.add_topic('/a/foot_wrench', 'geometry_msgs/msg/WrenchStamped')
        writer.add_topic('/b/foot_wrench', 'geometry_msgs/msg/WrenchStamped')
        for index in range(40_000):  # about 3 MB: several chunks, each spanning most times
            stamp = (index * 7919) % 5000 * 1000  # times revisited, equal stamps in chunks
            message = types['geometry_msgs/msg/WrenchStamped'](
                header=types['std_msgs/msg/Header'](
                    stamp=types['builtin_interfaces/msg/Time'](sec=0, nanosec=stamp),
                    frame_id='f'),
                wrench=types['geometry_msgs/msg/Wrench'](
                    force=types['geometry_msgs/msg/Vector3'](x=0.0, y=0.0, z=float(index)),
                    torque=types['geometry_msgs/msg/Vector3'](x=0.0, y=0.0, z=0.0)))
            writer.write('/a/foot_wrench' if index % 3 else '/b/foot_wrench', stamp,
                         bytes(store.serialize_cdr(message, 'geometry_msgs/msg/WrenchStamped')))
    expected, got, light, _ = _messages_in_bulk(path)
    assert got == expected and len(light) == 40_000
    with bagio.BagReader(path) as reader:
        chunks = reader._storages[0].chunks
        assert len(chunks) > 1
        assert chunks[1].message_start_time < chunks[0].message_end_time  # they overlap


def test_a_recorders_chunks_are_separate_groups_merged_into_batches(monkeypatch):
    """Chunks that only share the stamp of the tick they split are separate groups (memory),
    merged into batches up to BATCH_BYTES: the same messages however they are merged."""
    with bagio.BagReader(ROOT / 'bags' / 'hade_box') as reader:
        needs = {t: bulkbag.TopicNeed(v.msgtype, True, True) for t, v in reader.topics.items()}
        chunks = reader._storages[0].chunks
        size = chunks[0].uncompressed_size + chunks[1].uncompressed_size
        contents = {}
        for limit in (0, size, bulkbag.BulkMcap.BATCH_BYTES):
            monkeypatch.setattr(bulkbag.BulkMcap, 'BATCH_BYTES', limit)
            batches = list(bulkbag.BulkMcap(reader, needs).batches())
            assert [b.last for b in batches] == [False] * (len(batches) - 1) + [True]
            contents[limit] = [len(b) for b in batches], [item[:2] + item[3:] for b in batches
                                                          for item in b]
        assert len(contents[0][0]) == len(chunks) > 2  # one batch per chunk
        # Up to two chunks a batch (the second fits in the limit, a third does not).
        assert len(contents[size][0]) == (len(chunks) + 1) // 2
        assert contents[size][0][0] == sum(contents[0][0][:2])
        assert len(contents[bulkbag.BulkMcap.BATCH_BYTES][0]) == 1  # the whole bag
        assert contents[0][1] == contents[size][1] == contents[bulkbag.BulkMcap.BATCH_BYTES][1]


@pytest.mark.parametrize('ahead', [0, 1_500_000])
def test_reading_ahead_by_less_gives_the_same_messages(monkeypatch, ahead):
    """Read ahead by one group only (0) or by a little more than one chunk: the same."""
    monkeypatch.setattr(bulkbag.BulkMcap, 'READ_AHEAD_BYTES', ahead)
    expected, got, _, _ = _messages_in_bulk(ROOT / 'bags' / 'frog_ps4')
    assert got == expected and got


def test_a_chunk_whose_checksum_fails_is_the_same_error_in_both_paths(tmp_path):
    """zstd chunks with a CRC (as BagWriter writes them): one flipped CRC bit is refused."""
    source = ROOT / 'bags' / 'hade_box'
    bag = tmp_path / 'crc'
    with bagio.BagReader(source) as reader, bagio.BagWriter(bag, compress=True) as writer:
        for topic, info in reader.topics.items():
            writer.add_topic(topic, info.msgtype, info.qos)
        for item in reader.messages():
            writer.write(item.topic, item.timestamp_ns, item.data)
    intact = _outcome(bag, tmp_path / 'intact', None)
    assert intact[0] == 'done'
    with bagio.BagReader(bag) as reader:
        chunk = reader._storages[0].chunks[0]
        path = reader._storages[0].path
    data = bytearray(path.read_bytes())
    crc_at = chunk.chunk_start_offset + 9 + 24   # the chunk's uncompressed CRC
    assert data[crc_at:crc_at + 4] != bytes(4)
    data[crc_at] ^= 0x01
    path.write_bytes(bytes(data))
    outcomes = [_outcome(bag, tmp_path / f'out_{mode}', mode) for mode in (False, None)]
    assert outcomes[0][0] == 'error' and 'checksum' in outcomes[0][1].lower()
    assert outcomes[0] == outcomes[1]


@pytest.mark.parametrize('name', ['hade_rigid', 'frog_ps3'])
def test_a_source_restarted_within_the_bag_gives_the_same_output_in_batches(tmp_path, name):
    """The bag's data twice, the second time with its header stamps starting again (a looped
    replay recorded): the nodes see a restart; a batch holding it goes message by message."""
    source = ROOT / 'bags' / name
    bag = tmp_path / 'restarted'
    with bagio.BagReader(source) as reader, bagio.BagWriter(bag) as writer:
        for topic, info in reader.topics.items():
            writer.add_topic(topic, info.msgtype, info.qos)
        items = list(reader.messages())
        shift = items[-1].timestamp_ns - items[0].timestamp_ns + 1_000_000_000
        for copy in (0, 1):
            for item in items:
                if copy and item.topic == '/ground_truth/terrain':
                    continue
                # Bag time goes on; the header stamps inside the messages start again.
                writer.write(item.topic, item.timestamp_ns + copy * shift, item.data)
    general, batched = _both(bag, tmp_path)
    assert batched['batched_messages'] > 0
    # The second run is processed as the first: twice the contacts of the bag alone.
    once = process(str(source), str(tmp_path / 'once'), progress=False)['out']
    contacts = [topic for topic in once if topic.endswith('/contact')]
    assert contacts and all(general['out'][t] == 2 * once[t] for t in contacts)


def _first_index_entry(data: bytearray, chunk) -> int:
    """Return the file offset of the first entry (log time, offset) of the chunk's first
    message index record."""
    at = chunk.chunk_start_offset + chunk.chunk_length
    assert data[at] == 0x07  # a message index record
    return at + 9 + 2 + 4    # opcode and length, channel id, entries' byte length


@pytest.mark.parametrize('field', ['log_time', 'offset', 'channel'])
def test_a_message_index_that_disagrees_with_its_records_is_walked(tmp_path, field):
    """An index entry with a wrong log time, a wrong offset, or a record of another channel:
    the chunk is walked record by record, and the messages are those rosbags reads."""
    import struct

    def change(data, chunk):
        entry = _first_index_entry(data, chunk)
        if field == 'log_time':
            data[entry] ^= 0x01
        elif field == 'offset':
            (offset,) = struct.unpack_from('<Q', data, entry + 8)
            struct.pack_into('<Q', data, entry + 8, offset + 1)
        else:
            channel_at = chunk.chunk_start_offset + chunk.chunk_length + 9
            (channel,) = struct.unpack_from('<H', data, channel_at)
            struct.pack_into('<H', data, channel_at, channel + 100)

    bag = _copy_bag(tmp_path, field, change)
    expected, got, _, bulk = _messages_in_bulk(bag)
    assert got == expected and got
    assert bulk.walked_chunks == 1


def test_a_byte_that_differs_in_a_constant_field_is_not_a_fixed_layout(tmp_path):
    """Joint names of the same length but one letter apart in one message: the topic's batch
    is not decoded column-wise (the layout is not fixed) and reads as rosbags reads it."""
    def change(topic, index, message):
        if topic == '/joint_states' and index == 700:
            message.name = [message.name[0][:-1] + '#'] + list(message.name[1:])
        return message

    bag = tmp_path / 'renamed'
    _rewrite(ROOT / 'bags' / 'hade_box', bag, change)
    expected, got, light, bulk = _messages_in_bulk(bag)
    assert got == expected
    with bagio.BagReader(bag) as reader:
        needs = {t: bulkbag.TopicNeed(v.msgtype, objects=False, data=True)
                 for t, v in reader.topics.items()}
        batches = list(bulkbag.BulkMcap(reader, needs).batches())
    assert batches[0].columns('/joint_states') is None
    assert all(b.columns('/joint_states') is not None for b in batches[1:])
    assert all(b.columns('/hade/foot_wrench') is not None for b in batches)
    # The first batch's joint states, and only they, were left to the general decoder.
    first = sum(1 for topic, *_ in batches[0] if topic == '/joint_states')
    assert bulk.general['/joint_states'] == first > 700


def test_a_read_past_the_end_of_the_file_is_rosbags_error(tmp_path):
    import os

    from rosbags.rosbag2 import storage_mcap

    path = tmp_path / 'short'
    path.write_bytes(bytes(range(10)))
    descriptor = os.open(path, os.O_RDONLY)
    try:
        assert bulkbag._read_at(descriptor, 2, 8) == bytes(range(2, 10))
        with pytest.raises(storage_mcap.ReaderError, match='expected 8 bytes, got 5'):
            bulkbag._read_at(descriptor, 5, 8)
    finally:
        os.close(descriptor)


def test_chunks_read_at_once_or_one_by_one_give_the_same_records(tmp_path):
    """Adjacent chunks are read in one go, others (and a file that ends early) chunk by chunk:
    the same records, and rosbags' error for the truncated file."""
    import os

    from rosbags.rosbag2 import storage_mcap
    import zstandard

    source = ROOT / 'bags' / 'hade_box' / 'hade_box.mcap'
    with bagio.BagReader(ROOT / 'bags' / 'hade_box') as reader:
        chunks = sorted(reader._storages[0].chunks, key=lambda c: c.chunk_start_offset)
    decompressor = zstandard.ZstdDecompressor()
    descriptor = os.open(source, os.O_RDONLY)
    try:
        def one_by_one(chunk):
            return bulkbag._chunk_data(lambda o, n: bulkbag._read_at(descriptor, o, n), chunk,
                                       decompressor)

        expected = [one_by_one(chunk) for chunk in chunks]
        for part in (chunks[:2], [chunks[0], chunks[2]], chunks):
            read = bulkbag._region_reader(descriptor, part)
            got = [bulkbag._chunk_data(read, chunk, decompressor) for chunk in part]
            assert got == [expected[chunks.index(chunk)] for chunk in part]
        # One read for the adjacent chunks (views of it), separate reads otherwise.
        assert isinstance(bulkbag._region_reader(descriptor, chunks[:2])(chunks[0]
                          .chunk_start_offset, 4), memoryview)
        assert isinstance(bulkbag._region_reader(descriptor, [chunks[0], chunks[2]])(
            chunks[0].chunk_start_offset, 4), bytes)
    finally:
        os.close(descriptor)
    short = tmp_path / 'short.mcap'
    short.write_bytes(source.read_bytes()[:chunks[1].chunk_start_offset + 100])
    descriptor = os.open(short, os.O_RDONLY)
    try:
        read = bulkbag._region_reader(descriptor, chunks[:2])
        assert bulkbag._chunk_data(read, chunks[0], decompressor) == expected[0]
        with pytest.raises(storage_mcap.ReaderError, match='Truncated record at offset'):
            bulkbag._chunk_data(read, chunks[1], decompressor)
    finally:
        os.close(descriptor)


def test_stopping_before_the_end_stops_the_reading_thread():
    import threading

    with bagio.BagReader(ROOT / 'bags' / 'frog_ps2') as reader:
        needs = {t: bulkbag.TopicNeed(v.msgtype, True, True) for t, v in reader.topics.items()}
        batches = bulkbag.BulkMcap(reader, needs).batches()
        first = next(batches)
        assert len(first) > 0
        assert any(t.name.startswith('bulkbag-reader') for t in threading.enumerate())
        batches.close()
    assert not any(t.name.startswith('bulkbag-reader') for t in threading.enumerate())


def test_reading_started_early_gives_the_same_batches_and_close_stops_it(monkeypatch):
    """``start()`` before the first batch: the thread reads meanwhile, the batches (one per
    chunk) are the same; ``close()`` without reading stops the thread."""
    import threading

    monkeypatch.setattr(bulkbag.BulkMcap, 'BATCH_BYTES', 0)

    def reading() -> bool:
        return any(t.name.startswith('bulkbag-reader') for t in threading.enumerate())

    with bagio.BagReader(ROOT / 'bags' / 'hade_rocks') as reader:
        needs = {t: bulkbag.TopicNeed(v.msgtype, False, True) for t, v in reader.topics.items()}

        def contents(bulk) -> list:
            return [(b.last, list(b)) for b in bulk.batches()]

        expected = contents(bulkbag.BulkMcap(reader, needs))
        started = bulkbag.BulkMcap(reader, needs)
        started.start()
        assert reading()
        started.start()  # a second call starts nothing more
        assert contents(started) == expected and len(expected) > 1
        assert not reading()
        unread = bulkbag.BulkMcap(reader, needs)
        unread.start()
        unread.close()
        assert not reading()
        unread.close()  # idempotent


def test_reading_ahead_before_the_needs_is_kept_only_for_the_same_chunks():
    """``prefetch`` of every topic: a BulkMcap wanting the same chunks goes on with it; one
    wanting fewer (the ground truth, in the first chunk only) stops it and reads its own."""
    import threading

    with bagio.BagReader(ROOT / 'bags' / 'hade_box') as reader:
        every = {t: bulkbag.TopicNeed(v.msgtype, False, True) for t, v in reader.topics.items()}
        expected = [list(b) for b in bulkbag.BulkMcap(reader, every).batches()]
        early = bulkbag.prefetch(reader, list(every))
        kept = bulkbag.BulkMcap(reader, every, ahead=early)
        assert kept._ahead is early
        assert [list(b) for b in kept.batches()] == expected
        truth = {'/ground_truth/terrain': every['/ground_truth/terrain']}
        early = bulkbag.prefetch(reader, list(every))
        fewer = bulkbag.BulkMcap(reader, truth, ahead=early)
        assert fewer._ahead is None and early.pool._shutdown
        got = [item for b in fewer.batches() for item in b]
        assert got == [item for b in expected for item in b
                       if item[0] == '/ground_truth/terrain'] and got
    assert not any(t.name.startswith('bulkbag-reader') for t in threading.enumerate())


def _batch_contents(bulk) -> list:
    """Every batch's messages, group starts and columns of its fixed-layout topics."""
    contents = []
    for batch in bulk.batches():
        columns = {}
        for topic in sorted(set(batch.topics.values())):
            found = batch.columns(topic)
            columns[topic] = None if found is None else (
                found.position.tolist(), found.stamp_ns.tolist(), found.frame_id, found.names,
                [values.tolist() for values in found.values])
        contents.append((batch.last, batch.group_starts, list(batch), columns))
    return contents


@pytest.mark.parametrize('batch_bytes', [bulkbag.BulkMcap.BATCH_BYTES, 0])
def test_reading_started_when_the_storage_opens_leaves_out_the_topics_not_asked_for(
        monkeypatch, batch_bytes):
    """``prefetch`` of every topic from ``BagReader.open``'s ``storage_opened``, before the
    topics are known: a BulkMcap asking for fewer topics in the same chunks goes on with it,
    and its batches (messages, groups, columns) are those it reads on its own."""
    monkeypatch.setattr(bulkbag.BulkMcap, 'BATCH_BYTES', batch_bytes)
    early = []
    reader = bagio.BagReader(ROOT / 'bags' / 'hade_box')

    def storage_opened(opened):
        assert opened is reader and not opened._topics   # the definitions not parsed yet
        early.append(bulkbag.prefetch(opened))

    reader.open(storage_opened=storage_opened)
    with reader:
        needs = {t: bulkbag.TopicNeed(v.msgtype, True, False) for t, v in reader.topics.items()
                 if t in ('/hade/foot_wrench', '/joint_states')}   # not the joint commands
        expected = _batch_contents(bulkbag.BulkMcap(reader, needs))
        kept = bulkbag.BulkMcap(reader, needs, ahead=early[0])
        assert kept._ahead is early[0] and len(early[0].msgtypes) == 4
        got = _batch_contents(kept)
    assert got == expected
    assert all(columns['/joint_states'] and columns['/hade/foot_wrench']
               for *_, columns in got)
    assert (len(got) > 1) == (batch_bytes == 0)


def test_reading_ahead_of_other_topics_is_stopped():
    """A BulkMcap asking for a topic that the early reading does not locate, in the same
    chunks, stops it and reads its own."""
    import threading

    with bagio.BagReader(ROOT / 'bags' / 'hade_box') as reader:
        every = {t: bulkbag.TopicNeed(v.msgtype, False, True) for t, v in reader.topics.items()
                 if t != '/ground_truth/terrain'}
        expected = [list(b) for b in bulkbag.BulkMcap(reader, every).batches()]
        early = bulkbag.prefetch(reader, ['/hade/foot_wrench', '/joint_states'])
        other = bulkbag.BulkMcap(reader, every, ahead=early)
        assert other._ahead is None and early.pool._shutdown
        assert [list(b) for b in other.batches()] == expected
    assert not any(t.name.startswith('bulkbag-reader') for t in threading.enumerate())


def test_fixed_rows_outside_the_buffer_are_no_fixed_layout():
    """Record positions past the buffer's end (never from a checked chunk) are refused before
    the compare kernel, which does not check bounds, reads them."""
    import numpy as np

    with bagio.BagReader(ROOT / 'bags' / 'hade_box') as reader:
        needs = {t: bulkbag.TopicNeed(v.msgtype, False, True) for t, v in reader.topics.items()}
        batch = next(bulkbag.BulkMcap(reader, needs).batches())
    cid = next(c for c, t in batch.topics.items() if t == '/hade/foot_wrench')
    source = batch.sources[cid]
    lengths = source.ends - source.starts
    msgtype = 'geometry_msgs/msg/WrenchStamped'
    assert bulkbag._fixed_rows(msgtype, source.buffer, source.starts, lengths) is not None
    past = source.starts.copy()
    past[-1] = len(source.buffer) - int(lengths[-1]) + 1     # one byte past the end
    assert bulkbag._fixed_rows(msgtype, source.buffer, past, lengths) is None
    before = source.starts.copy()
    before[1] = -1
    assert bulkbag._fixed_rows(msgtype, source.buffer, before, lengths) is None
    assert np.array_equal(past[:-1], source.starts[:-1])
