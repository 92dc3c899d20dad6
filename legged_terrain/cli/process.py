"""``legged-terrain process BAG --out OUT_BAG``: run the graph over a recorded bag, offline.

The graph's real processing nodes are fed the bag's source topics in recorded order, in this
process, as fast as the machine allows (``legged_terrain.offline``). Every message they publish
is written to OUT_BAG (MCAP by default) stamped with its header stamp, with the bag's ground
truth copied along, and with ``--csv DIR`` also as one CSV file per topic. Since the nodes
compute on message time, the output is the one the live graph gives when the same bag is
replayed to it.

OUT_BAG appears only when complete: it is written as OUT_BAG.partial-<pid> beside it and
renamed at the end, so an error, Ctrl-C (SIGINT) or SIGTERM leaves no OUT_BAG (exit status 1,
130 or 143); what a killed run left is removed by the next run, which says so.
"""

import argparse
from pathlib import Path
import signal
import sys
from typing import Any

from legged_terrain.cli.checks import CliError, load_robot, refuse_overwrite, same_path


class _Terminated(BaseException):  # noqa: N818 - like KeyboardInterrupt, not an error
    """SIGTERM arrived: unwind (the partial output removed on the way), then exit 143.

    A BaseException, as KeyboardInterrupt, so that no `except Exception` turns it into an error.
    """


class _StopSignals:
    """SIGINT and SIGTERM, while a run is under way: recorded, then raised at its next checkpoint.

    The handler does not raise itself: Python runs it wherever the main thread is, which may be
    inside a message's deserialisation, where the exception becomes a counted bad message and
    the signal is lost. The run calls :meth:`check` between blocks of messages (a few
    milliseconds apart); a second signal raises at once, for a run stuck between checkpoints.
    Both are installed whatever was there before (a shell starts a background job with SIGINT
    ignored): a ROS tool stops on SIGINT whoever sends it, as rclpy's nodes do.
    """

    def __init__(self) -> None:
        self.received: int | None = None
        self._previous: dict[int, Any] = {}

    def __enter__(self) -> '_StopSignals':
        for number in (signal.SIGINT, signal.SIGTERM):
            self._previous[number] = signal.signal(number, self._handle)
        return self

    def __exit__(self, *exc_info: object) -> None:
        for number, handler in self._previous.items():
            signal.signal(number, handler)

    def _handle(self, number: int, frame: object) -> None:
        again = self.received is not None
        self.received = number
        if again:
            self.check()

    def check(self) -> None:
        """Raise KeyboardInterrupt (SIGINT) or _Terminated (SIGTERM) if one arrived."""
        if self.received == signal.SIGTERM:
            raise _Terminated()
        if self.received == signal.SIGINT:
            raise KeyboardInterrupt()

    @property
    def name(self) -> str:
        return signal.Signals(self.received).name if self.received is not None else ''


_STATUS = {'SIGINT': 130, 'SIGTERM': 143}
"""The exit status after a signal: 128 + its number, as a shell reports it."""


def _run(args: argparse.Namespace) -> int:
    from legged_terrain.bag.bagio import BagError
    from legged_terrain.offline import process

    with _StopSignals() as signals:
        try:
            refuse_overwrite([('--out', args.out), ('--csv', args.csv)], [args.bag])
            _check_csv_dir(args.csv, args.out)
            robot = (None if args.robot is None
                     else load_robot(args.robot, 'legged-terrain process'))
            signals.check()
            stats = process(args.bag, args.out, robot=robot, params_file=args.params_file,
                            storage=args.storage, csv_dir=args.csv, progress=not args.quiet,
                            method=args.reader, checkpoint=signals.check)
        except (BagError, ValueError, OSError) as error:
            print(f'legged-terrain process: error: {error}', file=sys.stderr)
            return 1
        except (KeyboardInterrupt, _Terminated) as interrupt:
            name = 'SIGTERM' if isinstance(interrupt, _Terminated) else 'SIGINT'
            print(f'\nlegged-terrain process: interrupted by {name}: nothing written to '
                  f'{args.out}', file=sys.stderr)
            return _STATUS[name]
        _report(stats, args.out)
        if signals.received is not None:   # after the output was renamed into place
            print(f'legged-terrain process: {signals.name} arrived after {args.out} was '
                  'complete: it is kept', file=sys.stderr)
            return _STATUS.get(signals.name, 1)
    return 0


def _check_csv_dir(csv_dir: str | None, out: str) -> None:
    """Refuse a ``--csv`` folder that cannot be written once the run is over.

    The CSV files are written at the end, before the bag is renamed to ``--out``: a folder that
    is ``--out`` (or inside it) makes that rename fail after the whole run.
    """
    if csv_dir is None:
        return
    if same_path(csv_dir, out):
        raise CliError(f'--csv {csv_dir} is the output bag {out} or inside it: choose a folder '
                       'beside it')
    if Path(csv_dir).exists() and not Path(csv_dir).is_dir():
        raise CliError(f'--csv {csv_dir} is a file: expected a folder (created if missing)')


def _report(stats: dict[str, Any], out: str) -> None:
    print(f'robot {stats["robot"]}: {stats["in"]} messages in, '
          f'{sum(stats["out"].values())} derived messages written to {out}')
    for topic, count in sorted(stats['out'].items()):
        print(f'  {topic:<28} {count:>7}')
    if stats['missing_topics']:
        print(f'  no message in the bag on: {", ".join(stats["missing_topics"])} (inputs of '
              f'robot {stats["robot"]}: what reads them gave nothing)')
    for topic, reason in stats['skipped_topics'].items():
        print(f'  skipped {topic}: {reason}')
    for node, counts in stats['drops'].items():
        print(f'  {node} dropped ' + ', '.join(f'{n} {r}' for r, n in counts.items()))
    for node, notes in stats['open_at_end'].items():
        for note in notes:
            print(f'  the bag ended mid-step ({node}): {note}')
    print(f'{stats["bag_s"]:.2f} s of bag in {stats["wall_s"]:.3f} s: '
          f'{stats["real_time_factor"]:.1f} x real time (reading {stats["read_s"]:.3f} s, '
          f'nodes {stats["nodes_s"]:.3f} s, writing {stats["write_s"]:.3f} s)'
          + (f'; start-up {stats["startup_s"]:.2f} s (process start to the first message)'
             if stats['startup_s'] is not None else ''))


def register(subparsers: Any) -> None:
    """Add the ``process`` subcommand."""
    parser = subparsers.add_parser(
        'process', help='run the graph over a recorded bag offline, into a new bag',
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('bag', help='input bag (directory, .mcap or .db3)')
    parser.add_argument('--out', required=True, help='output bag directory (must not exist)')
    parser.add_argument('--csv', metavar='DIR', help='also write one CSV per derived topic')
    parser.add_argument('--robot', metavar='NAME|PATH.yaml',
                        help='robot of the bag: a shipped description (robots/) or a robot '
                             'description file (default: told from its topics)')
    parser.add_argument('--params-file', help='ROS parameters file (default config/graph.yaml)')
    parser.add_argument('--storage', choices=('mcap', 'sqlite3'), default='mcap')
    parser.add_argument('--reader', choices=('auto', 'columns', 'chunks', 'rosbags'),
                        default='auto',
                        help="how the bag is read: MCAP chunks into columns, MCAP chunks "
                             "message by message, rosbags' reader, or the best for the bag "
                             '(default); the same output')
    parser.add_argument('--quiet', action='store_true', help='no progress bar')
    parser.set_defaults(func=_run)
