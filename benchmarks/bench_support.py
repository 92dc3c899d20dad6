"""Shared parts of the live-graph and memory benchmarks (not a benchmark itself).

- :func:`build_stream`: the source contract's messages of one robot, tick by tick, as CDR bytes
  (from the robot's simulator core, or from a bag).
- :func:`offline_reference`: the graph's real nodes on the in-process bus over a stream: every
  derived message with the source message whose delivery caused it, and each node's drops.
- :class:`Children`: child processes that are always stopped (SIGINT, then SIGKILL), even on
  Ctrl-C or an error, and die with this process (PR_SET_PDEATHSIG).
- :func:`rss_kb`, :func:`cpu_s`: a process's resident memory and CPU time from /proc.
"""

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
import os
from pathlib import Path
import signal
import subprocess
import sys
import tempfile
import time

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

# ------------------------------------------------------------------------------ the stream

SOURCE_ORDER = ('joint_commands', 'joint_states')
"""Publication order within a tick: these first, then the foot wrenches in leg order."""


@dataclass
class Stream:
    """Source messages of one robot, grouped by tick (one bag timestamp).

    Attributes:
        robot: 'hade' or 'frog'.
        rate_hz: nominal tick rate.
        topics: fully qualified topic names, in publication order within a tick.
        types: the ROS type name of each topic ('sensor_msgs/msg/JointState', ...).
        stamps_ns: the message time of each tick.
        data: per tick, the CDR bytes per topic index (None when absent in that tick).
    """

    robot: str
    rate_hz: float
    topics: list[str]
    types: list[str]
    stamps_ns: list[int] = field(default_factory=list)
    data: list[list[bytes | None]] = field(default_factory=list)

    @property
    def duration_s(self) -> float:
        """Message time from the first to the last tick plus one period."""
        return (self.stamps_ns[-1] - self.stamps_ns[0]) / 1e9 + 1.0 / self.rate_hz

    def messages(self) -> int:
        """Return the number of messages in the stream."""
        return sum(1 for tick in self.data for d in tick if d is not None)

    def classes(self) -> list[type]:
        """Return the rclpy message class of each topic."""
        import importlib

        classes = []
        for name in self.types:
            package, kind, message = name.split('/')
            classes.append(getattr(importlib.import_module(f'{package}.{kind}'), message))
        return classes


def _topic_rank(topic: str, legs: Sequence[str]) -> tuple[int, int]:
    name = topic.strip('/')
    if name in SOURCE_ORDER:
        return (0, SOURCE_ORDER.index(name))
    leg = name.split('/')[0]
    return (1, legs.index(leg) if leg in legs else len(legs))


def build_stream(robot: str, seconds: float = 0.0, bag: str | None = None,
                 seed: int = 0, switches: Sequence[tuple[float, str]] = ()) -> Stream:
    """Return the source stream of ``robot``: ``seconds`` of its simulator core, or ``bag``.

    ``switches`` (FROG-I): (time s, substrate) pairs the simulated robot walks onto.

    The simulator's samples go through ``legged_terrain.bag.bagio.write_sample`` (the contract's
    messages, as the sample bags were recorded) into a temporary bag that is read back; a bag
    contributes its joint_states, joint_commands and <leg>/foot_wrench topics.
    """
    from legged_terrain.bag import bagio
    from legged_terrain.sources.telemetry import layout_for

    layout = layout_for(robot)
    legs = list(layout.legs)
    with tempfile.TemporaryDirectory() as folder:
        if bag is None:
            from legged_terrain.sources.emulator import samples_from_simulator

            bag = str(Path(folder) / f'{robot}_stream')
            with bagio.BagWriter(bag) as writer:
                bagio.add_contract_topics(writer, legs)
                for sample in samples_from_simulator(robot, seconds, seed=seed,
                                                     switches=switches):
                    bagio.write_sample(writer, sample, layout.joints, legs,
                                       commanded=layout.commanded_joints)
        with bagio.BagReader(bag) as reader:
            wanted = {name: topic.msgtype for name, topic in reader.topics.items()
                      if name.strip('/') in SOURCE_ORDER or name.endswith('/foot_wrench')}
            topics = sorted(wanted, key=lambda t: _topic_rank(t, legs))
            stream = Stream(robot, layout.rate_hz, topics, [wanted[t] for t in topics])
            index = {t: i for i, t in enumerate(topics)}
            last = None
            for message in reader.messages(topics):
                if message.timestamp_ns != last:
                    stream.stamps_ns.append(message.timestamp_ns)
                    stream.data.append([None] * len(topics))
                    last = message.timestamp_ns
                stream.data[-1][index[message.topic]] = message.data
    if not stream.data:
        raise ValueError(f'no source messages of {robot} in {bag}')
    return stream


# ------------------------------------------------------------------------------ offline pass

@dataclass
class Derived:
    """One message a node published in the offline pass.

    ``tick``/``source``: the tick and topic index of the source message being delivered when it
    was published (-1 for messages published at construction).
    """

    topic: str
    stamp_ns: int
    ordinal: int
    tick: int
    source: int
    node: str
    compute_s: float = float('nan')
    """Duration of the node callback that published it (offline, this machine)."""
    data: bytes | None = None
    """Its CDR bytes, when the pass was asked to keep them."""


@dataclass
class Reference:
    """What the offline pass gives: derived messages, the graph's structure, drops."""

    derived: list[Derived]
    upstream: dict[str, str | None]
    """Derived topic -> the derived topic its publisher takes (None: from the source)."""
    publisher: dict[str, str]
    """Derived topic -> fully qualified name of the node that publishes it."""
    subscriptions: dict[str, dict[str, int]]
    """Node -> topic -> number of subscriptions (inputs the node takes)."""
    drops: dict[str, dict[str, int]]


def derived_type(topic: str) -> str:
    """Return the message type name of a derived topic of the graph (by its last part)."""
    name = topic.rsplit('/', 1)[-1]
    return {'contact': 'legged_terrain_msgs/msg/ContactState',
            'impedance': 'legged_terrain_msgs/msg/ImpedanceEstimate',
            'step_features': 'legged_terrain_msgs/msg/StepFeatures',
            'estimate': 'legged_terrain_msgs/msg/TerrainEstimate',
            'parameters': 'legged_terrain_msgs/msg/GaitParameters'}[name]


def offline_reference(robot: str, stream: Stream, params_file: str | None = None,
                      overrides: dict | None = None,
                      only: Iterable[str] | None = None, keep_data: bool = False) -> Reference:
    """Run ``robot``'s processing nodes (or those named in ``only``) on the in-process bus
    over ``stream``."""
    import rclpy
    from rclpy.context import Context
    from rclpy.serialization import deserialize_message

    from legged_terrain import graph
    from legged_terrain.bag import bagio
    from legged_terrain.offline.bus import InProcessBus

    context = Context()
    rclpy.init(context=context, args=[])
    derived: list[Derived] = []
    seen: dict[tuple[str, int], int] = {}
    current = [-1, -1]
    in_callback: list[Derived] = []

    def on_publish(published) -> None:
        if published.topic == '/diagnostics':
            return
        stamp = bagio.header_stamp_ns(published.data)
        ordinal = seen.get((published.topic, stamp), 0)
        seen[(published.topic, stamp)] = ordinal + 1
        derived.append(Derived(published.topic, stamp, ordinal, current[0], current[1],
                               published.publisher_node,
                               data=bytes(published.data) if keep_data else None))
        in_callback.append(derived[-1])

    def timed(callback):
        def run(message):
            in_callback.clear()
            start = time.perf_counter()
            callback(message)
            spent = time.perf_counter() - start
            for item in in_callback:
                item.compute_s = spent
        return run

    try:
        bus = InProcessBus(on_publish=on_publish)
        with bus.capturing():
            nodes = graph.build_processing(robot, context=context, params_file=params_file,
                                           overrides=overrides, only=only)
        for node in nodes:
            for subscription in node.subscriptions:  # before attach: the bus keeps callbacks
                subscription.callback = timed(subscription.callback)
            bus.attach(node)
        publisher: dict[str, str] = {}
        inputs: dict[str, dict[str, int]] = {}
        for node in nodes:
            name = node.get_fully_qualified_name()
            for pub in node.publishers:
                if pub.topic_name not in ('/rosout', '/parameter_events', '/diagnostics'):
                    publisher[pub.topic_name] = name
            counts: dict[str, int] = {}
            for sub in node.subscriptions:
                counts[sub.topic_name] = counts.get(sub.topic_name, 0) + 1
            inputs[name] = counts
        upstream: dict[str, str | None] = {}
        for topic, name in publisher.items():
            fed_by = [t for t in inputs[name] if t in publisher and publisher[t] != name]
            upstream[topic] = fed_by[0] if len(fed_by) == 1 else None
        classes = stream.classes()
        for tick, row in enumerate(stream.data):
            current[0] = tick
            for index, data in enumerate(row):
                if data is None:
                    continue
                current[1] = index
                bus.inject(stream.topics[index], deserialize_message(data, classes[index]),
                           data)
        drops = {}
        for node in nodes:
            counter = getattr(node, 'drops', None) or getattr(node, '_drops', None)
            drops[node.get_fully_qualified_name()] = dict(counter.counts) if counter else {}
        graph.destroy(nodes)
    finally:
        rclpy.try_shutdown(context=context)
    return Reference(derived, upstream, publisher, inputs, drops)


# ------------------------------------------------------------------------------ processes

def _die_with_parent() -> None:
    """In the child before exec: receive SIGTERM when the benchmark process dies."""
    try:
        import ctypes

        ctypes.CDLL('libc.so.6', use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except OSError:
        pass


class Children:
    """Child processes started by a benchmark, stopped on exit whatever happens.

    Use as a context manager. Children run in their own session (a Ctrl-C reaches only the
    benchmark, which then stops them in order) and get SIGTERM if the benchmark dies.
    """

    def __init__(self) -> None:
        self.processes: list[tuple[str, subprocess.Popen]] = []

    def start(self, name: str, command: Sequence[str], **kwargs) -> subprocess.Popen:
        """Start ``command`` as child ``name`` (stdout/stderr to DEVNULL unless given)."""
        kwargs.setdefault('stdout', subprocess.DEVNULL)
        kwargs.setdefault('stderr', subprocess.DEVNULL)
        process = subprocess.Popen(list(command), start_new_session=True,
                                   preexec_fn=_die_with_parent, **kwargs)
        self.processes.append((name, process))
        return process

    def check_alive(self) -> None:
        """Raise RuntimeError naming any child that exited already."""
        dead = [(name, p.returncode) for name, p in self.processes if p.poll() is not None]
        if dead:
            raise RuntimeError('child processes exited early: '
                               + ', '.join(f'{name} (status {code})' for name, code in dead))

    def stop(self, names: Iterable[str] | None = None, timeout_s: float = 15.0) -> None:
        """SIGINT the children (all, or ``names``), wait, SIGKILL those still running."""
        wanted = set(names) if names is not None else None
        chosen = [(n, p) for n, p in self.processes if wanted is None or n in wanted]
        for _, process in chosen:
            if process.poll() is None:
                try:
                    process.send_signal(signal.SIGINT)
                except ProcessLookupError:
                    pass
        deadline = time.monotonic() + timeout_s
        for _, process in chosen:
            try:  # communicate, not wait: a child writing to a pipe must not block its exit
                process.communicate(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                process.kill()
                process.communicate(timeout=5)

    def __enter__(self) -> 'Children':
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def terminate_on_sigterm() -> None:
    """Make SIGTERM raise KeyboardInterrupt in the main thread, so cleanup runs as on Ctrl-C."""
    def handler(signum, frame):
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, handler)


def rss_kb(pid: int) -> int:
    """Return the resident set size of process ``pid`` (VmRSS), kB; 0 if it is gone."""
    try:
        for line in Path(f'/proc/{pid}/status').read_text().splitlines():
            if line.startswith('VmRSS:'):
                return int(line.split()[1])
    except (OSError, ValueError):
        pass
    return 0


def cpu_s(pid: int) -> float:
    """Return the CPU time (user + system) of process ``pid`` so far, s; 0 if it is gone."""
    try:
        fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')
    except (OSError, ValueError, IndexError):
        return 0.0


def percentiles(values, points=(50, 95, 99)) -> list[float]:
    """Return the percentiles of ``values`` (NaN for an empty sequence)."""
    import numpy as np

    array = np.asarray(list(values), dtype=float)
    if array.size == 0:
        return [float('nan')] * len(points)
    return [float(np.percentile(array, p)) for p in points]
