"""classify collect/fit/predict for robots that are not FROG-I: no commands, one foot, counts."""

import json

import numpy as np
import pytest

from frog_terrain.dataset import read_feature_csv
from frog_terrain.features import StepWindowExtractor, config_from_parameters
from legged_terrain.cli.main import main
from legged_terrain.offline.collect import collect_bags, extractor_parameters
from legged_terrain.sources.telemetry import TelemetrySample

pytest.importorskip('rosbags')

NS = 1_000_000_000
QUAD_JOINTS = ('FR_hip', 'FR_thigh', 'FR_calf', 'FL_hip', 'FL_thigh', 'FL_calf')
PARAMS = """/**:
  ros__parameters:
    description: home_quad
    legs: [FR, FL]
    joint_names: [FR_hip, FR_thigh, FR_calf, FL_hip, FL_thigh, FL_calf]
    joints_per_leg: [3, 3]
    force_scale: [0.5]
    force_units: newtons
    force_threshold_n: 60.0
    use_commands: false
    window_mode: stance
    window_s: 1.0
"""


def _trace(legs, joints, seconds, seed, load_counts=200.0):
    """Return a trot of ``legs`` at 500 Hz: 0.8 s period, 0.4 s stances, legs half a period apart.

    Forces in counts (a stance reads ``load_counts`` with noise, the air 0 plus noise),
    positions and efforts (A) random around a walk. Returns stamps (n,), forces (n, legs),
    positions, efforts, commands (n, joints).
    """
    rng = np.random.default_rng(seed)
    n = int(seconds * 500)
    t = np.arange(n) / 500.0
    force = np.zeros((n, len(legs)))
    for i in range(len(legs)):
        phase = (t + 0.4 * i + 0.13) % 0.8
        force[:, i] = np.where(phase < 0.4, load_counts, 0.0) + rng.normal(0.0, 2.0, n)
    force = np.abs(force)
    position = rng.normal(0.0, 0.05, (n, len(joints)))
    effort = rng.normal(2.0, 0.5, (n, len(joints)))
    command = position + rng.normal(0.0, 0.02, (n, len(joints)))
    return NS + np.arange(n, dtype=np.int64) * 2_000_000, force, position, effort, command


def _write_bag(path, legs, joints, seconds=4.0, seed=0, commands=False, label=None):
    """Write a bag of ``_trace`` with the project's bag writer: no joint_commands unless asked."""
    from legged_terrain.bag import bagio
    stamps, force, position, effort, command = _trace(legs, joints, seconds, seed)
    sensor = [bagio.make_qos(reliable=True, depth=200)]
    with bagio.BagWriter(path) as writer:
        writer.add_topic('/joint_states', bagio.CONTRACT_TYPES['joint_states'], sensor)
        if commands:
            writer.add_topic('/joint_commands', bagio.CONTRACT_TYPES['joint_commands'], sensor)
        for leg in legs:
            writer.add_topic(f'/{leg}/foot_wrench', bagio.CONTRACT_TYPES['foot_wrench'], sensor)
        for i in range(len(stamps)):
            wrench = np.zeros((len(legs), 3))
            wrench[:, 2] = force[i]
            bagio.write_sample(writer, TelemetrySample(
                stamp_ns=int(stamps[i]), position=position[i], velocity=np.zeros(len(joints)),
                command=command[i], current=effort[i], force=wrench, command_valid=commands),
                joints, legs)
    return stamps, force, position, effort, command


def _direct(config, stamps, force, position, effort, command):
    """Return the rows of the extractor core fed the samples directly."""
    ex = StepWindowExtractor(config)
    rows = []
    for i in range(len(stamps)):
        rows += [r.values for r in ex.add_sample(int(stamps[i]), force[i], position[i],
                                                 command[i], effort[i]) if r.values is not None]
    return np.array(rows)


def test_collect_without_commands_with_a_params_file(tmp_path, capsys):
    bag = tmp_path / 'walk_sand'
    trace = _write_bag(bag, ('FR', 'FL'), QUAD_JOINTS, seed=1)
    params = tmp_path / 'quad.yaml'
    params.write_text(PARAMS)
    out = tmp_path / 'rows.csv'
    assert main(['classify', 'collect', str(bag), '--out', str(out), '--label', 'sand',
                 '--params-file', str(params)]) == 0
    table = read_feature_csv(out)
    config = config_from_parameters(extractor_parameters(params))
    # Only force and current features: the robot has no commands.
    assert table.names == config.names and config.feature_layout.groups == ('force', 'current')
    assert not any(n.startswith('error_') for n in table.names)
    assert 'current_FL_calf_max' in table.names
    assert table.groups == ('walk_sand',) * len(table.labels) and set(table.labels) == {'sand'}
    # The rows are the core's on the same samples: 4 s of trot, two legs, stance windows.
    expected = _direct(config, *trace)
    assert len(expected) >= 6
    np.testing.assert_array_equal(table.features, expected)
    # The moving leg's window: a 0.4 s stance of 200 counts (100 N at 0.5 N per count), then
    # 50 ms of air: mean (200 * 100 + 25 * ~1) / 226 ~ 88.6 N, ~200 samples above 60 N.
    for values in table.features:
        row = dict(zip(table.names, values, strict=True))
        leg = max(('FR', 'FL'), key=lambda g: row[f'force_{g}_mean'])
        assert 86.0 < row[f'force_{leg}_mean'] < 91.0
        assert 195 <= row[f'force_{leg}_count_above'] <= 202
    capsys.readouterr()


def test_collect_of_one_foot_leaves_out_the_others(tmp_path):
    bag = tmp_path / 'one_foot'
    stamps, force, position, effort, command = _write_bag(
        bag, ('rf',), ('rf_hip', 'rf_knee'), seed=2, commands=True)
    messages = []
    result = collect_bags([bag], label='PS1', progress=messages.append)
    layout = result.layout
    assert layout.legs == ('rf',) and layout.groups == ('force', 'error', 'current')
    assert result.omitted == ('feet lf, rh, lh: no /<leg>/foot_wrench in every bag',)
    assert any('left out feet lf, rh, lh' in m for m in messages)
    assert result.names[:5] == tuple(f'force_rf_{s}' for s in (
        'mean', 'std', 'min', 'max', 'count_above'))
    assert len(result.names) == 5 + 2 * 6 + 2 * 4
    assert result.drops['incomplete_sample'] == 0
    # FROG-I's window (2.2 s fixed) and FSR volts on the one leg: the core's rows.
    direct = _direct(config_from_parameters({'legs': ['rf']}), stamps, force, position,
                     effort, command)
    assert len(result.labels) == len(direct) >= 2
    np.testing.assert_array_equal(result.features, direct)


def test_fit_records_the_layout_and_predict_refuses_another(tmp_path, capsys):
    params = tmp_path / 'quad.yaml'
    params.write_text(PARAMS)
    bags = []
    for i in range(4):  # two walks on sand, two on rock
        bag = tmp_path / f'walk{i}'
        _write_bag(bag, ('FR', 'FL'), QUAD_JOINTS, seconds=2.0, seed=10 + i)
        bags.append(bag)
    tables = []
    for label, group in (('sand', bags[:2]), ('rock', bags[2:])):
        out = tmp_path / f'{label}.csv'
        assert main(['classify', 'collect', *map(str, group), '--out', str(out), '--label',
                     label, '--params-file', str(params)]) == 0
        tables.append(out.read_text().splitlines())
    table = tmp_path / 'all.csv'
    table.write_text('\n'.join(tables[0] + tables[1][1:]) + '\n')
    model = tmp_path / 'quad.npz'
    assert main(['classify', 'fit', str(table), '--model', str(model),
                 '--params-file', str(params)]) == 0
    capsys.readouterr()
    assert main(['classify', 'evaluate', str(table), '--cv', 'group', '--format',
                 'json']) == 0
    result = json.loads(capsys.readouterr().out)
    assert result['folds'] == 4
    # The shipped FROG-I model on this table: refused, one line naming what differs, nothing out.
    from frog_terrain.nodes.substrate_classifier import DEFAULT_MODEL
    assert main(['classify', 'predict', str(table), '--model', str(DEFAULT_MODEL)]) == 1
    captured = capsys.readouterr()
    assert captured.out == ''
    assert captured.err.count('\n') == 1 and 'legs rf, lf, rh, lh vs FR, FL' in captured.err
    # The model of another description, asked for by a parameters file: refused too.
    other = tmp_path / 'other.yaml'
    other.write_text(PARAMS.replace('home_quad', 'other_quad'))
    assert main(['classify', 'evaluate', str(table), '--model', str(model),
                 '--params-file', str(other)]) == 1
    captured = capsys.readouterr()
    assert captured.out == '' and captured.err.count('\n') == 1
    assert "description 'home_quad' vs 'other_quad'" in captured.err
    # Its own: accepted.
    assert main(['classify', 'evaluate', str(table), '--model', str(model),
                 '--params-file', str(params)]) == 0
    assert 'mean per-class accuracy' in capsys.readouterr().out
    assert main(['classify', 'predict', str(table), '--model', str(model)]) == 0
    assert len(capsys.readouterr().out.split()) == len(tables[0]) + len(tables[1]) - 2
    # Fitting this table for FROG-I's parameters: refused, no model written.
    frog = tmp_path / 'frog.yaml'
    frog.write_text('/**:\n  ros__parameters:\n    window_s: 2.2\n')
    assert main(['classify', 'fit', str(table), '--model', str(tmp_path / 'frog.npz'),
                 '--params-file', str(frog)]) == 1
    err = capsys.readouterr().err
    assert 'the table has none of the legs rf, lf, rh, lh' in err and err.count('\n') == 1
    assert not (tmp_path / 'frog.npz').exists()


def test_params_file_errors_are_one_line(tmp_path, capsys):
    bag = tmp_path / 'b'
    _write_bag(bag, ('FR', 'FL'), QUAD_JOINTS, seconds=1.0)
    bad = tmp_path / 'bad.yaml'
    for text, field in [(PARAMS.replace('joints_per_leg: [3, 3]', 'joints_per_leg: [2, 3]'),
                         'joints_per_leg'),
                        (PARAMS.replace('window_mode: stance', 'window_mode: never'),
                         'window_mode'),
                        ('just text', 'not a ROS parameters file'),
                        # a misspelt name in the node's own section: ROS would ignore it
                        (PARAMS + 'home_quad_feature_extractor:\n  ros__parameters:\n'
                         '    window_secs: 2.0\n', 'window_secs is no parameter')]:
        bad.write_text(text)
        out = tmp_path / 'rows.csv'
        assert main(['classify', 'collect', str(bag), '--out', str(out), '--label', 'x',
                     '--params-file', str(bad)]) == 1
        err = capsys.readouterr().err
        assert field in err and err.count('\n') == 1 and not out.exists()


def test_a_params_file_is_read_as_rcl_reads_it(tmp_path):
    # '2e0' is a double for rcl (YAML 1.2) and the nodes, a string for PyYAML's YAML 1.1 loader
    params = tmp_path / 'extractor.yaml'
    params.write_text('frog_feature_extractor:\n  ros__parameters:\n    window_s: 2e0\n')
    assert extractor_parameters(params) == {'window_s': 2.0}
