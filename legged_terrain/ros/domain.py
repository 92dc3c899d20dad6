"""A ROS 2 domain of its own for a test run or a benchmark on a shared machine.

Parallel runs on one machine (two pytest runs, a benchmark beside the tests) must not see each
other's topics. :func:`claim_domain_id` locks a ROS_DOMAIN_ID with a file lock no other run
holds and exports it with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST; processes started afterwards
inherit both. Pure Python, no ROS import: call it before rclpy is initialised.
"""

import fcntl
import os
from pathlib import Path
import tempfile

FIRST_DOMAIN = 101
DOMAINS = 132
"""Domain ids 101..232: clear of the default 0 and within what Fast DDS maps to UDP ports."""

_LOCK = None


def claim_domain_id() -> int:
    """Lock a free domain id, export it (and localhost discovery, Fast DDS); return it.

    The lock is held until this process exits. Raises RuntimeError when every id is taken.
    """
    global _LOCK
    start = os.getpid() % DOMAINS
    for offset in range(DOMAINS):
        domain = FIRST_DOMAIN + (start + offset) % DOMAINS
        handle = open(Path(tempfile.gettempdir()) / f'legged_terrain_ros_domain_{domain}.lock',
                      'w')
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        _LOCK = handle
        os.environ['ROS_DOMAIN_ID'] = str(domain)
        os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
        os.environ.setdefault('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp')
        return domain
    raise RuntimeError(f'no free ROS domain id in {FIRST_DOMAIN}..{FIRST_DOMAIN + DOMAINS - 1}')


__all__ = ['claim_domain_id']
