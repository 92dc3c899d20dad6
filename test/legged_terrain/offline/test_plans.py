"""The joins planned over whole columns release what the real joins release, when they do.

``join_releases`` is checked against ``hade_impedance.join.StampJoin`` itself over random
arrival orders of the two streams (late partners included: then the join drops parts and the
plan must refuse). The plans are used on the clean sample bags (``stats['batched']``) and not on
a bag whose streams are not clean, and either way the output is the general path's (the
equivalence runs of test/legged_terrain/cli/test_cli_process.py cover every sample bag and bad
input).
"""

from pathlib import Path

import numpy as np
import pytest
from support.bags import read_records, write_records

from hade_impedance.join import StampJoin
from legged_terrain.bag import bagio
from legged_terrain.offline.hade import join_releases
from legged_terrain.offline.process import process

BAGS = Path(__file__).resolve().parents[3] / 'bags'
WINDOW_NS = 1_000


def _arrivals(rng: np.random.Generator, n: int, lag: int) -> tuple[np.ndarray, np.ndarray]:
    """Return delivery positions of force and joint parts: each stream in stamp order, the
    joint stream up to ``lag`` stamps behind or ahead of the force stream."""
    shift = rng.integers(-lag, lag + 1, n).cumsum() % (lag + 1)
    force_key = np.arange(n) * 2.0
    joint_key = np.sort((np.arange(n) + shift) * 2.0 + 1.0)
    keys = np.concatenate([force_key, joint_key])
    position = np.empty(2 * n, dtype=np.int64)
    position[np.argsort(keys, kind='stable')] = np.arange(2 * n)
    return position[:n], position[n:]


def _join(force_at: np.ndarray, joint_at: np.ndarray, stamps: np.ndarray) -> list[int] | None:
    """Run the real StampJoin over the deliveries; released per delivery, None if it drops."""
    join = StampJoin(WINDOW_NS)
    parts = sorted([(p, 'force', s) for p, s in zip(force_at.tolist(), stamps.tolist(),
                                                    strict=True)]
                   + [(p, 'disp', s) for p, s in zip(joint_at.tolist(), stamps.tolist(),
                                                     strict=True)])
    released = []
    for _, kind, stamp in parts:
        if join.add(kind, stamp, 0.0) is not None or join.expire():
            return None
        released.append(len(join.release()))
    return released


@pytest.mark.parametrize('seed', range(6))
@pytest.mark.parametrize('lag', [0, 3, 25, 40])
def test_join_releases_is_what_the_stamp_join_releases(seed, lag):
    rng = np.random.default_rng(seed)
    n = 300
    stamps = np.cumsum(rng.integers(20, 60, n)).astype(np.int64)
    force_at, joint_at = _arrivals(rng, n, lag)
    expected = _join(force_at, joint_at, stamps)
    got = join_releases(force_at, joint_at, stamps, WINDOW_NS)
    if expected is None:
        assert got is None     # the join drops a part: no plan
    else:
        assert got is not None and got.tolist() == expected
    if lag == 0:
        assert expected is not None and sum(expected) == n


def _run(tmp_path: Path, bag: Path, name: str, method: str, fast: bool) -> tuple[dict, list]:
    out = tmp_path / name
    stats = process(str(bag), str(out), progress=False, method=method, fast=fast)
    with bagio.BagReader(out) as reader:
        messages = [(m.topic, m.timestamp_ns, repr(m.decoded))
                    for m in reader.messages(decode=True) if m.topic != '/diagnostics']
    return stats, messages


@pytest.mark.ros
@pytest.mark.parametrize('name, nodes', [
    ('hade_rigid', ['hade_impedance_estimator']),
    ('frog_esbr', ['frog_feature_extractor', 'frog_impedance_estimator'])])
def test_the_plans_are_used_on_clean_bags(tmp_path, name, nodes):
    """Their output equals the general path's: test_cli_process.py compares every sample bag."""
    stats = process(str(BAGS / name), str(tmp_path / 'out'), progress=False, method='columns')
    assert sorted(stats['batched']) == nodes and stats['drops'] == {}


@pytest.mark.ros
def test_a_joint_state_stream_with_a_late_message_is_not_planned(tmp_path):
    topics, messages = read_records(BAGS / 'hade_rigid')
    states = [i for i, m in enumerate(messages) if m[0] == '/joint_states']
    # One joint state recorded 0.3 s late (its stamp kept): past the join window of 0.1 s.
    i = states[len(states) // 2]
    topic, stamp, data = messages.pop(i)
    messages.insert(i + 1800, (topic, stamp + 300_000_000, data))
    bag = tmp_path / 'late'
    write_records(bag, topics, messages)
    planned, planned_out = _run(tmp_path, bag, 'columns', 'columns', True)
    general, general_out = _run(tmp_path, bag, 'general', 'rosbags', False)
    assert planned['batched'] == []
    assert planned['drops'] == general['drops']
    assert planned['drops']['hade_impedance_estimator']
    assert planned_out == general_out
