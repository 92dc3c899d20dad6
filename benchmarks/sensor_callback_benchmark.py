"""CPU per sensor message of a raw subscription: one executor round each, or taken in bursts.

A subscriber process (real rclpy, real DDS, a domain of its own) takes ``--count``
WrenchStamped messages that this process publishes in bursts of 200 every 0.1 s (2 kHz), once
with a plain raw subscription (``node.create_subscription(..., raw=True)``: one executor round
per message) and once with ``legged_terrain.ros.subscriptions.create_sensor_subscription``
(each callback also takes the messages queued behind its own). It prints the subscriber's CPU
time per message for both (``time.process_time`` from its first message to its last).

Run: ``source env.sh && python benchmarks/sensor_callback_benchmark.py [--count 20000]``
(about 30 s). Prints the figures; exits 0 whatever they are (nothing is asserted).
"""

import argparse
import os
from pathlib import Path
import subprocess
import sys
import time

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from legged_terrain.ros.domain import claim_domain_id  # noqa: E402


def subscribe(mode: str, count: int) -> int:
    """Take ``count`` messages with a ``mode`` ('plain' or 'burst') subscription; print CPU."""
    from geometry_msgs.msg import WrenchStamped
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from legged_terrain.ros import qos
    from legged_terrain.ros.subscriptions import create_sensor_subscription

    rclpy.init()
    node = rclpy.create_node('sensor_callback_subscriber')
    taken = [0]
    first: list[float] = []

    def handler(data: bytes) -> None:
        if not first:
            first.append(time.process_time())
        taken[0] += 1

    if mode == 'plain':
        node.create_subscription(WrenchStamped, 'w', handler, qos.SENSOR_RELIABLE, raw=True)
    else:
        create_sensor_subscription(node, WrenchStamped, 'w', handler, qos.SENSOR_RELIABLE)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    deadline = time.monotonic() + 120.0
    while taken[0] < count and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.5)
    used = time.process_time() - first[0] if first else float('nan')
    print(f'{1e6 * used / max(1, taken[0] - 1):.1f} {taken[0]}')
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def publish_to(mode: str, count: int) -> tuple[float, int]:
    """Start a ``mode`` subscriber, publish ``count`` messages; return (us per message, taken)."""
    from geometry_msgs.msg import WrenchStamped
    import rclpy

    from legged_terrain.ros import qos

    child = subprocess.Popen([sys.executable, __file__, '--subscriber', mode,
                              '--count', str(count)], stdout=subprocess.PIPE, text=True)
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('sensor_callback_publisher', context=context)
    publisher = node.create_publisher(WrenchStamped, 'w', qos.REPLAY_WAIT_PUB)
    try:
        deadline = time.monotonic() + 30.0
        while publisher.get_subscription_count() == 0 and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(0.5)
        message = WrenchStamped()
        for i in range(count):
            message.header.stamp.nanosec = (i * 500_000) % 1_000_000_000
            message.wrench.force.z = float(i)
            publisher.publish(message)
            if i % 200 == 199:
                time.sleep(0.1)
        out, _ = child.communicate(timeout=150)
    finally:
        if child.poll() is None:
            child.kill()
            child.communicate()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    us, taken = out.split()
    return float(us), int(taken)


def main(argv=None) -> int:
    """Measure both subscriptions; print CPU per message."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n', 1)[0])
    parser.add_argument('--count', type=int, default=20000, help='messages per run')
    parser.add_argument('--subscriber', choices=('plain', 'burst'), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if not 100 <= args.count <= 1_000_000:
        parser.error('--count must be in 100..1000000')
    if args.subscriber:
        return subscribe(args.subscriber, args.count)
    claim_domain_id()
    print(f'raw WrenchStamped subscription, {args.count} messages in bursts of 200 per 0.1 s, '
          f'{os.cpu_count()} cores, ROS domain {os.environ["ROS_DOMAIN_ID"]}')
    for mode, what in (('plain', 'one executor round per message'),
                       ('burst', 'create_sensor_subscription, queued messages taken in bursts')):
        us, taken = publish_to(mode, args.count)
        print(f'  {what}: {us:.1f} us of subscriber CPU per message ({taken} taken)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
