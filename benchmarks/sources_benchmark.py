"""Benchmark the sources and print the figures of issue #5's targets.

1. Telemetry decoding on one core: frames/s of decode + checks (+ message conversion).
2. Driver end to end: the emulator streams HADE (2 kHz) and FROG-I (500 Hz) telemetry in real
   time for a few seconds; frames published vs sent, drops.
3. Replay timing at rate 1 of a 2 kHz topic: lateness of each tick against the recorded schedule
   (replay side) and receive-time jitter against the schedule (subscriber side): p50/p99/max.
4. Wait-for-graph determinism: two replays of a sample bag into contact_detector and
   impedance_estimator; the derived topics must be identical.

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
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('ROS_DOMAIN_ID', str(200 + os.getpid() % 30))


def bench_decode(frames: int) -> None:
    from legged_terrain.conversions.telemetry import sample_to_messages
    from legged_terrain.emulator import pattern_samples
    from legged_terrain.telemetry import (
        FROG_LAYOUT,
        HADE_LAYOUT,
        SequenceTracker,
        check_layout,
        decode_frame,
        encode_frame,
    )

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
    from legged_terrain.telemetry import FROG_LAYOUT, HADE_LAYOUT

    for layout, port in ((HADE_LAYOUT, 15771), (FROG_LAYOUT, 15772)):
        _driver_run(layout, port, duration_s)


def _driver_run(layout, port: int, duration_s: float) -> None:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState

    from legged_terrain import qos
    from legged_terrain.emulator import ControllerEmulator, pattern_samples
    from legged_terrain.nodes.hardware_driver import HardwareDriver

    context = rclpy.Context()
    rclpy.init(context=context)
    driver = HardwareDriver(context=context, parameter_overrides=[
        Parameter('robot', value=layout.name), Parameter('port', value=port)])
    sink = Node('bench_sink', context=context)
    got = []
    sink.create_subscription(JointState, 'joint_states', lambda m: got.append(1),
                             qos.SENSOR_RELIABLE)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(driver)
    executor.add_node(sink)
    samples = list(pattern_samples(layout, duration_s))
    _spin_until(executor, lambda: driver._pub_states.get_subscription_count() > 0, 10)
    done = threading.Event()

    def stream():
        with ControllerEmulator(layout, port, rate_factor=1.0) as emulator:
            emulator.run(samples)
        done.set()

    threading.Thread(target=stream, daemon=True).start()
    _spin_until(executor, lambda: done.is_set() and len(got) >= len(samples),
                duration_s + 10)
    _spin_until(executor, lambda: False, 0.3)
    print(f'driver {layout.name:4s} at {layout.rate_hz:.0f} Hz for {duration_s:.0f} s: '
          f'{len(samples)} frames sent, {driver.frames_published} published, '
          f'{len(got)} joint_states received (reliable, same process), drops '
          f'{driver.drops.counts}')
    executor.shutdown()
    driver.destroy_node()
    sink.destroy_node()
    rclpy.shutdown(context=context)


def bench_replay_timing(bag: Path) -> None:
    """Replay in its own process (as deployed); subscribe here and time the arrivals."""
    import re
    import subprocess

    from geometry_msgs.msg import WrenchStamped
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    from legged_terrain import qos

    context = rclpy.Context()
    rclpy.init(context=context)
    sink = Node('bench_sink', context=context)
    arrivals = []
    sink.create_subscription(
        WrenchStamped, 'hade/foot_wrench',
        lambda m: arrivals.append((time.perf_counter(),
                                   m.header.stamp.sec * 10**9 + m.header.stamp.nanosec)),
        qos.SENSOR)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(sink)
    command = [sys.executable, '-c', 'import sys; from legged_terrain.nodes.bag_replay import '
               'main; sys.exit(main())', '--ros-args', '-p', f'bag:={bag}',
               '-p', "topics:=['/hade/foot_wrench']", '-p', 'exit_when_done:=true',
               '-p', 'wait_for_graph:=false']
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
    print(f'replay timing, one 2 kHz topic at rate 1, replay in its own process: replay-side '
          f'{match.group(1) if match else "(not reported)"} (target p99 < 1 ms)')
    if len(arrivals) > 10:
        wall = np.array([a[0] for a in arrivals])
        stamp = np.array([a[1] for a in arrivals], dtype=float) / 1e9
        intervals = np.abs(np.diff(wall) - np.diff(stamp)) * 1e3
        offset = wall - (stamp - stamp[0])
        lag = (offset - np.min(offset)) * 1e3
        print(f'  subscriber side (this process, DDS between): {len(arrivals)} received; '
              f'inter-message jitter vs recorded spacing p50 {np.percentile(intervals, 50):.3f}'
              f' ms, p99 {np.percentile(intervals, 99):.3f} ms; arrival vs schedule p99 '
              f'{np.percentile(lag, 99):.3f} ms')
    executor.shutdown()
    sink.destroy_node()
    rclpy.shutdown(context=context)


RATE_WAIT = 0.25
"""Wait mode rate of the determinism runs. contact_detector and impedance_estimator subscribe
best effort (qos.SENSOR), which wait mode cannot wait for (no acknowledgements), and here they
share one Python process with the replay and the collector on a shared 2-core machine: a
sample lost in DDS would change the outputs without any drop being counted."""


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


def _derived_run(bag: Path) -> list:
    from legged_terrain_msgs.msg import ContactState, ImpedanceEstimate
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter

    from hade_impedance.nodes.contact_detector import ContactDetectorNode
    from hade_impedance.nodes.impedance_estimator import ImpedanceEstimatorNode
    from legged_terrain import qos
    from legged_terrain.nodes.bag_replay import BagReplay

    context = rclpy.Context()
    rclpy.init(context=context)
    nodes = [ContactDetectorNode(context=context), ImpedanceEstimatorNode(context=context)]
    sink = Node('bench_sink', context=context)
    out = []
    sink.create_subscription(ContactState, 'hade/contact',
                             lambda m: out.append(('contact', canonical(m))),
                             qos.EVENTS)
    sink.create_subscription(ImpedanceEstimate, 'hade/impedance',
                             lambda m: out.append(('impedance', canonical(m))),
                             qos.EVENTS)
    executor = SingleThreadedExecutor(context=context)
    for node in nodes + [sink]:
        executor.add_node(node)
    replay = BagReplay(context=context, parameter_overrides=[
        Parameter('bag', value=str(bag)), Parameter('wait_for_graph', value=True),
        Parameter('rate', value=RATE_WAIT)])
    executor.add_node(replay)
    _spin_until(executor, replay.done.is_set, 120)
    last, since = len(out), time.monotonic()
    while time.monotonic() - since < 1.0:
        executor.spin_once(timeout_sec=0.01)
        if len(out) != last:
            last, since = len(out), time.monotonic()
    drops = [n.drops.counts for n in nodes]
    replay.stop()
    executor.shutdown()
    for node in nodes + [replay, sink]:
        node.destroy_node()
    rclpy.shutdown(context=context)
    return out, drops


def bench_determinism(bag: Path) -> None:
    try:
        first, drops1 = _derived_run(bag)
        second, drops2 = _derived_run(bag)
    except ImportError as error:
        print(f'determinism: skipped ({error})')
        return
    contacts = sum(1 for kind, _ in first if kind == 'contact')
    print(f'wait-for-graph determinism on {bag.name} at rate {RATE_WAIT}: run 1 {len(first)} '
          f'derived messages ({contacts} contact, {len(first) - contacts} impedance), '
          f'run 2 {len(second)}; '
          f'identical: {first == second}; '
          f'downstream drops {drops1} / {drops2}')


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n', 1)[0])
    parser.add_argument('--quick', action='store_true', help='shorter runs')
    args = parser.parse_args(argv)
    bench_decode(20_000 if args.quick else 100_000)
    bench_driver(2.0 if args.quick else 5.0)
    from legged_terrain import bagio
    from legged_terrain.emulator import samples_from_simulator
    from legged_terrain.telemetry import HADE_LAYOUT

    with tempfile.TemporaryDirectory() as folder:
        bag = Path(folder) / 'hade_2khz'
        with bagio.BagWriter(bag) as writer:
            bagio.add_contract_topics(writer, HADE_LAYOUT.legs)
            for sample in samples_from_simulator('hade', 3.0 if args.quick else 10.0):
                bagio.write_sample(writer, sample, HADE_LAYOUT.joints, HADE_LAYOUT.legs,
                                   commanded=HADE_LAYOUT.commanded_joints)
        bench_replay_timing(bag)
    bench_determinism(ROOT / 'bags' / 'hade_rigid')
    return 0


if __name__ == '__main__':
    sys.exit(main())
