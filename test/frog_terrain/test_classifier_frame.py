"""The moving leg's frame: columns reordered relative to the leg that moved, saved in the model."""

import numpy as np
import pytest

from frog_terrain.classifier_frame import CRAWL_ORDER, frame_permutation, to_moving_frame
from frog_terrain.errors import FrogTerrainError
from frog_terrain.features import FROG_LAYOUT
from frog_terrain.knn import KnnConfig, WeightedKnn
from frog_terrain.model import load_model_file, save_model

NAMES = ('force_rf_mean', 'force_lf_mean', 'force_rh_mean', 'force_lh_mean',
         'error_rf_hip_mean', 'error_lf_hip_mean', 'error_rh_hip_mean', 'error_lh_hip_mean')


def test_moving_leg_goes_to_the_first_slot_and_the_next_legs_follow_in_gait_order():
    # Values name their leg: 1 rf, 2 lf, 3 rh, 4 lh (force), 10x for the errors.
    x = np.array([1.0, 2.0, 3.0, 4.0, 10.0, 20.0, 30.0, 40.0])
    # lf moved: the crawl goes rf, lh, lf, rh, so after lf come rh, rf, lh.
    out = to_moving_frame(NAMES, x, ['lf'])
    slots = dict(zip(NAMES, out, strict=True))
    assert slots['force_rf_mean'] == 2.0      # slot 1 (rf): the moving leg lf
    assert slots['force_lh_mean'] == 3.0      # slot 2 (lh): the next leg, rh
    assert slots['force_lf_mean'] == 1.0      # slot 3 (lf): then rf
    assert slots['force_rh_mean'] == 4.0      # slot 4 (rh): then lh
    assert slots['error_rf_hip_mean'] == 20.0
    # rf moved: the fixed frame itself.
    np.testing.assert_array_equal(to_moving_frame(NAMES, x, ['rf']), x)


def test_every_leg_gives_a_permutation_of_frog_features():
    for leg in CRAWL_ORDER:
        p = frame_permutation(FROG_LAYOUT.names, CRAWL_ORDER, leg)
        assert sorted(p.tolist()) == list(range(len(FROG_LAYOUT.names)))


def test_bad_leg_or_shapes_are_one_line_errors():
    with pytest.raises(FrogTerrainError, match="leg 'xx' is not one of the frame legs"):
        frame_permutation(NAMES, CRAWL_ORDER, 'xx')
    with pytest.raises(FrogTerrainError, match='expected'):
        to_moving_frame(NAMES, np.zeros((2, 8)), ['rf'])
    with pytest.raises(FrogTerrainError, match='no counterpart'):
        frame_permutation(('force_rf_mean', 'force_lf_mean'), CRAWL_ORDER, 'lh')


def test_the_model_file_keeps_its_frame_and_a_fixed_frame_model_has_none(tmp_path):
    rng = np.random.default_rng(3)
    model = WeightedKnn(NAMES, rng.normal(size=(12, 8)), ['a', 'b'] * 6, KnnConfig(k=3))
    fixed = tmp_path / 'fixed.npz'
    framed = tmp_path / 'framed.npz'
    fixed_id = save_model(fixed, model)
    framed_id = save_model(framed, model, leg_frame=CRAWL_ORDER)
    assert fixed_id != framed_id  # the frame is part of what the model means
    assert load_model_file(fixed).leg_frame == ()
    assert load_model_file(framed).leg_frame == CRAWL_ORDER


def test_classify_predict_refuses_a_moving_frame_model_in_one_line(tmp_path, capsys):
    from frog_terrain.dataset import write_feature_csv
    from legged_terrain.cli.main import main
    rng = np.random.default_rng(5)
    x = rng.normal(size=(10, len(FROG_LAYOUT.names)))
    y = ['ESBR', 'PS1'] * 5
    model = tmp_path / 'framed.npz'
    save_model(model, WeightedKnn(FROG_LAYOUT.names, x, y, KnnConfig(k=3)), FROG_LAYOUT,
               leg_frame=CRAWL_ORDER)
    table = tmp_path / 'rows.csv'
    write_feature_csv(table, FROG_LAYOUT.names, x, y)
    assert main(['classify', 'predict', str(table), '--model', str(model)]) == 1
    captured = capsys.readouterr()
    assert captured.out == '' and captured.err.count('\n') == 1
    assert "moving leg's frame" in captured.err
