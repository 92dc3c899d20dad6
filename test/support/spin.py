"""Spinning an executor until a condition holds."""

from collections.abc import Callable
import time


def spin_until(executor, condition: Callable[[], bool], guard_s: float = 15.0) -> bool:
    """Spin ``executor`` until ``condition()``; the guard only prevents a hang (not timing)."""
    end = time.monotonic() + guard_s
    while not condition():
        if time.monotonic() > end:
            return False
        executor.spin_once(timeout_sec=0.005)
    return True
