"""``legged-terrain reproduce {hade,frog}``: reproduce a seed paper's tables and figures.

Each study lives with its core (``hade_impedance.reproduce``, ``frog_terrain.reproduce``) and
exposes ``add_arguments(parser)`` and ``run(args) -> int``; this module only dispatches.
"""

import importlib
from typing import Any

STUDIES = {
    'hade': ('hade_impedance.reproduce',
             'Arevalo et al. 2015 (HADE leg): Tables 1-4, Figs. 5-8 and 12-13 from the simulator'),
    'frog': ('frog_terrain.reproduce',
             'FROG-I: Tab. 2 (accuracy by k and variant) and Tab. 3 (confusion matrix), '
             'held out and train = test'),
}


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
        study.set_defaults(func=module.run)
    parser.set_defaults(func=lambda args: (parser.print_help(), 2)[1])
