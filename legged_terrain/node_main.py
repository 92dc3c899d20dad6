"""The one ``main()`` shape shared by every node executable (as in ros2/demos).

Signals: rclpy's own SIGINT handler shuts the context down from its signal thread, which can
race with an executor taking a message at 2 kHz and end the process with a RuntimeError from
``take`` instead of a clean exit; so can a Python handler that raises, since the exception may
surface inside rclpy's C++ take. ``init`` therefore initialises rclpy without its signal
handlers and installs Python ones that only record the request; ``spin`` runs the executor in
short slices and returns within ``SPIN_SLICE_S`` of SIGINT or SIGTERM, and the caller shuts
down cleanly.
"""

from collections.abc import Callable, Sequence
import signal
import sys
import threading

import rclpy
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

SPIN_SLICE_S = 0.1

_shutdown_requested = threading.Event()


def _request_shutdown(signum, frame) -> None:
    _shutdown_requested.set()


def request_shutdown() -> None:
    """Ask ``spin`` to return, as SIGINT does (for a node that decides itself to end)."""
    _shutdown_requested.set()


def shutdown_requested() -> bool:
    """Return whether SIGINT or SIGTERM arrived since ``init``."""
    return _shutdown_requested.is_set()


def init(args: Sequence[str] | None = None) -> None:
    """Initialise rclpy for a process of ours: SIGINT and SIGTERM request a clean shutdown."""
    _shutdown_requested.clear()
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    signal.signal(signal.SIGINT, _request_shutdown)
    signal.signal(signal.SIGTERM, _request_shutdown)


def spin(executor: Executor) -> None:
    """Spin ``executor`` until the context shuts down or a shutdown signal arrives."""
    while executor.context.ok() and not _shutdown_requested.is_set():
        executor.spin_once(timeout_sec=SPIN_SLICE_S)


EXECUTOR_ENV = 'LEGGED_TERRAIN_EXECUTOR'
"""Environment variable choosing the executor of our processes: 'events' (default,
rclpy.experimental.EventsExecutor: a C++ event queue with about twice the callback throughput of
the single-threaded executor, which the 2 kHz streams and the 5 ms classification latency need
on a 2-core computer; experimental in Jazzy) or 'single' (rclpy's SingleThreadedExecutor, the
fallback should the events executor misbehave)."""


def make_executor() -> Executor:
    """Return the executor chosen by LEGGED_TERRAIN_EXECUTOR (see EXECUTOR_ENV)."""
    import os

    choice = os.environ.get(EXECUTOR_ENV, 'events').strip().lower() or 'events'
    if choice == 'single':
        return SingleThreadedExecutor()
    if choice == 'events':
        from rclpy.experimental import EventsExecutor

        return EventsExecutor()
    raise ValueError(f"{EXECUTOR_ENV} must be 'single' or 'events', got {choice!r}")


def run_node(factory: Callable[[], Node | Sequence[Node]],
             args: Sequence[str] | None = None) -> int:
    """Initialise rclpy, build the node (or nodes) with ``factory``, spin and shut down cleanly.

    ``factory`` returns one node, or several that then share the one executor (a whole graph in
    one process, as ``terrain_graph``). A node whose construction fails on invalid parameters or
    unusable input (``ValueError``, ``OSError`` and the packages' own errors derive from those)
    is reported on stderr and the process exits with status 1 instead of a traceback.

    Returns:
        The process exit status: 0 after a normal shutdown (Ctrl-C, SIGTERM, external
        shutdown), 1 when the node could not be built.
    """
    init(args)
    nodes: list[Node] = []
    status = 0
    try:
        executor = make_executor()
    except ValueError as error:
        print(f'[FATAL] {error}', file=sys.stderr)
        rclpy.try_shutdown()
        return 1
    try:
        built = factory()
        nodes = [built] if isinstance(built, Node) else list(built)
        for node in nodes:
            executor.add_node(node)
        spin(executor)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ValueError, OSError) as error:
        print(f'[FATAL] {error}', file=sys.stderr)
        status = 1
    finally:
        executor.shutdown()
        for node in reversed(nodes):
            node.destroy_node()
        rclpy.try_shutdown()
    return status


__all__ = ['EXECUTOR_ENV', 'SPIN_SLICE_S', 'init', 'make_executor', 'request_shutdown',
           'run_node', 'shutdown_requested', 'spin']
