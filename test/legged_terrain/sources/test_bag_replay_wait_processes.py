"""bag_replay's wait-for-graph mode across processes, over real DDS: lossless and repeatable.

The replay and contact_detector (``reliable_sensors:=true``) each run in their own process; this
process is a reliable KEEP_ALL reader of the replayed foot_wrench (every message must arrive)
and collects the detector's contact events. Two runs must give the same events, and neither
may time out waiting for acknowledgements. Small bag (400 ticks around a touchdown), so that
the test stays short at the mode's cross-process speed (see docs/source_contract.md).
"""

import math
from pathlib import Path
import subprocess
import sys

import pytest
from support.processes import stop_processes

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parents[3]
PARAMS = ROOT / 'config' / 'graph.yaml'


def _node_command(module: str, args: list[str]) -> list[str]:
    return [sys.executable, '-c', f'import sys; from {module} import main; sys.exit(main())',
            *args]


def _fields(message) -> dict:
    """A message as comparable fields (NaN equal to NaN)."""
    from legged_terrain.ros.generic import flatten

    return {key: ('nan' if isinstance(value, float) and math.isnan(value) else value)
            for key, value in flatten(message).items()}


def _touchdown_bag(path: Path, write_contract_bag) -> tuple[Path, int]:
    from legged_terrain.sources.emulator import samples_from_simulator
    from legged_terrain.sources.telemetry import HADE_LAYOUT

    samples = list(samples_from_simulator('hade', 3.0))
    touchdown = next(i for i, s in enumerate(samples) if s.force[0, 2] > 5.0)
    window = samples[max(0, touchdown - 200):touchdown + 200]
    return write_contract_bag(path, HADE_LAYOUT, window), len(window)


def _run(bag: Path, context, spin_until) -> dict:
    from geometry_msgs.msg import WrenchStamped
    from legged_terrain_msgs.msg import ContactState
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

    from legged_terrain import graph
    from legged_terrain.ros import qos

    sink = Node('wait_mode_sink', context=context)
    contacts, wrenches = [], []
    sink.create_subscription(
        ContactState, 'hade/contact',
        lambda m: contacts.append(_fields(m)), qos.EVENTS)
    sink.create_subscription(
        WrenchStamped, 'hade/foot_wrench', lambda data: wrenches.append(data),
        QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=1,
                   reliability=ReliabilityPolicy.RELIABLE), raw=True)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(sink)
    processes = []
    try:
        planned = next(p for p in graph.launch_plan('hade', 'none')
                       if p.executable == 'contact_detector')
        processes.append(subprocess.Popen(
            _node_command('hade_impedance.nodes.contact_detector',
                          planned.ros_args(PARAMS) + ['-p', 'reliable_sensors:=true']),
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True))
        assert spin_until(executor, lambda: sink.count_subscribers('hade/foot_wrench') >= 2
                          and sink.count_publishers('hade/contact') >= 1, guard_s=60)
        replay = subprocess.Popen(_node_command('legged_terrain.sources.bag_replay', [
            '--ros-args', '-p', f'bag:={bag}', '-p', 'wait_for_graph:=true',
            # More in flight than a keep-last history of 200 holds: only keep-all writers and
            # readers (qos.REPLAY_WAIT_PUB, qos.SENSOR_RELIABLE) deliver every message.
            '-p', 'ack_window:=300', '-p', 'exit_when_done:=true',
            '-p', "topics:=['/hade/foot_wrench']", '-p', 'wait_for_subscribers:=2',
            '-p', 'subscriber_timeout_s:=30.0']),
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        processes.append(replay)
        assert spin_until(executor, lambda: replay.poll() is not None, guard_s=120)
        spin_until(executor, lambda: False, guard_s=1.5)  # the last events arrive
        log = replay.communicate(timeout=10)[0]
    finally:
        stop_processes(processes, timeout_s=20)
        executor.shutdown()
        sink.destroy_node()
    return {'contacts': contacts, 'wrenches': len(wrenches), 'log': log,
            'status': processes[-1].returncode}


@pytest.mark.timeout(400)
def test_two_wait_mode_runs_across_processes_are_identical_and_lossless(
        tmp_path, rclpy_context, spin_until, write_contract_bag):
    bag, ticks = _touchdown_bag(tmp_path / 'touchdown', write_contract_bag)
    runs = [_run(bag, rclpy_context, spin_until) for _ in range(2)]
    for run in runs:
        assert run['status'] == 0, run['log'][-2000:]
        assert f'wait mode: {ticks} ticks' in run['log'], run['log'][-2000:]
        assert ', 0 ack timeouts' in run['log'], run['log'][-2000:]
        assert run['wrenches'] == ticks  # a reliable reader elsewhere got every message
    assert runs[0]['contacts'] == runs[1]['contacts']
