"""Memory of each node over a long replay, accelerated: RSS growth per node against 5 MB.

Each processing node of each robot's graph runs alone in its own child process (so that the
resident set size is that node's), built as the graph builds it (``graph.build_node``, the
parameters of config/graph.yaml), and is fed on the in-process bus (``legged_terrain/
offline/bus.py``, no DDS) as fast as it takes it with one hour of message time:

- a window of the robot's simulator stream (``--window-s``, default 30 s: several steps of
  every leg), looped with stamps that keep increasing (loop k is shifted by k windows), every
  message a fresh copy, as a bag replay would give it;
- a downstream node (substrate classifier, gait adapter) gets what its upstream nodes publish
  over that window (from the graph run once offline over it), every stamp shifted the same way.

The child reports its RSS (/proc/self/status VmRSS, after a garbage collection) every few
minutes of message time; growth = RSS at the end - RSS after ``--warmup-min`` of message time.
``--trace`` also runs tracemalloc from the end of the warm-up and prints where the Python heap
grew (slower). Usage (after ``source env.sh``):

    python benchmarks/memory_benchmark.py [--robot hade|frog|both] [--quick] [--jobs 2]

The full run gives each node one hour of message time, ``--quick`` 6 minutes (a tenth of the
wall time); ``--jobs`` nodes run at once (default 1). The figures replace the section
``memory`` of docs/performance.md.
"""

import argparse
import gc
import math
import os
from pathlib import Path
import pickle
import struct
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_support as support  # noqa: E402
import perfpage  # noqa: E402

from legged_terrain.ros.domain import claim_domain_id  # noqa: E402

GROWTH_TARGET_MB = 5.0


# ------------------------------------------------------------------------------ parent side

def build_feeds(robot: str, window_s: float, folder: Path) -> list[tuple[str, str, Path]]:
    """Write one feed file per processing node of ``robot``; return (executable, name, path)."""
    from legged_terrain import graph

    stream = support.build_stream(robot, window_s)
    reference = support.offline_reference(robot, stream, keep_data=True)
    period_ns = stream.stamps_ns[-1] - stream.stamps_ns[0] + round(1e9 / stream.rate_hz)
    types = dict(zip(stream.topics, stream.types, strict=True))
    for d in reference.derived:
        types.setdefault(d.topic, support.derived_type(d.topic))
    after: dict[tuple[int, int], list] = {}
    for d in reference.derived:
        if d.tick >= 0:
            after.setdefault((d.tick, d.source), []).append(d)
    sequence: list[tuple[str, bytes, bool]] = []
    for tick, row in enumerate(stream.data):
        for index, data in enumerate(row):
            if data is None:
                continue
            sequence.append((stream.topics[index], data, True))
            sequence.extend((d.topic, d.data, False) for d in after.get((tick, index), ()))
    feeds = []
    for executable in graph.robot_graph(robot).processing:
        name = graph.node_name(robot, executable)
        inputs = reference.subscriptions[f'/{name}']
        own = {t for t, n in reference.publisher.items() if n == f'/{name}'}
        feed = [(topic, data, source) for topic, data, source in sequence
                if topic in inputs and topic not in own]
        path = folder / f'{name}.feed'
        with open(path, 'wb') as out:
            pickle.dump({'robot': robot, 'executable': executable, 'period_ns': period_ns,
                         'window_s': period_ns / 1e9, 'types': types, 'feed': feed}, out)
        feeds.append((executable, name, path))
    return feeds


class Job:
    """One node's child process and what it reported."""

    def __init__(self, name: str, process: subprocess.Popen, log: Path) -> None:
        self.name, self.process, self.log = name, process, log
        self.samples: list[tuple[float, float]] = []  # (message time min, RSS MB)
        self.trace: list[str] = []
        self.summary = ''
        self.started = time.monotonic()

    def read(self) -> None:
        """Take the child's report lines (blocking until it ends)."""
        for line in self.process.stdout:
            parts = line.split()
            if parts and parts[0] == 'rss':
                self.samples.append((float(parts[1]), float(parts[2]) / 1024.0))
                print(f'  {self.name:<28} {float(parts[1]):6.1f} min of message time, RSS '
                      f'{float(parts[2]) / 1024.0:7.2f} MB ({time.monotonic() - self.started:5.0f}'
                      ' s)', flush=True)
            elif parts and parts[0] == 'trace':
                self.trace.append(line[6:].rstrip())
            elif parts and parts[0] == 'summary':
                self.summary = line[8:].rstrip()


def run_jobs(feeds, args, children: support.Children, folder: Path) -> list[Job]:
    """Run the children, ``args.jobs`` at a time; return the finished jobs."""
    import threading

    pending = list(feeds)
    running: list[tuple[Job, threading.Thread]] = []
    done: list[Job] = []
    while pending or running:
        while pending and len(running) < args.jobs:
            executable, name, path = pending.pop(0)
            log = folder / f'{name}.log'
            command = [sys.executable, __file__, '--child', str(path), '--hours', str(args.hours),
                       '--warmup-min', str(args.warmup_min), '--report-min',
                       str(args.report_min)] + (['--trace'] if args.trace else [])
            with open(log, 'w') as err:
                process = children.start(name, command, stdout=subprocess.PIPE, stderr=err,
                                         text=True)
            job = Job(name, process, log)
            thread = threading.Thread(target=job.read, daemon=True)
            thread.start()
            running.append((job, thread))
        time.sleep(0.2)
        for job, thread in list(running):
            if job.process.poll() is not None:
                thread.join(timeout=5)
                running.remove((job, thread))
                done.append(job)
    return done


def report(jobs: list[Job], args) -> bool:
    ok = True
    print(f'\nRSS per node over {60 * args.hours:.0f} min of message time (growth = end - after '
          f'{args.warmup_min:g} min of warm-up; target <= {GROWTH_TARGET_MB:g} MB):')
    print(f'  {"node":<28}{"warm MB":>9}{"end MB":>9}{"growth MB":>11}{"max MB":>9}  wall s  '
          'RSS at each quarter, MB')
    for job in jobs:
        if job.process.returncode != 0 or not job.samples:
            ok = False
            tail = job.log.read_text().splitlines()[-5:] if job.log.is_file() else []
            print(f'  {job.name:<28} FAILED (status {job.process.returncode}): '
                  + ' | '.join(tail))
            continue
        warm = [mb for minute, mb in job.samples if minute >= args.warmup_min - 1e-9]
        start, end = warm[0], warm[-1]
        growth = end - start
        quarters = [next(mb for minute, mb in job.samples
                         if minute >= q * 60 * args.hours / 4 - 1e-9) for q in (1, 2, 3, 4)]
        verdict = growth <= GROWTH_TARGET_MB
        ok &= verdict
        wall = float(job.summary) if job.summary else float('nan')
        print(f'  {job.name:<28}{start:9.2f}{end:9.2f}{growth:11.2f}{max(warm):9.2f}  '
              f'{wall:6.0f}  {" ".join(f"{q:.1f}" for q in quarters)}  '
              f'{"PASS" if verdict else "FAIL"}')
        for line in job.trace:
            print(f'      {line}')
    print(f'TARGET no node grows by more than {GROWTH_TARGET_MB:g} MB over '
          f'{60 * args.hours:.0f} min of message time: {"PASS" if ok else "FAIL"}'
          + ('' if args.hours >= 1.0 else ' (shorter than the one hour of the target)'))
    return ok


# ------------------------------------------------------------------------------ child side

def _shift_times(message, shift_ns: int) -> None:
    """Add ``shift_ns`` to every non-zero builtin_interfaces/Time inside ``message``."""
    for name, kind in message.get_fields_and_field_types().items():
        value = getattr(message, name)
        if kind == 'builtin_interfaces/Time':
            if value.sec or value.nanosec:
                total = value.sec * 1_000_000_000 + value.nanosec + shift_ns
                value.sec, value.nanosec = divmod(total, 1_000_000_000)
        elif '/' in kind and not kind.startswith('sequence'):
            _shift_times(value, shift_ns)


def child(args) -> int:
    """Feed one node with the looped stream and report its RSS; see the module docstring."""
    import rclpy
    from rclpy.context import Context
    from rclpy.serialization import deserialize_message, serialize_message

    from legged_terrain import graph
    from legged_terrain.offline.bus import InProcessBus

    with open(args.child, 'rb') as handle:
        spec = pickle.load(handle)
    classes = {}
    for topic, name in spec['types'].items():
        package, kind, message = name.split('/')
        module = __import__(f'{package}.{kind}', fromlist=[message])
        classes[topic] = getattr(module, message)
    context = Context()
    rclpy.init(context=context, args=[])
    bus = InProcessBus()
    with bus.capturing():
        node = graph.build_node(spec['robot'], spec['executable'], context=context)
    bus.attach(node)
    raw_only = {}
    for subscription in node.subscriptions:
        raw_only[subscription.topic_name] = (raw_only.get(subscription.topic_name, True)
                                             and bool(subscription.raw))
    templates = {topic: classes[topic]() for topic in classes}
    feed = spec['feed']
    period_ns = spec['period_ns']
    window_min = spec['window_s'] / 60.0
    loops = max(1, math.ceil(args.hours * 60.0 / window_min))
    next_report = 0.0
    tracing = False
    pack = struct.pack_into
    unpack = struct.unpack_from
    start = time.monotonic()

    def rss(minutes: float) -> None:
        gc.collect()
        print(f'rss {minutes:.3f} {support.rss_kb(os.getpid())}', flush=True)

    for loop in range(loops):
        minutes = loop * window_min
        if minutes >= next_report - 1e-9:
            if args.trace and not tracing and minutes >= args.warmup_min - 1e-9:
                import tracemalloc

                gc.collect()
                tracemalloc.start(6)
                baseline = tracemalloc.take_snapshot()
                tracing = True
            rss(minutes)
            next_report += args.report_min
        shift = loop * period_ns
        for topic, data, source in feed:
            if source:
                copy = bytearray(data)
                sec, nanosec = unpack('<iI', copy, 4)
                total = sec * 1_000_000_000 + nanosec + shift
                pack('<iI', copy, 4, total // 1_000_000_000, total % 1_000_000_000)
                data = bytes(copy)
                message = (templates[topic] if raw_only.get(topic)
                           else deserialize_message(data, classes[topic]))
            else:
                message = deserialize_message(data, classes[topic])
                _shift_times(message, shift)
                data = serialize_message(message)
            bus.inject(topic, message, data)
    rss(loops * window_min)
    if tracing:
        import tracemalloc

        gc.collect()
        stats = tracemalloc.take_snapshot().compare_to(baseline, 'traceback')
        for stat in stats[:8]:
            frames = [f'{frame.filename.replace(str(support.ROOT) + "/", "")}:{frame.lineno}'
                      for frame in stat.traceback[-3:]]
            print(f'trace {stat.size_diff / 1024:+9.1f} kB {stat.count_diff:+7d} blocks  '
                  f'{" <- ".join(reversed(frames))}', flush=True)
    print(f'summary {time.monotonic() - start:.1f}', flush=True)
    graph.destroy([node])
    rclpy.try_shutdown(context=context)
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n', 1)[0])
    parser.add_argument('--robot', choices=('hade', 'frog', 'both'), default='both')
    parser.add_argument('--nodes', type=lambda text: text.split(','),
                        help='only these executables (comma-separated)')
    parser.add_argument('--hours', type=float, default=1.0, help='message time per node, h')
    parser.add_argument('--quick', action='store_true', help='6 minutes of message time')
    parser.add_argument('--window-s', type=float, default=30.0,
                        help='simulated window that is looped, s of message time')
    parser.add_argument('--warmup-min', type=float, default=5.0,
                        help='message time before the reference RSS, min (quick: 1)')
    parser.add_argument('--report-min', type=float, default=5.0,
                        help='RSS report period, min of message time (quick: 0.5)')
    parser.add_argument('--jobs', type=int, default=1, help='nodes measured at once')
    parser.add_argument('--trace', action='store_true',
                        help='tracemalloc after the warm-up: where the Python heap grew')
    parser.add_argument('--child', help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.quick:
        args.hours, args.warmup_min, args.report_min = 0.1, 1.0, 0.5
    if args.child:
        return child(args)
    claim_domain_id()
    support.terminate_on_sigterm()
    robots = ('hade', 'frog') if args.robot == 'both' else (args.robot,)
    started = time.monotonic()
    try:
        with tempfile.TemporaryDirectory() as name, support.Children() as children:
            folder = Path(name)
            feeds = []
            for robot in robots:
                print(f'preparing {robot}: {args.window_s:g} s window of its simulator, and '
                      'what the graph derives from it', flush=True)
                feeds += [f for f in build_feeds(robot, args.window_s, folder)
                          if not args.nodes or f[0] in args.nodes]
            print(f'{len(feeds)} nodes, {60 * args.hours:g} min of message time each, '
                  f'{args.jobs} at a time (ROS_DOMAIN_ID {os.environ["ROS_DOMAIN_ID"]}, no DDS '
                  'traffic: in-process bus)', flush=True)
            jobs = run_jobs(feeds, args, children, folder)
            ok = report(jobs, args)
    except KeyboardInterrupt:
        print('interrupted: every child process stopped', file=sys.stderr)
        return 130
    print(f'total wall time {time.monotonic() - started:.0f} s'
          f'{"" if ok else " (a node FAILED: see above)"}')
    return 0


if __name__ == '__main__':
    with perfpage.recorded('memory', 'Memory per node (`benchmarks/memory_benchmark.py`)'):
        sys.exit(main())
