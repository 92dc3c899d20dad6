"""FROG-I nodes over real DDS: extractor -> classifier, latched estimate, refusals, simulator."""

import math
import time

from geometry_msgs.msg import WrenchStamped
from legged_terrain_msgs.msg import StepFeatures, TerrainEstimate, TerrainGroundTruth
import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from support.processes import interrupt_once_started

from frog_terrain.errors import FrogTerrainError
from frog_terrain.features import ExtractorConfig, StepWindowExtractor
from frog_terrain.knn import KnnConfig, WeightedKnn
from frog_terrain.model import save_model
from frog_terrain.nodes.feature_extractor import FeatureExtractorNode
from frog_terrain.nodes.frog_simulator import FrogSimulatorNode
from frog_terrain.nodes.sensor_msgs_frog import foot_wrench_msg, joint_state_msg
from frog_terrain.nodes.substrate_classifier import DEFAULT_MODEL, SubstrateClassifierNode
from legged_terrain.ros import qos

pytestmark = pytest.mark.ros

TIMEOUT_S = 15.0
LEGS = ('rf', 'lf', 'rh', 'lh')
JOINTS = tuple(f'{leg}_{j}' for leg in LEGS for j in ('hip', 'knee'))
DT_NS = 2_000_000
WINDOW_S = 0.2


def _trace(n=400):
    """Return hand-made samples: rf in the air for 0.3 s, touchdown at sample 200."""
    rng = np.random.default_rng(1)
    force = np.full((n, 4), 150.0)
    force[50:200, 0] = 0.0
    position = rng.normal(0.0, 0.01, (n, 8))
    command = np.zeros((n, 8))
    current = rng.normal(2.0, 0.2, (n, 8))
    return force, position, command, current


def _expected_features(params):
    cfg = ExtractorConfig(window_s=WINDOW_S)
    ex = StepWindowExtractor(cfg)
    force, position, command, current = _trace()
    out = []
    for i in range(len(force)):
        out += ex.add_sample(10**9 + i * DT_NS, force[i], position[i], command[i], current[i])
    assert len(out) == 1
    return cfg.names, out[0].values


def _model(tmp_path, names, values):
    """A model whose class PS2 sits on the expected features and ESBR far from them."""
    rng = np.random.default_rng(2)
    near = values + rng.normal(0.0, 0.01, (6, len(values))) * (np.abs(values) + 1.0)
    far = values + 50.0 + rng.normal(0.0, 0.01, (6, len(values)))
    model = WeightedKnn(names, np.vstack([near, far]), ['PS2'] * 6 + ['ESBR'] * 6,
                        KnnConfig(k=3))
    path = tmp_path / 'model.npz'
    save_model(path, model)
    return path


class Harness:
    """One executor with the nodes under test and a test node that publishes and records."""

    def __init__(self, context):
        self.context = context
        self.executor = SingleThreadedExecutor(context=context)
        self.node = rclpy.create_node('frog_nodes_test', context=context)
        self.executor.add_node(self.node)
        self.nodes = []
        self.estimates = []
        self.features = []
        self.node.create_subscription(TerrainEstimate, 'terrain/estimate',
                                      self.estimates.append, qos.LATCHED)
        self.node.create_subscription(StepFeatures, 'step_features', self.features.append,
                                      qos.EVENTS)
        self.states = self.node.create_publisher(JointState, 'joint_states', qos.SENSOR_PUB)
        self.commands = self.node.create_publisher(JointState, 'joint_commands', qos.SENSOR_PUB)
        self.wrenches = {leg: self.node.create_publisher(WrenchStamped, f'{leg}/foot_wrench',
                                                         qos.SENSOR_PUB) for leg in LEGS}
        self.features_pub = self.node.create_publisher(StepFeatures, 'step_features',
                                                       qos.EVENTS)

    def add(self, node):
        self.nodes.append(node)
        self.executor.add_node(node)
        return node

    def spin_until(self, predicate, timeout=TIMEOUT_S):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if predicate():
                return True
            self.executor.spin_once(timeout_sec=0.02)
        return predicate()

    def wait_matched(self, publisher, count=1):
        assert self.spin_until(lambda: publisher.get_subscription_count() >= count)

    def publish_trace(self, extractor):
        force, position, command, current = _trace()
        for pub in [self.states, self.commands, *self.wrenches.values()]:
            self.wait_matched(pub)
        for i in range(len(force)):
            stamp = 10**9 + i * DT_NS
            self.states.publish(joint_state_msg(stamp, JOINTS, position[i], None, current[i]))
            self.commands.publish(joint_state_msg(stamp, JOINTS, command[i]))
            for j, leg in enumerate(LEGS):
                self.wrenches[leg].publish(foot_wrench_msg(stamp, leg, force[i, j]))
            # Let the extractor keep up (its subscriptions are best effort), without timing.
            target = i + 1
            self.spin_until(lambda t=target: extractor.extractor.last_stamp_ns is not None
                            and extractor.extractor.last_stamp_ns >= 10**9 + (t - 1) * DT_NS,
                            timeout=2.0)

    def close(self):
        for node in self.nodes:
            self.executor.remove_node(node)
            node.destroy_node()
        self.node.destroy_node()
        self.executor.shutdown()


@pytest.fixture()
def harness(rclpy_context):
    h = Harness(rclpy_context)
    yield h
    h.close()


def test_extractor_and_classifier_over_dds_with_a_late_subscriber(harness, tmp_path,
                                                                  rclpy_context):
    names, values = _expected_features({})
    model = _model(tmp_path, names, values)
    extractor = harness.add(FeatureExtractorNode(
        context=rclpy_context,
        parameter_overrides=[Parameter('window_s', Parameter.Type.DOUBLE, WINDOW_S)]))
    classifier = harness.add(SubstrateClassifierNode(
        context=rclpy_context,
        parameter_overrides=[Parameter('model_path', Parameter.Type.STRING, str(model))]))
    # At start: 'unknown', latched.
    assert harness.spin_until(lambda: len(harness.estimates) >= 1)
    assert harness.estimates[0].label == 'unknown'
    assert harness.estimates[0].status == TerrainEstimate.STATUS_UNKNOWN
    harness.publish_trace(extractor)
    assert harness.spin_until(lambda: len(harness.features) >= 1)
    msg = harness.features[0]
    assert msg.leg == 'rf' and msg.step_index == 1
    assert list(msg.names) == list(names)
    np.testing.assert_allclose(msg.values, values)  # same as the core on the same samples
    assert msg.joint_sample_count == 101
    assert harness.spin_until(lambda: any(e.label == 'PS2' for e in harness.estimates))
    est = [e for e in harness.estimates if e.label == 'PS2'][-1]
    assert est.status == TerrainEstimate.STATUS_OK and est.confidence == pytest.approx(1.0)
    assert list(est.class_names) == ['ESBR', 'PS2']
    assert est.leg == 'rf' and est.step_index == 1
    assert math.isnan(est.stiffness_n_per_m)
    assert len(est.model_id) == 64
    # A late subscriber gets the latest estimate at once (latched).
    late = []
    harness.node.create_subscription(TerrainEstimate, 'terrain/estimate', late.append,
                                     qos.LATCHED)
    assert harness.spin_until(lambda: len(late) >= 1)
    assert len(late) == 1 and late[0].label == 'PS2'
    assert classifier.classified == 1


def test_classifier_publishes_unknown_for_bad_features(harness, tmp_path, rclpy_context):
    names, values = _expected_features({})
    model = _model(tmp_path, names, values)
    classifier = harness.add(SubstrateClassifierNode(
        context=rclpy_context,
        parameter_overrides=[Parameter('model_path', Parameter.Type.STRING, str(model))]))
    harness.wait_matched(harness.features_pub)
    bad = StepFeatures()
    bad.leg = 'rf'
    bad.step_index = 4
    bad.names = list(names[:-1])
    bad.values = [float(v) for v in values[:-1]]
    harness.features_pub.publish(bad)
    assert harness.spin_until(lambda: classifier.drops.counts.get('feature_names_mismatch'))
    nan = StepFeatures()
    nan.leg = 'lf'
    nan.step_index = 5
    nan.names = list(names)
    nan.values = [math.nan] + [float(v) for v in values[1:]]
    harness.features_pub.publish(nan)
    assert harness.spin_until(lambda: classifier.drops.counts.get('non_finite_features'))
    assert harness.spin_until(lambda: any(e.step_index == 5 for e in harness.estimates))
    last = harness.estimates[-1]
    assert last.label == 'unknown' and last.status == TerrainEstimate.STATUS_UNKNOWN
    assert last.confidence == 0.0
    # Reordered names are classified (matched by name).
    ok = StepFeatures()
    ok.leg = 'rh'
    ok.step_index = 6
    ok.names = list(reversed(names))
    ok.values = [float(v) for v in reversed(values)]
    harness.features_pub.publish(ok)
    assert harness.spin_until(lambda: any(e.step_index == 6 for e in harness.estimates))
    assert harness.estimates[-1].label == 'PS2'
    # The model's names, with one value too few.
    short = StepFeatures()
    short.leg, short.step_index = 'lh', 7
    short.names = list(names)
    short.values = [float(v) for v in values[:-1]]
    harness.features_pub.publish(short)
    assert harness.spin_until(lambda: any(e.step_index == 7 for e in harness.estimates))
    assert harness.estimates[-1].label == 'unknown'
    assert classifier.drops.counts['feature_names_mismatch'] == 2


def test_classifier_refuses_to_start_without_a_usable_model(rclpy_context, tmp_path):
    with pytest.raises(ValueError, match='cannot start.*does not exist'):
        SubstrateClassifierNode(context=rclpy_context, parameter_overrides=[
            Parameter('model_path', Parameter.Type.STRING, str(tmp_path / 'none.npz'))])
    junk = tmp_path / 'junk.npz'
    junk.write_bytes(b'PK\x03\x04 not really')
    with pytest.raises(FrogTerrainError, match='cannot start.*not a readable model'):
        SubstrateClassifierNode(context=rclpy_context, parameter_overrides=[
            Parameter('model_path', Parameter.Type.STRING, str(junk))])
    with pytest.raises(ValueError, match='min_confidence'):
        SubstrateClassifierNode(context=rclpy_context, parameter_overrides=[
            Parameter('min_confidence', Parameter.Type.DOUBLE, 2.0)])


def test_default_model_ships_and_classifier_starts_with_defaults(rclpy_context):
    # Trained on about 7,700 windows of crossing walks (frog_terrain.live_training): 4.2 MB.
    assert DEFAULT_MODEL.is_file() and DEFAULT_MODEL.stat().st_size < 5_000_000
    node = SubstrateClassifierNode(context=rclpy_context)
    try:
        assert node.model.classes == ('ESBR', 'PS1', 'PS2', 'PS3', 'PS4')
        assert len(node.model.names) == 100
        assert node.model.calibration is not None  # calibrated: it can say 'unknown'
    finally:
        node.destroy_node()


def test_extractor_invalid_parameters(rclpy_context):
    for name, kind, value in [('window_s', Parameter.Type.DOUBLE, -1.0),
                              ('touchdown_source', Parameter.Type.STRING, 'vision'),
                              ('force_threshold_v', Parameter.Type.DOUBLE, 9.0),
                              ('legs', Parameter.Type.STRING_ARRAY, ['rf', 'rf'])]:
        with pytest.raises(ValueError):
            FeatureExtractorNode(context=rclpy_context,
                                 parameter_overrides=[Parameter(name, kind, value)])


def test_extractor_counts_missing_joints(harness, rclpy_context):
    extractor = harness.add(FeatureExtractorNode(context=rclpy_context))
    harness.wait_matched(harness.states)
    harness.states.publish(joint_state_msg(10**9, JOINTS[:-1], np.zeros(7), None, np.zeros(7)))
    assert harness.spin_until(lambda: extractor.drops.counts.get('missing_joint') == 1)


def test_simulator_publishes_the_contract(harness, rclpy_context):
    states, wrenches, truth = [], [], []
    harness.node.create_subscription(JointState, 'joint_states', states.append, qos.SENSOR)
    harness.node.create_subscription(WrenchStamped, 'lh/foot_wrench', wrenches.append,
                                     qos.SENSOR)
    harness.node.create_subscription(TerrainGroundTruth, 'ground_truth/terrain', truth.append,
                                     qos.LATCHED)
    sim = harness.add(FrogSimulatorNode(context=rclpy_context, parameter_overrides=[
        Parameter('substrate', Parameter.Type.STRING, 'PS3')]))
    assert harness.spin_until(lambda: len(states) >= 3 and len(wrenches) >= 3 and truth)
    assert list(states[0].name) == list(JOINTS)
    assert len(states[0].effort) == 8 and len(states[0].position) == 8
    assert wrenches[0].header.frame_id == 'lh_foot'
    assert truth[0].label == 'PS3' and truth[0].compliance_m_per_n == pytest.approx(3.333e-5)
    # Same stamps on every topic of one tick; stamps step by 2 ms.
    stamps = {s.header.stamp.sec * 10**9 + s.header.stamp.nanosec for s in states}
    wstamps = {w.header.stamp.sec * 10**9 + w.header.stamp.nanosec for w in wrenches}
    assert stamps & wstamps
    assert all(s % DT_NS == 0 for s in stamps)
    # Substrate changes at run time republish the ground truth; invalid names are refused.
    result = sim.set_parameters([Parameter('substrate', Parameter.Type.STRING, 'PS1')])[0]
    assert result.successful
    assert harness.spin_until(lambda: truth[-1].label == 'PS1')
    result = sim.set_parameters([Parameter('substrate', Parameter.Type.STRING, 'mud')])[0]
    assert not result.successful and 'unknown substrate' in result.reason
    with pytest.raises(ValueError, match='unknown substrate'):
        FrogSimulatorNode(context=rclpy_context, parameter_overrides=[
            Parameter('substrate', Parameter.Type.STRING, 'mud')])
    with pytest.raises(ValueError):
        FrogSimulatorNode(context=rclpy_context, parameter_overrides=[
            Parameter('real_time_factor', Parameter.Type.DOUBLE, 0.0)])


FROG_EXECUTABLES = ('frog_simulator', 'feature_extractor', 'substrate_classifier')


@pytest.fixture(scope='module')
def configured_runs():
    """Start each FROG-I node module with config/graph.yaml (all at once), SIGINT each after
    its first [INFO] line.

    Returns, per module, (running then, its exit status after SIGINT, its output).
    """
    import os
    from pathlib import Path
    import subprocess
    import sys
    params = Path(__file__).resolve().parents[3] / 'config' / 'graph.yaml'
    procs = {}
    for module in FROG_EXECUTABLES:
        code = f'import sys; from frog_terrain.nodes.{module} import main; sys.exit(main())'
        name = module if module.startswith('frog_') else f'frog_{module}'
        procs[module] = subprocess.Popen(
            [sys.executable, '-c', code, '--ros-args', '-r', f'__node:={name}',
             '--params-file', str(params)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
            text=True, env=dict(os.environ))
    return interrupt_once_started(procs, 'stdout')


@pytest.mark.parametrize('module', FROG_EXECUTABLES)
def test_executable_starts_with_config_file_and_exits_cleanly_on_sigint(module,
                                                                        configured_runs):
    running, returncode, output = configured_runs[module]
    assert running and '[INFO]' in output, output
    assert returncode == 0, output


def test_extractor_with_contact_messages_opens_windows_at_touchdown_stamp(harness,
                                                                          rclpy_context):
    from legged_terrain_msgs.msg import ContactState

    from legged_terrain.ros.time import ns_to_stamp
    extractor = harness.add(FeatureExtractorNode(context=rclpy_context, parameter_overrides=[
        Parameter('window_s', Parameter.Type.DOUBLE, WINDOW_S),
        Parameter('touchdown_source', Parameter.Type.STRING, 'contact')]))
    contact = harness.node.create_publisher(ContactState, 'lf/contact', qos.EVENTS)
    harness.wait_matched(contact)
    msg = ContactState()
    msg.leg = 'lf'
    msg.phase = ContactState.PHASE_COLLIDING
    msg.step_index = 42
    msg.touchdown_stamp = ns_to_stamp(10**9 + 100 * DT_NS)
    msg.header.stamp = msg.touchdown_stamp
    contact.publish(msg)
    assert harness.spin_until(lambda: len(extractor.extractor.open_windows) == 1)
    harness.publish_trace(extractor)
    assert harness.spin_until(lambda: len(harness.features) >= 1)
    got = harness.features[0]
    assert (got.leg, got.step_index) == ('lf', 42)
    assert got.window_start.sec * 10**9 + got.window_start.nanosec == 10**9 + 100 * DT_NS
    assert got.joint_sample_count == 101
    # Force-detected touchdowns are off in this mode: rf's touchdown opened no window.
    assert harness.spin_until(lambda: False, timeout=0.3) is False
    assert [f.leg for f in harness.features] == ['lf']


def test_simulator_behind_schedule_drops_its_backlog_once(rclpy_context, monkeypatch):
    # The wall clock jumps 2 s between two timer callbacks: at most 0.5 s of samples goes out,
    # the rest is dropped and counted once, and is never due again.
    from types import SimpleNamespace

    from frog_terrain.nodes import frog_simulator
    wall = [100.0]
    monkeypatch.setattr(frog_simulator, 'time', SimpleNamespace(monotonic=lambda: wall[0]))
    sim = FrogSimulatorNode(context=rclpy_context, parameter_overrides=[
        Parameter('publish_clock', Parameter.Type.BOOL, False)])
    try:
        sim._timer.cancel()  # driven by hand
        wall[0] = 102.0  # 1000 samples due at 500 Hz
        sim._on_timer()
        assert sim.published_ticks == 250 and sim.drops.counts['behind_real_time'] == 750
        wall[0] = 102.25  # on schedule again: the 125 samples due since, nothing dropped
        sim._on_timer()
        assert sim.published_ticks == 375 and sim.drops.counts['behind_real_time'] == 750
    finally:
        sim.destroy_node()


GENERIC = [  # two legs of the harness, their own joint names, counts, no commands, no currents
    Parameter('description', Parameter.Type.STRING, 'two_legs'),
    Parameter('legs', Parameter.Type.STRING_ARRAY, ['rf', 'lf']),
    Parameter('joint_names', Parameter.Type.STRING_ARRAY, list(JOINTS[:3])),
    Parameter('joints_per_leg', Parameter.Type.INTEGER_ARRAY, [2, 1]),
    Parameter('force_scale', Parameter.Type.DOUBLE_ARRAY, [2.0, 2.0]),
    Parameter('force_units', Parameter.Type.STRING, 'newtons'),
    Parameter('use_commands', Parameter.Type.BOOL, False),
    Parameter('use_efforts', Parameter.Type.BOOL, False)]


def test_extractor_with_a_generic_layout_over_dds_reads_only_what_it_needs(harness,
                                                                           rclpy_context):
    from frog_terrain.features import FeatureLayout
    extractor = harness.add(FeatureExtractorNode(context=rclpy_context, parameter_overrides=[
        *GENERIC, Parameter('window_s', Parameter.Type.DOUBLE, WINDOW_S)]))
    # Force features only: no joint stream is subscribed, the force is scaled to newtons.
    assert set(extractor.received) == {'rf/foot_wrench', 'lf/foot_wrench'}
    assert extractor.config.names == FeatureLayout(
        legs=('rf', 'lf'), joints=((JOINTS[0], JOINTS[1]), (JOINTS[2],)),
        force_units='newtons', commands=False, currents=False).names
    force, *_ = _trace()
    for leg in ('rf', 'lf'):
        harness.wait_matched(harness.wrenches[leg])
    for i in range(len(force)):
        for j, leg in enumerate(('rf', 'lf')):
            harness.wrenches[leg].publish(foot_wrench_msg(10**9 + i * DT_NS, leg, force[i, j]))
        target = 10**9 + i * DT_NS
        harness.spin_until(lambda t=target: (extractor.extractor.last_stamp_ns or 0) >= t,
                           timeout=2.0)
    assert harness.spin_until(lambda: len(harness.features) >= 1)
    msg = harness.features[0]
    assert msg.leg == 'rf' and len(msg.names) == 10
    # rf stands on 150 (x 2 = 300 N) through the 0.2 s window after its touchdown.
    values = dict(zip(msg.names, msg.values, strict=True))
    assert values['force_rf_mean'] == pytest.approx(300.0) and values['force_rf_std'] < 1e-6
    assert values['force_rf_count_above'] == 101  # 300 N > 180 N in each of its 101 samples


def test_classifier_refuses_a_model_of_another_layout(rclpy_context):
    with pytest.raises(FrogTerrainError, match='another layout') as info:
        SubstrateClassifierNode(context=rclpy_context, parameter_overrides=GENERIC)
    text = str(info.value)
    assert '\n' not in text and 'legs rf, lf, rh, lh vs rf, lf' in text
    assert 'feature groups force, error, current vs force' in text


def test_classifier_executable_refuses_a_model_of_another_layout_in_one_line():
    import os
    import subprocess
    import sys
    code = 'import sys; from frog_terrain.nodes.substrate_classifier import main; sys.exit(main())'
    proc = subprocess.run([sys.executable, '-c', code, '--ros-args', '-p', 'legs:=[FR, FL]',
                           '-p', 'use_commands:=false'], capture_output=True, text=True,
                          env=dict(os.environ), timeout=TIMEOUT_S * 2)
    assert proc.returncode == 1
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and 'legs rf, lf, rh, lh vs FR, FL' in lines[0], proc.stderr


def test_simulator_follows_gait_parameters_and_drops_invalid_ones(rclpy_context):
    # The gait adapter's latched set-points reach the simulated legs over DDS; a message with a
    # zero lift height is dropped and counted, never applied.
    from legged_terrain_msgs.msg import GaitParameters
    sim = FrogSimulatorNode(context=rclpy_context, parameter_overrides=[
        Parameter('publish_clock', Parameter.Type.BOOL, False),
        Parameter('follow_gait_parameters', Parameter.Type.BOOL, True)])
    driver = rclpy.create_node('gait_driver', context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    try:
        sim._timer.cancel()  # driven by hand
        executor.add_node(sim)
        executor.add_node(driver)
        pub = driver.create_publisher(GaitParameters, 'gait/parameters', qos.LATCHED)
        msg = GaitParameters()
        msg.touchdown_angle_rad = math.radians(9.0)
        msg.hip_initial_angle_rad = math.radians(12.0)
        msg.knee_initial_angle_rad = math.radians(22.0)
        msg.lift_rate_m_per_s, msg.drop_rate_m_per_s, msg.lift_height_m = 0.2, 0.2, 0.06
        pub.publish(msg)
        end = time.monotonic() + 10.0
        while sim.gaits_applied < 1 and time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
        assert sim.gaits_applied == 1
        bad = GaitParameters()
        bad.knee_initial_angle_rad = math.radians(20.0)
        bad.lift_rate_m_per_s, bad.drop_rate_m_per_s, bad.lift_height_m = 0.2, 0.2, 0.0
        pub.publish(bad)
        end = time.monotonic() + 10.0
        while not sim.drops.counts.get('gait_parameters_invalid') and time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
        assert sim.drops.counts['gait_parameters_invalid'] == 1 and sim.gaits_applied == 1
    finally:
        executor.shutdown()
        driver.destroy_node()
        sim.destroy_node()


def test_classifier_reorders_steps_into_the_moving_legs_frame(harness, tmp_path, rclpy_context):
    from frog_terrain.classifier_frame import CRAWL_ORDER, to_moving_frame
    names, values = _expected_features({})
    # PS2 sits on the lf window's values as the moving frame puts them, ESBR on them as read.
    framed = to_moving_frame(names, values, ['lf'])
    rng = np.random.default_rng(4)
    near = framed + rng.normal(0.0, 0.001, (6, len(values)))
    raw = values + rng.normal(0.0, 0.001, (6, len(values)))
    path = tmp_path / 'framed.npz'
    save_model(path, WeightedKnn(names, np.vstack([near, raw]), ['PS2'] * 6 + ['ESBR'] * 6,
                                 KnnConfig(k=3)), leg_frame=CRAWL_ORDER)
    classifier = harness.add(SubstrateClassifierNode(
        context=rclpy_context,
        parameter_overrides=[Parameter('model_path', Parameter.Type.STRING, str(path))]))
    assert classifier.leg_frame == CRAWL_ORDER
    harness.wait_matched(harness.features_pub)
    for step, leg in ((3, 'lf'), (4, 'xx')):
        msg = StepFeatures()
        msg.leg, msg.step_index = leg, step
        msg.names = list(names)
        msg.values = [float(v) for v in values]
        harness.features_pub.publish(msg)
        assert harness.spin_until(lambda s=step: any(e.step_index == s for e in harness.estimates))
    by_step = {e.step_index: e for e in harness.estimates}
    assert by_step[3].label == 'PS2'  # reordered by its leg, lf
    assert by_step[4].label == 'unknown'  # a leg outside the frame: nothing to reorder by
    assert classifier.drops.counts['unknown_moving_leg'] == 1


def _impedance(stamp_s: float, status: int, k: float, b: float):
    from builtin_interfaces.msg import Time
    from legged_terrain_msgs.msg import ImpedanceEstimate
    msg = ImpedanceEstimate(status=status, stiffness_n_per_m=k, damping_n_s_per_m=b)
    msg.header.stamp = Time(sec=int(stamp_s), nanosec=round((stamp_s % 1) * 1e9))
    return msg


def test_classifier_fills_stiffness_from_final_impedance_and_forgets_it_on_a_restart(
        tmp_path, rclpy_context):
    from builtin_interfaces.msg import Time
    from legged_terrain_msgs.msg import ImpedanceEstimate as Estimate
    names, values = _expected_features({})
    classifier = SubstrateClassifierNode(context=rclpy_context, parameter_overrides=[
        Parameter('model_path', Parameter.Type.STRING, str(_model(tmp_path, names, values)))])

    def step(stamp_s: float, index: int):
        """Classify one step; return the estimate the node published for it."""
        msg = StepFeatures(leg='rf', step_index=index, names=list(names),
                           values=[float(v) for v in values])
        msg.header.stamp = Time(sec=int(stamp_s), nanosec=round((stamp_s % 1) * 1e9))
        classifier._on_features(msg)
        assert classifier._last.step_index == index
        return classifier._last

    try:
        assert math.isnan(step(5.0, 1).stiffness_n_per_m)          # no impedance yet
        classifier._on_impedance('rf', _impedance(5.1, Estimate.STATUS_FINAL, 9000.0, 200.0))
        classifier._on_impedance('lf', _impedance(5.2, Estimate.STATUS_FINAL, 7000.0, 100.0))
        classifier._on_impedance('rh', _impedance(5.3, Estimate.STATUS_FINAL, 2000.0, 50.0))
        classifier._on_impedance('lh', _impedance(5.4, Estimate.STATUS_UNRELIABLE, -1e5, -9.0))
        classifier._on_impedance('lh', _impedance(5.4, Estimate.STATUS_FINAL, math.nan, 1.0))
        estimate = step(6.0, 2)
        # The median of the legs' latest FINAL estimates; UNRELIABLE and NaN ones not used.
        assert (estimate.stiffness_n_per_m, estimate.damping_n_s_per_m) == (7000.0, 100.0)
        assert classifier.drops.counts == {'impedance_non_finite': 1}
        bad = _impedance(6.1, Estimate.STATUS_FINAL, 1.0, 1.0)
        bad.header.stamp.nanosec = 2_000_000_000                   # nanosec past 10^9
        classifier._on_impedance('rf', bad)
        late = StepFeatures(leg='rf', step_index=3, names=list(names),
                            values=[float(v) for v in values])
        late.header.stamp = Time(sec=6, nanosec=3_000_000_000)
        classifier._on_features(late)
        assert classifier.drops.counts['invalid_stamp'] == 2
        glitch = _impedance(1e6, Estimate.STATUS_FINAL, 1.0, 1.0)   # 11 days ahead: a glitch
        classifier._on_impedance('rf', glitch)
        assert classifier.drops.counts['future_stamp'] == 1
        assert step(6.5, 4).stiffness_n_per_m == 7000.0            # the bad ones changed nothing
        # The source restarts (a bag replayed again): the impedance of before is forgotten.
        assert math.isnan(step(1.0, 1).stiffness_n_per_m)
        assert classifier.drops.events == {'source_restart': 1}
    finally:
        classifier.destroy_node()
