"""Node tests over real DDS (rclpy in-process, isolated domain from test/conftest.py)."""

import math
import os
import signal
import subprocess
import sys
import time

import pytest

rclpy = pytest.importorskip('rclpy')
pytest.importorskip('legged_terrain_msgs')

from geometry_msgs.msg import WrenchStamped  # noqa: E402
from legged_terrain_msgs.msg import (  # noqa: E402
    ContactState,
    ImpedanceEstimate,
    TerrainGroundTruth,
)
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from support.processes import interrupt_once_started  # noqa: E402
from support.spin import spin_until  # noqa: E402

from hade_impedance.nodes.contact_detector import ContactDetectorNode  # noqa: E402
from hade_impedance.nodes.hade_simulator import HadeSimulatorNode  # noqa: E402
from hade_impedance.nodes.impedance_estimator import ImpedanceEstimatorNode  # noqa: E402
from legged_terrain.ros import qos  # noqa: E402
from legged_terrain.ros.time import ns_to_stamp  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(
    os.path.abspath(__file__)))))


class _Harness:
    def __init__(self, context, node):
        self.node = node
        self.test = rclpy.create_node('hade_test_driver', context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(node)
        self.executor.add_node(self.test)
        self.received = []

    def publishers(self):
        js = self.test.create_publisher(JointState, 'joint_states', qos.SENSOR_PUB)
        fw = self.test.create_publisher(WrenchStamped, 'hade/foot_wrench', qos.SENSOR_PUB)
        return js, fw

    def estimator_inputs(self):
        """Return the (joint-state, foot-wrench) publishers once the estimator and
        hade/impedance are matched."""
        js, fw = self.publishers()
        self.test.create_subscription(ImpedanceEstimate, 'hade/impedance', self.received.append,
                                      qos.EVENTS)
        assert spin_until(self.executor, lambda: js.get_subscription_count() > 0
                          and fw.get_subscription_count() > 0
                          and self.node.count_subscribers('hade/impedance') > 0)
        return js, fw

    def contact_wrench(self):
        """Return the foot-wrench publisher once the detector and hade/contact are matched."""
        _, fw = self.publishers()
        self.test.create_subscription(ContactState, 'hade/contact', self.received.append,
                                      qos.EVENTS)
        assert spin_until(self.executor, lambda: fw.get_subscription_count() > 0
                          and self.node.count_subscribers('hade/contact') > 0)
        return fw

    def publish_forces(self, fw, forces):
        """Publish ``forces`` (N) at 2 kHz from 1 s, spinning every 20 messages."""
        for i, f in enumerate(forces):
            fw.publish(_fw(1_000_000_000 + i * 500_000, f))
            if i % 20 == 19:
                self.executor.spin_once(timeout_sec=0.0)

    def close(self):
        self.executor.shutdown()
        self.test.destroy_node()
        self.node.destroy_node()


def _js(ns, delta, names=('hade_rail', 'hade_hip', 'hade_knee', 'hade_ankle')):
    msg = JointState()
    msg.header.stamp = ns_to_stamp(ns)
    msg.name = list(names)
    msg.position = [-delta, 0.0, 0.0, 0.0][:len(names)]
    return msg


def _fw(ns, force):
    msg = WrenchStamped()
    msg.header.stamp = ns_to_stamp(ns)
    msg.header.frame_id = 'hade_foot'
    msg.wrench.force.z = force
    return msg


def _samples(recording):
    t, f, d, _ = recording(k=3000.0, b=20.0, fs=2000.0, steps=2, noise_n=0.1)
    return [(int(round(1e9 * (1.0 + ti))), fi, di) for ti, fi, di in zip(t, f, d, strict=True)]


def test_impedance_estimator_identifies_spring_damper(rclpy_context, recording):
    node = ImpedanceEstimatorNode(context=rclpy_context, parameter_overrides=[
        Parameter('initial_phase', Parameter.Type.STRING, 'swing')])
    h = _Harness(rclpy_context, node)
    try:
        js, fw = h.estimator_inputs()
        samples = _samples(recording)
        for i in range(0, len(samples), 20):
            for j, (ns, f, d) in enumerate(samples[i:i + 20]):
                # Alternate the publishing order between the topics.
                if (i // 20 + j) % 2:
                    js.publish(_js(ns, d))
                    fw.publish(_fw(ns, f))
                else:
                    fw.publish(_fw(ns, f))
                    js.publish(_js(ns, d))
            target = min(i + 20, len(samples))
            spin_until(h.executor, lambda target=target: node.samples['hade'] >= target - 1,
                       guard_s=5.0)
        assert spin_until(h.executor, lambda: sum(m.status == ImpedanceEstimate.STATUS_FINAL
                                                   for m in h.received) >= 2)
        finals = [m for m in h.received if m.status == ImpedanceEstimate.STATUS_FINAL]
        assert [m.step_index for m in finals] == [1, 2]
        for m in finals:
            assert m.stiffness_n_per_m == pytest.approx(3000.0, rel=0.01)
            assert m.damping_n_s_per_m == pytest.approx(20.0, rel=0.15)
            assert m.converged and m.convergence_time_s < 0.1
            assert m.header.frame_id == 'hade_foot' and m.leg == 'hade'
            assert m.model_form == 'displacement'
        provisional = [m for m in h.received if m.status == ImpedanceEstimate.STATUS_IDENTIFYING]
        assert len(provisional) > 50
        assert node.drops.counts.get('stamp_backwards', 0) == 0
    finally:
        h.close()


def test_impedance_estimator_counts_bad_input(rclpy_context):
    node = ImpedanceEstimatorNode(context=rclpy_context)
    h = _Harness(rclpy_context, node)
    try:
        js, fw = h.publishers()
        assert spin_until(h.executor, lambda: js.get_subscription_count() > 0
                          and fw.get_subscription_count() > 0)
        base = 2_000_000_000
        fw.publish(_fw(base, math.nan))                          # non-finite force
        bad = _js(base + 1, 0.0)
        bad.position = [0.0, 0.0]                                # wrong array length
        js.publish(bad)
        js.publish(_js(base + 2, 0.0, names=('hade_rail', 'hade_hip')))   # missing joint
        js.publish(_js(base + 3, 0.0))
        js.publish(_js(base + 3, 0.0))                           # duplicate
        js.publish(_js(base + 2, 0.0))                           # backwards
        nan_js = _js(base + 4, 0.0)
        nan_js.position = [math.nan, 0.0, 0.0, 0.0]
        js.publish(nan_js)                                       # non-finite joint
        js.publish(b'\x00\x01\x00\x00not a joint state')        # malformed bytes (taken raw)
        fw.publish(b'\x00\x01\x00\x00\x01')
        expected = {'non_finite': 2, 'bad_array_length': 1, 'missing_joint': 1,
                    'duplicate': 1, 'stamp_backwards': 1, 'malformed_message': 2}
        assert spin_until(h.executor, lambda: all(
            node.drops.counts.get(k, 0) >= v for k, v in expected.items())), node.drops.counts
        node.drops.publish()    # the /diagnostics report must not fail
    finally:
        h.close()


def test_contact_detector_publishes_phase_changes(rclpy_context):
    node = ContactDetectorNode(context=rclpy_context, parameter_overrides=[
        Parameter('initial_phase', Parameter.Type.STRING, 'swing')])
    h = _Harness(rclpy_context, node)
    try:
        fw = h.contact_wrench()
        forces = [0.0] * 400 + [30.0 * math.sin(math.pi * i / 600) for i in range(600)]
        forces += [0.0] * 300
        h.publish_forces(fw, forces)
        assert spin_until(h.executor, lambda: any(
            m.phase == ContactState.PHASE_SWING and m.step_index == 1 for m in h.received))
        phases = [m.phase for m in h.received]
        assert ContactState.PHASE_COLLIDING in phases
        touchdown = next(m for m in h.received if m.phase == ContactState.PHASE_COLLIDING)
        assert touchdown.step_index == 1 and touchdown.leg == 'hade'
        assert touchdown.header.stamp.sec == 1 and touchdown.header.stamp.nanosec == 200_000_000
        assert touchdown.threshold_n > 0.0
        node.drops.publish()
    finally:
        h.close()


def test_contact_detector_makes_no_touchdown_of_a_positive_spike(rclpy_context):
    # +500 N for one sample in the air (after the offset was learned) and one in contact:
    # one touchdown, one lift-off, the contact's phases as without the spikes.
    node = ContactDetectorNode(context=rclpy_context, parameter_overrides=[
        Parameter('initial_phase', Parameter.Type.STRING, 'swing'),
        Parameter('reliable_sensors', Parameter.Type.BOOL, True)])
    h = _Harness(rclpy_context, node)
    try:
        fw = h.contact_wrench()
        forces = [0.0] * 400 + [30.0 * math.sin(math.pi * i / 600) for i in range(600)]
        forces += [0.0] * 600
        forces[300] += 500.0
        forces[700] += 500.0
        forces[1300] += 500.0
        h.publish_forces(fw, [f + 0.01 * (i % 3) for i, f in enumerate(forces)])
        assert spin_until(h.executor, lambda: node.detectors['hade'].step_index >= 1
                          and node.detectors['hade'].phase == ContactState.PHASE_SWING
                          and len(h.received) >= 3)
        spin_until(h.executor, lambda: False, guard_s=0.5)   # anything more would come now
        touchdowns = [m for m in h.received if m.phase == ContactState.PHASE_COLLIDING]
        assert [m.step_index for m in touchdowns] == [1]
        assert touchdowns[0].header.stamp.nanosec == 200_000_000
        assert node.detectors['hade'].step_index == 1
    finally:
        h.close()


@pytest.mark.parametrize('name,ptype,value', [
    ('forgetting_factor', Parameter.Type.DOUBLE, 1.5),
    ('forgetting_factor', Parameter.Type.DOUBLE, 0.0),
    ('identification_rate_hz', Parameter.Type.DOUBLE, -1.0),
    ('model_form', Parameter.Type.STRING, 'quadratic'),
    ('legs', Parameter.Type.STRING_ARRAY, ['a', 'a']),
    ('hysteresis', Parameter.Type.DOUBLE, 2.0),
    ('hade.displacement_gains', Parameter.Type.DOUBLE_ARRAY, [1.0]),
])
def test_invalid_parameters_raise_value_error(rclpy_context, name, ptype, value):
    with pytest.raises(ValueError):
        ImpedanceEstimatorNode(context=rclpy_context,
                               parameter_overrides=[Parameter(name, ptype, value)])


def test_several_legs(rclpy_context):
    node = ImpedanceEstimatorNode(context=rclpy_context, parameter_overrides=[
        Parameter('legs', Parameter.Type.STRING_ARRAY, ['rf', 'lf'])])
    try:
        assert set(node.identifiers) == {'rf', 'lf'}
        assert node.models['lf'].joints == ('lf_rail', 'lf_hip', 'lf_knee')
        topics = {n for n, _ in node.get_publisher_names_and_types_by_node(
            'impedance_estimator', '/')}
        assert {'/rf/impedance', '/lf/impedance'} <= topics
    finally:
        node.destroy_node()


def test_simulator_publishes_the_source_contract(rclpy_context):
    node = HadeSimulatorNode(context=rclpy_context, parameter_overrides=[
        Parameter('start_delay_s', Parameter.Type.DOUBLE, 0.5),
        Parameter('duration_s', Parameter.Type.DOUBLE, 0.2),
        Parameter('ground', Parameter.Type.STRING, 'box')])
    h = _Harness(rclpy_context, node)
    try:
        joints, wrenches, truth = [], [], []
        h.test.create_subscription(JointState, 'joint_states', joints.append, qos.SENSOR)
        h.test.create_subscription(WrenchStamped, 'hade/foot_wrench', wrenches.append,
                                   qos.SENSOR)
        h.test.create_subscription(TerrainGroundTruth, 'ground_truth/terrain', truth.append,
                                   qos.LATCHED)
        assert spin_until(h.executor, lambda: len(joints) >= 200 and len(wrenches) >= 200
                          and truth, guard_s=20.0)
        assert joints[0].name == ['hade_rail', 'hade_hip', 'hade_knee', 'hade_ankle']
        stamps_j = {(m.header.stamp.sec, m.header.stamp.nanosec) for m in joints}
        stamps_w = {(m.header.stamp.sec, m.header.stamp.nanosec) for m in wrenches}
        assert len(stamps_j & stamps_w) >= 150        # the same stamps on both topics
        assert wrenches[0].header.frame_id == 'hade_foot'
        assert truth[0].label == 'box'
        assert truth[0].stiffness_n_per_m == pytest.approx(2639.0)
    finally:
        h.close()


def test_simulator_realistic_world_truth_and_bad_world(rclpy_context):
    from hade_impedance.errors import ConfigError
    from hade_impedance.simulator import small_signal_impedance
    node = HadeSimulatorNode(context=rclpy_context, parameter_overrides=[
        Parameter('start_delay_s', Parameter.Type.DOUBLE, 0.2),
        Parameter('duration_s', Parameter.Type.DOUBLE, 0.05),
        Parameter('ground', Parameter.Type.STRING, 'sand'),
        Parameter('world', Parameter.Type.STRING, 'realistic')])
    h = _Harness(rclpy_context, node)
    try:
        truth = []
        h.test.create_subscription(TerrainGroundTruth, 'ground_truth/terrain', truth.append,
                                   qos.LATCHED)
        assert spin_until(h.executor, lambda: truth, guard_s=20.0)
        # The realistic run's truth is its small-signal impedance (sand: no theory).
        expected = small_signal_impedance('sand', 'realistic', seed=0)
        assert truth[0].stiffness_n_per_m == pytest.approx(expected.stiffness)
        assert truth[0].damping_n_s_per_m == pytest.approx(expected.damping)
    finally:
        h.close()
    with pytest.raises(ConfigError, match='world must be one of'):
        HadeSimulatorNode(context=rclpy_context, parameter_overrides=[
            Parameter('world', Parameter.Type.STRING, 'mars')])


def test_simulator_applies_the_gait_set_point(rclpy_context):
    from legged_terrain_msgs.msg import GaitParameters

    from hade_impedance.errors import ConfigError
    node = HadeSimulatorNode(context=rclpy_context, parameter_overrides=[
        Parameter('start_delay_s', Parameter.Type.DOUBLE, 0.2),
        Parameter('duration_s', Parameter.Type.DOUBLE, 0.05),
        Parameter('world', Parameter.Type.STRING, 'realistic'),
        Parameter('apply_leg_stiffness', Parameter.Type.BOOL, True)])
    h = _Harness(rclpy_context, node)
    try:
        pub = h.test.create_publisher(GaitParameters, 'gait/parameters', qos.LATCHED)
        msg = GaitParameters(mode=GaitParameters.MODE_ADAPTED, legs=['other', 'hade'],
                             leg_stiffness_n_per_m=[900.0, 2000.0])
        pub.publish(msg)
        assert spin_until(h.executor,
                          lambda: node.sim.leg_stiffness_set_point_n_per_m == 2000.0,
                          guard_s=20.0)
        pub.publish(GaitParameters(mode=GaitParameters.MODE_SAFE_DEFAULT, legs=['hade'],
                                   leg_stiffness_n_per_m=[1500.0]))
        assert spin_until(h.executor,
                          lambda: math.isnan(node.sim.leg_stiffness_set_point_n_per_m),
                          guard_s=20.0)
    finally:
        h.close()
    with pytest.raises(ConfigError, match='needs world realistic'):
        HadeSimulatorNode(context=rclpy_context, parameter_overrides=[
            Parameter('apply_leg_stiffness', Parameter.Type.BOOL, True)])


def _node_process(module, *ros_args):
    env = dict(os.environ)
    return subprocess.Popen([sys.executable, '-m', module, '--ros-args', *ros_args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            cwd=ROOT, env=env)


NODE_MODULES = ('hade_impedance.nodes.contact_detector',
                'hade_impedance.nodes.impedance_estimator', 'hade_impedance.nodes.hade_simulator')


@pytest.fixture(scope='module')
def interrupted_nodes():
    """Run each node module with its defaults (all at once), SIGINT each once it has logged
    its start ([INFO] on stderr, at most 15 s).

    Returns, per module, (running when it had logged, exit status, stderr).
    """
    return interrupt_once_started({module: _node_process(module) for module in NODE_MODULES},
                                  'stderr')


@pytest.mark.parametrize('module', NODE_MODULES)
def test_node_starts_with_defaults_and_exits_cleanly_on_sigint(module, interrupted_nodes):
    running, returncode, err = interrupted_nodes[module]
    assert running, err
    assert returncode == 0, err


def test_invalid_parameter_exits_with_status_1():
    proc = _node_process('hade_impedance.nodes.impedance_estimator', '-p',
                         'forgetting_factor:=1.5')
    out, err = proc.communicate(timeout=20.0)
    assert proc.returncode == 1
    assert 'forgetting_factor' in err


def test_impedance_estimator_publishes_its_judgement_and_truncated_contacts(rclpy_context,
                                                                           recording):
    # Contact 1 with the force sensor clipped at 30 N (peak about 95 N); contact 2 cut 0.15 s
    # in by the end of the data: UNRELIABLE with its reason, then TRUNCATED at finish_data().
    node = ImpedanceEstimatorNode(context=rclpy_context, parameter_overrides=[
        Parameter('initial_phase', Parameter.Type.STRING, 'swing')])
    h = _Harness(rclpy_context, node)
    try:
        js, fw = h.estimator_inputs()
        samples = _samples(recording)[:2 * 600 + 800 + 300]
        samples = [(ns, min(f, 30.0) if i < 1400 else f, d)
                   for i, (ns, f, d) in enumerate(samples)]
        for i in range(0, len(samples), 20):
            for ns, f, d in samples[i:i + 20]:
                fw.publish(_fw(ns, f))
                js.publish(_js(ns, d))
            target = min(i + 20, len(samples))
            spin_until(h.executor, lambda target=target: node.samples['hade'] >= target - 1,
                       guard_s=5.0)
        assert spin_until(h.executor, lambda: node.samples['hade'] >= len(samples) - 1)
        notes = node.finish_data()
        assert notes == ['hade: the contact of step 2 was under way: truncated (data ended '
                         'before lift-off)']
        assert node.open_work() == []
        ended = [ImpedanceEstimate.STATUS_UNRELIABLE, ImpedanceEstimate.STATUS_TRUNCATED]
        assert spin_until(h.executor, lambda: [m.status for m in h.received
                                                if m.status != 0] == ended)
        unreliable, truncated = [m for m in h.received if m.status != 0]
        assert unreliable.step_index == 1 and not unreliable.converged
        assert unreliable.reason.startswith('force saturated at 30')
        assert math.isnan(unreliable.convergence_time_s)
        # The provisional estimates of the clipped contact say so too, never converged.
        clipped = [m for m in h.received if m.status == 0 and m.step_index == 1]
        assert clipped and not any(m.converged for m in clipped)
        assert 'force saturated' in clipped[-1].reason
        assert truncated.step_index == 2 and truncated.reason == 'data ended before lift-off'
        assert truncated.stiffness_n_per_m == pytest.approx(3000.0, rel=0.01)
        assert truncated.converged
    finally:
        h.close()


def test_simulator_behind_schedule_drops_its_backlog_once(rclpy_context, monkeypatch):
    # The wall clock jumps 2 s between two timer callbacks: at most 0.2 s of ticks goes out, the
    # rest is dropped and counted once, and is never due again (the schedule stays bounded).
    from types import SimpleNamespace

    from hade_impedance.nodes import hade_simulator
    wall = [100.0]
    monkeypatch.setattr(hade_simulator, 'time', SimpleNamespace(monotonic=lambda: wall[0]))
    sim = HadeSimulatorNode(context=rclpy_context, parameter_overrides=[
        Parameter('start_delay_s', Parameter.Type.DOUBLE, 0.0),
        Parameter('publish_clock', Parameter.Type.BOOL, False)])
    try:
        sim._timer.cancel()  # driven by hand
        sim._on_timer()  # starts the schedule at wall 100 s
        assert sim._ticks == 0
        wall[0] = 102.0  # 4000 ticks due at 2 kHz
        sim._on_timer()
        assert sim._ticks == 400 and sim.drops.counts['behind_real_time'] == 3600
        wall[0] = 102.125  # on schedule again: the 250 ticks due since, nothing dropped
        sim._on_timer()
        assert sim._ticks == 650 and sim.drops.counts['behind_real_time'] == 3600
        for k in range(1, 4):  # three more stalls of 1 s: each drops its own backlog once
            wall[0] = 102.125 + k
            sim._on_timer()
            assert sim._ticks == 650 + 400 * k
            assert sim.drops.counts['behind_real_time'] == 3600 + 1600 * k
    finally:
        sim.destroy_node()


def test_estimator_stopped_by_sigint_publishes_its_open_contact_truncated(rclpy_context,
                                                                         recording):
    # A real estimator process, fed over DDS 0.25 s into a contact, then sent Ctrl-C: before
    # it exits it publishes that contact TRUNCATED with the reason, and the listener gets it.
    proc = _node_process('hade_impedance.nodes.impedance_estimator', '-p',
                         'initial_phase:=swing', '-p', 'reliable_sensors:=true')
    test = rclpy.create_node('sigint_test_driver', context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(test)
    received = []
    try:
        js = test.create_publisher(JointState, 'joint_states', qos.SENSOR_PUB)
        fw = test.create_publisher(WrenchStamped, 'hade/foot_wrench', qos.SENSOR_PUB)
        test.create_subscription(ImpedanceEstimate, 'hade/impedance', received.append,
                                 qos.EVENTS)
        assert spin_until(executor, lambda: js.get_subscription_count() > 0
                          and fw.get_subscription_count() > 0
                          and test.count_publishers('hade/impedance') > 0, guard_s=20.0)
        # The writers see the node's readers matched before the readers have matched them, and
        # what is written in between never arrives (volatile): the first contact's start would
        # then be missed at times (the contact identified from a later touchdown). So 0.5 s of
        # air first, the first of it given time to arrive, then the recording: 0.3 s in the
        # air, then 0.25 s of the first contact (of 0.4 s).
        air = [(500_000_000 + i * 500_000, 0.0, 0.0) for i in range(1000)]
        samples = air + _samples(recording)[:600 + 500]
        for i in range(0, len(samples), 50):
            if i == 50:
                time.sleep(0.5)
            for ns, f, d in samples[i:i + 50]:
                fw.publish(_fw(ns, f))
                js.publish(_js(ns, d))
            executor.spin_once(timeout_sec=0.005)
        assert spin_until(executor, lambda: any(
            m.status == ImpedanceEstimate.STATUS_IDENTIFYING and m.header.stamp.sec == 1
            and m.header.stamp.nanosec >= 540_000_000 for m in received), guard_s=20.0)
        assert proc.poll() is None
        proc.send_signal(signal.SIGINT)
        assert spin_until(executor, lambda: any(m.status != 0 for m in received),
                          guard_s=10.0)
        out, err = proc.communicate(timeout=15.0)
        assert proc.returncode == 0, err
        ended = [m for m in received if m.status != 0]
        assert [(m.status, m.step_index) for m in ended] == [
            (ImpedanceEstimate.STATUS_TRUNCATED, 1)]
        assert ended[0].reason == 'the node was stopped (SIGINT) before lift-off'
        assert ended[0].stiffness_n_per_m == pytest.approx(3000.0, rel=0.02)
        assert 'Traceback' not in err
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
        executor.shutdown()
        test.destroy_node()
