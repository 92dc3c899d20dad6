"""Offline processing speed: ``legged-terrain process`` against reading the same bag's bytes.

Builds, in a temporary folder, one long bag per robot: a sample bag of ``bags/`` repeated
``--times`` times (default 100; ``--quick``: 10), each repetition's log times and header stamps
shifted past the previous one, written with mcap's public ``Writer`` in zstd chunks (as the
recorder and ``ros2 bag record`` write). Then, interleaved, ``--repeat`` times (median taken):

- ``process``: the wall time of ``legged-terrain process BAG --out OUT`` as a subprocess, all of
  it (interpreter start, imports, reading, the nodes, writing the output bag);
- (a) ``chunks``: reading and decompressing every chunk once in this process (the chunk
  records located by mcap's ``get_summary().chunk_indexes``, plain file reads, ``zstandard``);
- (b) ``iter_messages``: iterating the messages with mcap's per-message reader in this process.

It prints ``process`` / (a) (target <= 6) and ``process`` / (b) (target <= 0.15), and the
start-up: ``legged-terrain process`` on a tiny bag (the first 0.2 s of the sample bag), from
the start of its process to the first message it reads, as the command reports it (the
interpreter, the imports, the typestore, opening the bag, building the nodes): the cost of a
run whatever the bag's length (target <= 0.5 s). Where the time of ``process`` goes is what the
command reports of itself (medians): start-up, reading (the bag into columns:
``legged_terrain.offline.columns``), the nodes (their callbacks and the in-process bus, the
outputs built and serialized by rclpy), writing the output bag, and the rest of the wall time
(the end of the process: rclpy's and the interpreter's teardown). The figures replace the
section ``offline`` of docs/performance.md. Usage (after ``source env.sh``):

    python benchmarks/offline_benchmark.py [--quick] [--times N] [--repeat N] [--bags DIR]
"""

import argparse
from collections.abc import Callable
import os
from pathlib import Path
import re
import shutil
import statistics
import struct
import subprocess
import sys
import tempfile
import time

from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer
import zstandard

sys.path.insert(0, str(Path(__file__).resolve().parent))
import perfpage  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = {'HADE': ROOT / 'bags/hade_rigid/hade_rigid.mcap',
           'FROG-I': ROOT / 'bags/frog_esbr/frog_esbr.mcap'}
TARGET_CHUNKS = 6.0
TARGET_ITER = 0.15
TARGET_STARTUP = 0.5
TINY_S = 0.2
BREAKDOWN = re.compile(r'in (?P<wall>[\d.]+) s: .*\(reading (?P<read>[\d.]+) s, nodes '
                       r'(?P<nodes>[\d.]+) s, writing (?P<write>[\d.]+) s\); '
                       r'start-up (?P<startup>[\d.]+) s')
"""The last line of ``legged-terrain process``: where its time went."""
PARTS = ('start-up', 'read', 'nodes', 'write', 'exit')
STAMP = struct.Struct('<iI')
"""builtin_interfaces/Time (sec, nanosec) right after the 4-byte CDR encapsulation header."""


def shift_stamp(cdr: bytes, shift_ns: int) -> bytes:
    """Return little-endian CDR ``cdr`` with its leading stamp moved by ``shift_ns``.

    Every type of the sample bags (JointState, WrenchStamped, TerrainGroundTruth) starts with a
    std_msgs/Header, whose stamp is the first field, at byte 4.
    """
    if cdr[1] != 1:
        raise ValueError('not little-endian CDR')
    sec, nanosec = STAMP.unpack_from(cdr, 4)
    stamp = sec * 1_000_000_000 + nanosec + shift_ns
    return cdr[:4] + STAMP.pack(*divmod(stamp, 1_000_000_000)) + cdr[12:]


def repeated_bag(source: Path, out: Path, times: int, seconds: float = 0.0,
                 reuse: bool = False) -> tuple[int, float]:
    """Write ``source`` ``times`` times over into ``out`` (zstd chunks); return messages, bag s.

    With ``seconds`` > 0 only the first ``seconds`` of ``source`` are taken; with ``reuse`` an
    existing ``out`` (written so before) is kept.
    """
    with source.open('rb') as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        messages = [(m.channel_id, m.log_time, m.publish_time, m.data)
                    for _, _, m in reader.iter_messages(log_time_order=True)]
    start = messages[0][1]
    if seconds > 0:
        messages = [m for m in messages if m[1] - start < seconds * 1e9]
    period = (messages[-1][1] - start) // max(len(messages) - 1, 1)
    span = messages[-1][1] - start + period
    if reuse and out.exists():
        return len(messages) * times, times * span / 1e9
    with out.open('wb') as f:
        writer = Writer(f, compression=CompressionType.ZSTD)
        writer.start(profile='ros2', library='offline_benchmark')
        for schema in summary.schemas.values():
            writer.register_schema(schema.name, schema.encoding, schema.data)
        channels = {}
        for channel in summary.channels.values():
            channels[channel.id] = writer.register_channel(
                channel.topic, channel.message_encoding, channel.schema_id, channel.metadata)
        sequence = 0
        for k in range(times):
            shift = k * span
            for channel_id, log_time, publish_time, data in messages:
                writer.add_message(channels[channel_id], log_time + shift,
                                   shift_stamp(data, shift), publish_time + shift, sequence)
                sequence += 1
        writer.finish()
    return len(messages) * times, times * span / 1e9


def process_s(bag: Path, out: Path, parts: dict[str, list[float]] | None = None) -> float:
    """Return the wall time (s) of ``legged-terrain process bag --out out`` as a subprocess.

    With ``parts``, append to ``parts[name]`` the time (s) of each of :data:`PARTS` as the
    command reports it (exit: the wall time but the four others).
    """
    shutil.rmtree(out, ignore_errors=True)
    started = time.perf_counter()
    result = subprocess.run(['legged-terrain', 'process', str(bag), '--out', str(out), '--quiet'],
                            capture_output=True, text=True, check=False)
    wall = time.perf_counter() - started
    if result.returncode != 0:
        raise SystemExit(f'legged-terrain process {bag} failed:\n{result.stderr}')
    shutil.rmtree(out, ignore_errors=True)
    if parts is not None:
        found = BREAKDOWN.search(result.stdout)
        if found is None:
            raise SystemExit(f'no time breakdown in the output of process:\n{result.stdout}')
        startup, read, nodes, write = (float(found[name])
                                       for name in ('startup', 'read', 'nodes', 'write'))
        for name, value in zip(PARTS, (startup, read, nodes, write,
                                       wall - startup - read - nodes - write), strict=True):
            parts.setdefault(name, []).append(value)
    return wall


def chunks_s(bag: Path) -> float:
    """Return the time (s) to read and zstd-decompress every chunk of ``bag`` once."""
    started = time.perf_counter()
    decompressor = zstandard.ZstdDecompressor()
    with bag.open('rb') as f:
        for index in make_reader(f).get_summary().chunk_indexes:
            # A chunk record ends with its compressed records.
            f.seek(index.chunk_start_offset + index.chunk_length - index.compressed_size)
            records = decompressor.decompress(f.read(index.compressed_size),
                                              max_output_size=index.uncompressed_size)
            if len(records) != index.uncompressed_size:
                raise ValueError(f'{bag}: chunk at {index.chunk_start_offset} is short')
    return time.perf_counter() - started


def iter_messages_s(bag: Path) -> float:
    """Return the time (s) to iterate every message of ``bag`` with mcap's reader."""
    started = time.perf_counter()
    with bag.open('rb') as f:
        for _ in make_reader(f).iter_messages():
            pass
    return time.perf_counter() - started


def median_of(repeat: int, runs: dict[str, Callable[[], float]]) -> dict[str, float]:
    """Run every callable ``repeat`` times, interleaved, printing progress; return medians."""
    times: dict[str, list[float]] = {name: [] for name in runs}
    for i in range(repeat):
        for name, run in runs.items():
            times[name].append(run())
            print(f'  run {i + 1}/{repeat} {name}: {times[name][-1]:.3f} s', flush=True)
    return {name: statistics.median(values) for name, values in times.items()}


def main() -> None:
    """Build the long bags, time the three ways, print and write the figures."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--quick', action='store_true', help='10x bags instead of 100x')
    parser.add_argument('--times', type=int, help='repetitions of the sample bag')
    parser.add_argument('--repeat', type=int, default=3, help='runs of each, median taken')
    parser.add_argument('--no-page', action='store_true', help='do not update the page')
    parser.add_argument('--bags', type=Path,
                        help='write the long bags here and reuse those found (default: a '
                             'temporary folder)')
    args = parser.parse_args()
    times = args.times or (10 if args.quick else 100)
    rows = []
    parts: dict[str, dict[str, list[float]]] = {robot: {} for robot in SAMPLES}
    with tempfile.TemporaryDirectory(prefix='offline_benchmark_') as tmp:
        folder = Path(tmp)
        kept = args.bags or folder
        kept.mkdir(parents=True, exist_ok=True)
        bags = {}
        for robot, source in SAMPLES.items():
            bag = kept / f'{robot}_x{times}.mcap'
            print(f'writing {robot}: {source.name} x {times} ...', flush=True)
            bags[robot] = (bag, *repeated_bag(source, bag, times, reuse=args.bags is not None))
        tiny = folder / 'tiny.mcap'
        repeated_bag(SAMPLES['HADE'], tiny, 1, TINY_S)
        tiny_parts: dict[str, list[float]] = {}
        runs: dict[str, Callable[[], float]] = {
            'tiny': lambda: process_s(tiny, folder / 'out_tiny', tiny_parts)}
        for robot, (bag, _, _) in bags.items():
            runs[f'{robot} process'] = lambda b=bag, r=robot: process_s(
                b, folder / f'out_{r}', parts[r])
            runs[f'{robot} chunks'] = lambda b=bag: chunks_s(b)
            runs[f'{robot} iter_messages'] = lambda b=bag: iter_messages_s(b)
        load_before = os.getloadavg()[0]
        medians = median_of(args.repeat, runs)
        load_after = os.getloadavg()[0]
    for robot, (_, messages, bag_s) in bags.items():
        process, chunks, iterate = (medians[f'{robot} {what}']
                                    for what in ('process', 'chunks', 'iter_messages'))
        rows.append((robot, messages, bag_s, process, chunks, iterate))
    startup = statistics.median(tiny_parts['start-up'])
    header = ('bag', 'messages', 'bag (s)', 'process (s)', 'x real time', '(a) chunks (s)',
              'process / (a)', '(b) iter_messages (s)', 'process / (b)')
    table = ['| ' + ' | '.join(header) + ' |', '|' + ' --- |' * len(header)]
    verdicts = []
    for robot, messages, bag_s, process, chunks, iterate in rows:
        to_chunks, to_iter = process / chunks, process / iterate
        table.append(f'| {robot} x {times} | {messages} | {bag_s:.1f} | {process:.2f} | '
                     f'{bag_s / process:.0f} | {chunks:.3f} | {to_chunks:.1f} | {iterate:.2f} | '
                     f'{to_iter:.3f} |')
        verdicts.append(f'{robot}: process / (a) {to_chunks:.1f} '
                        f'({"PASS" if to_chunks <= TARGET_CHUNKS else "FAIL"} <= '
                        f'{TARGET_CHUNKS:g}), process / (b) {to_iter:.3f} '
                        f'({"PASS" if to_iter <= TARGET_ITER else "FAIL"} <= {TARGET_ITER:g})')
    split = ['| bag | ' + ' | '.join(f'{name} (s)' for name in PARTS) + ' |',
             '|' + ' --- |' * (len(PARTS) + 1)]
    for robot, robot_parts in parts.items():
        split.append(f'| {robot} x {times} | ' + ' | '.join(
            f'{statistics.median(robot_parts[name]):.2f}' for name in PARTS) + ' |')
    body = '\n'.join([
        '## Offline processing (`benchmarks/offline_benchmark.py`)', '',
        f'Machine: {perfpage.machine()}. Median of {args.repeat} runs. Load average (1 min) '
        f'{load_before:.1f} before, {load_after:.1f} after, on {os.cpu_count()} cores (other '
        'work shares the machine: every ratio compares runs of the same moments).', '',
        '`process`: whole `legged-terrain process BAG --out OUT` subprocess (interpreter start '
        'included) over a sample bag repeated with shifted stamps; (a) reading and '
        "decompressing every zstd chunk once; (b) mcap's `iter_messages` over the same bag.",
        '', *table, '',
        *(f'- {line}' for line in verdicts),
        f'- start-up (`process` on the first {TINY_S:g} s of a HADE bag, from the start of '
        f'its process to the first message): {startup:.2f} s '
        f'({"PASS" if startup <= TARGET_STARTUP else "FAIL"} <= {TARGET_STARTUP:g}); the '
        f'whole run {medians["tiny"]:.2f} s', '',
        'Where the time of `process` goes, as the command reports it (medians): start-up '
        '(the process start to the first message: interpreter, imports, typestore, opening the '
        'bag, building the nodes), reading the bag into columns, the nodes (callbacks, '
        'in-process bus, outputs built and serialized by rclpy), writing the output bag, and '
        "the exit (the rest of the wall time: rclpy's and the interpreter's teardown).", '',
        *split, ''])
    print(body)
    if not args.no_page:
        perfpage.update_section('offline', body)
        print(f'updated {perfpage.PAGE}')


if __name__ == '__main__':
    main()
