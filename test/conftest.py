"""Test-wide set-up: an isolated ROS 2 domain for this pytest run, and shared fixtures.

Every pytest process (a run, and each of its pytest-xdist workers) takes a ROS_DOMAIN_ID of its
own (locked with a file so that parallel runs and workers on the machine never share one) and
ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, before any test initialises rclpy; processes started by
tests inherit both.
"""

import os
from pathlib import Path
import sys

import pytest

from legged_terrain.ros.domain import claim_domain_id

ROOT = Path(__file__).resolve().parents[1]
TEST_DIR = Path(__file__).resolve().parent

# Tests are imported with --import-mode=importlib (pytest.ini), so that test folders named like
# the packages (test/legged_terrain/...) never shadow them; shared helpers are the `support`
# package of this folder.
if str(TEST_DIR) not in sys.path:
    sys.path.append(str(TEST_DIR))
SHARED_DATA = ROOT.parent / 'shared' / 'data'

def pytest_configure(config: pytest.Config) -> None:
    claim_domain_id()
    # Plots in tests never need a display.
    os.environ.setdefault('MPLBACKEND', 'Agg')


@pytest.fixture(scope='session')
def shared_data() -> Path:
    """Return ../shared/data, or skip the test when the folder is absent (a user's fresh clone)."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f'real bag files not available: {SHARED_DATA} is absent (only in the '
                    'project workspace and CI)')
    return SHARED_DATA


@pytest.fixture()
def rclpy_context():
    """Yield an initialised rclpy context for in-process node tests, shut down afterwards."""
    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context)
    try:
        yield context
    finally:
        rclpy.try_shutdown(context=context)
