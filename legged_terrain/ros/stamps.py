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


RESTART = 'restart'
"""What :meth:`MessageClock.observe` returns for a stamp that shows a restarted source."""

FUTURE_STAMP = 'future_stamp'
"""What it returns for a stamp far ahead of the newest, not (yet) confirmed: the node drops the
message and counts it under this name."""


class MessageClock:
    """The newest input stamp of a node, and detection of a restarted source.

    A stamp more than ``jump_back_s`` behind the newest one is a restart: the source started
    again. A stamp more than ``jump_forward_s`` ahead of it is held in doubt: a single such
    stamp is a glitch (a corrupt or unset clock field), dropped, and the stream goes on as
    before; a later stamp within ``jump_back_s`` after it confirms that the source's clock moved
    on (a new session of the robot, a recording resumed after a pause), and is a restart. The
    same stamp again (the other topics of the tick that carried the glitch) confirms nothing.

    Attributes:
        now_ns: the newest stamp accepted (ns), None before the first.
        restarts: how many restarts were detected.
        last_jump_ns: how far the stamps jumped at the last restart, ns (positive: back).
        doubted_ns: the far-ahead stamp held in doubt, None when there is none.
    """

    def __init__(self, jump_back_s: float = 1.0, jump_forward_s: float = 60.0) -> None:
        if not jump_back_s > 0.0:
            raise ValueError(f'jump_back_s must be > 0, got {jump_back_s}')
        if not jump_forward_s > 0.0:
            raise ValueError(f'jump_forward_s must be > 0, got {jump_forward_s}')
        self.jump_back_ns = round(jump_back_s * NS_PER_S)
        self.jump_forward_ns = round(jump_forward_s * NS_PER_S)
        self.now_ns: int | None = None
        self.restarts = 0
        self.last_jump_ns = 0
        self.doubted_ns: int | None = None

    def observe(self, stamp_ns: int) -> str:
        """Take an input stamp; return '' (go on), :data:`RESTART` or :data:`FUTURE_STAMP`.

        RESTART: the stamp is more than ``jump_back_s`` behind the newest one, or a far-ahead
        stamp at most ``jump_back_s`` after the one held in doubt; the clock starts again
        from it. FUTURE_STAMP: more than ``jump_forward_s`` ahead of the newest one and not
        confirmed: the caller drops the message. A negative stamp changes nothing (the node's
        order check drops it). Any other stamp only advances ``now_ns`` (a late one leaves it).
        """
        if stamp_ns < 0:
            return ''
        now = self.now_ns
        if now is not None and stamp_ns - now > self.jump_forward_ns:
            doubted, self.doubted_ns = self.doubted_ns, stamp_ns
            if doubted is None or not doubted < stamp_ns <= doubted + self.jump_back_ns:
                return FUTURE_STAMP
            return self._restart(stamp_ns)
        self.doubted_ns = None
        if now is not None and now - stamp_ns > self.jump_back_ns:
            return self._restart(stamp_ns)
        if now is None or stamp_ns > now:
            self.now_ns = stamp_ns
        return ''

    def _restart(self, stamp_ns: int) -> str:
        self.restarts += 1
        self.last_jump_ns = (self.now_ns or 0) - stamp_ns
        self.now_ns = stamp_ns
        self.doubted_ns = None
        return RESTART

    def observe_batch(self, stamps_ns: npt.NDArray[np.int64]) -> int | None:
        """Return ``now_ns`` after observing ``stamps_ns`` in order, or None on anything else.

        Nothing changes: the caller that goes on with the batch sets ``now_ns`` to the value
        returned; None means that :meth:`observe` would detect a restart among them (the
        caller then takes the stamps one by one), or a far-ahead stamp, a negative one or one
        held in doubt.
        """
        if len(stamps_ns) == 0:
            return self.now_ns
        if self.doubted_ns is not None or (stamps_ns < 0).any():
            return None
        newest = np.maximum.accumulate(stamps_ns)
        before = np.empty_like(newest)
        before[1:] = newest[:-1]
        if self.now_ns is None:
            before[0] = stamps_ns[0]
        else:
            before[0] = self.now_ns
            np.maximum(before, self.now_ns, out=before)
        if ((before - stamps_ns > self.jump_back_ns).any()
                or (stamps_ns - before > self.jump_forward_ns).any()):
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
    way = 'back' if clock.last_jump_ns >= 0 else 'forward'
    return (f'message time jumped {way} {abs(clock.last_jump_ns) / NS_PER_S:.3f} s on {topic} '
            f'(source restarted?): state reset (restart {clock.restarts})')


__all__ = ['FUTURE_STAMP', 'RESTART', 'MessageClock', 'in_order_batch', 'order_problem',
           'restart_text', 'seconds_batch']
