"""Feature tables and training sets that cannot be used: a clear FrogTerrainError, not numpy's."""

import numpy as np
import pytest

from frog_terrain.dataset import read_feature_csv
from frog_terrain.errors import FrogTerrainError
from frog_terrain.knn import WeightedKnn


def test_a_byte_order_mark_is_not_part_of_the_first_column_name(tmp_path):
    path = tmp_path / 'bom.csv'
    path.write_bytes(b'\xef\xbb\xbflabel,force_mean\nA,1.5\n')
    table = read_feature_csv(path)
    assert table.names == ('force_mean',) and table.labels == ('A',)
    assert table.features.tolist() == [[1.5]]


@pytest.mark.parametrize('data, line', [(b'label,force_mean\nA,1\nB,\xff2\n', 3),
                                        (b'\x89PNG\r\n\x1a\n\x00\x00', 1)])
def test_bytes_that_are_not_utf8_are_refused_with_their_line(tmp_path, data, line):
    path = tmp_path / 'bad.csv'
    path.write_bytes(data)
    with pytest.raises(FrogTerrainError, match=rf'bad.csv:{line}: not UTF-8 text'):
        read_feature_csv(path)


def test_a_folder_is_refused(tmp_path):
    with pytest.raises(FrogTerrainError, match='is a directory'):
        read_feature_csv(tmp_path)


@pytest.mark.parametrize('column', [[1e308] * 4, [1e308, -1e308, 1e308, -1e308],
                                    [0.0, 1e200, 2e200, 3e200]])
def test_training_values_that_overflow_the_standardisation_are_refused(column):
    x = np.column_stack([[0.0, 1.0, 2.0, 3.0], column])
    with np.errstate(all='raise'):  # no numpy warning either: the check comes first
        with pytest.raises(FrogTerrainError, match='too large to standardise.*force_b'):
            WeightedKnn(['force_a', 'force_b'], x, ['A', 'A', 'B', 'B'])


def test_usable_marks_rows_whose_distances_would_overflow():
    model = WeightedKnn(['force_a'], [[0.0], [1.0], [10.0], [11.0]], ['A', 'A', 'B', 'B'])
    rows = np.array([[0.5], [1e308], [np.nan], [-1e200], [10.5], [1e3]])
    assert model.usable(rows).tolist() == [True, False, False, False, True, True]
    assert model.predict(rows[[0, 4, 5]], 1).labels == ('A', 'B', 'B')
