"""The seeds fused in the graph: FROG-I's legs get HADE's impedance estimator (issue 18, point 4).

The FROG-I description identifies each contact's impedance from the leg kinematics
(``penetration: planar`` with the knee negated), so ``legged-terrain process`` of a FROG-I bag
publishes ``/<leg>/impedance`` and the terrain estimate's stiffness fields are filled from the
FINAL estimates. Known answer: the simulator's ESBR is 15 times stiffer than its PS4 (Tab. 1
compliances 1.1e-5 and 1.7e-4 m/N), and the identified stiffness ranks them so.
"""

import math
from pathlib import Path
import statistics

import pytest

from legged_terrain.bag import bagio
from legged_terrain.cli.main import main

pytestmark = pytest.mark.ros

BAGS = Path(__file__).resolve().parents[3] / 'bags'
LEGS = ('rf', 'lf', 'rh', 'lh')


def _process(tmp_path: Path, bag: str) -> list[tuple[str, object]]:
    out = tmp_path / bag
    assert main(['process', str(BAGS / bag), '--out', str(out), '--quiet']) == 0
    with bagio.BagReader(out) as reader:
        return [(m.topic, m.decoded) for m in reader.messages(decode=True)]


def _finals(messages: list[tuple[str, object]]) -> list[object]:
    return [m for topic, m in messages if topic.endswith('/impedance')
            and m.status == m.STATUS_FINAL]


def test_frog_contacts_get_an_impedance_and_fill_the_terrain_estimate(tmp_path):
    messages = _process(tmp_path, 'frog_esbr')
    topics = {topic for topic, _ in messages}
    assert {f'/{leg}/impedance' for leg in LEGS} <= topics
    finals = _finals(messages)
    assert finals, 'no FROG-I contact got a FINAL impedance'
    # A FINAL estimate passed the judgement: a physical stiffness and damping.
    assert all(m.stiffness_n_per_m > 0.0 and m.damping_n_s_per_m >= 0.0 for m in finals)
    # An estimate that failed it is published as UNRELIABLE with its reason, never FINAL.
    ends = [m for topic, m in messages if topic.endswith('/impedance') and m.status != 0]
    assert all(m.reason for m in ends if m.status == m.STATUS_UNRELIABLE)
    # Every step classified after the first FINAL estimate carries the legs' stiffness.
    seen: list[float] = []
    classified_after = 0
    for topic, m in messages:
        if topic.endswith('/impedance') and m.status == m.STATUS_FINAL:
            seen.append(m.stiffness_n_per_m)
        elif topic == '/terrain/estimate' and m.leg and seen:
            classified_after += 1
            assert math.isfinite(m.stiffness_n_per_m) and math.isfinite(m.damping_n_s_per_m)
            assert min(seen) <= m.stiffness_n_per_m <= max(seen)
    assert classified_after >= 1


def test_the_identified_stiffness_ranks_a_firm_substrate_above_a_soft_one(tmp_path):
    firm = statistics.median(m.stiffness_n_per_m for m in _finals(_process(tmp_path,
                                                                           'frog_esbr')))
    soft = statistics.median(m.stiffness_n_per_m for m in _finals(_process(tmp_path,
                                                                           'frog_ps4')))
    assert firm > 2.0 * soft, (firm, soft)
