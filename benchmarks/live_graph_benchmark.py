"""Live graph over DDS: throughput and latency per hop, against a bare rclpy hop in the same run.

Per robot (HADE leg at 2 kHz, FROG-I's four legs and eight joints at 500 Hz):

- every processing node of ``graph.launch_plan(robot, 'none')`` runs in its own process, started
  like the launch file starts it (its executable's ``main()``, the plan's ROS arguments and
  config/graph.yaml; use_sim_time as the source contract says: not needed, so off unless
  ``--use-sim-time``, which also makes the source publish /clock), wrapped only to count the
  inputs it takes, time its callbacks that publish, and report its drop counters when it stops;
- three bare rclpy relay processes (the same executor and ``run_node`` as the nodes): one takes
  ``<leg>/foot_wrench`` at the source rate with the nodes' sensor QoS and republishes every
  ``--relay-every``-th sample on ``bench/relay``; one takes ``bench/event_in``, which the source
  publishes every ``--event-period-s`` (the rate of steps and estimates, events QoS), and
  republishes it on ``bench/event_relay``; one takes ``bench/mid_in`` at ``--mid-rate-hz`` and
  republishes every ``--mid-relay-every``-th on ``bench/mid_relay`` (a node that takes
  estimates at 100 Hz and publishes per step, as the HADE gait adapter); each records when it
  took every sample;
- a listener process takes every derived topic, the relays' inputs and outputs and
  /diagnostics;
- this process is the source: it publishes the contract's topics tick by tick at the recorded
  rate (rate 1) and records the CLOCK_MONOTONIC time (shared by all processes) of every
  publication.

The stamp of a derived message is not that of the sample that caused it (a contact is stamped
where its phase began, up to tens of ms before the debounce confirms it; an impedance estimate
and the HADE gait parameters up to 1.5 ms), so the cause of each derived message is found by
running the same nodes over the same stream offline first (``legged_terrain/offline/bus.py``:
every computation is on message time, so the outputs are the live graph's): each derived
message is paired with the source message whose delivery made the node publish it. Latency =
listener receive time - publish time of that source message.

Per hop: the first node of a path (source -> node -> listener) is compared with the sensor-rate
relay hop (source -> relay -> listener: the same two DDS transfers and one Python callback); a
later node (the listener's receipt of its input -> the listener's receipt of its output) with
a bare hop timed the same way (the listener's receipt of a relay's input -> of the relay's
output; the listener takes the relays' inputs for that) of the relay whose input and output
rates are nearest the node's (log distance): how warm the take and the publish paths of a
process are depends on how often they run, and it shows in the figures. The time from the
relay's own take is printed beside it. The latency target is judged on the p50 ratio; the
node's publishing callbacks, timed live and offline (how long before its publish, how long
in that publish call), show how much of a hop is the node's own work.

Run: ``source env.sh && python benchmarks/live_graph_benchmark.py [--robot hade|frog|both]
[--seconds S] [--quick] [--bag PATH]`` (about 5 min for both robots; ``--quick`` about 2).
A hop with fewer than 10 samples (a gait adapter publishes once a step or less) is shown but
not judged; the default durations, and the simulated FROG-I crossing ESBR -> PS4 -> ESBR
(``--frog-substrates``), give every hop at least that.
Prints figures and PASS/FAIL lines; exits 0 even on FAIL (timings are not asserted anywhere).
"""

import argparse
from collections import defaultdict
import json
import os
from pathlib import Path
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_support as support  # noqa: E402
import perfpage  # noqa: E402

from legged_terrain.ros.domain import claim_domain_id  # noqa: E402

LATENCY_RATIO_TARGET = 2.0
MIN_HOP_SAMPLES = 10
"""A hop with fewer samples is shown but not judged: its p50 is not a stable figure."""

_NODE = r"""
import importlib, json, os, sys, time
from rclpy.node import Node
takes, nodes, spent, before, inside, published = {}, [], {}, {}, {}, [False, 0.0, 0.0]
perf = time.perf_counter
original = Node.create_subscription
sensor = [False]   # inside create_sensor_subscription: its handler counts every sample taken
def create_subscription(self, msg_type, topic, callback, *args, **kwargs):
    if all(n is not self for n in nodes):
        nodes.append(self)
    cell = [None]
    count = 0 if sensor[0] else 1
    def counted(message, callback=callback, cell=cell, count=count):
        takes[cell[0]] += count
        published[0] = False
        start = perf()
        result = callback(message)
        if published[0]:
            spent.setdefault(cell[0], []).append(perf() - start)
            before.setdefault(cell[0], []).append(published[1] - start)
            inside.setdefault(cell[0], []).append(published[2])
        return result
    subscription = original(self, msg_type, topic, counted, *args, **kwargs)
    cell[0] = subscription.topic_name
    takes.setdefault(cell[0], 0)
    return subscription
original_publisher = Node.create_publisher
def create_publisher(self, *args, **kwargs):
    publisher = original_publisher(self, *args, **kwargs)
    if publisher.topic_name not in ('/rosout', '/parameter_events', '/diagnostics'):
        def flagged(message, publish=publisher.publish):
            if published[0]:
                return publish(message)
            published[0] = True
            published[1] = perf()
            result = publish(message)
            published[2] = perf() - published[1]
            return result
        publisher.publish = flagged
    return publisher
Node.create_subscription = create_subscription
Node.create_publisher = create_publisher
# A sensor subscription's callback also takes the samples queued behind its own: count those
# in its handler, not per callback (the node modules import the function after this).
from legged_terrain.ros import subscriptions
original_sensor = subscriptions.create_sensor_subscription
def create_sensor_subscription(node, msg_type, topic, handler, *args, **kwargs):
    cell = [None]
    def counted_handler(data, handler=handler, cell=cell):
        takes[cell[0]] += 1
        return handler(data)
    sensor[0] = True
    try:
        subscription = original_sensor(node, msg_type, topic, counted_handler, *args, **kwargs)
    finally:
        sensor[0] = False
    cell[0] = subscription.topic_name
    return subscription
subscriptions.create_sensor_subscription = create_sensor_subscription
module = importlib.import_module(sys.argv[1])
sys.argv = [sys.argv[2]] + sys.argv[3:]
status = module.main()
drops = {}
for node in nodes:
    counter = getattr(node, 'drops', None) or getattr(node, '_drops', None)
    if counter is not None:
        drops.update(counter.counts)
with open(os.environ['LT_BENCH_OUT'], 'w') as out:
    json.dump({'takes': takes, 'drops': drops, 'status': status, 'spent': spent,
               'before': before, 'inside': inside}, out)
sys.exit(status)
"""

_RELAY = r"""
import json, sys, time
from geometry_msgs.msg import WrenchStamped
from rclpy.node import Node
from legged_terrain.ros import qos
from legged_terrain.ros.node_main import run_node
source, target, path, every, kind, name = sys.argv[1:7]
every = int(every)
received, inside = [], []
class Relay(Node):
    def __init__(self):
        super().__init__(name)
        publisher = self.create_publisher(WrenchStamped, target, qos.EVENTS)
        publish, clock, append = publisher.publish, time.monotonic_ns, received.append
        perf = time.perf_counter
        def relay(message):
            append((clock(), message.header.stamp.sec, message.header.stamp.nanosec))
            if len(received) % every == 0:
                start = perf()
                publish(message)
                inside.append(perf() - start)
        self.subscription = self.create_subscription(
            WrenchStamped, source, relay, qos.SENSOR if kind == 'sensor' else qos.EVENTS)
status = run_node(Relay, [])
with open(path, 'w') as out:
    json.dump({'rows': [(t, sec * 1000000000 + nanosec) for t, sec, nanosec in received],
               'publish_s': inside}, out)
sys.exit(status)
"""

_LISTENER = r"""
import importlib, json, struct, sys, time
import rclpy
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from diagnostic_msgs.msg import DiagnosticArray
from legged_terrain.ros import qos
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
spec = json.loads(sys.argv[1])
rclpy.init(args=[])
node = rclpy.create_node('bench_listener')
deep = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5000,
                  reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
rows = []
clock = time.monotonic_ns
unpack = struct.unpack_from
for index, (topic, type_name, kind) in enumerate(spec['topics']):
    package, sub, name = type_name.split('/')
    cls = getattr(importlib.import_module(package + '.' + sub), name)
    def on_data(data, index=index):
        now = clock()
        sec, nanosec = unpack('<iI', data, 4)
        rows.append((index, now, sec * 1000000000 + nanosec))
    node.create_subscription(cls, topic, on_data, qos.SENSOR if kind == 'sensor' else deep,
                             raw=True)
diagnostics = {}
history = []
def on_diagnostics(message):
    for status in message.status:
        history.append((clock(), status.name, next((kv.value for kv in status.values
                                                    if kv.key == 'dropped.total'), '0')))
        level = status.level
        diagnostics[status.name] = {'level': level[0] if isinstance(level, bytes) else level,
                                    'message': status.message,
                                    'values': {kv.key: kv.value for kv in status.values}}
node.create_subscription(DiagnosticArray, '/diagnostics', on_diagnostics, qos.DIAGNOSTICS)
executor = SingleThreadedExecutor()
executor.add_node(node)
try:
    executor.spin()
except (KeyboardInterrupt, ExternalShutdownException):
    pass
finally:
    with open(spec['out'], 'w') as out:
        json.dump({'rows': rows, 'diagnostics': diagnostics, 'history': history}, out)
    executor.shutdown()
    node.destroy_node()
    rclpy.try_shutdown()
"""


def _ms(values) -> str:
    return '/'.join(f'{v:.2f}' if np.isfinite(v) else '-' for v in values)


class Run:
    """One robot's live run: processes, publication, and the records it yields."""

    def __init__(self, robot: str, stream: support.Stream, reference: support.Reference,
                 args: argparse.Namespace, folder: Path) -> None:
        self.robot, self.stream, self.reference, self.args = robot, stream, reference, args
        self.folder = folder
        self.legs = sorted({t.split('/')[1] for t in stream.topics if t.endswith('foot_wrench')},
                           key=lambda leg: stream.topics.index(f'/{leg}/foot_wrench'))
        self.relay_input = f'/{self.legs[0]}/foot_wrench'
        self.derived = sorted(reference.publisher)
        self.listened = [(t, support.derived_type(t), 'events') for t in self.derived]
        wrench = 'geometry_msgs/msg/WrenchStamped'
        # The relays' inputs too: a bare hop is then timed as the nodes' later hops are, from
        # the listener's receipt of the input to its receipt of the output.
        self.listened += [('/bench/relay', wrench, 'events'),
                          ('/bench/event_relay', wrench, 'events'),
                          ('/bench/mid_relay', wrench, 'events'),
                          (self.relay_input, wrench, 'sensor'),
                          ('/bench/event_in', wrench, 'events'),
                          ('/bench/mid_in', wrench, 'events')]
        self.event_every = max(1, round(args.event_period_s * stream.rate_hz))
        self.mid_every = max(1, round(stream.rate_hz / args.mid_rate_hz))

    def start(self, children: support.Children) -> dict[str, int]:
        """Start the node, relay and listener processes; return name -> pid."""
        from legged_terrain import graph

        params = str(graph.default_params_file())
        pids = {}
        for planned in graph.launch_plan(self.robot, 'none'):
            if self.args.only and planned.executable not in self.args.only:
                continue
            args = planned.ros_args(params)
            if self.args.use_sim_time:
                args += ['-p', 'use_sim_time:=true']
            env = dict(os.environ, LT_BENCH_OUT=str(self.folder / f'{planned.name}.json'))
            module = graph.NODES[planned.executable].module
            process = children.start(planned.name, [sys.executable, '-c', _NODE, module,
                                                    planned.executable, *args], env=env)
            pids[planned.name] = process.pid
        pids['bench_relay'] = children.start('bench_relay', [
            sys.executable, '-c', _RELAY, self.relay_input, '/bench/relay',
            str(self.folder / 'relay.json'), str(self.args.relay_every), 'sensor',
            'bench_relay']).pid
        pids['bench_event_relay'] = children.start('bench_event_relay', [
            sys.executable, '-c', _RELAY, '/bench/event_in', '/bench/event_relay',
            str(self.folder / 'event_relay.json'), '1', 'events', 'bench_event_relay']).pid
        pids['bench_mid_relay'] = children.start('bench_mid_relay', [
            sys.executable, '-c', _RELAY, '/bench/mid_in', '/bench/mid_relay',
            str(self.folder / 'mid_relay.json'), str(self.args.mid_relay_every), 'events',
            'bench_mid_relay']).pid
        spec = {'topics': self.listened, 'out': str(self.folder / 'listener.json')}
        pids['bench_listener'] = children.start(
            'bench_listener', [sys.executable, '-c', _LISTENER, json.dumps(spec)]).pid
        return pids

    def expected_subscribers(self) -> dict[str, int]:
        """Topic -> subscribers the source must see before publishing."""
        expected: dict[str, int] = defaultdict(int)
        for inputs in self.reference.subscriptions.values():
            for topic, count in inputs.items():
                expected[topic] += count
        for topic, _, _ in self.listened:
            expected[topic] += 1
        expected[self.relay_input] += 1  # the relay
        expected['/bench/event_in'] += 1  # the event relay
        expected['/bench/mid_in'] += 1  # the mixed-rate relay
        return expected

    def create_publishers(self, node) -> None:
        """Create the source's publishers (before discovery is awaited)."""
        from rosgraph_msgs.msg import Clock

        from legged_terrain.ros import qos

        self.publishers = [node.create_publisher(cls, topic, qos.SENSOR_PUB) for topic, cls
                           in zip(self.stream.topics, self.stream.classes(), strict=True)]
        self.clock_publisher = node.create_publisher(Clock, '/clock', qos.CLOCK)
        from geometry_msgs.msg import WrenchStamped

        self.event_publisher = node.create_publisher(WrenchStamped, '/bench/event_in',
                                                     qos.EVENTS)
        self.publishers.append(self.event_publisher)
        self.mid_publisher = node.create_publisher(WrenchStamped, '/bench/mid_in', qos.EVENTS)
        self.publishers.append(self.mid_publisher)

    def wait_ready(self, node, children: support.Children, timeout_s: float) -> None:
        """Wait until every publisher and subscriber of the run is discovered."""
        expected = self.expected_subscribers()
        publishers = {t: 1 for t in self.derived} | {'/bench/relay': 1, '/bench/event_relay': 1,
                                                      '/bench/mid_relay': 1}
        deadline = time.monotonic() + timeout_s
        while True:
            children.check_alive()
            missing = [f'{t}: {node.count_subscribers(t)}/{n} subscribers'
                       for t, n in expected.items() if node.count_subscribers(t) < n]
            missing += [f'{p.topic_name}: matched {p.get_subscription_count()}/'
                        f'{expected[p.topic_name]} readers' for p in self.publishers
                        if p.get_subscription_count() < expected[p.topic_name]]
            missing += [f'{t}: no publisher' for t, n in publishers.items()
                        if node.count_publishers(t) < n]
            if not missing:
                break
            if time.monotonic() > deadline:
                raise RuntimeError('graph not discovered in time: ' + '; '.join(missing))
            time.sleep(0.1)
        time.sleep(self.args.settle_s)  # endpoint matching between the other processes

    def publish(self, node) -> tuple[np.ndarray, np.ndarray]:
        """Publish the stream at rate 1; return per tick and topic the publish times, ns,
        and per tick the lateness against the schedule, ns."""
        from rclpy.serialization import serialize_message
        from rosgraph_msgs.msg import Clock

        stream = self.stream
        publishers, clock_pub = self.publishers[:len(stream.topics)], self.clock_publisher
        relay_col = stream.topics.index(self.relay_input)
        event_pub, every = self.event_publisher, self.event_every
        mid_pub, mid_every = self.mid_publisher, self.mid_every
        event_sent, mid_sent = [], []
        clocks = []
        for stamp in stream.stamps_ns if self.args.use_sim_time else ():
            message = Clock()
            message.clock.sec, message.clock.nanosec = divmod(stamp, 1_000_000_000)
            clocks.append(serialize_message(message))
        n_ticks, n_topics = len(stream.data), len(stream.topics)
        sent = np.zeros((n_ticks, n_topics), dtype=np.int64)
        late = np.zeros(n_ticks, dtype=np.int64)
        first = stream.stamps_ns[0]
        now = time.monotonic_ns
        sleep = time.sleep
        start = now() + 20_000_000
        for tick, row in enumerate(stream.data):
            target = start + (stream.stamps_ns[tick] - first)
            while True:
                t = now()
                if t >= target:
                    break
                if target - t > 300_000:
                    sleep((target - t - 200_000) * 1e-9)
            late[tick] = t - target
            if clocks:
                clock_pub.publish(clocks[tick])
            for index, data in enumerate(row):
                if data is not None:
                    sent[tick, index] = now()
                    publishers[index].publish(data)
            if tick % every == every // 2 and row[relay_col] is not None:
                event_sent.append((stream.stamps_ns[tick], now()))
                event_pub.publish(row[relay_col])
            if tick % mid_every == 0 and row[relay_col] is not None:
                mid_sent.append((stream.stamps_ns[tick], now()))
                mid_pub.publish(row[relay_col])
        self.event_sent = dict(event_sent)
        self.mid_sent = dict(mid_sent)
        return sent, late


def _relay_floor(what: str, name: str, every: int, by_topic: dict, relay_out: dict,
                 sent: dict[int, int]) -> list[float]:
    """Print the bare hop of relay ``bench_<name>_relay`` (republishing every ``every``-th of
    the inputs the source ``sent``: stamp -> publish time); return what it adds, ms.

    What a hop adds is timed as the nodes' later hops are: the listener's receipt of the
    relay's input to its receipt of the relay's output.
    """
    take = {stamp: t for t, stamp in relay_out['rows']}
    recv = {stamp: t for t, stamp in by_topic[f'/bench/{name}_relay']}
    heard = {stamp: t for t, stamp in by_topic[f'/bench/{name}_in']}
    hop = [(t - sent[s]) / 1e6 for s, t in recv.items() if s in sent]
    added = [(t - heard[s]) / 1e6 for s, t in recv.items() if s in heard]
    take_added = [(t - take[s]) / 1e6 for s, t in recv.items() if s in take]
    print(f'bare rclpy floor {what}: {len(recv)}/{len(sent) // every} relayed, hop '
          f'{_ms(support.percentiles(hop))} ms; a bare hop adds '
          f'{_ms(support.percentiles(added))} ms (listener: output received - input received; '
          f"{_ms(support.percentiles(take_added))} ms from the relay's take; its publish call "
          f'p50 {_publish_ms(relay_out):.2f} ms)')
    return added


def _publish_ms(relay_out: dict) -> float:
    """Return the p50 of a relay's publish calls, ms."""
    return support.percentiles(x * 1e3 for x in relay_out['publish_s'])[0]


def _analyse(run: Run, sent: np.ndarray, late: np.ndarray, listener: dict, relay_out: dict,
             event_out: dict, mid_out: dict, nodes_out: dict[str, dict],
             cpu: dict[str, float], wall_s: float) -> list[bool]:
    stream, reference = run.stream, run.reference
    topics = [t for t, _, _ in run.listened]
    relay_col = stream.topics.index(run.relay_input)
    print(f'source (this process): {stream.messages()} messages'
          f'{" + " + str(len(stream.data)) + " /clock" if run.args.use_sim_time else ""} on '
          f'{len(stream.topics)} topics in {wall_s:.1f} s; tick start behind schedule p50/p99/max '
          f'{_ms(np.percentile(late / 1e6, [50, 99, 100]))} ms')

    # ---- throughput: inputs taken per node and topic, drops
    sent_per_topic = {t: int(np.count_nonzero([row[i] is not None for row in stream.data]))
                      for i, t in enumerate(stream.topics)}
    keeps_up = True
    print('inputs each node took / sent, drops (live; offline reference on the same stream):')
    for name, inputs in reference.subscriptions.items():
        out = nodes_out.get(name.strip('/'), {})
        takes = out.get('takes', {})
        parts = []
        for topic in inputs:
            if topic in sent_per_topic:
                took = takes.get(topic, 0)
                keeps_up &= took == sent_per_topic[topic]
                parts.append(f'{topic} {took}/{sent_per_topic[topic]}')
            else:
                expected = sum(1 for d in reference.derived if d.topic == topic)
                if expected:
                    took = takes.get(topic, 0)
                    keeps_up &= took >= expected
                    parts.append(f'{topic} {took}/{expected}')
        live = out.get('drops', None)
        offline = reference.drops.get(name, {})
        excess = {} if live is None else {k: v - offline.get(k, 0) for k, v in live.items()
                                          if v != offline.get(k, 0)}
        keeps_up &= live is not None and not excess
        diag = listener['diagnostics'].get(name, {}).get('values', {})
        print(f'  {name.strip("/"):<28} {", ".join(parts) or "-"}; drops '
              f'{live if live is not None else "(no report)"} (offline {offline}); '
              f'/diagnostics dropped.total {diag.get("dropped.total", "-")}; '
              f'CPU {100 * cpu.get(name.strip("/"), 0) / wall_s:.0f} % of a core; RSS '
              + '{:.1f} -> {:.1f} MB'.format(*run.rss.get(name.strip('/'), (0.0, 0.0))))
    start_ns = int(sent[sent > 0].min())
    for name in reference.subscriptions:
        seen, when = 0, []
        for t_ns, status, total in listener.get('history', []):
            if status == name and int(total) > seen:
                when.append(f'{int(total) - seen} by {(t_ns - start_ns) / 1e9:.1f} s')
                seen = int(total)
        if when:
            print(f'  {name.strip("/")} drops reported on /diagnostics (stream time): '
                  + ', '.join(when[:12]) + (' ...' if len(when) > 12 else ''))
    print(f'  bench_relay CPU {100 * cpu.get("bench_relay", 0) / wall_s:.0f} %, bench_event_relay '
          f'{100 * cpu.get("bench_event_relay", 0) / wall_s:.0f} %, bench_mid_relay '
          f'{100 * cpu.get("bench_mid_relay", 0) / wall_s:.0f} %, bench_listener '
          f'{100 * cpu.get("bench_listener", 0) / wall_s:.0f} %, source '
          f'{100 * cpu.get("source", 0) / wall_s:.0f} %; load average '
          f'{", ".join(f"{x:.2f}" for x in os.getloadavg())} on {os.cpu_count()} cores')

    # ---- listener rows by topic
    by_topic: dict[str, list[tuple[int, int]]] = defaultdict(list)
    for index, t_ns, stamp in listener['rows']:
        by_topic[topics[index]].append((t_ns, stamp))
    direct = {stamp: t for t, stamp in relay_out['rows']}
    relay = {stamp: t for t, stamp in by_topic['/bench/relay']}
    n_relay = sent_per_topic[run.relay_input]
    relayed = n_relay // run.args.relay_every
    pub_relay = {stream.stamps_ns[i]: int(sent[i, relay_col]) for i in range(len(stream.data))}
    floor0 = np.array([(t - pub_relay[s]) / 1e6 for s, t in direct.items() if s in pub_relay])
    floor1 = np.array([(t - pub_relay[s]) / 1e6 for s, t in relay.items() if s in pub_relay])
    floor_take = np.array([(t - direct[s]) / 1e6 for s, t in relay.items() if s in direct])
    heard = {stamp: t for t, stamp in by_topic[run.relay_input]}
    floor_add = np.array([(t - heard[s]) / 1e6 for s, t in relay.items() if s in heard])
    print(f'bare rclpy floor on {run.relay_input} ({n_relay} samples): the relay took '
          f'{len(direct)} (one transfer, p50/p95/p99 {_ms(support.percentiles(floor0))} ms); '
          f'relay hop (source -> relay -> listener, every {run.args.relay_every}th) '
          f'{len(relay)}/{relayed} received, '
          f'{_ms(support.percentiles(floor1))} ms; a bare hop adds '
          f'{_ms(support.percentiles(floor_add))} ms (listener: relay output received - relay '
          f"input received; {_ms(support.percentiles(floor_take))} ms from the relay's take; "
          f'its publish call p50 {_publish_ms(relay_out):.2f} ms)')
    event_rate = run.stream.rate_hz / run.event_every
    event_add = _relay_floor(f'at event rate ({event_rate:.1f} Hz on /bench/event_in, '
                             'events QoS)', 'event', 1, by_topic, event_out, run.event_sent)
    mid_in_rate = run.stream.rate_hz / run.mid_every
    mid_out_rate = mid_in_rate / run.args.mid_relay_every
    mid_add = _relay_floor(f'at mixed rates ({mid_in_rate:.0f} Hz in on /bench/mid_in, every '
                           f'{run.args.mid_relay_every}th out: {mid_out_rate:.1f} Hz, events '
                           'QoS)', 'mid', run.args.mid_relay_every, by_topic, mid_out,
                           run.mid_sent)

    # ---- derived messages: live receive time per offline message
    offline_index = {(d.topic, d.stamp_ns, d.ordinal): i for i, d in enumerate(reference.derived)}
    received = {}
    unmatched: dict[str, int] = defaultdict(int)
    for topic in run.derived:
        counts: dict[int, int] = defaultdict(int)
        for t_ns, stamp in by_topic[topic]:
            key = (topic, stamp, counts[stamp])
            counts[stamp] += 1
            if key in offline_index:
                received[offline_index[key]] = t_ns
            else:
                unmatched[topic] += 1
    # upstream message of each derived message: the latest one with the same cause before it
    upstream_of: dict[int, int] = {}
    last_by_cause: dict[tuple[str, int, int], int] = {}
    for i, d in enumerate(reference.derived):
        up = reference.upstream.get(d.topic)
        if up is not None and (up, d.tick, d.source) in last_by_cause:
            upstream_of[i] = last_by_cause[(up, d.tick, d.source)]
        last_by_cause[(d.topic, d.tick, d.source)] = i

    def depth(topic: str) -> int:
        up = reference.upstream.get(topic)
        return 1 if up is None else 1 + depth(up)

    print('derived topic (nodes on the path): received / offline, latency from the causing '
          'source message p50/p95/p99 ms, per node')
    ok_latency = True
    not_judged = []
    hops: dict[str, list[float]] = defaultdict(list)
    for topic in run.derived:
        lat = []
        expected = [i for i, d in enumerate(reference.derived) if d.topic == topic and d.tick >= 0]
        for i in expected:
            d = reference.derived[i]
            if i in received:
                lat.append((received[i] - int(sent[d.tick, d.source])) / 1e6)
                if i in upstream_of and upstream_of[i] in received:
                    hops[topic].append((received[i] - received[upstream_of[i]]) / 1e6)
                elif reference.upstream.get(topic) is None:
                    hops[topic].append(lat[-1])
        n = depth(topic)
        extra = f', {unmatched[topic]} not in the offline output' if unmatched[topic] else ''
        p = support.percentiles(lat)
        print(f'  {topic:<20} ({n}) {len(lat)}/{len(expected)}{extra}: {_ms(p)} ms; per node '
              f'{_ms([x / n for x in p])} ms')
        keeps_up &= len(lat) == len(expected)
    floor_first = support.percentiles(floor1)
    # Later hops: the bare hop whose (input rate, output rate) is nearest the node's. How warm
    # the take and the publish paths are depends on their rates, and it shows in the figures.
    floors_next = {(stream.rate_hz, stream.rate_hz / run.args.relay_every):
                   support.percentiles(floor_add),
                   (event_rate, event_rate): support.percentiles(event_add),
                   (mid_in_rate, mid_out_rate): support.percentiles(mid_add)}
    print('per hop (node: its own latency p50/p95/p99 ms vs the bare hop measured the same way, '
          'ratio p50, p95; the node callbacks that publish, live and offline):')
    for topic in run.derived:
        if not hops[topic]:
            print(f'  {reference.publisher[topic].strip("/"):<28} -> {topic}: no sample')
            continue
        first = reference.upstream.get(topic) is None
        if first:
            floor, rate_note = floor_first, f'{stream.rate_hz:.0f} Hz'
        else:
            rate = sum(1 for d in reference.derived
                       if d.topic == reference.upstream[topic]) / stream.duration_s
            out_rate = sum(1 for d in reference.derived if d.topic == topic) / stream.duration_s
            nearest = min(floors_next, key=lambda r: (
                abs(np.log(max(rate, 1e-3) / r[0])) + abs(np.log(max(out_rate, 1e-3) / r[1]))))
            floor = floors_next[nearest]
            rate_note = (f'input {rate:.1f} Hz, output {out_rate:.1f} Hz: floor at '
                         f'{nearest[0]:g} Hz in, {nearest[1]:g} Hz out')
        mine = support.percentiles(hops[topic])
        compute = support.percentiles(d.compute_s * 1e3 for d in reference.derived
                                      if d.topic == topic and d.tick >= 0)
        publisher = reference.publisher[topic].strip('/')
        live_spent = _callback_ms(nodes_out.get(publisher, {}), 'spent', reference, topic,
                                  stream.topics)
        live_before = _callback_ms(nodes_out.get(publisher, {}), 'before', reference, topic,
                                   stream.topics)
        live_inside = _callback_ms(nodes_out.get(publisher, {}), 'inside', reference, topic,
                                   stream.topics)
        ratio = [m / f if f > 0 else float('inf') for m, f in zip(mine, floor, strict=True)]
        if len(hops[topic]) >= MIN_HOP_SAMPLES:
            ok_latency &= ratio[0] <= LATENCY_RATIO_TARGET
        else:
            not_judged.append(f'{reference.publisher[topic].strip("/")} (n={len(hops[topic])})')
        what = ('source -> node -> listener vs relay hop' if first else
                f'{reference.upstream[topic]} received -> {topic} received vs what a hop adds')
        what += f'; {rate_note}'
        if len(hops[topic]) < MIN_HOP_SAMPLES:
            what += '; few samples: the p50 is not a stable figure, not judged'
        print(f'  {reference.publisher[topic].strip("/"):<28} -> {topic:<18} n={len(hops[topic])}:'
              f' {_ms(mine)} vs {_ms(floor)} ms, ratio {ratio[0]:.2f}, {ratio[1]:.2f}; publishing '
              f'callback p50 {support.percentiles(live_spent)[0]:.2f} ms live '
              f'({support.percentiles(live_before)[0]:.2f} of it before its publish, '
              f'{support.percentiles(live_inside)[0]:.2f} in that publish call), '
              f'{compute[0]:.2f} offline ({what})')
    lag_ms = float(np.max(late)) / 1e6
    if lag_ms > 5.0 or len(direct) < n_relay:
        print(f'NOTE: the machine was short of CPU during this run: the source fell up to '
              f'{lag_ms:.0f} ms behind its schedule (then publishes the backlog at once) and the '
              f'bare relay took {len(direct)}/{n_relay}; drops and tail latencies include that')
    print(f'TARGET {run.robot}: keeps up at {stream.rate_hz:.0f} Hz with no dropped input: '
          f'{"PASS" if keeps_up else "FAIL"}')
    judged = sum(1 for topic in run.derived if len(hops[topic]) >= MIN_HOP_SAMPLES)
    verdict = 'PASS' if ok_latency else 'FAIL'
    if not judged:
        verdict, ok_latency = 'NOT JUDGED', False
    if not_judged:
        verdict += (f' over the {judged} hops with at least {MIN_HOP_SAMPLES} samples; not '
                    f'judged: {", ".join(not_judged)} (run longer: --seconds)')
    print(f'TARGET {run.robot}: latency added per hop <= {LATENCY_RATIO_TARGET:.0f}x the bare '
          f'rclpy hop (p50): {verdict}')
    return [keeps_up, ok_latency]


def _callback_ms(node_out: dict, key: str, reference, topic: str,
                 source_topics) -> list[float]:
    """Return a node's timed publishing callbacks for ``topic``'s input, ms.

    ``key`` 'spent' is the whole callback, 'before' the part before its first publish,
    'inside' that first publish call.
    """
    timed = node_out.get(key, {})
    upstream = reference.upstream.get(topic)
    if upstream is None:  # callbacks of its source topics
        return [x * 1e3 for t, xs in timed.items() if t in source_topics for x in xs]
    return [x * 1e3 for x in timed.get(upstream, [])]


def run_robot(robot: str, args: argparse.Namespace) -> list[bool]:
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    # Long enough for 10 samples of the hops that publish once a step or less (gait adapters).
    seconds = args.seconds or {'hade': 60.0, 'frog': 90.0}[robot] * (0.4 if args.quick else 1)
    started = time.monotonic()
    # FROG-I crosses substrates: its gait adapter publishes when the set-points change, so a
    # walk on one substrate gives it too few samples to judge its hop.
    names = args.frog_substrates.split(',') if robot == 'frog' and not args.bag else []
    switches = [(seconds * i / len(names), name) for i, name in enumerate(names)][1:]
    stream = support.build_stream(robot, seconds, bag=args.bag if args.bag else None,
                                  switches=switches)
    reference = support.offline_reference(robot, stream, only=args.only)
    what = ('bag ' + args.bag if args.bag else 'its simulator'
            + (f' on {" -> ".join(names)} in equal parts' if names else ''))
    print(f'\n== {robot}: {stream.duration_s:.1f} s of {what} at {stream.rate_hz:.0f} Hz, '
          f'{len(stream.topics)} source topics; {len(reference.subscriptions)} nodes, one process '
          f'each; ROS_DOMAIN_ID {os.environ["ROS_DOMAIN_ID"]}; executor '
          f'{os.environ.get("LEGGED_TERRAIN_EXECUTOR", "events")} '
          f'(stream and offline reference prepared in {time.monotonic() - started:.1f} s)')
    with tempfile.TemporaryDirectory() as folder, support.Children() as children:
        run = Run(robot, stream, reference, args, Path(folder))
        pids = run.start(children)
        context = rclpy.Context()
        rclpy.init(context=context, args=[], signal_handler_options=SignalHandlerOptions.NO)
        try:
            node = rclpy.create_node('bench_source', context=context)
            run.create_publishers(node)
            run.wait_ready(node, children, args.discovery_timeout_s)
            cpu0 = {name: support.cpu_s(pid) for name, pid in pids.items()}
            rss0 = {name: support.rss_kb(pid) for name, pid in pids.items()}
            cpu0['source'] = support.cpu_s(os.getpid())
            t0 = time.monotonic()
            sent, late = run.publish(node)
            wall = time.monotonic() - t0
            cpu = {name: support.cpu_s(pid) - cpu0[name] for name, pid in pids.items()}
            rss = {name: (rss0[name] / 1024, support.rss_kb(pid) / 1024)
                   for name, pid in pids.items()}
            cpu['source'] = support.cpu_s(os.getpid()) - cpu0['source']
            time.sleep(args.drain_s)
            children.check_alive()
            children.stop(['bench_listener'])
            children.stop()
            node.destroy_node()
        finally:
            rclpy.try_shutdown(context=context)
        listener = json.loads((Path(folder) / 'listener.json').read_text())
        relay_out = json.loads((Path(folder) / 'relay.json').read_text())
        event_out = json.loads((Path(folder) / 'event_relay.json').read_text())
        mid_out = json.loads((Path(folder) / 'mid_relay.json').read_text())
        nodes_out = {}
        for name in pids:
            path = Path(folder) / f'{name}.json'
            if path.is_file():
                nodes_out[name] = json.loads(path.read_text())
    run.rss = rss
    return _analyse(run, sent, late, listener, relay_out, event_out, mid_out, nodes_out, cpu,
                    wall)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n', 1)[0])
    parser.add_argument('--robot', choices=('hade', 'frog', 'both'), default='both')
    parser.add_argument('--seconds', type=float, default=0.0,
                        help='message time streamed per robot (default HADE 60 s, FROG 90 s)')
    parser.add_argument('--quick', action='store_true', help='0.4 of the default durations')
    parser.add_argument('--bag', help='stream this bag instead of the simulator (one robot)')
    parser.add_argument('--relay-every', type=int, default=10,
                        help='the bare relay takes every sample and republishes every N-th '
                             '(HADE: 200 Hz out, as the impedance estimates), default 10')
    parser.add_argument('--event-period-s', type=float, default=0.5,
                        help='period of the event-rate bare relay (the rate of step features '
                             'and terrain estimates), s')
    parser.add_argument('--mid-rate-hz', type=float, default=100.0,
                        help='input rate of the mixed-rate bare relay (HADE: the impedance '
                             'estimates the gait adapter takes), Hz')
    parser.add_argument('--mid-relay-every', type=int, default=50,
                        help='the mixed-rate relay republishes every N-th (2 Hz out by default, '
                             'as a gait adapter publishing per step)')
    parser.add_argument('--frog-substrates', default='ESBR,PS4,ESBR',
                        help='substrates the simulated FROG-I walks across, in equal parts of '
                             'the run (comma-separated), default ESBR,PS4,ESBR')
    parser.add_argument('--only', type=lambda text: text.split(','),
                        help='start only these nodes (comma-separated executables), to diagnose')
    parser.add_argument('--use-sim-time', action='store_true',
                        help='start the nodes with use_sim_time:=true (diagnostics on /clock)')
    parser.add_argument('--settle-s', type=float, default=2.0,
                        help='wait after discovery before publishing, s')
    parser.add_argument('--drain-s', type=float, default=2.5,
                        help='wait after the stream for the last outputs and diagnostics, s')
    parser.add_argument('--discovery-timeout-s', type=float, default=60.0)
    args = parser.parse_args(argv)
    if args.bag and args.robot == 'both':
        parser.error('--bag needs --robot hade or --robot frog')
    claim_domain_id()
    support.terminate_on_sigterm()
    results = []
    try:
        for robot in (('hade', 'frog') if args.robot == 'both' else (args.robot,)):
            results += run_robot(robot, args)
    except KeyboardInterrupt:
        print('interrupted: every child process stopped', file=sys.stderr)
        return 130
    except RuntimeError as error:
        print(f'FAILED: {error}', file=sys.stderr)
        return 1
    print(f'\nall targets: {"PASS" if all(results) else "FAIL"} (timings vary with the load of '
          'the machine: compare the ratios, not the milliseconds)')
    return 0


if __name__ == '__main__':
    with perfpage.recorded('live-graph',
                           'Live graph over DDS (`benchmarks/live_graph_benchmark.py`)'):
        sys.exit(main())
