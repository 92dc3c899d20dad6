"""The common main(): executor choice, clean exit on SIGINT, clear failure on bad settings."""

import os
from pathlib import Path
import signal
import subprocess
import time

import pytest

pytestmark = pytest.mark.ros


def _executable(name: str) -> str:
    from ament_index_python.packages import get_package_prefix

    return str(Path(get_package_prefix('legged_terrain')) / 'lib' / 'legged_terrain' / name)


def test_unknown_executor_is_refused_with_the_variable_named():
    env = dict(os.environ, LEGGED_TERRAIN_EXECUTOR='threads')
    result = subprocess.run([_executable('contact_detector')], env=env, capture_output=True,
                            text=True, timeout=60, check=False)
    assert result.returncode == 1
    assert 'LEGGED_TERRAIN_EXECUTOR' in result.stderr
    assert 'threads' in result.stderr


@pytest.mark.parametrize('executor', ['single', 'events'])
def test_both_executors_start_and_stop_cleanly_on_sigint_and_sigterm(executor):
    env = dict(os.environ, LEGGED_TERRAIN_EXECUTOR=executor)
    for sig in (signal.SIGINT, signal.SIGTERM):
        process = subprocess.Popen([_executable('contact_detector')], env=env,
                                   stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        time.sleep(3.0)
        assert process.poll() is None, process.communicate()[1]
        process.send_signal(sig)
        _, stderr = process.communicate(timeout=30)
        assert process.returncode == 0, stderr
        assert 'Traceback' not in stderr
