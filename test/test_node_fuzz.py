"""Every node, fed bad parameters and bad stamps: one-line errors, counted drops, no traceback.

Parameters: each declared parameter of each node executable's class gets, through the same
``--ros-args -p name:=value`` parsing as its command line (``Node(cli_args=...)``), a value of
the wrong type or an extreme (NaN, inf, negative, huge), chosen per parameter at random with
a seed of its own per node; at most 20 parameters per node (5 for the slow to build), 140
cases, to bound the time. A node must either take the value or refuse it with an error
that ``run_node`` reports in one line (``START_ERRORS``) naming the parameter (rclpy's own
refusals and the nodes' alike). A few of them run as real executables too: status 1, one
``[FATAL]`` line.

Stamps: the raw sensor nodes get, over DDS, stamps that are negative, the most negative, the
latest a message can carry (2^31 - 1 s), duplicated, out of order, and a nanosec field past
10^9: nothing raises out of a callback, negative stamps and those past 10^9 ns are counted as
drops ('negative_stamp', 'invalid_stamp'), the far future is a dropped glitch ('future_stamp')
and the stream goes on without a reset, and every message is accounted for.
"""

from pathlib import Path
import signal
import subprocess
import time

from builtin_interfaces.msg import Time
from geometry_msgs.msg import WrenchStamped
import numpy as np
import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from legged_terrain.ros import qos
from legged_terrain.ros.node_main import START_ERRORS, start_error_text

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parents[1]

NODE_CLASSES = {
    'contact_detector': 'hade_impedance.nodes.contact_detector:ContactDetectorNode',
    'impedance_estimator': 'hade_impedance.nodes.impedance_estimator:ImpedanceEstimatorNode',
    'hade_simulator': 'hade_impedance.nodes.hade_simulator:HadeSimulatorNode',
    'feature_extractor': 'frog_terrain.nodes.feature_extractor:FeatureExtractorNode',
    'frog_simulator': 'frog_terrain.nodes.frog_simulator:FrogSimulatorNode',
    'substrate_classifier': 'frog_terrain.nodes.substrate_classifier:SubstrateClassifierNode',
    'gait_adapter': 'legged_terrain.gait.nodes.gait_adapter:GaitAdapter',
    'bag_replay': 'legged_terrain.sources.bag_replay:BagReplay',
    'hardware_driver': 'legged_terrain.sources.hardware_driver:HardwareDriver',
    'recorder': 'legged_terrain.sources.recorder:Recorder',
}
"""Each node executable's node class (the executables are those of test_executables.py)."""

EXTREMES = ('nan', 'inf', '-inf', '-1', '0', '1e308', '-1e308', '99999999999999999999',
            '-9223372036854775809')
WRONG_TYPE = {'BOOL': 'abc', 'INTEGER': '1.5', 'DOUBLE': 'abc', 'STRING': '[1, 2]',
              'STRING_ARRAY': '7', 'DOUBLE_ARRAY': "['a']", 'INTEGER_ARRAY': '[0.5]',
              'BOOL_ARRAY': '[2]'}
SLOW = {'substrate_classifier', 'recorder'}
"""Nodes whose construction takes a tenth of a second or more (a model, a bag)."""


@pytest.fixture(autouse=True)
def _one_participant_per_test(request):
    """Keep one node of the test's context alive while the test builds and drops its nodes.

    The nodes of a context share one DDS participant, destroyed with the last of them. These
    tests build some twenty nodes each, and a participant destroyed while a discovery callback
    is in flight can spin forever in Fast DDS 2.14 (``DomainParticipant::set_listener`` from
    rmw's ``destroy_participant``; eProsima/Fast-DDS issue 6513): one CI run hung there. With
    one node kept, each test destroys its participant once, at its end, not twenty times.
    """
    if 'rclpy_context' not in request.fixturenames:
        yield
        return
    keeper = Node('node_fuzz_keeper', context=request.getfixturevalue('rclpy_context'))
    try:
        yield
    finally:
        keeper.destroy_node()


def _node_class(spec: str) -> type:
    import importlib

    module, name = spec.split(':')
    return getattr(importlib.import_module(module), name)


def _close(node: Node) -> None:
    close = getattr(node, 'close', None)     # the recorder closes its bag
    if close is not None:
        close()
    node.destroy_node()


def _parameter_cases(node: Node, seed: int) -> list[tuple[str, str]]:
    """Return one (name, value) per parameter: a wrong type or an extreme, seeded at random."""
    rng = np.random.default_rng(seed)
    cases = []
    for name in sorted(node.list_parameters([], 0).names):
        if name == 'use_sim_time':
            continue
        kind = Parameter.Type(node.describe_parameter(name).type).name
        if rng.random() < 0.4:
            cases.append((name, WRONG_TYPE.get(kind, 'abc')))
        else:
            cases.append((name, str(rng.choice(EXTREMES))))
    return cases


def _fresh_cwd(monkeypatch, folder) -> None:
    """Start the next node in a folder of its own: the recorder names its bag after the second
    it starts in, and refuses to overwrite the one an earlier node of the same second made."""
    folder.mkdir()
    monkeypatch.chdir(folder)


@pytest.mark.parametrize('executable', sorted(NODE_CLASSES))
def test_bad_parameters_are_taken_or_refused_in_one_line(executable, rclpy_context, tmp_path,
                                                         monkeypatch):
    monkeypatch.chdir(tmp_path)      # the recorder writes its default output in the cwd
    node_class = _node_class(NODE_CLASSES[executable])
    default = node_class(context=rclpy_context)
    cases = _parameter_cases(default, seed=len(executable))
    _close(default)
    most = 5 if executable in SLOW else 20
    if len(cases) > most:          # a seeded choice of the parameters, in their order
        keep = np.random.default_rng(len(executable)).choice(len(cases), most, replace=False)
        cases = [cases[i] for i in sorted(keep)]
    problems = []
    for index, (name, value) in enumerate(cases):
        _fresh_cwd(monkeypatch, tmp_path / str(index))
        try:
            node = node_class(context=rclpy_context, cli_args=['--ros-args', '-p',
                                                               f'{name}:={value}'])
        except START_ERRORS as error:
            text = start_error_text(error)
            if '\n' in text or len(text) > 400:
                problems.append(f'{name}:={value}: not one line: {text!r}')
            if name not in text:
                problems.append(f'{name}:={value}: does not name the parameter: {text}')
        except Exception as error:  # noqa: BLE001 - any other is a traceback under run_node
            problems.append(f'{name}:={value}: {type(error).__name__}: {error}')
        else:
            _close(node)
    assert not problems, '\n'.join(problems)


@pytest.mark.parametrize('executable', sorted(NODE_CLASSES))
def test_an_empty_list_for_any_parameter_is_taken_or_refused_by_name(executable, rclpy_context,
                                                                      tmp_path, monkeypatch):
    """Issue 19: '-p legs:=[]' (an empty list has no type: rclpy leaves the parameter unset)
    gave a TypeError traceback from contact_detector, impedance_estimator, feature_extractor
    and hade_simulator."""
    monkeypatch.chdir(tmp_path)
    node_class = _node_class(NODE_CLASSES[executable])
    default = node_class(context=rclpy_context)
    names = sorted(set(default.list_parameters([], 0).names) - {'use_sim_time'})
    _close(default)
    problems = []
    for index, name in enumerate(names):
        _fresh_cwd(monkeypatch, tmp_path / str(index))
        try:
            node = node_class(context=rclpy_context, cli_args=['--ros-args', '-p', f'{name}:=[]'])
        except START_ERRORS as error:
            if name not in start_error_text(error):
                problems.append(f'{name}:=[]: does not name the parameter: '
                                f'{start_error_text(error)}')
        except Exception as error:  # noqa: BLE001 - any other is a traceback under run_node
            problems.append(f'{name}:=[]: {type(error).__name__}: {error}')
        else:
            _close(node)
    assert not problems, '\n'.join(problems)


@pytest.mark.parametrize(('name', 'value', 'reason'), [
    ('hade.displacement_gains', '[1.0]', '3 joints but 1 gains'),
    ('hade.displacement_link_lengths_m', '[1.0, -1.0, 1.0]', 'finite and > 0 m')])
def test_a_bad_displacement_model_names_its_parameters(name, value, reason, rclpy_context):
    """Issue 19: 'displacement model: 3 joints but 1 gains' named no parameter."""
    node_class = _node_class(NODE_CLASSES['impedance_estimator'])
    with pytest.raises(START_ERRORS) as caught:
        node_class(context=rclpy_context, cli_args=['--ros-args', '-p', f'{name}:={value}'])
    text = start_error_text(caught.value)
    assert text.startswith('[FATAL] parameters hade.displacement_joints, ') and name in text, text
    assert reason in text and '\n' not in text


NAMED_CASES = [('impedance_estimator', 'model_form', 'abc', 'displacement, force, velocity'),
               ('impedance_estimator', 'algorithm', 'qr', 'ud, covariance'),
               ('feature_extractor', 'window_mode', 'abc', 'fixed, stance, gait'),
               ('feature_extractor', 'fsr_supply_v', 'nan', '(0, 1e+06]'),
               ('feature_extractor', 'fsr_half_force_n', 'inf', '(0, 1e+09]'),
               ('feature_extractor', 'touchdown_on_n', 'nan', '(0, 1e+09]'),
               ('feature_extractor', 'touchdown_off_n', '-inf', '[0, 1e+09]'),
               ('feature_extractor', 'touchdown_min_air_s', '1e308', '[0, 5]'),
               ('feature_extractor', 'sample_rate_hz', '1e308', '(0, 10000]'),
               ('feature_extractor', 'sample_rate_hz', '99999999999999999999', '(0, 10000]')]
"""Refusals once without the parameter's name (or an OverflowError): name, accepted values."""


@pytest.mark.parametrize(('executable', 'name', 'value', 'accepted'), NAMED_CASES)
def test_the_nodes_own_refusals_name_the_parameter_and_what_it_accepts(
        executable, name, value, accepted, rclpy_context):
    node_class = _node_class(NODE_CLASSES[executable])
    with pytest.raises(START_ERRORS) as caught:
        node_class(context=rclpy_context, cli_args=['--ros-args', '-p', f'{name}:={value}'])
    text = start_error_text(caught.value)
    assert '\n' not in text
    assert f'parameter {name}: expected ' in text and accepted in text, text


EXECUTABLE_CASES = [('bag_replay', 'rate:=nan'), ('recorder', 'compress:=abc'),
                    ('feature_extractor', 'sample_rate_hz:=1e308')]
"""One of each kind run for real: rclpy's range check, rclpy's type check, the node's own."""


def test_bad_parameters_of_the_executables_are_one_fatal_line(tmp_path):
    """The real executables, all at once: status 1, one [FATAL] line naming the problem."""
    from ament_index_python.packages import get_package_prefix

    prefix = Path(get_package_prefix('legged_terrain')) / 'lib' / 'legged_terrain'
    processes = [(exe, parameter, subprocess.Popen(
        [str(prefix / exe), '--ros-args', '-r', f'__ns:=/lt_fuzz_{exe}', '-p', parameter],
        cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True))
        for exe, parameter in EXECUTABLE_CASES]
    for exe, parameter, process in processes:
        try:
            _, stderr = process.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            process.send_signal(signal.SIGINT)
            _, stderr = process.communicate(timeout=30)
            pytest.fail(f'{exe} -p {parameter} kept running: {stderr}')
        fatal = [line for line in stderr.splitlines() if line.startswith('[FATAL]')]
        assert 'Traceback' not in stderr, f'{exe} -p {parameter}: {stderr}'
        assert process.returncode == 1, f'{exe} -p {parameter}: {stderr}'
        assert len(fatal) == 1, f'{exe} -p {parameter}: {stderr}'


NEGATIVE = [(-1, 0), (-2**31, 0)]
INVALID = 2
"""The stamps of STAMPS whose nanosec field is 10^9 or more: dropped as 'invalid_stamp'."""
STAMPS = ([(1, i * 1_000_000) for i in range(20)] + NEGATIVE
          + [(2**31 - 1, 999_999_999),               # the latest stamp a message can carry
             (1, 21_000_000), (1, 21_000_000),        # back from the far future; a duplicate
             (1, 4_294_967_295), (1, 1_000_000_000),  # nanosec past 10^9: refused
             (1, 10_000_000)]                         # out of order
          + [(1, (22 + i) * 1_000_000) for i in range(5)])

STAMP_NODES = {'contact_detector': ('foot_wrench',),
               'impedance_estimator': ('foot_wrench', 'joint_states'),
               'feature_extractor': ('foot_wrench', 'joint_states')}


@pytest.mark.parametrize('executable', sorted(STAMP_NODES))
def test_bad_stamps_are_counted_never_raised(executable, rclpy_context):
    streams = STAMP_NODES[executable]
    namespace = f'/lt_stamp_fuzz_{executable}'
    node = _node_class(NODE_CLASSES[executable])(
        namespace=namespace, context=rclpy_context,
        parameter_overrides=[Parameter('reliable_sensors', Parameter.Type.BOOL, True)])
    publisher_node = Node('lt_stamp_fuzz', namespace=namespace, context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    try:
        executor.add_node(node)
        leg = node.get_parameter('legs').value[0]
        publishers = {'foot_wrench': publisher_node.create_publisher(
            WrenchStamped, f'{leg}/foot_wrench', qos.SENSOR_RELIABLE)}
        if 'joint_states' in streams:
            publishers['joint_states'] = publisher_node.create_publisher(
                JointState, 'joint_states', qos.SENSOR_RELIABLE)
        deadline = time.monotonic() + 15.0
        while any(p.get_subscription_count() < 1 for p in publishers.values()):
            assert time.monotonic() < deadline, 'the node never subscribed'
            time.sleep(0.01)
        for sec, nanosec in STAMPS:
            wrench = WrenchStamped()
            wrench.header.stamp = Time(sec=sec, nanosec=nanosec)
            wrench.wrench.force.z = 100.0
            publishers['foot_wrench'].publish(wrench)
            if 'joint_states' in publishers:
                joints = JointState(name=['fuzz_joint'], position=[0.0])
                joints.header.stamp = Time(sec=sec, nanosec=nanosec)
                publishers['joint_states'].publish(joints)
        for publisher in publishers.values():
            assert publisher.wait_for_all_acked()
        for _ in range(10):       # a callback that raised would raise out of here
            executor.spin_once(timeout_sec=0.05)
        counts, events = node.drops.counts, node.drops.events
        assert counts.get('negative_stamp') == len(NEGATIVE) * len(streams), counts
        assert counts.get('invalid_stamp') == INVALID * len(streams), counts
        # The far-future stamp is a glitch: dropped on each stream, and the stream goes on
        # with nothing reset (the jump back after it is no restart).
        assert counts.get('future_stamp') == len(streams), counts
        assert events.get('source_restart', 0) == 0, events
        received = getattr(node, 'received', None)
        if received is not None:
            assert received[f'{leg}/foot_wrench'] == len(STAMPS), received
    finally:
        executor.shutdown()
        _close(node)
        publisher_node.destroy_node()
