"""BagWriter's MCAP bags (mcap's Writer, pyyaml) read back as rosbags' Writer's.

The reference is rosbags' ``Writer`` (version 9) called as BagWriter called it before it wrote
MCAP with the mcap package: the same calls on both, then every reader compared on the two bags:
rosbags' reader (through ``BagReader`` and directly: connections, definitions, hashes, QoS,
counts, messages and timestamps), the mcap package's reader (schemas, channels and their QoS,
statistics, every message's times and bytes, the 'rosbag2' metadata record) and its ROS 2
decoder (mcap_ros2_support), and metadata.yaml parsed as YAML by ruamel.yaml (what rosbags
reads it with) and pyyaml. The files are not byte-identical (other library header, CRCs, YAML
layout, the type hash in the channel metadata as ros2 bag writes it).
"""

import random
import sqlite3

import pytest
from rosbags.rosbag2 import CompressionFormat, CompressionMode, Reader, Writer
from ruamel.yaml import YAML
import yaml

from legged_terrain.bag import bagio
from legged_terrain.bag.bagio import BagError, BagReader, BagWriter

GT = 'legged_terrain_msgs/msg/TerrainGroundTruth'
TYPES = [GT, 'legged_terrain_msgs/msg/ContactState', 'legged_terrain_msgs/msg/ImpedanceEstimate',
         'diagnostic_msgs/msg/DiagnosticArray', 'sensor_msgs/msg/JointState',
         'geometry_msgs/msg/WrenchStamped', 'std_msgs/msg/String']
QOS = [(), (bagio.make_qos(transient_local=True, depth=1),),
       (bagio.make_qos(reliable=False, depth=5),),
       (bagio.make_qos(keep_all=True, depth=0), bagio.make_qos(depth=200))]


class RosbagsWriter:
    """BagWriter as it was: rosbags' Writer for every storage."""

    def __init__(self, path, storage='mcap', typestore=None, compress=False):
        self.typestore = typestore if typestore is not None else bagio.make_typestore()
        self._writer = Writer(path, version=9, storage_plugin=bagio.STORAGES[storage])
        if compress:
            mode = CompressionMode.STORAGE if storage == 'mcap' else CompressionMode.MESSAGE
            self._writer.set_compression(mode, CompressionFormat.ZSTD)
        self._connections = {}

    def open(self):
        self._writer.open()

    def has_topic(self, topic):
        return topic in self._connections

    def add_topic(self, topic, msgtype, qos=()):
        self._connections[topic] = self._writer.add_connection(
            topic, msgtype, typestore=self.typestore, offered_qos_profiles=list(qos))

    def write(self, topic, timestamp_ns, data):
        self._writer.write(self._connections[topic], int(timestamp_ns), data)

    def close(self):
        self._writer.close()


def _play(writer, calls):
    writer.open()
    for call in calls:
        if call[0] == 'add':
            writer.add_topic(*call[1:])
        else:
            writer.write(*call[1:])
    writer.close()


def _both(tmp_path, calls, name='bag', **options):
    """Write ``calls`` with both writers; return the two bag directories."""
    store = bagio.make_typestore()
    ours, theirs = tmp_path / 'ours' / name, tmp_path / 'rosbags' / name
    ours.parent.mkdir(parents=True, exist_ok=True)
    theirs.parent.mkdir(parents=True, exist_ok=True)
    _play(BagWriter(ours, typestore=store, **options), calls)
    _play(RosbagsWriter(theirs, typestore=store, **options), calls)
    return ours, theirs


# ---------------------------------------------------------------- what each reader sees


def _ruamel_load(text):
    return YAML(typ='safe').load(text)


def _metadata(path):
    """Return metadata.yaml's data, checking that ruamel.yaml and pyyaml read the same."""
    text = (path / 'metadata.yaml').read_text(encoding='utf8')
    data = _ruamel_load(text)
    assert yaml.safe_load(text) == data
    return data


def _rosbags_view(path):
    """Return what rosbags' reader and BagReader get from the bag at ``path``."""
    with Reader(path) as reader:
        connections = [(c.id, c.topic, c.msgtype, c.msgdef, c.digest, c.msgcount, c.ext)
                       for c in reader.connections]
        messages = [(c.topic, stamp, bytes(data)) for c, stamp, data in reader.messages()]
        summary = (reader.message_count, reader.start_time, reader.end_time, reader.duration,
                   reader.compression_mode, reader.compression_format)
    with BagReader(path) as reader:
        info = reader.info()
        info = (info.storage, info.message_count, info.start_ns, info.end_ns, info.topics)
        ours = [(m.topic, m.msgtype, m.timestamp_ns, m.data) for m in reader.messages()]
    return {'connections': connections, 'messages': messages, 'summary': summary,
            'bagreader': (info, ours)}


def _mcap_view(path, decode=False):
    """Return what the mcap package's reader (and ROS 2 decoder) gets from the storage file."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    with (path / f'{path.name}.mcap').open('rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        summary = reader.get_summary()
        schemas = {s.id: (s.name, s.encoding, s.data) for s in summary.schemas.values()}
        channels = {c.id: (c.topic, c.message_encoding, schemas[c.schema_id][0],
                           yaml.safe_load(c.metadata['offered_qos_profiles']))
                    for c in summary.channels.values()}
        hashes = {c.topic: c.metadata.get('topic_type_hash') for c in summary.channels.values()}
        stats = summary.statistics
        counts = {k: v for k, v in stats.channel_message_counts.items() if v}  # rosbags: 0s
        times = (stats.message_start_time, stats.message_end_time) if stats.message_count \
            else None
        records = {m.name: {k: yaml.safe_load(v) for k, v in m.metadata.items()}
                   for m in reader.iter_metadata()}
        if decode:
            messages = [(c.topic, m.log_time, m.publish_time, m.sequence, m.data, repr(d))
                        for _, c, m, d in reader.iter_decoded_messages()]
        else:
            messages = [(c.topic, m.log_time, m.publish_time, m.sequence, m.data)
                        for _, c, m in reader.iter_messages()]
        chunks = [(i.compression, i.message_start_time, i.message_end_time,
                   sorted(i.message_index_offsets)) for i in summary.chunk_indexes]
    return {'profile': header.profile, 'schemas': schemas, 'channels': channels,
            'statistics': (stats.message_count, stats.schema_count, stats.channel_count,
                           counts, times),
            'records': records, 'messages': messages, 'chunks': chunks, 'hashes': hashes}


def _assert_equivalent(ours, theirs, decode=False):
    """Assert that every reader gets the same from our bag as from rosbags'; return ours."""
    assert sorted(p.name for p in ours.iterdir()) == sorted(p.name for p in theirs.iterdir())
    meta = _metadata(ours)
    assert meta == _metadata(theirs)
    assert _rosbags_view(ours) == _rosbags_view(theirs)
    mine, reference = _mcap_view(ours, decode), _mcap_view(theirs, decode)
    # ros2 bag writes the type hash into the channel metadata (rosbags does not): ours has it.
    info = meta['rosbag2_bagfile_information']
    expected = {t['topic_metadata']['name']: t['topic_metadata']['type_description_hash']
                for t in info['topics_with_message_count']}
    assert mine.pop('hashes') == expected
    reference.pop('hashes')
    # The 'rosbag2' record ros2 bag reads back: the bag's information, as rosbags writes it.
    assert mine['records'] == reference['records'] == {
        'rosbag2': {'serialized_metadata': info}}
    # The same chunks; rosbags also writes a last chunk of schemas and channels alone, whose
    # records are in the summary of both.
    assert mine.pop('chunks') == [c for c in reference.pop('chunks') if c[3]]
    assert mine == reference
    return mine


def _random_calls(rng, topics=8, messages=400, size=(0, 300), top=2**64):
    """Topics of random types and QoS, some added between messages; random stamps < top."""
    calls, added = [], []
    for index in range(topics):
        topic = rng.choice(['/hade/impedance', '/rf/contact', '/a/b_c', '/diagnostics',
                            '/x.y-z', '/ground_truth/terrain']) + f'_{index}'
        calls.append(('add', topic, rng.choice(TYPES), rng.choice(QOS)))
        added.append(topic)
    for _ in range(messages):
        if not added or rng.random() < 0.02:
            topic = f'/late_{len(added)}'
            calls.append(('add', topic, rng.choice(TYPES), rng.choice(QOS)))
            added.append(topic)
        stamp = rng.choice([0, 1, 2**40, 1_797_210_707_867_902_493, 2**63 - 2,
                            rng.randrange(0, 10**10), rng.randrange(0, top)])
        data = rng.randbytes(rng.randrange(*size))
        calls.append(('write', rng.choice(added), stamp, data))
    return calls


@pytest.mark.parametrize('seed', range(12))
def test_random_bags_read_back_as_rosbags_bags(tmp_path, seed):
    rng = random.Random(seed)
    calls = _random_calls(rng, topics=rng.randrange(0, 12), messages=rng.randrange(0, 500))
    _assert_equivalent(*_both(tmp_path, calls))


@pytest.mark.parametrize('compress', [False, True])
def test_bags_of_several_chunks_read_back_as_rosbags_bags(tmp_path, compress):
    # > 1 MiB: chunks close, topics are added while later chunks are open. Fewer, larger
    # messages than the random bags: each late topic costs every reader YAML to parse.
    rng = random.Random(7)
    calls = _random_calls(rng, topics=3, messages=1400, size=(500, 2000))
    ours, theirs = _both(tmp_path, calls, compress=compress)
    view = _assert_equivalent(ours, theirs)
    assert bagio.inspect(ours).message_count == sum(c[0] == 'write' for c in calls)
    chunks = _mcap_view(ours)['chunks']
    assert len(chunks) > 1
    assert {c[0] for c in chunks} == {'zstd' if compress else ''}
    assert len(view['messages']) == 1400


def test_empty_bags_read_back_as_rosbags_bags(tmp_path):
    _assert_equivalent(*_both(tmp_path / 'none', []))
    view = _assert_equivalent(*_both(tmp_path / 'topics', [('add', '/a', GT, ()),
                                                           ('add', '/b', GT, QOS[1])]))
    assert len(view['channels']) == 2 and len(view['schemas']) == 1


@pytest.mark.parametrize('name', ['bag', '2024-01-01', '123', 'null', 'True', 'run_1.5',
                                  'with space', 'é', 'a' * 90, '-dash', '.dot', 'x' * 70,
                                  '1e3', '0o17', '09', "it's", 'a: b', '#x'])
def test_bag_names_that_yaml_quotes_read_back_the_same(tmp_path, name):
    calls = [('add', '/t', GT, QOS[1]), ('write', '/t', 5, b'\0\1\0\0' + bytes(40))]
    ours, _ = _both(tmp_path, calls, name=name)
    _assert_equivalent(ours, _)
    assert _metadata(ours)['rosbag2_bagfile_information']['relative_file_paths'] == [
        f'{name}.mcap']


def _contract_bag(path, cls, samples, compress=True):
    from legged_terrain.sources.telemetry import HADE_LAYOUT

    writer = cls(path, compress=compress)
    writer.open()
    bagio.add_contract_topics(writer, HADE_LAYOUT.legs, ground_truth=True)
    bagio.write_ground_truth(writer, samples[0].stamp_ns, 'sand', 1181.0, 2.0)
    for sample in samples:
        bagio.write_sample(writer, sample, HADE_LAYOUT.joints, HADE_LAYOUT.legs,
                           commanded=HADE_LAYOUT.commanded_joints)
    writer.close()
    return path


@pytest.mark.parametrize('compress', [False, True])
def test_contract_bag_with_real_messages_decodes_the_same(tmp_path, compress):
    from legged_terrain.sources.emulator import pattern_samples
    from legged_terrain.sources.telemetry import HADE_LAYOUT

    samples = list(pattern_samples(HADE_LAYOUT, 0.5))
    ours = _contract_bag(tmp_path / 'ours' / 'contract', BagWriter, samples, compress)
    theirs = _contract_bag(tmp_path / 'rosbags' / 'contract', RosbagsWriter, samples,
                           compress)
    view = _assert_equivalent(ours, theirs, decode=True)
    assert len(view['messages']) == 3 * len(samples) + 1
    assert view['schemas'][1][1] == 'ros2msg'
    store = bagio.make_typestore()
    for name, encoding, data in view['schemas'].values():
        assert (encoding, data.decode()) == ('ros2msg', store.generate_msgdef(name, 2)[0])
    with BagReader(ours) as reader, BagReader(theirs) as reference:
        assert [repr(m.decoded) for m in reader.messages(decode=True)] == \
            [repr(m.decoded) for m in reference.messages(decode=True)]


def test_mcap_reader_reads_every_message_of_a_multi_chunk_bag(tmp_path):
    from mcap.reader import make_reader

    rng = random.Random(3)
    calls = _random_calls(rng, topics=4, messages=1500, size=(500, 1500))
    ours, _ = _both(tmp_path, calls)
    with (ours / 'bag.mcap').open('rb') as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        got = [(c.topic, m.log_time, m.data) for _, c, m in
               reader.iter_messages(log_time_order=False)]
    assert len(summary.chunk_indexes) > 1
    written = [(c[1], c[2], c[3]) for c in calls if c[0] == 'write']
    assert sorted(got) == sorted(written)
    assert summary.statistics.message_count == len(written)
    with BagReader(ours) as reader:
        assert sorted((m.topic, m.timestamp_ns, m.data) for m in reader.messages()) == \
            sorted(written)


def test_chunks_go_to_the_file_while_recording(tmp_path):
    # A long live recording is not held in memory: each full chunk is written out at once.
    writer = BagWriter(tmp_path / 'bag')
    writer.open()
    writer.add_topic('/t', GT)
    storage = tmp_path / 'bag' / 'bag.mcap'
    for index in range(6000):
        writer.write('/t', index, bytes(1000))
    assert storage.stat().st_size > 5 * bagio.MCAP_CHUNK_BYTES
    writer.close()
    assert bagio.inspect(tmp_path / 'bag').message_count == 6000


def test_a_failing_close_leaves_an_unfinished_bag(tmp_path, monkeypatch):
    writer = BagWriter(tmp_path / 'bag')
    writer.open()
    writer.add_topic('/t', GT)
    writer.write('/t', 1, b'\0\1\0\0')

    def fail(document):
        raise RuntimeError('disk full')

    monkeypatch.setattr(bagio, 'dump_yaml', fail)
    with pytest.raises(RuntimeError, match='disk full'):
        writer.close()
    assert not writer.is_open
    writer.close()  # nothing more to do
    with pytest.raises(BagError, match='no metadata.yaml'):
        bagio.inspect(tmp_path / 'bag')


def test_sqlite3_bags_match_rosbags(tmp_path):
    rng = random.Random(5)
    calls = _random_calls(rng, topics=5, messages=200, top=2**63 - 1)  # sqlite: int64
    ours, theirs = _both(tmp_path, calls, storage='sqlite3')
    assert (ours / 'metadata.yaml').read_bytes() == (theirs / 'metadata.yaml').read_bytes()

    def dump(path):
        with sqlite3.connect(next(path.glob('*.db3'))) as con:
            return list(con.iterdump())

    assert dump(ours) == dump(theirs)


# ---------------------------------------------------------------- the metadata YAML


WORDS = ['', 'a', 'mcap', '/hade/impedance', 'keep_last', 'RIHS01_' + 'ab' * 32, 'null', 'no',
         'true', 'False', '1', '1e3', '1.0e3', '+.5', '09', '0o17', '0x10', '.inf', '-.nan',
         '2024-01-01', '12:30', 'a b', "it's", '"q"', 'é', '-x', 'x:y', 'a: b', '#', '~',
         'a' * 75, '/' + 'b' * 100, 'a b ' * 30, '1_0', '-_', 'bag.mcap', 'y', 'on', '<<', '=']


def _document(rng, depth=0):
    kind = rng.random()
    if depth > 3 or kind < 0.4:
        return rng.choice([rng.choice(WORDS), rng.randrange(-5, 2**64), True, False, None,
                           rng.choice(WORDS) + str(rng.randrange(100)),
                           str(rng.randrange(100)) + rng.choice(WORDS)])
    if kind < 0.7:
        return [_document(rng, depth + 1) for _ in range(rng.randrange(0, 4))]
    keys = ['version', 'name', 'type', 'offered_qos_profiles', 'type_description_hash',
            'a_rather_long_key_name_for_wrapping', 'k', 'topics_with_message_count', '1e3']
    return {rng.choice(keys): _document(rng, depth + 1) for _ in range(rng.randrange(0, 5))}


def test_yaml_reads_back_as_the_document_with_ruamel_and_pyyaml():
    rng = random.Random(11)
    loader = YAML(typ='safe')
    for _ in range(1000):
        document = _document(rng)
        text = bagio.dump_yaml(document)
        assert loader.load(text) == document, text
        assert yaml.safe_load(text) == document, text


def test_yaml_has_no_aliases_for_shared_values():
    qos = {'depth': 1, 'history': 'keep_last'}
    text = bagio.dump_yaml({'a': [qos], 'b': [qos]})
    assert '&' not in text and '*' not in text
    assert yaml.safe_load(text) == {'a': [qos], 'b': [qos]}


def test_channel_qos_text_is_rosbag2s_version_9_list():
    from rosbags.rosbag2.metadata import dump_qos_v9, parse_qos

    for qos in QOS:
        text = bagio.dump_yaml(dump_qos_v9(list(qos))).strip()
        assert yaml.safe_load(text) == dump_qos_v9(list(qos))
        assert parse_qos(text) == list(qos)  # what rosbags' MCAP reader does with it


def test_a_type_registered_with_another_definition_gets_its_own():
    from rosbags.typesys import get_types_from_msg

    texts = ['int32 a\nstd_msgs/Header h\n', 'float64 a\nstd_msgs/Header h\n']
    results = []
    for text in texts:
        store = bagio.make_typestore()
        store.register(get_types_from_msg(text, 'acme_msgs/msg/Thing'))
        result = bagio.message_definition(store, 'acme_msgs/msg/Thing')
        assert result == (store.generate_msgdef('acme_msgs/msg/Thing', ros_version=2)[0],
                          store.hash_rihs01('acme_msgs/msg/Thing'))
        results.append(result)
    assert results[0] != results[1]


# ---------------------------------------------------------------- errors


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_misuse_is_a_bag_error(tmp_path, storage):
    writer = BagWriter(tmp_path / 'bag', storage=storage)
    with pytest.raises(BagError, match='not open'):
        writer.add_topic('/t', GT)
    writer.open()
    writer.add_topic('/t', GT, QOS[1])
    with pytest.raises(BagError, match='twice'):
        writer.add_topic('/t', GT, QOS[1])
    if storage == 'mcap':
        for stamp in (-1, 2**64):
            with pytest.raises(BagError, match='unsigned 64-bit'):
                writer.write('/t', stamp, b'')
    with pytest.raises(KeyError):
        writer.write('/unknown', 1, b'')
    writer.write('/t', 1, b'\0\1\0\0')
    writer.close()
    writer.close()  # idempotent
    with pytest.raises(BagError, match='not open'):
        writer.write('/t', 2, b'')
    assert writer.counts == {'/t': 1}
    assert bagio.inspect(tmp_path / 'bag').message_count == 1


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_write_many_is_write_of_each(tmp_path, storage):
    """The same bag as one write a message; a stamp out of range writes none of them."""
    rng = random.Random(3)
    items = [(rng.randrange(10**9, 2 * 10**9), bytes(rng.getrandbits(8) for _ in range(n)))
             for n in rng.choices((0, 8, 40, 300), k=300)]
    bags = []
    for way in ('write', 'write_many'):
        writer = BagWriter(tmp_path / way / 'bag', storage=storage)   # the same names
        writer.open()
        writer.add_topic('/t', GT, QOS[1])
        writer.add_topic('/u', GT, QOS[1])
        writer.write('/u', 5, b'\0\1\0\0')
        if way == 'write':
            for stamp, data in items:
                writer.write('/t', stamp, data)
        else:
            writer.write_many('/t', [], [])
            writer.write_many('/t', [stamp for stamp, _ in items[:100]],
                              [data for _, data in items[:100]])
            writer.write_many('/t', [stamp for stamp, _ in items[100:]],
                              [data for _, data in items[100:]])
            if storage == 'mcap':
                for bad in (-1, 2**64):
                    with pytest.raises(BagError, match='unsigned 64-bit'):
                        writer.write_many('/t', [bad], [b''])
        assert writer.counts == {'/t': 300, '/u': 1}
        writer.close()
        bags.append(tmp_path / way / 'bag')
    with BagReader(bags[0]) as first, BagReader(bags[1]) as second:
        assert [(m.topic, m.timestamp_ns, m.data) for m in first.messages()] == \
            [(m.topic, m.timestamp_ns, m.data) for m in second.messages()]
    assert _metadata(bags[0]) == _metadata(bags[1])


def test_same_topic_with_other_qos_is_another_connection(tmp_path):
    calls = [('add', '/t', GT, QOS[1]), ('write', '/t', 3, b'\0\1\0\0'),
             ('add', '/t', GT, QOS[2]), ('write', '/t', 4, b'\0\1\0\0\1')]
    view = _assert_equivalent(*_both(tmp_path, calls))
    assert len(view['channels']) == 2
