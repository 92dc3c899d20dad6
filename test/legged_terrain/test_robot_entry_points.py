"""Every entry point takes ``--robot NAME|PATH.yaml``: the papers' descriptions give exactly
today's node parameters and outputs, a bad description is one line and writes nothing, and the
generic quadruped is processed end to end from a bag written here."""

import dataclasses
import math
from pathlib import Path
import shutil

import numpy as np
import pytest
import yaml

from legged_terrain import graph
from legged_terrain.bag import bagio
from legged_terrain.cli.main import main

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parents[2]
ROBOTS = ROOT / 'robots'
BAGS = ROOT / 'bags'
PHASE_COLLIDING = 2


def _messages(path: Path) -> list[tuple[str, int, str]]:
    """Return the bag's messages but /diagnostics (wall-clock content), in bag order."""
    with bagio.BagReader(path) as reader:
        return [(m.topic, m.timestamp_ns, repr(m.decoded)) for m in reader.messages(decode=True)
                if m.topic != '/diagnostics']


def _parameters(node) -> dict:
    return {name: p.value for name, p in node.get_parameters_by_prefix('').items()}


@pytest.mark.parametrize('robot', ['hade', 'frog'])
def test_the_papers_descriptions_give_exactly_todays_node_parameters(rclpy_context, tmp_path,
                                                                      robot):
    # The description alone (a parameters file with nothing for these nodes) against
    # config/graph.yaml alone (the graph as it was before descriptions): every parameter of
    # every processing node is the same.
    unrelated = tmp_path / 'unrelated.yaml'
    unrelated.write_text('someone_else:\n  ros__parameters:\n    x: 1\n')
    spec = graph.ROBOTS[robot]
    before = dataclasses.replace(spec, description=None)
    for executable in spec.processing:
        ours = graph.build_node(spec, executable, context=rclpy_context, params_file=unrelated)
        theirs = graph.build_node(before, executable, context=rclpy_context)
        try:
            mine, before_values = _parameters(ours), _parameters(theirs)
            # the feature layout's 'description' names the robot now ('' = unnamed before)
            if 'description' in before_values:
                assert (mine.pop('description'), before_values.pop('description')) == (robot, '')
            assert mine == before_values, executable
        finally:
            ours.destroy_node()
            theirs.destroy_node()


def test_the_params_file_overrides_the_description_and_overrides_beat_both(rclpy_context,
                                                                          tmp_path):
    params = tmp_path / 'params.yaml'
    params.write_text('hade_contact_detector:\n  ros__parameters:\n    min_threshold_n: 7.5\n')
    node = graph.build_node('hade', 'contact_detector', context=rclpy_context,
                            params_file=params, overrides={'threshold_sigma': 9.0})
    try:
        values = _parameters(node)
        assert values['min_threshold_n'] == 7.5       # params file over the description's 2.0
        assert values['threshold_sigma'] == 9.0       # override over the description's 5.0
        assert values['initial_load_n'] == 98.1       # the description's, the file has none
    finally:
        node.destroy_node()


@pytest.mark.parametrize(('robot', 'bag'), [('hade', 'hade_box'), ('frog', 'frog_ps3')])
def test_process_with_a_description_path_gives_todays_output(tmp_path, robot, bag):
    mine = tmp_path / f'my_{robot}.yaml'
    shutil.copy(ROBOTS / f'{robot}.yaml', mine)
    default, given = tmp_path / 'default', tmp_path / 'given'
    assert main(['process', str(BAGS / bag), '--out', str(default), '--quiet']) == 0
    assert main(['process', str(BAGS / bag), '--robot', str(mine), '--out', str(given),
                 '--quiet']) == 0
    assert _messages(given) == _messages(default)


def test_classify_collect_with_a_description_path_gives_todays_table(tmp_path):
    default, given = tmp_path / 'default.csv', tmp_path / 'given.csv'
    bag = str(BAGS / 'frog_ps1')
    assert main(['classify', 'collect', bag, '--label', 'PS1', '--out', str(default)]) == 0
    assert main(['classify', 'collect', bag, '--label', 'PS1', '--robot',
                 str(ROBOTS / 'frog.yaml'), '--out', str(given)]) == 0
    assert given.read_text() == default.read_text()


def test_terrain_graph_builds_a_description_files_graph(rclpy_context):
    from legged_terrain.cli import terrain_graph

    args = terrain_graph._parse(['--robot', str(ROBOTS / 'generic_quadruped.yaml'),
                                 '--source', 'none'])
    nodes = terrain_graph.build(args, context=rclpy_context)
    try:
        assert [n.get_name() for n in nodes] == [
            'generic_quadruped_contact_detector', 'generic_quadruped_impedance_estimator',
            'generic_quadruped_gait_adapter']
        assert list(nodes[0].get_parameter('legs').value) == ['FR', 'FL', 'RR', 'RL']
        assert list(nodes[1].get_parameter('FR.displacement_link_lengths_m').value) == [
            0.213, 0.213]
    finally:
        graph.destroy(nodes)


def _bad_description(tmp_path: Path) -> Path:
    data = yaml.safe_load((ROBOTS / 'generic_quadruped.yaml').read_text())
    data['legs']['FR']['force']['axis'] = 'q'
    path = tmp_path / 'bad.yaml'
    path.write_text(yaml.safe_dump(data))
    return path


def _one_error_line(text: str, path: Path) -> None:
    lines = [line for line in text.splitlines() if 'error' in line]
    assert len(lines) == 1, text
    assert f'robot description {path}: legs.FR.force.axis: expected one of x, y, z, got ' \
           "'q'" in lines[0]
    assert 'Traceback' not in text


def test_a_bad_description_is_one_line_and_nothing_is_written(tmp_path, capsys):
    bad = _bad_description(tmp_path)
    out, table = tmp_path / 'out', tmp_path / 'rows.csv'
    assert main(['process', str(BAGS / 'hade_box'), '--robot', str(bad), '--out', str(out),
                 '--quiet']) == 1
    _one_error_line(capsys.readouterr().err, bad)
    assert main(['classify', 'collect', str(BAGS / 'frog_ps1'), '--label', 'x', '--robot',
                 str(bad), '--out', str(table)]) == 1
    _one_error_line(capsys.readouterr().err, bad)
    assert main(['demo', '--robot', str(bad)]) == 1
    _one_error_line(capsys.readouterr().err, bad)
    from legged_terrain.cli import terrain_graph
    with pytest.raises(SystemExit) as exit_info:
        terrain_graph._parse(['--robot', str(bad), '--source', 'none'])
    assert exit_info.value.code == 1
    _one_error_line(capsys.readouterr().err, bad)
    assert not out.exists() and not table.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ['bad.yaml']


def test_a_robot_without_a_simulator_has_no_demo_and_a_wrong_robot_no_output(tmp_path, capsys):
    assert main(['demo', '--robot', 'generic_quadruped']) == 1
    assert 'robot generic_quadruped has no simulator, so no demo' in capsys.readouterr().err
    out = tmp_path / 'out'
    assert main(['process', str(BAGS / 'hade_box'), '--robot', 'generic_quadruped', '--out',
                 str(out), '--quiet']) == 1
    err = capsys.readouterr().err
    assert "the bag has none of robot generic_quadruped's foot force topics" in err
    assert not out.exists()


# -- the generic quadruped, end to end -------------------------------------------------------

LEGS = ('FR', 'FL', 'RR', 'RL')
THIGH_M = CALF_M = 0.213


def _calf_angle(thigh: float, extension_m: float) -> float:
    """Return the calf angle (rad) that puts the foot ``extension_m`` below the hip."""
    return -math.acos((extension_m - THIGH_M * math.cos(thigh)) / CALF_M) - thigh


def write_quadruped_bag(path: Path, seed: int, topics: dict[str, str] | None = None,
                        duration_s: float = 4.9, rate_hz: float = 500.0, peak_n: float = 120.0,
                        stiffness_n_per_m: float = 6000.0, damping_n_s_per_m: float = 60.0,
                        axis: str = 'z', sign: int = 1,
                        n_per_count: float = 0.1) -> dict[str, int]:
    """Write a trotting 12-joint quadruped with raw-count foot sensors; return touchdowns per leg.

    Stand 1 s, then trot (period 0.8 s, stance 0.4 s; FR+RL swing first). Force in counts
    (``n_per_count`` N each) on wrench force ``axis`` times ``sign``, over an in-air level of
    its own per foot (3-15 N), noise 0.3 N; the other two force components carry a tangential
    force and a constant that the nodes must not read. A stance is a half sine of ``peak_n``,
    and the foot sinks into a Kelvin-Voigt ground, F = k x + b dx/dt (``stiffness_n_per_m``,
    ``damping_n_s_per_m``), which the thigh-calf kinematics of the description see.
    """
    rng = np.random.default_rng(seed)
    topics = topics or {leg: f'/{leg}/foot_wrench' for leg in LEGS}
    offsets = dict(zip(LEGS, rng.uniform(30.0, 150.0, size=4), strict=True))
    thigh, stand_extension = 0.8, THIGH_M * math.cos(0.8) + CALF_M * math.cos(0.8 - 1.6)
    touchdowns = dict.fromkeys(LEGS, 0)
    sinkage = dict.fromkeys(LEGS, 60.0 / stiffness_n_per_m)    # standing, at rest
    k, b, dt = stiffness_n_per_m, damping_n_s_per_m, 1.0 / rate_hz
    writer = bagio.BagWriter(path)
    writer.open()
    store = writer.typestore
    types = store.types
    qos = [bagio.make_qos(reliable=True, depth=200)]
    writer.add_topic('/joint_states', 'sensor_msgs/msg/JointState', qos)
    for leg in LEGS:
        writer.add_topic(topics[leg], 'geometry_msgs/msg/WrenchStamped', qos)
    names = [f'{leg}_{joint}' for leg in LEGS for joint in ('hip_joint', 'thigh_joint',
                                                            'calf_joint')]
    vector = types['geometry_msgs/msg/Vector3']
    for i in range(int(duration_s * rate_hz)):
        ns = 1_000_000_000 + round(i * 1e9 / rate_hz)
        stamp = types['builtin_interfaces/msg/Time'](sec=ns // 10**9, nanosec=ns % 10**9)
        positions = []
        for leg in LEGS:
            # in samples, so that each touchdown is one sample exactly
            start = int((1.0 if leg in ('FR', 'RL') else 1.4) * rate_hz)
            cycle, half = int(0.8 * rate_hz), int(0.4 * rate_hz)
            phase = (i - start) % cycle
            if i < start:
                force_n, lift = 60.0, 0.0                  # standing
            elif phase < half:
                force_n, lift = 0.0, 0.04 * math.sin(math.pi * phase / half)   # swing
            else:
                touchdowns[leg] += phase == half
                force_n, lift = peak_n * math.sin(math.pi * (phase - half) / half), 0.0
            sinkage[leg] = (b * sinkage[leg] + dt * force_n) / (b + dt * k)   # implicit Euler
            extension = stand_extension - lift + sinkage[leg]
            positions += [0.0, thigh, _calf_angle(thigh, extension)]
            reading_n = force_n + 0.1 * (offsets[leg] + rng.normal(0.0, 3.0))
            components = {'x': 0.3 * force_n, 'y': -40.0, 'z': 500.0}   # not the normal force
            components[axis] = sign * reading_n / n_per_count
            header = types['std_msgs/msg/Header'](stamp=stamp, frame_id=f'{leg}_foot')
            wrench = types['geometry_msgs/msg/WrenchStamped'](
                header=header, wrench=types['geometry_msgs/msg/Wrench'](
                    force=vector(**components), torque=vector(x=0.0, y=0.0, z=0.0)))
            writer.write(topics[leg], ns, bytes(store.serialize_cdr(
                wrench, 'geometry_msgs/msg/WrenchStamped')))
        state = types['sensor_msgs/msg/JointState'](
            header=types['std_msgs/msg/Header'](stamp=stamp, frame_id=''), name=names,
            position=np.asarray(positions), velocity=np.zeros(0), effort=np.zeros(0))
        writer.write('/joint_states', ns, bytes(store.serialize_cdr(
            state, 'sensor_msgs/msg/JointState')))
    writer.close()
    return touchdowns


def _touchdowns(out: Path) -> dict[str, int]:
    counts = dict.fromkeys(LEGS, 0)
    with bagio.BagReader(out) as reader:
        for m in reader.messages(decode=True):
            if m.topic.endswith('/contact') and m.decoded.phase == PHASE_COLLIDING:
                counts[m.decoded.leg] += 1
    return counts


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_the_generic_quadruped_is_processed_end_to_end(tmp_path, capsys, seed):
    bag = tmp_path / 'quadruped'
    truth = write_quadruped_bag(bag, seed)
    out = tmp_path / 'out'
    assert main(['process', str(bag), '--robot', 'generic_quadruped', '--out', str(out),
                 '--quiet']) == 0  # detected from its topics too: see the next test
    printed = capsys.readouterr()
    assert 'robot generic_quadruped:' in printed.out
    assert 'warning' not in printed.err   # every field of the description is applied
    assert _touchdowns(out) == truth
    with bagio.BagReader(out) as reader:
        topics = reader.topics
        impedances = [m.decoded for m in reader.messages(decode=True)
                      if m.topic.endswith('/impedance')]
    assert {f'/{leg}/impedance' for leg in LEGS} <= set(topics)
    assert '/gait/parameters' in topics
    final = [m.stiffness_n_per_m for m in impedances if m.status == 1]
    damping = [m.damping_n_s_per_m for m in impedances if m.status == 1]
    # The planar kinematics of the thigh and calf give the foot's sinking, and the counts are
    # read in newtons (scale_n_per_unit 0.1): k = 6000 N/m, b = 60 N s/m.
    assert len(final) >= 8
    assert float(np.median(final)) == pytest.approx(6000.0, rel=0.1)
    assert float(np.median(damping)) == pytest.approx(60.0, rel=0.2)


def _impedances(out: Path) -> list[tuple[str, int, int, float, float]]:
    with bagio.BagReader(out) as reader:
        return [(m.decoded.leg, m.decoded.status, m.decoded.touchdown_stamp.sec * 10**9
                 + m.decoded.touchdown_stamp.nanosec, m.decoded.stiffness_n_per_m,
                 m.decoded.damping_n_s_per_m) for m in reader.messages(decode=True)
                if m.topic.endswith('/impedance')]


def _generic_force_reading(path: Path, axis: str, sign: int, scale: float) -> Path:
    """Write the generic quadruped's description with every foot read on ``sign * axis``."""
    data = yaml.safe_load((ROBOTS / 'generic_quadruped.yaml').read_text())
    for leg in LEGS:
        data['legs'][leg]['force'].update(axis=axis, sign=sign, scale_n_per_unit=scale)
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


@pytest.mark.parametrize('seed', [3, 4])
def test_a_foot_on_minus_x_in_centinewtons_reads_as_the_same_foot_on_z_in_newtons(tmp_path,
                                                                                    seed):
    # legs.<leg>.force axis, sign and scale_n_per_unit are applied where the nodes read the
    # force (legged_terrain.ros.sensors.ForceReading): the same contacts and estimates.
    outs = {}
    for name, axis, sign, scale in (('z', 'z', 1, 1.0), ('minus_x', 'x', -1, 0.01)):
        bag = tmp_path / f'bag_{name}'
        truth = write_quadruped_bag(bag, seed, duration_s=3.0, axis=axis, sign=sign,
                                    n_per_count=scale)
        robot = _generic_force_reading(tmp_path / f'{name}.yaml', axis, sign, scale)
        outs[name] = tmp_path / f'out_{name}'
        assert main(['process', str(bag), '--robot', str(robot), '--out', str(outs[name]),
                     '--quiet']) == 0
        assert _touchdowns(outs[name]) == truth
    z, minus_x = _impedances(outs['z']), _impedances(outs['minus_x'])
    assert [e[:3] for e in z] == [e[:3] for e in minus_x] and any(e[1] == 1 for e in z)
    for a, b in zip(z, minus_x, strict=True):
        assert b[3:] == pytest.approx(a[3:], rel=1e-6)
    assert float(np.median([e[3] for e in z if e[1] == 1])) == pytest.approx(6000.0, rel=0.1)


def test_a_bag_of_the_generic_quadruped_is_recognised_and_remapped_topics_are_read(tmp_path,
                                                                                   capsys):
    bag = tmp_path / 'quadruped'
    write_quadruped_bag(bag, 5, duration_s=3.0)
    out = tmp_path / 'out'
    assert main(['process', str(bag), '--out', str(out), '--quiet']) == 0
    assert 'robot generic_quadruped:' in capsys.readouterr().out
    # the same robot whose driver publishes /sensors/<leg>/force: a description names them
    renamed = tmp_path / 'renamed'
    truth = write_quadruped_bag(renamed, 5, {leg: f'/sensors/{leg}/force' for leg in LEGS},
                                duration_s=3.0)
    data = yaml.safe_load((ROBOTS / 'generic_quadruped.yaml').read_text())
    for leg in LEGS:
        data['legs'][leg]['force']['topic'] = f'/sensors/{leg}/force'
    mine = tmp_path / 'mine.yaml'
    mine.write_text(yaml.safe_dump(data, sort_keys=False))
    out2 = tmp_path / 'out2'
    assert main(['process', str(renamed), '--robot', str(mine), '--out', str(out2),
                 '--quiet']) == 0
    assert _touchdowns(out2) == truth == _touchdowns(out)


def test_the_shipped_generic_quadruped_bag_is_processed(tmp_path, capsys):
    bag = BAGS / 'generic_quadruped'
    if not (bag / 'metadata.yaml').is_file():
        pytest.skip(f'{bag} is not there yet (written by scripts/make_sample_bags.py once the '
                    'generic quadruped generator lands)')
    out = tmp_path / 'out'
    assert main(['process', str(bag), '--robot', str(ROBOTS / 'generic_quadruped.yaml'),
                 '--out', str(out), '--quiet']) == 0
    truth = dict.fromkeys(LEGS, 0)
    for line in (bag / 'contacts_truth.csv').read_text().splitlines()[1:]:
        truth[line.split(',')[0]] += 1
    assert _touchdowns(out) == truth  # with the description's defaults (adaptive detection)


def test_demo_takes_a_description_path_that_names_a_simulator(tmp_path):
    from legged_terrain.cli import demo

    mine = tmp_path / 'my_hade.yaml'
    shutil.copy(ROBOTS / 'hade.yaml', mine)
    spec = demo._robot(str(mine))
    assert spec.simulator == 'hade_simulator' and spec.description.path == mine
    assert demo.DEMOS[spec.simulator] is demo._run_hade


@pytest.mark.parametrize(('robot', 'field', 'value', 'reason'), [
    ('hade', ('simulator',), 'frog_simulator',
     'simulator: frog_simulator simulates the legs rf, lf, rh, lh, the description has hade'),
    ('frog', ('classifier', 'model'), 'none',
     'robot frog has no feature_extractor, substrate_classifier in its graph'),
    ('hade', ('legs', 'hade', 'penetration'), {'method': 'none'},
     'robot hade has no impedance_estimator in its graph')])
def test_demo_refuses_a_description_its_simulator_cannot_demonstrate(tmp_path, capsys, robot,
                                                                     field, value, reason):
    """Issue 19: each ended in 'internal error: StopIteration' (or would have)."""
    data = yaml.safe_load((ROBOTS / f'{robot}.yaml').read_text())
    section = data
    for key in field[:-1]:
        section = section[key]
    section[field[-1]] = value
    mine = tmp_path / 'mine.yaml'
    mine.write_text(yaml.safe_dump(data, sort_keys=False))
    assert main(['demo', '--robot', str(mine)]) == 1
    err = capsys.readouterr().err
    assert reason in err and len(err.strip().splitlines()) == 1


def test_the_features_of_a_foot_on_minus_x_in_centinewtons_are_those_of_the_foot_on_z(tmp_path):
    # classify collect reads the force as the feature extractor node does (axis and sign), and
    # the layout's force_scale makes newtons of it: the same rows.
    tables = {}
    for name, axis, sign, scale in (('z', 'z', 1, 0.1), ('minus_x', 'x', -1, 0.01)):
        bag = tmp_path / name / 'walk'
        write_quadruped_bag(bag, 6, axis=axis, sign=sign, n_per_count=scale)
        robot = _generic_force_reading(tmp_path / f'{name}.yaml', axis, sign, scale)
        tables[name] = tmp_path / f'{name}.csv'
        assert main(['classify', 'collect', str(bag), '--robot', str(robot), '--label', 'x',
                     '--out', str(tables[name])]) == 0
    z, minus_x = (np.genfromtxt(tables[n], delimiter=',', names=True, dtype=None,
                                encoding='utf-8') for n in ('z', 'minus_x'))
    assert len(z) >= 8 and z.dtype.names == minus_x.dtype.names
    for column in z.dtype.names:
        if z.dtype[column].kind == 'f':
            np.testing.assert_allclose(minus_x[column], z[column], rtol=1e-9, atol=1e-9)
        else:
            assert (minus_x[column] == z[column]).all(), column


def test_a_planned_process_reads_the_description_before_the_parameters_file(tmp_path):
    detector = graph.launch_plan('generic_quadruped', 'none')[0]
    written = detector.description_file(tmp_path)
    assert detector.ros_args('/p.yaml', written) == [
        '--ros-args', '-r', '__node:=generic_quadruped_contact_detector',
        '--params-file', str(written), '--params-file', '/p.yaml']
    assert yaml.safe_load(written.read_text()) == {
        'generic_quadruped_contact_detector': {'ros__parameters': {
            'legs': ['FR', 'FL', 'RR', 'RL'], 'force_scale': [0.1], 'initial_phase': 'auto',
            'mode': 'adaptive'}}}


def test_a_classifier_trained_for_the_generic_quadruped_runs_in_its_graph(tmp_path, capsys):
    # Two surfaces, two walks each: collect through the description, evaluate leaving one walk
    # out, fit, name the model in a copy of the description, and classify a third walk.
    surfaces = {'soft': (70.0, 2000.0), 'hard': (140.0, 9000.0)}
    tables = []
    for (label, (peak, k)), seeds in zip(surfaces.items(), ((1, 2), (3, 4)), strict=True):
        bags = []
        for seed in seeds:  # each walk its own in-air levels and noise
            bags.append(tmp_path / f'{label}_{seed}')
            write_quadruped_bag(bags[-1], seed, peak_n=peak, stiffness_n_per_m=k)
        tables.append(tmp_path / f'{label}.csv')
        assert main(['classify', 'collect', *map(str, bags), '--robot', 'generic_quadruped',
                     '--label', label, '--out', str(tables[-1])]) == 0
    rows = tmp_path / 'rows.csv'
    lines = [line for table in tables for line in table.read_text().splitlines()]
    rows.write_text('\n'.join([lines[0], *(x for x in lines[1:] if x != lines[0])]) + '\n')
    assert main(['classify', 'evaluate', str(rows), '--cv', 'group']) == 0
    model = tmp_path / 'quadruped_model.npz'
    assert main(['classify', 'fit', str(rows), '--model', str(model)]) == 0
    data = yaml.safe_load((ROBOTS / 'generic_quadruped.yaml').read_text())
    data['classifier']['model'] = model.name  # relative to the description's folder
    mine = tmp_path / 'my_quadruped.yaml'
    mine.write_text(yaml.safe_dump(data, sort_keys=False))
    walk, out = tmp_path / 'walk', tmp_path / 'out'
    write_quadruped_bag(walk, 9, peak_n=140.0, stiffness_n_per_m=9000.0)
    capsys.readouterr()
    assert main(['process', str(walk), '--robot', str(mine), '--out', str(out), '--quiet']) == 0
    with bagio.BagReader(out) as reader:
        estimates = [m.decoded for m in reader.messages(decode=True)
                     if m.topic == '/terrain/estimate']
    assert estimates and estimates[-1].label == 'hard'
