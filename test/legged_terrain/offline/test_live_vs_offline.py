"""The same bag gives the same derived messages offline (`legged-terrain process`) and live:
bag_replay into the graph's nodes, each in its own process, over DDS, recorded by the recorder.

Live, the replay runs at a quarter of the recorded rate and the nodes subscribe reliably
(``reliable_sensors``), so that no sample is lost on this shared 2-core machine; the estimates
do not depend on the rate, since every node computes on header stamps.
"""

import os
from pathlib import Path
import subprocess
import time

import pytest
from support.processes import stop_processes

from legged_terrain import graph
from legged_terrain.bag import bagio
from legged_terrain.offline import process

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parents[3]
BAG = ROOT / 'bags' / 'hade_box'
PARAMS = ROOT / 'config' / 'graph.yaml'
COMPARED = ('/hade/contact', '/hade/impedance')


def _executable(name: str) -> str:
    from ament_index_python.packages import get_package_prefix

    return str(Path(get_package_prefix('legged_terrain')) / 'lib' / 'legged_terrain' / name)


def _fields(data: bytes, topic: str) -> dict:
    """Decode a derived message into comparable fields (NaN equal to NaN).

    Bytes are not compared: CDR alignment padding is not part of the message and differs
    between serializers.
    """
    import math

    from legged_terrain_msgs.msg import ContactState, ImpedanceEstimate
    from rclpy.serialization import deserialize_message

    from legged_terrain.ros.generic import flatten

    cls = ImpedanceEstimate if topic.endswith('impedance') else ContactState
    return {key: ('nan' if isinstance(value, float) and math.isnan(value) else value)
            for key, value in flatten(deserialize_message(data, cls)).items()}


def _derived(path: Path) -> dict[str, list[dict]]:
    out: dict[str, list[tuple[int, bytes]]] = {topic: [] for topic in COMPARED}
    with bagio.BagReader(path) as reader:
        present = [t for t in COMPARED if t in reader.topics]
        for item in reader.messages(topics=present):
            out[item.topic].append((bagio.header_stamp_ns(item.data), item.data))
    return {topic: [_fields(data, topic) for _, data in sorted(items)]
            for topic, items in out.items()}


def _wait_for_graph(context, subscribers: dict[str, int], timeout_s: float = 60.0) -> None:
    """Wait until each topic has the given number of subscribers (nodes and recorder are up)."""
    import rclpy

    node = rclpy.create_node('lt_live_probe', context=context)
    try:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if all(node.count_subscribers(topic) >= count
                   for topic, count in subscribers.items()):
                time.sleep(1.0)  # let the publishers' side of the matching settle too
                return
            time.sleep(0.1)
        counts = {topic: node.count_subscribers(topic) for topic in subscribers}
        raise AssertionError(f'the live graph did not come up: subscribers {counts}')
    finally:
        node.destroy_node()


@pytest.mark.timeout(240)
@pytest.mark.skipif(not BAG.is_dir(), reason='sample bag bags/hade_box is missing')
def test_replay_through_live_graph_equals_offline_processing(tmp_path, rclpy_context):
    offline_bag = tmp_path / 'offline'
    process(str(BAG), str(offline_bag), progress=False)
    offline = _derived(offline_bag)
    assert len(offline['/hade/contact']) >= 2
    assert len(offline['/hade/impedance']) >= 10

    live_bag = tmp_path / 'live'
    processes = []

    def start(name, args):
        processes.append((name, subprocess.Popen([_executable(name), *args],
                                                 stdout=subprocess.DEVNULL,
                                                 stderr=subprocess.PIPE, text=True,
                                                 env=dict(os.environ))))

    try:
        for planned in graph.launch_plan('hade', 'none'):
            start(planned.executable,
                  planned.ros_args(PARAMS) + ['-p', 'reliable_sensors:=true'])
        start('recorder', ['--ros-args', '-p', f'output:={live_bag}', '-p',
                           f'topics:={list(COMPARED)}'])
        _wait_for_graph(rclpy_context, {'/hade/foot_wrench': 2, '/joint_states': 1,
                                        '/hade/contact': 1, '/hade/impedance': 1})
        # The replay waits for both readers of <leg>/foot_wrench (contact detector, estimator);
        # joint_states has one, so that wait ends on its time-out, when all have matched.
        start('bag_replay', ['--ros-args', '-p', f'bag:={BAG}', '-p', 'rate:=0.25',
                             '-p', 'exit_when_done:=true', '-p', 'wait_for_subscribers:=2',
                             '-p', 'subscriber_timeout_s:=8.0'])
        processes[-1][1].wait(timeout=120)
        time.sleep(2.0)  # the last estimates reach the recorder
    finally:
        results = stop_processes([proc for _, proc in processes])
        errors = {name: (code, stderr) for (name, _), (code, _, stderr)
                  in zip(processes, results, strict=True)}
    for name, (code, stderr) in errors.items():
        assert code == 0, f'{name} exited with {code}: {stderr[-2000:]}'
    live = _derived(live_bag)
    for topic in COMPARED:
        assert len(live[topic]) == len(offline[topic]), topic
        for index, (a, b) in enumerate(zip(live[topic], offline[topic], strict=True)):
            assert a == b, f'{topic} message {index} differs:\n live    {a}\n offline {b}'
