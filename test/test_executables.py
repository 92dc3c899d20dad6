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


def _namespace(executable: str) -> str:
    """Return the namespace one executable's nodes run in (each its own: no cross-talk)."""
    return f'/lt_exe_{executable}'


@pytest.fixture(scope='module')
def started_nodes():
    """Start every node executable at once, each in a namespace of its own; stop them together.

    Waits until each one's nodes are on the ROS graph (seen by a probe node over DDS), holds
    them a second more, then interrupts them all. Yields, per executable, (still running once
    up, exit status, stderr, seconds until its node was seen or None).
    """
    import rclpy
    from rclpy.context import Context

    executables = sorted(declared_executables() - PROGRAMS)
    processes = {}
    for executable in executables:
        processes[executable] = subprocess.Popen(
            [str(resolve(executable)), '--ros-args', '-r',
             f'__ns:={_namespace(executable)}', *EXTRA_ARGS.get(executable, [])],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    started = time.monotonic()
    context = Context()
    rclpy.init(context=context)
    seen: dict[str, float] = {}
    try:
        probe = rclpy.create_node('lt_executables_probe', context=context)
        deadline = started + 90.0   # all of them import rclpy at once on a loaded machine
        while len(seen) < len(executables) and time.monotonic() < deadline:
            namespaces = {ns for _, ns in probe.get_node_names_and_namespaces()}
            for executable in executables:
                if executable not in seen and _namespace(executable) in namespaces:
                    seen[executable] = time.monotonic() - started
            if any(processes[e].poll() is not None for e in executables if e not in seen):
                break   # one exited before it was up: no need to wait for the others
            time.sleep(0.1)
        time.sleep(1.0)   # up and spinning: a node that fails on its first timers fails here
        running = {e: processes[e].poll() is None for e in executables}
        probe.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
        for process in processes.values():
            if process.poll() is None:
                process.send_signal(signal.SIGINT)
        results = {}
        for executable, process in processes.items():
            try:
                _, stderr = process.communicate(timeout=30)
            except subprocess.TimeoutExpired:
                process.kill()
                _, stderr = process.communicate()
            results[executable] = (process.returncode, stderr)
    yield {e: (running[e], *results[e], seen.get(e)) for e in executables}


@pytest.mark.parametrize('executable', sorted(declared_executables()))
def test_executable_resolves_starts_and_exits_cleanly(executable, request):
    path = resolve(executable)
    assert path.is_file(), f'{path} missing: ros2 run would not find {executable}'
    assert os.access(path, os.X_OK), f'{path} is not executable'
    if executable in PROGRAMS:
        result = subprocess.run([str(path), '--help'], capture_output=True, text=True,
                                timeout=60, check=False)
        assert result.returncode == 0, result.stderr
        assert 'usage' in result.stdout
        return
    running, returncode, stderr, seen_s = request.getfixturevalue('started_nodes')[executable]
    assert seen_s is not None, (
        f'{executable} never showed a node on the graph (exit status {returncode}): {stderr}')
    assert running, f'{executable} exited early with {returncode}: {stderr}'
    assert returncode == 0, f'{executable} exited with {returncode}: {stderr}'
    assert 'Traceback' not in stderr, stderr


def _start_all(executables: list[str], sigint: object) -> dict[str, subprocess.Popen]:
    """Start every executable at once, SIGINT set to ``sigint`` (SIG_DFL or SIG_IGN) in each."""
    processes = {}
    for executable in executables:
        args = ['--version'] if executable in PROGRAMS else [
            '--ros-args', '-r', f'__ns:=/lt_sig_{executable}']
        processes[executable] = subprocess.Popen(
            [str(resolve(executable)), *args], stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE, text=True,
            preexec_fn=lambda: signal.signal(signal.SIGINT, sigint))
    return processes


def _finish(process: subprocess.Popen, timeout: float = 30.0) -> tuple[int, str]:
    try:
        _, stderr = process.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        process.kill()
        _, stderr = process.communicate()
        return -9, stderr
    return process.returncode, stderr


SIGNAL_CASES = [(signal.SIGINT, 0.05), (signal.SIGINT, 0.12), (signal.SIGINT, 0.2),
                (signal.SIGTERM, 0.1)]
"""(signal, delay after start, s): each executable gets two of them, over two rounds."""


@pytest.mark.parametrize('shift', [0, 1])
def test_signal_during_start_up_is_one_line(shift):
    """A Ctrl-C or SIGTERM while an executable imports: one line, status 130/143, no traceback.

    The children start with SIGINT at its default (SIG_DFL, as from a terminal), all at once,
    executable i getting ``SIGNAL_CASES[(i + 2 * shift) % 4]``: on 2 cores 50-200 ms is inside
    the interpreter's start-up or the imports of rclpy and numpy, before a node is up. 0 is
    accepted too (``legged-terrain --version`` may be done); and so is death by the signal
    itself with nothing on stderr (status -number): a child still in fork/exec of
    ``/usr/bin/env``, before it blocks the signals, which nothing of a program can catch (13
    children start at once on 2 cores here).
    """
    executables = sorted(declared_executables())
    cases = {e: SIGNAL_CASES[(i + 2 * shift) % len(SIGNAL_CASES)]
             for i, e in enumerate(executables)}
    processes = _start_all(executables, signal.SIG_DFL)
    started = time.monotonic()
    for executable in sorted(executables, key=lambda e: cases[e][1]):
        number, delay_s = cases[executable]
        time.sleep(max(0.0, started + delay_s - time.monotonic()))
        processes[executable].send_signal(number)
    for executable, process in processes.items():
        number = cases[executable][0]
        expected = {signal.SIGINT: 130, signal.SIGTERM: 143}[number]
        status, stderr = _finish(process)
        where = f'{executable} ({signal.Signals(number).name} at {cases[executable][1]} s)'
        assert 'Traceback' not in stderr, f'{where}: {stderr}'
        if status == -number and not stderr:
            continue
        assert status in {0, expected}, f'{where} exited with {status}: {stderr}'
        if status == expected:
            lines = stderr.strip().splitlines()
            assert lines and lines[-1] == (f'{executable}: interrupted by '
                                           f'{signal.Signals(number).name}'), stderr


def test_sigint_ignored_at_start_is_no_traceback():
    """Started as a background job (SIGINT ignored, as CI runs the suite): no traceback.

    A SIGINT that comes while it is still ignored (before the launcher's handler) is lost, as
    the shell meant, and the node runs on; one that comes later stops it. Either way the
    process ends by SIGTERM or SIGINT with status 0, 130 or 143 and no traceback; or, when
    the SIGTERM is a second signal during a long import, by the SIGTERM itself (-15).
    """
    executables = ['impedance_estimator', 'terrain_graph']
    processes = _start_all(executables, signal.SIG_IGN)
    time.sleep(0.1)
    for process in processes.values():
        process.send_signal(signal.SIGINT)
    time.sleep(1.0)
    for process in processes.values():
        if process.poll() is None:
            process.send_signal(signal.SIGTERM)
    for executable, process in processes.items():
        status, stderr = _finish(process)
        assert 'Traceback' not in stderr, f'{executable}: {stderr}'
        assert status in {0, 130, 143, -signal.SIGTERM}, f'{executable}: {status}: {stderr}'


def test_installed_scripts_start_through_the_launcher():
    """Each executable is a launcher script: signals blocked until the launcher's handlers."""
    for executable in sorted(declared_executables()):
        text = resolve(executable).read_text(encoding='utf-8')
        assert 'from legged_terrain.cli.launcher import launch' in text, executable
        assert 'import importlib.metadata' not in text and 'load_entry_point' not in text
