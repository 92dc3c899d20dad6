"""Every custom message crosses between two processes over Fast DDS, field for field."""

import os
from pathlib import Path
import signal
import subprocess
import sys
import time

import pytest

pytestmark = pytest.mark.ros

TEST_DIR = Path(__file__).resolve().parent


def test_every_custom_message_crosses_between_processes(rclpy_context):
    import legged_terrain_msgs.msg as msgs
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from support.message_samples import MESSAGE_TYPES, all_samples

    from legged_terrain.ros import qos

    env = dict(os.environ, PYTHONPATH=f'{TEST_DIR}{os.pathsep}{os.environ.get("PYTHONPATH", "")}')
    publisher = subprocess.Popen(
        [sys.executable, '-m', 'support.publish_all_messages'], cwd=TEST_DIR, env=env,
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    node = rclpy.create_node('lt_test_subscriber', context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    received = {}
    for name in MESSAGE_TYPES:
        node.create_subscription(getattr(msgs, name), f'lt_test/{name}',
                                 lambda message, name=name: received.setdefault(name, message),
                                 qos.LATCHED)
    try:
        deadline = time.monotonic() + 60.0
        while len(received) < len(MESSAGE_TYPES) and time.monotonic() < deadline:
            assert publisher.poll() is None, publisher.communicate()[1]
            executor.spin_once(timeout_sec=0.1)
    finally:
        publisher.send_signal(signal.SIGINT)
        try:
            _, stderr = publisher.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            publisher.kill()
            _, stderr = publisher.communicate()
        executor.shutdown()
        node.destroy_node()
    missing = set(MESSAGE_TYPES) - set(received)
    assert not missing, f'not received: {sorted(missing)}'
    expected = all_samples()
    for name in MESSAGE_TYPES:
        assert received[name] == expected[name], name
    assert publisher.returncode == 0, stderr


def test_samples_fill_every_field():
    """The samples differ from default messages in every field, so equality is a real check."""
    import legged_terrain_msgs.msg as msgs
    from support.message_samples import all_samples

    for name, message in all_samples().items():
        default = getattr(msgs, name)()
        for field in message.get_fields_and_field_types():
            assert getattr(message, field) != getattr(default, field), f'{name}.{field}'
