"""CSV feature tables and the classify command line (fit, predict, evaluate)."""

import json

import numpy as np
import pytest

from frog_terrain.dataset import read_feature_csv, write_feature_csv
from frog_terrain.errors import FrogTerrainError
from frog_terrain.evaluation import cross_validate, stratified_folds, train_equals_test
from legged_terrain.cli.main import main

NAMES = ['force_a', 'error_b', 'current_c', 'misc_d']


def _table(n_per=20, seed=0):
    rng = np.random.default_rng(seed)
    x, y = [], []
    for i, label in enumerate(['ESBR', 'PS1', 'PS4']):
        count = n_per if label != 'PS4' else n_per // 2
        x.append(rng.normal(size=(count, 4)) + 4.0 * i)
        y += [label] * count
    return np.vstack(x), y


def _write(tmp_path, name='f.csv', **kw):
    x, y = _table(**kw)
    path = tmp_path / name
    write_feature_csv(path, NAMES, x, y)
    return path, x, y


def test_csv_round_trip(tmp_path):
    path, x, y = _write(tmp_path)
    t = read_feature_csv(path)
    assert t.names == tuple(NAMES) and t.labels == tuple(y) and t.dropped == 0
    np.testing.assert_array_equal(t.features, x)


def test_csv_errors(tmp_path):
    p = tmp_path / 'nolabel.csv'
    p.write_text('force_a,error_b\n1,2\n')
    with pytest.raises(FrogTerrainError, match="no 'label' column"):
        read_feature_csv(p)
    p.write_text('')
    with pytest.raises(FrogTerrainError, match='empty'):
        read_feature_csv(p)
    p.write_text('label,force_a\nx,abc\n')
    with pytest.raises(FrogTerrainError, match=r':2: column .force_a. is not a number'):
        read_feature_csv(p)
    p.write_text('label,force_a\nx,1,2\n')
    with pytest.raises(FrogTerrainError, match='fields'):
        read_feature_csv(p)
    p.write_text('label,force_a,force_a\nx,1,2\n')
    with pytest.raises(FrogTerrainError, match='duplicate'):
        read_feature_csv(p)
    with pytest.raises(FrogTerrainError, match='cannot read'):
        read_feature_csv(tmp_path / 'missing.csv')


def test_nan_rows_are_dropped_and_counted(tmp_path):
    p = tmp_path / 'nan.csv'
    p.write_text('label,force_a,error_b\nx,1,2\ny,nan,2\nz,,3\nw,4,5\n')
    t = read_feature_csv(p)
    assert t.labels == ('x', 'w') and t.dropped == 2 and t.dropped_lines == (3, 4)
    kept = read_feature_csv(p, keep_nonfinite=True)
    assert kept.features.shape == (4, 2) and np.isnan(kept.features[1, 0])


def test_stratified_folds_and_single_sample_class():
    y = ['a'] * 10 + ['b'] * 5
    folds = stratified_folds(y, 5, seed=0)
    for f in range(5):
        assert sum(1 for i, v in enumerate(y) if v == 'a' and folds[i] == f) == 2
        assert sum(1 for i, v in enumerate(y) if v == 'b' and folds[i] == f) == 1
    with pytest.raises(FrogTerrainError, match="'c' \\(1\\)"):
        stratified_folds(y + ['c'], 2)
    with pytest.raises(FrogTerrainError, match='at least 6 samples'):
        stratified_folds(y, 6)
    with pytest.raises(FrogTerrainError, match='2 classes'):
        stratified_folds(['a'] * 4, 2)


def test_cross_validation_holds_out_and_train_equals_test_does_not():
    x, y = _table(n_per=30)
    x = x + np.random.default_rng(9).normal(scale=3.0, size=x.shape)  # overlapping classes
    ev = cross_validate(NAMES, x, y, n_folds=5)
    tt = train_equals_test(NAMES, x, y)
    assert ev.ks == tuple(range(2, 11))
    assert ev.confusion[0].sum() == len(y)
    # With itself in the training set, a row's own copy is its nearest neighbour.
    assert tt.mean_recall[0] == 1.0
    assert ev.mean_recall[0] < 1.0


def test_cli_fit_predict_evaluate(tmp_path, capsys):
    path, x, y = _write(tmp_path)
    model = tmp_path / 'm.npz'
    assert main(['classify', 'fit', str(path), '--model', str(model), '--k', '3']) == 0
    assert model.is_file()
    capsys.readouterr()
    assert main(['classify', 'predict', str(path), '--model', str(model)]) == 0
    labels = capsys.readouterr().out.split()
    assert len(labels) == len(y)
    assert np.mean(np.array(labels) == np.array(y)) > 0.9
    assert main(['classify', 'evaluate', str(path), '--cv', '5', '--format', 'json']) == 0
    result = json.loads(capsys.readouterr().out)
    assert set(result['accuracy_by_k']) == {str(k) for k in range(2, 11)}
    assert result['best_k'] in range(2, 11)
    assert result['best_accuracy'] == max(result['accuracy_by_k'].values())
    assert np.array(result['confusion_matrix']).sum() == len(y)
    assert main(['classify', 'evaluate', str(path), '--cv', '3']) == 0
    assert 'confusion matrix' in capsys.readouterr().out


def test_cli_fit_refuses_a_table_without_a_varying_feature_and_names_constant_ones(
        tmp_path, capsys):
    # Issue 19: a table of constant features trained a model that answered one class for all.
    x, y = _table()
    flat = tmp_path / 'flat.csv'
    write_feature_csv(flat, NAMES, np.full_like(x, 7.0), y)
    assert main(['classify', 'fit', str(flat), '--model', str(tmp_path / 'flat.npz')]) == 1
    assert ('every feature of the table (4) is constant over its rows: nothing tells the '
            'classes apart') in capsys.readouterr().err
    assert not (tmp_path / 'flat.npz').exists()
    x[:, 1] = 0.5
    some = tmp_path / 'some.csv'
    write_feature_csv(some, NAMES, x, y)
    assert main(['classify', 'fit', str(some), '--model', str(tmp_path / 'some.npz')]) == 0
    assert ('1 of 4 features are constant over the table and do not count: error_b'
            in capsys.readouterr().err)


def test_cli_predict_with_reordered_columns_and_nan(tmp_path, capsys):
    path, x, y = _write(tmp_path)
    model = tmp_path / 'm.npz'
    assert main(['classify', 'fit', str(path), '--model', str(model)]) == 0
    p = tmp_path / 'q.csv'
    p.write_text('misc_d,current_c,error_b,force_a\n0,0,0,0\n0,0,nan,0\n8,8,8,8\n')
    capsys.readouterr()
    assert main(['classify', 'predict', str(p), '--model', str(model)]) == 0
    captured = capsys.readouterr()
    assert captured.out.split() == ['ESBR', 'unknown', 'PS4']
    assert '1 rows' in captured.err


def test_cli_errors_are_clear(tmp_path, capsys):
    path, x, y = _write(tmp_path)
    bad = tmp_path / 'bad.csv'
    bad.write_text('force_a\n1\n')
    assert main(['classify', 'fit', str(bad), '--model', str(tmp_path / 'm.npz')]) == 1
    assert "no 'label' column" in capsys.readouterr().err
    single = tmp_path / 'single.csv'
    single.write_text('label,force_a\na,1\na,2\nb,3\n')
    assert main(['classify', 'evaluate', str(single), '--cv', '2']) == 1
    assert "'b' (1)" in capsys.readouterr().err
    assert main(['classify', 'fit', str(single), '--model', str(tmp_path / 'm.npz')]) == 1
    capsys.readouterr()
    one = tmp_path / 'one.csv'
    one.write_text('label,force_a\na,1\na,2\n')
    assert main(['classify', 'fit', str(one), '--model', str(tmp_path / 'm.npz')]) == 1
    # not numpy's repr ([np.str_('a')]): the label as the table spells it
    assert capsys.readouterr().err.endswith("need at least 2 classes to classify, got 'a'\n")
    assert main(['classify', 'predict', str(path), '--model', str(tmp_path / 'no.npz')]) == 1
    assert 'does not exist' in capsys.readouterr().err
    model = tmp_path / 'm.npz'
    assert main(['classify', 'fit', str(path), '--model', str(model)]) == 0
    other = tmp_path / 'other.csv'
    other.write_text('label,force_a,force_z\nx,1,2\n')
    assert main(['classify', 'predict', str(other), '--model', str(model)]) == 1
    assert 'differ' in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(['classify', 'evaluate', str(path), '--cv', '1'])
    with pytest.raises(SystemExit):
        main(['classify', 'fit', str(path), '--model', str(model), '--k', '0'])
    assert main(['classify', 'fit', str(path), '--model', str(model), '--weight', 'force']) == 1
    capsys.readouterr()
    # Issue 19: a misspelt group was accepted, its features kept their default weight.
    for action in (['fit', str(path), '--model', str(model)], ['evaluate', str(path)]):
        assert main(['classify', *action, '--weight', 'forces=2']) == 1
        assert "no feature of the table is in group 'forces'" in capsys.readouterr().err


def test_cli_evaluate_small_table_skips_impossible_k_and_any_column_names(tmp_path, capsys):
    rng = np.random.default_rng(5)
    p = tmp_path / 'small.csv'
    rows = ['sepal_length,petal_width,label']
    for label, centre in (('setosa', 0.0), ('virginica', 3.0)):
        for _ in range(4):
            a, b = rng.normal(centre, 0.3, 2)
            rows.append(f'{a},{b},{label}')
    p.write_text('\n'.join(rows) + '\n')
    assert main(['classify', 'evaluate', str(p), '--cv', '2', '--format', 'json']) == 0
    captured = capsys.readouterr()
    result = json.loads(captured.out)
    assert set(result['accuracy_by_k']) == {'2', '3', '4'}
    assert result['skipped_k'] == [5, 6, 7, 8, 9, 10]
    assert result['best_accuracy'] == 1.0
    assert 'skipped' in captured.err


def test_cli_table_without_usable_rows(tmp_path, capsys):
    p = tmp_path / 'nan.csv'
    p.write_text('label,force_a\na,nan\nb,nan\n')
    assert main(['classify', 'evaluate', str(p)]) == 1
    assert 'no usable row' in capsys.readouterr().err


def test_score_predictions():
    from frog_terrain.evaluation import score_predictions
    ev = score_predictions(('a', 'b'), ['a', 'a', 'b', 'b'], ['a', 'b', 'b', 'b'], 3)
    assert ev.mean_recall[0] == pytest.approx((0.5 + 1.0) / 2)
    assert ev.accuracy[0] == pytest.approx(0.75)
    with pytest.raises(FrogTerrainError):
        score_predictions(('a',), ['c'], ['a'], 3)
