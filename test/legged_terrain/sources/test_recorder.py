"""recorder over real rclpy/DDS: what it was given is in the bag, readable by rosbags and mcap."""

import os
from pathlib import Path
import signal
import subprocess
import sys

import pytest

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parents[3]


def _ground_truth(label='rocks'):
    from legged_terrain_msgs.msg import TerrainGroundTruth

    message = TerrainGroundTruth(label=label, stiffness_n_per_m=2437.0,
                                 damping_n_s_per_m=float('nan'))
    message.header.stamp.sec = 7
    return message


def _states(count):
    from sensor_msgs.msg import JointState

    out = []
    for i in range(count):
        message = JointState(name=['hade_rail'], position=[0.001 * i], velocity=[0.0],
                             effort=[0.5])
        message.header.stamp.sec = 10
        message.header.stamp.nanosec = 500_000 * i
        out.append(message)
    return out


def _check_bag(path, count):
    from mcap_ros2.reader import read_ros2_messages

    from legged_terrain.bag.bagio import BagReader

    with BagReader(path) as reader:
        topics = reader.topics
        assert topics['/joint_states'].count == count
        assert topics['/ground_truth/terrain'].latched
        messages = list(reader.messages(decode=True))
    states = [m for m in messages if m.topic == '/joint_states']
    assert [m.timestamp_ns for m in states] == [10 * 10**9 + 500_000 * i for i in range(count)]
    truth = [m for m in messages if m.topic == '/ground_truth/terrain']
    assert truth[0].decoded.label == 'rocks' and truth[0].timestamp_ns == 7 * 10**9
    # The independent MCAP reader decodes the custom type from the schema in the file.
    decoded = list(read_ros2_messages(str(next(Path(path).glob('*.mcap')))))
    labels = [m.ros_msg.label for m in decoded if m.channel.topic == '/ground_truth/terrain']
    assert labels == ['rocks']
    assert sum(1 for m in decoded if m.channel.topic == '/joint_states') == count


def test_recorder_in_process_records_inputs_and_latched_topics(rclpy_context, tmp_path,
                                                                spin_until):
    from legged_terrain_msgs.msg import TerrainGroundTruth
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState

    from legged_terrain.ros import qos
    from legged_terrain.sources.recorder import Recorder

    source = Node('source', context=rclpy_context)
    states = source.create_publisher(JointState, 'joint_states', qos.SENSOR_PUB)
    truth = source.create_publisher(TerrainGroundTruth, 'ground_truth/terrain', qos.LATCHED)
    truth.publish(_ground_truth())
    bag = tmp_path / 'bag'
    recorder = Recorder(context=rclpy_context, parameter_overrides=[
        Parameter('output', value=str(bag)), Parameter('discovery_period_s', value=0.05)])
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(source)
    executor.add_node(recorder)
    try:
        assert spin_until(executor, lambda: states.get_subscription_count() == 1)
        assert spin_until(executor, lambda: recorder.counts.get('/ground_truth/terrain') == 1)
        for message in _states(50):
            states.publish(message)
        assert spin_until(executor, lambda: recorder.counts.get('/joint_states') == 50)
    finally:
        recorder.destroy_node()
        source.destroy_node()
        executor.shutdown()
    _check_bag(bag, 50)


def test_recorder_names_the_chosen_topics_it_got_nothing_from(rclpy_context, tmp_path,
                                                               spin_until):
    """Issue 19: a recording of a topic nobody published ended without a word."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState

    from legged_terrain.ros import qos
    from legged_terrain.sources.recorder import Recorder

    source = Node('source', context=rclpy_context)
    states = source.create_publisher(JointState, 'joint_states', qos.SENSOR_PUB)
    silent = source.create_publisher(JointState, 'silent', qos.SENSOR_PUB)
    bag = tmp_path / 'bag'
    recorder = Recorder(context=rclpy_context, parameter_overrides=[
        Parameter('output', value=str(bag)), Parameter('discovery_period_s', value=0.05),
        Parameter('topics', value=['joint_states', 'silent', '/absent*'])])
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(source)
    executor.add_node(recorder)
    try:
        assert spin_until(executor, lambda: states.get_subscription_count() == 1
                          and silent.get_subscription_count() == 1)
        assert recorder.unrecorded() == (
            'nothing recorded: no message came on /joint_states, /silent; no topic matching '
            f'/absent* was published; the bag {bag} holds no message')
        for message in _states(5):
            states.publish(message)
        assert spin_until(executor, lambda: recorder.counts.get('/joint_states') == 5)
        assert recorder.unrecorded() == ('nothing recorded from some topics: no message came '
                                         'on /silent; no topic matching /absent* was published')
    finally:
        recorder.destroy_node()
        source.destroy_node()
        executor.shutdown()


@pytest.mark.parametrize('storage,compress', [('sqlite3', False), ('mcap', True)])
def test_recorder_other_storage_and_compression(rclpy_context, tmp_path, spin_until, storage,
                                                compress):
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState

    from legged_terrain.bag.bagio import BagReader
    from legged_terrain.ros import qos
    from legged_terrain.sources.recorder import Recorder

    source = Node('source', context=rclpy_context)
    states = source.create_publisher(JointState, 'joint_states', qos.SENSOR_PUB)
    recorder = Recorder(context=rclpy_context, parameter_overrides=[
        Parameter('output', value=str(tmp_path / 'bag')), Parameter('storage', value=storage),
        Parameter('compress', value=compress), Parameter('discovery_period_s', value=0.05)])
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(source)
    executor.add_node(recorder)
    try:
        assert spin_until(executor, lambda: states.get_subscription_count() == 1)
        for message in _states(5):
            states.publish(message)
        assert spin_until(executor, lambda: recorder.counts.get('/joint_states') == 5)
    finally:
        recorder.destroy_node()
        source.destroy_node()
        executor.shutdown()
    with BagReader(tmp_path / 'bag') as reader:
        assert reader.storage == storage
        assert len(list(reader.messages(decode=True))) == 5


def test_recorder_refuses_bad_parameters(rclpy_context, tmp_path):
    from rclpy.parameter import Parameter

    from legged_terrain.sources.recorder import Recorder

    with pytest.raises(ValueError, match='storage'):
        Recorder(context=rclpy_context, parameter_overrides=[Parameter('storage', value='bag')])
    with pytest.raises(ValueError, match='exists already'):
        Recorder(context=rclpy_context, parameter_overrides=[
            Parameter('output', value=str(tmp_path))])


def test_recorder_process_closes_the_bag_on_sigint(rclpy_context, tmp_path, spin_until):
    from legged_terrain_msgs.msg import TerrainGroundTruth
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from legged_terrain.ros import qos

    bag = tmp_path / 'bag'
    command = [sys.executable, '-c',
               'import sys; from legged_terrain.sources.recorder import main; sys.exit(main())',
               '--ros-args', '-p', f'output:={bag}',
               '-p', 'discovery_period_s:=0.05']
    process = subprocess.Popen(command, cwd=tmp_path, env=dict(os.environ),
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    source = Node('source', context=rclpy_context)
    states = source.create_publisher(JointState, 'joint_states', qos.SENSOR_PUB)
    truth = source.create_publisher(TerrainGroundTruth, 'ground_truth/terrain', qos.LATCHED)
    truth.publish(_ground_truth())
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(source)
    try:
        assert spin_until(executor, lambda: states.get_subscription_count() == 1
                          and truth.get_subscription_count() == 1, guard_s=20)
        for message in _states(200):
            states.publish(message)
        from rclpy.duration import Duration
        assert states.wait_for_all_acked(Duration(seconds=10))
        assert truth.wait_for_all_acked(Duration(seconds=10))
        process.send_signal(signal.SIGINT)
        output, _ = process.communicate(timeout=20)
    finally:
        if process.poll() is None:
            process.kill()
        source.destroy_node()
        executor.shutdown()
    assert process.returncode == 0, output
    assert (bag / 'metadata.yaml').is_file(), output
    _check_bag(bag, 200)


def test_replay_then_record_round_trip_is_lossless(rclpy_context, tmp_path, spin_until):
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from legged_terrain.bag.bagio import BagReader
    from legged_terrain.sources.bag_replay import BagReplay
    from legged_terrain.sources.recorder import Recorder

    source = ROOT / 'bags' / 'frog_ps1'
    out = tmp_path / 'again'
    recorder = Recorder(context=rclpy_context, parameter_overrides=[
        Parameter('output', value=str(out)), Parameter('discovery_period_s', value=0.05)])
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(recorder)
    replay = BagReplay(context=rclpy_context, parameter_overrides=[
        Parameter('bag', value=str(source)), Parameter('wait_for_graph', value=True),
        Parameter('start_offset_s', value=5.5)])
    executor.add_node(replay)
    try:
        assert spin_until(executor, replay.done.is_set, guard_s=20)
        assert spin_until(executor, lambda: all(
            recorder.counts.get(f'/{leg}/foot_wrench') == 500 for leg in ('rf', 'lf', 'rh', 'lh'))
            and recorder.counts.get('/joint_states') == recorder.counts.get('/joint_commands')
            == 500)
        assert spin_until(executor, lambda: recorder.counts.get('/ground_truth/terrain') == 1)
    finally:
        replay.stop()
        recorder.destroy_node()
        replay.destroy_node()
        executor.shutdown()
    topics = ['/joint_states', '/joint_commands', '/rf/foot_wrench', '/lh/foot_wrench']
    with BagReader(source) as a, BagReader(out) as b:
        start = a.info().start_ns + 5_500_000_000
        original = [(m.topic, m.timestamp_ns, m.data) for m in a.messages(topics=topics)
                    if m.timestamp_ns >= start]
        copy = [(m.topic, m.timestamp_ns, m.data) for m in b.messages(topics=topics)]
        assert b.topics['/ground_truth/terrain'].latched
    assert sorted(copy) == sorted(original)


def _start_recorder(tmp_path, bag, *parameters):
    command = [sys.executable, '-c',
               'import sys; from legged_terrain.sources.recorder import main; sys.exit(main())',
               '--ros-args', '-p', f'output:={bag}', '-p', 'discovery_period_s:=0.05']
    for parameter in parameters:
        command += ['-p', parameter]
    return subprocess.Popen(command, cwd=tmp_path, env=dict(os.environ),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _stream_then_kill(rclpy_context, spin_until, process, count, rate_hz=1000.0):
    """Publish ``count`` JointStates at ``rate_hz`` to the recorder ``process``, then SIGKILL it
    as soon as its middleware acknowledged them all (its last flush interval is not waited
    for). Return the recorder's output."""
    import time

    from rclpy.duration import Duration
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from legged_terrain.ros import qos

    source = Node('source', context=rclpy_context)
    states = source.create_publisher(JointState, 'joint_states', qos.SENSOR_PUB)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(source)
    try:
        assert spin_until(executor, lambda: states.get_subscription_count() == 1, guard_s=20)
        time.sleep(0.3)  # the recorder's subscription matched: its bag is open
        started = time.perf_counter()
        for i, message in enumerate(_states(count)):
            states.publish(message)
            pause = started + (i + 1) / rate_hz - time.perf_counter()
            if pause > 0:
                time.sleep(pause)
        assert states.wait_for_all_acked(Duration(seconds=10))
        process.kill()
        output, _ = process.communicate(timeout=20)
    finally:
        if process.poll() is None:
            process.kill()
        source.destroy_node()
        executor.shutdown()
    assert process.returncode == -signal.SIGKILL, output
    return output


def test_sigkilled_mcap_recorder_leaves_a_bag_that_bag_recover_opens(rclpy_context, tmp_path,
                                                                    spin_until, capsys):
    """3000 messages in 3 s, flushed every 0.1 s: a kill loses at most the last interval."""
    from legged_terrain.bag.bagio import BagError, BagReader
    from legged_terrain.cli.main import main as cli

    bag, count = tmp_path / 'bag', 3000
    process = _start_recorder(tmp_path, bag, 'flush_interval_s:=0.1')
    output = _stream_then_kill(rclpy_context, spin_until, process, count)
    assert not (bag / 'metadata.yaml').exists(), output
    with pytest.raises(BagError, match='bag recover'):
        BagReader(bag).open()
    assert cli(['bag', 'recover', str(bag)]) == 0
    printed = capsys.readouterr().out
    recovered = tmp_path / 'bag_recovered'
    assert f'written to {recovered}' in printed
    with BagReader(recovered) as reader:
        assert reader.storage == 'mcap'
        messages = list(reader.messages(decode=True))
    stamps = [m.timestamp_ns for m in messages]
    assert len(messages) >= 0.95 * count, printed
    # What is kept is the beginning of the stream, in order, none invented.
    assert stamps == [10 * 10**9 + 500_000 * i for i in range(len(messages))]


def test_sigkilled_sqlite3_recorder_leaves_committed_messages(rclpy_context, tmp_path,
                                                              spin_until, capsys):
    """Committed every 0.1 s: a plain read of the .db3 (and `bag recover`) gives them."""
    from legged_terrain.bag.bagio import BagReader
    from legged_terrain.cli.main import main as cli

    bag, count = tmp_path / 'bag', 3000
    process = _start_recorder(tmp_path, bag, 'storage:=sqlite3', 'flush_interval_s:=0.1')
    output = _stream_then_kill(rclpy_context, spin_until, process, count)
    with BagReader(bag / 'bag.db3') as reader:
        plain = [m.timestamp_ns for m in reader.messages(topics=['/joint_states'])]
    assert len(plain) >= 0.95 * count, output
    assert plain == [10 * 10**9 + 500_000 * i for i in range(len(plain))]
    assert cli(['bag', 'recover', str(bag), '-o', str(tmp_path / 'closed')]) == 0
    capsys.readouterr()
    with BagReader(tmp_path / 'closed') as reader:
        assert reader.storage == 'sqlite3'
        assert [m.timestamp_ns for m in reader.messages(decode=True)] == plain


def test_recorder_with_an_uncreatable_output_exits_with_the_reason(tmp_path):
    import time

    blocker = tmp_path / 'a_file'
    blocker.write_text('not a directory')
    began = time.monotonic()
    process = _start_recorder(tmp_path, blocker / 'bag')
    try:
        output, _ = process.communicate(timeout=30)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 1, output
    assert time.monotonic() - began < 30
    assert f'cannot create bag {blocker / "bag"}: {blocker} is not a directory' in output
    assert 'Traceback' not in output


def test_recorder_that_cannot_open_its_bag_stops_and_reports_an_error(rclpy_context, tmp_path,
                                                                      spin_until):
    """The output became uncreatable after start-up (its parent taken by a file): the first
    topic fails to open the bag, the node says why and is marked failed, never runs on."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState

    from legged_terrain.ros import qos
    from legged_terrain.sources.recorder import Recorder

    parent = tmp_path / 'later'
    recorder = Recorder(context=rclpy_context, parameter_overrides=[
        Parameter('output', value=str(parent / 'bag')),
        Parameter('discovery_period_s', value=0.05)])
    parent.write_text('now a file')
    source = Node('source', context=rclpy_context)
    source.create_publisher(JointState, 'joint_states', qos.SENSOR_PUB)
    errors = []
    source.create_subscription(
        DiagnosticArray, '/diagnostics', lambda array: errors.extend(
            s.message for s in array.status if s.level == DiagnosticStatus.ERROR),
        qos.DIAGNOSTICS)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(source)
    executor.add_node(recorder)
    try:
        assert spin_until(executor, lambda: recorder.failed is not None)
        assert 'cannot create bag' in recorder.failed
        assert spin_until(executor, lambda: errors)
        assert errors[0].startswith('not recording: cannot create bag')
    finally:
        recorder.destroy_node()
        source.destroy_node()
        executor.shutdown()
