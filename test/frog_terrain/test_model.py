"""Model file: round trip, names and weights recorded, every corrupt-file case."""

import json
import zipfile

import numpy as np
import pytest

from frog_terrain.errors import FrogTerrainError
from frog_terrain.knn import KnnConfig, WeightedKnn
from frog_terrain.model import FORMAT_NAME, align_features, load_model, save_model

NAMES = ['force_rf_mean', 'error_rf_hip_mean', 'current_rf_hip_max', 'impedance_rf_k']


def _model():
    rng = np.random.default_rng(3)
    x = rng.normal(size=(12, 4))
    labels = ['ESBR'] * 6 + ['PS4'] * 6
    x[6:] += 3.0
    return WeightedKnn(NAMES, x, labels, KnnConfig(k=3, m=2.0))


def test_round_trip_keeps_everything(tmp_path):
    model = _model()
    path = tmp_path / 'm.npz'
    model_id = save_model(path, model)
    loaded, loaded_id = load_model(path)
    assert loaded_id == model_id and len(model_id) == 64
    assert loaded.names == model.names and loaded.classes == model.classes
    assert loaded.config.k == 3 and loaded.config.m == 2.0
    assert dict(loaded.config.group_weights) == {'force': 0.6, 'error': 0.4, 'current': 0.4}
    np.testing.assert_array_equal(loaded.mean, model.mean)
    np.testing.assert_array_equal(loaded.std, model.std)
    q = np.random.default_rng(4).normal(size=(5, 4)) + 1.5
    assert loaded.predict(q).labels == model.predict(q).labels
    # Never pickle: the file loads with allow_pickle=False and its header is JSON.
    with np.load(path, allow_pickle=False) as data:
        header = json.loads(data['header'].tobytes().decode())
    assert header['format'] == FORMAT_NAME and header['version'] == 1
    assert header['feature_names'] == NAMES
    assert header['groups'] == ['force', 'error', 'current', 'impedance']


def _rewrite(path, out, **changes):
    with np.load(path, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    header = json.loads(arrays['header'].tobytes().decode())
    for key, value in changes.items():
        if key in header:
            header[key] = value
        else:
            arrays[key] = value
    arrays['header'] = np.frombuffer(json.dumps(header).encode(), dtype=np.uint8)
    np.savez(out, **arrays)


def test_missing_file(tmp_path):
    with pytest.raises(FrogTerrainError, match='does not exist'):
        load_model(tmp_path / 'nope.npz')


def test_truncated_file(tmp_path):
    path = tmp_path / 'm.npz'
    save_model(path, _model())
    data = path.read_bytes()
    bad = tmp_path / 'trunc.npz'
    bad.write_bytes(data[: len(data) // 2])
    with pytest.raises(FrogTerrainError, match='not a readable model'):
        load_model(bad)


def test_not_a_model(tmp_path):
    text = tmp_path / 'text.npz'
    text.write_text('hello')
    with pytest.raises(FrogTerrainError, match='not a readable model') as raised:
        load_model(text)
    # issue 19: numpy's message advised loading the file unsafely (allow_pickle)
    assert str(raised.value).endswith('neither an .npz nor an .npy file')
    other = tmp_path / 'other.npz'
    np.savez(other, a=np.zeros(3))
    with pytest.raises(FrogTerrainError, match='missing'):
        load_model(other)
    pickled = tmp_path / 'pickled.npz'
    np.savez(pickled, header=np.array([{'a': 1}], dtype=object), features=np.zeros((1, 1)),
             labels=np.zeros(1, dtype=np.int64), mean=np.zeros(1), std=np.ones(1))
    with pytest.raises(FrogTerrainError):
        load_model(pickled)


def test_other_format_or_version(tmp_path):
    path = tmp_path / 'm.npz'
    save_model(path, _model())
    _rewrite(path, tmp_path / 'v2.npz', version=2)
    with pytest.raises(FrogTerrainError, match='version 2'):
        load_model(tmp_path / 'v2.npz')
    _rewrite(path, tmp_path / 'fmt.npz', format='something_else')
    with pytest.raises(FrogTerrainError, match='not a legged_terrain.frog_knn'):
        load_model(tmp_path / 'fmt.npz')


def test_edited_content_fails_the_hash(tmp_path):
    path = tmp_path / 'm.npz'
    save_model(path, _model())
    with np.load(path, allow_pickle=False) as data:
        features = data['features'].copy()
    features[0, 0] += 1.0
    _rewrite(path, tmp_path / 'edit.npz', features=features)
    with pytest.raises(FrogTerrainError, match='hash'):
        load_model(tmp_path / 'edit.npz')
    _rewrite(path, tmp_path / 'w.npz', group_weights={'force': 1.0, 'error': 0.4,
                                                      'current': 0.4})
    with pytest.raises(FrogTerrainError, match='hash'):
        load_model(tmp_path / 'w.npz')


def test_inconsistent_shapes(tmp_path):
    path = tmp_path / 'm.npz'
    save_model(path, _model())
    _rewrite(path, tmp_path / 's.npz', mean=np.zeros(3))
    with pytest.raises(FrogTerrainError, match='do not match'):
        load_model(tmp_path / 's.npz')
    _rewrite(path, tmp_path / 'h.npz', header_json_bad=None)
    with zipfile.ZipFile(tmp_path / 'h.npz') as z:
        assert 'header.npy' in z.namelist()


def test_bad_header_json(tmp_path):
    path = tmp_path / 'm.npz'
    save_model(path, _model())
    with np.load(path, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    arrays['header'] = np.frombuffer(b'{not json', dtype=np.uint8)
    np.savez(tmp_path / 'j.npz', **arrays)
    with pytest.raises(FrogTerrainError, match='JSON'):
        load_model(tmp_path / 'j.npz')


def test_align_features_by_name():
    x = align_features(NAMES, list(reversed(NAMES)), [[4.0, 3.0, 2.0, 1.0]])
    np.testing.assert_array_equal(x, [[1.0, 2.0, 3.0, 4.0]])
    with pytest.raises(FrogTerrainError, match='differ'):
        align_features(NAMES, NAMES[:3], [[1.0, 2.0, 3.0]])
    with pytest.raises(FrogTerrainError, match='differ'):
        align_features(NAMES, NAMES[:3] + ['force_lf_mean'], [[1.0, 2.0, 3.0, 4.0]])
    with pytest.raises(FrogTerrainError, match='values'):
        align_features(NAMES, NAMES, [[1.0, 2.0]])


def test_calibration_round_trips_and_is_hashed(tmp_path):
    from frog_terrain.knn import Calibration
    x = np.array([[0.0, 1.0], [0.1, 1.2], [3.0, 0.0], [3.1, 0.2]])
    cal = Calibration((0.4, 1.0), (0.3, 0.97), 2.5)
    model = WeightedKnn(['force_x', 'current_y'], x, ['A', 'A', 'B', 'B'], KnnConfig(k=2),
                        calibration=cal)
    path = tmp_path / 'm.npz'
    with_cal = save_model(path, model)
    loaded, model_id = load_model(path)
    assert loaded.calibration == cal and model_id == with_cal
    plain = save_model(tmp_path / 'p.npz', WeightedKnn(['force_x', 'current_y'], x,
                                                       ['A', 'A', 'B', 'B'], KnnConfig(k=2)))
    assert plain != with_cal and load_model(tmp_path / 'p.npz')[0].calibration is None
