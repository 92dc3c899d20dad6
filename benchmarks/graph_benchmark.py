"""Offline processing speed of the graph (`legged-terrain process`), as a multiple of real time.

Runs the graph's nodes over every sample bag in bags/ on the in-process bus, through both ways
of reading a bag, interleaved in one run so that the shared machine's load weighs on both alike:

- ``bulk``: what ``process`` does by default, chunks read in bulk and source topics decoded
  column-wise (``legged_terrain.bulkbag``);
- ``general``: message by message with rosbags and rclpy's ``deserialize_message`` (what
  ``process`` did before, and still does for bags the bulk path cannot read).

Per bag and path it prints the bag's duration, the processing time (reading and decoding, the
node callbacks with the bus, writing and closing the output bag) and their ratio, the median
of ``--repeat`` runs, with the breakdown of that time so that the bound is visible; then the
start-up (opening the bag, building the nodes), which does not grow with the bag, and the
speed with it. The last line is the issue's target, >= 500 x real time, PASS or FAIL.
Usage (after `source env.sh`):

    python benchmarks/graph_benchmark.py [--bags DIR] [--repeat N] [--per-node]

``--per-node`` adds the time spent in each node's callbacks (one more timed run per bag).
"""

import argparse
from pathlib import Path
import statistics
import sys
import tempfile

from legged_terrain.cli_process import process

ROOT = Path(__file__).resolve().parents[1]
TARGET = 500.0
PATHS = ('bulk', 'general')
KEYS = ('wall_s', 'read_s', 'nodes_s', 'write_s', 'setup_s', 'total_s')


def _median(runs: list[dict], key: str) -> float:
    return statistics.median(run[key] for run in runs)


def _per_node(bags: list[Path]) -> None:
    """Print the time in each subscription's callbacks, summed over one bulk run per bag."""
    robots: dict[str, dict] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for index, bag in enumerate(bags):
            stats = process(str(bag), str(Path(tmp) / f'timed{index}'), progress=False,
                            timed_callbacks=True)
            tally = robots.setdefault(stats['robot'], {'nodes_s': 0.0, 'callbacks': {}})
            tally['nodes_s'] += stats['nodes_s']
            for key, (calls, seconds) in stats['callbacks'].items():
                total = tally['callbacks'].setdefault(key, [0, 0.0])
                total[0] += calls
                total[1] += seconds
    print()
    print('node callbacks, one timed bulk run per bag (callback with its own publishing; '
          'the timing itself adds two clock reads per call)')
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


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--bags', default=str(ROOT / 'bags'))
    parser.add_argument('--repeat', type=int, default=3, help='runs per bag and path (median)')
    parser.add_argument('--per-node', action='store_true',
                        help='then one more timed run per bag: time in each node callback')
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
                                    bulk=None if path == 'bulk' else False)
                    if stats['path'] != path:
                        print(f'{bag.name}: took the {stats["path"]} path '
                              f'({stats.get("path_reason", "")})', file=sys.stderr)
                        return 1
                    runs[bag.name, path].append(stats)
    print(f'median of {max(1, args.repeat)} runs; times in ms; processing = reading and decoding'
          ' + node callbacks and bus + writing')
    print(f'{"bag":<11}{"path":>8}{"msgs":>7}{"bag s":>7}{"process":>9}{"read":>7}{"nodes":>7}'
          f'{"write":>7}{"x real time":>13}{"start-up":>10}{"x with it":>11}')
    totals = {path: dict.fromkeys(('bag_s',) + KEYS, 0.0) for path in PATHS}
    for bag in bags:
        for path in PATHS:
            done = runs[bag.name, path]
            bag_s = done[0]['bag_s']
            figures = {key: _median(done, key) for key in KEYS}
            for key, value in figures.items():
                totals[path][key] += value
            totals[path]['bag_s'] += bag_s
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
    bulk, general = totals['bulk'], totals['general']
    speed = bulk['bag_s'] / bulk['wall_s']
    print(f'bulk against general: {general["wall_s"] / bulk["wall_s"]:.1f} x faster processing '
          f'(reading and decoding {general["read_s"] / bulk["read_s"]:.1f} x, node callbacks '
          f'and bus {general["nodes_s"] / bulk["nodes_s"]:.1f} x)')
    if args.per_node:
        _per_node(bags)
    verdict = 'PASS' if speed >= TARGET else 'FAIL'
    print(f'target >= {TARGET:.0f} x real time (issue 6): {verdict} at {speed:.1f} x '
          f'({speed / TARGET:.2f} of the target)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
