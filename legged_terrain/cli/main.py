"""The ``legged-terrain`` command line.

Subcommands are contributed by the packages: each module listed in ``_SUBCOMMANDS`` exposes
``register(subparsers)``, which adds its parser and sets ``func`` (taking the parsed arguments and
returning an exit status). Modules are imported only when present, so that the command line keeps
working while a part is absent, and a subcommand's heavy imports happen only when it runs.
"""

import argparse
from collections.abc import Sequence
import importlib
import os
import sys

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
    arguments (argparse); 130: interrupted (Ctrl-C), at any moment, one line on stderr;
    70: an unexpected exception, a bug: one line on stderr, the traceback only with
    ``LEGGED_TERRAIN_TRACEBACK=1``.
    """
    try:
        argv = sys.argv[1:] if argv is None else list(argv)
        parser = build_parser(argv)
        args = parser.parse_args(argv)
        if not hasattr(args, 'func'):
            parser.print_help()
            return 2
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print('legged-terrain: interrupted', file=sys.stderr)
        return 130
    except BrokenPipeError:
        # The reader of stdout went away (`| head`): stop quietly, as the POSIX tools do.
        _silence_stdout()
        return 0
    except (ValueError, OSError) as error:
        # The packages' errors (BagError, FrogTerrainError, HadeImpedanceError, CliError)
        # derive from ValueError; OSError is a file that cannot be read or written.
        print(f'legged-terrain: error: {one_line(error)}', file=sys.stderr)
        return 1
    except Exception as error:  # noqa: BLE001 - the last resort: a bug, but one line
        if os.environ.get('LEGGED_TERRAIN_TRACEBACK'):
            raise
        print(f'legged-terrain: internal error (a bug, please report it): '
              f'{type(error).__name__}: {one_line(error)}; set LEGGED_TERRAIN_TRACEBACK=1 '
              'for the traceback', file=sys.stderr)
        return 70


def _silence_stdout() -> None:
    """Point stdout at /dev/null so that the interpreter's final flush raises nothing."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass


if __name__ == '__main__':
    sys.exit(main())
