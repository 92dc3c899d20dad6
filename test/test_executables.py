"""Every executable declared in setup.py resolves the way `ros2 run` does, starts and exits.

`ros2 run legged_terrain <exe>` looks the package's prefix up in the ament index and runs
`<prefix>/lib/legged_terrain/<exe>`; this test does exactly that, with no `ros2` command.
"""

import ast
from glob import glob
import importlib.metadata
import os
from pathlib import Path
import re
import signal
import subprocess
import time

import pytest

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parents[1]

# Parameters an executable needs to start, when its defaults alone are not enough.
EXTRA_ARGS: dict[str, list[str]] = {}

# Command-line programs (not nodes): run with --help instead of start/stop.
PROGRAMS = {'legged-terrain'}


def _setup_constant(name: str) -> object:
    """Return the literal value of a top-level constant of setup.py."""
    tree = ast.parse((ROOT / 'setup.py').read_text(encoding='utf-8'))
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(getattr(t, 'id', '') == name
                                                for t in node.targets):
            return ast.literal_eval(node.value)
    raise AssertionError(f'setup.py defines no {name}')


def declared_executables() -> set[str]:
    """Apply setup.py's documented rule: every node module with a top-level main(args=None)."""
    names = {entry.split('=')[0].strip() for entry in _setup_constant('APPLICATION_EXECUTABLES')}
    for folder in _setup_constant('NODE_FOLDERS'):
        for path in glob(str(ROOT / folder / '*.py')):
            name = Path(path).stem
            if not name.startswith('_') and re.search(r'^def main\(args=None\)',
                                                        Path(path).read_text(), re.MULTILINE):
                names.add(name)
    return names


def installed_entry_points() -> set[str]:
    distribution = importlib.metadata.distribution('legged_terrain')
    return {ep.name for ep in distribution.entry_points if ep.group == 'console_scripts'}


def resolve(executable: str) -> Path:
    """Resolve an executable exactly as `ros2 run legged_terrain <executable>` does."""
    from ament_index_python.packages import get_package_prefix

    return Path(get_package_prefix('legged_terrain')) / 'lib' / 'legged_terrain' / executable


def test_build_is_current_with_setup_py():
    """The installed console scripts are the ones setup.py declares (run scripts/setup.sh)."""
    assert installed_entry_points() == declared_executables()


@pytest.mark.parametrize('executable', sorted(declared_executables()))
def test_executable_resolves_starts_and_exits_cleanly(executable):
    path = resolve(executable)
    assert path.is_file(), f'{path} missing: ros2 run would not find {executable}'
    assert os.access(path, os.X_OK), f'{path} is not executable'
    if executable in PROGRAMS:
        result = subprocess.run([str(path), '--help'], capture_output=True, text=True,
                                timeout=60, check=False)
        assert result.returncode == 0, result.stderr
        assert 'usage' in result.stdout
        return
    process = subprocess.Popen([str(path), '--ros-args', *EXTRA_ARGS.get(executable, [])],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 4.0
        while time.monotonic() < deadline and process.poll() is None:
            time.sleep(0.1)
        assert process.poll() is None, (
            f'{executable} exited early with {process.returncode}: {process.communicate()[1]}')
        process.send_signal(signal.SIGINT)
        _, stderr = process.communicate(timeout=30)
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()
    assert process.returncode == 0, f'{executable} exited with {process.returncode}: {stderr}'
    assert 'Traceback' not in stderr, stderr
