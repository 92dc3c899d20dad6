"""The one ``main()`` shape shared by every node executable (as in ros2/demos).

Signals: rclpy's own SIGINT handler shuts the context down from its signal thread, which can
race with an executor taking a message at 2 kHz and end the process with a RuntimeError from
``take`` instead of a clean exit. ``run_node`` therefore initialises rclpy without its signal
handlers and installs Python ones that raise ``KeyboardInterrupt`` in the main thread; the
executor is spun in short slices so that the interrupt is seen within ``SPIN_SLICE_S`` even
when no callback is due.
"""

from collections.abc import Callable, Sequence
import signal
import sys

import rclpy
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

SPIN_SLICE_S = 0.1


def _raise_keyboard_interrupt(signum, frame) -> None:
    raise KeyboardInterrupt


def init(args: Sequence[str] | None = None) -> None:
    """Initialise rclpy for a process of ours: SIGINT and SIGTERM raise KeyboardInterrupt."""
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    signal.signal(signal.SIGINT, _raise_keyboard_interrupt)
    signal.signal(signal.SIGTERM, _raise_keyboard_interrupt)


def spin(executor: Executor) -> None:
    """Spin ``executor`` until the context shuts down, in slices short enough for signals."""
    while executor.context.ok():
        executor.spin_once(timeout_sec=SPIN_SLICE_S)


def run_node(factory: Callable[[], Node], args: Sequence[str] | None = None) -> int:
    """Initialise rclpy, build the node with ``factory``, spin it and shut down cleanly.

    A node whose construction fails on invalid parameters or unusable input (``ValueError``,
    ``OSError`` and the packages' own errors derive from those) is reported on stderr and the
    process exits with status 1 instead of a traceback.

    Returns:
        The process exit status: 0 after a normal shutdown (Ctrl-C, SIGTERM, external
        shutdown), 1 when the node could not be built.
    """
    init(args)
    node = None
    status = 0
    executor = SingleThreadedExecutor()
    try:
        node = factory()
        executor.add_node(node)
        spin(executor)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ValueError, OSError) as error:
        print(f'[FATAL] {error}', file=sys.stderr)
        status = 1
    finally:
        executor.shutdown()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return status


__all__ = ['SPIN_SLICE_S', 'init', 'run_node', 'spin']
