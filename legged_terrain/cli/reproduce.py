"""``legged-terrain reproduce {hade,frog}``: reproduce a seed paper's tables and figures.

Each study lives with its core (``hade_impedance.reproduce``, ``frog_terrain.reproduce``) and
exposes ``add_arguments(parser)`` and ``run(args) -> int``; this module only dispatches.
"""

import argparse
from collections.abc import Callable
import importlib
import os
import sys
from typing import Any

from legged_terrain.cli.checks import one_line

STUDIES = {
    'hade': ('hade_impedance.reproduce',
             'Arevalo et al. 2015 (HADE leg): Tables 1-4, Figs. 5-8 and 10-13 and the targets, '
             'computed on the realistic simulated world (--world ideal: the linear chain); '
             '--format json prints the results as one JSON object'),
    'frog': ('frog_terrain.reproduce',
             'FROG-I: Tab. 2 (accuracy by k and variant) and Tab. 3 (confusion matrix) at the '
             "paper's counts, held out (grouped by robot) and train = test (query excluded, "
             'and included)'),
}


# Ranges of the studies' numeric options (their parsers give the types): bad values are
# refused before a reproduction starts, not minutes into it.
RANGES = {'experiments': (1, 1000), 'repetitions': (1, 1000), 'jobs': (1, 256),
          'seed': (0, 2**32 - 1), 'per_class': (2, 100_000), 'cv': (2, 100)}


def _checked(run: Callable[[argparse.Namespace], int]) -> Callable[[argparse.Namespace], int]:
    """Return ``run`` behind the range checks of :data:`RANGES` and a one-line error."""
    def checked(args: argparse.Namespace) -> int:
        for name, (low, high) in RANGES.items():
            value = getattr(args, name, None)
            if value is not None and not low <= value <= high:
                print(f'legged-terrain reproduce: error: --{name.replace("_", "-")} must be in '
                      f'{low}..{high}, got {value}', file=sys.stderr)
                return 2
        for name in ('out', 'write_model'):
            path = getattr(args, name, None)
            if path and os.path.exists(path) and os.path.isdir(path) != (name == 'out'):
                kind = 'a file' if name == 'out' else 'a directory'
                print(f'legged-terrain reproduce: error: --{name.replace("_", "-")} {path} is '
                      f'{kind}', file=sys.stderr)
                return 2
        try:
            return run(args)
        except (ValueError, OSError) as error:
            print(f'legged-terrain reproduce: error: {one_line(error)}', file=sys.stderr)
            return 1
    return checked


def register(subparsers: Any) -> None:
    """Add the ``reproduce`` subcommand with one sub-subcommand per available study."""
    parser = subparsers.add_parser(
        'reproduce', help="reproduce a seed paper's tables and figures as a markdown report")
    studies = parser.add_subparsers(title='studies', metavar='STUDY')
    for name, (module_name, help_text) in STUDIES.items():
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as error:
            if error.name == module_name:
                continue
            raise
        study = studies.add_parser(name, help=help_text, description=help_text)
        module.add_arguments(study)
        study.set_defaults(func=_checked(module.run))
    parser.set_defaults(func=lambda args: (parser.print_help(), 2)[1])
