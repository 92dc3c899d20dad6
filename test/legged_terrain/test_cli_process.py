"""`legged-terrain process`: derived topics of a sample bag into a new bag and CSV; bad input."""

import csv
from pathlib import Path

import pytest

from legged_terrain import bagio
from legged_terrain.cli import main

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parents[2]
BAG = ROOT / 'bags' / 'hade_box'


@pytest.mark.skipif(not BAG.is_dir(), reason='sample bag bags/hade_box is missing')
def test_process_writes_derived_topics_ground_truth_and_csv(tmp_path, capsys):
    out, csv_dir = tmp_path / 'out', tmp_path / 'csv'
    assert main(['process', str(BAG), '--out', str(out), '--csv', str(csv_dir), '--quiet']) == 0
    printed = capsys.readouterr().out
    assert 'robot hade' in printed and 'x real time' in printed
    assert 'bulk path in batches' in printed   # how it was read, and how much in batches
    with bagio.BagReader(out) as reader:
        topics = reader.topics
    assert {'/hade/contact', '/hade/impedance', '/gait/parameters',
            '/ground_truth/terrain'} <= set(topics)
    assert '/joint_states' not in topics  # inputs are not copied
    with (csv_dir / 'hade__impedance.csv').open() as stream:
        rows = list(csv.DictReader(stream))
    assert len(rows) == topics['/hade/impedance'].count
    finals = [row for row in rows if row['status'] == '1']
    assert len(finals) == 1
    assert float(finals[0]['stiffness_n_per_m']) == pytest.approx(2639.0, rel=0.01)
    # The same CSV files as message by message (the batches write runs of estimates at once).
    from legged_terrain.cli_process import process

    process(str(BAG), str(tmp_path / 'general'), csv_dir=str(tmp_path / 'csv_general'),
            progress=False, bulk=False)
    files = sorted(path.name for path in csv_dir.iterdir())
    assert files == sorted(path.name for path in (tmp_path / 'csv_general').iterdir())
    for name in files:
        if name != 'diagnostics.csv':   # wall-clock stamps
            assert (csv_dir / name).read_bytes() == (tmp_path / 'csv_general' / name).read_bytes()


def test_process_refuses_an_existing_output_and_a_path_that_is_no_bag(tmp_path, capsys):
    existing = tmp_path / 'exists'
    existing.mkdir()
    assert main(['process', str(BAG), '--out', str(existing), '--quiet']) == 1
    assert 'exists' in capsys.readouterr().err
    assert main(['process', str(tmp_path / 'missing'), '--out', str(tmp_path / 'o'),
                 '--quiet']) == 1
    assert 'error' in capsys.readouterr().err


def test_process_needs_a_robot_when_the_bag_has_no_source_topics(tmp_path, capsys):
    bag = tmp_path / 'other'
    typestore = bagio.make_typestore()
    String = typestore.types['std_msgs/msg/String']
    with bagio.BagWriter(bag) as writer:
        writer.add_topic('/chatter', 'std_msgs/msg/String')
        writer.write('/chatter', 1, typestore.serialize_cdr(String(data='hi'),
                                                            'std_msgs/msg/String'))
    assert main(['process', str(bag), '--out', str(tmp_path / 'o'), '--quiet']) == 1
    assert 'cannot tell which robot' in capsys.readouterr().err


def test_diagnostics_stamped_by_wall_clock_stay_within_the_bags_message_time(tmp_path):
    """The FROG-I gait adapter reports on /diagnostics at once; its header is wall time."""
    from legged_terrain.cli_process import process

    bag = ROOT / 'bags' / 'frog_ps2'
    stats = process(str(bag), str(tmp_path / 'out'), progress=False)
    assert stats['out'].get('/diagnostics', 0) > 0
    with bagio.BagReader(tmp_path / 'out') as reader:
        times = [m.timestamp_ns for m in reader.messages()]
        diagnostics = [m.timestamp_ns for m in reader.messages(topics=['/diagnostics'])]
        duration = reader.info().duration_s
    assert duration <= stats['bag_s'] + 1.0      # not the decades since 1970
    assert all(min(times) <= t <= max(times) for t in diagnostics)


def test_progress_moves_with_every_batch(tmp_path, monkeypatch):
    """Batched processing reports its progress after each batch, not only at the end."""
    from legged_terrain import bulkbag, cli_process

    seen = []

    class Recorder:
        def __init__(self, total, stream=None):
            self.total = total

        def update(self, done, force=False):
            seen.append((done, force))

    monkeypatch.setattr(cli_process, '_Progress', Recorder)
    monkeypatch.setattr(bulkbag.BulkMcap, 'BATCH_BYTES', 0)  # a batch per chunk group
    stats = cli_process.process(str(BAG), str(tmp_path / 'out'))
    assert stats['batch_reason'] == '' and stats['batched_messages'] > 0
    partial = sorted({done for done, force in seen if not force and done < stats['in']})
    assert len(partial) >= 2        # the sample bag has four chunk groups
    assert seen[-1] == (stats['in'], True)


def test_the_switch_interval_is_given_back(tmp_path):
    """process() shortens the interpreter's switch interval during its set-up only, and gives
    it back after a run and after an error."""
    import sys

    from legged_terrain.cli_process import process

    before = sys.getswitchinterval()
    process(str(BAG), str(tmp_path / 'out'), progress=False)
    assert sys.getswitchinterval() == before
    with pytest.raises(ValueError):   # while the nodes are built
        process(str(BAG), str(tmp_path / 'refused'), progress=False,
                overrides={'gait_adapter': {'legs': ['bad leg']}})
    assert sys.getswitchinterval() == before


def test_an_error_while_the_bag_opens_stops_the_early_reading(tmp_path, monkeypatch):
    """The reading thread starts as soon as the storage is open; an error in the rest of the
    opening (the topics' definitions) stops it and gives the switch interval back."""
    import sys
    import threading

    from legged_terrain import bulkbag
    from legged_terrain.cli_process import process

    started = []
    prefetch = bulkbag.prefetch

    def recorded(reader, topics=None):
        started.append(prefetch(reader, topics))
        return started[-1]

    def refused(self, reader):
        assert started and not started[0].pool._shutdown   # reading meanwhile
        raise bagio.BagError('definitions refused')

    monkeypatch.setattr(bulkbag, 'prefetch', recorded)
    monkeypatch.setattr(bagio.BagReader, '_check_topics', refused)
    before = sys.getswitchinterval()
    with pytest.raises(bagio.BagError, match='definitions refused'):
        process(str(BAG), str(tmp_path / 'out'), progress=False)
    assert sys.getswitchinterval() == before
    assert started[0].pool._shutdown and started[0].stream.closed
    assert not any(t.name.startswith('bulkbag-reader') for t in threading.enumerate())


@pytest.mark.parametrize('name', ['hade_box', 'frog_ps2'])
def test_a_sample_bag_is_read_once_from_the_storage_opening(tmp_path, monkeypatch, name):
    """The reading started when the storage opens (every topic) is the one the batches come
    from: the nodes' topics are among those, in the same chunks; nothing is read again."""
    from legged_terrain import bulkbag
    from legged_terrain.cli_process import process

    made = []
    init = bulkbag.ChunkPrefetch.__init__

    def counted(self, *args, **kwargs):
        made.append(self)
        init(self, *args, **kwargs)

    monkeypatch.setattr(bulkbag.ChunkPrefetch, '__init__', counted)
    stats = process(str(ROOT / 'bags' / name), str(tmp_path / 'out'), progress=False)
    assert stats['batch_reason'] == '' and stats['batched_messages'] > 0
    assert len(made) == 1
    with bagio.BagReader(ROOT / 'bags' / name) as reader:
        assert len(made[0].msgtypes) == len(reader.topics)   # every topic
