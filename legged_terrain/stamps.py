"""Message time of a node's inputs: telling a restarted source from a late message.

Every node computes on header stamps. A stamp a little behind the newest one seen is a late or
out-of-order message and is dropped by the node. A stamp far behind it is something else: the
source started again (a bag replayed again or looped, a simulator or robot controller
restarted) and its clock began anew. Without noticing that, a node would drop every message of
the new run as "stamp backwards" and never produce anything again. :class:`MessageClock` tells
the two apart with one threshold, ``jump_back_s`` (the gait adapter's ``clock_jump_back_s`` has
the same meaning); the node then resets its state and says so.

Pure Python, no ROS import.
"""

NS_PER_S = 1_000_000_000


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


def restart_text(clock: MessageClock, topic: str) -> str:
    """Return the diagnostic text of the restart ``clock`` just detected on ``topic``."""
    return (f'message time jumped back {clock.last_jump_ns / NS_PER_S:.3f} s on {topic} '
            f'(source restarted?): state reset (restart {clock.restarts})')


__all__ = ['MessageClock', 'order_problem', 'restart_text']
