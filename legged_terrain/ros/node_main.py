"""The one ``main()`` shape shared by every node executable, as in ros2/demos (Jazzy).

``rclpy.init``, build the node (or the nodes of a whole graph), spin one
``SingleThreadedExecutor``, and on Ctrl-C, SIGTERM or an external shutdown destroy the nodes and
``rclpy.try_shutdown()``.

Ctrl-C and SIGTERM stop the nodes gracefully: rclpy's own handlers would shut the context down
at once, and a node could then publish nothing more. Here the signal queues a stop task on the
executor (it runs between two callbacks, as rclpy's shutdown does): each node's
``finish_data(reason)``, when it has one, publishes what it has under way (the impedance
estimator: the open contact, TRUNCATED with the reason), its reliable publishers are given up
to ``STOP_ACK_TIMEOUT_S`` to have those messages acknowledged, then the context shuts down. A
second signal stops at once.

A node that decides itself to end (the bag replay at the end of its bag) calls
``end_spin(node)``, from a callback or from any other thread: the executor then shuts the
context down between two callbacks and ``run_node`` returns 0.

The teardown at the end (the nodes destroyed, the context shut down) is bounded by
``TEARDOWN_TIMEOUT_S``: Fast DDS can busy-wait for ever while it destroys a participant whose
discovery callback is still running (eProsima/Fast-DDS issue 6513). By then the nodes have
published all they had (after a signal, with their reliable messages acknowledged); a teardown
that does not finish in time is abandoned with one line on stderr and the process exits with its
status at once.
"""

from collections.abc import Callable, Sequence
import os
import signal
import sys
import threading
import time

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

STOP_ACK_TIMEOUT_S = 2.0
"""Longest wait, at a Ctrl-C or SIGTERM, for the nodes' last messages to be acknowledged, s."""

SIGNAL_POLL_S = 0.2
"""Period of the steady timer that returns the executor to the interpreter, s: how late, at
most, a Ctrl-C or SIGTERM is seen by a node that nothing else wakes (its handler runs only
then)."""

TEARDOWN_TIMEOUT_S = 10.0
"""Longest wait for the nodes' destruction and the context's shutdown at exit, s (module
docstring); a clean teardown takes tens of milliseconds."""

START_ERRORS = (ValueError, OSError, ArithmeticError, ParameterException)
"""What building a node raises on bad parameters or unusable input: reported in one line.

rclpy's own (``ParameterException``: ``-p rate:=nan`` outside a declared range, ``-p
loop:=abc`` for a bool) and an ``OverflowError`` of a value too large to convert derive from
none of ValueError and OSError."""


def start_error_text(error: BaseException) -> str:
    """Return the one line ``[FATAL] ...`` reported for a :data:`START_ERRORS` error."""
    text = ' '.join(str(error).split()) or type(error).__name__
    if isinstance(error, ParameterException):
        text = f'invalid parameter: {text}'
    elif isinstance(error, ArithmeticError):
        text = f'invalid parameter value ({type(error).__name__}): {text}'
    return f'[FATAL] {text}'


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


def params_files(args: Sequence[str]) -> list[str]:
    """Return the ``--params-file`` paths among the ROS arguments of a command line.

    ROS arguments follow ``--ros-args`` up to ``--`` or the next ``--ros-args``, as rcl reads
    them.
    """
    files: list[str] = []
    inside = False
    items = list(args)
    for index, item in enumerate(items):
        if item == '--ros-args':
            inside = True
        elif item == '--':
            inside = False
        elif inside and item == '--params-file' and index + 1 < len(items):
            files.append(items[index + 1])
    return files


def check_params_file(path: str | os.PathLike[str]) -> None:
    """Raise ValueError, in one line, unless ``path`` is a ROS 2 parameters YAML file.

    rcl refuses a file that is not YAML with a traceback, and silently ignores a YAML
    document that is not a parameters mapping (``node_name: {ros__parameters: {...}}``, node
    names optionally nested under namespaces or ``/**``): both are refused here, and a file
    that cannot be read, before ``rclpy.init``.
    """
    import yaml

    name = os.fspath(path)
    if os.path.isdir(name):
        raise ValueError(f'parameters file {name} is a directory, expected a YAML file')
    try:
        with open(name, encoding='utf-8') as stream:
            # The C loader when PyYAML has it: graph.yaml in 1 ms rather than 20.
            document = yaml.load(stream, Loader=getattr(yaml, 'CSafeLoader', yaml.SafeLoader))
    except OSError as error:
        raise ValueError(f'cannot read parameters file {name}: {error.strerror}') from None
    except (UnicodeDecodeError, yaml.YAMLError) as error:
        where = getattr(error, 'problem_mark', None)
        line = f' (line {where.line + 1})' if where is not None else ''
        raise ValueError(f'parameters file {name} is not YAML{line}: '
                         f'{" ".join(str(getattr(error, "problem", None) or error).split())}'
                         ) from None
    problem = _params_problem(document, depth=0)
    if problem:
        raise ValueError(f'parameters file {name} is not a ROS parameters file: {problem} '
                         "(expected 'node_name: {ros__parameters: {name: value}}')")


def _params_problem(document: object, depth: int) -> str:
    """Return why a YAML document is not a ROS parameters mapping, or ''."""
    if not isinstance(document, dict) or not document:
        what = 'empty' if document is None or document == {} else type(document).__name__
        return f'the {"document" if depth == 0 else "section"} is {what}, not a mapping'
    for key, value in document.items():
        if not isinstance(key, str):
            return f'key {key!r} is not a node name'
        if key == 'ros__parameters':
            if not isinstance(value, dict):
                return 'ros__parameters is not a mapping'
        elif depth >= 8:
            return 'no ros__parameters section'
        else:
            problem = _params_problem(value, depth + 1)
            if problem:
                return f'{key}: {problem}'
    return ''


def run_node(factory: Callable[[], Node | Sequence[Node]],
             args: Sequence[str] | None = None, *,
             teardown_timeout_s: float = TEARDOWN_TIMEOUT_S) -> int:
    """Initialise rclpy, build the node (or nodes) with ``factory``, spin and shut down cleanly.

    ``factory`` returns one node, or several that then share the one executor (a whole graph in
    one process, as ``terrain_graph``). A node whose construction fails on invalid parameters or
    unusable input (:data:`START_ERRORS`: the packages' own errors derive from ValueError or
    OSError; rclpy's parameter errors) is reported in one line on stderr and the process exits
    with status 1, not a traceback; so is a ``--params-file`` that is not a ROS parameters YAML
    file (checked before ``rclpy.init``, which would raise on a file that is not YAML and ignore
    one that is not parameters).

    The teardown is bounded by ``teardown_timeout_s`` (module docstring): past it, or at a
    Ctrl-C during it, the process exits at once with its status (``os._exit``), the teardown
    abandoned.

    Returns:
        The process exit status: 0 after a normal end (Ctrl-C, SIGTERM, external shutdown,
        ``end_spin``), 1 when the node could not be built.
    """
    try:
        for path in params_files(args if args is not None else sys.argv):
            check_params_file(path)
    except ValueError as error:
        print(f'[FATAL] {error}', file=sys.stderr)
        return 1
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    nodes: list[Node] = []
    status = 0
    executor = SingleThreadedExecutor()
    signals: list[int] = []

    def on_signal(signum: int, _frame: object) -> None:
        if signals:
            raise KeyboardInterrupt     # a second signal: stop now
        signals.append(signum)
        # Queued from another thread: this handler runs in the main thread, which may hold the
        # executor's (non-reentrant) task lock at that moment; create_task here could deadlock.
        threading.Thread(target=executor.create_task, daemon=True, args=(
            lambda: stop_nodes(nodes, signal.Signals(signum).name),)).start()

    previous = {signum: signal.signal(signum, on_signal)
                for signum in (signal.SIGINT, signal.SIGTERM)}
    try:
        built = factory()
        nodes = [built] if isinstance(built, Node) else list(built)
        for node in nodes:
            executor.add_node(node)
        # The executor waits inside rcl_wait for as long as nothing arrives, and a Python signal
        # handler runs only when the main thread is back in the interpreter: a node without
        # timers, or whose inputs stopped, would never see its Ctrl-C. A steady-clock timer
        # (ROS time may stand still under use_sim_time) wakes it; a timeout on every wait
        # would cost a 2 kHz node a fifth more CPU.
        if nodes:
            nodes[0].create_timer(SIGNAL_POLL_S, _wake,
                                  clock=Clock(clock_type=ClockType.STEADY_TIME))
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except START_ERRORS as error:
        print(start_error_text(error), file=sys.stderr)
        status = 1
    except RuntimeError:
        # rclpy's errors (RCLError) after Ctrl-C or SIGTERM shut the context down while the
        # node was still being built are a normal end; any other one is a bug: raise it.
        if rclpy.ok():
            raise
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        teardown(nodes, teardown_timeout_s, status)
    return status


def teardown(nodes: Sequence[Node], timeout_s: float, status: int) -> None:
    """Destroy ``nodes`` and shut rclpy down, waiting at most ``timeout_s`` for it.

    The work runs in a helper thread; an error it raises is raised here. When it does not end
    in time, or a Ctrl-C interrupts the wait, one line goes to stderr and the process exits
    with ``status`` at once, without running the rest of the teardown or the interpreter's.
    """
    done = threading.Event()
    errors: list[BaseException] = []

    def work() -> None:
        try:
            for node in reversed(nodes):
                node.destroy_node()
            rclpy.try_shutdown()
        except BaseException as error:  # noqa: BLE001 - raised again in the caller's thread
            errors.append(error)
        finally:
            done.set()

    threading.Thread(target=work, name='teardown', daemon=True).start()
    try:
        finished = done.wait(timeout_s)
        why = f'did not finish within {timeout_s:g} s'
    except KeyboardInterrupt:
        finished, why = False, 'was interrupted'
    if not finished:
        print(f'[WARN] the ROS teardown (nodes, DDS participant) {why}; exiting without it',
              file=sys.stderr, flush=True)
        sys.stdout.flush()
        os._exit(status)
    if errors:
        raise errors[0]


def _wake() -> None:
    """Do nothing: the timer only returns the executor to the interpreter (run_node)."""


def stop_nodes(nodes: Sequence[Node], why: str) -> None:
    """Stop ``nodes`` gracefully (module docstring), then shut their context down.

    Each node's ``finish_data(reason)`` runs, the reason naming ``why`` ('SIGINT'); the
    reliable publishers then have up to ``STOP_ACK_TIMEOUT_S`` in all for their messages to be
    acknowledged.
    """
    try:
        for node in nodes:
            finish = getattr(node, 'finish_data', None)
            if finish is None:
                continue
            for note in finish(f'the node was stopped ({why}) before lift-off'):
                node.get_logger().info(note)
        deadline = time.monotonic() + STOP_ACK_TIMEOUT_S
        for node in nodes:
            for publisher in node.publishers:
                if publisher.qos_profile.reliability != ReliabilityPolicy.RELIABLE:
                    continue
                left = deadline - time.monotonic()
                if left <= 0.0:
                    break
                publisher.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))
    finally:
        for node in nodes:
            node.context.try_shutdown()


__all__ = ['START_ERRORS', 'STOP_ACK_TIMEOUT_S', 'TEARDOWN_TIMEOUT_S', 'check_params_file',
           'end_spin', 'params_files', 'run_node', 'start_error_text', 'stop_nodes', 'teardown']
