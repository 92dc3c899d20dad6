"""`legged-terrain info` reports the versions a user needs to report a problem."""

import json
import shutil
import subprocess

import legged_terrain


def _run(*args: str) -> subprocess.CompletedProcess:
    executable = shutil.which('legged-terrain')
    assert executable, 'legged-terrain is not on PATH: source env.sh'
    return subprocess.run([executable, *args], capture_output=True, text=True, timeout=60,
                          check=False)


def test_info_prints_versions_of_package_rclpy_rmw_and_interfaces():
    result = _run('info', '--format', 'json')
    assert result.returncode == 0, result.stderr
    info = json.loads(result.stdout)
    assert info['legged_terrain'] == legged_terrain.__version__
    assert info['legged_terrain_msgs'] == legged_terrain.__version__
    assert info['rclpy'].startswith('7.')  # Jazzy's rclpy is 7.x
    assert info['rmw_implementation'] == 'rmw_fastrtps_cpp'
    assert info['rmw_version'][0].isdigit()


def test_help_lists_commands_and_no_command_is_an_error():
    result = _run('--help')
    assert result.returncode == 0
    assert 'info' in result.stdout
    result = _run()
    assert result.returncode == 2
