"""The planner's topics as a contract, over real DDS (docs/planner_contract.md).

terrain/estimate and gait/parameters are latched: a subscriber that joins late gets the latest
message at once, and only that one. Publisher and subscribers live in separate rclpy contexts,
i.e. separate DDS participants, as separate processes would.
"""

import importlib.util
import math
from pathlib import Path
import time

from legged_terrain_msgs.msg import GaitParameters, TerrainEstimate
import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from legged_terrain.gait.nodes.gait_adapter import GaitAdapter
from legged_terrain.ros import qos
from legged_terrain.ros.time import s_to_stamp

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parents[1]
TIMEOUT_S = 15.0


def load_example():
    spec = importlib.util.spec_from_file_location(
        'planner_subscriber_example', ROOT / 'examples' / 'planner_subscriber.py')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def estimate(stamp, label, step_index):
    message = TerrainEstimate()
    message.header.stamp = s_to_stamp(stamp)
    message.label = label
    message.status = TerrainEstimate.STATUS_OK
    message.confidence = 1.0
    message.class_names = ['ESBR', 'PS1', 'PS2', 'PS3', 'PS4']
    message.class_scores = [1.0 if n == label else 0.0 for n in message.class_names]
    message.leg = 'rf'
    message.step_index = step_index
    message.stiffness_n_per_m = 2500.0
    message.damping_n_s_per_m = 2.0
    message.model_id = 'test-model'
    return message


class Participant:
    """One rclpy context with its own executor: a DDS participant of its own."""

    def __init__(self):
        self.context = Context()
        rclpy.init(context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.nodes = []

    def add(self, node):
        self.nodes.append(node)
        self.executor.add_node(node)
        return node

    def node(self, name):
        return self.add(rclpy.create_node(name, context=self.context))

    def close(self):
        self.executor.shutdown()
        for node in self.nodes:
            node.destroy_node()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture()
def participants():
    made = []

    def make():
        made.append(Participant())
        return made[-1]

    yield make
    for participant in reversed(made):
        participant.close()


def spin_until(participants, predicate, timeout=TIMEOUT_S):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        for participant in participants:
            participant.executor.spin_once(timeout_sec=0.02)
    return bool(predicate())


def test_latched_profile_is_reliable_transient_local_depth_1():
    assert qos.LATCHED.reliability == ReliabilityPolicy.RELIABLE
    assert qos.LATCHED.durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert qos.LATCHED.history == HistoryPolicy.KEEP_LAST
    assert qos.LATCHED.depth == 1


def test_late_subscriber_gets_the_latest_estimate_at_once(participants):
    source = participants()
    publisher_node = source.node('classifier_stand_in')
    publisher = publisher_node.create_publisher(TerrainEstimate, 'terrain/estimate', qos.LATCHED)
    publisher.publish(estimate(10.0, 'PS1', 3))
    publisher.publish(estimate(12.0, 'PS2', 4))  # the latest: the only one a late joiner sees

    planner = participants()
    received = []
    subscriber = planner.node('late_planner')
    subscriber.create_subscription(TerrainEstimate, 'terrain/estimate', received.append,
                                   qos.LATCHED)
    assert spin_until([source, planner], lambda: received)
    # Give a second delivery every chance to show up before checking there is none.
    spin_until([source, planner], lambda: len(received) > 1, timeout=1.0)
    assert len(received) == 1
    got = received[0]
    assert (got.label, got.step_index, got.header.stamp.sec) == ('PS2', 4, 12)
    assert got.stiffness_n_per_m == 2500.0
    assert list(got.class_scores) == [0.0, 0.0, 1.0, 0.0, 0.0]
    infos = subscriber.get_publishers_info_by_topic('terrain/estimate')
    assert [i.qos_profile.durability for i in infos] == [DurabilityPolicy.TRANSIENT_LOCAL]


def test_example_planner_joins_late_and_gets_both_topics(participants):
    example = load_example()
    graph = participants()
    classifier = graph.node('classifier_stand_in')
    publisher = classifier.create_publisher(TerrainEstimate, 'terrain/estimate', qos.LATCHED)
    adapter = graph.add(GaitAdapter(context=graph.context, parameter_overrides=[
        Parameter('hysteresis_count', value=1), Parameter('max_softness_step', value=1.0)]))
    publisher.publish(estimate(20.0, 'PS4', 9))
    assert spin_until([graph], lambda: adapter._core.output.substrate == 'PS4')

    planner = participants()
    node = planner.add(example.PlannerSubscriber(context=planner.context, parameter_overrides=[
        Parameter('max_age_s', value=0.0)]))
    assert spin_until([graph, planner], lambda: node.last_decision is not None
                      and node.last_gait is not None
                      and node.last_gait.mode == GaitParameters.MODE_ADAPTED)
    assert node.last_estimate.label == 'PS4'
    assert node.last_decision.action == 'proceed'
    assert node.last_gait.substrate == 'PS4'
    assert math.degrees(node.last_gait.hip_initial_angle_rad) == pytest.approx(8.0)


@pytest.mark.parametrize(('use_sim_time', 'action'), [(True, 'proceed'), (False, 'cautious')])
def test_example_planner_on_a_replay_needs_use_sim_time(participants, use_sim_time, action):
    """A replay stamps with bag time (20 s here) and publishes it on /clock: only a planner
    following /clock finds the fresh estimate fresh; on the wall clock it is decades old."""
    example = load_example()
    source = participants()
    replay = source.node('replay_stand_in')
    clock = replay.create_publisher(Clock, '/clock', qos.CLOCK)
    publisher = replay.create_publisher(TerrainEstimate, 'terrain/estimate', qos.LATCHED)
    planner = participants()
    node = planner.add(example.PlannerSubscriber(context=planner.context, parameter_overrides=[
        Parameter('use_sim_time', value=use_sim_time)]))

    def clock_followed() -> bool:
        clock.publish(Clock(clock=s_to_stamp(20.0)))
        return not use_sim_time or node.get_clock().now().nanoseconds == 20 * 10**9

    assert spin_until([source, planner], clock_followed)
    publisher.publish(estimate(20.0, 'PS4', 9))
    assert spin_until([source, planner], lambda: node.last_decision is not None)
    assert node.last_decision.action == action


@pytest.mark.parametrize(('status', 'label', 'action'), [
    (TerrainEstimate.STATUS_OK, 'ESBR', 'proceed'),
    (TerrainEstimate.STATUS_LOW_CONFIDENCE, 'PS1', 'slow_down'),
    (TerrainEstimate.STATUS_UNKNOWN, 'unknown', 'cautious'),
    (TerrainEstimate.STATUS_STALE, 'PS2', 'cautious'),
])
def test_example_decisions_follow_the_status(status, label, action):
    example = load_example()
    message = estimate(1.0, label, 1)
    message.status = status
    assert example.decide(message, math.nan, 10.0).action == action
    # Older than the planner's own limit: cautious whatever the status says.
    assert example.decide(estimate(1.0, 'ESBR', 1), 11.0, 10.0).action == 'cautious'
