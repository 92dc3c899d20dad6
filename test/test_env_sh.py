"""`source env.sh` gives a bare shell the whole environment, without re-executing Python."""

import os
from pathlib import Path
import subprocess

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _bare_shell(script: str) -> subprocess.CompletedProcess:
    """Run ``script`` in bash with an environment as empty as a fresh login's."""
    env = {'HOME': os.environ.get('HOME', '/root'), 'PATH': '/usr/local/bin:/usr/bin:/bin'}
    return subprocess.run(['bash', '-c', script], cwd=ROOT, env=env, capture_output=True,
                          text=True, timeout=120, check=False)


@pytest.mark.skipif(os.environ.get('ROS_DISTRO') == 'jazzy',
                    reason='with a system ROS 2 Jazzy the shell needs /opt/ros/jazzy sourced')
def test_env_sh_gives_interpreter_ros_packages_and_command_line():
    result = _bare_shell(
        'set -eu; source env.sh; '
        'python -c "import rclpy, legged_terrain_msgs.msg, hade_impedance, frog_terrain; '
        'print(rclpy.__file__)"; '
        'command -v legged-terrain; '
        'echo "guard=$_ROS_WHEELS_BOOTSTRAP_COMPLETE"; '
        'source env.sh; echo "path=$PATH"')
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert lines[0].startswith(str(ROOT / '.venv'))
    assert lines[1].endswith('/bin/legged-terrain')
    # The bootstrapper re-executes Python on every start unless its guard is set.
    assert 'guard=1' in lines
    path = next(line for line in lines if line.startswith('path='))[len('path='):].split(':')
    assert path.count(str(ROOT / '.venv' / 'bin')) == 1, 'sourcing twice duplicated PATH'


def test_env_sh_without_setup_says_what_to_do(tmp_path):
    (tmp_path / 'env.sh').write_text((ROOT / 'env.sh').read_text())
    env = {'HOME': os.environ.get('HOME', '/root'), 'PATH': '/usr/bin:/bin'}
    result = subprocess.run(['bash', '-c', 'source ./env.sh; echo "status=$?"'], cwd=tmp_path,
                            env=env, capture_output=True, text=True, timeout=60, check=False)
    assert 'status=1' in result.stdout
    assert 'scripts/setup.sh' in result.stderr
