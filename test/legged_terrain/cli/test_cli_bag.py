"""``legged-terrain bag info`` on written and real bags, and its errors."""

import pytest

from legged_terrain.cli.main import main


def test_bag_info_lists_storage_duration_topics_types_counts(tmp_path, capsys,
                                                            write_contract_bag):
    from legged_terrain.sources.emulator import pattern_samples
    from legged_terrain.sources.telemetry import FROG_LAYOUT

    samples = list(pattern_samples(FROG_LAYOUT, 0.1))
    truth = dict(label='PS4', stiffness_n_per_m=6000.0, damping_n_s_per_m=float('nan'))
    path = write_contract_bag(tmp_path / 'bag', FROG_LAYOUT, samples, ground_truth=truth)
    assert main(['bag', 'info', str(path)]) == 0
    out = capsys.readouterr().out
    assert 'storage:   mcap' in out and 'duration:  0.098 s' in out
    assert '/rf/foot_wrench' in out and 'geometry_msgs/msg/WrenchStamped' in out
    assert ' 50' in out and 'latched' in out


def test_bag_info_on_a_missing_path_fails(tmp_path, capsys):
    assert main(['bag', 'info', str(tmp_path / 'absent')]) == 1
    assert 'no such file' in capsys.readouterr().err


def test_bag_info_on_a_file_that_is_not_a_bag_fails(tmp_path, capsys):
    path = tmp_path / 'x.mcap'
    path.write_bytes(b'not an mcap file at all')
    assert main(['bag', 'info', str(path)]) == 1
    assert 'cannot read bag' in capsys.readouterr().err


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_bag_info_on_real_bags(shared_data, capsys, storage):
    assert main(['bag', 'info', str(shared_data / 'rosbag2-real' / storage / 'talker')]) == 0
    out = capsys.readouterr().out
    assert f'storage:   {storage}' in out and '/topic' in out and 'std_msgs/msg/String' in out
    assert main(['bag', 'info', str(shared_data / 'rosbag2-real' / storage /
                                    'wrong_rmw_test')]) == 1
    assert 'wrong_format' in capsys.readouterr().err


@pytest.mark.ros
def test_bag_play_front_end_plays_a_sample_bag_and_exits(tmp_path):
    import os
    from pathlib import Path
    import subprocess
    import sys

    bag = Path(__file__).resolve().parents[3] / 'bags' / 'frog_esbr'
    result = subprocess.run(
        [sys.executable, '-m', 'legged_terrain.cli.main', 'bag', 'play', str(bag), '--rate', '20',
         '--topics', '/joint_states'], cwd=tmp_path, env=dict(os.environ),
        capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    assert 'playback finished: 3250 messages published' in result.stderr + result.stdout


@pytest.mark.ros
def test_bag_play_front_end_refuses_an_unreadable_bag(tmp_path):
    import os
    import subprocess
    import sys

    result = subprocess.run(
        [sys.executable, '-m', 'legged_terrain.cli.main', 'bag', 'play', str(tmp_path / 'absent')],
        cwd=tmp_path, env=dict(os.environ), capture_output=True, text=True, timeout=60)
    assert result.returncode == 1
    assert 'no such file' in result.stderr


@pytest.mark.ros
def test_bag_record_of_a_topic_nobody_publishes_says_nothing_was_recorded(tmp_path):
    """Issue 19: after 'recording to OUT' and SIGINT it exited 0 without a bag or a word."""
    import os
    import signal
    import subprocess
    import sys

    out = tmp_path / 'out'
    process = subprocess.Popen(
        [sys.executable, '-m', 'legged_terrain.cli.main', 'bag', 'record', '-o', str(out),
         '--topics', '/nonexistent_topic'], cwd=tmp_path, env=dict(os.environ),
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        started = ''
        while 'recording to' not in started and process.poll() is None:
            started = process.stderr.readline()
        assert f'recording to {out} (mcap)' in started
        process.send_signal(signal.SIGINT)
        _, err = process.communicate(timeout=30)
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()
    assert process.returncode == 0, err
    assert not out.exists()
    lines = [line for line in err.splitlines() if 'nothing recorded' in line]
    assert len(lines) == 1 and lines[0].endswith(
        f'nothing recorded: no topic matching /nonexistent_topic was published on the graph; '
        f'no bag was written at {out}'), err
    assert 'Traceback' not in err


def _chatter_bag(path):
    """Write a closed bag of 200 std_msgs/String on /chatter in chunks of 512 bytes."""
    from legged_terrain.bag import bagio

    store = bagio.make_typestore()
    String = store.types['std_msgs/msg/String']
    with bagio.BagWriter(path, typestore=store, chunk_bytes=512) as writer:
        writer.add_topic('/chatter', 'std_msgs/msg/String')
        for i in range(200):
            writer.write('/chatter', i, bytes(store.serialize_cdr(String(data=f'hi {i}'),
                                                                  'std_msgs/msg/String')))


def test_bag_recover_writes_a_closed_bag_and_refuses_what_it_cannot_read(tmp_path, capsys):
    """A bag cut by a crash (no metadata.yaml, the MCAP file without its end) is recovered."""

    _chatter_bag(tmp_path / 'whole')
    assert main(['bag', 'recover', str(tmp_path / 'whole')]) == 0
    assert 'nothing to recover' in capsys.readouterr().out
    cut = tmp_path / 'cut'
    cut.mkdir()
    data = (tmp_path / 'whole' / 'whole.mcap').read_bytes()
    (cut / 'cut.mcap').write_bytes(data[:len(data) * 2 // 3])
    assert main(['bag', 'info', str(cut)]) == 1
    assert 'legged-terrain bag recover' in capsys.readouterr().err
    assert main(['bag', 'recover', str(cut), '-o', str(tmp_path / 'fixed')]) == 0
    out = capsys.readouterr().out
    assert f'recovered from {cut / "cut.mcap"} (mcap), written to {tmp_path / "fixed"}' in out
    assert 'held no complete record (cut by the crash)' in out
    assert main(['bag', 'info', str(tmp_path / 'fixed')]) == 0
    assert '/chatter' in capsys.readouterr().out
    assert main(['bag', 'recover', str(tmp_path / 'absent')]) == 1
    assert 'no such file' in capsys.readouterr().err
    assert main(['bag', 'recover', str(cut), '-o', str(tmp_path / 'fixed')]) == 1
    assert 'exists already' in capsys.readouterr().err


def test_bag_recover_says_what_corrupt_chunks_lost_and_refuses_to_recover_nothing(tmp_path,
                                                                                  capsys):
    """Issue 19: a closed bag with corrupt chunks was 'complete: nothing was lost', and a file
    with no readable message gave an empty bag and status 0."""
    from mcap.reader import make_reader


    _chatter_bag(tmp_path / 'whole')
    path = tmp_path / 'whole' / 'whole.mcap'
    with path.open('rb') as stream:
        chunks = make_reader(stream).get_summary().chunk_indexes
    data = bytearray(path.read_bytes())
    middle = chunks[len(chunks) // 2]
    data[middle.chunk_start_offset + middle.chunk_length - 10] ^= 0xFF
    path.write_bytes(bytes(data))
    assert main(['bag', 'recover', str(path), '-o', str(tmp_path / 'some')]) == 0
    out = capsys.readouterr().out
    assert 'nothing was lost' not in out and '1 corrupt chunks skipped' in out
    for chunk in chunks:
        if chunk is middle:
            continue
        data[chunk.chunk_start_offset + chunk.chunk_length - 10] ^= 0xFF
    path.write_bytes(bytes(data))
    assert main(['bag', 'recover', str(path), '-o', str(tmp_path / 'none')]) == 1
    err = capsys.readouterr().err
    assert 'not one message in it is readable' in err and 'corrupt chunks' in err
    assert not (tmp_path / 'none').exists()
    assert not [p for p in tmp_path.iterdir() if '.partial-' in p.name]
