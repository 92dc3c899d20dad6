"""Two hosts: the latched terrain estimate across a veth pair between two network namespaces.

Runs scripts/two_hosts.py (robot and planner in namespaces of their own, DDS over the pair):
the planner joins late and gets the estimate; the link is cut for 5 s while the robot
publishes a new one, which arrives after the restore, at the planner and at a second planner
that joined during the cut (only the new one: the latched state). Skips, saying why, where network
namespaces cannot be created; removes its namespaces whatever happens.
"""

import json
import os
from pathlib import Path
import shutil
import subprocess
import sys
import uuid

import pytest

pytestmark = [pytest.mark.ros, pytest.mark.slow]

SCRIPT = Path(__file__).resolve().parents[1] / 'scripts' / 'two_hosts.py'


def _ip(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(['ip', *args], capture_output=True, text=True, check=False)


@pytest.fixture()
def prefix():
    """Yield a unique name prefix; delete whatever namespaces and links carry it at the end."""
    if shutil.which('ip') is None:
        pytest.skip('network namespaces: no `ip` command (iproute2)')
    if os.geteuid() != 0:
        pytest.skip('network namespaces: not root')
    name = f'lt{uuid.uuid4().hex[:6]}'
    probe = _ip('netns', 'add', f'{name}_probe')
    if probe.returncode != 0:
        pytest.skip(f'network namespaces cannot be created here: {probe.stderr.strip()}')
    _ip('netns', 'del', f'{name}_probe')
    try:
        yield name
    finally:
        for ns in _ip('netns', 'list').stdout.split():
            if ns.startswith(f'{name}_'):
                _ip('netns', 'del', ns)
        for interface in (f'{name}r', f'{name}p', f'{name}rs', f'{name}ps', f'{name}b'):
            _ip('link', 'del', interface)
        left = [ns for ns in _ip('netns', 'list').stdout.split() if ns.startswith(name)]
        assert not left, f'namespaces left behind: {left}'


@pytest.mark.parametrize('discovery', ['multicast', 'static'])
def test_latched_estimate_reaches_a_late_planner_and_again_after_a_cut_link(prefix, discovery):
    result = subprocess.run(
        [sys.executable, str(SCRIPT), '--json', '--prefix', prefix, '--discovery', discovery,
         '--outage-s', '5', '--timeout-s', '15'],
        capture_output=True, text=True, timeout=80, check=False)
    if result.returncode == 3:
        pytest.skip(result.stderr.strip())
    assert 'Traceback' not in result.stderr, result.stderr
    report = json.loads(result.stdout.splitlines()[-1])
    assert report['ok'], report
    assert result.returncode == 0
    assert report['discovery'] == discovery
    assert report['cut_s'] >= 5.0
    # Estimate 2 was published while the link was cut and came only over the pair, after it.
    assert 0.0 < report['planner_after_restore_s'] < 15.0
    # The planner that joined during the cut got the latched estimate 2 (only) after it.
    assert 0.0 < report['joiner_after_restore_s'] < 15.0
    assert report['joiner_indexes'] == [2]
    assert 0.0 < report['late_join_s'] < 15.0
    assert not [ns for ns in _ip('netns', 'list').stdout.split() if ns.startswith(prefix)]


def test_the_script_refuses_a_bad_prefix_in_one_line():
    result = subprocess.run([sys.executable, str(SCRIPT), '--prefix', 'a-very-long-prefix'],
                            capture_output=True, text=True, timeout=30, check=False)
    assert result.returncode == 2
    assert 'Traceback' not in result.stderr
    assert '--prefix' in result.stderr.splitlines()[-1]
