"""The ``legged-terrain`` command line.

Subcommands are contributed by the packages: each module listed in ``_SUBCOMMANDS`` exposes
``register(subparsers)``, which adds its parser and sets ``func`` (taking the parsed arguments and
returning an exit status). Modules are imported only when present, so that the command line keeps
working while a part is absent, and a subcommand's heavy imports happen only when it runs.
"""

import argparse
from collections.abc import Iterator, Sequence
import contextlib
import importlib
import os
import signal
import sys
import threading

from legged_terrain import __version__
from legged_terrain.cli.checks import one_line

# Modules that contribute subcommands, in the order they appear in --help.
_SUBCOMMANDS = (
    'legged_terrain.cli.info',
    'legged_terrain.cli.identify',
    'legged_terrain.cli.classify',
    'legged_terrain.cli.bag',
    'legged_terrain.cli.process',
    'legged_terrain.cli.report',
    'legged_terrain.cli.reproduce',
    'legged_terrain.cli.demo',
)


def build_parser(argv: Sequence[str] | None = None) -> argparse.ArgumentParser:
    """Build the argument parser with every available subcommand.

    When ``argv`` starts with a command's name, only that command's module is imported (each
    module adds the command of its own name): the others' imports would be start-up for nothing.
    """
    parser = argparse.ArgumentParser(
        prog='legged-terrain',
        description='Terrain sensing for legged robots: ground impedance identification, '
                    'substrate classification and gait adaptation (ROS 2 Jazzy).')
    parser.add_argument('--version', action='version', version=f'%(prog)s {__version__}')
    subparsers = parser.add_subparsers(title='commands', metavar='COMMAND')
    chosen = [name for name in _SUBCOMMANDS
              if argv and name.rsplit('.', 1)[1] == argv[0]]
    for name in chosen or _SUBCOMMANDS:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as error:
            if error.name == name:
                continue
            raise
        module.register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; return the process exit status.

    0: done; 1: an error of the input or of the request, one line on stderr; 2: invalid
    arguments (argparse); 130 / 143: interrupted by SIGINT (Ctrl-C) / SIGTERM, at any moment,
    one line on stderr; 70: an unexpected exception, a bug: one line on stderr, the traceback
    only with ``LEGGED_TERRAIN_TRACEBACK=1``.
    """
    with _interrupts() as received:
        try:
            argv = sys.argv[1:] if argv is None else list(argv)
            parser = build_parser(argv)
            args = parser.parse_args(argv)
            if not hasattr(args, 'func'):
                parser.print_help()
                return 2
            return int(args.func(args) or 0)
        except KeyboardInterrupt:
            return _interrupted(signal.SIGINT)
        except _Terminated:
            return _interrupted(signal.SIGTERM)
        except BrokenPipeError:
            # The reader of stdout went away (`| head`): stop quietly, as the POSIX tools do.
            _silence_stdout()
            return 0
        except Exception as error:  # noqa: BLE001 - sorted below
            if received:
                # The signal landed inside an extension module's import or a C call, which
                # turned it into an error of its own (numpy: an ImportError): still the signal.
                return _interrupted(received[0])
            if isinstance(error, (ValueError, OSError)):
                # The packages' errors (BagError, FrogTerrainError, HadeImpedanceError,
                # CliError) derive from ValueError; OSError is a file that cannot be read or
                # written.
                print(f'legged-terrain: error: {one_line(error)}', file=sys.stderr)
                return 1
            if os.environ.get('LEGGED_TERRAIN_TRACEBACK'):
                raise
            print(f'legged-terrain: internal error (a bug, please report it): '
                  f'{type(error).__name__}: {one_line(error)}; set LEGGED_TERRAIN_TRACEBACK=1 '
                  'for the traceback', file=sys.stderr)
            return 70


class _Terminated(BaseException):  # noqa: N818 - like KeyboardInterrupt, not an error
    """SIGTERM while a command runs (a BaseException: no `except Exception` takes it)."""


@contextlib.contextmanager
def _interrupts() -> Iterator[list[int]]:
    """Raise SIGINT as KeyboardInterrupt and SIGTERM as _Terminated; yield the signals received.

    Installed whatever was there before (a background job starts with SIGINT ignored), and only
    in the main thread (a test may call :func:`main` from another). A command may put handlers
    of its own for its run (``process`` does) and give these back.
    """
    received: list[int] = []
    if threading.current_thread() is not threading.main_thread():
        yield received
        return

    def on_signal(number: int, _frame: object) -> None:
        received.append(number)
        raise KeyboardInterrupt() if number == signal.SIGINT else _Terminated()

    previous = {number: signal.signal(number, on_signal)
                for number in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield received
    finally:
        for number, handler in previous.items():
            signal.signal(number, handler)


def _interrupted(number: int) -> int:
    """Print the one line for signal ``number``; return its exit status (128 + number)."""
    print(f'legged-terrain: interrupted by {signal.Signals(number).name}', file=sys.stderr)
    return 128 + int(number)


def _silence_stdout() -> None:
    """Point stdout at /dev/null so that the interpreter's final flush raises nothing."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass


if __name__ == '__main__':
    sys.exit(main())
