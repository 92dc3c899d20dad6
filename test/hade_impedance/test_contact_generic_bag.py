"""The generic quadruped's sample bag: its topics, and contacts detected from it with the
adaptive defaults against the truth stored beside it."""

import csv
import math
from pathlib import Path

import numpy as np
import pytest

from hade_impedance.contact import EV_LIFTOFF, EV_TOUCHDOWN, ContactConfig, ContactDetector
from hade_impedance.foot_force_traces import score_contacts
from legged_terrain.bag import bagio
from legged_terrain.ros.cdr import foot_force_from_cdr, joint_state_from_cdr

BAG = Path(__file__).resolve().parents[2] / 'bags' / 'generic_quadruped'
LEGS = ('FR', 'FL', 'RR', 'RL')

pytestmark = pytest.mark.skipif(not BAG.is_dir(), reason='bags/generic_quadruped is missing')


def _truth() -> dict[str, list[tuple[float, float]]]:
    out: dict[str, list[tuple[float, float]]] = {leg: [] for leg in LEGS}
    with (BAG / 'contacts_truth.csv').open() as stream:
        for row in csv.DictReader(stream):
            out[row['leg']].append((float(row['touchdown_s']), float(row['liftoff_s'])))
    return out


def test_the_bag_holds_the_generic_contract():
    info = bagio.inspect(BAG)
    topics = {t.name: t for t in info.topics}
    assert set(topics) == {'/joint_states', *(f'/{leg}/foot_wrench' for leg in LEGS)}
    assert topics['/FR/foot_wrench'].msgtype == 'geometry_msgs/msg/WrenchStamped'
    assert 10.0 <= info.duration_s <= 20.0
    assert sum(f.stat().st_size for f in BAG.iterdir()) < 2_000_000
    with bagio.BagReader(BAG) as reader:
        message = next(reader.messages(['/joint_states']))
        state = reader.deserialize(message.data, 'sensor_msgs/msg/JointState')
    _, names, positions, efforts = joint_state_from_cdr(message.data)
    assert names == [f'{leg}_{j}_joint' for leg in LEGS for j in ('hip', 'thigh', 'calf')]
    assert len(positions) == len(state.velocity) == 12 and len(efforts) == 0
    assert not any(name.endswith('joint_commands') for name in topics)


def test_adaptive_defaults_find_the_truth_in_the_bag():
    streams: dict[str, list[tuple[int, float]]] = {leg: [] for leg in LEGS}
    with bagio.BagReader(BAG) as reader:
        for message in reader.messages([f'/{leg}/foot_wrench' for leg in LEGS]):
            streams[message.topic.split('/')[1]].append(foot_force_from_cdr(message.data))
    truth = _truth()
    total = None
    for leg in LEGS:
        det = ContactDetector(ContactConfig(mode='adaptive'))
        td: list[float] = []
        lo: list[float] = []
        for ns, counts in streams[leg]:
            ev = det.step(ns * 1e-9, counts)
            if ev == EV_TOUCHDOWN:
                td.append(det.touchdown_t)
                lo.append(math.nan)
            elif ev == EV_LIFTOFF and td:
                lo[-1] = det.liftoff_t
        # The in-air reading is non-zero, in counts (0.1 N each), and different per foot.
        assert abs(det.offset_n) > 20.0
        true_td, true_lo = (np.array(x) for x in zip(*truth[leg], strict=True))
        score = score_contacts(true_td, true_lo, np.array(td), np.array(lo))
        total = score if total is None else total + score
    assert total.true_contacts >= 60
    assert total.recall >= 0.98 and total.precision >= 0.98
    assert np.median(np.abs(total.touchdown_errors_s)) <= 0.01


def test_process_identifies_the_ground_the_bag_was_made_on(tmp_path):
    # The bag's legs sink into the stiff surface of foot_force_traces (k 20,000 N/m, b 100 N s/m)
    # and its feet are read through a 20 ms hold, which shows the touchdown (delta = 0) only to
    # within the hold while the foot lands at 0.75 m/s: the description's offset regressor
    # takes that up (the paper's form left about half of the FINAL estimates > 25 % off).
    from hade_impedance.foot_force_traces import SURFACES
    from legged_terrain.cli.main import main

    out = tmp_path / 'out'
    assert main(['process', str(BAG), '--out', str(out), '--quiet']) == 0
    with bagio.BagReader(out) as reader:
        estimates = [m.decoded for m in reader.messages(decode=True)
                     if m.topic.endswith('/impedance')]
    k = np.array([e.stiffness_n_per_m for e in estimates if e.status == 1])
    b = np.array([e.damping_n_s_per_m for e in estimates if e.status == 1])
    ground = SURFACES['stiff']
    assert len(k) >= 0.8 * len(estimates)
    assert float(np.median(k)) == pytest.approx(ground.stiffness_n_per_m, rel=0.05)
    assert float(np.median(b)) == pytest.approx(ground.damping_n_s_per_m, rel=0.2)
    assert np.mean(np.abs(k / ground.stiffness_n_per_m - 1.0) > 0.25) < 0.1


def test_classify_collect_finds_the_steps_of_the_raw_bag(tmp_path, capsys):
    # Feet whose in-air reading is unknown and drifts, read through a 20 ms hold: fixed force
    # thresholds found 3 of its 72 touchdowns ('no labelled step window'); with --robot the
    # touchdowns come from the description's contact detector, as the live graph's do.
    from frog_terrain.dataset import read_feature_csv
    from legged_terrain.cli.main import main

    out = tmp_path / 'rows.csv'
    assert main(['classify', 'collect', str(BAG), '--robot', 'generic_quadruped', '--label',
                 'floor', '--out', str(out)]) == 0
    table = read_feature_csv(out)
    stances = sum(1 for legs in _truth().values() for _ in legs)
    assert len(table.labels) >= 0.8 * stances
    assert set(table.labels) == {'floor'}
