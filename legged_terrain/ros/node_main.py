"""The one ``main()`` shape shared by every node executable, as in ros2/demos (Jazzy).

``rclpy.init``, build the node (or the nodes of a whole graph), spin one
``SingleThreadedExecutor``, and on Ctrl-C, SIGTERM or an external shutdown destroy the nodes and
``rclpy.try_shutdown()``. rclpy's own signal handlers are used.

A node that decides itself to end (the bag replay at the end of its bag) calls
``end_spin(node)``, from a callback or from any other thread: the executor then shuts the
context down between two callbacks and ``run_node`` returns 0.
"""

from collections.abc import Callable, Sequence
import sys

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node


def end_spin(node: Node) -> None:
    """End the spin of ``node``'s executor cleanly; callable from any thread.

    The shutdown of the context runs as a task of the executor (``Executor.create_task`` is
    thread-safe and wakes the executor), so no callback is running when the context goes down.
    A node not yet added to an executor shuts its context down at once.
    """
    executor = node.executor
    if executor is None:
        node.context.try_shutdown()
    else:
        executor.create_task(node.context.try_shutdown)


def run_node(factory: Callable[[], Node | Sequence[Node]],
             args: Sequence[str] | None = None) -> int:
    """Initialise rclpy, build the node (or nodes) with ``factory``, spin and shut down cleanly.

    ``factory`` returns one node, or several that then share the one executor (a whole graph in
    one process, as ``terrain_graph``). A node whose construction fails on invalid parameters or
    unusable input (``ValueError``, ``OSError`` and the packages' own errors derive from those)
    is reported in one line on stderr and the process exits with status 1, not a traceback.

    Returns:
        The process exit status: 0 after a normal end (Ctrl-C, SIGTERM, external shutdown,
        ``end_spin``), 1 when the node could not be built.
    """
    rclpy.init(args=args)
    nodes: list[Node] = []
    status = 0
    executor = SingleThreadedExecutor()
    try:
        built = factory()
        nodes = [built] if isinstance(built, Node) else list(built)
        for node in nodes:
            executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ValueError, OSError) as error:
        print(f'[FATAL] {error}', file=sys.stderr)
        status = 1
    except RuntimeError:
        # rclpy's errors (RCLError) after Ctrl-C or SIGTERM shut the context down while the
        # node was still being built are a normal end; any other one is a bug: raise it.
        if rclpy.ok():
            raise
    finally:
        for node in reversed(nodes):
            node.destroy_node()
        rclpy.try_shutdown()
    return status


__all__ = ['end_spin', 'run_node']
