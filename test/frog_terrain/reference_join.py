"""Reference copy of frog_terrain.join before the batch path (kept in the tests only).

The readable message-by-message implementation that ``SampleJoiner.add_many`` is checked
against, bit for bit (``test_join_kernel.py``). Do not change it: it is the specification.
"""

from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]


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


__all__ = ['JoinedSample', 'SampleJoiner']
