"""Fixtures of the source tests: free UDP ports, spinning until a condition holds."""

from collections.abc import Callable
import socket

import pytest
from support.spin import spin_until as spin


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(('127.0.0.1', 0))
        return sock.getsockname()[1]


@pytest.fixture()
def free_udp_port() -> Callable[[], int]:
    return _free_udp_port


@pytest.fixture()
def spin_until():
    return spin


def _write_contract_bag(path, layout, samples, storage='mcap', ground_truth=None):
    """Write samples as the source contract's topics (and optional ground truth) to a bag."""
    from legged_terrain.bag import bagio

    with bagio.BagWriter(path, storage=storage) as writer:
        bagio.add_contract_topics(writer, layout.legs, ground_truth=ground_truth is not None)
        samples = list(samples)
        if ground_truth is not None:
            bagio.write_ground_truth(writer, samples[0].stamp_ns, **ground_truth)
        for sample in samples:
            bagio.write_sample(writer, sample, layout.joints, layout.legs,
                                   commanded=layout.commanded_joints)
    return path


@pytest.fixture()
def write_contract_bag():
    return _write_contract_bag
