"""Benchmark the sources and print the figures of issue #5's targets.

1. Telemetry decoding on one core: frames/s of decode + checks (+ message conversion).
2. Driver end to end: the emulator streams HADE (2 kHz) and FROG-I (500 Hz) telemetry in real
   time for a few seconds; frames published vs sent, drops, and what a reliable KEEP_ALL
   reader in another process received (distinct stamps, order).
3. Replay timing at rate 1 of a 2 kHz topic: lateness of each tick against the recorded schedule
   (replay side) and receive-time jitter against the schedule (subscriber side): p50/p99/max,
   interleaved with a bare 2 kHz scheduler loop (the machine's noise floor at that moment),
   the replay with realtime_priority and the replay streaming from its reader process.
4. Wait-for-graph mode across processes: a bare acknowledgement probe (publish,
   wait_for_all_acked, count what another process's callback got), then two wait-mode replays
   at rate 1 of a sample bag into contact_detector and impedance_estimator, each node in its
   own process with reliable sensors: ticks/s, completeness, identical derived topics.

Run: ``source env.sh && python benchmarks/sources_benchmark.py [--quick]``.
"""

import argparse
import os
from pathlib import Path
import sys
import tempfile
import threading
import time

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_support as support  # noqa: E402
import perfpage  # noqa: E402

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('ROS_DOMAIN_ID', str(200 + os.getpid() % 30))


def bench_decode(frames: int) -> None:
    from legged_terrain.sources.emulator import pattern_samples
    from legged_terrain.sources.telemetry import (
        FROG_LAYOUT,
        HADE_LAYOUT,
        SequenceTracker,
        check_layout,
        decode_frame,
        encode_frame,
    )
    from legged_terrain.sources.telemetry_msgs import sample_to_messages

    for layout in (HADE_LAYOUT, FROG_LAYOUT):
        samples = list(pattern_samples(layout, 1.0))
        data = [encode_frame(layout.robot, i, samples[i % len(samples)]) for i in range(frames)]
        tracker = SequenceTracker()
        start = time.perf_counter()
        for datagram in data:
            frame = decode_frame(datagram)
            check_layout(frame, layout)
            tracker.accept(frame.sequence)
        decode_s = time.perf_counter() - start
        start = time.perf_counter()
        for datagram in data[:frames // 4]:
            sample_to_messages(decode_frame(datagram).sample, layout)
        convert_s = (time.perf_counter() - start) * 4
        print(f'decode {layout.name:4s} ({layout.frame_size} B): {frames / decode_s:>9,.0f} '
              f'frames/s decode+checks; {frames / convert_s:>8,.0f} frames/s with conversion '
              f'to messages (target >= 20,000 decode)')


def _spin_until(executor, condition, guard_s):
    end = time.monotonic() + guard_s
    while not condition() and time.monotonic() < end:
        executor.spin_once(timeout_sec=0.005)
    return condition()


def bench_driver(duration_s: float) -> None:
    from legged_terrain.sources.telemetry import FROG_LAYOUT, HADE_LAYOUT

    for layout, port in ((HADE_LAYOUT, 15771), (FROG_LAYOUT, 15772)):
        _driver_run(layout, port, duration_s)


DRIVER_SINK = """
import sys, threading
import rclpy
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
sys.path.insert(0, sys.argv[1])
from legged_terrain.bag.bagio import header_stamp_ns
rclpy.init()
node = Node('bench_driver_sink')
stamps = []
node.create_subscription(JointState, 'joint_states', lambda data: stamps.append(data),
                         QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=1,
                                    reliability=ReliabilityPolicy.RELIABLE), raw=True)
executor = EventsExecutor()
executor.add_node(node)
done = threading.Event()
threading.Thread(target=lambda: (sys.stdin.read(), done.set()), daemon=True).start()
while not done.is_set():
    executor.spin_once(timeout_sec=0.05)
for _ in range(20):
    executor.spin_once(timeout_sec=0.01)
values = [header_stamp_ns(d) for d in stamps]
ordered = sum(1 for a, b in zip(values, values[1:]) if b > a)
print(len(values), len(set(values)), ordered + 1 if values else 0)
"""


def _driver_run(layout, port: int, duration_s: float) -> None:
    """The driver in this process; its joint_states counted by a sink in another process.

    The sink is a reliable KEEP_ALL reader (it cannot overwrite a sample it was not yet
    given) taking raw CDR on the events executor in a process of its own, so that what it
    misses was not delivered by the driver, not lost by a consumer that could not keep up. (A
    sink sharing this process and its interpreter with the driver's receiver thread and the
    emulator, on the single-threaded executor, decoding every message in Python, with a
    KEEP_LAST 200 history, fell behind by more than its depth under load and lost ~10 % of
    what the driver had published: the benchmark's fault, not the driver's.)
    """
    import subprocess

    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from legged_terrain.sources.emulator import ControllerEmulator, pattern_samples
    from legged_terrain.sources.hardware_driver import HardwareDriver

    sink = subprocess.Popen([sys.executable, '-c', DRIVER_SINK, str(ROOT)],
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    context = rclpy.Context()
    rclpy.init(context=context)
    driver = HardwareDriver(context=context, parameter_overrides=[
        Parameter('robot', value=layout.name), Parameter('port', value=port)])
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(driver)
    samples = list(pattern_samples(layout, duration_s))
    _spin_until(executor, lambda: driver._pub_states.get_subscription_count() > 0, 20)
    _spin_until(executor, lambda: False, 0.5)  # the sink's side of the match settles
    done = threading.Event()

    def stream():
        with ControllerEmulator(layout, port, rate_factor=1.0) as emulator:
            emulator.run(samples)
        done.set()

    threading.Thread(target=stream, daemon=True).start()
    _spin_until(executor, done.is_set, duration_s + 10)
    _spin_until(executor, lambda: False, 0.5)
    received, unique, in_order = (int(v) for v in sink.communicate(input='', timeout=30)[0]
                                  .split())
    print(f'driver {layout.name:4s} at {layout.rate_hz:.0f} Hz for {duration_s:.0f} s: '
          f'{len(samples)} frames sent, {driver.frames_published} published, drops '
          f'{driver.drops.counts}; received by a reliable KEEP_ALL reader in another process: '
          f'{received} ({unique} distinct stamps, {in_order} in order) '
          f'(target: every frame published and received)')
    executor.shutdown()
    driver.destroy_node()
    rclpy.shutdown(context=context)


def _percentiles(values) -> str:
    values = np.asarray(values, dtype=float)
    return (f'p50 {np.percentile(values, 50):.3f} ms, p99 {np.percentile(values, 99):.3f} ms, '
            f'max {np.max(values):.3f} ms')


SCHEDULER_PROBE = """
import sys, time
period, busy, seconds = 0.0005, 0.0003, float(sys.argv[1])
clock = time.perf_counter
start = clock()
late = []
for i in range(int(seconds / period)):
    due = start + i * period
    remaining = due - clock()
    if remaining > busy:
        time.sleep(remaining - busy)
    while clock() < due:
        pass
    late.append(clock() - due)
late.sort()
print(late[int(0.99 * len(late))] * 1e3, late[-1] * 1e3)
"""


def bench_scheduler_baseline(seconds: float) -> None:
    """What the machine allows: the replay's wait (sleep, then spin) at 2 kHz, nothing else.

    A bare Python process that only keeps a 2 kHz schedule; its lateness is the scheduler's
    (other load, a VM's stolen time), the floor under any replay figure measured meanwhile.
    """
    import subprocess

    out = subprocess.run([sys.executable, '-c', SCHEDULER_PROBE, str(seconds)],
                         capture_output=True, text=True, check=True).stdout.split()
    print(f'scheduler baseline (bare 2 kHz sleep+spin loop, no ROS, {seconds:.0f} s): '
          f"lateness p99 {float(out[0]):.3f} ms, max {float(out[1]):.3f} ms (the machine's "
          'noise floor at this moment)')


def bench_replay_timing(bag: Path, extra_params: tuple[str, ...] = (), label: str = '') -> None:
    """Replay in its own process (as deployed); subscribe here and time the arrivals.

    Replay side: each tick's publication time against its due time (the node's own figure).
    Subscriber side: receive times here, over DDS; the subscriber takes raw CDR on rclpy's
    EventsExecutor (as the project's processes do) and only records two numbers per message,
    so that it is not the bottleneck of what it measures.
    """
    import re
    import subprocess

    from geometry_msgs.msg import WrenchStamped
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.node import Node

    from legged_terrain.bag.bagio import header_stamp_ns
    from legged_terrain.ros import qos

    context = rclpy.Context()
    rclpy.init(context=context)
    sink = Node('bench_sink', context=context)
    arrivals = []
    clock = time.perf_counter
    sink.create_subscription(
        WrenchStamped, 'hade/foot_wrench',
        lambda data: arrivals.append((clock(), data)), qos.SENSOR, raw=True)
    executor = EventsExecutor(context=context)
    executor.add_node(sink)
    command = [sys.executable, '-c', 'import sys; from legged_terrain.sources.bag_replay import '
               'main; sys.exit(main())', '--ros-args', '-p', f'bag:={bag}',
               '-p', "topics:=['/hade/foot_wrench']", '-p', 'exit_when_done:=true',
               '-p', 'wait_for_graph:=false']
    for param in extra_params:
        command += ['-p', param]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                               text=True)
    output: list[str] = []
    reader = threading.Thread(target=lambda: output.extend(process.stdout), daemon=True)
    reader.start()
    _spin_until(executor, lambda: process.poll() is not None, 120)
    _spin_until(executor, lambda: False, 0.3)
    reader.join(timeout=5)
    text = ''.join(output)
    match = re.search(r'deviation from the recorded schedule (.*)', text)
    verdict = ''
    if match:
        p99 = re.search(r'p99 ([0-9.]+) ms', match.group(1))
        verdict = ' MET' if p99 and float(p99.group(1)) < 1.0 else ' NOT MET'
    print(f'replay timing{label}, one 2 kHz topic at rate 1, replay in its own process:\n'
          f'  replay side: deviation from the recorded schedule '
          f'{match.group(1) if match else "(not reported)"} (target p99 < 1 ms:{verdict})')
    if len(arrivals) > 10:
        wall = np.array([a[0] for a in arrivals])
        stamp = np.array([header_stamp_ns(a[1]) for a in arrivals], dtype=float) / 1e9
        intervals = np.abs(np.diff(wall) - np.diff(stamp)) * 1e3
        offset = wall - (stamp - stamp[0])
        lag = (offset - np.min(offset)) * 1e3
        print(f'  subscriber side (another process, DDS between): {len(arrivals)} received; '
              f'inter-message jitter vs recorded spacing {_percentiles(intervals)}; arrival '
              f'vs schedule (relative to the earliest) {_percentiles(lag)}')
    executor.shutdown()
    sink.destroy_node()
    rclpy.shutdown(context=context)


def canonical(message) -> tuple:
    """Return a message as nested tuples, floats exact (hex, NaN equal to NaN).

    Serialized bytes cannot be compared: CDR alignment padding is not initialised.
    """
    if hasattr(message, 'get_fields_and_field_types'):
        return tuple((name, canonical(getattr(message, name)))
                     for name in message.get_fields_and_field_types())
    if isinstance(message, float):
        return ('f', message.hex())
    if isinstance(message, (list, tuple)) or hasattr(message, 'tolist'):
        values = message.tolist() if hasattr(message, 'tolist') else message
        return tuple(canonical(v) for v in values)
    return message


def wait_mode_run(bag: Path, rate: float | None = 1.0, ack_window: int | None = None,
                  guard_s: float = 60.0) -> dict:
    """Replay ``bag`` in wait-for-graph mode into contact_detector and impedance_estimator.

    Every node in its own process over DDS, as deployed: the two nodes with
    ``reliable_sensors:=true`` (reliable KEEP_ALL readers), the replay with ``wait_for_graph``,
    and this process collecting ``hade/contact`` and ``hade/impedance`` (and counting
    ``joint_states`` with a reliable KEEP_ALL reader). ``rate`` None: as fast as the graph
    acknowledges (rate 100). A replay still running after ``guard_s`` is stopped (SIGINT) and
    the run reported as it stands. Returns the derived messages, the replay's log line, its exit
    status and the number of joint_states received.
    """
    import re
    import subprocess

    from legged_terrain_msgs.msg import ContactState, ImpedanceEstimate
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.node import Node
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    from legged_terrain import graph
    from legged_terrain.ros import qos

    keep_all = QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=1,
                          reliability=ReliabilityPolicy.RELIABLE)
    context = rclpy.Context()
    rclpy.init(context=context)
    sink = Node('bench_wait_sink', context=context)
    out: list = []
    states = []
    sink.create_subscription(ContactState, 'hade/contact',
                             lambda m: out.append(('contact', canonical(m))), qos.EVENTS)
    sink.create_subscription(ImpedanceEstimate, 'hade/impedance',
                             lambda m: out.append(('impedance', canonical(m))), qos.EVENTS)
    sink.create_subscription(JointState, 'joint_states', lambda data: states.append(1),
                             keep_all, raw=True)
    executor = EventsExecutor(context=context)
    executor.add_node(sink)
    params = ROOT / 'config' / 'graph.yaml'
    children = support.Children()

    def start(module: str, args: list[str]) -> subprocess.Popen:
        return children.start(
            module.rsplit('.', 1)[-1],
            [sys.executable, '-c', f'import sys; from {module} import main; sys.exit(main())',
             *args], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)

    try:
        for planned in graph.launch_plan('hade', 'none'):
            if planned.executable in ('contact_detector', 'impedance_estimator'):
                start(f'hade_impedance.nodes.{planned.executable}',
                      planned.ros_args(params) + ['-p', 'reliable_sensors:=true'])
        # The graph is up when foot_wrench has its two readers and every node its publisher.
        _spin_until(executor, lambda: sink.count_subscribers('hade/foot_wrench') >= 2
                    and sink.count_publishers('hade/contact') >= 1
                    and sink.count_publishers('hade/impedance') >= 1, 60)
        # foot_wrench: detector + estimator; joint_states: estimator + this sink.
        args = ['--ros-args', '-p', f'bag:={bag}', '-p', 'wait_for_graph:=true',
                '-p', 'exit_when_done:=true', '-p', 'wait_for_subscribers:=2',
                '-p', "topics:=['/hade/foot_wrench', '/joint_states', "
                      "'/ground_truth/terrain']",
                '-p', f'rate:={100.0 if rate is None else rate}']
        if ack_window is not None:
            args += ['-p', f'ack_window:={ack_window}']
        replay = start('legged_terrain.sources.bag_replay', args)
        _spin_until(executor, lambda: replay.poll() is not None, guard_s)
        last, since = len(out), time.monotonic()
        while time.monotonic() - since < 1.0:  # the last estimates arrive
            executor.spin_once(timeout_sec=0.01)
            if len(out) != last:
                last, since = len(out), time.monotonic()
        finished = replay.poll() is not None
        if not finished:
            replay.send_signal(2)
        log = replay.communicate(timeout=20)[0]
        if not finished:
            log += f'\nplayback finished: NOT within {guard_s:.0f} s (stopped)'
    finally:
        children.stop(timeout_s=20)
        executor.shutdown()
        sink.destroy_node()
        rclpy.shutdown(context=context)
    match = re.search(r'playback finished: .*', log)
    return {'out': out, 'log': match.group(0) if match else log[-500:],
            'status': children.processes[-1][1].returncode if children.processes else None,
            'joint_states': len(states)}


ACK_PROBE_SUB = """
import sys, threading, time
import rclpy
from rclpy.node import Node
from std_msgs.msg import String
sys.path.insert(0, sys.argv[2])
from legged_terrain.ros import qos
rclpy.init()
node = Node('ack_probe_sub')
got = []
node.create_subscription(String, 'ack_probe', lambda m: got.append(m.data), qos.SENSOR_RELIABLE)
threading.Thread(target=rclpy.spin, args=(node,), daemon=True).start()
time.sleep(float(sys.argv[1]))
print(len(got))
"""


def bench_ack_probe(messages: int = 300, every: int = 1) -> None:
    """What wait mode relies on, bare: publish, wait_for_all_acked, to another process.

    The subscriber (another process, qos.SENSOR_RELIABLE: reliable keep-all, rclpy.spin) counts
    what its callback got; the publisher (qos.REPLAY_WAIT_PUB, keep-all, as bag_replay in wait
    mode) counts what wait_for_all_acked confirmed.
    """
    import subprocess

    import rclpy
    from rclpy.duration import Duration
    from rclpy.node import Node
    from std_msgs.msg import String

    from legged_terrain.ros import qos

    listen_s = 25.0
    sub = subprocess.Popen([sys.executable, '-c', ACK_PROBE_SUB, str(listen_s), str(ROOT)],
                           stdout=subprocess.PIPE, text=True)
    context = rclpy.Context()
    rclpy.init(context=context)
    node = Node('ack_probe_pub', context=context)
    publisher = node.create_publisher(String, 'ack_probe', qos.REPLAY_WAIT_PUB)
    end = time.monotonic() + 20
    while publisher.get_subscription_count() < 1 and time.monotonic() < end:
        time.sleep(0.01)
    time.sleep(1.0)
    acked = timeouts = 0
    start = time.perf_counter()
    for index in range(messages):
        publisher.publish(String(data=str(index)))
        if index % every == every - 1 or index == messages - 1:
            if publisher.wait_for_all_acked(Duration(seconds=5.0)):
                acked = index + 1
            else:
                timeouts += 1
        if time.perf_counter() - start > 15:
            break
    elapsed = time.perf_counter() - start
    received = sub.communicate(timeout=listen_s + 20)[0].strip()
    node.destroy_node()
    rclpy.shutdown(context=context)
    print(f'ack probe (publish + wait_for_all_acked every {every}, subscriber in another '
          f'process): {acked} acknowledged in {elapsed:.1f} s ({acked / elapsed:.1f}/s), '
          f"{timeouts} time-outs; the subscriber's callback got {received}")


def bench_determinism(bag: Path, guard_s: float, ack_window: int | None = None) -> None:
    """Two wait-for-graph replays at rate 1 into separate processes; identical outputs?"""
    import re

    try:
        from legged_terrain_msgs.msg import ContactState  # noqa: F401
    except ImportError as error:
        print(f'determinism: skipped ({error})')
        return
    from legged_terrain.bag.bagio import BagReader

    with BagReader(bag) as reader:
        expected_states = reader.topics['/joint_states'].count
    runs = [wait_mode_run(bag, 1.0, ack_window=ack_window, guard_s=guard_s) for _ in range(2)]
    for index, run in enumerate(runs, 1):
        speed = re.search(r'wait mode: (.*)', run['log'])
        contacts = sum(1 for kind, _ in run['out'] if kind == 'contact')
        window = ack_window or 'default'
        print(f'wait-for-graph on {bag.name} at rate 1, ack_window {window}, nodes in '
              f'separate processes with reliable_sensors, run {index}: '
              f'{speed.group(1) if speed else run["log"].splitlines()[-1]}; '
              f'{len(run["out"])} derived ({contacts} contact, '
              f'{len(run["out"]) - contacts} impedance); joint_states received by a reliable '
              f'reader {run["joint_states"]} of {expected_states}')
    complete = all(run['joint_states'] == expected_states for run in runs)
    # Per topic: one publisher each, so their order is kept; across topics (two processes) the
    # arrival interleaving is not part of the result.
    def by_topic(run):
        return {kind: [m for k, m in run['out'] if k == kind] for kind in ('contact', 'impedance')}

    same = by_topic(runs[0]) == by_topic(runs[1]) and bool(runs[0]['out'])
    print(f'  derived topics of the two runs identical: {same}; both complete: {complete} '
          f'(target: identical)')


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n', 1)[0])
    parser.add_argument('--quick', action='store_true', help='shorter runs')
    args = parser.parse_args(argv)
    bench_decode(20_000 if args.quick else 100_000)
    bench_driver(2.0 if args.quick else 5.0)
    from legged_terrain.bag import bagio
    from legged_terrain.sources.emulator import samples_from_simulator
    from legged_terrain.sources.telemetry import HADE_LAYOUT

    with tempfile.TemporaryDirectory() as folder:
        bag = Path(folder) / 'hade_2khz'
        with bagio.BagWriter(bag) as writer:
            bagio.add_contract_topics(writer, HADE_LAYOUT.legs)
            for sample in samples_from_simulator('hade', 3.0 if args.quick else 10.0):
                bagio.write_sample(writer, sample, HADE_LAYOUT.joints, HADE_LAYOUT.legs,
                                   commanded=HADE_LAYOUT.commanded_joints)
        # Interleaved, so that the machine's varying load affects every variant alike.
        for repetition in range(2 if args.quick else 3):
            print(f'-- replay timing, repetition {repetition + 1}')
            bench_scheduler_baseline(3.0 if args.quick else 10.0)
            bench_replay_timing(bag)
            bench_replay_timing(bag, ('realtime_priority:=10',), ' (realtime_priority 10)')
            bench_replay_timing(bag, ('read_ahead_mb:=0.05',),
                                ' (streamed while playing: read_ahead_mb 0.05)')
    # What wait mode rests on, across processes: acknowledged = delivered, at what rate.
    bench_ack_probe(600, 100)
    bench_ack_probe(6000, 3000)
    bench_determinism(ROOT / 'bags' / 'hade_rigid', 120.0)
    return 0


if __name__ == '__main__':
    with perfpage.recorded('sources', 'Sources (`benchmarks/sources_benchmark.py`)'):
        sys.exit(main())
