"""`legged-terrain process`: a sample bag into derived topics, ground truth and CSV; the two bag
readers give the same output bag; bad input is counted, never a traceback."""

import csv
import importlib
import math
import os
from pathlib import Path
import re
import subprocess
import sys
import time

import pytest
from support.bags import flipped_copy, read_records, write_records

from legged_terrain.bag import bagio
from legged_terrain.cli.main import main
from legged_terrain.offline import process
from legged_terrain.offline.process import process_age_s

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parents[3]
BAGS = ROOT / 'bags'
BAG = BAGS / 'hade_box'
SAMPLE_BAGS = sorted(path.name for path in BAGS.iterdir() if (path / 'metadata.yaml').is_file())

RUNS = (('rosbags', False), ('chunks', False), ('chunks', True), ('columns', True))
"""(method, fast) of process: the bag readers (the public per-message readers, the MCAP chunk
reader, the chunks read into columns), every message through the bus (general path), or the
sensor messages read once for all nodes (fast path, ``legged_terrain.offline.samples``)."""


def _messages(path: Path) -> list[tuple[str, int, str]]:
    """Return the bag's messages but /diagnostics (wall-clock content), in bag order.

    Each message is compared by its decoded fields (their repr, so that NaN equals NaN), not by
    its bytes: rclpy's serializer leaves the CDR padding bytes unset.
    """
    with bagio.BagReader(path) as reader:
        return [(m.topic, m.timestamp_ns, repr(m.decoded)) for m in reader.messages(decode=True)
                if m.topic != '/diagnostics']


def test_process_writes_derived_topics_ground_truth_and_csv(tmp_path, capsys):
    out, csv_dir = tmp_path / 'out', tmp_path / 'csv'
    assert main(['process', str(BAG), '--out', str(out), '--csv', str(csv_dir), '--quiet']) == 0
    printed = capsys.readouterr().out
    assert 'robot hade: 18001 messages in' in printed and 'x real time' in printed
    # this pytest process started long before: its start-up is the age of the process
    startup = float(re.search(r'start-up ([\d.]+) s \(process start to the first message\)',
                              printed)[1])
    assert 0.0 < startup <= process_age_s()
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


def test_process_refuses_an_existing_output_and_a_path_that_is_no_bag(tmp_path, capsys):
    existing = tmp_path / 'exists'
    existing.mkdir()
    assert main(['process', str(BAG), '--out', str(existing), '--quiet']) == 1
    assert 'exists' in capsys.readouterr().err
    assert main(['process', str(tmp_path / 'missing'), '--out', str(tmp_path / 'o'),
                 '--quiet']) == 1
    assert 'error' in capsys.readouterr().err
    with pytest.raises(bagio.BagError):
        process(str(tmp_path / 'missing'), str(tmp_path / 'o'), progress=False)
    with pytest.raises(ValueError, match='unknown method'):
        process(str(BAG), str(tmp_path / 'o'), method='fastest')
    assert not (tmp_path / 'o').exists()


@pytest.mark.parametrize('reader', ['auto', 'columns', 'chunks', 'rosbags'])
def test_process_of_a_bit_flipped_bag_fails_its_crc_check_by_every_reader(tmp_path, capsys,
                                                                          reader):
    """Issue 19: one bit flipped in a chunk of bags/hade_box; --reader rosbags gave rc 0 and
    other estimates, the other readers refused the bag: now every reader refuses it alike."""
    bag, offset = flipped_copy(BAG, tmp_path / 'flipped')
    out = tmp_path / 'out'
    assert main(['process', str(bag), '--out', str(out), '--reader', reader, '--quiet']) == 1
    assert capsys.readouterr().err == (
        f'legged-terrain process: error: {bag / "hade_box.mcap"}: the chunk at byte {offset} '
        'fails its CRC check: the file is corrupt\n')
    assert sorted(p.name for p in tmp_path.iterdir()) == ['flipped']


def test_process_of_a_bag_with_a_corrupt_summary_names_it(tmp_path, capsys):
    """Issue 19: bytes of the summary section inverted (the audit's m_flipend200) failed with
    "UnicodeDecodeError: 'utf-8' codec can't decode byte 0x8d", naming neither file nor part."""
    import shutil

    bag = tmp_path / 'flipped'
    shutil.copytree(BAG, bag)
    storage = bag / 'hade_box.mcap'
    data = bytearray(storage.read_bytes())
    data[-199:-195] = bytes(b ^ 0xFF for b in data[-199:-195])
    storage.write_bytes(bytes(data))
    assert main(['process', str(bag), '--out', str(tmp_path / 'out'), '--quiet']) == 1
    assert capsys.readouterr().err == (
        f'legged-terrain process: error: {storage}: its summary section (the index at its end) '
        f'fails its CRC check: the file is corrupt; `legged-terrain bag recover {bag}` reads its '
        'messages without it\n')
    assert sorted(p.name for p in tmp_path.iterdir()) == ['flipped']


def test_process_refuses_a_csv_folder_it_could_not_write_before_the_run(tmp_path, capsys):
    """Issue 19: --csv equal to --out ran the whole bag, then failed to rename ('out appeared
    while processing') and left the CSV folder and the partial bag; --csv naming a file and an
    uncreatable --out gave a bare '[Errno ...]' line."""
    out = tmp_path / 'out'
    for csv_dir in (out, out / 'csv'):
        assert main(['process', str(BAG), '--out', str(out), '--csv', str(csv_dir),
                     '--quiet']) == 1
        assert 'is the output bag' in capsys.readouterr().err
    (tmp_path / 'file.csv').write_text('x\n', encoding='utf-8')
    assert main(['process', str(BAG), '--out', str(out), '--csv', str(tmp_path / 'file.csv'),
                 '--quiet']) == 1
    assert 'is a file: expected a folder' in capsys.readouterr().err
    (tmp_path / 'plain').write_text('x\n', encoding='utf-8')
    assert main(['process', str(BAG), '--out', str(tmp_path / 'plain' / 'out'), '--quiet']) == 1
    assert 'cannot create the output bag' in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ['file.csv', 'plain']


def test_process_refuses_a_source_topic_of_another_type(tmp_path, capsys):
    """Issue 19: a /hade/foot_wrench of type std_msgs/String was 100 'malformed_message' drops
    and an output without one estimate, status 0."""
    store = bagio.make_typestore()
    text = bytes(store.serialize_cdr(store.types['std_msgs/msg/String'](data='x'),
                                     'std_msgs/msg/String'))
    bag = tmp_path / 'strings'
    with bagio.BagWriter(bag, typestore=store) as writer:
        writer.add_topic('/hade/foot_wrench', 'std_msgs/msg/String')
        for i in range(100):
            writer.write('/hade/foot_wrench', 10**9 + i * 10**6, text)
    assert main(['process', str(bag), '--out', str(tmp_path / 'out'), '--robot', 'hade',
                 '--quiet']) == 1
    assert capsys.readouterr().err == (
        'legged-terrain process: error: topic /hade/foot_wrench is std_msgs/msg/String in the '
        'bag, but the graph of robot hade reads it as geometry_msgs/msg/WrenchStamped: is it the '
        'right --robot?\n')
    assert sorted(p.name for p in tmp_path.iterdir()) == ['strings']


@pytest.mark.parametrize(('section', 'reason'), [
    ('hade_contact_detecter:\n  ros__parameters:\n    threshold_sigma: 9.0\n',
     'none of its sections (hade_contact_detecter) names a node of this graph'),
    ('hade_contact_detector:\n  ros__parameters:\n    threshold_sigmaa: 9.0\n',
     'node hade_contact_detector has no parameter threshold_sigmaa (misspelt?)'),
    # a value of another type than the description's, which rcl keeps without a word
    ('hade_contact_detector:\n  ros__parameters:\n    threshold_sigma: abc\n',
     "hade_contact_detector.threshold_sigma: 'abc' does not apply (of the wrong type?); the "
     'node has 5.0'),
    ('hade_contact_detector:\n  ros__parameters:\n    debounce_samples: "3"\n',
     "hade_contact_detector.debounce_samples: '3' does not apply"),
    ('hade_contact_detector:\n  ros__parameters:\n    legs: []\n',
     'hade_contact_detector.legs: [] does not apply (an empty list has no type, rcl drops it); '
     "the node has ['hade']"),
    # a value of the wrong type for a parameter rclpy declares itself: one line, not a bug
    ('/**:\n  ros__parameters:\n    use_sim_time: "yes"\n',
     "node hade_contact_detector: invalid parameter: Trying to set parameter 'use_sim_time' to "
     "'yes' of type 'STRING', expecting type 'BOOL'")])
def test_process_refuses_a_params_file_whose_values_would_not_apply(tmp_path, capsys,
                                                                    section, reason):
    """Issue 19: a misspelt node or parameter name in --params-file was skipped by rcl without
    a word: the run used the defaults, status 0."""
    params = tmp_path / 'params.yaml'
    params.write_text(section, encoding='utf-8')
    assert main(['process', str(BAG), '--out', str(tmp_path / 'out'), '--params-file',
                 str(params), '--quiet']) == 1
    assert reason in capsys.readouterr().err
    assert not (tmp_path / 'out').exists()


def test_process_takes_the_values_of_a_params_file_as_rcl_reads_them(tmp_path):
    # '4e-1' is a double for rcl (YAML 1.2), a string for PyYAML's YAML 1.1 loader; 2 is the
    # value of an integer parameter
    params = tmp_path / 'params.yaml'
    params.write_text('hade_contact_detector:\n  ros__parameters:\n    hysteresis: 4e-1\n'
                      '    debounce_samples: 2\n    legs: [hade]\n', encoding='utf-8')
    assert main(['process', str(BAG), '--out', str(tmp_path / 'out'), '--params-file',
                 str(params), '--quiet']) == 0


def test_process_refuses_a_bag_without_one_input_message(tmp_path, capsys):
    """Issue 19: a bag of topics without messages gave a bag of the nodes' safe defaults and
    status 0 (and 'nodes -0.001 s')."""
    bag = tmp_path / 'empty'
    with bagio.BagWriter(bag) as writer:
        writer.add_topic('/hade/foot_wrench', 'geometry_msgs/msg/WrenchStamped')
    assert main(['process', str(bag), '--out', str(tmp_path / 'out'), '--robot', 'hade',
                 '--quiet']) == 1
    assert capsys.readouterr().err == (
        f'legged-terrain process: error: {bag}: no message of the bag is an input of robot '
        'hade, there is nothing to process\n')
    assert sorted(p.name for p in tmp_path.iterdir()) == ['empty']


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
    stats = process(str(BAGS / 'frog_ps2'), str(tmp_path / 'out'), progress=False)
    assert stats['out'].get('/diagnostics', 0) > 0
    with bagio.BagReader(tmp_path / 'out') as reader:
        times = [m.timestamp_ns for m in reader.messages()]
        diagnostics = [m.timestamp_ns for m in reader.messages(topics=['/diagnostics'])]
        duration = reader.info().duration_s
    assert duration <= stats['bag_s'] + 1.0      # not the decades since 1970
    assert all(min(times) <= t <= max(times) for t in diagnostics)


def test_progress_moves_during_the_run_and_ends_at_the_count(tmp_path, monkeypatch):
    # The module, not the function that legged_terrain.offline exports under its name.
    module = importlib.import_module('legged_terrain.offline.process')
    seen = []

    class Recorder:
        def __init__(self, total, stream=None):
            seen.append(total)

        def update(self, done, force=False):
            seen.append((done, force))

    monkeypatch.setattr(module, 'Progress', Recorder)
    stats = process(str(BAG), str(tmp_path / 'out'))
    assert seen[0] == stats['in'] == 18001   # 3 x 6000 samples and one ground truth
    assert len(seen) > 10 and seen[1] == (1024, False)
    assert seen[-1] == (stats['in'], True)


def _bad_bag(path: Path, kind: str) -> Path:
    """Write hade_rigid with one defect: a NaN force, a truncated wrench, two wrenches swapped
    (stamps out of order) or no /joint_states."""
    from geometry_msgs.msg import WrenchStamped
    from rclpy.serialization import deserialize_message, serialize_message

    topics, messages = read_records(BAGS / 'hade_rigid')
    wrenches = [i for i, m in enumerate(messages) if m[0] == '/hade/foot_wrench']
    i, j = wrenches[len(wrenches) // 2], wrenches[len(wrenches) // 2 + 1]
    (topic, stamp, data), (_, stamp_j, data_j) = messages[i], messages[j]
    if kind == 'nan':
        message = deserialize_message(data, WrenchStamped)
        message.wrench.force.z = math.nan
        messages[i] = (topic, stamp, serialize_message(message))
    elif kind == 'truncated':
        messages[i] = (topic, stamp, data[:10])
    elif kind == 'out_of_order':
        messages[i], messages[j] = (topic, stamp, data_j), (topic, stamp_j, data)
    elif kind == 'missing_topic':
        messages = [m for m in messages if m[0] != '/joint_states']
    write_records(path, topics, messages)
    return path


BAD_DROPS = {
    'nan': {'hade_contact_detector': {'non_finite': 1},
            'hade_impedance_estimator': {'non_finite': 1, 'unmatched_joint_states': 1}},
    'truncated': {'hade_contact_detector': {'malformed_message': 1},
                  'hade_impedance_estimator': {'malformed_message': 1,
                                               'unmatched_joint_states': 1}},
    'out_of_order': {'hade_contact_detector': {'stamp_backwards': 1},
                     'hade_impedance_estimator': {'stamp_backwards': 1,
                                                  'unmatched_joint_states': 1}},
    # Every one of the 9000 wrench samples: those still waiting at the end of the bag too.
    'missing_topic': {'hade_impedance_estimator': {'unmatched_foot_wrench': 9000}},
}


@pytest.mark.parametrize('kind', sorted(BAD_DROPS))
def test_bad_input_is_counted_as_drops_and_both_readers_and_paths_agree(tmp_path, kind):
    """Compares RUNS: both bag readers, the general and the fast path."""
    bag = _bad_bag(tmp_path / 'in', kind)
    outputs = []
    for index, (method, fast) in enumerate(RUNS):
        stats = process(str(bag), str(tmp_path / f'out{index}'), progress=False, method=method,
                        fast=fast)
        assert stats['drops'] == BAD_DROPS[kind]
        assert stats['out']['/hade/contact'] > 0
        outputs.append(_messages(tmp_path / f'out{index}'))
    assert all(output == outputs[0] for output in outputs)


def test_process_names_the_robots_input_topics_the_bag_lacks(tmp_path, capsys):
    """Issue 19: a bag without /joint_states said only 'dropped 9000 unmatched_foot_wrench'."""
    bag = _bad_bag(tmp_path / 'in', 'missing_topic')
    assert main(['process', str(bag), '--out', str(tmp_path / 'out'), '--robot', 'hade',
                 '--quiet']) == 0
    assert ('  no message in the bag on: /joint_states (inputs of robot hade: what reads them '
            'gave nothing)\n') in capsys.readouterr().out
    assert main(['process', str(BAG), '--out', str(tmp_path / 'whole'), '--quiet']) == 0
    assert 'no message in the bag' not in capsys.readouterr().out


@pytest.mark.parametrize('name', SAMPLE_BAGS)
def test_both_readers_and_paths_give_the_same_output_bag(tmp_path, name):
    """Compares RUNS, message by message: both bag readers, the general and the fast path."""
    outputs, counts = [], []
    for index, (method, fast) in enumerate(RUNS):
        stats = process(str(BAGS / name), str(tmp_path / f'out{index}'), progress=False,
                        method=method, fast=fast)
        # the ground truth, in the simulators' bags (not in the generic quadruped's)
        assert stats['drops'] == {} and stats['copied'] == int(name != 'generic_quadruped')
        counts.append((stats['in'], stats['out']))
        outputs.append(_messages(tmp_path / f'out{index}'))
    assert all(count == counts[0] for count in counts)
    assert len(outputs[0]) > 10 and all(output == outputs[0] for output in outputs)


def _repeated_bag(path: Path, repeats: int) -> Path:
    """Write hade_rigid ``repeats`` times one after the other (header stamps and bag times
    shifted by 10 s each time; the ground truth once), a bag that takes seconds to process."""
    import struct

    topics, messages = read_records(BAGS / 'hade_rigid')
    with bagio.BagWriter(path) as writer:
        for name, topic in topics.items():
            writer.add_topic(name, topic.msgtype, topic.qos)
        for repeat in range(repeats):
            for topic, stamp, data in messages:
                if repeat and topic == '/ground_truth/terrain':
                    continue
                data = bytearray(data)   # CDR: 4 bytes of encapsulation, then the header stamp
                sec = struct.unpack_from('<i', data, 4)[0] + 10 * repeat
                struct.pack_into('<i', data, 4, sec)
                writer.write(topic, stamp + 10 * repeat * 10**9, bytes(data))
    return path


def _interrupt_midway(tmp_path: Path, bag: Path, out: Path, signal_number: int):
    """Run `legged-terrain process` in a process, send it ``signal_number`` once its progress
    bar shows 15 % of the messages fed; return (exit status, stderr).

    The process starts with SIGINT ignored, as a shell starts a background job (and as CI runs
    the suite): the command must still stop on SIGINT."""
    import os
    import re
    import subprocess
    import sys
    import threading
    import time

    as_background_job = ('import runpy, signal; signal.signal(signal.SIGINT, signal.SIG_IGN); '
                         "runpy.run_module('legged_terrain.cli.main', run_name='__main__')")
    process_ = subprocess.Popen(
        [sys.executable, '-c', as_background_job, 'process', str(bag), '--out', str(out)],
        cwd=tmp_path, env=dict(os.environ), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    err = bytearray()
    reader = threading.Thread(target=lambda: [err.extend(chunk) for chunk in iter(
        lambda: process_.stderr.read1(4096), b'')], daemon=True)
    reader.start()
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and process_.poll() is None:
            shown = [float(x) for x in re.findall(rb'(\d+\.\d) %', bytes(err))]
            if shown and max(shown) >= 15.0:
                break
            time.sleep(0.05)
        assert process_.poll() is None, bytes(err).decode()
        assert any(p.name.startswith(f'{out.name}.partial-') for p in tmp_path.iterdir())
        process_.send_signal(signal_number)
        process_.wait(timeout=30)
    finally:
        if process_.poll() is None:
            process_.kill()
    reader.join(timeout=5)
    return process_.returncode, bytes(err).decode()


@pytest.mark.parametrize('name,status', [('SIGINT', 130), ('SIGTERM', 143)])
def test_process_interrupted_midway_leaves_no_output_and_a_rerun_succeeds(tmp_path, capsys,
                                                                        name, status):
    import signal

    bag = _repeated_bag(tmp_path / 'long', 8)  # long enough that the signal lands midway
    out = tmp_path / 'out'
    returncode, err = _interrupt_midway(tmp_path, bag, out, getattr(signal, name))
    assert returncode == status, err
    assert f'interrupted by {name}: nothing written to {out}' in err
    assert 'Traceback' not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ['long']   # no bag, no partial
    assert main(['process', str(BAG), '--out', str(out), '--quiet']) == 0
    assert 'derived messages written' in capsys.readouterr().out
    with bagio.BagReader(out) as reader:
        assert reader.topics['/hade/impedance'].count > 0


def test_process_failing_midway_leaves_no_output(tmp_path, monkeypatch, capsys):
    """A write that fails after part of the results were written: no bag at --out."""
    written = []

    def failing_write(self, topic, timestamp_ns, data):
        written.append(topic)
        if len(written) > 100:
            raise OSError(28, 'No space left on device')

    monkeypatch.setattr(bagio.BagWriter, 'write', failing_write)
    out = tmp_path / 'out'
    assert main(['process', str(BAG), '--out', str(out), '--quiet']) == 1
    assert 'No space left on device' in capsys.readouterr().err
    assert len(written) > 100 and list(tmp_path.iterdir()) == []   # no bag, no partial


@pytest.mark.parametrize('reader', ['columns', 'rosbags'])
def test_a_checkpoint_that_raises_stops_the_run_midway_and_leaves_no_output(tmp_path, reader):
    """The hook a signal handler uses: called between blocks of messages, what it raises ends
    the run there (not at the end of the bag), and nothing is left at --out."""
    calls = []

    def checkpoint() -> None:
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt()

    out = tmp_path / 'out'
    with pytest.raises(KeyboardInterrupt):
        process(str(BAG), str(out), progress=False, method=reader, checkpoint=checkpoint)
    assert len(calls) == 3
    assert list(tmp_path.iterdir()) == []   # no bag, no partial


def test_a_signal_is_raised_at_the_next_checkpoint_and_a_second_one_at_once():
    import signal

    from legged_terrain.cli.process import _StopSignals, _Terminated

    with _StopSignals() as signals:
        signals.check()                          # nothing arrived: no effect
        signal.raise_signal(signal.SIGTERM)      # recorded, not raised in the handler
        assert signals.received == signal.SIGTERM and signals.name == 'SIGTERM'
        with pytest.raises(_Terminated):
            signals.check()
        with pytest.raises(KeyboardInterrupt):
            signal.raise_signal(signal.SIGINT)   # a second signal: at once
    assert signal.getsignal(signal.SIGTERM) is not signals._handle   # the old handlers back


def test_rerun_after_a_killed_run_removes_its_partial_output_and_says_so(tmp_path, capsys):
    import subprocess

    dead = subprocess.Popen(['true'])  # a process id that no longer runs
    dead.wait()
    out = tmp_path / 'out'
    partial = tmp_path / f'out.partial-{dead.pid}'
    (partial / 'out').mkdir(parents=True)
    (partial / 'out' / 'out.mcap').write_bytes(b'\x89MCAP0\r\n half a bag')
    assert main(['process', str(BAG), '--out', str(out), '--quiet']) == 0
    err = capsys.readouterr().err
    assert f'removed {partial}, the partial output of an interrupted run' in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ['out']
    assert (out / 'metadata.yaml').is_file() and (out / 'out.mcap').is_file()


def test_a_run_writing_the_same_output_is_refused_up_front_and_left_alone(tmp_path, capsys):
    """Issue 19: a second run on the same --out processed the whole bag, then failed saying
    its output was left in a directory it had removed."""
    out = tmp_path / 'out'
    with subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(60)']) as other:
        try:
            partial = tmp_path / f'out.partial-{other.pid}'
            (partial / 'out').mkdir(parents=True)
            assert main(['process', str(BAG), '--out', str(out), '--quiet']) == 1
        finally:
            other.kill()
    err = capsys.readouterr().err
    assert (f'another run (process {other.pid}) is writing {out} ({partial}); wait for it to '
            'end or choose another --out') in err
    assert sorted(p.name for p in tmp_path.iterdir()) == [partial.name]


def test_an_output_that_appears_during_the_run_keeps_this_runs_bag_beside_it(tmp_path,
                                                                            capsys):
    out = tmp_path / 'out'

    def checkpoint() -> None:
        out.mkdir(exist_ok=True)   # someone else's output, made while this run goes on

    with pytest.raises(bagio.BagError) as raised:
        process(str(BAG), str(out), progress=False, checkpoint=checkpoint)
    kept = tmp_path / f'out.{os.getpid()}'
    assert str(raised.value) == (f'{out} appeared while processing; the output of this run is '
                                 f'{kept}')
    assert sorted(p.name for p in tmp_path.iterdir()) == ['out', kept.name]
    assert list(out.iterdir()) == []
    with bagio.BagReader(kept) as reader:
        assert reader.topics['/hade/contact'].count == 12


def test_a_copied_topic_of_a_type_not_installed_is_counted_per_message_by_both_readers(
        tmp_path, capsys):
    """The ground truth under a type no package here defines: each message a counted drop of
    the copy, the same through the columns and the per-message reader (commit c40be5d)."""
    topics, messages = read_records(BAGS / 'hade_rigid')
    messages = messages[:3000]
    truth = [m for m in messages if m[0] == '/ground_truth/terrain']
    assert len(truth) == 1
    bag = tmp_path / 'in'
    absent = ('absent_msgs/msg/Truth', ('float64 stiffness\n', 'RIHS01_' + '0' * 64))
    late_truth = ('/ground_truth/terrain', messages[-1][1], truth[0][2])
    write_records(bag, topics, [*messages, late_truth], {'/ground_truth/terrain': absent})
    results = []
    for reader_name in ('columns', 'rosbags'):
        out = tmp_path / f'out_{reader_name}'
        assert main(['process', str(bag), '--out', str(out), '--reader', reader_name,
                     '--quiet']) == 0
        printed = capsys.readouterr()
        assert 'Traceback' not in printed.err
        with bagio.BagReader(out) as reader:
            assert '/ground_truth/terrain' not in reader.topics
        # The counts, not the timings of the last line; the output path named by the reader.
        counts = printed.out.replace(str(out), 'OUT').splitlines()[:-1]
        assert '  copying /ground_truth/terrain dropped 2 malformed_message' in counts
        results.append((counts, _messages(out)))
    assert results[0] == results[1]


def test_the_age_of_a_process_is_the_time_since_it_started():
    began = time.monotonic()
    result = subprocess.run(
        [sys.executable, '-c', 'import time; time.sleep(0.5); '
         'from legged_terrain.offline.process import process_age_s; print(process_age_s())'],
        capture_output=True, text=True, check=True, timeout=60)
    wall = time.monotonic() - began
    tick = 0.011  # the start time's resolution is one clock tick (10 ms)
    assert 0.5 - tick <= float(result.stdout) <= wall + tick
