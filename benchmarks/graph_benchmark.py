"""Offline processing speed of the graph (`legged-terrain process`), as a multiple of real time.

Runs the graph's nodes over every sample bag in bags/ on the in-process bus, three ways,
interleaved in one run so that the shared machine's load weighs on all alike:

- ``batched``: what ``process`` does by default, chunks read in bulk and decoded column-wise
  (``legged_terrain.bulkbag``), the sample nodes taking each batch's columns at once with
  their compiled cores, the other nodes message by message (runs of messages that only move
  a node's message time on taken at once);
- ``bulk``: chunks read in bulk, every message through every node's callback
  (``process(batches=False)``);
- ``general``: message by message with rosbags and rclpy's ``deserialize_message`` (what
  ``process`` does for bags the bulk path cannot read).

Per bag and path it prints the bag's duration, the processing time (reading and decoding, the
node callbacks with the bus, writing and closing the output bag) and their ratio, the median
of ``--repeat`` runs, with the breakdown of that time so that the bound is visible; then the
start-up (opening the bag, building the nodes), which does not grow with the bag, and the
speed with it. The last line is the issue's target, >= 500 x real time, PASS or FAIL for the
sample bags together, and how many bags reach it one by one (the slowest named).
Usage (after `source env.sh`):

    python benchmarks/graph_benchmark.py [--bags DIR] [--repeat N] [--per-node]

``--per-node`` adds the time spent in each node's callbacks, message by message (one more
timed run per bag, ``batches=False``). ``--longer N`` (default 10; 0 for none) then processes
each robot's first sample bag N times over, as one recording, in batches: the sample bags are
short (4.5 and 6.5 s), and what each bag costs whatever its length (the first batch's records
located before any node works, closing the output bag) weighs less in a longer one.

Then the time of the compiled cores alone, whatever the reading, the bus and the writing: the
batch methods the batched path calls (HADE: the contact detector's ``step_many`` and the
identifier's ``push_many``, with its own contact detector, resampling and RLS; FROG-I: the four
contact detectors' ``step_many``, the join ``add_many`` and the step window extractor's
``add_samples``), each called once on the whole bag's samples, decoded beforehand; the bag's
duration over that time is the most any faster reading, bus or writing could give.
"""

import argparse
from pathlib import Path
import shutil
import statistics
import struct
import sys
import tempfile
import time

from legged_terrain.offline import process

ROOT = Path(__file__).resolve().parents[1]
TARGET = 500.0
PATHS = ('batched', 'bulk', 'general')
OPTIONS = {'batched': {}, 'bulk': {'batches': False}, 'general': {'bulk': False}}
TAKES = {'batched': 'bulk', 'bulk': 'bulk', 'general': 'general'}
KEYS = ('wall_s', 'read_s', 'nodes_s', 'write_s', 'setup_s', 'total_s')


def _median(runs: list[dict], key: str) -> float:
    return statistics.median(run[key] for run in runs)


def _per_node(bags: list[Path]) -> None:
    """Print the time in each subscription's callbacks, summed over one bulk run per bag."""
    robots: dict[str, dict] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for index, bag in enumerate(bags):
            stats = process(str(bag), str(Path(tmp) / f'timed{index}'), progress=False,
                            timed_callbacks=True, batches=False)
            tally = robots.setdefault(stats['robot'], {'nodes_s': 0.0, 'callbacks': {}})
            tally['nodes_s'] += stats['nodes_s']
            for key, (calls, seconds) in stats['callbacks'].items():
                total = tally['callbacks'].setdefault(key, [0, 0.0])
                total[0] += calls
                total[1] += seconds
    print()
    print('node callbacks, one timed bulk run per bag, message by message (batches=False; '
          'callback with its own publishing; the timing itself adds two clock reads per call)')
    print(f'{"robot":<6}{"node":<28}{"topic":<20}{"calls":>8}{"ms":>9}{"us/call":>9}')
    for robot, tally in robots.items():
        for (topic, node), (calls, seconds) in sorted(tally['callbacks'].items(),
                                                       key=lambda item: -item[1][1]):
            if calls:
                print(f'{robot:<6}{node:<28}{topic:<20}{calls:>8}{1e3 * seconds:9.1f}'
                      f'{1e6 * seconds / calls:9.2f}')
        inside = sum(seconds for _, seconds in tally['callbacks'].values())
        print(f'{robot:<6}in callbacks {1e3 * inside:.1f} ms of {1e3 * tally["nodes_s"]:.1f} ms '
              'of node time; the rest is the bus, the loop and the readers of derived topics '
              'decoding their copies')


def _samples(bag: Path) -> tuple[str, float, list[tuple[str, int, object]]]:
    """Return the bag's robot, duration (s) and source messages, decoded, in bag order."""
    from legged_terrain import bagio, cli_process

    with bagio.BagReader(bag) as reader:
        topics = reader.topics
        robot = cli_process.detect_robot(set(topics))
        wanted = [t for t in topics if t.endswith('/foot_wrench') or t in (
            '/joint_states', '/joint_commands')]
        messages = [(m.topic, m.timestamp_ns, m.decoded)
                    for m in reader.messages(topics=wanted, decode=True)]
    span = (messages[-1][1] - messages[0][1]) / 1e9
    return robot, span, messages


def _ns(header) -> int:
    return header.stamp.sec * 1_000_000_000 + header.stamp.nanosec


def _hade_cores(nodes, messages) -> float:
    """Time the HADE batch cores alone over the bag's joined samples; return seconds."""
    import numpy as np

    from hade_impedance.contact import ContactDetector
    from hade_impedance.identification import LegIdentifier
    from legged_terrain.conversions.sensors import select_joints
    from legged_terrain.stamps import seconds_batch

    contact = next(n for n in nodes if n.get_name().endswith('contact_detector'))
    estimator = next(n for n in nodes if n.get_name().endswith('impedance_estimator'))
    leg = estimator.legs[0]
    model = estimator.models[leg]
    displacement, force = {}, {}
    for topic, _, msg in messages:
        if topic == '/joint_states':
            displacement[_ns(msg.header)] = model.evaluate(
                select_joints(list(msg.name), list(msg.position), model.joints))
        elif topic == f'/{leg}/foot_wrench':
            force[_ns(msg.header)] = float(msg.wrench.force.z)
    stamps = np.array([ns for ns in sorted(force) if ns in displacement], dtype=np.int64)
    f = np.array([force[ns] for ns in stamps.tolist()])
    d = np.array([displacement[ns] for ns in stamps.tolist()])
    detector = ContactDetector(contact.detectors[leg].config)
    identifier = LegIdentifier(estimator.identifiers[leg].config, leg=leg)
    began = time.perf_counter()
    t = seconds_batch(stamps)
    detector.step_many(t, f)
    identifier.push_many(t, f, d)
    return time.perf_counter() - began


def _frog_cores(nodes, messages) -> float:
    """Time the FROG-I batch cores alone over the bag's samples; return seconds."""
    import numpy as np

    from frog_terrain.features import StepWindowExtractor
    from frog_terrain.join import SampleJoiner
    from hade_impedance.contact import ContactDetector
    from legged_terrain.stamps import seconds_batch

    contact = next(n for n in nodes if n.get_name().endswith('contact_detector'))
    extractor_node = next(n for n in nodes if n.get_name().endswith('feature_extractor'))
    config = extractor_node.config
    columns: dict[str, list] = {}
    for index, (topic, _, msg) in enumerate(messages):
        columns.setdefault(topic, []).append((index, msg))

    def arrays(topic, field=None):
        rows = columns[topic]
        index = np.array([i for i, _ in rows], dtype=np.int64)
        stamps = np.array([_ns(m.header) for _, m in rows], dtype=np.int64)
        if field is None:
            return index, stamps, np.array([m.wrench.force.z for _, m in rows])
        return index, stamps, tuple(rows[0][1].name), *(
            np.array([list(getattr(m, f)) for _, m in rows]) for f in field)

    states = arrays('/joint_states', ('position', 'effort'))
    commands = arrays('/joint_commands', ('position',))
    forces = {leg: arrays(f'/{leg}/foot_wrench') for leg in config.legs}
    detectors = [ContactDetector(contact.detectors[leg].config) for leg in config.legs]
    joiner = SampleJoiner(config.legs, config.joint_names)
    extractor = StepWindowExtractor(config)
    began = time.perf_counter()
    for detector, leg in zip(detectors, config.legs, strict=True):
        detector.step_many(seconds_batch(forces[leg][1]), forces[leg][2])
    joined = joiner.add_many(states, commands, forces)
    extractor.add_samples(joined.stamp_ns, joined.force_n, joined.position_rad,
                          joined.command_rad, joined.current_a)
    return time.perf_counter() - began


def _cores_bound(bags: list[Path], repeat: int) -> None:
    """Print the time of the per-sample cores alone per bag, and the speed they bound."""
    import rclpy
    from rclpy.context import Context

    from legged_terrain import graph
    from legged_terrain.offline.bus import InProcessBus

    print()
    print("the compiled cores alone, their batch methods on the whole bag's decoded samples "
          f'(median of {repeat}):')
    print(f'{"bag":<11}{"samples":>8}{"bag s":>7}{"cores ms":>10}{"ns/sample":>11}'
          f'{"x real time at most":>21}')
    total_bag = total_cores = 0.0
    for bag in bags:
        robot, span, messages = _samples(bag)
        context = Context()
        rclpy.init(context=context, args=['--ros-args', '--log-level', 'warn'])
        nodes = []
        try:
            with InProcessBus().capturing():
                nodes = graph.build_processing(robot, context=context)
            timer = _hade_cores if robot == 'hade' else _frog_cores
            seconds = statistics.median(timer(nodes, messages) for _ in range(max(1, repeat)))
        finally:
            graph.destroy(nodes)
            rclpy.try_shutdown(context=context)
        samples = sum(1 for topic, _, _ in messages if topic.endswith('foot_wrench'))
        samples //= 1 if robot == 'hade' else 4
        total_bag += span
        total_cores += seconds
        print(f'{bag.name:<11}{samples:>8}{span:7.2f}{1e3 * seconds:10.2f}'
              f'{1e9 * seconds / samples:11.0f}{span / seconds:21.1f}')
    print(f'all bags: the cores alone take {1e3 * total_cores:.1f} ms for {total_bag:.1f} s of '
          f'data: {total_bag / total_cores:.0f} x real time at most with these cores, whatever '
          'the reading, the bus and the writing')


def _repeated(source: Path, target: Path, times: int) -> None:
    """Write ``source``'s messages ``times`` times into a new bag, each time later by its span.

    Log times and the header stamps of the stamped topics move on, so that the nodes see one
    long recording, not restarts; the ground truth is written once.
    """
    from legged_terrain import bagio

    with bagio.BagReader(source) as reader, bagio.BagWriter(target) as writer:
        topics = reader.topics
        for topic, info in topics.items():
            writer.add_topic(topic, info.msgtype, info.qos)
        items = list(reader.messages())
        span = items[-1].timestamp_ns - items[0].timestamp_ns + 500_000  # one 2 kHz tick on
        for k in range(times):
            for item in items:
                if item.topic == '/ground_truth/terrain':
                    if k == 0:
                        writer.write(item.topic, item.timestamp_ns, item.data)
                    continue
                data = bytearray(item.data)
                stamp = bagio.header_stamp_ns(item.data) + k * span
                struct.pack_into('<iI', data, 4, *divmod(stamp, 1_000_000_000))
                writer.write(item.topic, item.timestamp_ns + k * span, bytes(data))


def _longer(bags: list[Path], times: int, repeat: int) -> None:
    """Print the speed on each robot's first bag repeated ``times`` times, in batches."""
    from legged_terrain import bagio
    from legged_terrain.offline import detect_robot

    firsts: dict[str, Path] = {}
    for bag in bags:
        with bagio.BagReader(bag) as reader:
            firsts.setdefault(detect_robot(set(reader.topics)), bag)
    print()
    print(f'longer bags: the first sample bag of each robot {times} times over (stamps moved '
          f'on), in batches, median of {repeat}: what every bag costs whatever its length (the '
          'first batch located before any node works, closing the output bag) weighs less')
    with tempfile.TemporaryDirectory() as tmp:
        for robot, bag in firsts.items():
            long_bag = Path(tmp) / f'{bag.name}_x{times}'
            _repeated(bag, long_bag, times)
            done = []
            for k in range(repeat):
                out = Path(tmp) / f'{bag.name}_out{k}'
                done.append(process(str(long_bag), str(out), progress=False))
                shutil.rmtree(out)
            wall = _median(done, 'wall_s')
            first = done[0]
            print(f'{robot:<6}{long_bag.name:<16}{first["in"]:>8} msgs {first["bag_s"]:7.1f} s '
                  f'in {1e3 * wall:7.1f} ms: {first["bag_s"] / wall:7.1f} x real time '
                  f'({first["batched_messages"]} messages in batches)')


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--bags', default=str(ROOT / 'bags'))
    parser.add_argument('--repeat', type=int, default=3, help='runs per bag and path (median)')
    parser.add_argument('--per-node', action='store_true',
                        help='then one more timed run per bag: time in each node callback')
    parser.add_argument('--longer', type=int, default=10, metavar='N',
                        help="then each robot's first bag N times over (0: not)")
    args = parser.parse_args()
    bags = sorted(p for p in Path(args.bags).iterdir() if (p / 'metadata.yaml').is_file())
    if not bags:
        print(f'no bags in {args.bags}', file=sys.stderr)
        return 1
    runs: dict[tuple[str, str], list[dict]] = {(b.name, p): [] for b in bags for p in PATHS}
    with tempfile.TemporaryDirectory() as tmp:
        count = 0
        for _ in range(max(1, args.repeat)):
            for bag in bags:
                for path in PATHS:
                    count += 1
                    stats = process(str(bag), str(Path(tmp) / f'out{count}'), progress=False,
                                    **OPTIONS[path])
                    if path == 'batched' and stats['batch_reason']:
                        print(f'{bag.name}: not in batches ({stats["batch_reason"]})',
                              file=sys.stderr)
                        return 1
                    if stats['path'] != TAKES[path]:
                        print(f'{bag.name}: took the {stats["path"]} path '
                              f'({stats.get("path_reason", "")})', file=sys.stderr)
                        return 1
                    runs[bag.name, path].append(stats)
    print(f'median of {max(1, args.repeat)} runs; times in ms; processing = reading and decoding'
          ' + node callbacks and bus + writing')
    print(f'{"bag":<11}{"path":>8}{"msgs":>7}{"bag s":>7}{"process":>9}{"read":>7}{"nodes":>7}'
          f'{"write":>7}{"x real time":>13}{"start-up":>10}{"x with it":>11}')
    totals = {path: dict.fromkeys(('bag_s',) + KEYS, 0.0) for path in PATHS}
    each: dict[str, float] = {}   # each bag's speed in batches
    for bag in bags:
        for path in PATHS:
            done = runs[bag.name, path]
            bag_s = done[0]['bag_s']
            figures = {key: _median(done, key) for key in KEYS}
            for key, value in figures.items():
                totals[path][key] += value
            totals[path]['bag_s'] += bag_s
            if path == 'batched':
                each[bag.name] = bag_s / figures['wall_s']
            print(f'{bag.name:<11}{path:>8}{done[0]["in"]:>7}{bag_s:7.2f}'
                  f'{1e3 * figures["wall_s"]:9.1f}{1e3 * figures["read_s"]:7.1f}'
                  f'{1e3 * figures["nodes_s"]:7.1f}{1e3 * figures["write_s"]:7.1f}'
                  f'{bag_s / figures["wall_s"]:13.1f}{1e3 * figures["setup_s"]:10.1f}'
                  f'{bag_s / figures["total_s"]:11.1f}')
    print()
    for path in PATHS:
        total = totals[path]
        wall = total['wall_s']
        print(f'all bags, {path:>7}: {total["bag_s"]:.1f} s of data processed in {wall:.2f} s: '
              f'{total["bag_s"] / wall:.1f} x real time; of it reading and decoding '
              f'{100 * total["read_s"] / wall:.0f} %, node callbacks and bus '
              f'{100 * total["nodes_s"] / wall:.0f} %, writing {100 * total["write_s"] / wall:.0f}'
              f' %; with the start-up ({total["setup_s"]:.2f} s) '
              f'{total["bag_s"] / total["total_s"]:.1f} x')
    batched = totals['batched']
    speed = batched['bag_s'] / batched['wall_s']
    for other in ('bulk', 'general'):
        slow = totals[other]
        print(f'batched against {other}: {slow["wall_s"] / batched["wall_s"]:.1f} x faster '
              f'processing (reading and decoding {slow["read_s"] / batched["read_s"]:.1f} x, '
              f'node callbacks and bus {slow["nodes_s"] / batched["nodes_s"]:.1f} x)')
    if args.per_node:
        _per_node(bags)
    _cores_bound(bags, max(1, args.repeat))
    if args.longer > 1:
        _longer(bags, args.longer, max(1, args.repeat))
    verdict = 'PASS' if speed >= TARGET else 'FAIL'
    slowest = min(each, key=each.get)
    reached = sum(value >= TARGET for value in each.values())
    print(f'target >= {TARGET:.0f} x real time (issue 6): {verdict} at {speed:.1f} x '
          f'({speed / TARGET:.2f} of the target) for the sample bags together; bag by bag '
          f'{reached} of {len(each)} at >= {TARGET:.0f} x, the slowest {slowest} at '
          f'{each[slowest]:.1f} x')
    return 0


if __name__ == '__main__':
    sys.exit(main())
