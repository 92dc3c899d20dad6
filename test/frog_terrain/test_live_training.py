"""The live-like walks, their scoring and the reliability table (pure, no ROS)."""

import numpy as np
import pytest

from frog_terrain.dataset_sim import Walk, simulate_walks
from frog_terrain.live_training import demo_walks, live_scores, reliability, training_walks
from frog_terrain.substrates import SUBSTRATE_NAMES


def test_demo_walks_change_once_between_every_ordered_pair():
    walks = demo_walks()
    pairs = [(a[0], b[0]) for w in walks for a, b in zip(w.segments, w.segments[1:], strict=False)]
    assert len(pairs) == 20 and len(set(pairs)) == 20 and all(a != b for a, b in pairs)
    assert [w.segments[0][0] for w in walks] == list(SUBSTRATE_NAMES)
    three = demo_walks(['ESBR', 'PS2', 'PS4'], 3.0)
    assert len({(a[0], b[0]) for w in three
                for a, b in zip(w.segments, w.segments[1:], strict=False)}) == 6
    assert three[0].duration_s == pytest.approx(2.0 + 3 * 3.0)


def test_training_walks_start_on_every_substrate_and_change_to_another():
    walks = training_walks(10, seed=3)
    assert [w.segments[0][0] for w in walks[:5]] == list(SUBSTRATE_NAMES)
    for w in walks:
        names = [s for s, _ in w.segments]
        assert all(a != b for a, b in zip(names, names[1:], strict=False))
        assert all(3.5 <= t2 - t1 <= 6.0 for (_, t1), (_, t2) in zip(w.segments[1:],
                                                                     w.segments[2:], strict=False))


def test_walk_labels_windows_across_a_change_as_no_class():
    w = Walk((('ESBR', 0.0), ('PS4', 5.0)), 9.0)
    assert w.label_of(2.5, 4.7) == 'ESBR' and w.label_of(3.0, 5.2) == ''
    assert w.label_of(5.0, 7.2) == 'PS4' and w.substrate_at(5.0) == 'PS4'


def test_live_scores_count_windows_to_a_recognised_change():
    walks = [Walk((('ESBR', 0.0), ('PS1', 6.0)), 12.0)]
    touchdown = [2.5, 3.3, 4.5, 6.2, 7.0, 7.8]
    labels = ['ESBR', 'ESBR', '', 'PS1', 'PS1', 'PS1']
    predicted = ['ESBR', 'PS2', 'ESBR', 'PS2', 'PS1', 'PS1']
    got = live_scores(walks, [0] * 6, touchdown, labels, predicted)
    assert got['per_substrate'] == {'ESBR': 0.5, 'PS1': pytest.approx(2 / 3)}
    assert got['mean_accuracy'] == pytest.approx((0.5 + 2 / 3) / 2)
    assert got['switch_windows'] == {'ESBR->PS1': 2}
    assert (got['changes'], got['changes_within_2']) == (1, 1)
    never = live_scores(walks, [0] * 6, touchdown, labels, ['ESBR'] * 6)
    assert never['switch_windows'] == {'ESBR->PS1': None}


def test_reliability_per_decile():
    rows = reliability([0.95, 0.97, 1.0, 0.35, 0.32], [1, 1, 0, 0, 1])
    assert rows == [(pytest.approx(0.3), 0.4, 2, pytest.approx(0.335), 0.5),
                    (0.9, 1.0, 3, pytest.approx(0.9733333), pytest.approx(2 / 3))]


def test_simulated_walk_windows_follow_the_change_of_substrate():
    # One robot: 2 s standing, ESBR, PS4 from 5 s; every window is labelled by the substrate
    # under all of it, those across the change by '' (not a class).
    walk = Walk((('ESBR', 0.0), ('PS4', 5.0)), 8.0)
    got = simulate_walks([walk], seed=2)
    assert len(got.labels) >= 5 and set(got.walk.tolist()) == {0}
    for label, t in zip(got.labels, got.touchdown_s, strict=True):
        assert label == walk.label_of(t, t + 2.2)
    assert '' in got.labels and 'ESBR' in got.labels and 'PS4' in got.labels
    first_ps4 = got.labels.index('PS4')
    assert got.since_change[first_ps4] == 1 and got.since_change[0] == 1
    assert np.all(np.diff(got.touchdown_s) > 0)
