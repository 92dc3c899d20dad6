"""Publish one filled sample of every custom message, latched, until interrupted.

Run as ``python -m support.publish_all_messages`` from test/ (a separate process of the DDS test).
"""

import sys

import legged_terrain_msgs.msg as msgs
import rclpy
from rclpy.executors import ExternalShutdownException

from legged_terrain.ros import qos
from support.message_samples import all_samples


def main() -> int:
    rclpy.init()
    node = rclpy.create_node('lt_test_publisher')
    publishers = []
    try:
        # Inside the try: the test may interrupt as soon as the last sample arrived, while
        # publish() still returns.
        for name, message in all_samples().items():
            publisher = node.create_publisher(getattr(msgs, name), f'lt_test/{name}',
                                              qos.LATCHED)
            publisher.publish(message)
            publishers.append(publisher)
        # The executor made before the test hears of it (it may interrupt at once): made on a
        # context already shut down by the SIGINT, it would raise RCLError.
        executor = rclpy.get_global_executor()
        print('published', flush=True)
        rclpy.spin(node, executor)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
