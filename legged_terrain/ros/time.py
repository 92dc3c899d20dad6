"""Stamp conversions. Cores use float seconds; joins and keys use integer nanoseconds."""

from builtin_interfaces.msg import Time

NS_PER_S = 1_000_000_000


def stamp_to_ns(stamp: Time) -> int:
    """Return a ``builtin_interfaces/Time`` as integer nanoseconds."""
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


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


__all__ = ['NS_PER_S', 'ns_to_stamp', 's_to_ns', 's_to_stamp', 'stamp_to_ns', 'stamp_to_s']
