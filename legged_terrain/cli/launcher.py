"""Start an executable's real ``main``: a signal during start-up is one line, not a traceback.

Every installed executable (the nodes, ``terrain_graph``, ``legged-terrain``) is a small
script written by setup.py (:func:`script`) that imports only this module, light on purpose
(``sys``, ``signal``, ``importlib``: no rclpy, numpy or message package), and calls
:func:`launch`. The real main module is imported afterwards, under the launcher's handlers: a
Ctrl-C (SIGINT) or a SIGTERM while it imports (rclpy and numpy take a second on a loaded
machine: the signal is recorded, and acted on when the import is done) or before the main has
put its own handlers in place ends the process with one line on stderr and the shell's status
for the signal, 130 or 143, instead of a Python traceback.

Once running, a main's own handlers (``run_node``'s graceful stop, ``process``'s checkpoints,
the recorder's) take over, and give the launcher's back when they return. SIGINT is installed
even when the process starts with it ignored (a shell starts background jobs so), as
``run_node`` and ``process`` do: a ROS tool stops on SIGINT whoever sends it.
"""

import importlib
import signal
import sys

STATUS = {signal.SIGINT: 130, signal.SIGTERM: 143}
"""The exit status after a signal: 128 + its number, as a shell reports it."""


class Terminated(BaseException):
    """SIGTERM arrived while the launcher's handler was in place (SIGINT is KeyboardInterrupt).

    Not an Exception, so that a main's ``except Exception`` does not swallow it.
    """


def launch(name: str, target: str) -> int:
    """Import ``target`` ('package.module:function') and return what calling it returns.

    ``name`` is the executable's name, used in the one-line message after a signal.

    While the target imports, a SIGINT or SIGTERM is only recorded: raised there, an interrupt
    can land in a weakref callback of the import machinery ('Exception ignored in', and lost)
    or in an extension module's import, which turns it into its own ImportError (numpy:
    'PyCapsule_Import could not import module "datetime"'). Once the import is done, a
    recorded signal gives 'name: interrupted by SIGINT' on stderr and 130 (143 for SIGTERM),
    and the main is not called. A second signal during the import ends the process at once,
    by that signal (no traceback: the default action). While the main runs, SIGINT is Python's
    KeyboardInterrupt and SIGTERM raises :class:`Terminated` until the main puts handlers of
    its own; one that reaches here gives the same line and status.
    """
    received: list[int] = []

    def record(number: int, _frame: object) -> None:
        if received:                       # a second one: stop now, by the signal itself
            signal.signal(number, signal.SIG_DFL)
            signal.raise_signal(number)
        received.append(number)

    for number in STATUS:
        signal.signal(number, record)
    # Started blocked (script()): one that arrived while the interpreter started is pending,
    # and is delivered now, to the handler above.
    signal.pthread_sigmask(signal.SIG_UNBLOCK, set(STATUS))
    module_name, _, function = target.partition(':')
    try:
        main = getattr(importlib.import_module(module_name), function)
    except Exception:
        if received:
            return interrupted(name, received[0])
        raise
    if received:
        return interrupted(name, received[0])
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        status = main()
    except (KeyboardInterrupt, Terminated) as interrupt:
        return interrupted(name, signal.SIGTERM if isinstance(interrupt, Terminated)
                           else signal.SIGINT)
    return 0 if status is None else status


def _raise_terminated(_number: int, _frame: object) -> None:
    """Turn SIGTERM into :class:`Terminated` in the main thread."""
    raise Terminated()


def interrupted(name: str, number: int) -> int:
    """Print the one line for signal ``number`` stopping ``name``; return its exit status."""
    for each in STATUS:     # a second signal while the line is written: no traceback either
        signal.signal(each, signal.SIG_IGN)
    sys.stderr.write(f'{name}: interrupted by {signal.Signals(number).name}\n')
    sys.stderr.flush()
    return STATUS[signal.Signals(number)]


def script(python: str, name: str, target: str, block: bool = True) -> str:
    """Return the text of the executable ``name`` that launches ``target`` with ``python``.

    With ``block`` (where ``/usr/bin/env`` has ``--block-signal``, GNU coreutils >= 8.31: see
    :func:`env_blocks_signals`), the interpreter starts with SIGINT and SIGTERM blocked, so a
    signal while it sets itself up (the site packages' ``.pth`` files run before any script)
    waits for :func:`launch`'s handlers instead of killing it with a traceback. Before this
    module is imported only ``sys`` is (it is built in); without ``block`` a signal in that
    instant is caught by the script's own ``try``.
    """
    shebang = f'/usr/bin/env -S --block-signal=INT,TERM {python}' if block else python
    return (f'#!{shebang}\n'
            f'# legged_terrain executable {name}: {target},\n'
            '# started by legged_terrain.cli.launcher (written by setup.py)\n'
            'import sys\n'
            'try:\n'
            '    from legged_terrain.cli.launcher import launch\n'
            'except KeyboardInterrupt:\n'
            f"    sys.stderr.write('{name}: interrupted by SIGINT\\n')\n"
            '    sys.exit(130)\n'
            f"sys.exit(launch('{name}', '{target}'))\n")


def env_blocks_signals() -> bool:
    """Return whether ``/usr/bin/env --block-signal`` works here (run once, at build time)."""
    import subprocess

    try:
        return subprocess.run(['/usr/bin/env', '-S', '--block-signal=INT,TERM', 'true'],
                              capture_output=True, timeout=10, check=False).returncode == 0
    except (OSError, subprocess.SubprocessError):
        return False


__all__ = ['STATUS', 'Terminated', 'env_blocks_signals', 'interrupted', 'launch', 'script']
