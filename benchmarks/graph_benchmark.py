"""Offline processing speed of the graph (`legged-terrain process`), as a multiple of real time.

Runs the graph's nodes over every sample bag in bags/ on the in-process bus and prints, per
bag, the bag's duration, the wall time and their ratio. Usage (after `source env.sh`):

    python benchmarks/graph_benchmark.py [--bags DIR]

The issue's target is >= 500x real time; see the printed figures for where we stand.
"""

import argparse
from pathlib import Path
import sys
import tempfile

from legged_terrain.cli_process import process

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--bags', default=str(ROOT / 'bags'))
    args = parser.parse_args()
    bags = sorted(p for p in Path(args.bags).iterdir() if (p / 'metadata.yaml').is_file())
    if not bags:
        print(f'no bags in {args.bags}', file=sys.stderr)
        return 1
    print(f'{"bag":<12}{"robot":>6}{"messages":>10}{"bag s":>8}{"wall s":>8}{"x real time":>13}')
    total_bag = total_wall = 0.0
    with tempfile.TemporaryDirectory() as tmp:
        for index, bag in enumerate(bags):
            stats = process(str(bag), str(Path(tmp) / f'out{index}'), progress=False)
            total_bag += stats['bag_s']
            total_wall += stats['wall_s']
            print(f'{bag.name:<12}{stats["robot"]:>6}{stats["in"]:>10}{stats["bag_s"]:8.2f}'
                  f'{stats["wall_s"]:8.2f}{stats["real_time_factor"]:13.1f}')
    print(f'all bags: {total_bag:.1f} s of data in {total_wall:.1f} s: '
          f'{total_bag / total_wall:.1f} x real time (target 500 x)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
