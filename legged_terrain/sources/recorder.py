"""recorder: record the graph's topics to a rosbag2 bag (MCAP by default, sqlite3 on request).

The recorder discovers topics on the graph (every ``discovery_period_s``) and subscribes to each
one matching ``topics`` (fnmatch patterns on absolute names; by default the source contract's
inputs and every derived topic), reliable (qos.SENSOR_RELIABLE), or latched (qos.LATCHED) when
a publisher offers transient local. Messages are written as received (CDR bytes, no
deserialization) with the message definitions of every type in the bag, so that the real
``ros2 bag`` tools and any MCAP reader (mcap_ros2) can open it and decode the custom
``legged_terrain_msgs`` types. Each topic's offered QoS goes into metadata.yaml, which is how
bag_replay knows to republish latched topics latched.

The bag timestamp of a message is its header stamp when its type starts with a
std_msgs/Header (``stamp_source`` 'header', default: the replay schedule is then message time),
otherwise the node's clock at receipt (set ``use_sim_time`` when a source publishes /clock).

The bag is closed cleanly (summary, index and metadata.yaml written) on SIGINT, SIGTERM and
shutdown; nothing given to the recorder is lost. At the close one warning line names what got
nothing: the patterns no published topic matched (when the topics were chosen, or when nothing was
recorded at all: then also that no bag was written) and the topics no message came on. Besides,
what was received is flushed at least every ``flush_interval_s`` and every ``flush_messages``
messages (MCAP: the chunk in progress finished and written to the file; sqlite3: the transaction
committed), so that a recorder killed without warning (SIGKILL, the OOM killer) leaves everything
up to its last flush: ``legged-terrain bag recover BAG`` turns what it left into a closed bag (an
sqlite3 file is also readable as is, by its path). An output that cannot be created, or a write
that fails, stops the recorder with an error (exit status 1), never a recorder that runs recording
nothing.

Parameters:
    output (str, read-only): bag directory to create at the first recorded topic;
        '' = legged_terrain_<date>_<time> in the working directory.
    storage ('mcap' | 'sqlite3', read-only, default 'mcap').
    compress (bool, read-only, default false): zstd compression.
    topics (string[], read-only): fnmatch patterns of topics to record.
    all_topics (bool, read-only, default false): record every topic but /rosout and
        /parameter_events.
    stamp_source ('header' | 'receive', read-only, default 'header').
    discovery_period_s (float 0.05..10, default 0.2).
    flush_interval_s (float 0.01..60, read-only, default 0.5): longest time, s, between two
        flushes while messages come; what a crash can lose.
    flush_messages (int 1..1000000, read-only, default 10000): flush after this many messages.
"""

from __future__ import annotations

from datetime import datetime
import fnmatch
import os
from pathlib import Path
import time

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, ReliabilityPolicy

from legged_terrain.bag.bagio import (
    STORAGES,
    BagError,
    BagWriter,
    header_stamp_ns,
    is_latched,
    make_qos,
    starts_with_header,
)
from legged_terrain.ros import qos
from legged_terrain.ros.diagnostics import DropCounter
from legged_terrain.ros.subscriptions import create_sensor_subscription

DEFAULT_TOPICS = [
    'joint_states', 'joint_commands', '*/foot_wrench', '*/contact', '*/impedance',
    'step_features', 'terrain/estimate', 'gait/parameters', 'ground_truth/terrain',
]
NEVER = {'/rosout', '/parameter_events'}
STAMP_SOURCES = ('header', 'receive')


def check_creatable(path: Path) -> None:
    """Raise ``ValueError`` saying why directory ``path`` could not be created, if it could not.

    Its nearest existing ancestor must be a directory this process may write into.
    """
    ancestor = path.absolute().parent
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise ValueError(f'cannot create bag {path}: {ancestor} is not a directory')
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise ValueError(f'cannot create bag {path}: no permission to write in {ancestor}')


class Recorder(Node):
    """Record matching topics to a rosbag2 bag (see the module docstring)."""

    def __init__(self, node_name: str = 'recorder', **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        d = self.declare_parameter
        d('output', '', ParameterDescriptor(
            description="bag directory to create ('' = legged_terrain_<date>_<time>)",
            read_only=True))
        d('storage', 'mcap', ParameterDescriptor(
            description=f'storage plugin, one of {sorted(STORAGES)}', read_only=True))
        d('topics', DEFAULT_TOPICS, ParameterDescriptor(
            description='fnmatch patterns of the topics to record', read_only=True))
        d('compress', False, ParameterDescriptor(
            description='zstd compression (MCAP chunks, sqlite3 messages)', read_only=True))
        d('all_topics', False, ParameterDescriptor(
            description='record every topic (but /rosout and /parameter_events)',
            read_only=True))
        d('stamp_source', 'header', ParameterDescriptor(
            description=f'bag timestamp source, one of {STAMP_SOURCES}', read_only=True))
        d('discovery_period_s', 0.2, ParameterDescriptor(
            description='period of topic discovery, s', read_only=True, floating_point_range=[
                FloatingPointRange(from_value=0.05, to_value=10.0, step=0.0)]))
        d('flush_interval_s', 0.5, ParameterDescriptor(
            description='longest time between two flushes to the file (MCAP chunk written, '
                        'sqlite3 commit), s: what a crash of the recorder can lose',
            read_only=True, floating_point_range=[
                FloatingPointRange(from_value=0.01, to_value=60.0, step=0.0)]))
        d('flush_messages', 10000, ParameterDescriptor(
            description='flush to the file after this many messages, messages',
            read_only=True, integer_range=[IntegerRange(from_value=1, to_value=1_000_000,
                                                        step=1)]))
        g = self.get_parameter
        output = g('output').value or datetime.now().strftime('legged_terrain_%Y%m%d_%H%M%S')
        storage = g('storage').value
        if storage not in STORAGES:
            raise ValueError(f'storage must be one of {sorted(STORAGES)}, got {storage!r}')
        self.stamp_source = g('stamp_source').value
        if self.stamp_source not in STAMP_SOURCES:
            raise ValueError(f'stamp_source must be one of {STAMP_SOURCES}, got '
                             f'{self.stamp_source!r}')
        self.all_topics = bool(g('all_topics').value)
        namespace = self.get_namespace().rstrip('/')
        self.patterns = [p if p.startswith('/') else f'{namespace}/{p}'
                         for p in g('topics').value if p.strip()]
        self._chosen = list(g('topics').value) != DEFAULT_TOPICS
        """True when the topics were chosen (not the defaults): each is then expected."""
        try:
            # Opened (the directory created) at the first recorded topic.
            self.writer = BagWriter(output, storage=storage,
                                    compress=bool(g('compress').value))
        except BagError as error:
            raise ValueError(str(error)) from None
        check_creatable(self.writer.path)
        self.flush_interval_s = float(g('flush_interval_s').value)
        self.flush_messages = int(g('flush_messages').value)
        self._flushed_at = time.monotonic()
        self.failed: str | None = None
        """Why the recorder cannot record (the bag cannot be created or written), or None."""
        self._closed = False
        self._told = False
        self.path = self.writer.path
        self._recorded: dict[str, object] = {}
        self._header: dict[str, bool] = {}
        self.received = 0
        self.drops = DropCounter(self, health=self._health)
        self._reported_drops = 0
        self._timer = self.create_timer(float(g('discovery_period_s').value), self.discover)
        self._flush_timer = self.create_timer(self.flush_interval_s, self._flush_idle)
        self.get_logger().info(f'recording to {self.path} ({storage})')
        self.discover()

    def wanted(self, topic: str) -> bool:
        """Return True when ``topic`` (absolute name) is to be recorded."""
        if topic in NEVER:
            return False
        if self.all_topics:
            return True
        return any(fnmatch.fnmatchcase(topic, pattern) for pattern in self.patterns)

    def discover(self) -> None:
        """Subscribe to the matching topics that appeared on the graph."""
        if self._closed:
            return
        for topic, types in self.get_topic_names_and_types():
            if topic in self._recorded or not self.wanted(topic):
                continue
            if len(types) != 1:
                self.drops.drop('ambiguous_type')
                continue
            infos = self.get_publishers_info_by_topic(topic)
            if not infos:
                continue
            self._subscribe(topic, types[0], infos)

    def _subscribe(self, topic: str, msgtype: str, infos: list) -> None:
        from legged_terrain.sources.bag_replay import load_message_class

        try:
            cls = load_message_class(msgtype)
        except ValueError as error:
            self.get_logger().warn(f'not recording {topic}: {error}')
            self._recorded[topic] = None
            return
        offered = infos[0].qos_profile
        transient = any(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
                        for i in infos)
        reliable = offered.reliability != ReliabilityPolicy.BEST_EFFORT
        stored_qos = make_qos(reliable=reliable, transient_local=transient,
                              depth=max(1, int(offered.depth)),
                              keep_all=offered.history == HistoryPolicy.KEEP_ALL)
        if not self.writer.is_open:
            try:
                self.writer.open()
            except BagError as error:
                self._fail(str(error))
                return
            self._flushed_at = time.monotonic()
        try:
            self.writer.add_topic(topic, msgtype, [stored_qos])
        except BagError as error:
            self.get_logger().warn(f'not recording {topic}: {error}')
            self._recorded[topic] = None
            return
        latched = transient or is_latched(topic)
        profile = qos.LATCHED if latched else qos.SENSOR_RELIABLE
        self._header[topic] = starts_with_header(self.writer.typestore, msgtype)
        # Taken in bursts (legged_terrain.ros.subscriptions): a recorder that lags behind a
        # 2 kHz stream holds what it received in memory, unwritten, until it catches up.
        self._recorded[topic] = create_sensor_subscription(
            self, cls, topic, lambda data, t=topic: self._on_message(t, data), profile)
        self.get_logger().info(f'recording {topic} ({msgtype}'
                               + (', latched)' if latched else ')'))

    def _on_message(self, topic: str, data: bytes) -> None:
        if not self.writer.is_open:
            return
        if self.stamp_source == 'header' and self._header.get(topic):
            timestamp = header_stamp_ns(data)
        else:
            timestamp = self.get_clock().now().nanoseconds
        self.received += 1
        try:
            self.writer.write(topic, max(0, timestamp), data)
            if (self.writer.unflushed >= self.flush_messages
                    or time.monotonic() - self._flushed_at >= self.flush_interval_s):
                self.flush()
        except (BagError, OSError) as error:
            self._fail(f'cannot write to bag {self.path}: {error}')

    def flush(self) -> None:
        """Write what was received to the file so that it survives a crash (see BagWriter)."""
        self.writer.flush()
        self._flushed_at = time.monotonic()

    def _flush_idle(self) -> None:
        # Messages stopped coming: flush what the last of them left pending.
        if self.writer.is_open and self.writer.unflushed and self.failed is None:
            try:
                self.flush()
            except (BagError, OSError) as error:
                self._fail(f'cannot write to bag {self.path}: {error}')

    def _fail(self, reason: str) -> None:
        """Stop recording: log ``reason`` as an error; ``main`` exits with status 1."""
        if self.failed is None:
            self.failed = reason
            self.get_logger().error(f'{reason}; recording stopped')
        self._closed = True

    @property
    def counts(self) -> dict[str, int]:
        """Return the number of messages written per topic."""
        return dict(self.writer.counts)

    def unrecorded(self) -> str:
        """Return one line saying what the recording got nothing from, or '' when nothing lacks.

        Nothing recorded at all: the patterns no published topic matched, the topics no
        message came on, and that no bag was written (or that the bag holds no message).
        Otherwise the topics subscribed to that no message came on and, when the topics were
        chosen (not the defaults), the patterns no topic matched.
        """
        recorded = [t for t, s in self._recorded.items() if s is not None]
        counts = self.writer.counts
        empty = sorted(t for t in recorded if not counts.get(t))
        unmatched = [] if self.all_topics else [
            p for p in self.patterns if not any(fnmatch.fnmatchcase(t, p) for t in recorded)]
        parts = [f'no message came on {", ".join(empty)}'] if empty else []
        if not self.received:
            if not recorded:
                parts.append('no topic was published on the graph' if self.all_topics
                             else f'no topic matching {", ".join(self.patterns)} was published '
                                  'on the graph')
            elif unmatched:
                parts.append(f'no topic matching {", ".join(unmatched)} was published')
            where = (f'the bag {self.path} holds no message' if self.path.exists()
                     else f'no bag was written at {self.path}')
            return f'nothing recorded: {"; ".join(parts)}; {where}'
        if unmatched and self._chosen:
            parts.append(f'no topic matching {", ".join(unmatched)} was published')
        return f'nothing recorded from some topics: {"; ".join(parts)}' if parts else ''

    def close(self) -> None:
        """Close the bag (idempotent); say what the recording got nothing from (one line)."""
        self._closed = True
        if self.writer.is_open:
            try:
                self.writer.close()
            except (BagError, OSError) as error:
                self._fail(f'cannot close bag {self.path}: {error}')
                return
            self.get_logger().info(f'bag closed: {self.path} ({self.received} messages)')
        if not self._told and self.failed is None:
            self._told = True
            line = self.unrecorded()
            if line:
                self.get_logger().warn(line)

    def destroy_node(self) -> None:
        """Close the bag cleanly, then destroy the node."""
        self.close()
        super().destroy_node()

    def _health(self) -> dict[str, object]:
        total = sum(self.drops.counts.values())
        new, self._reported_drops = total - self._reported_drops, total
        if self.failed is not None:
            return {'_level': 2, 'bag': str(self.path), 'messages': self.received,
                    '_message': f'not recording: {self.failed}'}
        return {'_level': 1 if new else 0, 'bag': str(self.path), 'messages': self.received,
                'flushed': self.received - self.writer.unflushed,
                'topics': len([s for s in self._recorded.values() if s is not None]),
                '_message': f'recording: {self.received} messages'}


def main(args=None) -> int:
    """Run the recorder; on SIGINT/SIGTERM drain what was delivered, then close the bag.

    Same shape as ``legged_terrain.ros.node_main.run_node``, but the signals are handled here so
    that messages already received by the middleware are written before the bag is closed.
    """
    import signal
    import sys
    import time

    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    from legged_terrain.ros.node_main import START_ERRORS, start_error_text

    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop: list[int] = []
    previous = {sig: signal.signal(sig, lambda number, frame: stop.append(number))
                for sig in (signal.SIGINT, signal.SIGTERM)}
    node = None
    status = 0
    try:
        node = Recorder()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        while not stop and rclpy.ok() and node.failed is None:
            executor.spin_once(timeout_sec=0.1)
        if node.failed is not None:
            raise ValueError(node.failed)
        # Drain: keep taking messages until none came for 0.3 s (at most 3 s).
        deadline = time.monotonic() + 3.0
        last_count, quiet_since = node.received, time.monotonic()
        while rclpy.ok() and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.02)
            if node.received != last_count:
                last_count, quiet_since = node.received, time.monotonic()
            elif time.monotonic() - quiet_since > 0.3:
                break
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except START_ERRORS as error:
        print(start_error_text(error), file=sys.stderr)
        status = 1
    finally:
        if node is not None:
            node.close()
            node.destroy_node()
        rclpy.try_shutdown()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    if status == 0 and node is not None and node.failed is not None:
        print(f'[FATAL] {node.failed}', file=sys.stderr)
        status = 1
    return status


__all__ = ['DEFAULT_TOPICS', 'Recorder', 'main']
