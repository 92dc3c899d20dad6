"""Exact-stamp join of a leg's foot force and displacement streams (message time only)."""

from collections import OrderedDict
import heapq

import numpy as np
import numpy.typing as npt


class StampJoin:
    """Exact-stamp join of one leg's foot force and displacement, released in stamp order.

    A sample is released once both parts have arrived and no older sample still waits for
    its other part; a part whose partner does not arrive within ``window_ns`` of the newest
    stamp is dropped. The released sequence is therefore the same whatever the arrival order
    between the two topics.
    """

    def __init__(self, window_ns: int) -> None:
        self.window_ns = window_ns
        self.force: OrderedDict[int, float] = OrderedDict()
        self.disp: OrderedDict[int, float] = OrderedDict()
        self.ready: list[tuple[int, float, float]] = []
        self.last_force_ns = -1
        self.last_disp_ns = -1
        self.released_ns = -1
        self.newest_ns = -1

    def add(self, kind: str, ns: int, value: float) -> str | None:
        """Add one part; return a drop reason or None."""
        last = self.last_force_ns if kind == 'force' else self.last_disp_ns
        if ns < 0:
            return 'negative_stamp'
        if ns == last:
            return 'duplicate'
        if ns < last or ns <= self.released_ns:
            return 'stamp_backwards'
        if kind == 'force':
            self.last_force_ns = ns
            mine, other = self.force, self.disp
        else:
            self.last_disp_ns = ns
            mine, other = self.disp, self.force
        self.newest_ns = max(self.newest_ns, ns)
        if ns in other:
            partner = other.pop(ns)
            f, d = (value, partner) if kind == 'force' else (partner, value)
            heapq.heappush(self.ready, (ns, f, d))
        else:
            mine[ns] = value
        return None

    def expire(self) -> dict[str, int]:
        """Drop parts too old to be matched; return counts by reason."""
        cutoff = self.newest_ns - self.window_ns
        out = {}
        for name, parts in (('unmatched_foot_wrench', self.force),
                            ('unmatched_joint_states', self.disp)):
            n = 0
            while parts and next(iter(parts)) < cutoff:
                parts.popitem(last=False)
                n += 1
            if n:
                out[name] = n
        return out

    def plan_batch(self, force_position: npt.NDArray[np.int64],
                   force_ns: npt.NDArray[np.int64], disp_position: npt.NDArray[np.int64],
                   disp_ns: npt.NDArray[np.int64]) -> npt.NDArray[np.int64] | None:
        """Return where each sample of a batch is released, or None when it cannot be told.

        The batch holds each part with the position of its message in the input order. When
        nothing waits now, both topics carry the same stamps in the same strictly increasing
        order, after every stamp seen, and no part would wait longer than ``window_ns``,
        adding the parts one by one in position order releases sample ``i`` (stamp
        ``force_ns[i]``) when its second part arrives and drops nothing: the positions of those
        arrivals are returned. Else None (add the parts one by one). Nothing changes; call
        :meth:`commit_batch` when the batch is taken.
        """
        n = len(force_ns)
        if self.force or self.disp or self.ready or len(disp_ns) != n:
            return None
        if n == 0:
            return np.zeros(0, dtype=np.int64)
        if not np.array_equal(force_ns, disp_ns) or force_ns[0] < 0:
            return None
        if n > 1 and not (np.diff(force_ns) > 0).all():
            return None
        first = int(force_ns[0])
        if first <= max(self.last_force_ns, self.last_disp_ns, self.released_ns):
            return None
        trigger = np.maximum(force_position, disp_position)
        # The newest stamp when the last part before the trigger was added: no waiting part
        # may be older than the window then (expire() would drop it).
        position = np.concatenate([force_position, disp_position])
        stamps = np.concatenate([force_ns, disp_ns])
        order = np.argsort(position, kind='stable')
        position, newest = position[order], np.maximum.accumulate(stamps[order])
        newest = np.maximum(newest, self.newest_ns)
        before = np.searchsorted(position, trigger) - 1
        waited = np.where(before >= 0, newest[np.maximum(before, 0)], self.newest_ns)
        if (force_ns < waited - self.window_ns).any():
            return None
        return trigger

    def commit_batch(self, force_ns: npt.NDArray[np.int64]) -> None:
        """Take the batch :meth:`plan_batch` accepted: the state adding it would leave."""
        if len(force_ns):
            last = int(force_ns[-1])
            self.last_force_ns = self.last_disp_ns = self.released_ns = last
            self.newest_ns = max(self.newest_ns, last)

    def release(self) -> list[tuple[int, float, float]]:
        """Return the complete samples that can be processed, in stamp order."""
        oldest_partial = min(next(iter(self.force), 1 << 62), next(iter(self.disp), 1 << 62))
        out = []
        while self.ready and self.ready[0][0] < oldest_partial:
            sample = heapq.heappop(self.ready)
            self.released_ns = sample[0]
            out.append(sample)
        return out


__all__ = ['StampJoin']
