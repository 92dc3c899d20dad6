"""Stamp conversions. Cores use float seconds; joins and keys use integer nanoseconds."""

from builtin_interfaces.msg import Time

NS_PER_S = 1_000_000_000
INVALID_STAMP = 'invalid_stamp'
"""The drop-counter reason of a message whose header stamp is refused."""


class StampError(ValueError):
    """A stamp outside the sane window; ``reason`` is the drop-counter key 'invalid_stamp'."""

    reason = INVALID_STAMP


def checked_ns(sec: int, nanosec: int, field: str = 'stamp') -> int:
    """Return a stamp's (sec s, nanosec ns) fields as integer nanoseconds, refusing bad ones.

    A negative ``sec`` is converted (a negative stamp is the nodes' own drop,
    'negative_stamp', counted where the stamp order is checked).

    Raises:
        StampError: one line naming ``field``: ``nanosec`` outside [0, 10^9), which would
            otherwise be added quietly into the seconds.
    """
    if not 0 <= nanosec < NS_PER_S:
        raise StampError(f'{field}.nanosec: expected 0 <= nanosec < 1000000000, got {nanosec}')
    return sec * NS_PER_S + nanosec


def stamp_to_ns(stamp: Time, field: str = 'stamp') -> int:
    """Return a ``builtin_interfaces/Time`` as integer nanoseconds.

    Raises:
        StampError: a ``nanosec`` >= 10^9 (see :func:`checked_ns`).
    """
    return checked_ns(int(stamp.sec), int(stamp.nanosec), field)


def stamp_to_s(stamp: Time) -> float:
    """Return a ``builtin_interfaces/Time`` as float seconds (exact for the same stamp)."""
    return stamp_to_ns(stamp) / NS_PER_S


def ns_to_stamp(ns: int) -> Time:
    """Return integer nanoseconds (>= 0) as a ``builtin_interfaces/Time``."""
    if ns < 0:
        raise ValueError(f'a stamp must be >= 0 ns, got {ns}')
    sec, nanosec = divmod(int(ns), NS_PER_S)
    return Time(sec=sec, nanosec=nanosec)


def s_to_ns(seconds: float) -> int:
    """Return float seconds as integer nanoseconds, rounded (as ``s_to_stamp`` rounds)."""
    return round(seconds * NS_PER_S)


def s_to_stamp(seconds: float) -> Time:
    """Return float seconds (>= 0) as a ``builtin_interfaces/Time``, rounded to the nanosecond."""
    return ns_to_stamp(s_to_ns(seconds))


__all__ = ['INVALID_STAMP', 'NS_PER_S', 'StampError', 'checked_ns', 'ns_to_stamp', 's_to_ns',
           's_to_stamp', 'stamp_to_ns', 'stamp_to_s']
