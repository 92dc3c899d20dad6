"""Offline speed on bags of other layouts: a topic missing, one foot, the generic quadruped.

Builds, in a temporary folder, a long FROG-I bag (the sample bag ``bags/frog_ps2`` repeated
``--times`` times, stamps shifted, as ``offline_benchmark.py`` does) and two bags derived from
it: without ``/joint_commands``, and with only ``/rf/foot_wrench`` of the four feet; and the
generic quadruped's sample bag (``bags/generic_quadruped``: four feet in raw counts, 12 joints,
no commands, no currents) repeated as many times. Then runs
``legged-terrain process BAG --out OUT --robot ROBOT`` on each (FROG-I's bags with FROG-I's
graph and parameters: the feature extractor waits for what the bag lacks and counts every
sample as dropped; the generic bag with ``robots/generic_quadruped.yaml``), and prints the x
real time each run reports (bag seconds over the processing seconds, start-up excluded), the
median of ``--repeat`` runs, and each other bag's ratio to the full FROG-I one, with the
drops each run reported. The windows that span the seam between two repetitions (the robot
jumps from walking back to standing) match no class: the full bag's ``no_class_matches`` are
those, 3 per seam. The printed text replaces the section ``layout`` of docs/performance.md.

Target (issue #15, point 5, and its "Done when"): a bag with a topic missing, one foot, or of
the generic quadruped runs within 2x of the full sample bag's x real time. Usage (after
``source env.sh``):

    python benchmarks/layout_benchmark.py [--times N] [--repeat N]
"""

import argparse
from pathlib import Path
import re
import statistics
import subprocess
import sys
import tempfile

from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

sys.path.insert(0, str(Path(__file__).resolve().parent))
from offline_benchmark import repeated_bag  # noqa: E402
import perfpage  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
TARGET_RATIO = 2.0
DERIVED = {'without /joint_commands': ('/joint_commands',),
           'one foot (rf)': ('/lf/foot_wrench', '/rh/foot_wrench', '/lh/foot_wrench')}
GENERIC = 'generic quadruped'
GENERIC_BAG = ROOT / 'bags' / 'generic_quadruped' / 'generic_quadruped.mcap'
GENERIC_ROBOT = ROOT / 'robots' / 'generic_quadruped.yaml'


def without_topics(source: Path, out: Path, dropped: tuple[str, ...]) -> None:
    """Copy the MCAP ``source`` to ``out`` without the channels of ``dropped`` topics."""
    with source.open('rb') as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        with out.open('wb') as g:
            writer = Writer(g, compression=CompressionType.ZSTD)
            writer.start(profile='ros2', library='layout_benchmark')
            for schema in summary.schemas.values():
                writer.register_schema(schema.name, schema.encoding, schema.data)
            channels = {}
            for channel in summary.channels.values():
                if channel.topic not in dropped:
                    channels[channel.id] = writer.register_channel(
                        channel.topic, channel.message_encoding, channel.schema_id,
                        channel.metadata)
            for _, channel, message in reader.iter_messages(log_time_order=True):
                if channel.id in channels:
                    writer.add_message(channels[channel.id], message.log_time, message.data,
                                       message.publish_time, message.sequence)
            writer.finish()


def real_time_factor(bag: Path, out: Path, robot: str = 'frog') -> tuple[float, str]:
    """Run ``legged-terrain process`` on ``bag``; return its x real time and its drop line."""
    proc = subprocess.run(['legged-terrain', 'process', str(bag), '--out', str(out),
                           '--robot', robot, '--quiet'], capture_output=True, text=True,
                          check=True)
    text = proc.stdout + proc.stderr
    factor = re.search(r'([\d.]+) x real time', text)
    if factor is None:
        raise RuntimeError(f'no x real time in the output of process:\n{text}')
    drops = [line.strip() for line in text.splitlines()
             if 'dropped' in line and not line.lstrip().startswith('[')]  # the summary only
    return float(factor.group(1)), '; '.join(drops)


def main() -> None:
    """Build the bags, time them, print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--times', type=int, default=5, help='repetitions of the sample bag')
    parser.add_argument('--repeat', type=int, default=3, help='runs per bag (median)')
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        full = tmp / 'full.mcap'
        _, seconds = repeated_bag(ROOT / 'bags' / 'frog_ps2' / 'frog_ps2.mcap', full,
                                  args.times)
        bags = {'full sample bag': full}
        for i, (name, dropped) in enumerate(DERIVED.items()):
            bags[name] = tmp / f'derived{i}.mcap'
            without_topics(full, bags[name], dropped)
        bags[GENERIC] = tmp / 'generic.mcap'
        _, generic_seconds = repeated_bag(GENERIC_BAG, bags[GENERIC], args.times)
        robots = {name: str(GENERIC_ROBOT) if name == GENERIC else 'frog' for name in bags}
        runs: dict[str, list[float]] = {name: [] for name in bags}
        notes: dict[str, str] = {}
        for r in range(args.repeat):  # interleaved, so that a busy moment hits every bag
            for name, bag in bags.items():
                factor, notes[name] = real_time_factor(bag, tmp / f'out{r}_{len(runs[name])}'
                                                       f'_{abs(hash(name))}', robots[name])
                runs[name].append(factor)
    median = {name: statistics.median(values) for name, values in runs.items()}
    print(f'legged-terrain process on {seconds:.1f} s of FROG-I bag (frog_ps2 x {args.times}, '
          f"--robot frog) and {generic_seconds:.1f} s of the generic quadruped's "
          f'(generic_quadruped x {args.times}, --robot robots/generic_quadruped.yaml), '
          f'median of {args.repeat} runs:')
    ok = True
    for name, factor in median.items():
        ratio = median['full sample bag'] / factor
        line = f'  {name:24s} {factor:8.1f} x real time'
        if name != 'full sample bag':
            ok = ok and ratio <= TARGET_RATIO
            line += f'   (full / this = {ratio:.2f})'
        print(line + (f'   [{notes[name]}]' if notes[name] else ''))
    others = [name for name in median if name != 'full sample bag']
    worst = max(median['full sample bag'] / median[name] for name in others)
    print(f'TARGET missing topic, one foot and the generic quadruped within '
          f'{TARGET_RATIO:.0f}x of the full bag: {"PASS" if ok else "FAIL"} '
          f'(worst ratio {worst:.2f}; a ratio below 1 is faster than the full bag)')


if __name__ == '__main__':
    with perfpage.recorded('layout', 'Bags of other layouts (`benchmarks/layout_benchmark.py`)'):
        main()
