"""bag_replay over real rclpy/DDS: contract bags written in tmp_path and real rosbag2 bags."""

import shutil
import time

import pytest

pytestmark = pytest.mark.ros

REAL = 'rosbag2-real'


def lossless():
    """Reliable KEEP_ALL: with wait_for_graph the replay can never overrun such a reader."""
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(history=HistoryPolicy.KEEP_ALL, depth=1,
                      reliability=ReliabilityPolicy.RELIABLE)


@pytest.fixture()
def replay_rig(rclpy_context):
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter

    from legged_terrain.sources.bag_replay import BagReplay

    made = []

    def make(bag, subscriptions=(), **params):
        sink = Node('replay_sink', context=rclpy_context)
        received = {}
        for topic, cls, profile in subscriptions:
            received[topic] = []
            sink.create_subscription(cls, topic, received[topic].append, profile)
        executor = SingleThreadedExecutor(context=rclpy_context)
        executor.add_node(sink)
        overrides = [Parameter('bag', value=str(bag))]
        overrides += [Parameter(k, value=v) for k, v in params.items()]
        replay = BagReplay(context=rclpy_context, parameter_overrides=overrides)
        executor.add_node(replay)
        made.append((executor, replay, sink))
        return executor, replay, received

    yield make
    for executor, replay, sink in made:
        replay.stop()
        executor.shutdown()
        replay.destroy_node()
        sink.destroy_node()


def _contract_subscriptions(legs):
    from geometry_msgs.msg import WrenchStamped
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState


    subs = [('joint_states', JointState, lossless()),
            ('joint_commands', JointState, lossless()),
            ('/clock', Clock, lossless())]
    subs += [(f'{leg}/foot_wrench', WrenchStamped, lossless()) for leg in legs]
    return subs


@pytest.mark.parametrize('storage, ack_window', [('mcap', 1), ('sqlite3', 1), ('mcap', 40)])
def test_replay_in_wait_mode_delivers_every_message_with_recorded_stamps(
        tmp_path, replay_rig, spin_until, write_contract_bag, storage, ack_window):
    from legged_terrain.sources.emulator import pattern_samples
    from legged_terrain.sources.telemetry import HADE_LAYOUT

    samples = list(pattern_samples(HADE_LAYOUT, 0.1))
    bag = write_contract_bag(tmp_path / 'bag', HADE_LAYOUT, samples, storage)
    executor, replay, got = replay_rig(bag, _contract_subscriptions(['hade']),
                                       wait_for_graph=True, ack_window=ack_window)
    assert spin_until(executor, replay.done.is_set)
    assert spin_until(executor, lambda: all(
        len(got[t]) >= len(samples) for t in ('hade/foot_wrench', 'joint_states', 'joint_commands',
                                              '/clock')))
    assert replay.ack_timeouts == 0 and replay.ticks == len(samples)
    assert len(got['joint_states']) == len(samples) == len(got['joint_commands'])
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in got['joint_states']]
    assert stamps == [s.stamp_ns for s in samples]
    assert list(got['hade/foot_wrench'][7].wrench.force.__slots__)
    assert got['hade/foot_wrench'][7].wrench.force.z == samples[7].force[0, 2]
    assert got['joint_states'][3].position.tolist() == samples[3].position.tolist()
    clock = [c.clock.sec * 10**9 + c.clock.nanosec for c in got['/clock']]
    assert clock == stamps
    assert replay.state == 'finished'


def test_replay_rate_offset_topics_and_remap(tmp_path, replay_rig, spin_until,
                                              write_contract_bag):
    from sensor_msgs.msg import JointState

    from legged_terrain.sources.emulator import pattern_samples
    from legged_terrain.sources.telemetry import HADE_LAYOUT

    samples = list(pattern_samples(HADE_LAYOUT, 0.2))
    bag = write_contract_bag(tmp_path / 'bag', HADE_LAYOUT, samples)
    executor, replay, got = replay_rig(
        bag, [('replayed/joint_states', JointState, lossless()),
              ('joint_commands', JointState, lossless())],
        rate=4.0, start_offset_s=0.1, topics=['/joint_states'],
        remap=['/joint_states:=replayed/joint_states'], wait_for_graph=True)
    assert spin_until(executor, replay.done.is_set)
    expected = [s.stamp_ns for s in samples if s.stamp_ns >= samples[0].stamp_ns + 10**8]
    assert spin_until(executor, lambda: len(got['replayed/joint_states']) == len(expected))
    first = got['replayed/joint_states'][0].header.stamp
    assert first.sec * 10**9 + first.nanosec == expected[0]
    assert got['joint_commands'] == []


def test_replay_loops(tmp_path, replay_rig, spin_until, write_contract_bag):
    from sensor_msgs.msg import JointState

    from legged_terrain.sources.emulator import pattern_samples
    from legged_terrain.sources.telemetry import FROG_LAYOUT

    samples = list(pattern_samples(FROG_LAYOUT, 0.02))
    bag = write_contract_bag(tmp_path / 'bag', FROG_LAYOUT, samples)
    executor, replay, got = replay_rig(
        bag, [('joint_states', JointState, lossless())], loop=True, rate=10.0)
    assert spin_until(executor, lambda: replay.loops >= 2)
    assert spin_until(executor, lambda: len(got['joint_states']) >= 2 * len(samples))
    replay.stop()
    stamps = [m.header.stamp.nanosec for m in got['joint_states']]
    assert stamps[len(samples)] == stamps[0]  # the second pass starts again


def test_ground_truth_is_republished_latched(tmp_path, replay_rig, spin_until,
                                             write_contract_bag):
    from legged_terrain_msgs.msg import TerrainGroundTruth

    from legged_terrain.ros import qos
    from legged_terrain.sources.emulator import pattern_samples
    from legged_terrain.sources.telemetry import HADE_LAYOUT

    samples = list(pattern_samples(HADE_LAYOUT, 0.01))
    truth = dict(label='sand', stiffness_n_per_m=1181.0, damping_n_s_per_m=float('nan'))
    bag = write_contract_bag(tmp_path / 'bag', HADE_LAYOUT, samples, ground_truth=truth)
    executor, replay, _ = replay_rig(bag, (), wait_for_subscribers=0, rate=10.0)
    assert spin_until(executor, replay.done.is_set)
    # A subscriber that joins after playback still gets the ground truth.
    late = []
    from rclpy.node import Node
    node = Node('late_joiner', context=replay.context)
    node.create_subscription(TerrainGroundTruth, 'ground_truth/terrain', late.append,
                             qos.LATCHED)
    executor.add_node(node)
    assert spin_until(executor, lambda: len(late) == 1)
    assert late[0].label == 'sand'
    executor.remove_node(node)
    node.destroy_node()


def test_without_a_bag_the_node_idles(replay_rig, spin_until, rclpy_context):
    from legged_terrain.sources.bag_replay import BagReplay

    replay = BagReplay(context=rclpy_context)
    try:
        assert replay.state == 'idle' and replay._health()['_message'].startswith('idle')
    finally:
        replay.destroy_node()


def test_schedule_record_stays_bounded_over_a_long_replay(rclpy_context, monkeypatch):
    # An hour at 2 kHz is 7.2 million ticks: the replay keeps only the recent deviations for its
    # p50/p99, and the maximum of all of them.
    from legged_terrain.sources import bag_replay

    monkeypatch.setattr(bag_replay, 'LATENESS_KEPT', 1000)
    replay = bag_replay.BagReplay(context=rclpy_context)
    try:
        replay._record_lateness(0)
        replay._record_lateness(-9_000_000)   # one 9 ms late tick, early in the replay
        for tick in range(100_000):
            replay._record_lateness(tick % 100)
        assert 1000 <= len(replay.lateness_ns) < 2000
        assert replay.timing_summary().endswith('p99 0.000 ms, max 9.000 ms')
    finally:
        replay.destroy_node()


def test_invalid_parameters(rclpy_context, tmp_path):
    from rclpy.parameter import Parameter

    from legged_terrain.sources.bag_replay import BagReplay

    with pytest.raises(ValueError, match='from:=to'):
        BagReplay(context=rclpy_context, parameter_overrides=[
            Parameter('remap', value=['nonsense'])])
    with pytest.raises(ValueError, match='no such file'):
        BagReplay(context=rclpy_context, parameter_overrides=[
            Parameter('bag', value=str(tmp_path / 'absent'))])


@pytest.mark.parametrize('params, reason', [
    ({'remap': ['/joint_states:=bad//name']}, 'remap /joint_states:=bad//name: not a topic name'),
    ({'remap': ['/joint_states:=joint_commands']},
     'bag topics /joint_states and /joint_commands would both be published on /joint_commands'),
    ({'topics': ['/nope']}, 'none of the topics to replay is in the bag: /nope'),
    ({'start_offset_s': 100.0}, 'start_offset_s 100 is past the end of the bag'),
])
def test_a_replay_that_would_publish_nothing_or_garbage_is_refused(
        rclpy_context, tmp_path, write_contract_bag, params, reason):
    """Issue 19: these played 0 messages with status 0, merged two topics, or raised."""
    from rclpy.parameter import Parameter

    from legged_terrain.sources.bag_replay import BagReplay
    from legged_terrain.sources.emulator import pattern_samples
    from legged_terrain.sources.telemetry import HADE_LAYOUT

    bag = write_contract_bag(tmp_path / 'bag', HADE_LAYOUT, pattern_samples(HADE_LAYOUT, 0.2))
    with pytest.raises(ValueError, match=reason):
        BagReplay(context=rclpy_context, parameter_overrides=[
            Parameter('bag', value=str(bag)),
            *(Parameter(k, value=v) for k, v in params.items())])


def test_a_topic_remapped_away_frees_its_name(tmp_path, replay_rig, spin_until,
                                              write_contract_bag):
    from sensor_msgs.msg import JointState

    from legged_terrain.sources.emulator import pattern_samples
    from legged_terrain.sources.telemetry import HADE_LAYOUT

    bag = write_contract_bag(tmp_path / 'bag', HADE_LAYOUT, pattern_samples(HADE_LAYOUT, 0.05))
    executor, replay, got = replay_rig(
        bag, [('joint_commands', JointState, lossless()), ('cmd', JointState, lossless())],
        remap=['/joint_states:=joint_commands', '/joint_commands:=cmd'], wait_for_graph=True)
    assert spin_until(executor, replay.done.is_set)
    assert got['joint_commands'] and got['cmd']


# ---------------------------------------------------------------- real bags


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_real_talker_bags_replay(shared_data, replay_rig, spin_until, storage):
    from std_msgs.msg import String

    executor, replay, got = replay_rig(shared_data / REAL / storage / 'talker',
                                       [('/topic', String, lossless())],
                                       wait_for_graph=True)
    assert spin_until(executor, replay.done.is_set)
    assert spin_until(executor, lambda: len(got['/topic']) == 10)
    assert got['/topic'][0].data == 'Hello, world! 0'


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_real_split_bag_replays_whole(shared_data, replay_rig, spin_until, storage):
    from std_msgs.msg import String

    topics = ['AAA', 'BBB', 'CCC', 'DDD', 'EEE', 'FFF', 'GGG', 'HHH']
    executor, replay, got = replay_rig(
        shared_data / REAL / storage / 'wbag',
        [(t, String, lossless()) for t in topics], wait_for_graph=True)
    assert spin_until(executor, replay.done.is_set, guard_s=20)
    assert spin_until(executor, lambda: sum(len(v) for v in got.values()) == 6074)


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_real_wrong_format_bag_is_refused(shared_data, rclpy_context, storage):
    from rclpy.parameter import Parameter

    from legged_terrain.sources.bag_replay import BagReplay

    with pytest.raises(ValueError, match='wrong_format'):
        BagReplay(context=rclpy_context, parameter_overrides=[
            Parameter('bag', value=str(shared_data / REAL / storage / 'wrong_rmw_test'))])


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_real_unknown_types_are_skipped_with_a_warning(shared_data, replay_rig, spin_until,
                                                       storage):
    executor, replay, _ = replay_rig(shared_data / REAL / storage / 'cdr_test',
                                     wait_for_subscribers=0, rate=10.0)
    assert set(replay.skipped) == {'/array_topic', '/test_topic'}
    assert all('not available to rclpy' in r for r in replay.skipped.values())
    assert spin_until(executor, replay.done.is_set)
    assert replay.state == 'finished' and replay.published == 0


def test_real_empty_bag_plays_nothing(shared_data, replay_rig, spin_until, tmp_path):
    copy = tmp_path / 'empty_bag'
    shutil.copytree(shared_data / REAL / 'sqlite3' / 'empty_bag', copy)
    executor, replay, _ = replay_rig(copy, wait_for_subscribers=0)
    assert spin_until(executor, replay.done.is_set)
    assert replay.published == 0 and replay.state == 'finished'


def test_real_bare_mcap_with_service_events(shared_data, replay_rig, spin_until):
    path = shared_data / REAL / 'mcap' / 'topics_and_services' / 'topics_and_services.mcap'
    executor, replay, _ = replay_rig(path, wait_for_subscribers=0, rate=20.0)
    assert any('_service_event' in t for t in replay.skipped)
    assert spin_until(executor, replay.done.is_set)
    assert replay.state == 'finished'


@pytest.mark.parametrize('name', ['test_bag_mcap', 'test_bag_sqlite3'])
def test_rosbags_written_joint_state_and_wrench_replay(shared_data, replay_rig, spin_until,
                                                       name):
    from geometry_msgs.msg import WrenchStamped
    from sensor_msgs.msg import JointState


    topics = ['/test/sensor_msgs/joint_state', '/test/geometry_msgs/wrench_stamped']
    executor, replay, got = replay_rig(
        shared_data / 'rosbags-written' / name,
        [(topics[0], JointState, lossless()),
         (topics[1], WrenchStamped, lossless())],
        topics=topics, wait_for_graph=True, rate=20.0)   # the bag spans 19 s: types, not timing
    assert spin_until(executor, replay.done.is_set)
    assert spin_until(executor, lambda: len(got[topics[0]]) == 2 and len(got[topics[1]]) == 2)
    assert len(got[topics[0]][0].name) == len(got[topics[0]][0].position)


def test_bag_being_written_and_truncated_bag_are_refused(rclpy_context, tmp_path,
                                                        write_contract_bag):
    from rclpy.parameter import Parameter

    from legged_terrain.bag import bagio
    from legged_terrain.sources.bag_replay import BagReplay
    from legged_terrain.sources.emulator import pattern_samples
    from legged_terrain.sources.telemetry import HADE_LAYOUT

    writer = bagio.BagWriter(tmp_path / 'open')
    writer.open()
    bagio.add_contract_topics(writer, HADE_LAYOUT.legs)
    try:
        with pytest.raises(ValueError, match='still being written'):
            BagReplay(context=rclpy_context, parameter_overrides=[
                Parameter('bag', value=str(tmp_path / 'open'))])
    finally:
        writer.close()
    bag = write_contract_bag(tmp_path / 'cut', HADE_LAYOUT,
                             pattern_samples(HADE_LAYOUT, 0.2))
    storage = next(bag.glob('*.mcap'))
    storage.write_bytes(storage.read_bytes()[:5000])
    with pytest.raises(ValueError, match='cannot read bag'):
        BagReplay(context=rclpy_context, parameter_overrides=[
            Parameter('bag', value=str(bag))])


def test_sync_topic_lockstep_waits_for_each_ticks_output(tmp_path, replay_rig, spin_until,
                                                         write_contract_bag, rclpy_context):
    from geometry_msgs.msg import WrenchStamped
    from rclpy.node import Node

    from legged_terrain.ros import qos
    from legged_terrain.sources.emulator import pattern_samples
    from legged_terrain.sources.telemetry import HADE_LAYOUT

    echo = Node('echo', context=rclpy_context)
    seen = []
    out = echo.create_publisher(WrenchStamped, 'echo', qos.SENSOR_PUB)

    def relay(message):
        seen.append(message.header.stamp.nanosec)
        out.publish(message)

    echo.create_subscription(WrenchStamped, 'hade/foot_wrench', relay, lossless())
    samples = list(pattern_samples(HADE_LAYOUT, 0.05))
    bag = write_contract_bag(tmp_path / 'bag', HADE_LAYOUT, samples)
    executor, replay, _ = replay_rig(bag, (), wait_for_graph=True, sync_topic='echo',
                                     topics=['/hade/foot_wrench'])
    executor.add_node(echo)
    try:
        assert spin_until(executor, replay.done.is_set)
        assert len(seen) == len(samples)
        assert replay.ack_timeouts == 0
        assert replay.lateness_ns == []  # no schedule in lockstep: the graph's pace only
    finally:
        executor.remove_node(echo)
        echo.destroy_node()


# ---------------------------------------------------------------- read-ahead, parameters


def test_bag_larger_than_the_read_ahead_budget_plays_completely_and_in_order(
        tmp_path, replay_rig, spin_until, write_contract_bag):
    from sensor_msgs.msg import JointState

    from legged_terrain.sources.emulator import pattern_samples
    from legged_terrain.sources.telemetry import HADE_LAYOUT

    samples = list(pattern_samples(HADE_LAYOUT, 0.5))
    bag = write_contract_bag(tmp_path / 'bag', HADE_LAYOUT, samples)
    # 20 kB of read-ahead for a bag of about 3000 messages: most of it is read while playing.
    executor, replay, got = replay_rig(
        bag, _contract_subscriptions(['hade']) + [('replayed', JointState, lossless())],
        wait_for_graph=True, rate=10.0, read_ahead_mb=0.02,
        remap=['/joint_commands:=replayed'])
    expected = [s.stamp_ns for s in samples]
    assert spin_until(executor, replay.done.is_set, guard_s=60)
    topics = ('joint_states', 'replayed', 'hade/foot_wrench')
    # Each topic is its own DDS writer: the last sample of one may arrive after another's.
    assert spin_until(executor, lambda: all(len(got[t]) >= len(expected) for t in topics))
    assert replay.streamed
    for topic in topics:
        stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in got[topic]]
        assert stamps == expected, topic
    assert replay.published == 3 * len(expected)
    assert replay.state == 'finished'


def test_rate_and_loop_are_set_while_playing_and_the_rest_is_read_only(
        tmp_path, replay_rig, spin_until, write_contract_bag):
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState

    from legged_terrain.sources.emulator import pattern_samples
    from legged_terrain.sources.telemetry import FROG_LAYOUT

    samples = list(pattern_samples(FROG_LAYOUT, 0.5))  # 0.5 s of bag: 50 s at rate 0.01
    bag = write_contract_bag(tmp_path / 'bag', FROG_LAYOUT, samples)
    executor, replay, got = replay_rig(
        bag, [('joint_states', JointState, lossless())], rate=0.01, loop=True)
    assert spin_until(executor, lambda: len(got['joint_states']) >= 2)
    for bad in (0.0, -1.0, float('nan'), float('inf'), 100.5):
        (result,) = replay.set_parameters([Parameter('rate', value=bad)])
        assert not result.successful and result.reason, bad
    assert replay.rate == 0.01
    for name, value in (('start_offset_s', 1.0), ('topics', ['/x']), ('publish_clock', False),
                        ('wait_for_graph', True), ('read_ahead_mb', 1.0)):
        (result,) = replay.set_parameters([Parameter(name, value=value)])
        assert not result.successful, name
    result = replay.set_parameters_atomically([Parameter('loop', value=False),
                                               Parameter('rate', value=100.0)])
    assert result.successful and replay.rate == 100.0 and not replay.loop
    # At the new rate the rest of the bag plays in a fraction of a second, and it stops.
    assert spin_until(executor, replay.done.is_set, guard_s=10)
    assert replay.loops == 0 and replay.state == 'finished'
    assert len(got['joint_states']) <= len(samples)
    assert spin_until(executor, lambda: len(got['joint_states']) == len(samples))


def test_playback_waits_only_for_the_topics_named_in_wait_topics(tmp_path, replay_rig,
                                                                   spin_until,
                                                                   write_contract_bag):
    # A HADE bag holds joint_commands, which no node of the HADE graph reads: the launch file
    # names the topics its graph reads, and the replay must not hold its start for the others.
    from sensor_msgs.msg import JointState

    from legged_terrain.sources.emulator import pattern_samples
    from legged_terrain.sources.telemetry import HADE_LAYOUT

    bag = write_contract_bag(tmp_path / 'bag', HADE_LAYOUT,
                             list(pattern_samples(HADE_LAYOUT, 0.2)))
    executor, replay, got = replay_rig(
        bag, [('joint_states', JointState, lossless())], rate=4.0,
        wait_for_subscribers=1, subscriber_timeout_s=60.0, wait_topics=['/joint_states'])
    started = time.monotonic()
    assert spin_until(executor, replay.done.is_set, 30.0)
    assert time.monotonic() - started < 30.0   # not the 60 s timeout: joint_commands unread
    assert got['joint_states']
