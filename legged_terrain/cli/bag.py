"""``legged-terrain bag``: info (storage, duration, topics, counts), play, record, recover.

``info`` and ``recover`` need no ROS (rosbags and mcap only). ``play`` and ``record`` are front
ends of the ``bag_replay`` and ``recorder`` nodes, for machines without the ``ros2`` command.
``recover BAG [-o OUT]`` writes what a killed recorder left in BAG (no metadata.yaml, an MCAP
file without its summary, an sqlite3 file with an open transaction) into the closed bag OUT
(default ``BAG_recovered`` beside it); BAG is not changed.
"""

import argparse
import sys
from typing import Any

from legged_terrain.cli.checks import bounded_float

MAX_RATE = 100.0
"""Fastest ``--rate``: the bag_replay node's ``rate`` range (0.01..100)."""


def _format_duration(seconds: float) -> str:
    return f'{seconds:.3f} s'


def _info(args: argparse.Namespace) -> int:
    from legged_terrain.bag.bagio import BagError, BagReader

    try:
        with BagReader(args.path) as reader:
            info = reader.info()
    except BagError as error:
        print(f'error: {error}', file=sys.stderr)
        return 1
    print(f'path:      {info.path}')
    print(f'storage:   {info.storage}')
    print(f'files:     {len(info.files)}')
    for name in info.files:
        print(f'           {name}')
    print(f'duration:  {_format_duration(info.duration_s)}')
    if info.message_count:
        print(f'start:     {info.start_ns / 1e9:.9f} s')
        print(f'end:       {info.end_ns / 1e9:.9f} s')
    print(f'messages:  {info.message_count}')
    print(f'topics:    {len(info.topics)}')
    if info.topics:
        width = max(len(t.name) for t in info.topics)
        type_width = max(len(t.msgtype) for t in info.topics)
        for topic in info.topics:
            notes = []
            if topic.latched:
                notes.append('latched')
            if not topic.decodable:
                notes.append(f'not decodable: {topic.reason}')
            elif topic.definition_differs:
                notes.append('definition differs from ROS 2 Jazzy')
            note = f'  ({"; ".join(notes)})' if notes else ''
            print(f'  {topic.name:<{width}}  {topic.msgtype:<{type_width}}  '
                  f'{topic.count:>8}{note}')
    return 0


def _recover(args: argparse.Namespace) -> int:
    from legged_terrain.bag.bagio import BagError, BagReader, recover

    if args.output is None:
        try:
            with BagReader(args.path):
                pass
        except BagError:
            pass
        else:
            print(f'{args.path} is a closed, readable bag: nothing to recover (give -o OUT to '
                  'copy it anyway)')
            return 0
    try:
        result = recover(args.path, args.output)
    except (BagError, OSError) as error:
        print(f'legged-terrain bag recover: error: {error}', file=sys.stderr)
        return 1
    print(f'{result.message_count} messages on {len(result.counts)} topics recovered from '
          f'{result.source} ({result.storage}), written to {result.out}')
    for topic, count in sorted(result.counts.items()):
        print(f'  {topic:<28} {count:>8}')
    if result.storage == 'mcap':
        lost = result.bad_chunks or result.orphans
        if result.complete and not lost:
            print('  the file was complete (closed by its recorder): nothing was lost')
        elif result.complete:
            print('  the file was complete (closed by its recorder), but corrupt: what the '
                  'lines below name was lost')
        else:
            print(f'  {result.chunks} complete chunks read; {result.tail_bytes} bytes at the end '
                  'held no complete record (cut by the crash) and were left out')
        if result.bad_chunks:
            print(f'  {result.bad_chunks} corrupt chunks skipped (CRC or compression)')
        if result.orphans:
            print(f'  {result.orphans} messages left out: their channel or schema is lost')
    return 0


def _quoted(text: str) -> str:
    """Return ``text`` as a single-quoted YAML string, as ``-p name:=value`` parses it.

    Unquoted, rcl reads the value as YAML: a path 'my bag #1' loses ' #1' (a comment), '2024'
    becomes an integer, '' no value at all (an rcl error).
    """
    return "'" + text.replace("'", "''") + "'"


def _ros_args(pairs: list[tuple[str, object]]) -> list[str]:
    args = ['--ros-args']
    for name, value in pairs:
        if isinstance(value, bool):
            value = 'true' if value else 'false'
        elif isinstance(value, (list, tuple)):
            value = '[' + ','.join(_quoted(str(v)) for v in value) + ']'
        elif isinstance(value, str):
            value = _quoted(value)
        args += ['-p', f'{name}:={value}']
    return args


def _path(text: str) -> str:
    """Parse a path argument: refuse an empty one (the nodes take '' for 'none given')."""
    if not text.strip():
        raise argparse.ArgumentTypeError('an empty path; expected a bag path')
    return text


def _play(args: argparse.Namespace) -> int:
    from legged_terrain.ros.node_main import run_node
    from legged_terrain.sources.bag_replay import BagReplay

    pairs: list[tuple[str, object]] = [
        ('bag', args.path), ('rate', float(args.rate)), ('loop', args.loop),
        ('start_offset_s', float(args.start_offset)), ('wait_for_graph', args.wait_for_graph),
        ('exit_when_done', not args.loop)]
    if args.topics:
        pairs.append(('topics', args.topics))
    if args.remap:
        pairs.append(('remap', args.remap))
    played: list[BagReplay] = []

    def build() -> BagReplay:
        played.append(BagReplay())
        return played[0]

    status = run_node(build, ['legged-terrain-bag-play'] + _ros_args(pairs))
    if status == 0 and played and played[0].state == 'error':
        return 1  # 'playback stopped: <error>' was logged: the bag could not be played
    replay = played[0] if played else None
    if (status == 0 and replay is not None and replay.state == 'finished'
            and not replay.published and replay.skipped and replay.info.message_count):
        # The topics were skipped with a warning each, and the node finished: nothing played.
        print(f'legged-terrain bag play: error: no topic of {args.path} could be replayed '
              f'(skipped: {", ".join(sorted(replay.skipped))})', file=sys.stderr)
        return 1
    return status


def _record(args: argparse.Namespace) -> int:
    from legged_terrain.sources.recorder import main

    pairs: list[tuple[str, object]] = [('output', args.output or ''),
                                       ('storage', args.storage), ('all_topics', args.all),
                                       ('flush_interval_s', float(args.flush_interval))]
    if args.topics:
        pairs.append(('topics', args.topics))
    return main(args=['legged-terrain-bag-record'] + _ros_args(pairs))


def register(subparsers: Any) -> None:
    """Add the ``bag`` subcommand with ``info``, ``play``, ``record`` and ``recover``."""
    parser = subparsers.add_parser('bag', help='inspect, replay and record rosbag2 bags')
    commands = parser.add_subparsers(title='bag commands', metavar='BAG_COMMAND')
    parser.set_defaults(func=lambda _: (parser.print_help(), 2)[1])

    info = commands.add_parser('info', help='storage, duration, topics with types and counts')
    info.add_argument('path', help='bag directory, or a bare .mcap/.db3 file')
    info.set_defaults(func=_info)

    play = commands.add_parser('play', help='replay a bag (the bag_replay node)')
    play.add_argument('path', type=_path)
    play.add_argument('--rate', type=bounded_float(0.01, MAX_RATE), default=1.0,
                      help=f'speed factor, 0.01..{MAX_RATE:g} (default 1)')
    play.add_argument('--start-offset', type=bounded_float(0.0, 1e9), default=0.0,
                      help='seconds of the bag start to skip, >= 0 (default 0)')
    play.add_argument('--loop', action='store_true')
    play.add_argument('--wait-for-graph', action='store_true',
                      help='wait for every reliable subscriber to acknowledge each tick')
    play.add_argument('--topics', nargs='*', default=[], help='topics to replay (all)')
    play.add_argument('--remap', nargs='*', default=[], help="'from:=to' renames")
    play.set_defaults(func=_play)

    record = commands.add_parser('record', help='record the graph (the recorder node)')
    record.add_argument('-o', '--output', type=_path, help='bag directory to create')
    record.add_argument('-s', '--storage', choices=('mcap', 'sqlite3'), default='mcap')
    record.add_argument('-a', '--all', action='store_true', help='record every topic')
    record.add_argument('--topics', nargs='*', default=[], help='fnmatch patterns')
    record.add_argument('--flush-interval', type=float, default=0.5, metavar='S',
                        help='longest time between flushes to the file, s: what a crash can '
                             'lose (default 0.5)')
    record.set_defaults(func=_record)

    recover = commands.add_parser(
        'recover', help="a killed recorder's bag into a closed bag (BAG is not changed)")
    recover.add_argument('path', help='bag directory (metadata.yaml may be missing) or a bare '
                                      '.mcap/.db3 file')
    recover.add_argument('-o', '--output',
                         help='bag directory to write (must not exist; default BAG_recovered)')
    recover.set_defaults(func=_recover)
