"""Run the robot's graph over a recorded bag, in one process, into a new bag.

The graph's real processing nodes (``legged_terrain.graph``) are built here and fed the bag's
source topics in bag-time order through the in-process bus (``legged_terrain.offline.bus``),
as fast as the machine allows. Every message they publish is written to the output bag, stamped
with its header stamp (``/diagnostics``, whose header carries the node's wall clock, at the
newest message time written before it), the bag's ground truth is copied along, and optionally
each derived topic is written as a CSV file. Since the nodes compute on message time, the
output is the one the live graph gives when the same bag is replayed to it.

The fastest way there (``method='auto'`` on an MCAP bag): the bag's sensor streams are read
into numpy columns (``legged_terrain.offline.columns``) and handed to the nodes' handlers of
decoded values; for clean streams the estimator's and the feature extractor's joins are
planned over the whole columns (``legged_terrain.offline.hade``, ``legged_terrain.offline.frog``)
and the nodes' own ``identify``/``extract`` get the joined samples at the deliveries where the
joins would release them. The per-message ways (``'chunks'``, ``'rosbags'``) give the same output.

The output is atomic: the bag is written under ``<out>.partial-<pid>/`` beside ``out`` and
renamed to ``out`` once closed, so a failure or a signal leaves nothing at ``out``; a partial
directory that a killed run left (its process gone) is removed by the next run, which says so.
"""

from __future__ import annotations

import csv
import os
from pathlib import Path
import shutil
import sys
import time
from typing import TYPE_CHECKING, Any, TextIO

if TYPE_CHECKING:
    from collections.abc import Callable

    from rclpy.node import Node

    from legged_terrain.bag.bagio import BagReader, BagWriter
    from legged_terrain.offline.bus import InProcessBus, Published
    from legged_terrain.offline.samples import SampleRouter

COPIED_TOPICS = ('/ground_truth/terrain',)
"""Input topics copied into the output as they are."""

WALL_STAMPED_TOPICS = ('/diagnostics',)
"""Derived topics whose header stamp is the node's clock, not message time."""

METHODS = ('auto', 'columns', 'chunks', 'rosbags')
"""How the bag is read; the same output. 'columns': the MCAP chunks into numpy columns
(``legged_terrain.offline.columns``); 'chunks', 'rosbags': message by message
(``legged_terrain.bag.bagio.BagReader.messages``); 'auto': columns when the bag allows it."""


def process_age_s() -> float | None:
    """Return the seconds since this process started, or None where that is unknown.

    Linux: the start time of ``/proc/self/stat`` (in clock ticks since boot, 10 ms) against
    the boot-time clock.
    """
    try:
        stat = Path('/proc/self/stat').read_text(encoding='ascii')
        # Field 22, starttime; the fields after the command name (in parentheses) start at 3.
        ticks = int(stat[stat.rindex(')') + 2:].split()[19])
        return time.clock_gettime(time.CLOCK_BOOTTIME) - ticks / os.sysconf('SC_CLK_TCK')
    except (OSError, ValueError, IndexError, AttributeError):
        return None


def detect_robot(topics: set[str]) -> str:
    """Return the shipped robot whose description's foot force topics are all in ``topics``.

    Raises:
        ValueError: no shipped description, or more than one, has its complete set of topics.
    """
    from legged_terrain import graph

    found = [robot for robot, spec in graph.ROBOTS.items()
             if all(topic in topics for topic in spec.source_topics()
                    if topic.endswith('/foot_wrench'))]
    if len(found) != 1:
        raise ValueError('cannot tell which robot recorded the bag (the foot force topics of '
                         f'{found or "no"} shipped description are all there); give --robot '
                         'NAME or --robot PATH.yaml (docs/robot_description.md)')
    return found[0]


class Progress:
    """A progress bar on a stream (stderr), redrawn at most five times a second."""

    def __init__(self, total: int, stream: TextIO = sys.stderr) -> None:
        self.total = max(total, 1)
        self.stream = stream
        self.last = 0.0

    def update(self, done: int, force: bool = False) -> None:
        """Show ``done`` of the total messages; ``force``: draw now and end the line."""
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


def _msgtype(cls: type) -> str:
    """Return the ROS type name of an rclpy message class, e.g. legged_terrain_msgs/msg/Contact."""
    return f'{cls.__module__.split(".")[0]}/msg/{cls.__name__}'


class _Recorder:
    """Write the derived messages to the output bag (and keep their CSV rows); time it."""

    def __init__(self, writer: BagWriter,
                 csv_rows: dict[str, list[dict[str, Any]]] | None) -> None:
        self.writer = writer
        self.csv_rows = csv_rows
        self.counts: dict[str, int] = {}
        self.newest_ns = 0
        self.seconds = 0.0

    def __call__(self, published: Published) -> None:
        from legged_terrain.bag.bagio import header_stamp_ns

        began = time.perf_counter()
        topic, data = published.topic, published.data
        if not self.writer.has_topic(topic):
            self.writer.add_topic(topic, _msgtype(published.message_type))
        if topic in WALL_STAMPED_TOPICS:
            # Stamped by the node's wall clock (reporting only): at the newest message time so
            # far in the bag, so that the bag spans its data and not the decades since 1970.
            stamp_ns = self.newest_ns
        else:
            stamp_ns = header_stamp_ns(data)
            self.newest_ns = max(self.newest_ns, stamp_ns)
        self.writer.write(topic, stamp_ns, data)
        self.counts[topic] = self.counts.get(topic, 0) + 1
        if self.csv_rows is not None:
            from legged_terrain.ros.generic import flatten

            self.csv_rows.setdefault(topic, []).append(flatten(published.message))
        self.seconds += time.perf_counter() - began


def _drops(nodes: list[Node], bus: InProcessBus) -> dict[str, dict[str, int]]:
    """Return, by node name, the counts of input each node dropped, by reason.

    Its DropCounter's counts, and ``undecodable`` for the messages of a typed subscription
    whose bytes the bus could not deserialize.
    """
    from legged_terrain.ros.diagnostics import DropCounter

    out: dict[str, dict[str, int]] = {}
    for node in nodes:
        for value in vars(node).values():
            if isinstance(value, DropCounter) and value.counts:
                out.setdefault(node.get_name(), {}).update(value.counts)
    for (name, _), count in bus.undecodable.items():
        counts = out.setdefault(name, {})
        counts['undecodable'] = counts.get('undecodable', 0) + count
    return {name: dict(sorted(counts.items())) for name, counts in out.items()}


def _write_csv(directory: Path, rows: dict[str, list[dict[str, Any]]]) -> None:
    """Write one CSV file per topic (``/a/b`` -> ``a__b.csv``), columns in first-seen order."""
    directory.mkdir(parents=True, exist_ok=True)
    for topic, topic_rows in rows.items():
        columns = list(dict.fromkeys(key for row in topic_rows for key in row))
        path = directory / (topic.strip('/').replace('/', '__') + '.csv')
        with path.open('w', newline='', encoding='utf-8') as stream:
            writer = csv.DictWriter(stream, fieldnames=columns)
            writer.writeheader()
            writer.writerows(topic_rows)


PARTIAL = '.partial-'
"""What the temporary output's name adds to ``out``'s: ``<out>.partial-<pid>``."""


def clear_stale_outputs(out: Path) -> list[str]:
    """Remove the partial outputs for ``out`` of runs whose process is gone; say what was done.

    Return one line per partial directory removed (its run was killed).

    Raises:
        legged_terrain.bag.bagio.BagError: another run, still going, is writing ``out`` (its
            partial directory's process is alive): two runs would race for the one name.
    """
    from legged_terrain.bag.bagio import BagError

    notes = []
    for partial in sorted(out.parent.glob(f'{out.name}{PARTIAL}*')):
        pid = partial.name[len(out.name) + len(PARTIAL):]
        if not pid.isdigit() or not partial.is_dir():
            continue
        if int(pid) != os.getpid() and _process_runs(int(pid)):
            raise BagError(f'another run (process {pid}) is writing {out} ({partial}); wait '
                           'for it to end or choose another --out')
        shutil.rmtree(partial, ignore_errors=True)
        notes.append(f'removed {partial}, the partial output of an interrupted run')
    return notes


def _process_runs(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def stage_output(out: Path) -> Path:
    """Create ``<out>.partial-<pid>/`` and return the bag path inside it (named as ``out``)."""
    staging = out.with_name(f'{out.name}{PARTIAL}{os.getpid()}')
    staging.mkdir(parents=True)
    return staging / out.name


def commit_output(staged: Path, out: Path) -> None:
    """Rename the finished bag ``staged`` to ``out`` and remove its temporary directory.

    Raises:
        legged_terrain.bag.bagio.BagError: ``out`` appeared meanwhile; the finished bag is
            then renamed ``<out>.<pid>`` instead (a name no later run removes), which the
            message names.
    """
    from legged_terrain.bag.bagio import BagError

    if out.exists():
        kept = out.with_name(f'{out.name}.{os.getpid()}')
        if kept.exists():
            raise BagError(f'{out} and {kept} appeared while processing; the output is left in '
                           f'{staged}')
        staged.rename(kept)
        staged.parent.rmdir()
        raise BagError(f'{out} appeared while processing; the output of this run is {kept}')
    staged.rename(out)
    staged.parent.rmdir()


def discard_output(staged: Path) -> None:
    """Remove the temporary directory of the unfinished bag ``staged``."""
    shutil.rmtree(staged.parent, ignore_errors=True)


def process(bag: str, out: str, robot: Any = None, params_file: str | None = None,
            storage: str = 'mcap', csv_dir: str | None = None, progress: bool = True,
            overrides: dict[str, dict[str, Any]] | None = None,
            method: str = 'auto', fast: bool = True,
            checkpoint: Callable[[], None] | None = None) -> dict[str, Any]:
    """Process ``bag`` through the robot's graph into the new bag ``out``; return statistics.

    The bag is written under a temporary name and renamed to ``out`` when complete: an error
    or an interruption (KeyboardInterrupt, SystemExit, or what ``checkpoint`` raises, which is
    also called once more just before the rename) leaves nothing at ``out``. Partial
    outputs of killed runs are removed first, each reported on stderr; a run still writing the
    same ``out`` is refused at once (:func:`clear_stale_outputs`). The arguments, the
    statistics and the errors are those of :func:`process_into`.
    """
    from legged_terrain.bag.bagio import BagError

    out_path = Path(out)
    if out_path.exists():
        raise BagError(f'{out_path} exists; remove it or choose another --out')
    for note in clear_stale_outputs(out_path):
        print(f'legged-terrain process: {note}', file=sys.stderr)
    try:
        staged = stage_output(out_path)
    except OSError as error:
        raise BagError(f'cannot create the output bag {out_path}: {error.strerror}') from None
    try:
        stats = process_into(bag, str(staged), robot=robot, params_file=params_file,
                             storage=storage, csv_dir=csv_dir, progress=progress,
                             overrides=overrides, method=method, fast=fast,
                             checkpoint=checkpoint)
        if checkpoint is not None:
            checkpoint()
    except BaseException:
        discard_output(staged)
        raise
    commit_output(staged, out_path)
    return stats


def process_into(bag: str, out: str, robot: Any = None, params_file: str | None = None,
                 storage: str = 'mcap', csv_dir: str | None = None, progress: bool = True,
                 overrides: dict[str, dict[str, Any]] | None = None,
                 method: str = 'auto', fast: bool = True,
                 checkpoint: Callable[[], None] | None = None) -> dict[str, Any]:
    """Process ``bag`` through the robot's graph into the new bag ``out``; return statistics.

    ``out`` is written in place (not atomic: :func:`process` is).

    Args:
        bag: the input bag (directory, .mcap or .db3 file).
        out: the output bag directory; must not exist.
        robot: a shipped robot's name, a description file (``robots/*.yaml``) or a
            ``graph.RobotGraph``; default:
            told from the bag's topics (:func:`detect_robot`).
        params_file: ROS parameters file (default ``config/graph.yaml``).
        storage: the output's storage, 'mcap' or 'sqlite3'.
        csv_dir: also write one CSV file per derived topic into this directory.
        progress: draw a progress bar on stderr.
        overrides: parameter values by node executable, over the parameters file.
        method: how the bag is read (:data:`METHODS`), the same output either way.
        fast: read each sensor message once for every node
            (``legged_terrain.offline.samples``); False: every message through the bus, as
            DDS delivers it. The same output either way.
        checkpoint: called between blocks of messages (and between the phases); what it
            raises stops the run there. A signal handler that only records the signal and a
            checkpoint that raises for it stop a run cleanly: an exception raised by the handler
            itself may land inside a message's deserialisation and be counted as a drop.

    Returns:
        ``robot``; ``in`` (messages read), ``out`` (derived messages by topic), ``copied``;
        ``drops`` (node name -> reason -> count; ``copying <topic>`` for the messages of a copied
        topic that do not decode, left out of the output); ``open_at_end`` (node name -> what the
        bag ended in the middle of); ``skipped_topics`` (topic -> why it cannot be decoded);
        ``missing_topics`` (the robot's input topics without a message in the bag);
        ``bag_s`` (message time read, s); the times in s: ``setup_s`` (opening the bag, building
        the nodes), ``read_s`` (reading), ``nodes_s`` (node callbacks and the bus), ``write_s``
        (writing the output and closing it), ``wall_s`` (those three), ``total_s`` (the whole
        call), ``startup_s`` (from the start of the process, the interpreter's and the imports
        included, to the first message read; None where the system does not tell when the
        process started); ``real_time_factor`` = bag_s / wall_s and ``end_to_end_factor`` =
        bag_s / total_s;
        ``batched``: the nodes whose joins were planned over whole columns
        (``legged_terrain.offline.hade``, ``.frog``).

    Raises:
        legged_terrain.bag.bagio.BagError: the input cannot be read or the output written.
        ValueError: unknown robot or method, missing parameters file, invalid parameters.
    """
    import rclpy
    from rclpy.context import Context

    from legged_terrain import graph
    from legged_terrain.bag import bagio
    from legged_terrain.offline.bus import InProcessBus
    from legged_terrain.offline.samples import SampleRouter
    from legged_terrain.ros.generic import message_class

    called = time.perf_counter()
    age_at_call = process_age_s()
    if method not in METHODS:
        raise ValueError(f'unknown method {method!r}: expected one of {", ".join(METHODS)}')
    out_path = Path(out)
    if out_path.exists():
        raise bagio.BagError(f'{out_path} exists; remove it or choose another --out')
    rows: dict[str, list[dict[str, Any]]] | None = {} if csv_dir is not None else None
    # One typestore for both bags: building one parses every custom .msg (0.2 s of start-up).
    typestore = bagio.make_typestore()
    with bagio.BagReader(bag, typestore=typestore) as reader:
        topics = reader.topics
        spec = graph.robot_graph(robot or detect_robot(set(topics)))
        feet = [t for t in spec.source_topics() if t.endswith('/foot_wrench')]
        if feet and not any(t in topics for t in feet):
            # a bag of another robot: every sample would be a dropped one
            raise ValueError(f"the bag has none of robot {spec.robot}'s foot force topics "
                             f'({", ".join(feet)}): is it the right --robot?')
        context = Context()
        rclpy.init(context=context, args=['--ros-args', '--log-level', 'warn'])
        nodes: list[Node] = []
        writer = bagio.BagWriter(out_path, storage=storage, typestore=typestore)
        try:
            writer.open()
            recorder = _Recorder(writer, rows)
            bus = InProcessBus(on_publish=recorder)
            with bus.capturing():
                nodes = graph.build_processing(spec, context=context, params_file=params_file,
                                               overrides=overrides)
            if params_file is not None:   # the user's file: a value it sets must apply
                graph.check_params_used(nodes, params_file)
            for node in nodes:
                bus.attach(node)
            wanted = bus.subscribed_topics()
            fed = {name: message_class(topic.msgtype) for name, topic in topics.items()
                   if name in wanted and topic.decodable}
            _check_fed_types(fed, nodes, topics, spec.robot)
            router = SampleRouter(bus, {name: topics[name].msgtype for name in fed}
                                  if fast else {})
            copied = [name for name in COPIED_TOPICS if name in topics]
            bar = Progress(sum(topics[t].count for t in [*fed, *copied])) if progress else None
            stats = None
            if method in ('auto', 'columns'):
                stats = _feed_columns(reader, fed, copied, router, writer, bar, called,
                                      checkpoint)
                if stats is None and method == 'columns':
                    raise bagio.BagError(f'cannot read {bag} into columns: not an MCAP bag '
                                         'whose chunks its summary and message indexes locate')
            if stats is None:
                stats = _feed(reader, fed, copied, router, writer, bar,
                              'auto' if method == 'columns' else method, called, checkpoint)
            if not stats['in'] and not stats['copied']:   # an output of defaults only
                raise bagio.BagError(f'{bag}: no message of the bag is an input of robot '
                                     f'{spec.robot}, there is nothing to process')
            # The end of the bag ends the contacts under way: their TRUNCATED estimates.
            ended = {node.get_name(): node.finish_data() for node in nodes
                     if hasattr(node, 'finish_data')}
            closing = time.perf_counter()
            writer.close()
            closed = time.perf_counter()
            stats['write_s'] = recorder.seconds + (closed - closing)
            stats['nodes_s'] = max(0.0, stats.pop('loop_s') - stats['read_s'] - recorder.seconds)
            stats['wall_s'] = closed - called - stats['setup_s']
            drops = _drops(nodes, bus)
            for topic, count in stats.pop('copy_drops').items():
                drops[f'copying {topic}'] = {'malformed_message': count}
            stats.update(robot=spec.robot, out=recorder.counts, drops=drops,
                         # Inputs of the robot's graph the bag lacks: their readers got nothing.
                         missing_topics=[t for t in spec.source_topics()
                                         if t not in topics or not topics[t].count],
                         skipped_topics={name: topic.reason for name, topic in topics.items()
                                         if not topic.decodable},
                         # What the data ended in the middle of (a contact, a step window).
                         open_at_end={node.get_name(): ended.get(node.get_name(), [])
                                      + node.open_work() for node in nodes
                                      if ended.get(node.get_name())
                                      or (hasattr(node, 'open_work') and node.open_work())})
        finally:
            writer.close()
            graph.destroy(nodes)
            rclpy.try_shutdown(context=context)
    if rows is not None:
        try:
            _write_csv(Path(csv_dir), rows)
        except OSError as error:
            raise bagio.BagError(f'cannot write the CSV files into {csv_dir}: '
                                 f'{error.strerror}') from None
    stats['total_s'] = time.perf_counter() - called
    stats['startup_s'] = (age_at_call + stats['setup_s']) if age_at_call is not None else None
    stats['real_time_factor'] = _ratio(stats['bag_s'], stats['wall_s'])
    stats['end_to_end_factor'] = _ratio(stats['bag_s'], stats['total_s'])
    return stats


def _check_fed_types(fed: dict[str, type], nodes: list[Node], topics: dict[str, Any],
                     robot: str) -> None:
    """Raise ValueError when a bag topic the graph reads has another type than its readers'.

    Every message would be a dropped one ('malformed_message'), and the output empty.
    """
    for name, cls in fed.items():
        readers = {sub.msg_type for node in nodes for sub in node.subscriptions
                   if sub.topic_name == name}
        if readers and cls not in readers:
            reader = next(iter(readers))
            expected = f'{reader.__module__.split(".")[0]}/msg/{reader.__name__}'
            raise ValueError(f'topic {name} is {topics[name].msgtype} in the bag, but the graph '
                             f'of robot {robot} reads it as {expected}: is it the right --robot?')


def _ratio(bag_s: float, seconds: float) -> float:
    return bag_s / seconds if seconds > 0 else float('inf')


def _feed_columns(reader: BagReader, fed: dict[str, type], copied: list[str],
                  router: SampleRouter, writer: BagWriter, bar: Progress | None,
                  called: float, checkpoint: Callable[[], None] | None = None
                  ) -> dict[str, Any] | None:
    """Feed the bag as ``_feed`` does, read into columns (``legged_terrain.offline.columns``).

    The topics with a fast route (``router.routes``) are read into columns and their decoded
    rows handed to the nodes' handlers; every other message keeps its bytes and goes the
    per-message way (``router.deliver``, the output writer for ``copied``), all in the bag's
    order (log time, then file and record order). Return the statistics of ``_feed``, or None
    when the bag cannot be read into columns (nothing was fed).
    """
    import numpy as np

    from legged_terrain.offline.columns import read_columns

    clock = time.perf_counter
    started = clock()
    columns = read_columns(reader, {**{t: t in router.routes for t in fed},
                                    **dict.fromkeys(copied, False)})
    if columns is None:
        return None
    if not columns:
        return {'in': 0, 'copied': 0, 'copy_drops': {}, 'bag_s': 0.0,
                'setup_s': started - called, 'read_s': clock() - started,
                'loop_s': clock() - started, 'batched': []}
    # The bag's order over all topics: log time, then file, chunk and record order.
    log_ns = np.concatenate([c.log_ns for c in columns])
    order = np.lexsort((np.concatenate([c.place for c in columns]), log_ns))
    topic_of = np.concatenate([np.full(len(c), i) for i, c in enumerate(columns)])[order]
    row_of = np.concatenate([np.arange(len(c)) for c in columns])[order]
    # Where each row is delivered; the nodes whose work is planned over the whole columns.
    position = np.empty(len(order), dtype=np.int64)
    position[order] = np.arange(len(order))
    bounds = np.cumsum([0] + [len(c) for c in columns])
    delivery = {c.topic: position[a:b] for c, a, b in zip(columns, bounds[:-1], bounds[1:],
                                                         strict=True)}
    plans = _plans(router, {c.topic: c for c in columns}, delivery)
    malformed: dict[str, int] = {}  # copied topic -> messages that do not decode
    feeders = [_feeder(c, fed, copied, router, writer, reader, plans, malformed)
               for c in columns]
    is_fed = np.array([c.topic in fed for c in columns])[topic_of]
    fed_ns = log_ns[order][is_fed]
    read_s = clock() - started
    count = 0
    block = 1024
    topics, rows = topic_of.tolist(), row_of.tolist()
    for begin in range(0, len(topics), block):
        for topic, row in zip(topics[begin:begin + block], rows[begin:begin + block],
                              strict=True):
            feeders[topic](row)
        count = min(begin + block, len(topics))
        if bar is not None:
            bar.update(count)
        if checkpoint is not None:
            checkpoint()
    if bar is not None:
        bar.update(count, force=True)
    for plan in plans:
        plan.finish()
    if checkpoint is not None:
        checkpoint()
    batched = sorted(plan.node.get_name() for plan in plans)
    copies = sum(len(c) for c in columns if c.topic not in fed) - sum(malformed.values())
    bag_s = float(fed_ns[-1] - fed_ns[0]) / 1e9 if len(fed_ns) else 0.0
    return {'in': count, 'copied': copies, 'copy_drops': malformed, 'bag_s': bag_s,
            'setup_s': started - called, 'read_s': read_s, 'loop_s': clock() - started,
            'batched': batched}


def _plans(router: SampleRouter, columns: dict[str, Any],
           delivery: dict[str, Any]) -> list[Any]:
    """Return the batch plans (``legged_terrain.offline.hade``) of the nodes they apply to."""
    from legged_terrain.offline.frog import plan_extractor
    from legged_terrain.offline.hade import plan_estimator

    nodes = {id(node): node for topic in router.routes
             for _, _, node in router.bus.subscribers(topic)}
    plans = []
    for node in nodes.values():
        plan = plan_estimator(node, columns, delivery) or plan_extractor(node, columns, delivery)
        if plan is not None and all(topic in router.routes for topic in plan.handlers):
            plans.append(plan)
    return plans


def _feeder(columns: Any, fed: dict[str, type], copied: list[str], router: SampleRouter,
            writer: BagWriter, reader: BagReader, plans: list[Any],
            malformed: dict[str, int]) -> Any:
    """Return the function that hands row ``r`` of ``columns`` (TopicColumns) on.

    A node with a batch plan among ``plans`` gets the plan's handler instead of its own. A
    copied message that does not decode is left out and counted in ``malformed``, as ``_feed``
    does.
    """
    from legged_terrain.offline.columns import JOINT_STATE

    topic, raw = columns.topic, columns.raw
    if topic not in fed:
        from rclpy.serialization import deserialize_message

        from legged_terrain.ros.generic import message_class

        info = reader.topics[topic]

        def copy(r: int) -> None:
            try:
                # Copied, not processed: still never garbage copied along unreported (a type
                # not installed here counts too, as in _feed).
                deserialize_message(raw[r], message_class(info.msgtype))
            except Exception:  # noqa: BLE001 - a corrupt message is a counted drop
                malformed[topic] = malformed.get(topic, 0) + 1
                return
            if not writer.has_topic(topic):
                writer.add_topic(topic, info.msgtype, info.qos)
            writer.write(topic, int(columns.log_ns[r]), raw[r])
        return copy
    message_type = fed[topic]
    deliver = router.deliver
    route = router.routes.get(topic)
    layout = columns.layout
    if route is None or layout is None:
        return lambda r: deliver(topic, raw[r], message_type)
    handlers, call = list(route[1]), router.bus.call
    subscribers = router.bus.subscribers(topic)
    for plan in plans:
        if topic in plan.handlers:
            at = [node for _, _, node in subscribers].index(plan.node)
            handlers[at] = plan.handlers[topic]
    decoded = columns.decoded.tolist()
    stamps = columns.stamp_ns.tolist()
    if columns.msgtype == JOINT_STATE:
        names = list(layout.names)
        split = layout.positions
        # One flat list: a list per message, made at once, would keep the collector busy.
        width = columns.values.shape[1]
        flat = columns.values.ravel().tolist()

        def joints(r: int) -> None:
            if decoded[r]:
                at = r * width
                call(handlers, stamps[r], list(names), flat[at:at + split],
                     flat[at + split:at + width])
            else:
                deliver(topic, raw[r], message_type)
        return joints
    fx, fy, fz = (columns.values[:, i].tolist() for i in range(3))

    def wrench(r: int) -> None:
        if decoded[r]:
            call(handlers, stamps[r], fx[r], fy[r], fz[r])
        else:
            deliver(topic, raw[r], message_type)
    return wrench


def _feed(reader: BagReader, fed: dict[str, type], copied: list[str], router: SampleRouter,
          writer: BagWriter, bar: Progress | None, method: str, called: float,
          checkpoint: Callable[[], None] | None = None) -> dict[str, Any]:
    """Feed the bag's messages of ``fed`` (topic -> class) to the nodes, copy ``copied``.

    Return the statistics of the loop: ``in``, ``copied``, ``bag_s`` (first to last fed
    message, s), ``setup_s``, ``read_s`` and ``loop_s`` (the whole loop, s).
    """
    clock = time.perf_counter
    started = clock()
    # The bag reader's method (before its `method` keyword exists, 'auto' asks for nothing).
    items = reader.messages(topics=[*fed, *copied],
                            **({'method': method} if method != 'auto' else {}))
    from rclpy.serialization import deserialize_message

    from legged_terrain.ros.generic import message_class

    count = copies = 0
    malformed: dict[str, int] = {}
    first_ns = last_ns = None
    read_s = 0.0
    while True:
        began = clock()
        item = next(items, None)
        read_s += clock() - began
        if item is None:
            break
        count += 1
        if item.topic in fed:
            first_ns = item.timestamp_ns if first_ns is None else first_ns
            last_ns = item.timestamp_ns
            router.deliver(item.topic, item.data, fed[item.topic])
        else:
            topic = reader.topics[item.topic]
            try:
                # Copied, not processed: still never garbage copied along unreported.
                deserialize_message(item.data, message_class(topic.msgtype))
            except Exception:  # noqa: BLE001 - a corrupt message is a counted drop
                malformed[item.topic] = malformed.get(item.topic, 0) + 1
                continue
            if not writer.has_topic(item.topic):
                writer.add_topic(item.topic, topic.msgtype, topic.qos)
            writer.write(item.topic, item.timestamp_ns, item.data)
            copies += 1
        if not count % 1024:
            if bar is not None:
                bar.update(count)
            if checkpoint is not None:
                checkpoint()
    if bar is not None:
        bar.update(count, force=True)
    bag_s = (last_ns - first_ns) / 1e9 if first_ns is not None else 0.0
    return {'in': count, 'copied': copies, 'copy_drops': malformed, 'bag_s': bag_s,
            'setup_s': started - called,
            'read_s': read_s, 'loop_s': clock() - started, 'batched': []}


__all__ = ['COPIED_TOPICS', 'METHODS', 'PARTIAL', 'WALL_STAMPED_TOPICS', 'Progress',
           'clear_stale_outputs', 'commit_output', 'detect_robot', 'discard_output', 'process',
           'process_into', 'stage_output']
