"""Offline identification of any robot's contact data from a CSV file (same core as the node).

The CSV has a header row and at least the columns ``t`` (s), ``force`` (N, contact force,
positive pressing into the ground) and ``delta`` (m, combined robot-ground displacement,
positive into the ground), optionally ``delta_dot`` (m/s). Extra columns are ignored. Rows that
cannot be parsed (wrong number of fields, non-numeric text) are skipped and counted; values that
are NaN or infinite and times that do not increase are dropped by the core and counted; a row
whose ``delta_dot`` is NaN (a missing measurement) is dropped and counted ``nan_delta_dot``,
never filled in with a rate estimated from delta; a file without the required columns, or
without a single usable row, is an error (which says whether its rows lack a column the header
names or hold a non-number, and where the first does).
"""

from collections import Counter
import csv
from dataclasses import dataclass, field
import io
import json
import math
from pathlib import Path

import numpy as np
import numpy.typing as npt

from hade_impedance.errors import InputFormatError
from hade_impedance.identification import (
    STATUS_FINAL,
    STATUS_NAMES,
    Estimate,
    IdentificationConfig,
    LegIdentifier,
)

FloatArray = npt.NDArray[np.float64]

REQUIRED_COLUMNS = ('t', 'force', 'delta')
RECORD_FIELDS = ('step', 'status', 't_start', 't_end', 'stiffness', 'damping', 'stiffness_std',
                 'damping_std', 'normalized_error', 'converged', 'convergence_time',
                 'n_samples', 'reason')


@dataclass(frozen=True)
class ContactData:
    """Columns read from a CSV file (shape (N,) each; delta_dot None when absent)."""

    t: FloatArray
    force: FloatArray
    delta: FloatArray
    delta_dot: FloatArray | None
    skipped_rows: int
    total_rows: int


# Counts of the contact detector that mean contacts seen but not identified: a leg taken as
# standing at the start that was in the air (its first contact ended before the in-air offset
# was known), an offset learned with the foot on the ground (contacts before it missed).
NOT_IDENTIFIED_COUNTS = ('started_in_air', 'offset_relearned')
# Counts of the contact detector that are samples kept out of the in-air force statistics.
DETECTOR_DROPPED_COUNTS = ('initialization_glitch', 'air_glitch')


@dataclass(frozen=True)
class OfflineResult:
    """Estimates of a whole recording and the counts of what was dropped.

    ``dropped`` counts samples by reason (the identifier's and the contact detector's
    ``initialization_glitch`` and ``air_glitch``); ``not_identified`` counts the detector's
    events that lost contacts (:data:`NOT_IDENTIFIED_COUNTS`, when they happened): no contact
    is lost without one.
    """

    estimates: tuple[Estimate, ...]
    dropped: dict[str, int]
    samples: int
    not_identified: dict[str, int] = field(default_factory=dict)

    @property
    def final(self) -> tuple[Estimate, ...]:
        """Return the FINAL estimates only."""
        return tuple(e for e in self.estimates if e.status == STATUS_FINAL)

    def status_counts(self) -> dict[str, int]:
        """Return the number of estimates by status name, in STATUS_NAMES order (0 left out)."""
        counts = Counter(STATUS_NAMES[e.status] for e in self.estimates)
        return {name: counts[name] for name in STATUS_NAMES.values() if counts[name]}


def read_contact_csv(source: str | Path | io.TextIOBase) -> ContactData:
    """Read the t, force, delta (and delta_dot) columns of a CSV file or text stream."""
    if isinstance(source, str | Path):
        try:
            stream: io.TextIOBase = open(  # noqa: SIM115
                source, newline='', encoding='utf-8-sig')  # a spreadsheet's BOM is no name
        except OSError as error:
            raise InputFormatError(f'cannot read {source}: {error.strerror}') from error
        with stream:
            return _read(stream, str(source))
    return _read(source, '<stream>')


def _read(stream: io.TextIOBase, name: str) -> ContactData:
    reader = csv.reader(stream)
    try:
        header = next(reader)
    except StopIteration:
        raise InputFormatError(f'{name}: empty file, expected a header row with '
                               f'{", ".join(REQUIRED_COLUMNS)}') from None
    except (csv.Error, UnicodeDecodeError) as error:
        raise InputFormatError(f'{name}: not a CSV file ({error})') from error
    # A stream opened without 'utf-8-sig' keeps the byte order mark in the first name.
    columns = [h.strip().lstrip('\ufeff').strip().lower() for h in header]
    missing = [c for c in REQUIRED_COLUMNS if c not in columns]
    if missing:
        raise InputFormatError(
            f'{name}: missing column(s) {", ".join(missing)}; the header must name at least '
            f'{", ".join(REQUIRED_COLUMNS)} (optionally delta_dot), got {", ".join(columns)}')
    # Two columns of one name leave the choice to the order: refuse to guess which is meant.
    doubled = [c for c in (*REQUIRED_COLUMNS, 'delta_dot') if columns.count(c) > 1]
    if doubled:
        raise InputFormatError(f'{name}: column(s) {", ".join(doubled)} appear more than once '
                               'in the header (case and spaces ignored); expected each once')
    idx = [columns.index(c) for c in REQUIRED_COLUMNS]
    i_v = columns.index('delta_dot') if 'delta_dot' in columns else None
    wanted = idx + ([i_v] if i_v is not None else [])
    rows: list[list[float]] = []
    skipped = 0
    total = 0
    short: list[tuple[int, int]] = []       # (line, fields) of the rows missing a column
    text: list[tuple[int, str, str]] = []   # (line, column, cell) of the rows with a non-number
    try:
        for row in reader:
            if not row or all(not cell.strip() for cell in row):
                continue
            total += 1
            try:
                rows.append([float(row[i]) for i in wanted])
            except (ValueError, IndexError):
                skipped += 1
                if len(row) <= max(wanted):
                    short.append((reader.line_num, len(row)))
                else:
                    column = next(i for i in wanted if not _is_number(row[i]))
                    text.append((reader.line_num, columns[column], row[column]))
    except (csv.Error, UnicodeDecodeError) as error:
        raise InputFormatError(f'{name}: unreadable CSV after {total} rows ({error})') from error
    if not rows:
        raise InputFormatError(f'{name}: no numeric data rows'
                               + (f': {_unparsable(columns, wanted, short, text)}' if skipped
                                  else ' (only the header)'))
    data = np.array(rows, dtype=np.float64)
    return ContactData(t=data[:, 0], force=data[:, 1], delta=data[:, 2],
                       delta_dot=data[:, 3] if i_v is not None else None,
                       skipped_rows=skipped, total_rows=total)


def _is_number(cell: str) -> bool:
    try:
        float(cell)
    except ValueError:
        return False
    return True


def _unparsable(columns: list[str], wanted: list[int], short: list[tuple[int, int]],
                text: list[tuple[int, str, str]]) -> str:
    """Return why no row could be read: rows missing columns, and rows holding a non-number.

    ``short`` holds the (line, fields) of the rows with fewer fields than a column needed,
    ``text`` the (line, column name, cell) of the first non-number of the others.
    """
    parts = []
    if short:
        line, fields = short[0]
        absent = ', '.join(columns[i] for i in wanted if i >= fields)
        rows = '1 row has' if len(short) == 1 else f'{len(short)} rows have'
        parts.append(f"{rows} fewer fields than the header's {len(columns)} "
                     f'({", ".join(columns)}): line {line} has {fields}, no value for {absent}')
    if text:
        line, column, cell = text[0]
        shown = cell if len(cell) <= 40 else cell[:37] + '...'
        rows = '1 row holds' if len(text) == 1 else f'{len(text)} rows hold'
        parts.append(f'{rows} a value that is not a number: line {line}, column {column}: '
                     f'{shown!r}')
    return '; '.join(parts)


def auto_threshold_n(force_n: FloatArray, ceiling_n: float = 2.0,
                     fraction: float = 0.02) -> float:
    """Return a touchdown-threshold floor for a recording: 2 % of its large forces, <= 2 N.

    ``min(ceiling_n, fraction * percentile_99.5(|F|))`` so that a light robot (a peak of a few
    newtons) still gets contacts detected; the learned noise threshold applies on top.
    """
    finite = np.abs(force_n[np.isfinite(force_n)])
    if finite.size == 0:
        return ceiling_n
    level = float(np.percentile(finite, 99.5)) * fraction
    return min(ceiling_n, level) if level > 0.0 else ceiling_n


def identify(data: ContactData, config: IdentificationConfig, leg: str = 'leg') -> OfflineResult:
    """Run contact detection and identification over a recording."""
    ident = LegIdentifier(config, leg=leg)
    t, force, delta, delta_dot = data.t, data.force, data.delta, data.delta_dot
    dropped: Counter[str] = Counter()
    if delta_dot is not None:
        # NaN means 'estimate the rate' to the core: a missing measurement must not become one.
        keep = ~np.isnan(delta_dot)
        if not keep.all():
            dropped['nan_delta_dot'] += int((~keep).sum())
            t, force, delta, delta_dot = t[keep], force[keep], delta[keep], delta_dot[keep]
    ident.push_arrays(t, force, delta, delta_dot)
    ident.finish()
    dropped.update(ident.counts)
    detector = ident.detector.counts
    dropped.update({k: detector[k] for k in DETECTOR_DROPPED_COUNTS if detector[k]})
    if data.skipped_rows:
        dropped['unparsable_row'] += data.skipped_rows
    return OfflineResult(estimates=tuple(ident.results), dropped=dict(dropped),
                         samples=len(data.t),
                         not_identified={k: detector[k] for k in NOT_IDENTIFIED_COUNTS
                                         if detector[k]})


def _clean(value: object) -> object:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def format_records(estimates: tuple[Estimate, ...] | list[Estimate], fmt: str) -> str:
    """Return the estimates as CSV (header + one row per contact) or as a JSON array."""
    records = [{k: e.as_record()[k] for k in RECORD_FIELDS} for e in estimates]
    if fmt == 'json':
        return json.dumps([{k: _clean(v) for k, v in r.items()} for r in records], indent=2) + '\n'
    if fmt != 'csv':
        raise InputFormatError(f"format must be 'csv' or 'json', got {fmt!r}")
    out = io.StringIO()
    writer = csv.writer(out, lineterminator='\n')
    writer.writerow(RECORD_FIELDS)
    for r in records:
        writer.writerow([repr(v) if isinstance(v, float) else v for v in r.values()])
    return out.getvalue()


__all__ = ['DETECTOR_DROPPED_COUNTS', 'NOT_IDENTIFIED_COUNTS', 'RECORD_FIELDS',
           'REQUIRED_COLUMNS', 'ContactData', 'OfflineResult',
           'auto_threshold_n', 'format_records', 'identify', 'read_contact_csv']
