"""Every subcommand, fed bad inputs in-process: an exit status of 1 or 2, one line, no traceback.

Bad inputs of every kind (issue #19): missing files, folders instead of files, empty files,
random bytes (seeded), text that is not UTF-8, wrong numbers, NaN, inf, negative and huge
values of numeric options, unknown options, outputs that are inputs. The command runs through
``legged_terrain.cli.main.main(argv)`` as the installed script does; argparse's errors exit
with 2 (SystemExit), ours return 1 (or 2 where a command documents it). Every subcommand that
``legged-terrain --help`` lists must have cases here.
"""

import argparse
from pathlib import Path
import shutil

import numpy as np
import pytest
from support.bags import read_records, write_records

from legged_terrain.cli.main import build_parser, main

pytestmark = pytest.mark.ros  # bag play and process start rclpy before they refuse

ROOT = Path(__file__).resolve().parents[1]
SAMPLE_BAG = ROOT / 'bags' / 'hade_box'
NUMBERS = ('nan', 'inf', '-inf', '-1', '0', '1e308', '-1e308', 'abc', '')


@pytest.fixture(scope='module')
def files(tmp_path_factory) -> dict[str, str]:
    """Write the bad (and a few good) input files once; return their paths by name."""
    root = tmp_path_factory.mktemp('fuzz')
    rng = np.random.default_rng(19)
    paths: dict[str, Path] = {
        'missing': root / 'absent.csv', 'folder': root / 'folder', 'empty': root / 'empty.csv',
        'random': root / 'random.bin', 'latin1': root / 'latin1.csv',
        'huge': root / 'huge.csv', 'features': root / 'features.csv',
        'header_only': root / 'header.csv', 'contacts_text': root / 'text.csv',
        'not_yaml': root / 'params.yaml', 'yaml_list': root / 'list.yaml',
        'model_random': root / 'model.npz', 'bag': root / 'bag',
        'bag_bad_counts': root / 'bag_counts', 'random_mcap': root / 'random.mcap',
    }
    paths['folder'].mkdir()
    paths['empty'].write_bytes(b'')
    paths['random'].write_bytes(rng.bytes(4096))
    paths['random_mcap'].write_bytes(b'\x89MCAP0\r\n' + rng.bytes(4096))
    paths['model_random'].write_bytes(b'PK\x03\x04' + rng.bytes(2048))
    paths['latin1'].write_bytes('label,force_mean\nsäbel,1.0\n'.encode('latin-1'))
    paths['header_only'].write_text('label,force_mean,error_mean\n', encoding='utf-8')
    paths['contacts_text'].write_text('t,force,delta\na,b,c\n1,x,2\n', encoding='utf-8')
    rows = [f'{"AB"[i % 2]},{i + 0.5 * (i % 2)},{2 * i}' for i in range(12)]
    paths['features'].write_text('label,force_mean,error_mean\n' + '\n'.join(rows) + '\n',
                                 encoding='utf-8')
    paths['huge'].write_text('label,force_mean,error_mean\n' + '\n'.join(
        f'{"AB"[i % 2]},{1e308 if i % 3 else -1e308},{i}' for i in range(12)) + '\n',
        encoding='utf-8')
    paths['not_yaml'].write_bytes(b'\x00\x01 not: [yaml\n')
    paths['yaml_list'].write_text('- 1\n- 2\n', encoding='utf-8')
    shutil.copytree(SAMPLE_BAG, paths['bag'])
    shutil.copytree(SAMPLE_BAG, paths['bag_bad_counts'])
    metadata = paths['bag_bad_counts'] / 'metadata.yaml'
    metadata.write_text(metadata.read_text(encoding='utf-8').replace(
        'message_count: 9000', 'message_count: -1', 1), encoding='utf-8')
    paths['out'] = root / 'out'
    return {name: str(path) for name, path in paths.items()}


def _cases(f: dict[str, str]) -> list[list[str]]:
    """Return the bad command lines, by subcommand."""
    cases: list[list[str]] = [['--no-such-option'], ['no-such-command']]
    cases += [['info', '--format', 'xml'], ['info', '--bogus']]
    # identify
    for name in ('missing', 'folder', 'empty', 'random', 'latin1', 'header_only',
                 'contacts_text', 'features'):
        cases.append(['identify', f[name]])
    for option in ('--rate', '--forgetting-factor', '--threshold', '--convergence-band',
                   '--debounce'):
        cases += [['identify', f['features'], option, value] for value in NUMBERS]
    cases += [['identify', f['features'], '-o', f['features']],
              ['identify', f['features'], '-o', f['folder']],
              ['identify', f['features'], '--format', 'xml']]
    # classify
    for action in ('fit', 'predict', 'evaluate'):
        model = ['--model', f['out'] + '.npz'] if action != 'evaluate' else []
        for name in ('missing', 'folder', 'empty', 'random', 'latin1', 'header_only', 'huge'):
            cases.append(['classify', action, f[name], *model])
    cases += [['classify', 'fit', f['features'], '--model', f['features']],
              ['classify', 'fit', f['features'], '--model', f['folder']],
              ['classify', 'predict', f['features'], '--model', f['model_random']],
              ['classify', 'predict', f['features'], '--model', f['random']],
              ['classify', 'predict', f['features'], '--model', f['missing']],
              ['classify', 'collect', f['missing'], '--out', f['out'] + '.csv', '--label', 'A'],
              ['classify', 'collect', f['random_mcap'], '--out', f['out'] + '.csv',
               '--label', 'A'],
              ['classify', 'collect', f['bag'], '--out', f['bag'] + '/x.csv', '--label', 'A'],
              ['classify', 'collect', f['bag'], '--out', f['out'] + '.csv'],
              ['classify', 'bogus']]
    for option in ('--k', '--m', '--cv', '--seed'):
        cases += [['classify', 'evaluate', f['features'], option, value] for value in NUMBERS
                  if not (option == '--seed' and value in ('-1', '0'))]
    cases += [['classify', 'fit', f['features'], '--model', f['out'] + '.npz', '--m', '1000'],
              ['classify', 'evaluate', f['features'], '--m', '1000'],
              ['classify', 'fit', f['features'], '--model', f['out'] + '.npz', '--k', '1000'],
              ['classify', 'fit', f['features'], '--model', f['out'] + '.npz', '--weight', 'x'],
              ['classify', 'fit', f['features'], '--model', f['out'] + '.npz',
               '--weight', 'force=nan'],
              ['classify', 'fit', f['features'], '--model', f['out'] + '.npz',
               '--weight', 'force=-1']]
    # bag
    for name in ('missing', 'folder', 'empty', 'random', 'random_mcap', 'bag_bad_counts'):
        cases.append(['bag', 'info', f[name]])
    for name in ('missing', 'folder', 'random_mcap'):
        cases.append(['bag', 'play', f[name]])
    cases += [['bag', 'play', f['bag'], '--rate', value] for value in NUMBERS + ('1000',)]
    cases += [['bag', 'play', f['bag'], '--start-offset', value]
              for value in ('nan', 'inf', '-5', '1e308', 'abc')]
    cases += [['bag', 'play', f['bag'], '--remap', '/joint_states:=bad//name'],
              ['bag', 'play', f['bag'], '--remap', '/joint_states:=/joint_commands'],
              ['bag', 'play', f['bag'], '--topics', '/nope'],
              ['bag', 'play', f['bag'], '--start-offset', '100'],
              ['bag', 'play', ''], ['bag', 'record', '-o', ''],
              ['bag', 'play', f['missing'] + ' #1']]
    cases += [['bag', 'record', '--storage', 'zip'], ['bag', 'record', '--bogus'],
              ['bag', 'bogus']]
    # process
    for name in ('missing', 'folder', 'empty', 'random', 'random_mcap'):
        cases.append(['process', f[name], '--out', f['out'] + '_p'])
    cases += [['process', f['bag'], '--out', f['bag']],
              ['process', f['bag'], '--out', f['folder']],
              ['process', f['bag'], '--out', f['out'] + '_p', '--csv', f['bag']],
              ['process', f['bag'], '--out', f['out'] + '_p', '--csv', f['out'] + '_p'],
              ['process', f['bag'], '--out', f['out'] + '_p', '--csv', f['features']],
              ['process', f['bag'], '--out', f['features'] + '/out'],
              ['process', f['bag'], '--out', f['out'] + '_p', '--params-file', f['not_yaml']],
              ['process', f['bag'], '--out', f['out'] + '_p', '--params-file', f['yaml_list']],
              ['process', f['bag'], '--out', f['out'] + '_p', '--params-file', f['missing']],
              ['process', f['bag'], '--out', f['out'] + '_p', '--params-file', f['folder']],
              ['process', f['bag'], '--out', f['out'] + '_p', '--robot', 'dog'],
              ['process', f['bag']]]
    # report
    for name in ('missing', 'folder', 'empty', 'random', 'random_mcap'):
        cases.append(['report', f[name], '--out', f['out'] + '_r'])
    cases += [['report', f['bag'], '--out', f['bag']],
              ['report', f['bag'], '--out', f['bag'] + '/plots'],
              ['report', f['bag'], '--out', f['features']]]
    # reproduce (every case refused before a reproduction starts)
    for option in ('--experiments', '--repetitions', '--jobs', '--seed'):
        cases += [['reproduce', 'hade', option, value] for value in NUMBERS + ('1e9',)
                  if not (option == '--seed' and value == '0')]
    for option in ('--per-class', '--cv', '--seed'):
        cases += [['reproduce', 'frog', option, value] for value in NUMBERS + ('1000000000',)
                  if not (option == '--seed' and value in ('0', '1000000000'))]
    cases += [['reproduce', 'hade', '--out', f['features']],
              ['reproduce', 'frog', '--out', f['features']],
              ['reproduce', 'frog', '--write-model', f['folder']], ['reproduce', 'ice']]
    # demo (refused before the simulators start)
    cases += [['demo', '--hade-experiments', value] for value in NUMBERS + ('1000000',)]
    cases += [['demo', '--frog-duration-s', value] for value in NUMBERS]
    cases += [['demo', '--seed', value] for value in ('-1', 'nan', str(2**64))]
    cases += [['demo', '--grounds', 'ice'], ['demo', '--robot', 'dog'], ['demo', '--bogus']]
    return cases


def _subcommands() -> set[str]:
    parser = build_parser()
    action = next(a for a in parser._actions  # noqa: SLF001 - argparse's own listing
                  if isinstance(a, argparse._SubParsersAction))  # noqa: SLF001
    return set(action.choices)


def _is_error(line: str) -> bool:
    """Return whether a line of stderr reports an error (ours, argparse's, a node's FATAL)."""
    return 'error' in line.lower() or line.startswith('[FATAL]')


def test_every_subcommand_has_fuzz_cases(files):
    covered = {argv[0] for argv in _cases(files)}
    assert _subcommands() <= covered


def test_bad_inputs_give_one_line_errors_and_no_traceback(files, capfd):
    failures = []
    for argv in _cases(files):
        try:
            status = main(argv)
        except SystemExit as exit_:
            status = exit_.code
        out, err = capfd.readouterr()
        lines = [line for line in err.splitlines() if line.strip()]
        problem = None
        if status not in (1, 2):
            problem = f'exit status {status!r}'
        elif 'Traceback' in err or 'Warning' in err:
            problem = 'traceback or warning on stderr'
        elif not lines or not _is_error(lines[-1]):
            problem = 'no error line at the end of stderr'
        elif status == 1 and sum(map(_is_error, lines)) != 1:
            problem = 'more than one error line'
        if problem:
            failures.append(f'{argv}: {problem}\n{err[-600:]}')
    assert not failures, f'{len(failures)} bad cases:\n' + '\n'.join(failures)


def test_inputs_named_as_outputs_are_untouched(files):
    before = {name: Path(files[name]).read_bytes() for name in ('features',)}
    bag_files = sorted(p.name for p in Path(files['bag']).iterdir())
    for argv in _cases(files):
        try:
            main(argv)
        except SystemExit:
            pass
    assert Path(files['features']).read_bytes() == before['features']
    assert sorted(p.name for p in Path(files['bag']).iterdir()) == bag_files


@pytest.mark.parametrize('topic', ['/joint_states', '/hade/foot_wrench',
                                   '/ground_truth/terrain'])
def test_process_of_a_sqlite3_bag_with_a_corrupt_message_counts_it(tmp_path, capfd, topic):
    """One message cut to 10 bytes in a sqlite3 bag: exit 0, the drop reported, no traceback;
    a copied topic's corrupt message (the ground truth) is left out, reported too."""
    from legged_terrain.bag import bagio

    topics, messages = read_records(ROOT / 'bags' / 'hade_rigid')
    index = [i for i, m in enumerate(messages) if m[0] == topic]
    i = index[len(index) // 2]
    messages[i] = (messages[i][0], messages[i][1], messages[i][2][:10])
    bag = tmp_path / 'corrupt'
    write_records(bag, topics, messages, storage='sqlite3')
    capfd.readouterr()
    status = main(['process', str(bag), '--out', str(tmp_path / 'out'), '--quiet'])
    out, err = capfd.readouterr()
    assert 'Traceback' not in out + err
    assert status == 0, err
    assert 'malformed' in out + err, out + err
    with bagio.BagReader(tmp_path / 'out') as reader:
        assert reader.topics
