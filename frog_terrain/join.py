"""Join the source contract's messages of one control tick by exact header stamp (integer ns).

A sample is complete when ``joint_states`` (positions, efforts = motor currents),
``joint_commands`` (commanded positions) and every leg's ``foot_wrench`` (normal force) of the
same stamp have arrived; a robot without commands (``commands=False``) or whose features need
no joint (``states=False``) completes without them, and without efforts (``efforts=False``) its
``joint_states`` may carry none. Streams arrive in stamp order per topic, so once a newer stamp is
complete, an older incomplete one can no longer complete: it is dropped and counted
('incomplete_sample'). The joiner never reads a clock: arrival timing does not matter.
"""

from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


@dataclass(frozen=True)
class JoinedSample:
    """All signals of one tick.

    Stamp (ns), forces (legs,) N, positions and commands (joints,) rad, currents (joints,) A;
    None for a signal the joiner does not wait for.
    """

    stamp_ns: int
    force_n: FloatArray
    position_rad: FloatArray | None
    command_rad: FloatArray | None
    current_a: FloatArray | None


@dataclass
class _PartialSample:
    """The parts of one stamp received so far (None: not yet).

    ``force_n`` is a list (one float per leg, None until received): a numpy array per stamp
    and leg costs more than the join itself.
    """

    force_n: list[float | None]
    forces_received: int = 0
    position_rad: FloatArray | None = None
    current_a: FloatArray | None = None
    command_rad: FloatArray | None = None

    @classmethod
    def empty(cls, n_legs: int) -> '_PartialSample':
        """Return a sample with no part yet."""
        return cls(force_n=[None] * n_legs)


class SampleJoiner:
    """Join joint_states, joint_commands and per-leg foot forces into complete samples.

    Attributes:
        legs: legs whose forces make a sample, in ``force_n`` column order.
        joint_names: joints of a sample, in the order of its position/command/current columns.
        drops: messages or samples dropped, by reason.
    """

    def __init__(self, legs: Sequence[str], joint_names: Sequence[str],
                 max_pending: int = 400, commands: bool = True, efforts: bool = True,
                 states: bool = True) -> None:
        """Expect forces of ``legs`` and joints ``joint_names`` (columns in that order).

        At most ``max_pending`` incomplete stamps are held; a new one beyond drops the oldest.
        ``commands``: wait for ``joint_commands``; ``efforts``: read the efforts (currents);
        ``states``: wait for ``joint_states`` (otherwise they are ignored).
        """
        self.legs = tuple(legs)
        self.commands, self.efforts, self.states = commands, efforts, states
        self._leg_index = {leg: i for i, leg in enumerate(self.legs)}
        self.joint_names = tuple(joint_names)
        self.drops: Counter[str] = Counter()
        self._max_pending = max_pending
        self._pending: dict[int, _PartialSample] = {}  # by stamp, ns
        self._last_complete_ns: int | None = None
        self._columns_of: dict[tuple[str, ...], IntArray | None] = {}  # by message names

    def add_joint_state(self, stamp_ns: int, names: Sequence[str], position: Sequence[float],
                        effort: Sequence[float]) -> list[JoinedSample]:
        """Add a joint_states message (positions rad, efforts = currents A)."""
        if not self.states:
            return []
        cols = self._columns(names)
        if cols is None:
            self.drops['missing_joint'] += 1
            return []
        if len(position) != len(names) or (self.efforts and len(effort) != len(names)):
            self.drops['joint_state_length'] += 1
            return []
        sample = self._sample(stamp_ns)
        if sample is None:
            return []
        sample.position_rad = np.asarray(position, dtype=np.float64)[cols]
        if self.efforts:
            sample.current_a = np.asarray(effort, dtype=np.float64)[cols]
        return self._complete(stamp_ns)

    def add_joint_command(self, stamp_ns: int, names: Sequence[str],
                          position: Sequence[float]) -> list[JoinedSample]:
        """Add a joint_commands message (commanded positions, rad)."""
        if not self.commands:
            return []
        cols = self._columns(names)
        if cols is None:
            self.drops['missing_joint'] += 1
            return []
        if len(position) != len(names):
            self.drops['joint_command_length'] += 1
            return []
        sample = self._sample(stamp_ns)
        if sample is None:
            return []
        sample.command_rad = np.asarray(position, dtype=np.float64)[cols]
        return self._complete(stamp_ns)

    def add_force(self, leg: str, stamp_ns: int, force_n: float) -> list[JoinedSample]:
        """Add a foot's normal force (N) of a foot_wrench message."""
        i = self._leg_index.get(leg)
        if i is None:
            self.drops['unknown_leg'] += 1
            return []
        sample = self._sample(stamp_ns)
        if sample is None:
            return []
        if sample.force_n[i] is None:
            sample.forces_received += 1
        sample.force_n[i] = float(force_n)
        return self._complete(stamp_ns)

    def _columns(self, names: Sequence[str]) -> IntArray | None:
        """Return the message columns of the expected joints, or None when one is missing."""
        key = tuple(names)
        if key not in self._columns_of:
            column = {name: i for i, name in enumerate(key)}
            self._columns_of[key] = (np.array([column[n] for n in self.joint_names])
                                     if all(n in column for n in self.joint_names) else None)
        return self._columns_of[key]

    def _sample(self, stamp_ns: int) -> _PartialSample | None:
        """Return the partial sample of a stamp, or None (and count) when it is too old."""
        if self._last_complete_ns is not None and stamp_ns <= self._last_complete_ns:
            self.drops['late_message'] += 1
            return None
        sample = self._pending.get(stamp_ns)
        if sample is None:
            if len(self._pending) >= self._max_pending:
                del self._pending[min(self._pending)]
                self.drops['incomplete_sample'] += 1
            sample = self._pending[stamp_ns] = _PartialSample.empty(len(self.legs))
        return sample

    def _complete(self, stamp_ns: int) -> list[JoinedSample]:
        """Emit the sample of ``stamp_ns`` if complete, dropping older incomplete ones."""
        sample = self._pending[stamp_ns]
        if (sample.forces_received < len(self.legs)
                or (self.states and sample.position_rad is None)
                or (self.commands and sample.command_rad is None)):
            return []
        for older in [s for s in self._pending if s < stamp_ns]:
            del self._pending[older]
            self.drops['incomplete_sample'] += 1
        del self._pending[stamp_ns]
        self._last_complete_ns = stamp_ns
        return [JoinedSample(stamp_ns, np.array(sample.force_n, dtype=np.float64),
                             sample.position_rad, sample.command_rad, sample.current_a)]


__all__ = ['JoinedSample', 'SampleJoiner']
