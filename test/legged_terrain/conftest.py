"""Fixtures of the source tests: free UDP ports, spinning until a condition holds."""

from collections.abc import Callable
import socket
import time

import pytest


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(('127.0.0.1', 0))
        return sock.getsockname()[1]


def _spin_until(executor, condition: Callable[[], bool], guard_s: float = 15.0) -> bool:
    """Spin ``executor`` until ``condition()``; the guard only prevents a hang (not timing)."""
    end = time.monotonic() + guard_s
    while not condition():
        if time.monotonic() > end:
            return False
        executor.spin_once(timeout_sec=0.005)
    return True


@pytest.fixture()
def free_udp_port() -> Callable[[], int]:
    return _free_udp_port


@pytest.fixture()
def spin_until():
    return _spin_until
