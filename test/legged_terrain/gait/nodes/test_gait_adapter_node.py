"""gait_adapter over real DDS: safe default, adaptation, fallbacks with reasons, restart."""

import math
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from legged_terrain_msgs.msg import GaitParameters, ImpedanceEstimate, TerrainEstimate
import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter

from legged_terrain.gait.nodes.gait_adapter import GaitAdapter
from legged_terrain.ros import qos
from legged_terrain.ros.time import s_to_stamp

pytestmark = pytest.mark.ros

NAMES = ['ESBR', 'PS1', 'PS2', 'PS3', 'PS4']
TIMEOUT_S = 15.0


def terrain_msg(stamp, label='ESBR', confidence=1.0, scores=None,
                status=TerrainEstimate.STATUS_OK):
    message = TerrainEstimate()
    message.header.stamp = s_to_stamp(stamp)
    message.label = label
    message.status = status
    message.confidence = confidence
    message.class_names = list(NAMES)
    message.class_scores = scores if scores is not None else [
        1.0 if name == label else 0.0 for name in NAMES]
    message.stiffness_n_per_m = math.nan
    message.damping_n_s_per_m = math.nan
    return message


def impedance_msg(stamp, leg='rf', k=2000.0, status=ImpedanceEstimate.STATUS_FINAL):
    message = ImpedanceEstimate()
    message.header.stamp = s_to_stamp(stamp)
    message.header.frame_id = f'{leg}_foot'
    message.leg = leg
    message.status = status
    message.stiffness_n_per_m = k
    message.damping_n_s_per_m = 2.0
    message.stiffness_std_n_per_m = 20.0
    message.damping_std_n_s_per_m = 0.1
    message.converged = True
    message.touchdown_stamp = s_to_stamp(stamp - 0.5)
    return message


class Harness:
    """A test node that feeds the adapter and records what it publishes."""

    def __init__(self, context, legs=('rf',)):
        self.context = context
        self.executor = SingleThreadedExecutor(context=context)
        self.node = rclpy.create_node('gait_adapter_test', context=context)
        self.executor.add_node(self.node)
        self.gait: list[GaitParameters] = []
        self.diagnostics: list[DiagnosticStatus] = []
        self.terrain = self.node.create_publisher(TerrainEstimate, 'terrain/estimate',
                                                  qos.LATCHED)
        self.impedance = {leg: self.node.create_publisher(ImpedanceEstimate, f'{leg}/impedance',
                                                          qos.EVENTS) for leg in legs}
        self.node.create_subscription(GaitParameters, 'gait/parameters', self.gait.append,
                                      qos.LATCHED)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics,
                                      qos.DIAGNOSTICS)
        self.adapter = None

    def _on_diagnostics(self, message):
        self.diagnostics += [s for s in message.status if s.name.endswith('/gait_adapter')]

    def start(self, **overrides):
        """Start a gait_adapter in a context of its own: another DDS participant, as a process."""
        overrides.setdefault('diagnostics_period_s', 0.2)
        overrides.setdefault('legs', ['rf'])
        parameters = [Parameter(name, value=value) for name, value in overrides.items()]
        self.adapter_context = Context()
        rclpy.init(context=self.adapter_context)
        self.adapter = GaitAdapter(context=self.adapter_context, parameter_overrides=parameters)
        self.adapter_executor = SingleThreadedExecutor(context=self.adapter_context)
        self.adapter_executor.add_node(self.adapter)
        return self.adapter

    def stop(self):
        self.adapter_executor.shutdown()
        self.adapter.destroy_node()
        rclpy.try_shutdown(context=self.adapter_context)
        self.adapter = None

    def spin_until(self, predicate, timeout=TIMEOUT_S):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if predicate():
                return True
            if self.adapter is not None:
                self.adapter_executor.spin_once(timeout_sec=0.02)
            self.executor.spin_once(timeout_sec=0.02)
        return bool(predicate())

    def wait_connected(self):
        """Wait for discovery: both directions matched before anything is published."""
        assert self.spin_until(lambda: self.terrain.get_subscription_count() >= 1
                               and all(p.get_subscription_count() >= 1
                                       for p in self.impedance.values())
                               and self.node.count_publishers('gait/parameters') >= 1)

    def send(self, publisher, message, until):
        """Publish ``message`` and wait until a received gait/parameters satisfies ``until``."""
        publisher.publish(message)
        assert self.spin_until(lambda: self.gait and until(self.gait[-1])), (
            f'no matching gait/parameters; last: {self.gait[-1] if self.gait else None}')
        return self.gait[-1]

    def wait_diagnostic(self, predicate):
        assert self.spin_until(lambda: any(predicate(s) for s in self.diagnostics)), (
            [s.message for s in self.diagnostics[-3:]])
        return next(s for s in reversed(self.diagnostics) if predicate(s))

    def close(self):
        if self.adapter is not None:
            self.stop()
        self.node.destroy_node()
        self.executor.shutdown()


def level(status):
    return status.level[0] if isinstance(status.level, bytes) else int(status.level)


WARN = level(DiagnosticStatus(level=DiagnosticStatus.WARN))
OK = level(DiagnosticStatus(level=DiagnosticStatus.OK))


def values(status):
    return {kv.key: kv.value for kv in status.values}


@pytest.fixture()
def harness(rclpy_context):
    h = Harness(rclpy_context)
    yield h
    h.close()


def test_safe_default_with_no_input_and_on_diagnostics(harness):
    harness.start()
    assert harness.spin_until(lambda: harness.gait)
    first = harness.gait[-1]
    assert first.mode == GaitParameters.MODE_SAFE_DEFAULT
    assert first.substrate == 'unknown'
    assert 'no terrain estimate yet' in first.reason
    assert first.softness_index == 1.0
    assert math.degrees(first.hip_initial_angle_rad) == pytest.approx(8.0)
    assert math.degrees(first.knee_initial_angle_rad) == pytest.approx(14.0)
    assert list(first.legs) == ['rf']
    assert list(first.leg_stiffness_n_per_m) == [1500.0]
    assert math.isnan(first.ground_stiffness_n_per_m[0])
    status = harness.wait_diagnostic(lambda s: 'no terrain estimate yet' in s.message)
    assert level(status) == WARN
    assert values(status)['mode'] == 'safe_default'


def test_adapts_then_falls_back_on_stale_nan_unknown_and_contradictory(harness):
    harness.start(hysteresis_count=2, max_softness_step=1.0, max_stiffness_step_ratio=100.0,
                  terrain_stale_after_s=5.0)
    harness.wait_connected()
    waiting = harness.send(harness.terrain, terrain_msg(10.0, 'ESBR'),
                           lambda g: 'waiting for 2' in g.reason)
    assert waiting.mode == GaitParameters.MODE_SAFE_DEFAULT
    adapted = harness.send(harness.terrain, terrain_msg(11.0, 'ESBR'),
                           lambda g: g.mode == GaitParameters.MODE_ADAPTED)
    assert adapted.substrate == 'ESBR'
    assert adapted.softness_index == 0.0
    assert math.degrees(adapted.hip_initial_angle_rad) == pytest.approx(15.0)
    assert math.degrees(adapted.knee_initial_angle_rad) == pytest.approx(28.0)
    assert adapted.header.stamp.sec == 11
    status = harness.wait_diagnostic(lambda s: values(s).get('mode') == 'adapted')
    assert level(status) == OK
    assert status.message == 'adapted to ESBR'

    # Leg stiffness: k_c = 2000 with the leg at 3113 N/m -> ground, then the series set-point.
    ground = 1.0 / (1.0 / 2000.0 - 1.0 / 3113.0)
    leg = harness.send(harness.impedance['rf'], impedance_msg(11.5, k=2000.0),
                       lambda g: not math.isnan(g.ground_stiffness_n_per_m[0]))
    assert leg.ground_stiffness_n_per_m[0] == pytest.approx(ground)
    assert leg.leg_stiffness_n_per_m[0] == pytest.approx(1.0 / (1.0 / 1500.0 - 1.0 / ground))
    assert leg.mode == GaitParameters.MODE_ADAPTED

    # Stale: the impedance stream moves message time on while the classifier is silent.
    stale = harness.send(harness.impedance['rf'], impedance_msg(17.0, k=2000.0),
                         lambda g: g.mode == GaitParameters.MODE_SAFE_DEFAULT)
    assert 'terrain estimate stale (6.0 s)' in stale.reason
    assert stale.softness_index == 1.0
    status = harness.wait_diagnostic(lambda s: 'stale' in s.message)
    assert level(status) == WARN

    # The classifier comes back: adapted again after two agreeing estimates.
    harness.send(harness.terrain, terrain_msg(18.0, 'PS4'), lambda g: 'waiting' in g.reason)
    back = harness.send(harness.terrain, terrain_msg(19.0, 'PS4'),
                        lambda g: g.mode == GaitParameters.MODE_ADAPTED)
    assert back.substrate == 'PS4'

    # NaN confidence: safe at once, counted as a drop, said on /diagnostics.
    nan = harness.send(harness.terrain, terrain_msg(20.0, 'PS4', confidence=math.nan),
                       lambda g: g.mode == GaitParameters.MODE_SAFE_DEFAULT)
    assert 'terrain confidence nan not in [0, 1]' in nan.reason
    status = harness.wait_diagnostic(
        lambda s: values(s).get('dropped.terrain/estimate: invalid') == '1')
    assert 'confidence nan' in status.message

    # Unknown from the classifier.
    harness.send(harness.terrain, terrain_msg(21.0, 'PS4'), lambda g: 'waiting' in g.reason)
    harness.send(harness.terrain, terrain_msg(22.0, 'PS4'),
                 lambda g: g.mode == GaitParameters.MODE_ADAPTED)
    unknown = harness.send(harness.terrain,
                           terrain_msg(23.0, 'unknown', confidence=0.0, scores=[0.0] * 5,
                                       status=TerrainEstimate.STATUS_UNKNOWN),
                           lambda g: g.mode == GaitParameters.MODE_SAFE_DEFAULT)
    assert unknown.reason.startswith('classifier says unknown')
    assert unknown.substrate == 'unknown'

    # Contradictory: label PS1 while the scores favour ESBR.
    harness.send(harness.terrain, terrain_msg(24.0, 'ESBR'), lambda g: 'waiting' in g.reason)
    contradictory = harness.send(
        harness.terrain, terrain_msg(25.0, 'PS1', confidence=0.3,
                                     scores=[0.7, 0.3, 0.0, 0.0, 0.0]),
        lambda g: 'contradicts' in g.reason)
    assert contradictory.mode == GaitParameters.MODE_SAFE_DEFAULT
    harness.wait_diagnostic(
        lambda s: values(s).get('dropped.terrain/estimate: contradictory') == '1')


def test_nan_impedance_and_source_restart(harness):
    harness.start(hysteresis_count=1, max_stiffness_step_ratio=100.0)
    harness.wait_connected()
    nan = harness.send(harness.impedance['rf'], impedance_msg(5.0, k=math.nan),
                       lambda g: 'impedance stiffness nan' in g.reason)
    assert nan.leg_stiffness_n_per_m[0] == 1500.0
    assert 'default leg set-point' in nan.reason
    harness.wait_diagnostic(lambda s: values(s).get('dropped.rf/impedance: invalid') == '1')
    harness.send(harness.terrain, terrain_msg(100.0, 'PS2', confidence=1.0),
                 lambda g: g.mode == GaitParameters.MODE_ADAPTED)
    # The source restarts: its stamps begin again near zero -> state reset, said why.
    reset = harness.send(harness.impedance['rf'], impedance_msg(3.0, k=2000.0),
                         lambda g: 'jumped back' in g.reason)
    assert reset.mode == GaitParameters.MODE_SAFE_DEFAULT
    again = harness.send(harness.terrain, terrain_msg(4.0, 'PS2'),
                         lambda g: g.mode == GaitParameters.MODE_ADAPTED)
    assert again.substrate == 'PS2'


def test_provisional_estimates_move_time_on(harness):
    adapter = harness.start(hysteresis_count=1, max_softness_step=1.0, terrain_stale_after_s=2.0)
    harness.wait_connected()
    harness.send(harness.terrain, terrain_msg(30.0, 'PS1'),
                 lambda g: g.mode == GaitParameters.MODE_ADAPTED)
    # Provisional estimates change no set-point, but their stamps are message time: the
    # terrain estimate turns stale when they have gone on more than 2 s past it.
    count = len(harness.gait)
    for i in range(1, 22):
        harness.impedance['rf'].publish(impedance_msg(30.0 + 0.1 * i, k=2000.0,
                                                      status=ImpedanceEstimate.STATUS_IDENTIFYING))
    assert harness.spin_until(lambda: harness.gait[-1].mode == GaitParameters.MODE_SAFE_DEFAULT)
    assert len(harness.gait) == count + 1  # nothing in between: only the stamp moved
    stale = harness.gait[-1]
    assert 'terrain estimate stale (2.1 s)' in stale.reason
    assert stale.header.stamp.sec == 32 and stale.header.stamp.nanosec == 100_000_000
    assert adapter._core.now_s == 32.1


def test_adapter_restart_picks_up_the_latched_estimate(harness):
    harness.start(hysteresis_count=1, max_softness_step=1.0)
    harness.wait_connected()
    harness.send(harness.terrain, terrain_msg(50.0, 'PS3'),
                 lambda g: g.mode == GaitParameters.MODE_ADAPTED)
    harness.stop()
    count = len(harness.gait)
    # A new adapter joins while the latched estimate is still offered: it starts safe and
    # adapts from the latched estimate with no new step.
    harness.start(hysteresis_count=1, max_softness_step=1.0)
    assert harness.spin_until(lambda: len(harness.gait) > count
                              and harness.gait[-1].mode == GaitParameters.MODE_ADAPTED)
    restarted = harness.gait[count:]
    assert restarted[-1].substrate == 'PS3'
    assert restarted[-1].header.stamp.sec == 50


def test_internal_error_still_publishes_a_safe_default(harness):
    adapter = harness.start(hysteresis_count=1)
    harness.wait_connected()
    harness.send(harness.terrain, terrain_msg(5.0, 'PS1'),
                 lambda g: g.mode == GaitParameters.MODE_ADAPTED)

    def broken(observation):
        raise ZeroDivisionError('simulated bug')

    adapter._core.update_terrain = broken
    output = harness.send(harness.terrain, terrain_msg(6.0, 'PS1'),
                          lambda g: g.mode == GaitParameters.MODE_SAFE_DEFAULT)
    assert output.reason.startswith('internal error on terrain/estimate')
    harness.wait_diagnostic(
        lambda s: values(s).get('dropped.terrain/estimate: internal error') == '1')


def test_invalid_parameters_raise_value_error(rclpy_context):
    with pytest.raises(ValueError, match='leg_stiffness_max_n_per_m'):
        GaitAdapter(context=rclpy_context, parameter_overrides=[
            Parameter('leg_stiffness_min_n_per_m', value=20000.0)])
    with pytest.raises(ValueError, match='min_confidence'):
        GaitAdapter(context=rclpy_context, parameter_overrides=[
            Parameter('min_confidence', value=2.0)])
    with pytest.raises(ValueError, match='class_softness'):
        GaitAdapter(context=rclpy_context, parameter_overrides=[
            Parameter('class_names', value=['ESBR', 'PS4']),
            Parameter('class_softness', value=[0.0])])


def test_run_time_parameters_are_validated_and_applied(rclpy_context):
    adapter = GaitAdapter(context=rclpy_context, parameter_overrides=[
        Parameter('legs', value=['hade'])])
    try:
        result = adapter.set_parameters([Parameter('softness_deadband', value=3.0)])[0]
        assert not result.successful
        result = adapter.set_parameters([Parameter('hysteresis_count', value=0)])[0]
        assert not result.successful
        result = adapter.set_parameters([Parameter('legs', value=['rf'])])[0]
        assert not result.successful
        result = adapter.set_parameters(
            [Parameter('target_total_stiffness_n_per_m', value=2000.0)])[0]
        assert result.successful
        assert list(adapter._core.output.leg_stiffness_n_per_m) == [2000.0]
    finally:
        adapter.destroy_node()


PROFILE_FIELDS = ('touchdown_angle_rad', 'hip_initial_angle_rad', 'knee_initial_angle_rad',
                  'lift_rate_m_per_s', 'drop_rate_m_per_s', 'lift_height_m')


def test_with_gait_profile_none_only_the_stiffness_and_terrain_fields_are_published(harness):
    # A robot whose planner owns the gait (a description's gait.profile: none).
    harness.start(gait_profile='none', hysteresis_count=1, max_softness_step=1.0,
                  max_stiffness_step_ratio=100.0)
    harness.wait_connected()
    assert harness.spin_until(lambda: harness.gait)
    first = harness.gait[-1]
    assert all(math.isnan(getattr(first, f)) for f in PROFILE_FIELDS)
    assert first.leg_stiffness_n_per_m[0] == 1500.0  # the safe default: the target (rigid)
    assert first.target_total_stiffness_n_per_m == 1500.0
    # The leg set-point follows the identified ground: k_c = 2000 N/m with the leg at K_s.
    ground = 1.0 / (1.0 / 2000.0 - 1.0 / 3113.0)
    leg = harness.send(harness.impedance['rf'], impedance_msg(11.5, k=2000.0),
                       lambda g: not math.isnan(g.ground_stiffness_n_per_m[0]))
    assert leg.ground_stiffness_n_per_m[0] == pytest.approx(ground)
    assert leg.leg_stiffness_n_per_m[0] == pytest.approx(1.0 / (1.0 / 1500.0 - 1.0 / ground))
    # A terrain estimate still gives the substrate and softness; the profile stays undriven.
    adapted = harness.send(harness.terrain, terrain_msg(12.0, 'PS2'),
                           lambda g: g.mode == GaitParameters.MODE_ADAPTED)
    assert adapted.substrate == 'PS2' and 0.0 < adapted.softness_index < 1.0
    assert all(math.isnan(getattr(adapted, f)) for f in PROFILE_FIELDS)
    status = harness.wait_diagnostic(lambda s: values(s).get('mode') == 'adapted')
    assert values(status)['gait_profile'] == 'none'


def test_the_default_profile_is_frog_i_and_an_unknown_one_is_refused(harness, rclpy_context):
    harness.start()
    harness.wait_connected()
    assert harness.spin_until(lambda: harness.gait)
    assert all(math.isfinite(getattr(harness.gait[-1], f)) for f in PROFILE_FIELDS)
    with pytest.raises(ValueError, match=r"^gait_adapter: parameter gait_profile: expected one "
                                         r"of frog_i, none, got 'trot'$"):
        GaitAdapter(context=rclpy_context,
                    parameter_overrides=[Parameter('gait_profile', value='trot')])
