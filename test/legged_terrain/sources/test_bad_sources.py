"""The graph's nodes on sources that misbehave: a source that restarts (a bag replayed again),
one that stops and comes back later, and a bag that ends in the middle of a step.

The real processing nodes of each robot (``graph.build_processing``) run on the in-process bus
or through ``legged-terrain process``; what they publish is checked against what the same nodes
give on the untouched data.
"""

import math
from pathlib import Path

import pytest
from support.bags import read_records, write_records

from legged_terrain import graph
from legged_terrain.bag import bagio

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parents[3]
BAGS = ROOT / 'bags'
S = 1_000_000_000


def _fields(message) -> dict:
    from legged_terrain.ros.generic import flatten

    return {key: ('nan' if isinstance(value, float) and math.isnan(value) else value)
            for key, value in flatten(message).items()}


class Graph:
    """A robot's processing nodes on the in-process bus, recording what they publish."""

    def __init__(self, robot: str) -> None:
        import rclpy
        from rclpy.context import Context

        from legged_terrain.offline.bus import InProcessBus

        self.context = Context()
        rclpy.init(context=self.context, args=['--ros-args', '--log-level', 'error'])
        self.out: list[tuple[str, dict]] = []
        self.bus = InProcessBus(on_publish=lambda p: self.out.append((p.topic, p.message)))
        with self.bus.capturing():
            self.nodes = graph.build_processing(robot, context=self.context)
        for node in self.nodes:
            self.bus.attach(node)

    def feed(self, topics: dict, messages: list) -> list[tuple[str, dict]]:
        """Inject the messages the nodes subscribe to; return what they published meanwhile."""
        from rclpy.serialization import deserialize_message

        from legged_terrain.ros.generic import message_class

        wanted = self.bus.subscribed_topics()
        classes = {name: message_class(topic.msgtype) for name, topic in topics.items()}
        start = len(self.out)
        for topic, _, data in messages:
            if topic in wanted:
                self.bus.inject(topic, deserialize_message(data, classes[topic]), data)
        return [(topic, _fields(message)) for topic, message in self.out[start:]]

    def node(self, suffix: str):
        return next(n for n in self.nodes if n.get_name().endswith(suffix))

    def close(self) -> None:
        import rclpy

        graph.destroy(self.nodes)
        rclpy.try_shutdown(context=self.context)


@pytest.fixture
def graphs():
    made: list[Graph] = []
    yield lambda robot: made.append(Graph(robot)) or made[-1]
    for g in made:
        g.close()


@pytest.mark.parametrize('robot, bag, restarted', [
    ('hade', 'hade_rigid', ('contact_detector', 'impedance_estimator')),
    ('frog', 'frog_ps3', ('contact_detector', 'impedance_estimator', 'feature_extractor',
                          'substrate_classifier'))])
def test_a_restarted_source_is_processed_again_as_the_first_time(graphs, robot, bag, restarted):
    # The same bag twice in a row, as bag_replay with loop:=true or a restarted simulator gives:
    # the stamps jump back to the start. Every node starts afresh and the second run gives what
    # the first gave (before, every sample of the second run was dropped as stamp_backwards).
    g = graphs(robot)
    topics, messages = read_records(BAGS / bag)
    first = g.feed(topics, messages)
    second = g.feed(topics, messages)
    derived = {'hade': {'/hade/contact', '/hade/impedance'},
               'frog': {'/rf/contact', '/lh/contact', '/step_features', '/terrain/estimate'}}
    kinds = {topic for topic, _ in first}
    assert derived[robot] <= kinds
    same = [(t, m) for t, m in second if t in derived[robot]]
    assert same == [(t, m) for t, m in first if t in derived[robot]]
    for name in restarted:
        node = g.node(name)
        assert node.drops.events == {'source_restart': 1}
        assert 'stamp_backwards' not in node.drops.counts


def test_a_restart_during_a_contact_ends_it_truncated(graphs):
    g = graphs('hade')
    topics, messages = read_records(BAGS / 'hade_rigid')
    touchdown = _contact_window(g, topics, messages)[0]
    g2 = graphs('hade')
    cut = [m for m in messages if m[1] < touchdown + S // 4]
    g2.feed(topics, cut)
    restart = g2.feed(topics, messages)
    impedance = [m for t, m in restart if t == '/hade/impedance']
    # The contact open when the source restarted is ended, TRUNCATED and saying why, with the
    # estimate of the quarter second seen (rigid ground, 3113 N/m) ...
    assert impedance[0]['status'] == 3
    assert impedance[0]['reason'] == 'the source restarted during the contact'
    assert impedance[0]['stiffness_n_per_m'] == pytest.approx(3113.0, rel=0.1)
    # ... and the new run is identified as usual.
    assert [m['status'] for m in impedance].count(1) == 1


def test_a_far_future_stamp_during_a_contact_is_dropped_and_the_contact_goes_on(graphs):
    # One foot force mid-contact carries the latest stamp a message can hold (a corrupt clock
    # field): it is dropped as a glitch, nothing is reset, and the contact is identified as
    # without it (one force sample fewer).
    import struct

    topics, messages = read_records(BAGS / 'hade_rigid')
    clean = [m for t, m in graphs('hade').feed(topics, messages)
             if t == '/hade/impedance' and m['status'] == 1]
    assert len(clean) == 1
    touchdown, liftoff = round(clean[0]['touchdown_stamp'] * S), round(clean[0]['header.stamp']
                                                                       * S)
    middle = next(i for i, m in enumerate(messages)
                  if m[0] == '/hade/foot_wrench' and m[1] >= (touchdown + liftoff) // 2)
    topic, log_ns, data = messages[middle]
    glitch = bytearray(data)
    struct.pack_into('<iI', glitch, 4, 2**31 - 1, 999_999_999)   # header.stamp after the CDR
    messages[middle] = (topic, log_ns, bytes(glitch))             # encapsulation header
    g = graphs('hade')
    out = g.feed(topics, messages)
    ends = [m for t, m in out if t == '/hade/impedance' and m['status'] != 0]
    assert [m['status'] for m in ends] == [1]                     # one contact, FINAL
    assert ends[0]['stiffness_n_per_m'] == pytest.approx(clean[0]['stiffness_n_per_m'],
                                                         rel=1e-3)
    for name in ('contact_detector', 'impedance_estimator'):
        node = g.node(name)
        assert node.drops.counts.get('future_stamp') == 1, node.drops.counts
        assert 'source_restart' not in node.drops.events


def _contact_window(g: Graph, topics: dict, messages: list) -> tuple[int, int]:
    """Return (touchdown, lift-off) stamps of the identified contact of a HADE bag."""
    out = g.feed(topics, messages)
    final = [m for t, m in out if t == '/hade/impedance' and m['status'] == 1]
    assert len(final) == 1
    return round(final[0]['touchdown_stamp'] * S), round(final[0]['header.stamp'] * S)


def test_a_bag_that_ends_mid_step(graphs, tmp_path):
    from legged_terrain.offline import process

    topics, messages = read_records(BAGS / 'hade_rigid')
    touchdown, liftoff = _contact_window(graphs('hade'), topics, messages)
    cut = write_records(tmp_path / 'cut', topics,
                 [m for m in messages if m[1] < (touchdown + liftoff) // 2])
    stats = process(str(cut), str(tmp_path / 'out'), progress=False)
    assert stats['in'] > 0
    # The processing says what the bag ended in the middle of, and publishes its estimate.
    assert stats['open_at_end'] == {'hade_impedance_estimator': [
        'hade: the contact of step 1 was under way: truncated (data ended before lift-off)']}
    with bagio.BagReader(tmp_path / 'out') as reader:
        out = [(m.topic, m.decoded) for m in reader.messages(decode=True)]
    impedance = [m for t, m in out if t == '/hade/impedance']
    contact = [m for t, m in out if t == '/hade/contact']
    gait = [m for t, m in out if t == '/gait/parameters']
    # The step was under way: provisional estimates, then one TRUNCATED (never FINAL from half a
    # step) with the estimate of the half seen, near the rigid ground's 3113 N/m.
    assert impedance and all(m.status == 0 for m in impedance[:-1])
    last = impedance[-1]
    assert last.status == last.STATUS_TRUNCATED and last.reason == 'data ended before lift-off'
    assert last.stiffness_n_per_m == pytest.approx(3113.0, rel=0.1)
    assert contact[-1].phase in (2, 3)  # COLLIDING or STANCE: the bag ended in contact
    # The gait adapter published its safe default and nothing else: no FINAL estimate came.
    assert gait and all(math.isfinite(m.leg_stiffness_n_per_m[0]) for m in gait)
    assert gait[-1].mode == 1  # MODE_SAFE_DEFAULT


def test_a_source_that_stops_and_comes_back_later(graphs):
    # FROG-I's link drops for 0.35 s in the middle of the walk and comes back (stamps go on).
    # The step window open across the silence lacks samples: dropped and counted. A foot that
    # landed during the silence cannot be dated: no window for it, counted too. The windows
    # after it are classified as before.
    g = graphs('frog')
    topics, messages = read_records(BAGS / 'frog_ps3')
    full = [m for t, m in g.feed(topics, messages) if t == '/step_features']
    g2 = graphs('frog')
    out = g2.feed(topics, [m for m in messages if not 2.6 * S <= m[1] < 2.95 * S])
    features = [m for t, m in out if t == '/step_features']

    def same(m):  # the undated touchdown still counts as a step of its leg
        return {k: v for k, v in m.items() if k != 'step_index'}

    assert [same(m) for m in features] == [same(m) for m in full[1:]]
    terrain = [m for t, m in out if t == '/terrain/estimate' and m['status'] == 0]
    assert [m['label'] for m in terrain] == ['PS3', 'PS3']
    extractor = g2.node('feature_extractor')
    assert extractor.drops.counts == {'window_incomplete': 1, 'touchdown_in_input_gap': 1}
    assert extractor.drops.events == {}  # a pause is no restart


@pytest.mark.parametrize('robot, bag', [('hade', 'hade_rigid'), ('frog', 'frog_ps3')])
def test_stamps_before_the_epoch_stop_no_node(graphs, robot, bag):
    # A source whose clock runs before 1970 (negative header stamps): every node keeps running.
    # The contact detectors (which need stamps from 0 on) count every sample as negative_stamp;
    # so does the FROG-I feature extractor: no message can carry a stamp before 1970.
    import struct

    g = graphs(robot)
    topics, messages = read_records(BAGS / bag)
    shift = messages[-1][1] + S
    moved = []
    for topic, stamp, data in messages:
        data = bytearray(data)
        if topic.endswith(('foot_wrench', 'joint_states', 'joint_commands')):
            sec, nanosec = struct.unpack_from('<iI', data, 4)
            struct.pack_into('<iI', data, 4, *divmod(sec * S + nanosec - shift, S))
        moved.append((topic, stamp, bytes(data)))
    out = g.feed(topics, moved)
    wrenches = sum(1 for topic, _, _ in messages if topic.endswith('foot_wrench'))
    assert g.node('contact_detector').drops.counts == {'negative_stamp': wrenches}
    if robot == 'hade':  # both of its inputs
        assert g.node('impedance_estimator').drops.counts == {'negative_stamp': 2 * wrenches}
    if robot == 'frog':  # every sensor message, and no window stamped before the epoch
        sensors = sum(1 for topic, _, _ in messages
                      if topic.endswith(('foot_wrench', 'joint_states', 'joint_commands')))
        assert g.node('feature_extractor').drops.counts == {'negative_stamp': sensors}
        assert not any(topic == '/step_features' for topic, _ in out)
