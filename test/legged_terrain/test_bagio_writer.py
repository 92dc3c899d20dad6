"""BagWriter's own MCAP writer: byte for byte what rosbags' Writer writes, and faster.

The reference is rosbags' ``Writer`` (version 9) called as BagWriter called it before it wrote
MCAP itself: the same calls on both, the storage file and metadata.yaml compared byte for byte.
"""

from io import StringIO
import random
import sqlite3
import statistics
import time

import pytest
from rosbags.rosbag2 import CompressionFormat, CompressionMode, Writer
from ruamel.yaml import YAML

from legged_terrain import bagio
from legged_terrain.bagio import BagError, BagReader, BagWriter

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


def _assert_same_files(ours, theirs):
    names = sorted(p.name for p in theirs.iterdir())
    assert sorted(p.name for p in ours.iterdir()) == names
    for name in names:
        assert (ours / name).read_bytes() == (theirs / name).read_bytes(), name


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
        data = bytes(rng.randrange(256) for _ in range(rng.randrange(*size)))
        calls.append(('write', rng.choice(added), stamp, data))
    return calls


@pytest.mark.parametrize('seed', range(12))
def test_random_bags_are_byte_identical_to_rosbags(tmp_path, seed):
    rng = random.Random(seed)
    calls = _random_calls(rng, topics=rng.randrange(0, 12), messages=rng.randrange(0, 500))
    _assert_same_files(*_both(tmp_path, calls))


@pytest.mark.parametrize('compress', [False, True])
def test_bags_of_several_chunks_are_byte_identical(tmp_path, compress):
    # > 1 MiB: chunks close, topics are added while later chunks are open.
    rng = random.Random(7)
    calls = _random_calls(rng, topics=3, messages=2500, size=(200, 1500))
    ours, theirs = _both(tmp_path, calls, compress=compress)
    _assert_same_files(ours, theirs)
    assert bagio.inspect(ours).message_count == sum(c[0] == 'write' for c in calls)


def test_empty_bags_are_byte_identical(tmp_path):
    _assert_same_files(*_both(tmp_path / 'none', []))
    _assert_same_files(*_both(tmp_path / 'topics', [('add', '/a', GT, ()),
                                                     ('add', '/b', GT, QOS[1])]))


@pytest.mark.parametrize('name', ['bag', '2024-01-01', '123', 'null', 'True', 'run_1.5',
                                  'with space', 'é', 'a' * 90, '-dash', '.dot', 'x' * 70])
def test_bag_names_that_yaml_quotes_or_wraps(tmp_path, name):
    calls = [('add', '/t', GT, QOS[1]), ('write', '/t', 5, b'\0\1\0\0' + bytes(40))]
    _assert_same_files(*_both(tmp_path, calls, name=name))


def test_contract_bag_with_real_messages_is_byte_identical(tmp_path):
    from legged_terrain.emulator import pattern_samples
    from legged_terrain.telemetry import HADE_LAYOUT

    samples = list(pattern_samples(HADE_LAYOUT, 0.5))
    outputs = []
    for kind, cls in (('ours', BagWriter), ('rosbags', RosbagsWriter)):
        path = tmp_path / kind / 'contract'
        path.parent.mkdir()
        with_open = cls(path, compress=True)
        with_open.open()
        bagio.add_contract_topics(with_open, HADE_LAYOUT.legs, ground_truth=True)
        bagio.write_ground_truth(with_open, samples[0].stamp_ns, 'sand', 1181.0, 2.0)
        for sample in samples:
            bagio.write_sample(with_open, sample, HADE_LAYOUT.joints, HADE_LAYOUT.legs,
                               commanded=HADE_LAYOUT.commanded_joints)
        with_open.close()
        outputs.append(path)
    _assert_same_files(*outputs)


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


def _ruamel(document):
    yaml = YAML(typ='safe')
    yaml.default_flow_style = False
    stream = StringIO()
    yaml.dump(document, stream)
    return stream.getvalue()


WORDS = ['', 'a', 'mcap', '/hade/impedance', 'keep_last', 'RIHS01_' + 'ab' * 32, 'null', 'no',
         'true', 'False', '1', '1e3', '0x10', '.inf', '2024-01-01', 'a b', "it's", 'é', '-x',
         'x:y', '#', 'a' * 75, '/' + 'b' * 100, '1_0', '12:30', 'bag.mcap', '~']


def _document(rng, depth=0):
    kind = rng.random()
    if depth > 3 or kind < 0.4:
        return rng.choice([rng.choice(WORDS), rng.randrange(-5, 2**64), True, False, None,
                           rng.choice(WORDS) + str(rng.randrange(100))])
    if kind < 0.7:
        return [_document(rng, depth + 1) for _ in range(rng.randrange(0, 4))]
    keys = ['version', 'name', 'type', 'offered_qos_profiles', 'type_description_hash',
            'a_rather_long_key_name_for_wrapping', 'k', 'topics_with_message_count']
    return {rng.choice(keys): _document(rng, depth + 1) for _ in range(rng.randrange(1, 5))}


def test_yaml_is_ruamels_text_on_random_documents():
    rng = random.Random(11)
    for _ in range(3000):
        document = _document(rng)
        if not isinstance(document, (dict, list)):
            document = {'k': document}
        assert bagio.dump_yaml(document) == _ruamel(document), document


def test_yaml_long_plain_scalars_wrap_like_ruamel():
    for depth in range(6):
        for key in ('k', 'type_description_hash'):
            for length in range(50, 90):
                for value in ('x' * length, '7' * length, '/a' * (length // 2)):
                    document = {key: value}
                    for _ in range(depth):
                        document = {'n': document} if depth % 2 else {'s': [document]}
                    assert bagio.dump_yaml(document) == _ruamel(document), document


def test_mcap_path_does_not_use_ruamel(tmp_path, monkeypatch):
    import ruamel.yaml

    def refuse(*args, **kwargs):
        raise AssertionError('ruamel.yaml used')

    monkeypatch.setattr(ruamel.yaml, 'YAML', refuse)
    rng = random.Random(2)
    store = bagio.make_typestore()
    _play(BagWriter(tmp_path / 'bag', typestore=store), _random_calls(rng))
    assert bagio.inspect(tmp_path / 'bag').message_count == 400


# ---------------------------------------------------------------- message definitions


def test_message_definitions_are_cached_on_their_content(monkeypatch):
    first, second = bagio.make_typestore(), bagio.make_typestore()
    expected = (first.generate_msgdef(GT, ros_version=2)[0], first.hash_rihs01(GT))
    assert bagio.message_definition(first, GT) == expected

    def refuse(*args, **kwargs):
        raise AssertionError('generated again')

    monkeypatch.setattr(second, 'generate_msgdef', refuse)
    assert bagio.message_definition(second, GT) == expected  # another typestore, same text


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


# ---------------------------------------------------------------- speed


def test_writing_and_closing_is_several_times_faster_than_rosbags(tmp_path):
    # A processed HADE bag's output: ~370 messages on 4 topics (sizes as written).
    rng = random.Random(1)
    calls = [('add', '/gait/parameters', 'legged_terrain_msgs/msg/GaitParameters', ()),
             ('add', '/ground_truth/terrain', GT, QOS[1]),
             ('add', '/hade/contact', 'legged_terrain_msgs/msg/ContactState', ()),
             ('add', '/hade/impedance', 'legged_terrain_msgs/msg/ImpedanceEstimate', ())]
    topics = ['/hade/impedance'] * 357 + ['/hade/contact'] * 12 + ['/gait/parameters'] * 2
    calls += [('write', t, i * 10**6, bytes(rng.randrange(100, 200))) for i, t in
              enumerate(topics)]
    times = {BagWriter: [], RosbagsWriter: []}
    for run in range(5):
        for cls in times:
            # A new typestore per bag, as `legged-terrain process` makes; open() not timed.
            writer = cls(tmp_path / f'{cls.__name__}{run}', typestore=bagio.make_typestore())
            writer.open()
            began = time.perf_counter()
            for call in calls:
                if call[0] == 'add':
                    writer.add_topic(*call[1:])
                else:
                    writer.write(*call[1:])
            writer.close()
            times[cls].append(time.perf_counter() - began)
    ours, theirs = (statistics.median(times[c]) for c in (BagWriter, RosbagsWriter))
    assert ours * 4 < theirs, (ours, theirs)  # measured: about 15 times
