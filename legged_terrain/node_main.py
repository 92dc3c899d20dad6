"""The one ``main()`` shape shared by every node executable (as in ros2/demos)."""

from collections.abc import Callable, Sequence
import sys

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node


def run_node(factory: Callable[[], Node], args: Sequence[str] | None = None) -> int:
    """Initialise rclpy, build the node with ``factory``, spin it and shut down cleanly.

    A node whose construction fails on invalid parameters or unusable input (``ValueError``,
    ``OSError`` and the packages' own errors derive from those) is reported on stderr and the
    process exits with status 1 instead of a traceback.

    Returns:
        The process exit status: 0 after a normal shutdown (Ctrl-C, SIGTERM, external
        shutdown), 1 when the node could not be built.
    """
    rclpy.init(args=args)
    node = None
    status = 0
    try:
        node = factory()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ValueError, OSError) as error:
        print(f'[FATAL] {error}', file=sys.stderr)
        status = 1
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return status


__all__ = ['run_node']
