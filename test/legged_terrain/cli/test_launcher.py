"""The launcher: a signal while the real main imports is one line and 128 + the signal."""

from pathlib import Path
import signal
import subprocess
import sys
import time

import pytest

from legged_terrain.cli import launcher

SLOW_MODULE = """
import time

time.sleep(2.0)    # a heavy import (rclpy, numpy) on a loaded machine


def main():
    print('main ran')
    return 0
"""

VERY_SLOW_MODULE = """
import time

time.sleep(30.0)


def main():
    return 0
"""

QUICK_MODULE = """
import sys


def main():
    print('ran', sys.argv[1:])
    return 3


def interrupted():
    raise KeyboardInterrupt


def sleeper():
    import time

    time.sleep(30.0)
"""


def _write(tmp_path: Path, name: str, target: str, block: bool) -> Path:
    (tmp_path / 'slow_target.py').write_text(SLOW_MODULE, encoding='utf-8')
    (tmp_path / 'quick_target.py').write_text(QUICK_MODULE, encoding='utf-8')
    (tmp_path / 'very_slow_target.py').write_text(VERY_SLOW_MODULE, encoding='utf-8')
    path = tmp_path / name
    path.write_text(launcher.script(sys.executable, name, target, block), encoding='utf-8')
    path.chmod(0o755)
    return path


def _env(tmp_path: Path) -> dict[str, str]:
    import os

    return {**os.environ, 'PYTHONPATH': os.pathsep.join(
        [str(tmp_path), str(Path(launcher.__file__).parents[2])])}


@pytest.mark.parametrize('block', [True, False])
@pytest.mark.parametrize('number, status', [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_during_a_slow_import_is_one_line(tmp_path, block, number, status):
    """SIGINT (at its default in the child) or SIGTERM during the target's import: recorded,
    then one line once the import is done, and the main is not run."""
    if block and not launcher.env_blocks_signals():
        pytest.skip('/usr/bin/env has no --block-signal here')
    path = _write(tmp_path, 'slow_exe', 'slow_target:main', block)
    process = subprocess.Popen([str(path)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True, env=_env(tmp_path),
                               preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    time.sleep(0.5)
    process.send_signal(number)
    stdout, stderr = process.communicate(timeout=15)
    assert process.returncode == status, stderr
    assert stderr == f'slow_exe: interrupted by {signal.Signals(number).name}\n'
    assert stdout == ''


def _start(path: Path, tmp_path: Path) -> subprocess.Popen:
    return subprocess.Popen([str(path)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=_env(tmp_path),
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def test_a_second_signal_during_the_import_stops_at_once(tmp_path):
    process = _start(_write(tmp_path, 'very_slow_exe', 'very_slow_target:main', True), tmp_path)
    time.sleep(0.5)
    process.send_signal(signal.SIGINT)
    time.sleep(0.3)
    started = time.monotonic()
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=15)
    assert time.monotonic() - started < 10.0      # not the 30 s of the import
    assert process.returncode == -signal.SIGINT and 'Traceback' not in stderr, stderr


def test_sigterm_while_the_main_runs_without_handlers_is_one_line(tmp_path):
    process = _start(_write(tmp_path, 'sleeper_exe', 'quick_target:sleeper', True), tmp_path)
    time.sleep(1.0)
    process.send_signal(signal.SIGTERM)
    _, stderr = process.communicate(timeout=15)
    assert (process.returncode, stderr) == (143, 'sleeper_exe: interrupted by SIGTERM\n')


def test_an_error_without_a_signal_is_not_hidden(tmp_path):
    (tmp_path / 'broken_target.py').write_text('raise ImportError("no such thing")\n',
                                               encoding='utf-8')
    path = _write(tmp_path, 'broken_exe', 'broken_target:main', block=True)
    result = subprocess.run([str(path)], capture_output=True, text=True, env=_env(tmp_path),
                            timeout=30, check=False)
    assert result.returncode == 1 and 'ImportError: no such thing' in result.stderr


def test_main_runs_with_its_arguments_and_status(tmp_path):
    path = _write(tmp_path, 'quick_exe', 'quick_target:main', block=True)
    result = subprocess.run([str(path), 'a', '-p', 'x:=1'], capture_output=True, text=True,
                            env=_env(tmp_path), timeout=30, check=False)
    assert result.returncode == 3, result.stderr
    assert result.stdout == "ran ['a', '-p', 'x:=1']\n"


def test_keyboard_interrupt_out_of_main_is_one_line(tmp_path):
    path = _write(tmp_path, 'quick_exe', 'quick_target:interrupted', block=True)
    result = subprocess.run([str(path)], capture_output=True, text=True, env=_env(tmp_path),
                            timeout=30, check=False)
    assert (result.returncode, result.stderr) == (130, 'quick_exe: interrupted by SIGINT\n')


def test_signals_are_unblocked_for_the_main(tmp_path):
    """The main (and what it starts) runs with SIGINT and SIGTERM deliverable again."""
    (tmp_path / 'mask_target.py').write_text(
        'import signal\n\n\ndef main():\n'
        '    print(sorted(int(s) for s in signal.pthread_sigmask(signal.SIG_BLOCK, [])))\n',
        encoding='utf-8')
    path = _write(tmp_path, 'mask_exe', 'mask_target:main', block=True)
    result = subprocess.run([str(path)], capture_output=True, text=True, env=_env(tmp_path),
                            timeout=30, check=False)
    assert result.returncode == 0, result.stderr
    blocked = {int(s) for s in result.stdout.strip()[1:-1].split(',') if s.strip()}
    assert not blocked & {signal.SIGINT, signal.SIGTERM}
