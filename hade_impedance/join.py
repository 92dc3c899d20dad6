"""Exact-stamp join of a leg's foot force and displacement streams (message time only)."""

from collections import OrderedDict
import heapq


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
        if ns > self.newest_ns:
            self.newest_ns = ns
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
        # Parts wait in stamp order: only the oldest of each stream needs a look.
        if self.force and next(iter(self.force)) < cutoff:
            out['unmatched_foot_wrench'] = _drop_before(self.force, cutoff)
        if self.disp and next(iter(self.disp)) < cutoff:
            out['unmatched_joint_states'] = _drop_before(self.disp, cutoff)
        return out

    def release(self) -> list[tuple[int, float, float]]:
        """Return the complete samples that can be processed, in stamp order."""
        if not self.ready:
            return []
        oldest_partial = min(next(iter(self.force), 1 << 62), next(iter(self.disp), 1 << 62))
        out = []
        while self.ready and self.ready[0][0] < oldest_partial:
            sample = heapq.heappop(self.ready)
            self.released_ns = sample[0]
            out.append(sample)
        return out


def _drop_before(parts: OrderedDict[int, float], cutoff: int) -> int:
    """Drop the parts stamped before ``cutoff`` (ns) from the front; return how many."""
    n = 0
    while parts and next(iter(parts)) < cutoff:
        parts.popitem(last=False)
        n += 1
    return n


__all__ = ['StampJoin']
