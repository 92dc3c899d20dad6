"""Multilevel weighted kNN: eq. (19) form, rank weights, ties, standardisation, errors."""

import numpy as np
import pytest

from frog_terrain.errors import FrogTerrainError, NonFiniteFeaturesError
from frog_terrain.knn import (
    KnnConfig,
    WeightedKnn,
    feature_group,
    group_weight_vector,
    rank_weights,
    weighted_minkowski,
)


def test_eq19_form_is_weight_times_sum_of_powers_then_root():
    # d = (w_f |df|^m + w_e |de|^m + w_c |dc|^m)^(1/m), the weight outside the power (eq. 19).
    u = np.array([0.0, 0.0, 0.0])
    v = np.array([3.0, 4.0, 1.0])
    w = np.array([0.6, 0.4, 0.4])
    expected = (0.6 * 9.0 + 0.4 * 16.0 + 0.4 * 1.0) ** 0.5
    assert weighted_minkowski(u, v, w, 2.0) == pytest.approx(expected)
    assert expected == pytest.approx(np.sqrt(12.2))
    # Not (sum |w_i (u_i - v_i)|^m)^(1/m), the other common weighted form.
    assert expected != pytest.approx(np.sqrt((0.6 * 3) ** 2 + (0.4 * 4) ** 2 + (0.4 * 1) ** 2))
    # m = 1: weighted Manhattan.
    assert weighted_minkowski(u, v, w, 1.0) == pytest.approx(0.6 * 3 + 0.4 * 4 + 0.4 * 1)


def test_kdtree_distance_equals_eq19_on_standardised_features():
    names = ['force_rf_mean', 'error_rf_hip_mean', 'current_rf_hip_mean', 'other_x']
    # Training set with known mean and std per column.
    x = np.array([[0.0, 0.0, 0.0, 0.0], [2.0, 4.0, 6.0, 8.0]])
    model = WeightedKnn(names, x, ['a', 'b'], KnnConfig(k=1))
    np.testing.assert_allclose(model.mean, [1.0, 2.0, 3.0, 4.0])
    np.testing.assert_allclose(model.std, [1.0, 2.0, 3.0, 4.0])
    np.testing.assert_allclose(model.weights, [0.6, 0.4, 0.4, 1.0])
    query = np.array([[1.0, 2.0, 3.0, 4.0]])  # standardised: all zeros
    dist, idx = model.neighbours(query, 2)
    # Each training row is at standardised +-1 in every column: d^2 = 0.6 + 0.4 + 0.4 + 1.
    np.testing.assert_allclose(dist[0], [np.sqrt(2.4), np.sqrt(2.4)])
    assert idx[0].tolist() == [0, 1]  # equal distances ordered by training index
    q = np.array([[3.0, 2.0, 3.0, 4.0]])  # +2 std in force only
    dist, idx = model.neighbours(q, 2)
    assert idx[0].tolist() == [1, 0]
    np.testing.assert_allclose(dist[0], [np.sqrt(0.6 * 1 + 2.4 - 0.6), np.sqrt(0.6 * 9 + 1.8)])


def test_rank_weights_decrease_linearly_and_sum_to_one():
    w = rank_weights(3)
    np.testing.assert_allclose(w, np.array([6.0, 5.0, 4.0]) / 15.0)
    assert rank_weights(1).tolist() == [1.0]
    np.testing.assert_allclose(rank_weights(10).sum(), 1.0)
    assert np.all(np.diff(rank_weights(10)) < 0)
    with pytest.raises(FrogTerrainError):
        rank_weights(0)


def _toy():
    # One feature; class 'a' at 0, 1, 2; class 'b' at 10, 11 (uneven classes).
    x = np.array([[0.0], [1.0], [2.0], [10.0], [11.0]])
    return WeightedKnn(['force_x'], x, ['a', 'a', 'a', 'b', 'b'], KnnConfig(k=3))


def test_votes_are_rank_weighted_and_scores_sum_to_one():
    model = _toy()
    # Query near b: neighbours 10 (b), 11 (b), 2 (a): b = (6 + 5) / 15, a = 4 / 15.
    pred = model.predict([[9.0]])
    assert pred.labels == ('b',)
    np.testing.assert_allclose(pred.scores[0], [4 / 15, 11 / 15])
    assert pred.confidence[0] == pytest.approx(11 / 15)
    # Two farther neighbours of one class outvote the nearest: 5 + 4 > 6.
    x = np.array([[0.0], [1.5], [1.6]])
    m = WeightedKnn(['force_x'], x, ['a', 'b', 'b'], KnnConfig(k=3), mean=[0.0], std=[1.0])
    assert m.predict([[0.4]]).labels == ('b',)


def test_ties_go_to_the_class_of_the_nearest_neighbour():
    x = np.array([[0.0], [1.0]])
    m = WeightedKnn(['force_x'], x, ['b', 'a'], KnnConfig(k=2), mean=[0.0], std=[1.0])
    # k = 2 weights 4/7, 3/7: never a tie, nearest wins.
    assert m.predict([[0.2]]).labels == ('b',)
    assert m.predict([[0.8]]).labels == ('a',)
    # Equal distances: the lower training index is the nearer, deterministically.
    assert m.predict([[0.5]]).labels == ('b',)
    x4 = np.array([[0.0], [1.0], [3.0], [4.0]])
    m4 = WeightedKnn(['force_x'], x4, ['a', 'b', 'a', 'b'], KnnConfig(k=4), mean=[0.0],
                     std=[1.0])
    # Ranks: 1.0 (b), 0.0 (a), 3.0 (a), 4.0 (b) -> b = 8 + 5, a = 7 + 6: tie, b ranks first.
    pred = m4.predict([[1.2]])
    assert pred.scores[0][0] == pytest.approx(pred.scores[0][1])
    assert pred.labels == ('b',)


def test_group_weights_and_default():
    assert feature_group('force_rf_mean') == 'force'
    assert feature_group('impedance') == 'impedance'
    w = group_weight_vector(['force_a', 'error_b', 'current_c', 'impedance_k'],
                            {'force': 0.6, 'error': 0.4, 'current': 0.4})
    np.testing.assert_allclose(w, [0.6, 0.4, 0.4, 1.0])


@pytest.mark.parametrize('kwargs', [dict(k=0), dict(k=2.5), dict(m=0.5), dict(m=float('nan')),
                                    dict(group_weights={'force': -1.0}),
                                    dict(default_weight=0.0)])
def test_invalid_config(kwargs):
    with pytest.raises(FrogTerrainError):
        KnnConfig(**kwargs)


def test_invalid_training_and_queries():
    with pytest.raises(FrogTerrainError, match='finite'):
        WeightedKnn(['force_a'], [[np.nan]], ['x'])
    with pytest.raises(FrogTerrainError, match='names'):
        WeightedKnn(['force_a', 'force_b'], [[1.0]], ['x'])
    with pytest.raises(FrogTerrainError, match='unique'):
        WeightedKnn(['force_a', 'force_a'], [[1.0, 2.0]], ['x'])
    model = _toy()
    with pytest.raises(FrogTerrainError, match='1'):
        model.predict([[1.0, 2.0]])
    with pytest.raises(FrogTerrainError, match='non-finite'):
        model.predict([[np.nan]])
    with pytest.raises(FrogTerrainError, match='exceeds'):
        model.predict([[1.0]], k=6)


def test_constant_column_gets_unit_std():
    x = np.array([[1.0, 5.0], [2.0, 5.0], [3.0, 5.0]])
    model = WeightedKnn(['force_a', 'force_b'], x, ['p', 'q', 'p'])
    assert model.std[1] == 1.0


def test_rows_tied_beyond_the_trees_first_answer_are_ordered_by_index():
    # Twenty copies of each row: the tree's first answer (2k + 2 rows) leaves out copies with
    # low indices; the documented order (distance, then index) must still hold.
    rows = np.repeat(np.array([[0.0, 0.0], [5.0, 5.0]]), 20, axis=0)
    model = WeightedKnn(['force_a', 'force_b'], rows, ['a', 'b'] * 20)
    for k in (1, 2, 3):
        _, idx = model.neighbours(rows[:1], k)
        assert idx[0].tolist() == list(range(k))
        assert model.predict(rows[0], k).labels == ('a',)  # row 0 is 'a' and ranks first


@pytest.mark.parametrize('m', [2.0, 3.0])
def test_features_whose_distances_overflow_are_refused_like_non_finite_ones(m):
    # Finite, but so large that a distance overflows: the tree would answer "no neighbour"
    # (index n, distance inf) and the vote would index past the training set.
    rng = np.random.default_rng(2)
    model = WeightedKnn(['force_a', 'error_b'], rng.normal(size=(30, 2)), ['p', 'q'] * 15,
                        KnnConfig(m=m))
    for row in ([1e200, 0.0], [1e160, -1e160], [np.nan, 0.0], [0.0, -np.inf]):
        # numpy warns of the overflow it meets on the way to the refusal: expected here.
        with pytest.raises(NonFiniteFeaturesError), np.errstate(over='ignore'):
            model.predict(row)  # one vector
        with pytest.raises(NonFiniteFeaturesError), np.errstate(over='ignore'):
            model.predict([row, [0.0, 0.0]])  # several
    assert model.predict([1e10, 0.0]).labels[0] in ('p', 'q')  # far, but distances are finite


def test_an_exponent_that_overflows_the_training_distances_is_refused_at_fit():
    """Issue 19: m = 1000 trained a model (status 0) that labelled every row 'unknown'."""
    rng = np.random.default_rng(2)
    rows, labels = rng.normal(size=(30, 2)), ['p', 'q'] * 15
    with pytest.raises(FrogTerrainError, match='m = 1000 overflows the distances between the '
                                               'training rows'):
        WeightedKnn(['force_a', 'error_b'], rows, labels, KnnConfig(m=1000.0))
    model = WeightedKnn(['force_a', 'error_b'], rows, labels, KnnConfig(m=100.0))
    assert model.usable(rows).all()
    assert set(model.predict(rows).labels) == {'p', 'q'}


def test_calibration_is_isotonic_held_out_accuracy_per_share():
    from frog_terrain.knn import fit_calibration
    # Shares 0.6 (right 1 of 4), 0.8 (right 3 of 4, but 0.7 right 0 of 2: pooled with 0.6),
    # 1.0 (right 9 of 10).
    share = [0.6] * 4 + [0.7] * 2 + [0.8] * 4 + [1.0] * 10
    correct = [1, 0, 0, 0] + [0, 0] + [1, 1, 1, 0] + [1] * 9 + [0]
    cal = fit_calibration(share, correct, np.linspace(0.0, 1.0, 20))
    assert cal.shares == (0.6, 0.7, 0.8, 1.0)
    assert cal.accuracy == pytest.approx((1 / 6, 1 / 6, 0.75, 0.9))
    assert cal.confidence([0.6, 0.9, 1.0]) == pytest.approx([1 / 6, 0.825, 0.9])
    assert cal.max_distance == pytest.approx(1.25 * np.quantile(np.linspace(0, 1, 20), 0.995))


def test_calibrated_model_says_which_rows_match_no_class():
    from frog_terrain.knn import Calibration
    names = ['force_a', 'error_b']
    x = np.array([[0.0, 0.0], [0.1, 0.0], [1.0, 1.0], [1.1, 1.0]])
    model = WeightedKnn(names, x, ['A', 'A', 'B', 'B'], KnnConfig(k=2),
                        calibration=Calibration((0.5, 1.0), (0.5, 0.95), 1.0))
    pred = model.predict(np.array([[0.05, 0.0], [30.0, -30.0]]))
    assert pred.labels[0] == 'A' and pred.confidence[0] == pytest.approx(0.95)
    assert pred.known.tolist() == [True, False]  # the far row matches no class
    assert WeightedKnn(names, x, ['A', 'A', 'B', 'B'], KnnConfig(k=2)).predict(x).known is None
    with pytest.raises(FrogTerrainError, match='calibration'):
        Calibration((1.0, 0.5), (0.5, 0.9), 1.0)
