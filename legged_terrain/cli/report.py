"""``legged-terrain report OUT_BAG --out DIR``: plots and a markdown summary of a processed bag.

The work is done by the pure module ``legged_terrain.report``; this front end parses the
arguments, prints where the summary went, and turns a ``bagio.BagError`` (or a folder that
cannot be written) into a message on stderr and exit status 1.
"""

import argparse
import sys
from typing import Any

from legged_terrain.cli.checks import CliError, one_line, refuse_overwrite

__all__ = ['register', 'run']


def run(args: argparse.Namespace) -> int:
    """Write the report of ``args.bag`` into ``args.out``; return the exit status."""
    from legged_terrain.bag.bagio import BagError
    from legged_terrain.report import PLOT_FILES, write_report

    try:
        refuse_overwrite([('--out', args.out)], [args.bag])
        summary = write_report(args.bag, args.out)
    except (BagError, CliError, OSError) as error:
        print(f'legged-terrain report: error: {one_line(error)}', file=sys.stderr)
        return 1
    print(f'report written: {summary}')
    if not any((summary.parent / name).exists() for name in PLOT_FILES):
        # A raw recording: the summary only lists what is missing, which 'report written'
        # alone does not tell.
        print(f'legged-terrain report: warning: {args.bag} holds none of the derived topics '
              '(<leg>/impedance, terrain/estimate, gait/parameters): nothing to plot; run '
              f'"legged-terrain process {args.bag} --out OUT_BAG" and report on OUT_BAG',
              file=sys.stderr)
    return 0


def register(subparsers: Any) -> None:
    """Add the ``report`` subcommand."""
    parser = subparsers.add_parser(
        'report', help='plots and a markdown summary of a processed bag',
        description='Write plots (k and b per step and leg over time, distributions per '
                    'ground, the confusion matrix when ground truth is present, the gait '
                    'parameters over time) and summary.md for a bag holding the derived topics '
                    '(written by "legged-terrain process" or the recorder).')
    parser.add_argument('bag', metavar='OUT_BAG',
                        help='rosbag2 bag directory (MCAP or sqlite3), or a bare .mcap/.db3 file')
    parser.add_argument('--out', default='report', metavar='DIR',
                        help='folder for the PNG plots and summary.md (created; default: '
                             '%(default)s)')
    parser.set_defaults(func=run)
