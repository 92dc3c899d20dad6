"""Join the source contract's messages of one control tick by exact header stamp (integer ns).

A sample is complete when ``joint_states`` (positions, efforts = motor currents),
``joint_commands`` (commanded positions) and every leg's ``foot_wrench`` (normal force) of the
same stamp have arrived. Streams arrive in stamp order per topic, so once a newer stamp is
complete, an older incomplete one can no longer complete: it is dropped and counted
('incomplete_sample'). The joiner never reads a clock: arrival timing does not matter.

The live node calls ``add_joint_state`` / ``add_joint_command`` / ``add_force`` per message.
Offline processing calls ``SampleJoiner.add_many`` per batch of messages given as columns per
topic: with numpy, nothing per message, it gives the samples, drops and pending samples of
those calls in bag order, or refuses the batch (None, nothing changed) when it cannot
guarantee that, and the caller feeds it message by message.
``test/frog_terrain/test_join_kernel.py`` checks it bit for bit against the reference copy of
the per-message code (``test/frog_terrain/reference_join.py``), batches cut anywhere.
"""

from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import reduce
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

_BEFORE = int(np.iinfo(np.int64).min)  # a part already in a pending slot: before the batch
_ABSENT = int(np.iinfo(np.int64).max)  # a part that is not there


@dataclass(frozen=True)
class JoinedSample:
    """All signals of one tick.

    Stamp (ns), forces (legs,) N, positions and commands (joints,) rad, currents (joints,) A.
    """

    stamp_ns: int
    force_n: FloatArray
    position_rad: FloatArray
    command_rad: FloatArray
    current_a: FloatArray


class JoinBatch(NamedTuple):
    """The samples a batch of messages completed (``SampleJoiner.add_many``), in order.

    Attributes:
        trigger: int64 (m,), the index of the message whose ``add_*`` call returned the sample.
        stamp_ns: int64 (m,), the samples' stamps, ns.
        force_n: float64 (m, legs), N.
        position_rad: float64 (m, joints), rad.
        command_rad: float64 (m, joints), rad.
        current_a: float64 (m, joints), A.

    The arrays may be views of the batch's input arrays (a run of whole rows in joint order).
    """

    trigger: IntArray
    stamp_ns: IntArray
    force_n: FloatArray
    position_rad: FloatArray
    command_rad: FloatArray
    current_a: FloatArray


class SampleJoiner:
    """Join joint_states, joint_commands and per-leg foot forces into complete samples."""

    def __init__(self, legs: Sequence[str], joint_names: Sequence[str],
                 max_pending: int = 400) -> None:
        """Expect forces of ``legs`` and joints ``joint_names`` (columns in that order)."""
        self.legs = tuple(legs)
        self.joint_names = tuple(joint_names)
        self._leg_index = {leg: i for i, leg in enumerate(self.legs)}
        self._pending: dict[int, dict] = {}
        self._max_pending = max_pending
        self._last_complete: int | None = None
        self._index_cache: dict[tuple[str, ...], npt.NDArray[np.int64] | None] = {}
        self.drops: Counter[str] = Counter()

    def _columns(self, names: Sequence[str]) -> npt.NDArray[np.int64] | None:
        """Return the message columns of the expected joints, or None when one is missing."""
        key = tuple(names)
        if key not in self._index_cache:
            position = {n: i for i, n in enumerate(key)}
            if all(n in position for n in self.joint_names):
                self._index_cache[key] = np.array([position[n] for n in self.joint_names])
            else:
                self._index_cache[key] = None
        return self._index_cache[key]

    def _slot(self, stamp_ns: int) -> dict | None:
        """Return the pending slot of a stamp, or None (and count) when it is too old."""
        if self._last_complete is not None and stamp_ns <= self._last_complete:
            self.drops['late_message'] += 1
            return None
        slot = self._pending.get(stamp_ns)
        if slot is None:
            if len(self._pending) >= self._max_pending:
                oldest = min(self._pending)
                del self._pending[oldest]
                self.drops['incomplete_sample'] += 1
            slot = {'force': np.full(len(self.legs), np.nan), 'n_force': 0}
            self._pending[stamp_ns] = slot
        return slot

    def add_joint_state(self, stamp_ns: int, names: Sequence[str], position: Sequence[float],
                        effort: Sequence[float]) -> list[JoinedSample]:
        """Add a joint_states message (positions rad, efforts = currents A)."""
        cols = self._columns(names)
        if cols is None:
            self.drops['missing_joint'] += 1
            return []
        if len(position) != len(names) or len(effort) != len(names):
            self.drops['joint_state_length'] += 1
            return []
        slot = self._slot(stamp_ns)
        if slot is None:
            return []
        slot['position'] = np.asarray(position, dtype=np.float64)[cols]
        slot['current'] = np.asarray(effort, dtype=np.float64)[cols]
        return self._complete(stamp_ns)

    def add_joint_command(self, stamp_ns: int, names: Sequence[str],
                          position: Sequence[float]) -> list[JoinedSample]:
        """Add a joint_commands message (commanded positions, rad)."""
        cols = self._columns(names)
        if cols is None:
            self.drops['missing_joint'] += 1
            return []
        if len(position) != len(names):
            self.drops['joint_command_length'] += 1
            return []
        slot = self._slot(stamp_ns)
        if slot is None:
            return []
        slot['command'] = np.asarray(position, dtype=np.float64)[cols]
        return self._complete(stamp_ns)

    def add_force(self, leg: str, stamp_ns: int, force_n: float) -> list[JoinedSample]:
        """Add a foot's normal force (N) of a foot_wrench message."""
        i = self._leg_index.get(leg)
        if i is None:
            self.drops['unknown_leg'] += 1
            return []
        slot = self._slot(stamp_ns)
        if slot is None:
            return []
        if np.isnan(slot['force'][i]):
            slot['n_force'] += 1
        slot['force'][i] = float(force_n)
        return self._complete(stamp_ns)

    def add_many(self, joint_states: tuple, joint_commands: tuple,
                 forces: Mapping[str, tuple]) -> JoinBatch | None:
        """Join a batch of messages at once, as the ``add_*`` calls in index order would.

        Args:
            joint_states: ``(index, stamp_ns, names, position, effort)``: int64 (n,) message
                indexes and stamps, the names, float64 (n, len(names)) positions and efforts.
            joint_commands: ``(index, stamp_ns, names, position)``, the same.
            forces: leg -> ``(index, stamp_ns, force_n)``: int64 (n,), int64 (n,), float64
                (n,); a leg left out has no message in the batch.

        ``index`` is each message's position in the bag order: strictly increasing per topic,
        distinct over the batch. The result, ``drops`` and the pending samples are those of
        ``add_joint_state`` / ``add_joint_command`` / ``add_force`` called for every message in
        increasing index order.

        Returns:
            The samples completed, each with the index of the message that completed it; or
            None, with nothing changed, for a batch this cannot join with that guarantee
            (stamps or indexes not strictly increasing per topic, names missing a joint,
            arrays of other lengths, a part already held by a pending sample or a pending
            force that is NaN, more pending samples than ``max_pending`` at some point): feed
            its messages one by one then.

        How (numpy, nothing per message): for every stamp, the index of each of its parts
        (in the batch, already in a pending sample, or absent). A stamp completes at its last
        part, ``c``, and is emitted when no newer stamp completes before; the first completion
        of a newer stamp, ``t``, drops it ('incomplete_sample' if it had a slot by then) and
        makes its later parts 'late_message'; a stamp with no newer completion stays pending.
        """
        batch = self._batch_topics(joint_states, joint_commands, forces)
        if batch is None:
            return None
        index, stamps, rows, values, unknown = batch
        n_legs = len(self.legs)
        n_parts = 2 + n_legs
        # The usual batch: every topic has the same stamps (every sample whole in the batch).
        same = all(len(st) == len(stamps[0]) for st in stamps) and all(
            np.array_equal(st, stamps[0]) for st in stamps[1:])
        if not all(_increasing(st) for st in (stamps[:1] if same else stamps)):
            return None
        late = 0
        if self._last_complete is not None:
            # Parts stamped at or before the last completed sample are late whenever they come.
            for p in range(n_parts):
                cut = int(np.searchsorted(stamps[p], self._last_complete, side='right'))
                if cut:
                    late += cut
                    index[p], stamps[p], rows[p] = index[p][cut:], stamps[p][cut:], rows[p][cut:]
        pending = self._pending
        if same and not pending:
            # One row per stamp, the same in every topic.
            union = stamps[0]
            where = [None] * n_parts
            parts = index
        else:
            got = self._union(index, stamps, pending)
            if got is None:
                return None
            union, where, parts = got
        # c: the last part of each stamp (absent: never); f: the first; t: the first completion
        # of a newer stamp.
        complete = reduce(np.maximum, parts)
        first = reduce(np.minimum, parts)
        n = len(union)
        newer = np.full(n, _ABSENT, dtype=np.int64)
        if n > 1:
            newer[:-1] = np.minimum.accumulate(complete[::-1])[::-1][1:]
        emitted = complete < newer
        every = bool(emitted.all())
        if every:
            # Every stamp emitted (the usual batch): none dropped, no part late.
            emit = np.arange(n)
            dropped = None
            slot = np.ones(n, dtype=bool)
        else:
            emit = np.flatnonzero(emitted)
            slot = first < newer
            dropped = np.flatnonzero(slot & ~emitted)
        if not self._fits(first, complete, newer, slot):
            return None
        # Commit.
        out = self._gather(emit, complete, union, where, rows, values)
        keep = np.zeros(0, dtype=np.int64)
        if not every:
            # Late: parts of stamps not emitted that come after a newer stamp completed.
            lost = np.flatnonzero(~emitted)
            after = newer[lost]
            for p in range(n_parts):
                mine = parts[p][lost]
                late += int(np.count_nonzero((mine > after) & (mine != _ABSENT)))
            incomplete = int(np.count_nonzero(newer[dropped] != _ABSENT))
            if incomplete:
                self.drops['incomplete_sample'] += incomplete
            keep = dropped[newer[dropped] == _ABSENT]
        if late:
            self.drops['late_message'] += late
        if unknown:
            self.drops['unknown_leg'] += unknown
        if len(emit):
            self._last_complete = int(union[emit[-1]])
        self._keep_pending(keep, first, union, where, rows, values)
        return out

    def _batch_topics(self, joint_states: tuple, joint_commands: tuple,
                      forces: Mapping[str, tuple]) -> tuple | None:
        """Check a batch's columns; return per part (states, commands, legs) its arrays.

        Returns:
            (index, stamps, rows, values, unknown): per part the int64 message indexes, stamps
            and rows into its values; the values (positions and currents of the expected
            joints, commands, forces); the count of messages of unknown legs. None when the
            batch cannot go at once.
        """
        empty = np.zeros(0, dtype=np.int64)
        index, stamps, values = [], [], []
        for columns, arrays in ((joint_states, 2), (joint_commands, 1)):
            idx, st, names = columns[0], columns[1], columns[2]
            idx, st = np.asarray(idx), np.asarray(st)
            if not _same_length(idx, st) or not _increasing(idx):
                return None
            # (An empty topic gives nothing: placeholders, never read.)
            got = [(np.zeros((0, len(self.joint_names))), np.arange(len(self.joint_names)))
                   ] * arrays
            if len(st):
                got = []
                cols = self._columns(names)
                if cols is None:
                    return None
                for x in columns[3:3 + arrays]:
                    x = np.asarray(x)
                    if x.shape != (len(st), len(names)) or x.dtype.kind not in 'biuf':
                        return None
                    got.append((x, cols))
            index.append(idx.astype(np.int64, copy=False))
            stamps.append(st.astype(np.int64, copy=False))
            values.append(got)
        unknown = sum(len(np.asarray(columns[1])) for leg, columns in forces.items()
                      if leg not in self._leg_index)
        for leg in self.legs:
            columns = forces.get(leg)
            if columns is None:
                index.append(empty)
                stamps.append(empty)
                values.append(np.zeros(0))
                continue
            idx, st, force = (np.asarray(x) for x in columns)
            if (not _same_length(idx, st) or not _increasing(idx) or force.shape != st.shape
                    or force.dtype.kind not in 'biuf'):
                return None
            index.append(idx.astype(np.int64, copy=False))
            stamps.append(st.astype(np.int64, copy=False))
            values.append(force)
        rows = [np.arange(len(st)) for st in stamps]
        return index, stamps, rows, values, unknown

    def _union(self, index: list, stamps: list, pending: dict) -> tuple | None:
        """Place the parts of every stamp of the batch and of the pending samples.

        Returns:
            (union, where, parts): the sorted stamps; per part the union row of each message;
            per part the (len(union),) index of that part of each stamp (``_BEFORE`` when in a
            pending sample, ``_ABSENT`` when nowhere). None when a part would come twice.
        """
        n_parts = len(index)
        held = np.array(sorted(pending), dtype=np.int64)
        every = np.concatenate([*stamps, held])
        every.sort(kind='stable')  # sorted runs: a merge
        union = every[np.concatenate(([True], every[1:] != every[:-1]))] if len(every) else every
        where = [np.searchsorted(union, st) for st in stamps]
        parts = [np.full(len(union), _ABSENT, dtype=np.int64) for _ in range(n_parts)]
        for p in range(n_parts):
            parts[p][where[p]] = index[p]
        for stamp, slot in pending.items():
            j = int(np.searchsorted(union, stamp))
            present = [('position' in slot), ('command' in slot)]
            force = slot['force']
            known = ~np.isnan(force)
            if int(np.count_nonzero(known)) != slot['n_force']:
                return None  # a NaN force counted: which leg it was is not known
            present += known.tolist()
            for p, there in enumerate(present):
                if there:
                    if parts[p][j] != _ABSENT:
                        return None
                    parts[p][j] = _BEFORE
        return union, where, parts

    def _fits(self, first: IntArray, complete: IntArray, newer: IntArray,
              slot: np.ndarray) -> bool:
        """Return whether the pending samples stay within ``max_pending`` (no eviction)."""
        held = len(self._pending)
        created = slot & (first != _BEFORE)
        born = first[created]
        n_created = len(born)
        limit = self._max_pending
        if held + n_created <= limit:
            return True
        # A slot lives from its first part to its completion or the first newer completion:
        # min(c, t), non-decreasing in the stamp (a suffix minimum of c).
        gone = np.minimum(complete, newer)[slot]
        gone = gone[gone != _ABSENT]
        if not (born[1:] > born[:-1]).all():
            born = np.sort(born)
        # Slot k is created with k + held - (slots gone before it) alive: below the limit when
        # at least k + held - limit + 1 are gone, i.e. gone[k + held - limit] < born[k].
        k0 = limit - held
        need = np.arange(k0, n_created) + held - limit
        if len(need) and need[-1] >= len(gone):
            return False
        return bool((gone[need] < born[k0:]).all())

    def _gather(self, emit: IntArray, complete: IntArray, union: IntArray, where: list,
                rows: list, values: list) -> JoinBatch:
        """Return the emitted samples' values (from the batch or the pending slots)."""
        m = len(emit)
        n_legs = len(self.legs)
        n_joints = len(self.joint_names)
        (position, cols), (current, _) = values[0]
        (command, ccols), = values[1]
        if where[0] is None:
            srows, crows = rows[0][emit], rows[1][emit]
            frows = [rows[2 + i][emit] for i in range(n_legs)]
        else:
            srows, crows = (self._rows_of(emit, where[p], rows[p], len(union)) for p in (0, 1))
            frows = [self._rows_of(emit, where[2 + i], rows[2 + i], len(union))
                     for i in range(n_legs)]
        out_p = _take(position, srows, cols, n_joints)
        out_c = _take(current, srows, cols, n_joints)
        out_q = _take(command, crows, ccols, n_joints)
        # Leg-major, then seen transposed: (m, legs) whose columns are contiguous.
        force_t = np.empty((n_legs, m))
        for i in range(n_legs):
            force_t[i] = _take(values[2 + i], frows[i], None, 0)
        force = force_t.T
        if where[0] is not None and self._pending:
            # Parts that were already pending.
            for k in np.flatnonzero(np.isin(union[emit], np.array(list(self._pending)))):
                held = self._pending[int(union[emit[k]])]
                if srows[k] < 0:
                    out_p[k], out_c[k] = held['position'], held['current']
                if crows[k] < 0:
                    out_q[k] = held['command']
                for i in range(n_legs):
                    if frows[i][k] < 0:
                        force[k, i] = held['force'][i]
        return JoinBatch(complete[emit], union[emit], force, out_p, out_q, out_c)

    @staticmethod
    def _rows_of(select: IntArray, where: IntArray, rows: IntArray, n: int) -> IntArray:
        """Return the message row of each selected union row (-1: not in the batch)."""
        at = np.full(n, -1, dtype=np.int64)
        at[where] = rows
        return at[select]

    def _keep_pending(self, keep: IntArray, first: IntArray, union: IntArray, where: list,
                      rows: list, values: list) -> None:
        """Set the pending samples after the batch: those kept, then the new ones by birth."""
        if not len(keep) and not self._pending:
            return
        n_legs = len(self.legs)
        if where[0] is None:
            at = [None] * (2 + n_legs)  # (common case: every row of every topic is its stamp)
        else:
            at = [self._rows_of(keep, where[p], rows[p], len(union)) for p in range(2 + n_legs)]
        kept = {int(union[j]): k for k, j in enumerate(keep)}
        new: dict[int, dict] = {}
        for stamp, slot in self._pending.items():
            if stamp in kept:
                new[stamp] = slot
        born = [j for j in keep if first[j] != _BEFORE]
        born.sort(key=lambda j: int(first[j]))
        for j in born:
            new[int(union[j])] = {'force': np.full(n_legs, np.nan), 'n_force': 0}
        for stamp, k in kept.items():
            slot = new[stamp]
            row = [int(rows[p][keep[k]]) if a is None else int(a[k]) for p, a in enumerate(at)]
            if row[0] >= 0:
                (position, cols), (current, _) = values[0]
                slot['position'] = np.asarray(position[row[0]], dtype=np.float64)[cols]
                slot['current'] = np.asarray(current[row[0]], dtype=np.float64)[cols]
            if row[1] >= 0:
                (command, ccols), = values[1]
                slot['command'] = np.asarray(command[row[1]], dtype=np.float64)[ccols]
            for i in range(n_legs):
                if row[2 + i] >= 0:
                    slot['n_force'] += 1
                    slot['force'][i] = float(values[2 + i][row[2 + i]])
        self._pending = new

    def _complete(self, stamp_ns: int) -> list[JoinedSample]:
        """Emit the sample of ``stamp_ns`` if complete, dropping older incomplete ones."""
        slot = self._pending[stamp_ns]
        if slot['n_force'] < len(self.legs) or 'position' not in slot or 'command' not in slot:
            return []
        for older in [s for s in self._pending if s < stamp_ns]:
            del self._pending[older]
            self.drops['incomplete_sample'] += 1
        del self._pending[stamp_ns]
        self._last_complete = stamp_ns
        return [JoinedSample(stamp_ns, slot['force'], slot['position'], slot['command'],
                             slot['current'])]


def _same_length(index: np.ndarray, stamps: np.ndarray) -> bool:
    """Return whether a topic's indexes and stamps are 1-D integers of one length."""
    if index.ndim != 1 or stamps.shape != index.shape:
        return False
    return not len(index) or (index.dtype.kind in 'iu' and stamps.dtype.kind in 'iu')


def _increasing(values: np.ndarray) -> bool:
    """Return whether a 1-D array increases strictly."""
    return bool((values[1:] > values[:-1]).all())


def _take(values: np.ndarray, rows: IntArray, cols: IntArray | None, width: int) -> FloatArray:
    """Return ``values[rows][:, cols]`` (``values[rows]`` without cols) as float64.

    Rows are increasing but for -1 rows (parts that were pending), left unset in a new array
    for the caller to fill. A range of rows is a slice: the result may share memory with
    ``values`` (only when no row is -1).
    """
    m = len(rows)
    if m and rows.min() < 0:
        ok = rows >= 0
        out = np.empty((m, width) if cols is not None else m)
        out[ok] = _take(values, rows[ok], cols, width)
        return out
    if m and rows[-1] - rows[0] == m - 1:
        picked = values[rows[0]:rows[0] + m]  # increasing and distinct: a range
    else:
        picked = values.take(rows, axis=0)
    if cols is not None and not (len(cols) == values.shape[1] and _identity(cols)):
        picked = picked.take(cols, axis=1)
    return picked.astype(np.float64, copy=False)


def _identity(cols: IntArray) -> bool:
    """Return whether ``cols`` is 0, 1, 2, ..."""
    return bool((cols == np.arange(len(cols))).all())


__all__ = ['JoinBatch', 'JoinedSample', 'SampleJoiner']
