"""Feature tables as CSV: a header row, a ``label`` column and numeric ``<group>_<name>`` columns.

An optional ``group`` column names where each row comes from (one bag or walk): it is no
feature, and ``classify evaluate --cv group`` holds out one group at a time.

Groups ``force``, ``error`` and ``current`` get the eq. (19) weights; any other group weight 1.
Rows with a non-finite or empty feature are dropped and counted (``FeatureCsv.dropped``);
anything else malformed raises ``FrogTerrainError`` with the line number.
"""

from collections.abc import Sequence
import csv
from dataclasses import dataclass
import io
import math
import os
from pathlib import Path

import numpy as np
import numpy.typing as npt

from frog_terrain.errors import FrogTerrainError

LABEL_COLUMN = 'label'
GROUP_COLUMN = 'group'


@dataclass(frozen=True)
class FeatureCsv:
    """A feature table read from CSV.

    Attributes:
        names: feature column names, in file order.
        features: (n, d) values of the kept rows.
        labels: (n,) labels of the kept rows, or None when the file has no label column.
        dropped: number of rows dropped for non-finite or empty features.
        dropped_lines: their line numbers (1-based, the header is line 1).
        groups: (n,) the ``group`` of the kept rows (bag or walk), or None without the column.
    """

    names: tuple[str, ...]
    features: npt.NDArray[np.float64]
    labels: tuple[str, ...] | None
    dropped: int
    dropped_lines: tuple[int, ...]
    groups: tuple[str, ...] | None = None


def read_feature_csv(path: str | os.PathLike[str], require_label: bool = True,
                     keep_nonfinite: bool = False) -> FeatureCsv:
    """Read a feature table; with ``require_label`` a missing ``label`` column is an error.

    Rows with a non-finite or empty feature are dropped and counted, or kept as NaN with
    ``keep_nonfinite`` (their line numbers are reported in ``dropped_lines`` either way).
    """
    path = Path(path)
    text = _read_text(path)
    with io.StringIO(text, newline='') as stream:
        reader = csv.reader(stream)
        try:
            header = next(reader)
        except StopIteration:
            raise FrogTerrainError(f'{path}: empty file (expected a header row)') from None
        except csv.Error as error:
            raise FrogTerrainError(f'{path}: not a CSV file: {error}') from None
        header = [h.strip() for h in header]
        if len(set(header)) != len(header):
            dup = sorted({h for h in header if header.count(h) > 1})
            raise FrogTerrainError(f'{path}: duplicate column names {dup}')
        if LABEL_COLUMN in header:
            label_col = header.index(LABEL_COLUMN)
        elif require_label:
            raise FrogTerrainError(f'{path}: no {LABEL_COLUMN!r} column in the header (columns: '
                                   f'{", ".join(header[:6])}{"..." if len(header) > 6 else ""})')
        else:
            label_col = -1
        group_col = header.index(GROUP_COLUMN) if GROUP_COLUMN in header else -1
        feature_cols = [i for i, h in enumerate(header) if i not in (label_col, group_col)]
        if not feature_cols:
            raise FrogTerrainError(f'{path}: no feature columns besides {LABEL_COLUMN!r}')
        if any(not header[i] for i in feature_cols):
            raise FrogTerrainError(f'{path}: a feature column has an empty name')
        rows: list[list[float]] = []
        labels: list[str] = []
        groups: list[str] = []
        dropped: list[int] = []
        line = 1
        try:
            for line, record in enumerate(reader, start=2):
                if not record or all(not c.strip() for c in record):
                    continue
                if len(record) != len(header):
                    raise FrogTerrainError(f'{path}:{line}: {len(record)} fields, the header has '
                                           f'{len(header)}')
                values = []
                bad = False
                for i in feature_cols:
                    text = record[i].strip()
                    if text == '':
                        bad = True
                        values.append(math.nan)
                        continue
                    try:
                        v = float(text)
                    except ValueError:
                        raise FrogTerrainError(
                            f'{path}:{line}: column {header[i]!r} is not a number: '
                            f'{text[:30]!r}') from None
                    bad = bad or not math.isfinite(v)
                    values.append(v)
                if label_col >= 0:
                    label = record[label_col].strip()
                    if not label:
                        raise FrogTerrainError(f'{path}:{line}: empty label')
                else:
                    label = ''
                group = record[group_col].strip() if group_col >= 0 else ''
                if group_col >= 0 and not group:
                    raise FrogTerrainError(f'{path}:{line}: empty {GROUP_COLUMN}')
                if bad:
                    dropped.append(line)
                    if not keep_nonfinite:
                        continue
                rows.append(values)
                labels.append(label)
                groups.append(group)
        except csv.Error as error:
            raise FrogTerrainError(f'{path}:{line + 1}: malformed CSV: {error}') from None
    names = tuple(header[i] for i in feature_cols)
    x = np.array(rows, dtype=np.float64).reshape(len(rows), len(names))
    return FeatureCsv(names, x, tuple(labels) if label_col >= 0 else None, len(dropped),
                      tuple(dropped), tuple(groups) if group_col >= 0 else None)


def _read_text(path: Path) -> str:
    """Return a file's text, decoded as UTF-8 without a leading byte order mark.

    Spreadsheets write a BOM; it is not part of the first column's name. Bytes that are not
    UTF-8 (a binary file, a Latin-1 export) raise ``FrogTerrainError`` naming the line.
    """
    if path.is_dir():
        raise FrogTerrainError(f'{path} is a directory, expected a CSV file')
    try:
        data = path.read_bytes()
    except OSError as error:
        raise FrogTerrainError(f'cannot read {str(path)!r}: {error.strerror}') from None
    try:
        return data.decode('utf-8-sig')
    except UnicodeDecodeError as error:
        line = data.count(b'\n', 0, error.start) + 1
        raise FrogTerrainError(f'{path}:{line}: not UTF-8 text (byte {data[error.start]:#04x}); '
                               'expected a UTF-8 CSV file') from None


def write_feature_csv(path: str | os.PathLike[str], names: Sequence[str],
                      features: npt.ArrayLike, labels: Sequence[str],
                      groups: Sequence[str] | None = None) -> None:
    """Write a feature table with the ``label`` column first (floats with repr precision).

    ``groups``: one per row (the bag or walk it comes from), written as the ``group`` column
    after ``label``.
    """
    x = np.asarray(features, dtype=np.float64).reshape(len(labels), len(names))
    if groups is not None and len(groups) != len(labels):
        raise FrogTerrainError(f'{len(groups)} groups for {len(labels)} rows')
    head = [LABEL_COLUMN] + ([GROUP_COLUMN] if groups is not None else [])
    with open(path, 'w', newline='', encoding='utf-8') as stream:
        writer = csv.writer(stream)
        writer.writerow([*head, *names])
        for i, (label, row) in enumerate(zip(labels, x, strict=True)):
            first = [label] + ([groups[i]] if groups is not None else [])
            writer.writerow([*first, *(repr(float(v)) for v in row)])


__all__ = ['FeatureCsv', 'GROUP_COLUMN', 'LABEL_COLUMN', 'read_feature_csv', 'write_feature_csv']
