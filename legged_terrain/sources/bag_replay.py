"""bag_replay: replay a rosbag2 bag (MCAP or sqlite3, split bags included) as a source.

Messages are published as recorded (the CDR bytes of the bag, so header stamps are unchanged),
on the recorded timeline scaled by ``rate``, with /clock from that timeline
(docs/source_contract.md). Latched topics (offered transient local in the bag's metadata, or
terrain/estimate, gait/parameters, ground_truth/terrain) are republished latched
(qos.LATCHED); every other topic reliable with qos.SENSOR_PUB, which best-effort and reliable
subscribers both accept.

Wait-for-graph mode (``wait_for_graph``): for exact offline reproduction nothing may be
dropped. The replay first waits until each replayed sensor topic has ``wait_for_subscribers``
subscribers, then publishes one control tick (every message of one bag timestamp) at a time and
waits until every reliable subscriber acknowledged it (``Publisher.wait_for_all_acked``) before
the next one (or, with ``ack_window``, the next window of ticks); it never runs ahead of the
recorded schedule scaled by ``rate``, and when late it does not hurry to catch up. An
acknowledgement means the sample is in the subscriber's history: a reliable KEEP_ALL subscriber
(qos.SENSOR_RELIABLE: the recorder, and the graph's nodes with ``reliable_sensors``) therefore
never loses one; a KEEP_LAST subscriber of depth N loses none as long as ``ack_window`` <= N or
its callbacks keep up.
For a strict lockstep, ``sync_topic`` names a downstream topic with one stamped output per
input tick: each tick then waits until that output for its stamp appeared, and the timing is
the graph's alone. A best-effort subscriber is never waited for.

``ack_window`` (default 4000) lets a publisher have up to that many messages unacknowledged
before the replay waits for its readers (a latched topic always waits at once). In wait mode
the replay publishes keep-all (qos.REPLAY_WAIT_PUB, /clock too), so a writer never discards a
sample a reader has not acknowledged, whatever the window. Across processes a wait is bounded by
Fast DDS's reliable protocol: a writer announces unacknowledged samples at its heartbeat period,
3 s by default, so one wait costs up to 3 s whatever the window, and the window sets the speed
(measured: 0.3 ticks/s with a window of 1, about 35 with 100, about 1000 with 3000, every
message delivered; benchmarks/sources_benchmark.py prints it). The memory in flight is the
window times the message size per topic (4000 HADE ticks: about 2 MB). In one process (one
participant) a wait ends at once.

Timed mode (the default) keeps the recorded schedule: the bag is read into memory up to
``read_ahead_mb`` before the timeline starts (a bag that fits is read once, also when it loops;
the rest of a larger one is read while playing), and the last ``busy_wait_s`` before each due
time is spun. ``realtime_priority`` runs the playback thread SCHED_FIFO where the system
allows it. ``rate`` and ``loop`` may be set while playing (``ros2 param set``): a new rate
applies from the next tick on; every other parameter is read-only.

Topics whose type rclpy cannot load, or whose first message does not deserialize with it, are
skipped with one warning each. A bag that cannot be read at all is refused: the node raises
ValueError saying why (the executable exits with status 1); so is a replay that would publish
nothing (none of ``topics`` in the bag, ``start_offset_s`` past its end) or garbage (a
``remap`` target that is no topic name, or two bag topics on one name). Without a ``bag``
parameter the node starts idle and says so on /diagnostics.

Parameters:
    bag (str, read-only): bag directory, or a bare .mcap/.db3 file; '' = idle.
    rate (float 0.01..100, default 1): playback speed factor (timed mode); settable.
    start_offset_s (float >= 0, default 0): skip this much of the bag's start, s (the latest
        message of each latched topic before it is still published first).
    loop (bool, default false): start again at the end (the clock jumps back); settable.
    topics (string[], default all): topics to replay, as named in the bag.
    exclude_topics (string[], default /clock, /rosout, /parameter_events, /diagnostics).
    remap (string[], 'from:=to' pairs): publish a bag topic under another name.
    publish_clock (bool, default true): publish /clock from the recorded timeline.
    wait_for_graph (bool, default false): see above.
    wait_for_subscribers (int 0..100, default 1): subscribers each replayed sensor
        topic (of ``wait_topics``, string[], default all) needs before playback starts;
        subscriber_timeout_s (float 0..600, default 3): start anyway after this long (with a
        warning naming the topics that lack them).
    sync_topic (str, default ''): wait mode lockstep topic (see above).
    ack_window (int 1..1000000, default 4000, read-only): wait mode, messages per publisher
        that may be unacknowledged before the replay waits (see above).
    ack_timeout_s (float 0.01..60, default 5): longest wait for one tick's acknowledgements.
    busy_wait_s (float 0..0.01, default 0.0003): the last stretch before a message's due time
        is waited for by spinning, for sub-millisecond timing.
    read_ahead_mb (float >= 0.001, default 256): memory for messages read before playing;
        a larger bag is read on while playing.
    realtime_priority (int 0..99, default 0, read-only): timed mode, SCHED_FIFO priority of
        the playback thread (needs CAP_SYS_NICE or an rtprio limit; refused = a warning).
    exit_when_done (bool, default false): shut down when the bag has been played.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
import importlib
import itertools
import math
import os
import threading
import time

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.duration import Duration
from rclpy.exceptions import InvalidTopicNameException
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock

from legged_terrain.bag.bagio import BagError, BagReader, header_stamp_ns, is_latched
from legged_terrain.ros import qos
from legged_terrain.ros.diagnostics import DropCounter
from legged_terrain.ros.node_main import end_spin, run_node
from legged_terrain.ros.time import ns_to_stamp

DEFAULT_ACK_WINDOW = 4000
"""Wait mode: messages per publisher in flight before the replay waits for acknowledgements.
Fast DDS acknowledges at its 3 s heartbeat, so this sets the speed across processes (about
1300 ticks/s); 2 s of a 2 kHz stream, a few MB in flight."""
DEFAULT_EXCLUDE = ['/clock', '/rosout', '/parameter_events', '/diagnostics']
LATENESS_KEPT = 100_000
"""Ticks whose schedule deviation is kept for the playback summary (50 s at 2 kHz)."""
MAX_RATE = 100.0
"""Fastest playback speed factor ``rate`` accepts."""
NS_PER_S = 1_000_000_000


def load_message_class(msgtype: str) -> type:
    """Return the rclpy message class of 'pkg/msg/Type'; ValueError when it is not installed."""
    parts = msgtype.split('/')
    if len(parts) != 3:
        raise ValueError(f'{msgtype!r} is not a ROS 2 type name (package/msg/Type)')
    package, kind, name = parts
    try:
        module = importlib.import_module(f'{package}.{kind}')
        return getattr(module, name)
    except (ImportError, AttributeError):
        raise ValueError(f'type {msgtype} is not available to rclpy (is the {package} '
                         'interface package installed and sourced?)') from None


def parse_remaps(entries: Sequence[str]) -> dict[str, str]:
    """Parse 'from:=to' entries; ValueError on a malformed one."""
    remaps: dict[str, str] = {}
    for entry in entries:
        source, sep, target = entry.partition(':=')
        if not sep or not source.strip() or not target.strip():
            raise ValueError(f"remap entry {entry!r} is not of the form 'from:=to'")
        remaps[_norm(source.strip())] = target.strip()
    return remaps


def _norm(topic: str) -> str:
    return '/' + topic.strip().lstrip('/')


class BagReplay(Node):
    """Replay a rosbag2 bag on its recorded timeline (see the module docstring)."""

    def __init__(self, node_name: str = 'bag_replay', **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        d = self.declare_parameter
        d('bag', '', ParameterDescriptor(
            description="bag directory or .mcap/.db3 file to replay ('' = idle)",
            read_only=True))
        d('rate', 1.0, ParameterDescriptor(
            description=f'playback speed factor (0.01..{MAX_RATE:g}), settable while playing',
            floating_point_range=[
                FloatingPointRange(from_value=0.01, to_value=MAX_RATE, step=0.0)]))
        d('start_offset_s', 0.0, ParameterDescriptor(
            description='seconds of the bag start to skip, s', floating_point_range=[
                FloatingPointRange(from_value=0.0, to_value=1e9, step=0.0)], read_only=True))
        d('loop', False, ParameterDescriptor(
            description='replay again at the end, settable while playing'))
        d('topics', [''], ParameterDescriptor(
            description='topics to replay as named in the bag (empty = all)', read_only=True))
        d('exclude_topics', DEFAULT_EXCLUDE, ParameterDescriptor(
            description='topics never replayed', read_only=True))
        d('remap', [''], ParameterDescriptor(description="'from:=to' topic renames",
                                             read_only=True))
        d('publish_clock', True, ParameterDescriptor(
            description='publish /clock from the recorded timeline', read_only=True))
        d('wait_for_graph', False, ParameterDescriptor(
            description='publish a tick only after every reliable subscriber acknowledged '
                        'the previous one (exact offline reproduction)', read_only=True))
        d('wait_for_subscribers', 1, ParameterDescriptor(
            description='subscribers each sensor topic needs before playback starts',
            integer_range=[IntegerRange(from_value=0, to_value=100, step=1)], read_only=True))
        d('wait_topics', [''], ParameterDescriptor(
            description='the replayed sensor topics that wait for subscribers (empty = all): '
                        'the launch file names those its graph reads', read_only=True))
        d('subscriber_timeout_s', 3.0, ParameterDescriptor(
            description='longest wait for subscribers before starting anyway, s',
            floating_point_range=[FloatingPointRange(from_value=0.0, to_value=600.0,
                                                     step=0.0)], read_only=True))
        d('sync_topic', '', ParameterDescriptor(
            description='wait mode: a downstream topic with one stamped output per input tick; '
                        'each tick waits for its output (lockstep)', read_only=True))
        d('ack_window', DEFAULT_ACK_WINDOW, ParameterDescriptor(
            description='wait mode: messages a publisher may have unacknowledged before the '
                        'replay waits for its readers (1 = every tick)', read_only=True,
            integer_range=[IntegerRange(from_value=1, to_value=1_000_000, step=1)]))
        d('ack_timeout_s', 5.0, ParameterDescriptor(
            description='wait mode: longest wait for acknowledgements of one tick, s',
            floating_point_range=[FloatingPointRange(from_value=0.01, to_value=60.0,
                                                     step=0.0)], read_only=True))
        d('busy_wait_s', 0.0003, ParameterDescriptor(
            description='last stretch before a due time waited by spinning, s',
            floating_point_range=[FloatingPointRange(from_value=0.0, to_value=0.01,
                                                     step=0.0)], read_only=True))
        d('read_ahead_mb', 256.0, ParameterDescriptor(
            description='memory for messages read before playing; a larger bag is read on '
                        'while playing, MB', floating_point_range=[
                FloatingPointRange(from_value=0.001, to_value=1e6, step=0.0)],
            read_only=True))
        d('realtime_priority', 0, ParameterDescriptor(
            description='timed mode: run the playback thread SCHED_FIFO at this priority '
                        '(1..99; needs CAP_SYS_NICE or an rtprio limit), 0 = normal',
            integer_range=[IntegerRange(from_value=0, to_value=99, step=1)], read_only=True))
        d('exit_when_done', False, ParameterDescriptor(
            description='shut down after playing the bag', read_only=True))
        g = self.get_parameter
        self.bag = g('bag').value
        self.rate = float(g('rate').value)
        self.start_offset_ns = round(float(g('start_offset_s').value) * NS_PER_S)
        self.loop = bool(g('loop').value)
        self.selected = {_norm(t) for t in g('topics').value if t.strip()}
        self.excluded = {_norm(t) for t in g('exclude_topics').value if t.strip()}
        self.remaps = parse_remaps([e for e in g('remap').value if e.strip()])
        self.publish_clock = bool(g('publish_clock').value)
        self.wait_for_graph = bool(g('wait_for_graph').value)
        self.wait_for_subscribers = int(g('wait_for_subscribers').value)
        self.ack_timeout = Duration(seconds=float(g('ack_timeout_s').value))
        self.ack_timeout_s = float(g('ack_timeout_s').value)
        self.ack_window = int(g('ack_window').value)
        self.sync_topic = g('sync_topic').value.strip()
        self.subscriber_timeout_s = float(g('subscriber_timeout_s').value)
        self.wait_topics = {_norm(t) for t in g('wait_topics').value if t.strip()}
        self.busy_wait_s = float(g('busy_wait_s').value)
        self.exit_when_done = bool(g('exit_when_done').value)
        self.realtime_priority = int(g('realtime_priority').value)
        self.read_ahead_bytes = round(float(g('read_ahead_mb').value) * 1e6)
        self._rebase = False
        """Set when ``rate`` changed: the schedule restarts from the next tick."""
        # In wait mode with a lockstep topic the timing is the graph's: no schedule at all.
        self.rate_free = self.wait_for_graph and bool(self.sync_topic)

        self.state = 'idle'
        self.published = 0
        self.loops = 0
        self.skipped: dict[str, str] = {}
        self.lateness_ns: list[int] = []
        """Publication time minus due time of the recent ticks (timed mode), ns: the last
        LATENESS_KEPT to 2 x LATENESS_KEPT of them, so that an hour-long replay stays small."""
        self.max_lateness_ns = 0
        """Largest deviation from the schedule of any tick but the first (timed mode), ns."""
        self.ack_timeouts = 0
        self.done = threading.Event()
        self._stop = threading.Event()
        self._outputs: dict[str, object] = {}
        self._synced_ns = -1
        self._sync_cond = threading.Condition()
        self._sync_sub = None
        self._verified: set[str] = set()
        self._latched: set[str] = set()
        # In wait mode every writer keeps a whole window of unacknowledged samples.
        clock_qos = qos.REPLAY_WAIT_PUB if self.wait_for_graph else qos.CLOCK
        self._clock_pub = self.create_publisher(Clock, '/clock', clock_qos)
        self._unacked: dict = {}
        self._ack_limits: dict = {}
        self.ticks = 0
        self.play_s = 0.0
        self.drops = DropCounter(self, health=self._health)
        self._reported_drops = 0
        self._thread: threading.Thread | None = None
        self._cached: list[tuple[str, int, bytes]] | None = None
        self.streamed = False
        """Whether the last pass read part of the bag while playing (beyond read_ahead_mb)."""
        self.bag_topics: dict = {}
        self.add_on_set_parameters_callback(self._on_set_parameters)
        if not self.bag:
            self.get_logger().info("no bag given (parameter 'bag'): idle")
            return
        self._prepare()
        self._thread = threading.Thread(target=self._play, name='bag_replay', daemon=True)
        self._thread.start()

    # ------------------------------------------------------------------ set-up

    def _on_set_parameters(self, parameters: list) -> SetParametersResult:
        """Apply ``rate`` and ``loop`` while playing; refuse a rate that is not usable."""
        for parameter in parameters:
            if parameter.name == 'rate':
                rate = parameter.value
                if not isinstance(rate, float) or not math.isfinite(rate) or not (
                        0 < rate <= MAX_RATE):
                    return SetParametersResult(
                        successful=False,
                        reason=f'rate must be a finite float in (0, {MAX_RATE:g}], got {rate!r}')
        for parameter in parameters:
            if parameter.name == 'rate':
                self.rate = float(parameter.value)
                self._rebase = True
            elif parameter.name == 'loop':
                self.loop = bool(parameter.value)
        return SetParametersResult(successful=True)

    def _prepare(self) -> None:
        try:
            with BagReader(self.bag) as reader:
                info = reader.info()
                topics = reader.topics
        except BagError as error:
            raise ValueError(f'bag refused: {error}') from None
        self.info = info
        self.bag_topics = topics
        if info.message_count == 0:
            self.get_logger().warn(f'bag {self.bag} contains no messages: nothing to replay')
        present = {_norm(n) for n in topics}
        if self.selected:
            missing = sorted(self.selected - present)
            if missing and len(missing) == len(self.selected):
                raise ValueError(f'none of the topics to replay is in the bag: '
                                 f'{", ".join(missing)} (the bag has {", ".join(sorted(topics))})')
            if missing:
                self.get_logger().warn(f'topics not in the bag: {", ".join(missing)}')
        length_ns = info.end_ns - info.start_ns
        if info.message_count and self.start_offset_ns > length_ns:
            raise ValueError(f'start_offset_s {self.start_offset_ns / NS_PER_S:g} is past the end '
                             f'of the bag, which is {info.duration_s:.3f} s long')
        unknown = sorted(set(self.remaps) - present)
        if unknown:
            self.get_logger().warn(f'remapped topics not in the bag: {", ".join(unknown)}')
        published_as: dict[str, str] = {}  # resolved output name -> bag topic
        for name, topic in topics.items():
            key = _norm(name)
            if key in self.excluded or (self.selected and key not in self.selected):
                continue
            if topic.serialization_format != 'cdr':
                self._skip(name, f'serialization format {topic.serialization_format!r}')
                continue
            try:
                cls = load_message_class(topic.msgtype)
            except ValueError as error:
                self._skip(name, str(error))
                continue
            latched = is_latched(name, topic.qos)
            if latched:
                self._latched.add(name)
            profile = (qos.LATCHED if latched else
                       qos.REPLAY_WAIT_PUB if self.wait_for_graph else qos.SENSOR_PUB)
            target = self.remaps.get(key, name)
            try:
                publisher = self.create_publisher(cls, target, profile)
            except InvalidTopicNameException as error:
                reason = str(error).splitlines()[0].removeprefix('Invalid topic name: ')
                reason = reason.rstrip(':')
                raise ValueError(f'remap {key}:={target}: not a topic name ({reason})') from None
            # Two bag topics on one name would merge their streams into one garbled topic.
            if publisher.topic_name in published_as:
                raise ValueError(f'bag topics {published_as[publisher.topic_name]} and {name} '
                                 f'would both be published on {publisher.topic_name}: remap '
                                 'one of them elsewhere')
            published_as[publisher.topic_name] = name
            self._outputs[name] = (publisher, cls)
            # A latched topic keeps one sample: wait for it to be acknowledged at once.
            self._ack_limits[publisher] = 1 if latched else self.ack_window
        self.get_logger().info(
            f'replaying {self.bag} ({info.storage}, {info.message_count} messages, '
            f'{info.duration_s:.3f} s) on {len(self._outputs)} topics at rate {self.rate}'
            + (' waiting for the graph' if self.wait_for_graph else ''))

    def _skip(self, topic: str, reason: str) -> None:
        if topic not in self.skipped:
            self.skipped[topic] = reason
            self.get_logger().warn(f'skipping topic {topic}: {reason}')

    # ------------------------------------------------------------------ playback

    def _subscribe_sync(self) -> bool:
        while not self._stop.is_set():
            types = dict(self.get_topic_names_and_types()).get(self._sync_name())
            if types:
                cls = load_message_class(types[0])
                self._sync_sub = self.create_subscription(
                    cls, self.sync_topic, self._on_sync, qos.SENSOR_RELIABLE, raw=True)
                return True
            time.sleep(0.02)
        return False

    def _sync_name(self) -> str:
        return self.resolve_topic_name(self.sync_topic)

    def _on_sync(self, data: bytes) -> None:
        stamp = header_stamp_ns(data)
        with self._sync_cond:
            if stamp > self._synced_ns:
                self._synced_ns = stamp
                self._sync_cond.notify_all()

    def _await_sync(self, stamp_ns: int) -> None:
        with self._sync_cond:
            if not self._sync_cond.wait_for(
                    lambda: self._synced_ns >= stamp_ns or self._stop.is_set(),
                    timeout=self.ack_timeout_s):
                self.ack_timeouts += 1
                self.drops.drop('sync_timeout')

    def _wait_for_subscribers(self) -> bool:
        needed = self.wait_for_subscribers
        if needed <= 0:
            return True
        sensor = {name: pub for name, (pub, _) in self._outputs.items()
                  if not is_latched(name, self.bag_topics[name].qos)
                  and (not self.wait_topics or _norm(name) in self.wait_topics)}
        deadline = time.monotonic() + self.subscriber_timeout_s
        while not self._stop.is_set():
            lacking = sorted(n for n, p in sensor.items() if p.get_subscription_count() < needed)
            if not lacking:
                return True
            if time.monotonic() > deadline:
                self.get_logger().warn(
                    f'starting although these topics have fewer than {needed} subscribers '
                    f'after {self.subscriber_timeout_s} s: {", ".join(lacking)}')
                return True
            time.sleep(0.01)
        return False

    def _play(self) -> None:
        self.state = 'waiting' if self.wait_for_graph else 'playing'
        if not self.wait_for_graph and self.realtime_priority:
            self._set_realtime(self.realtime_priority)
        try:
            # Both modes: samples published before a reader matched are lost to it.
            if not self._wait_for_subscribers():
                return
            if self.wait_for_graph and self.sync_topic and not self._subscribe_sync():
                return
            self.state = 'playing'
            started = time.perf_counter()
            while not self._stop.is_set():
                self._play_once()
                if not self.loop or self._stop.is_set() or not self._outputs:
                    break
                self.loops += 1
            self.play_s = time.perf_counter() - started
            self.state = 'finished'
            self.get_logger().info(f'playback finished: {self.published} messages published'
                                   + self.timing_summary() + self.wait_summary())
        except BagError as error:
            self.state = 'error'
            self.get_logger().error(f'playback stopped: {error}')
        except RuntimeError:   # rclpy's RCLError: 'publisher's context is invalid'
            if self.context.ok():
                raise
            # Ctrl-C or SIGTERM shut the context down while this thread was publishing.
            self.state = 'stopped'
        finally:
            self.done.set()
            if self.exit_when_done and self.context.ok():
                # Shut down as a task of the executor: from this thread it could hit a timer
                # callback publishing meanwhile.
                end_spin(self)

    def _set_realtime(self, priority: int) -> None:
        """Make the calling (playback) thread SCHED_FIFO; warn and go on when refused."""
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        except (AttributeError, OSError) as error:
            self.get_logger().warn(f'realtime_priority {priority} refused ({error}): the '
                                   'playback thread keeps the normal scheduler')

    def _messages(self) -> Iterator[tuple[str, int, bytes]]:
        """Yield (topic, bag timestamp ns, CDR bytes) of the replayed topics, in bag order.

        The first ``read_ahead_mb`` are read before the first is yielded; a bag that fits is
        kept and every later pass (a loop) is played from memory.
        """
        if self._cached is not None:
            yield from self._cached
            return
        with BagReader(self.bag) as reader:
            stream = ((m.topic, m.timestamp_ns, m.data)
                      for m in reader.messages(topics=list(self._outputs)))
            head: list[tuple[str, int, bytes]] = []
            held = 0
            for item in stream:
                head.append(item)
                held += len(item[2]) + 100  # the payload and about what a tuple costs
                if held > self.read_ahead_bytes:
                    break
            else:
                self._cached = head
            self.streamed = self._cached is None
            yield from itertools.chain(head, stream)

    def _play_once(self) -> None:
        timed = not (self.wait_for_graph and self.rate_free)
        # The first message's timestamp, not metadata's starting time: split bags written
        # by older rosbag2 versions carry a wrong one.
        tick_ns: int | None = None
        tick_pubs: list = []
        first_ns: int | None = None
        bag_start: int | None = None
        held: dict = {}
        start_wall = 0.0
        items = self._messages()
        try:
            for topic, stamp, data in items:
                if self._stop.is_set():
                    return
                if bag_start is None:
                    bag_start = stamp
                if stamp < bag_start + self.start_offset_ns:
                    # Latched state from before the offset is still the state at the offset.
                    if topic in self._latched:
                        held[topic] = data
                    continue
                if held:
                    for kept_topic, kept in held.items():
                        self._publish_held(kept_topic, kept)
                    held.clear()
                entry = self._outputs.get(topic)
                if entry is None:
                    continue
                publisher, cls = entry
                if topic not in self._verified:
                    try:
                        deserialize_message(data, cls)
                    except Exception as error:  # noqa: BLE001 - skip the topic, keep playing
                        self._skip(topic, f'its messages do not deserialize as '
                                          f'{cls.__name__} ({error})')
                        self._outputs.pop(topic, None)
                        continue
                    self._verified.add(topic)
                if stamp != tick_ns:
                    if self.wait_for_graph and tick_pubs:
                        self._finish_tick(tick_pubs, tick_ns)
                    tick_pubs = []
                    tick_ns = stamp
                    if first_ns is None or self._rebase:
                        # The schedule starts here (at a new rate from the tick it applies).
                        self._rebase = False
                        first_ns = stamp
                        start_wall = time.perf_counter()
                    if timed:
                        due_ns = (stamp - first_ns) / self.rate
                        if self.wait_for_graph:
                            # Never run ahead of the recorded schedule; late ticks are not
                            # hurried (the lead is not caught up) so the graph stays unloaded.
                            now = time.perf_counter()
                            if now - start_wall > due_ns / NS_PER_S:
                                start_wall = now - due_ns / NS_PER_S
                        self._sleep_until(start_wall + due_ns / NS_PER_S)
                        self._record_lateness(
                            round((time.perf_counter() - start_wall) * NS_PER_S - due_ns))
                    if self.publish_clock:
                        self._clock_pub.publish(Clock(clock=ns_to_stamp(max(0, stamp))))
                        if self.wait_for_graph:
                            tick_pubs.append(self._clock_pub)
                publisher.publish(data)
                self.published += 1
                if self.wait_for_graph:
                    tick_pubs.append(publisher)
            for kept_topic, kept in held.items():  # the offset lies beyond the last message
                self._publish_held(kept_topic, kept)
            if self.wait_for_graph and tick_pubs:
                self._finish_tick(tick_pubs, tick_ns)
            if self.wait_for_graph:
                self._flush_acks()
        finally:
            items.close()

    def _publish_held(self, topic: str, data: bytes) -> None:
        entry = self._outputs.get(topic)
        if entry is not None:
            entry[0].publish(data)
            self.published += 1

    def _finish_tick(self, publishers: list, stamp_ns: int) -> None:
        """Wait mode, after a tick: wait for acknowledgements when a window is full."""
        self.ticks += 1
        unacked = self._unacked
        full = self._sync_sub is not None
        for publisher in publishers:
            count = unacked.get(publisher, 0) + 1
            unacked[publisher] = count
            full = full or count >= self._ack_limits.get(publisher, self.ack_window)
        if full:
            self._flush_acks()
        if self._sync_sub is not None:
            self._await_sync(stamp_ns)

    def _flush_acks(self) -> None:
        """Wait until every reliable reader acknowledged all that was published."""
        for publisher in self._unacked:
            if not publisher.wait_for_all_acked(self.ack_timeout):
                self.ack_timeouts += 1
                self.drops.drop('ack_timeout')
        self._unacked.clear()

    def _sleep_until(self, due: float) -> None:
        while True:
            remaining = due - time.perf_counter()
            if remaining <= 0 or self._stop.is_set():
                return
            if remaining > self.busy_wait_s:
                time.sleep(remaining - self.busy_wait_s)

    # ------------------------------------------------------------------ reporting

    def _record_lateness(self, lateness_ns: int) -> None:
        record = self.lateness_ns
        if record:  # the first tick defines the schedule: never late
            self.max_lateness_ns = max(self.max_lateness_ns, abs(lateness_ns))
        record.append(lateness_ns)
        if len(record) >= 2 * LATENESS_KEPT:
            del record[:LATENESS_KEPT]

    def timing_summary(self) -> str:
        """Return '; schedule deviation p50 .. p99 .. max .. ms' of the timed ticks, or ''.

        p50 and p99 are over the ticks still recorded but the oldest (all but the first of a
        short replay, whose first tick defines the schedule; the latest LATENESS_KEPT or more of
        a long one), the maximum over every tick.
        """
        late = sorted(abs(v) for v in self.lateness_ns[1:])
        if not late:
            return ''

        def pick(q: float) -> float:
            return late[min(len(late) - 1, int(q * len(late)))] / 1e6

        return (f'; deviation from the recorded schedule p50 {pick(0.5):.3f} ms, '
                f'p99 {pick(0.99):.3f} ms, max {self.max_lateness_ns / 1e6:.3f} ms')

    def wait_summary(self) -> str:
        """Return '; wait mode: N ticks in S s (R ticks/s), T ack timeouts', or ''."""
        if not self.wait_for_graph or not self.ticks:
            return ''
        rate = self.ticks / self.play_s if self.play_s > 0 else float('inf')
        return (f'; wait mode: {self.ticks} ticks in {self.play_s:.2f} s ({rate:.0f} ticks/s), '
                f'{self.ack_timeouts} ack timeouts')

    def _health(self) -> dict[str, object]:
        values: dict[str, object] = {
            'state': self.state, 'bag': self.bag or '(none)', 'published': self.published,
            'loops': self.loops, 'skipped_topics': ', '.join(sorted(self.skipped)) or 'none',
            'ack_timeouts': self.ack_timeouts,
        }
        total = sum(self.drops.counts.values())
        new, self._reported_drops = total - self._reported_drops, total
        values['_level'] = 1 if new or self.skipped else 0
        if not self.bag:
            values['_message'] = "idle: no bag given (parameter 'bag')"
        elif self.state == 'error':
            values['_level'] = 2
            values['_message'] = 'playback stopped on a bag error'
        else:
            values['_message'] = f'{self.state}: {self.published} messages published'
        return values

    def stop(self) -> None:
        """Stop playback and wait for the playback thread."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None

    def destroy_node(self) -> None:
        """Stop playback before destroying the node."""
        self.stop()
        super().destroy_node()


def main(args=None) -> int:
    """Run the bag_replay node; with ``exit_when_done`` the process ends after the bag."""
    built: list[BagReplay] = []

    def build() -> BagReplay:
        built.append(BagReplay())
        return built[-1]

    status = run_node(build, args)
    if status == 0 and built and built[0].state == 'error':
        return 1   # 'playback stopped: ...' was logged
    return status


__all__ = ['BagReplay', 'DEFAULT_EXCLUDE', 'load_message_class', 'main', 'parse_remaps']
