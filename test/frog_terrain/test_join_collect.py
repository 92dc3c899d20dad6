"""Joining the contract's topics by stamp, and collecting labelled rows from a bag."""

from pathlib import Path

import numpy as np
import pytest

from frog_terrain.dataset_sim import simulate_feature_table
from frog_terrain.errors import FrogTerrainError
from frog_terrain.features import NS_PER_S, ExtractorConfig, StepWindowExtractor
from frog_terrain.join import SampleJoiner
from frog_terrain.simulator import JOINT_NAMES, LEGS
from legged_terrain.offline.collect import collect_bags


def test_joiner_completes_in_any_arrival_order_and_counts_losses():
    j = SampleJoiner(('rf', 'lf'), ('rf_hip', 'lf_hip'))
    names = ['lf_hip', 'rf_hip', 'extra']
    assert j.add_force('rf', 10, 1.0) == []
    assert j.add_joint_command(10, names, [2.0, 1.0, 9.0]) == []
    assert j.add_force('lf', 10, 2.0) == []
    out = j.add_joint_state(10, names, [0.2, 0.1, 9.0], [20.0, 10.0, 9.0])
    assert len(out) == 1
    s = out[0]
    assert s.stamp_ns == 10
    np.testing.assert_array_equal(s.force_n, [1.0, 2.0])
    np.testing.assert_array_equal(s.position_rad, [0.1, 0.2])  # reordered by name
    np.testing.assert_array_equal(s.command_rad, [1.0, 2.0])
    np.testing.assert_array_equal(s.current_a, [10.0, 20.0])
    # Stamp 20 loses its lf force; stamp 30 completes: 20 is dropped and counted.
    j.add_force('rf', 20, 1.0)
    j.add_joint_state(20, names, [0, 0, 0], [0, 0, 0])
    j.add_joint_command(20, names, [0, 0, 0])
    for call in (lambda: j.add_force('rf', 30, 1.0), lambda: j.add_force('lf', 30, 1.0),
                 lambda: j.add_joint_command(30, names, [0, 0, 0])):
        assert call() == []
    assert len(j.add_joint_state(30, names, [0, 0, 0], [0, 0, 0])) == 1
    assert j.drops['incomplete_sample'] == 1
    # Missing joints, unknown legs and late messages are counted drops.
    assert j.add_joint_state(40, ['rf_hip'], [0.0], [0.0]) == []
    assert j.drops['missing_joint'] == 1
    assert j.add_force('xx', 40, 1.0) == []
    assert j.drops['unknown_leg'] == 1
    assert j.add_force('rf', 20, 1.0) == []
    assert j.drops['late_message'] == 1


ROOT = Path(__file__).resolve().parents[2]
PS3_BAG = ROOT / 'bags' / 'frog_ps3'
"""The sample bag of 6.5 s of FROG-I on PS3 with its ground truth (scripts/make_sample_bags.py)."""


def _bag_samples(bag):
    """Return the bag's samples as the extractor core takes them, in stamp order.

    Each: (stamp ns, foot forces (legs,) N, positions, commands, currents (joints,)), legs in
    ``LEGS`` and joints in ``JOINT_NAMES`` order, read field by field from the bag's messages.
    """
    from legged_terrain.bag import bagio

    parts = {}
    with bagio.BagReader(bag) as reader:
        for m in reader.messages(decode=True):
            msg = m.decoded
            if m.topic == '/ground_truth/terrain':
                continue
            stamp = msg.header.stamp.sec * NS_PER_S + msg.header.stamp.nanosec
            sample = parts.setdefault(stamp, {})
            if m.topic.endswith('/foot_wrench'):
                sample[m.topic.split('/')[1]] = msg.wrench.force.z
            else:
                by_name = dict(zip(msg.name, range(len(msg.name)), strict=True))
                picked = [by_name[j] for j in JOINT_NAMES]
                sample[m.topic] = np.asarray(msg.position)[picked]
                if m.topic == '/joint_states':
                    sample['current'] = np.asarray(msg.effort)[picked]
    return [(stamp, np.array([p[leg] for leg in LEGS]), p['/joint_states'],
             p['/joint_commands'], p['current']) for stamp, p in sorted(parts.items())]


def test_collect_from_bag_equals_the_core(tmp_path):
    result = collect_bags([PS3_BAG], label_topic='/ground_truth/terrain')
    assert len(result.labels) >= 3
    assert set(result.labels) == {'PS3'}
    # Same rows as the extractor core fed directly with the samples.
    ex = StepWindowExtractor(ExtractorConfig())
    direct = []
    for sample in _bag_samples(PS3_BAG):
        direct += [r for r in ex.add_sample(*sample) if r.values is not None]
    assert len(direct) == len(result.labels)
    np.testing.assert_allclose(result.features, np.array([r.values for r in direct]))
    flagged = collect_bags([PS3_BAG], label='mine')
    assert set(flagged.labels) == {'mine'}
    with pytest.raises(FrogTerrainError):
        collect_bags([PS3_BAG])
    with pytest.raises(FrogTerrainError, match='no label topic'):
        collect_bags([PS3_BAG], label_topic='/nope')
    with pytest.raises(FrogTerrainError):
        collect_bags([tmp_path / 'missing'], label='x')


def test_cli_collect(tmp_path, capsys):
    from legged_terrain.cli.main import main
    bag = PS3_BAG
    out = tmp_path / 'rows.csv'
    # The label given overrides the bag's ground truth (PS3).
    assert main(['classify', 'collect', str(bag), '--out', str(out), '--label', 'ESBR']) == 0
    lines = out.read_text().splitlines()
    assert lines[0].startswith('label,group,force_rf_mean')  # group: the bag of the row
    assert len(lines) >= 4 and all(line.startswith(f'ESBR,{bag.name},') for line in lines[1:])
    assert main(['classify', 'collect', str(bag), '--out', str(out)]) == 1
    capsys.readouterr()
    # Issue 19: a bag given twice (as its folder and its storage file) doubled its rows.
    storage = next(bag.glob('*.mcap'))
    assert main(['classify', 'collect', str(bag), str(storage), '--out',
                 str(tmp_path / 'twice.csv'), '--label', 'ESBR']) == 1
    assert f'bag {storage} is given twice (also as {bag})' in capsys.readouterr().err
    assert not (tmp_path / 'twice.csv').exists()


def test_cli_collect_refuses_a_topic_of_another_type(tmp_path, capsys):
    """Issue 19: a /joint_states of type std_msgs/String ended in 'internal error:
    AttributeError: ... has no attribute 'effort'', and a JointState --label-topic would too."""
    from legged_terrain.bag import bagio
    from legged_terrain.cli.main import main

    store = bagio.make_typestore()
    text = bytes(store.serialize_cdr(store.types['std_msgs/msg/String'](data='x'),
                                     'std_msgs/msg/String'))
    bag = tmp_path / 'strings'
    with bagio.BagWriter(bag, typestore=store) as writer:
        for topic in ('/joint_states', '/rf/foot_wrench'):
            writer.add_topic(topic, 'std_msgs/msg/String')
            writer.write(topic, 10**9, text)
    out = tmp_path / 'rows.csv'
    assert main(['classify', 'collect', str(bag), '--out', str(out), '--label', 'x']) == 1
    assert capsys.readouterr().err == (
        f'error: {bag}: topic /joint_states is std_msgs/msg/String, expected '
        'sensor_msgs/msg/JointState\n')
    assert main(['classify', 'collect', str(PS3_BAG), '--out', str(out),
                 '--label-topic', '/joint_states']) == 1
    assert 'expected legged_terrain_msgs/msg/TerrainGroundTruth' in capsys.readouterr().err
    assert not out.exists()


def test_simulated_table_has_the_asked_counts():
    t = simulate_feature_table({'ESBR': 5, 'PS4': 3}, seed=4, cycles_per_robot=1)
    assert t.labels == ('ESBR',) * 5 + ('PS4',) * 3
    assert t.features.shape == (8, 100) and np.isfinite(t.features).all()


def test_joiner_missing_leg_drops_every_sample_and_counts_it():
    j = SampleJoiner(('rf', 'lf'), ('rf_hip', 'lf_hip'), max_pending=5)
    names = ['rf_hip', 'lf_hip']
    for t in range(20):
        assert j.add_joint_state(t, names, [0.0, 0.0], [0.0, 0.0]) == []
        assert j.add_joint_command(t, names, [0.0, 0.0]) == []
        assert j.add_force('rf', t, 1.0) == []  # lf never arrives
    assert j.drops['incomplete_sample'] == 15  # bounded buffer: older stamps evicted, counted
