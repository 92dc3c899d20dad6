"""``legged-terrain process BAG --out OUT_BAG``: run the graph over a recorded bag, offline.

The graph's real processing nodes (``legged_terrain.graph``) are built in this process and fed
the bag's source topics in recorded order on the in-process bus (``legged_terrain.inprocess``),
as fast as the machine allows. Every message they publish is written to OUT_BAG (MCAP by
default) stamped with its header stamp (``/diagnostics``, whose header carries the node's wall
clock, at the newest message time written before it), with the bag's ground truth copied
along, and with ``--csv DIR`` also as one CSV file per topic. Since the nodes compute on message
time, the output is the one the live graph gives when the same bag is replayed to it.

Speed. A bag of one indexed MCAP file (what the recorder and ``ros2 bag record`` write) is read
a batch of chunks at a time (``legged_terrain.bulkbag``), instead of rosbags' reader and rclpy's
``deserialize_message`` message by message; other bags take that general path, which gives the
same output. In bulk, a thread reads the chunks and locates their records from the moment the
storage is open (while the bag's definitions are parsed and the nodes built), and the sample
nodes (contact detectors, impedance estimator, feature extractor) take each batch's
WrenchStamped and JointState topics as columns, at once, with their compiled cores
(:func:`_run_batched`); the other nodes, and the chunk groups a node cannot take at once, go
message by message, but for the runs of messages that only move a node's message time on
(``InProcessBus.emit_groups``). On the sample bags of ``bags/`` (2-core machine) processing
runs at 525 to 724 x real time for the bags together (in a quiet run FROG-I bags at 730 to
920 x, HADE bags at 560 to 610 x), about 20 x the bulk path one message at a time and 80 x the
general path; the nodes and the bus are about two thirds of that time, writing a quarter,
reading and decoding a tenth, and starting (opening the bag, building the nodes) adds 0.12 to
0.19 s per bag. ``python benchmarks/graph_benchmark.py`` measures it.
"""

import argparse
from collections.abc import Iterator
from contextlib import contextmanager
import csv
import gc
from pathlib import Path
import sys
import time
from typing import Any

COPIED_TOPICS = ('/ground_truth/terrain',)
WALL_STAMPED_TOPICS = ('/diagnostics',)
"""Derived topics whose header stamp is the node's clock, not message time."""


def detect_robot(topics: set[str]) -> str:
    """Return the robot whose source topics the bag holds, or raise ValueError."""
    from legged_terrain import graph

    found = [robot for robot, spec in graph.ROBOTS.items()
             if all(f'/{leg}/foot_wrench' in topics for leg in spec.legs)]
    if len(found) != 1:
        raise ValueError('cannot tell which robot recorded the bag (found '
                         f'{found or "no"} complete set of <leg>/foot_wrench topics); '
                         'give --robot')
    return found[0]


def _msgtype(cls: type) -> str:
    """Return the ROS type name of an rclpy message class, e.g. legged_terrain_msgs/msg/Contact."""
    return f'{cls.__module__.split(".")[0]}/msg/{cls.__name__}'


class _Progress:
    """A progress bar on stderr, updated at most five times a second."""

    def __init__(self, total: int, stream=sys.stderr) -> None:
        self.total = max(total, 1)
        self.stream = stream
        self.last = 0.0

    def update(self, done: int, force: bool = False) -> None:
        now = time.monotonic()
        if not force and now - self.last < 0.2:
            return
        self.last = now
        fraction = min(done / self.total, 1.0)
        bar = '#' * int(fraction * 30)
        self.stream.write(f'\r[{bar:<30}] {100 * fraction:5.1f} % {done}/{self.total} messages')
        if force:
            self.stream.write('\n')
        self.stream.flush()


def process(bag: str, out: str, robot: str | None = None, params_file: str | None = None,
            storage: str = 'mcap', csv_dir: str | None = None, progress: bool = True,
            overrides: dict[str, dict[str, Any]] | None = None,
            bulk: bool | None = None, timed_callbacks: bool = False,
            batches: bool | None = None) -> dict[str, Any]:
    """Process ``bag`` through the robot's graph into the bag ``out``; return statistics.

    ``bulk`` chooses how the bag is read: None (default) in bulk when the bag allows it (one
    indexed MCAP file, see ``legged_terrain.bulkbag``), else message by message with rosbags
    and rclpy; False always message by message; True in bulk or raise ``BagError``. Both give
    the same output. The statistics hold the counts, ``path`` ('bulk' or 'general', and
    ``path_reason`` when not bulk), and the times in s: ``setup_s`` (opening the bag, building
    the nodes), ``read_s`` (reading and decoding), ``nodes_s`` (the node callbacks and the
    bus), ``write_s`` (writing the derived messages and closing the bag), ``wall_s`` (all of
    the processing: the three before), ``total_s`` (the whole call), with
    ``real_time_factor`` = bag time / ``wall_s`` and ``end_to_end_factor`` = bag time /
    ``total_s``; ``drops`` maps each node that dropped input to its counts by reason. With
    ``timed_callbacks``, ``callbacks`` maps (topic, node name) to [calls,
    seconds] of each subscription's callbacks (see ``InProcessBus(timed=True)``).

    Raises:
        legged_terrain.bagio.BagError: the input cannot be read or the output written.
        ValueError: unknown robot, parameters file or invalid node parameters.
    """
    import rclpy
    from rclpy.context import Context
    from rclpy.serialization import deserialize_message

    from legged_terrain import bagio, bulkbag, graph
    from legged_terrain.conversions.generic import flatten, message_class
    from legged_terrain.inprocess import InProcessBus, Published

    called = time.perf_counter()
    out_path = Path(out)
    if out_path.exists():
        raise bagio.BagError(f'{out_path} exists; remove it or choose another --out')
    reader = bagio.BagReader(bag)
    early = None
    switch_s = sys.getswitchinterval()

    def read_early(opened) -> None:
        # The first chunks are read, and their records located, in the reading thread while
        # the bag's definitions are parsed and the nodes built: of every topic (BulkMcap
        # leaves out the topics it is not asked for, and reads again when the chunks of those
        # it is asked for differ).
        nonlocal early
        if bulk is not False and not bulkbag.unusable_reason(opened):
            early = bulkbag.prefetch(opened)
            # The reading thread needs the interpreter lock between its reads and its steps;
            # while the set-up holds it, it waits for the switch interval each time (5 ms by
            # default): the bag would not be read by the end of the set-up.
            sys.setswitchinterval(min(switch_s, SETUP_SWITCH_S))

    try:
        reader.open(storage_opened=read_early)
        topics = reader.topics
        reason = bulkbag.unusable_reason(reader)
        if bulk is False:
            reason = 'not asked'
        elif bulk and reason:
            raise bagio.BagError(f'cannot read {bag} in bulk: {reason}')
        robot = robot or detect_robot(set(topics))
        graph.robot_graph(robot)
        context = Context()
        rclpy.init(context=context, args=['--ros-args', '--log-level', 'warn'])
        nodes: list = []
        writer = bagio.BagWriter(out_path, storage=storage)
        stats: dict[str, Any] = {'robot': robot, 'in': 0, 'out': {}, 'copied': 0,
                                 'batch_reason': '', 'batched_messages': 0}
        rows: dict[str, list[dict[str, Any]]] = {}
        write_s = 0.0
        bulk_reader = None
        try:
            writer.open()

            newest_ns = 0

            def on_publish_run(topic: str, message_type: type, datas: list[bytes]) -> None:
                # Record messages published one after the other on ``topic``.
                nonlocal write_s, newest_ns
                began = time.perf_counter()
                if not writer.has_topic(topic):
                    writer.add_topic(topic, _msgtype(message_type))
                if topic in WALL_STAMPED_TOPICS:
                    # Stamped by the node's clock, wall time offline (reporting only): in the
                    # bag at the newest message time so far, so that the bag spans its data.
                    stamps = [newest_ns] * len(datas)
                else:
                    # The header stamps read from the CDR bytes: no copy is decoded to write.
                    stamps = [bagio.header_stamp_ns(data) for data in datas]
                    newest_ns = max(newest_ns, *stamps)
                writer.write_many(topic, stamps, datas)
                stats['out'][topic] = stats['out'].get(topic, 0) + len(datas)
                if csv_dir is not None:
                    rows.setdefault(topic, []).extend(
                        flatten(Published(topic, data, message_type).message) for data in datas)
                write_s += time.perf_counter() - began

            def on_publish(published) -> None:
                on_publish_run(published.topic, published.message_type, [published.data])

            bus = InProcessBus(on_publish=on_publish, timed=timed_callbacks,
                               on_publish_run=on_publish_run)
            with bus.capturing():
                nodes = graph.build_processing(robot, context=context, params_file=params_file,
                                               overrides=overrides)
            for node in nodes:
                bus.attach(node)
            wanted = bus.subscribed_topics()
            selected = [t for t in topics if t in wanted or t in COPIED_TOPICS]
            classes = {t: message_class(topics[t].msgtype) for t in selected
                       if topics[t].decodable}
            total = sum(topics[t].count for t in classes)
            bar = _Progress(total) if progress else None
            if not reason:
                needs, decode = _bulk_needs(classes, topics, bus, bulkbag)
                bulk_reader = stats['bulk'] = bulkbag.BulkMcap(reader, needs, ahead=early)
                early = None
                # The reading kernels from numba's cache now, as the nodes' cores were when
                # built: about 10 ms that would otherwise fall in the first chunk's reading.
                bulkbag.warm_up()
            sys.setswitchinterval(switch_s)
            started = time.perf_counter()
            stats['setup_s'] = started - called
            copy = _Copier(writer, topics, stats)
            with _heap_frozen():
                if reason:
                    stats['path'], stats['path_reason'] = 'general', reason
                    stats['batch_reason'] = 'not read in bulk'
                    span, read_s = _run_general(reader, classes, bus, copy, bar, stats,
                                                deserialize_message)
                else:
                    stats['path'] = 'bulk'
                    takers, source_topics, why = batch_nodes(nodes)
                    if batches is False:
                        why = 'not asked'
                    elif batches and why:
                        raise ValueError(f'cannot process {bag} in batches: {why}')
                    stats['batch_reason'] = why
                    if why:
                        span, read_s = _run_bulk(bulk_reader, decode, bus, copy, bar, stats,
                                                 deserialize_message)
                    else:
                        span, read_s = _run_batched(bulk_reader, decode, bus, copy, bar, stats,
                                                    deserialize_message, takers,
                                                    source_topics)
            if bar is not None:
                bar.update(stats['in'], force=True)
            looped = time.perf_counter()
            writer.close()
            closed = time.perf_counter()
            stats['read_s'] = read_s
            stats['write_s'] = write_s + (closed - looped)
            stats['nodes_s'] = (looped - started) - read_s - write_s
            elapsed = closed - started
            stats['wall_s'] = elapsed
            stats['bag_s'] = span
            stats['real_time_factor'] = span / elapsed if elapsed > 0 else float('inf')
            stats['skipped_topics'] = {t: topics[t].reason for t in topics
                                       if not topics[t].decodable}
            if timed_callbacks:
                stats['callbacks'] = {key: list(value)
                                      for key, value in bus.callback_times.items()}
            stats['drops'] = _drops(nodes)
            # What the data ended in the middle of (a contact, a step window): never reported.
            stats['open_at_end'] = {node.get_name(): node.open_work() for node in nodes
                                    if hasattr(node, 'open_work') and node.open_work()}
        finally:
            if bulk_reader is not None:
                bulk_reader.close()
            writer.close()
            graph.destroy(nodes)
            rclpy.try_shutdown(context=context)
    finally:
        sys.setswitchinterval(switch_s)
        if early is not None:  # not handed on: stopped here
            early.close()
        reader.close()
    if csv_dir is not None:
        directory = Path(csv_dir)
        directory.mkdir(parents=True, exist_ok=True)
        for topic, topic_rows in rows.items():
            columns = list(dict.fromkeys(key for row in topic_rows for key in row))
            path = directory / (topic.strip('/').replace('/', '__') + '.csv')
            with path.open('w', newline='', encoding='utf-8') as stream:
                csv_writer = csv.DictWriter(stream, fieldnames=columns)
                csv_writer.writeheader()
                csv_writer.writerows(topic_rows)
    stats['total_s'] = time.perf_counter() - called
    stats['end_to_end_factor'] = (stats['bag_s'] / stats['total_s'] if stats['total_s'] > 0
                                  else float('inf'))
    return stats


SETUP_SWITCH_S = 0.0005
"""The interpreter's switch interval while the set-up and the reading thread share it, s."""

FREEZE_HEAP = True
"""Keep the objects made before the loop out of the garbage collector's passes during it."""


@contextmanager
def _heap_frozen() -> Iterator[None]:
    """Move the objects that exist now to the collector's permanent generation until the end.

    The modules, the nodes and their parameters live as long as the run; a full collection
    during the loop, triggered by the many small objects the messages make, would walk them all
    again (one such pass took 26 to 40 ms of a 280 ms HADE bag). Frozen (``gc.freeze``), they
    are skipped; reference counting frees objects as before, and the collector still runs for
    the objects made during the loop. ``gc.unfreeze`` at the end puts them back.
    """
    if not FREEZE_HEAP:
        yield
        return
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()


def _drops(nodes) -> dict[str, dict[str, int]]:
    """Return each node's input drop counts by reason (its DropCounter), nodes that dropped."""
    from legged_terrain.diagnostics import DropCounter

    out = {}
    for node in nodes:
        for value in vars(node).values():
            if isinstance(value, DropCounter) and value.counts:
                out[node.get_name()] = dict(sorted(value.counts.items()))
    return out


class _Copier:
    """Copy the messages of COPIED_TOPICS (ground truth) into the output as they are."""

    def __init__(self, writer, topics, stats) -> None:
        self.writer, self.topics, self.stats = writer, topics, stats

    def __call__(self, topic: str, timestamp_ns: int, data: bytes) -> None:
        if not self.writer.has_topic(topic):
            self.writer.add_topic(topic, self.topics[topic].msgtype, self.topics[topic].qos)
        self.writer.write(topic, timestamp_ns, data)
        self.stats['copied'] += 1


def _run_general(reader, classes, bus, copy, bar, stats, deserialize_message):
    """Read message by message (rosbags), decode each with rclpy; return (span s, read s)."""
    first_ns = last_ns = None
    read_s = 0.0
    clock = time.perf_counter
    items = reader.messages(topics=list(classes))
    while True:
        began = clock()
        item = next(items, None)
        if item is None:
            read_s += clock() - began
            break
        stats['in'] += 1
        if item.topic in COPIED_TOPICS:
            read_s += clock() - began
            copy(item.topic, item.timestamp_ns, item.data)
            continue
        first_ns = item.timestamp_ns if first_ns is None else first_ns
        last_ns = item.timestamp_ns
        message = deserialize_message(item.data, classes[item.topic])
        read_s += clock() - began
        bus.inject(item.topic, message, item.data)
        if bar is not None:
            bar.update(stats['in'])
    span = (last_ns - first_ns) / 1e9 if first_ns is not None else 0.0
    return span, read_s


def _bulk_needs(classes, topics, bus, bulkbag):
    """Return what bulkbag must give of each topic, and the classes to decode messages with."""
    needs, decode = {}, {}
    for topic in classes:
        if topic in COPIED_TOPICS:
            needs[topic] = bulkbag.TopicNeed(topics[topic].msgtype, objects=False, data=True)
            continue
        objects, raw = bus.readers(topic)
        needs[topic] = bulkbag.TopicNeed(topics[topic].msgtype, objects=objects, data=raw)
        decode[topic] = classes[topic] if objects else None
    return needs, decode


class _Feeder:
    """Hand the messages of bulkbag batches, one by one, to the bus (or to the copier)."""

    def __init__(self, bus, copy, bar, stats, decode, deserialize_message) -> None:
        self.bus, self.copy, self.bar, self.stats = bus, copy, bar, stats
        self.decode, self.deserialize = decode, deserialize_message
        self.first_ns: int | None = None
        self.last_ns: int | None = None
        self.read_s = 0.0

    def feed(self, items) -> None:
        """Deliver ``items`` ((topic, timestamp ns, message or None, data), ...) in order."""
        clock = time.perf_counter
        deliver = self.bus.deliver
        stats, bar = self.stats, self.bar
        done = stats['in']
        for topic, timestamp_ns, message, data in items:
            done += 1
            if topic in COPIED_TOPICS:
                self.copy(topic, timestamp_ns, data)
                continue
            if self.first_ns is None:
                self.first_ns = timestamp_ns
            self.last_ns = timestamp_ns
            if message is None:
                cls = self.decode[topic]
                if cls is not None:
                    began = clock()
                    message = self.deserialize(data, cls)
                    self.read_s += clock() - began
            deliver(topic, message, data)
            if bar is not None and not done & 1023:
                stats['in'] = done
                bar.update(done)
        stats['in'] = done

    def span_s(self) -> float:
        """Return the message time the fed messages spanned, s."""
        return (self.last_ns - self.first_ns) / 1e9 if self.first_ns is not None else 0.0


def _run_bulk(bulk, decode, bus, copy, bar, stats, deserialize_message):
    """Feed the batches of ``bulk`` (a bulkbag.BulkMcap) message by message; (span s, read s).

    ``decode`` maps the topics to the classes their messages are decoded with when bulk
    leaves them as bytes, or None (raw readers only).
    """
    feeder = _Feeder(bus, copy, bar, stats, decode, deserialize_message)
    read_s = 0.0
    for batch, waited_s in _timed(bulk.batches()):
        feeder.feed(batch)
        read_s += waited_s + batch.decode_s
    return feeder.span_s(), read_s + feeder.read_s


def _timed(batches):
    """Yield (batch, s the caller waited for it) from the iterator ``batches``."""
    clock = time.perf_counter
    while True:
        began = clock()
        batch = next(batches, None)
        if batch is None:
            return
        yield batch, clock() - began


def batch_nodes(nodes) -> tuple[list, dict[str, list[int]], str]:
    """Return the nodes that take whole batches offline, their topics, and '' or why not.

    A node takes batches when it has ``offline_plan`` (see :func:`_run_batched`). Batches
    are used only when every subscriber of those nodes' topics takes batches and none of the
    topics is published by a node of the graph (they must be source topics, read from the bag).
    The topics map to the ranks (positions in ``nodes``) of the nodes that take them.
    """
    takers = [i for i, node in enumerate(nodes) if hasattr(node, 'offline_plan')]
    if not takers:
        return [], {}, 'no node takes batches'
    published = {p.topic_name for node in nodes for p in node.publishers}
    topics: dict[str, list[int]] = {}
    for i in takers:
        for subscription in nodes[i].subscriptions:
            topics.setdefault(subscription.topic_name, []).append(i)
    for i, node in enumerate(nodes):
        for subscription in node.subscriptions:
            topic = subscription.topic_name
            if topic in topics and i not in takers:
                return [], {}, f'{node.get_name()} takes {topic} message by message'
    derived = sorted(set(topics) & published)
    if derived:
        return [], {}, f'a node that takes batches subscribes to derived topics {derived}'
    return [nodes[i] for i in takers], topics, ''


def _run_batched(bulk, decode, bus, copy, bar, stats, deserialize_message, nodes,
                 source_topics):
    """Run the sample nodes a batch at a time on columns; return (span s, read s).

    The nodes that take batches (``offline_plan(columns) -> run or None``, given the columns of
    their topics in a part of a batch) compute what their callbacks would have published for
    each input message, for the whole part at once, with their compiled cores; the outputs are
    then handed on in the order the message-by-message path (``_run_bulk``) would have
    published them: by input message, then by the node's place on the bus, then in the node's
    own order, each input's outputs drained breadth first (``InProcessBus.emit``). So the nodes
    downstream (classifier, gait adapter), which take messages one by one, see the same
    sequence as live.

    A batch (several groups of chunks, ``bulkbag.BulkMcap.BATCH_BYTES``) that cannot go at
    once is tried again a group at a time; a group goes message by message when a topic's
    layout varies in it or a node cannot guarantee the same result for it (its plan returns
    None: a stamp out of order, a restart, a join with parts missing, a non-finite value...).
    So do the messages at either end of a part that belong to a tick split with the part
    before or after (a join across the boundary).
    """
    import numpy as np

    feeder = _Feeder(bus, copy, bar, stats, decode, deserialize_message)
    run = _PartRunner(feeder, nodes, source_topics, stats, np)
    read_s = 0.0
    for batch, waited_s in _timed(bulk.batches()):
        read_s += waited_s
        run.feed(batch, 0, len(batch), batch.last, batch.group_starts)
        read_s += batch.decode_s
        if bar is not None:
            bar.update(stats['in'])
    return feeder.span_s(), read_s + feeder.read_s


class _PartRunner:
    """Feed parts of batches to the bus: their middle through the batch plans when it can."""

    def __init__(self, feeder, nodes, source_topics, stats, np) -> None:
        self.feeder, self.nodes, self.stats, self.np = feeder, nodes, stats, np
        self.source_topics = source_topics
        self.ranks = {id(node): rank for rank, node in enumerate(nodes)}
        self.previous_max: int | None = None
        """The newest source stamp fed so far, ns (None before the first)."""

    def feed(self, batch, start: int, end: int, last: bool, groups) -> None:
        """Feed positions [start, end) of ``batch``; ``last``: nothing follows in the bag.

        ``groups``: the positions at which its groups of chunks start; when the part cannot
        go in one batch, each group inside it is tried on its own.
        """
        np, feeder = self.np, self.feeder
        topics = set(batch.topics.values())
        columns = {t: batch.columns(t, start, end) for t in self.source_topics if t in topics}
        part = _middle(columns, start, end, self.previous_max, last, np)
        inner = [g for g in groups if start < g < end]
        if part is None:
            if inner:
                self._by_group(batch, start, end, last, inner)
            else:
                feeder.feed(batch.messages(start, end))
        else:
            low, high = part
            feeder.feed(batch.messages(start, low))
            if not _feed_batched(batch, columns, low, high, self.nodes, self.ranks, feeder,
                                 self.stats, np):
                inner = [g for g in groups if low < g < high]
                if inner:
                    # A tick split at ``high`` was left out above: the groups end there.
                    self._by_group(batch, low, high, last or high < end, inner)
                else:
                    feeder.feed(batch.messages(low, high))
            feeder.feed(batch.messages(high, end))
        stamps = [int(c.stamp_ns.max()) for c in columns.values()
                  if c is not None and len(c.stamp_ns)]
        if stamps:
            top = max(stamps)
            self.previous_max = top if self.previous_max is None else max(self.previous_max,
                                                                          top)

    def _by_group(self, batch, start: int, end: int, last: bool, inner: list[int]) -> None:
        bounds = [start] + inner + [end]
        for low, high in zip(bounds, bounds[1:], strict=False):
            self.feed(batch, low, high, last and high == end, ())


def _middle(columns, start: int, end: int, previous_max, last: bool,
            np) -> tuple[int, int] | None:
    """Return the positions [low, high) of [start, end) that can go in one batch, or None.

    ``columns``: the source topics' messages in [start, end). Before ``low``: the messages
    whose stamps are not after the newest fed before (they complete ticks split with the part
    before). From ``high``: the messages whose stamps are after the oldest of the topics'
    newest stamps (ticks split with the part after; none when ``last``). Each must be a run at
    that end of the part, else None.
    """
    if not columns or any(c is None for c in columns.values()):
        return None
    position = np.concatenate([c.position for c in columns.values()])
    stamp = np.concatenate([c.stamp_ns for c in columns.values()])
    order = np.argsort(position, kind='stable')
    position, stamp = position[order], stamp[order]
    low = start
    if previous_max is not None:
        early = stamp <= previous_max
        count = int(early.sum())
        if not early[:count].all():
            return None
        low = int(position[count]) if count < len(position) else end
    high = end
    if not last:
        cut = min(int(c.stamp_ns.max()) for c in columns.values() if len(c.stamp_ns))
        late = stamp > cut
        count = int(late.sum())
        first = len(late) - count
        if not late[first:].all():
            return None
        high = int(position[first]) if count else end
    if high < low:
        return None
    return low, high


def _feed_batched(batch, columns, low, high, nodes, batch_ranks, feeder, stats, np) -> bool:
    """Run the positions [low, high) of ``batch`` through the batch nodes; False if it cannot.

    Nothing is changed when it returns False.
    """
    if high <= low:
        return True
    # Positions increase within a topic: the part is a slice of each (views, no copies).
    part = {t: c.select(slice(*np.searchsorted(c.position, (low, high)).tolist()))
            for t, c in columns.items()}
    plans = []
    # A node whose plan may change its state when it succeeds plans last (at most one).
    ordered = sorted(nodes, key=lambda n: bool(getattr(n, 'offline_plan_changes_state', False)))
    if sum(bool(getattr(n, 'offline_plan_changes_state', False)) for n in nodes) > 1:
        return False
    for node in ordered:
        mine = {s.topic_name: part[s.topic_name] for s in node.subscriptions
                if s.topic_name in part}
        plan = node.offline_plan(mine)
        if plan is None:
            return False
        plans.append((batch_ranks[id(node)], plan))
    outputs = []
    for rank, plan in plans:
        outputs += [(position, rank, seq, publisher, message)
                    for seq, (position, publisher, message) in enumerate(plan())]
    outputs.sort(key=lambda item: item[:3])
    channel = batch.channel[low:high]
    source_cids = [cid for cid, topic in batch.topics.items() if topic in part]
    others = (np.flatnonzero(~np.isin(channel, source_cids)) + low).tolist()
    stats['batched_messages'] += (high - low) - len(others)
    # Count the batched inputs and the message time they span, as feeding them would have.
    stats['in'] += (high - low) - len(others)
    copied = [cid for cid, topic in batch.topics.items() if topic in COPIED_TOPICS]
    spanned = np.flatnonzero(~np.isin(channel, copied))
    if len(spanned) and feeder.first_ns is None:
        feeder.first_ns = int(batch.log_time[low + spanned[0]])
    emit_groups = feeder.bus.emit_groups
    k, count = 0, len(outputs)
    for position in others + [high]:
        groups = []
        while k < count and outputs[k][0] < position:
            at = outputs[k][0]
            group = []
            while k < count and outputs[k][0] == at:
                group.append(outputs[k][3:])
                k += 1
            groups.append(group)
        emit_groups(groups)
        if position < high:
            feeder.feed(batch.messages(position, position + 1))
    if len(spanned):
        feeder.last_ns = int(batch.log_time[low + spanned[-1]])
    return True


def _run(args: argparse.Namespace) -> int:
    from legged_terrain.bagio import BagError

    try:
        stats = process(args.bag, args.out, robot=args.robot, params_file=args.params_file,
                        storage=args.storage, csv_dir=args.csv, progress=not args.quiet,
                        bulk=False if args.no_bulk else None)
    except (BagError, ValueError, OSError) as error:
        print(f'legged-terrain process: error: {error}', file=sys.stderr)
        return 1
    print(f'robot {stats["robot"]}: {stats["in"]} messages in, '
          f'{sum(stats["out"].values())} derived messages written to {args.out}')
    for topic, count in sorted(stats['out'].items()):
        print(f'  {topic:<28} {count:>7}')
    for topic, reason in stats['skipped_topics'].items():
        print(f'  skipped {topic}: {reason}')
    for node, counts in stats['drops'].items():
        print(f'  {node} dropped ' + ', '.join(f'{n} {r}' for r, n in counts.items()))
    for node, notes in stats['open_at_end'].items():
        for note in notes:
            print(f'  the bag ended mid-step ({node}): {note}')
    if stats['path'] == 'bulk' and not stats['batch_reason']:
        how = f'bulk path in batches, {stats["batched_messages"]} of {stats["in"]} messages'
    elif stats['path'] == 'bulk':
        how = f'bulk path one message at a time: {stats["batch_reason"]}'
    else:
        how = f'general path ({stats.get("path_reason", "")})'
    print(f'{stats["bag_s"]:.2f} s of bag in {stats["wall_s"]:.3f} s: '
          f'{stats["real_time_factor"]:.1f} x real time (reading {stats["read_s"]:.3f} s, '
          f'nodes {stats["nodes_s"]:.3f} s, writing {stats["write_s"]:.3f} s; '
          f'{how}); {stats["total_s"]:.2f} s in all with start-up')
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``process`` subcommand."""
    parser = subparsers.add_parser(
        'process', help='run the graph over a recorded bag offline, into a new bag',
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('bag', help='input bag (directory, .mcap or .db3)')
    parser.add_argument('--out', required=True, help='output bag directory (must not exist)')
    parser.add_argument('--csv', metavar='DIR', help='also write one CSV per derived topic')
    parser.add_argument('--robot', choices=('hade', 'frog'),
                        help='robot of the bag (default: told from its topics)')
    parser.add_argument('--params-file', help='ROS parameters file (default config/graph.yaml)')
    parser.add_argument('--storage', choices=('mcap', 'sqlite3'), default='mcap')
    parser.add_argument('--quiet', action='store_true', help='no progress bar')
    parser.add_argument('--no-bulk', action='store_true',
                        help='read message by message with rosbags and rclpy (the general path; '
                             'same output, slower)')
    parser.set_defaults(func=_run)
