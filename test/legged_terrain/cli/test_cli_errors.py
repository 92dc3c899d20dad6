"""Issue #19, points 4 and 5: each bad input named there gives one line and a non-zero exit.

Non-UTF-8 and 1e308 feature tables, bag play rates and offsets, a playback error, bag
metadata counts of -1, parameters files that are not YAML, outputs that are inputs, a UTF-8
byte order mark, Ctrl-C at any moment of ``process``.
"""

import os
from pathlib import Path
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from legged_terrain.bag import bagio
from legged_terrain.cli.main import main

ROOT = Path(__file__).resolve().parents[3]
BAGS = ROOT / 'bags'


def _features(path: Path, rows: list[tuple[str, float, float]], bom: bool = False) -> Path:
    text = 'label,force_mean,error_mean\n' + ''.join(f'{c},{a!r},{b!r}\n' for c, a, b in rows)
    path.write_bytes(('\ufeff' if bom else '').encode() + text.encode())
    return path


def _two_classes(n: int = 12) -> list[tuple[str, float, float]]:
    """Class A near (0, 0), class B near (10, 10)."""
    return [('A' if i % 2 == 0 else 'B', 10.0 * (i % 2) + 0.1 * i, 10.0 * (i % 2) - 0.05 * i)
            for i in range(n)]


def _contacts_csv(path: Path, bom: bool) -> Path:
    """Three half-sine contacts of 100 N on a 3000 N/m spring, 2 kHz."""
    t = np.arange(0.0, 3.0, 0.0005)
    phase = t % 1.0
    force = np.where(phase > 0.5, 100.0 * np.sin(np.pi * (phase - 0.5) / 0.5), 0.0)
    lines = ['t,force,delta'] + [f'{a},{b},{b / 3000.0}' for a, b in zip(t.tolist(),
                                                                          force.tolist(),
                                                                          strict=True)]
    path.write_bytes(('\ufeff' if bom else '').encode() + ('\n'.join(lines) + '\n').encode())
    return path


def _one_error_line(err: str) -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert 'Traceback' not in err and len(lines) == 1, err
    return lines[0]


def _last_error_line(err: str) -> str:
    """Return the error line that ends stderr (after notes such as skipped k), no traceback."""
    lines = [line for line in err.splitlines() if line.strip()]
    assert 'Traceback' not in err and lines and lines[-1].startswith('error: '), err
    assert sum('error' in line for line in lines) == 1, err
    return lines[-1]


@pytest.mark.parametrize('action', ['fit', 'predict', 'evaluate'])
def test_classify_refuses_a_file_that_is_not_utf8_naming_the_line(tmp_path, capsys, action):
    path = tmp_path / 'latin1.csv'
    path.write_bytes('label,force_mean\nA,1.0\nsäbel,2.0\n'.encode('latin-1'))
    model = ['--model', str(tmp_path / 'm.npz')] if action != 'evaluate' else []
    if action == 'predict':
        assert main(['classify', 'fit', str(_features(tmp_path / 'train.csv', _two_classes())),
                     *model]) == 0
        capsys.readouterr()
    assert main(['classify', action, str(path), *model]) == 1
    line = _one_error_line(capsys.readouterr().err)
    assert 'latin1.csv:3: not UTF-8 text (byte 0xe4)' in line


@pytest.mark.parametrize('action', ['fit', 'evaluate'])
def test_classify_refuses_training_values_near_1e308_naming_the_column(tmp_path, capsys, action):
    rows = [(c, a, 1e308 if i % 2 else -1e308) for i, (c, a, _) in enumerate(_two_classes())]
    path = _features(tmp_path / 'huge.csv', rows)
    model = ['--model', str(tmp_path / 'm.npz')] if action == 'fit' else []
    assert main(['classify', action, str(path), *model]) == 1
    line = _last_error_line(capsys.readouterr().err)
    assert 'too large to standardise' in line and 'error_mean' in line
    assert not (tmp_path / 'm.npz').exists()


def test_classify_predict_labels_a_1e308_row_unknown_and_the_others(tmp_path, capsys):
    model = tmp_path / 'm.npz'
    assert main(['classify', 'fit', str(_features(tmp_path / 'train.csv', _two_classes())),
                 '--model', str(model)]) == 0
    rows = [('A', 0.2, 0.1), ('B', 1e308, 1.0), ('B', 9.8, 10.1), ('A', -1e308, -1e308)]
    capsys.readouterr()
    assert main(['classify', 'predict', str(_features(tmp_path / 'q.csv', rows)),
                 '--model', str(model)]) == 0
    captured = capsys.readouterr()
    assert captured.out.split() == ['A', 'unknown', 'B', 'unknown']
    assert '2 rows had missing, non-finite or out-of-range features' in captured.err


def test_classify_accepts_a_byte_order_mark(tmp_path, capsys):
    path = _features(tmp_path / 'bom.csv', _two_classes(), bom=True)
    assert main(['classify', 'fit', str(path), '--model', str(tmp_path / 'm.npz')]) == 0
    assert 'trained on 12 rows, 2 features, classes A (6), B (6)' in capsys.readouterr().out


def test_identify_accepts_a_byte_order_mark(tmp_path, capsys):
    for bom in (False, True):
        path = _contacts_csv(tmp_path / f'contacts_{bom}.csv', bom)
        assert main(['identify', str(path)]) == 0
        captured = capsys.readouterr()
        assert '3 contacts (3 final)' in captured.err
        stiffness = [float(line.split(',')[4]) for line in captured.out.splitlines()[1:]]
        assert stiffness == pytest.approx([3000.0] * 3, rel=0.01)


def test_outputs_that_are_inputs_are_refused_and_the_inputs_untouched(tmp_path, capsys):
    contacts = _contacts_csv(tmp_path / 'contacts.csv', bom=False)
    features = _features(tmp_path / 'features.csv', _two_classes())
    before = contacts.read_bytes(), features.read_bytes()
    (tmp_path / 'link.csv').symlink_to(contacts)
    for argv in (['identify', str(contacts), '-o', str(contacts)],
                 ['identify', str(contacts), '-o', str(tmp_path / 'link.csv')],
                 ['identify', str(contacts), '-o', f'{tmp_path}/../{tmp_path.name}/contacts.csv'],
                 ['classify', 'fit', str(features), '--model', str(features)]):
        assert main(argv) in (1, 2), argv
        assert 'refusing to overwrite an input' in _one_error_line(capsys.readouterr().err)
    assert (contacts.read_bytes(), features.read_bytes()) == before
    bag = tmp_path / 'bag'
    shutil.copytree(BAGS / 'hade_box', bag)
    for argv in (['classify', 'collect', str(bag), '--out', str(bag / 'f.csv'), '--label', 'A'],
                 ['report', str(bag), '--out', str(bag)],
                 ['process', str(bag), '--out', str(tmp_path / 'o'), '--csv', str(bag)]):
        assert main(argv) == 1, argv
        assert 'refusing to overwrite an input' in _one_error_line(capsys.readouterr().err)
    assert sorted(p.name for p in bag.iterdir()) == ['hade_box.mcap', 'metadata.yaml']


@pytest.mark.parametrize('option, value', [('--rate', '0'), ('--rate', '-1'), ('--rate', 'nan'),
                                           ('--rate', '1000'), ('--start-offset', '-5')])
def test_bag_play_refuses_a_bad_rate_or_offset_before_starting(capsys, option, value):
    with pytest.raises(SystemExit) as exit_:
        main(['bag', 'play', str(BAGS / 'hade_box'), option, value])
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert f'argument {option}: must be a finite number in' in err and 'Traceback' not in err


@pytest.mark.parametrize('command', [['bag', 'play', ''], ['bag', 'record', '-o', '']])
def test_bag_play_and_record_refuse_an_empty_path(capsys, command):
    """Issue 19: '-p bag:=' made rcl fail: 'internal error (a bug, please report it)'."""
    with pytest.raises(SystemExit) as exit_:
        main(command)
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert 'an empty path; expected a bag path' in err and 'Traceback' not in err


@pytest.mark.ros
@pytest.mark.parametrize('name', ['my bag #1', '2024', "it's"])
def test_bag_play_takes_the_path_as_given(tmp_path, capsys, name):
    """Issue 19: the path went to rcl as unquoted YAML: 'my bag #1' was played as 'my bag'
    (the rest a comment) and '2024' was an integer; 'record -o' likewise."""
    assert main(['bag', 'play', str(tmp_path / name)]) == 1
    lines = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert lines == [f'[FATAL] bag refused: {tmp_path / name}: no such file or directory']


@pytest.mark.ros
def test_bag_play_exits_1_when_no_topic_of_the_bag_could_be_replayed(tmp_path, capsys):
    """Issue 19: a bag of a type rclpy cannot load played 0 messages with status 0."""
    bag = tmp_path / 'unknown'
    with bagio.BagWriter(bag) as writer:
        writer.add_topic('/thing', 'my_msgs/msg/Thing', definition=('int32 a\n', ''))
        for i in range(3):
            writer.write('/thing', 10**9 + i * 10**7, b'\x00\x01\x00\x00' + bytes(4))
    assert main(['bag', 'play', str(bag), '--rate', '100']) == 1
    lines = [line for line in capsys.readouterr().err.splitlines() if 'error' in line]
    assert lines == [f'legged-terrain bag play: error: no topic of {bag} could be replayed '
                     '(skipped: /thing)']


@pytest.mark.ros
@pytest.mark.parametrize(('command', 'signum'), [
    (['legged_terrain.cli.main', 'bag', 'play'], signal.SIGTERM),
    (['legged_terrain.cli.terrain_graph', '--robot', 'hade', '--bag'], signal.SIGINT)])
def test_a_signal_during_playback_stops_the_replay_without_a_traceback(command, signum):
    """Issue 19: the playback thread published into the context the signal had shut down:
    'Exception in thread bag_replay: ... RCLError: publisher's context is invalid'."""
    process = subprocess.Popen([sys.executable, '-m', *command, str(BAGS / 'hade_box'),
                                *(['--rate', '0.5'] if 'play' in command else [])],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(5.0)   # 3 s waiting for subscribers, then playing
    process.send_signal(signum)
    try:
        _, err = process.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        process.kill()
        raise
    assert 'Traceback' not in err and 'Exception in thread' not in err, err
    assert process.returncode == 0


@pytest.mark.ros
def test_bag_play_exits_1_after_a_playback_error(tmp_path):
    bag = tmp_path / 'bag'
    shutil.copytree(BAGS / 'frog_esbr', bag)
    data = bytearray((bag / 'frog_esbr.mcap').read_bytes())
    middle = len(data) // 2
    data[middle:middle + 2000] = bytes(b ^ 0x5A for b in data[middle:middle + 2000])
    (bag / 'frog_esbr.mcap').write_bytes(bytes(data))
    result = subprocess.run(
        [sys.executable, '-m', 'legged_terrain.cli.main', 'bag', 'play', str(bag), '--rate',
         '100'], cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert 'playback stopped:' in result.stderr and 'corrupt' in result.stderr
    assert result.returncode == 1 and 'Traceback' not in result.stderr


def test_bag_info_refuses_negative_counts_as_inconsistent_metadata(tmp_path, capsys):
    for old, new in (('message_count: 9000', 'message_count: -1'),
                     ('message_count: 27001', 'message_count: -1'),
                     ('message_count: 27001', 'message_count: 5')):
        bag = tmp_path / f'bag{len(list(tmp_path.iterdir()))}'
        shutil.copytree(BAGS / 'hade_box', bag)
        metadata = bag / 'metadata.yaml'
        metadata.write_text(metadata.read_text(encoding='utf-8').replace(old, new, 1),
                            encoding='utf-8')
        assert main(['bag', 'info', str(bag)]) == 1
        line = _one_error_line(capsys.readouterr().err)
        assert 'the bag metadata is inconsistent' in line
    assert main(['bag', 'info', str(BAGS / 'hade_box')]) == 0
    assert 'messages:  27001' in capsys.readouterr().out


@pytest.mark.parametrize('command', [
    ['bag', 'info'], ['process'], pytest.param(['bag', 'play'], marks=pytest.mark.ros)])
def test_every_command_refuses_a_message_count_that_does_not_add_up(tmp_path, capsys, command):
    """Issue 19: metadata.yaml's message_count 99999999999999999999 was inconsistent to
    bag info, while process and bag play went ahead (bag play printed the count); the check
    is the reader's now."""
    bag = tmp_path / 'bag'
    shutil.copytree(BAGS / 'hade_box', bag)
    metadata = bag / 'metadata.yaml'
    metadata.write_text(metadata.read_text(encoding='utf-8').replace(
        'message_count: 27001', 'message_count: 99999999999999999999'), encoding='utf-8')
    out = ['--out', str(tmp_path / 'out'), '--quiet'] if command == ['process'] else []
    assert main([*command, str(bag), *out]) == 1
    line = _one_error_line(capsys.readouterr().err)
    assert line.endswith(f"{bag}: the bag metadata is inconsistent: message count "
                         f"99999999999999999999 differs from the sum of the topics' 27001")
    assert sorted(p.name for p in tmp_path.iterdir()) == ['bag']
    with pytest.raises(bagio.BagError, match='the bag metadata is inconsistent'):
        bagio.inspect(bag)


@pytest.mark.parametrize('content, reason', [
    (b'\x00 not: [yaml\n', 'is not YAML'),
    (b'key: [unclosed\n', 'is not YAML (line 2)'),
    (b'- a list\n- of items\n', 'not a ROS parameters file: the document is list'),
    (b'', 'not a ROS parameters file: the document is empty'),
    (b'contact_detector:\n  threshold: 3\n', 'contact_detector: threshold: the section is int'),
    (b'contact_detector:\n  ros__parameters: 3\n', 'ros__parameters is not a mapping'),
])
@pytest.mark.ros
def test_a_node_refuses_a_params_file_that_is_not_ros_parameters(tmp_path, content, reason):
    params = tmp_path / 'params.yaml'
    params.write_bytes(content)
    result = subprocess.run(
        [sys.executable, '-c', 'import sys; from hade_impedance.nodes.contact_detector import '
         'main; sys.exit(main())', '--ros-args', '--params-file', str(params)],
        capture_output=True, text=True, timeout=30)
    assert result.returncode == 1
    line = _one_error_line(result.stderr)
    assert line.startswith('[FATAL] parameters file') and reason in line


@pytest.mark.ros
def test_process_and_terrain_graph_refuse_a_params_file_that_is_not_yaml(tmp_path, capsys):
    params = tmp_path / 'params.yaml'
    params.write_bytes(b'\x00garbage')
    assert main(['process', str(BAGS / 'hade_box'), '--out', str(tmp_path / 'o'),
                 '--params-file', str(params), '--quiet']) == 1
    assert 'is not YAML' in _one_error_line(capsys.readouterr().err)
    result = subprocess.run(
        [sys.executable, '-m', 'legged_terrain.cli.terrain_graph', '--source', 'none',
         '--params-file', str(params)], capture_output=True, text=True, timeout=30)
    assert result.returncode == 1 and 'is not YAML' in _one_error_line(result.stderr)


def test_terrain_graph_refuses_a_params_file_value_its_nodes_would_not_take(tmp_path):
    """Issue 19: rcl skips a parameter its node does not declare without a word."""
    params = tmp_path / 'params.yaml'
    params.write_text('hade_contact_detector:\n  ros__parameters:\n    threshold_sigmaa: 9.0\n',
                      encoding='utf-8')
    result = subprocess.run(
        [sys.executable, '-m', 'legged_terrain.cli.terrain_graph', '--source', 'none',
         '--params-file', str(params)], capture_output=True, text=True, timeout=30)
    assert result.returncode == 1
    assert 'node hade_contact_detector has no parameter threshold_sigmaa' in result.stderr
    assert '[FATAL]' in result.stderr and 'Traceback' not in result.stderr


def test_terrain_graph_refuses_a_params_file_value_its_command_line_replaces(tmp_path):
    # The file's bag is not the one played: --bag is; a file value that does not apply is said.
    params = tmp_path / 'params.yaml'
    params.write_text('hade_bag_replay:\n  ros__parameters:\n    bag: /elsewhere\n',
                      encoding='utf-8')
    bag = str(Path(__file__).resolve().parents[3] / 'bags' / 'hade_box')
    result = subprocess.run(
        [sys.executable, '-m', 'legged_terrain.cli.terrain_graph', '--source', 'bag', '--bag',
         bag, '--params-file', str(params)], capture_output=True, text=True, timeout=60)
    assert result.returncode == 1
    assert (f"hade_bag_replay.bag: '/elsewhere' does not apply (set again after the file: by "
            f"the command line?); the node has {bag!r}") in result.stderr
    assert 'Traceback' not in result.stderr


def test_terrain_graph_refuses_a_bag_of_another_robot():
    """Issue 19: a FROG-I bag replayed into the HADE graph ran with every sample dropped;
    process refused it already."""
    result = subprocess.run(
        [sys.executable, '-m', 'legged_terrain.cli.terrain_graph', '--robot', 'hade', '--bag',
         str(BAGS / 'frog_ps2')], capture_output=True, text=True, timeout=30)
    assert result.returncode == 1
    assert result.stderr.splitlines()[-1] == (
        "[FATAL] the bag has none of robot hade's foot force topics (/hade/foot_wrench): is it "
        'the right --robot?')


def test_terrain_graph_replays_the_bag_it_is_given_or_refuses_it(tmp_path):
    """Issue 19: --bag without --source bag was ignored: the graph ran on the simulator, its
    estimates read as the bag's."""
    command = [sys.executable, '-m', 'legged_terrain.cli.terrain_graph']
    result = subprocess.run([*command, '--source', 'simulator', '--bag', str(BAGS / 'hade_box')],
                            capture_output=True, text=True, timeout=30)
    assert result.returncode == 2
    assert 'replayed only with --source bag, not --source simulator' in result.stderr
    result = subprocess.run([*command, '--bag', str(tmp_path / 'absent')],   # implies bag
                            capture_output=True, text=True, timeout=30)
    assert result.returncode == 1
    assert _one_error_line(result.stderr) == (f'[FATAL] bag refused: {tmp_path / "absent"}: '
                                              'no such file or directory')


def test_ctrl_c_in_any_command_exits_130_with_one_line(monkeypatch, capsys):
    import legged_terrain.cli.info as info

    def interrupted(_args):
        raise KeyboardInterrupt

    monkeypatch.setattr(info, 'collect', lambda: interrupted(None))
    assert main(['info']) == 130
    assert _one_error_line(capsys.readouterr().err) == 'legged-terrain: interrupted by SIGINT'


@pytest.mark.parametrize('name,status', [('SIGINT', 130), ('SIGTERM', 143)])
def test_a_signal_turned_into_another_error_is_still_the_signal(monkeypatch, capsys, name,
                                                                  status):
    """A signal landing inside an extension module's import becomes that module's error
    (numpy: an ImportError): the command still says it was interrupted, with the signal's
    status, not 'internal error'."""
    import signal

    import legged_terrain.cli.info as info

    def import_interrupted():
        try:
            signal.raise_signal(getattr(signal, name))
        except BaseException:  # noqa: BLE001 - what a C extension's import does with it
            raise ImportError('PyCapsule_Import could not import module "datetime"') from None

    monkeypatch.setattr(info, 'collect', import_interrupted)
    assert main(['info']) == status
    assert _one_error_line(capsys.readouterr().err) == f'legged-terrain: interrupted by {name}'


def _before_line_1(err: str) -> bool:
    """Return whether a traceback is the interpreter's, before the script's first statement.

    Run as ``python scripts/legged-terrain`` (no launcher shebang to block the signal), a SIGINT
    between the interpreter's start and the script's first bytecode is raised 'line 0, in
    <module>': no line of the script had run to handle it.
    """
    lines = [line.strip() for line in err.strip().splitlines()]
    return (len(lines) == 3 and lines[0].startswith('Traceback') and lines[1].endswith(
        ', line 0, in <module>') and lines[2] == 'KeyboardInterrupt')


@pytest.mark.ros
@pytest.mark.slow
def test_ctrl_c_during_process_start_up_and_run_exits_130_without_traceback(tmp_path):
    # The six runs at once, each interrupted at its own delay after their common start.
    script = ROOT / 'scripts' / 'legged-terrain'
    delays_s = (0.1, 0.3, 0.6, 1.0, 1.5, 2.5)
    children = [subprocess.Popen(
        [sys.executable, str(script), 'process', str(BAGS / 'hade_box'), '--out',
         str(tmp_path / f'out{index}'), '--quiet'], stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True, env=dict(os.environ)) for index in range(6)]
    started = time.monotonic()
    for child, delay_s in zip(children, delays_s, strict=True):
        time.sleep(max(0.0, started + delay_s - time.monotonic()))
        child.send_signal(signal.SIGINT)
    for index, (child, delay_s) in enumerate(zip(children, delays_s, strict=True)):
        out = tmp_path / f'out{index}'
        _, err = child.communicate(timeout=60)
        if child.returncode == 0 or 'init_import_site' in err or _before_line_1(err):
            continue  # done before the signal came, or the interpreter itself still starting
        if child.returncode == -signal.SIGINT and not err:
            # The signal came as the interpreter exited, after the run had written its output
            # and rclpy had given the signal back: a complete bag, nothing lost.
            with bagio.BagReader(out) as reader:
                assert reader.topics['/hade/impedance'].count > 0
            continue
        assert child.returncode == 130, (delay_s, err)
        line = _one_error_line(err)
        assert line in ('legged-terrain: interrupted by SIGINT',
                        f'legged-terrain process: interrupted by SIGINT: nothing written to {out}'
                        ), (delay_s, err)
        assert not out.exists()
