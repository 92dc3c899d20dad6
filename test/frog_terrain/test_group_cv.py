"""Leave-one-group-out cross-validation: walks that resemble each other more than their class."""

import json

import numpy as np
import pytest

from frog_terrain.dataset import read_feature_csv, write_feature_csv
from frog_terrain.errors import FrogTerrainError
from frog_terrain.evaluation import (
    cross_validate,
    cross_validate_groups,
    group_folds,
    unseen_classes,
)
from frog_terrain.knn import KnnConfig

NAMES = ('force_a_mean',)


def _walks(seed):
    """Four walks of 10 rows: class A walked at x = 0 and 100, class B at x = 1 and 101.

    Inside a walk the rows lie within 0.1 of its centre, so a row's neighbours are its own
    walk's: stratified folds (rows of every walk in every fold) score 100 %. Held out, a walk
    is nearest to the other class's walk beside it: leave-one-group-out scores 0 %.
    """
    rng = np.random.default_rng(seed)
    centres = {'g1': ('A', 0.0), 'g2': ('A', 100.0), 'g3': ('B', 1.0), 'g4': ('B', 101.0)}
    x, labels, groups = [], [], []
    for group, (label, centre) in centres.items():
        x += list(centre + rng.uniform(-0.1, 0.1, 10))
        labels += [label] * 10
        groups += [group] * 10
    return np.array(x)[:, None], labels, groups


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_group_cv_known_answer(seed):
    x, labels, groups = _walks(seed)
    cfg = KnnConfig(k=3)
    stratified = cross_validate(NAMES, x, labels, cfg, ks=(2, 3), n_folds=5, seed=seed)
    np.testing.assert_array_equal(stratified.mean_recall, [1.0, 1.0])
    held_out = cross_validate_groups(NAMES, x, labels, groups, cfg, ks=(2, 3))
    assert held_out.folds == 4 and held_out.n_samples == 40
    np.testing.assert_array_equal(held_out.mean_recall, [0.0, 0.0])
    # Every A row taken for B and the reverse.
    np.testing.assert_array_equal(held_out.confusion[0], [[0, 20], [20, 0]])


def test_group_cv_right_when_walks_of_a_class_agree():
    rng = np.random.default_rng(4)
    x = np.concatenate([rng.normal(0.0, 0.1, 20), rng.normal(5.0, 0.1, 20)])[:, None]
    labels = ['A'] * 20 + ['B'] * 20
    groups = ['w1'] * 10 + ['w2'] * 10 + ['w3'] * 10 + ['w4'] * 10
    ev = cross_validate_groups(NAMES, x, labels, groups, ks=(3,))
    assert ev.mean_recall[0] == 1.0 and ev.folds == 4


def test_group_helpers_and_refusals():
    fold, names = group_folds(['b', 'a', 'b'])
    assert names == ('a', 'b') and fold.tolist() == [1, 0, 1]
    assert unseen_classes(['A', 'A', 'C'], ['g1', 'g2', 'g3']) == {'C': 'g3'}
    with pytest.raises(FrogTerrainError, match='at least 2 groups'):
        group_folds(['a', 'a'])
    with pytest.raises(FrogTerrainError, match='groups for'):
        cross_validate_groups(NAMES, np.zeros((2, 1)), ['A', 'B'], ['g'])


def test_cli_evaluate_cv_group(tmp_path, capsys):
    from legged_terrain.cli.main import main
    x, labels, groups = _walks(0)
    table = tmp_path / 'walks.csv'
    write_feature_csv(table, NAMES, x, labels, groups)
    back = read_feature_csv(table)
    assert back.groups == tuple(groups) and back.names == NAMES
    assert main(['classify', 'evaluate', str(table), '--cv', 'group', '--format', 'json']) == 0
    result = json.loads(capsys.readouterr().out)
    assert result['best_accuracy'] == 0.0 and result['folds'] == 4 and result['cv'] == 'group'
    assert main(['classify', 'evaluate', str(table), '--format', 'json']) == 0
    assert json.loads(capsys.readouterr().out)['best_accuracy'] == 1.0
    plain = tmp_path / 'plain.csv'
    write_feature_csv(plain, NAMES, x, labels)
    assert main(['classify', 'evaluate', str(plain), '--cv', 'group']) == 1
    err = capsys.readouterr().err
    assert 'needs a group column' in err and len(err.strip().splitlines()) == 1
