"""Message time of a node's inputs: telling a restarted source from a late message.

Every node computes on header stamps. A stamp a little behind the newest one seen is a late or
out-of-order message and is dropped by the node. A stamp far behind it is something else: the
source started again (a bag replayed again or looped, a simulator or robot controller
restarted) and its clock began anew. Without noticing that, a node would drop every message of
the new run as "stamp backwards" and never produce anything again. :class:`MessageClock` tells
the two apart with one threshold, ``jump_back_s`` (the gait adapter's ``clock_jump_back_s`` has
the same meaning); the node then resets its state and says so.

Pure Python and numpy, no ROS import. The ``*_batch`` functions answer for a whole array of
stamps what the per-message ones answer one by one (the offline processor's batches).
"""

import numpy as np
import numpy.typing as npt

NS_PER_S = 1_000_000_000
_EXACT_NS = 1 << 53   # below this, an int64 stamp converts to float64 exactly


class MessageClock:
    """The newest input stamp of a node, and detection of a restarted source.

    Attributes:
        now_ns: the newest stamp observed (ns), None before the first.
        restarts: how many restarts were detected.
        last_jump_ns: how far the stamps jumped back at the last restart, ns.
    """

    def __init__(self, jump_back_s: float = 1.0) -> None:
        if not jump_back_s > 0.0:
            raise ValueError(f'jump_back_s must be > 0, got {jump_back_s}')
        self.jump_back_ns = round(jump_back_s * NS_PER_S)
        self.now_ns: int | None = None
        self.restarts = 0
        self.last_jump_ns = 0

    def observe(self, stamp_ns: int) -> bool:
        """Take an input stamp; return True when it shows that the source restarted.

        A stamp more than ``jump_back_s`` behind the newest one is a restart: the clock then
        starts again from it. Any other stamp only advances ``now_ns`` (a late one leaves it).
        """
        now = self.now_ns
        if now is not None and now - stamp_ns > self.jump_back_ns:
            self.restarts += 1
            self.last_jump_ns = now - stamp_ns
            self.now_ns = stamp_ns
            return True
        if now is None or stamp_ns > now:
            self.now_ns = stamp_ns
        return False

    def observe_batch(self, stamps_ns: npt.NDArray[np.int64]) -> int | None:
        """Return ``now_ns`` after observing ``stamps_ns`` in order, or None on a restart.

        Nothing changes: the caller that goes on with the batch sets ``now_ns`` to the value
        returned; None means that :meth:`observe` would detect a restart among them (the
        caller then takes the stamps one by one).
        """
        if len(stamps_ns) == 0:
            return self.now_ns
        newest = np.maximum.accumulate(stamps_ns)
        before = np.empty_like(newest)
        before[1:] = newest[:-1]
        if self.now_ns is None:
            before[0] = stamps_ns[0]
        else:
            before[0] = self.now_ns
            np.maximum(before, self.now_ns, out=before)
        if (before - stamps_ns > self.jump_back_ns).any():
            return None
        top = int(newest[-1])
        return top if self.now_ns is None else max(self.now_ns, top)


def order_problem(stamp_ns: int, last_ns: int) -> str:
    """Return '' when ``stamp_ns`` follows ``last_ns`` on a stream, else why it is dropped.

    'negative_stamp': a stamp before 1970 (message time starts at 0); 'duplicate': the same
    stamp again; 'stamp_backwards': an older one.
    """
    if stamp_ns < 0:
        return 'negative_stamp'
    if stamp_ns == last_ns:
        return 'duplicate'
    if stamp_ns < last_ns:
        return 'stamp_backwards'
    return ''


def in_order_batch(stamps_ns: npt.NDArray[np.int64], last_ns: int) -> bool:
    """Return whether every stamp passes :func:`order_problem` after its predecessor."""
    if len(stamps_ns) == 0:
        return True
    return bool(stamps_ns[0] >= 0 and stamps_ns[0] > last_ns
                and (len(stamps_ns) == 1 or (np.diff(stamps_ns) > 0).all()))


def seconds_batch(stamps_ns: npt.NDArray[np.int64]) -> npt.NDArray[np.float64]:
    """Return ``ns / NS_PER_S`` of each stamp, bit for bit as Python's int division gives it."""
    stamps_ns = np.asarray(stamps_ns, dtype=np.int64)
    if len(stamps_ns) == 0 or int(np.abs(stamps_ns).max()) < _EXACT_NS:
        # Both operands are exact doubles: CPython's int true division divides the doubles.
        return stamps_ns.astype(np.float64) / float(NS_PER_S)
    return np.array([ns / NS_PER_S for ns in stamps_ns.tolist()], dtype=np.float64)


def restart_text(clock: MessageClock, topic: str) -> str:
    """Return the diagnostic text of the restart ``clock`` just detected on ``topic``."""
    return (f'message time jumped back {clock.last_jump_ns / NS_PER_S:.3f} s on {topic} '
            f'(source restarted?): state reset (restart {clock.restarts})')


__all__ = ['MessageClock', 'in_order_batch', 'order_problem', 'restart_text', 'seconds_batch']
