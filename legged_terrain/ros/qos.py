"""The one place where the graph's QoS profiles are defined.

- ``SENSOR``: sensor streams (joint_states, joint_commands, <leg>/foot_wrench) as subscribed by
  the estimators: best effort, keep last. The depth is larger than rclpy's
  ``qos_profile_sensor_data`` (5) because the streams run at 0.5-2 kHz and a Python node that
  the scheduler of a busy machine holds off for a while must not lose samples: 1000 is 0.5 s
  at 2 kHz (the nodes take a queue's samples in bursts: legged_terrain.ros.subscriptions).
- ``SENSOR_PUB``: how sources publish those streams: reliable, so that a reliable subscriber
  (the recorder, a replay that waits for the graph) gets every sample; best-effort subscribers
  are compatible with it. ``SENSOR_RELIABLE`` (keep all) is the reliable subscription,
  ``REPLAY_WAIT_PUB`` (keep all) how bag_replay publishes when it waits for the graph.
- ``EVENTS``: derived per-step messages (contact, impedance, step_features): reliable, small depth.
- ``LATCHED``: state that late subscribers need at once (terrain/estimate, gait/parameters,
  ground truth, model info): reliable + transient local + depth 1, like tf2's /tf_static.
- ``CLOCK``: /clock as rosbag2 publishes it.
"""

from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
)

SENSOR_DEPTH = 1000
EVENTS_DEPTH = 50

SENSOR = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=SENSOR_DEPTH,
    reliability=ReliabilityPolicy.BEST_EFFORT,
    durability=DurabilityPolicy.VOLATILE,
)

SENSOR_PUB = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=SENSOR_DEPTH,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

SENSOR_RELIABLE = QoSProfile(
    history=HistoryPolicy.KEEP_ALL,
    depth=SENSOR_DEPTH,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
"""Reliable sensor subscription that keeps every sample delivered until its callback took it,
for readers that must not lose one (the recorder, ``reliable_sensors``): an acknowledged sample
is never overwritten in the reader's history, however far its callbacks lag."""

REPLAY_WAIT_PUB = QoSProfile(
    history=HistoryPolicy.KEEP_ALL,
    depth=SENSOR_DEPTH,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
"""How ``bag_replay`` publishes in wait-for-graph mode: a writer that keeps every sample until
each reliable reader acknowledged it, so that the replay can have a large window of samples in
flight (Fast DDS acknowledges at its heartbeat, every 3 s) without losing one."""

EVENTS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=EVENTS_DEPTH,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

LATCHED = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)

CLOCK = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

DIAGNOSTICS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)



def sensor_subscription(node) -> QoSProfile:
    """Declare ``reliable_sensors`` on ``node`` and return the profile for its sensor streams.

    ``reliable_sensors`` (bool, read-only, default false): subscribe the sensor streams
    reliably instead of best effort, so that ``bag_replay`` with ``wait_for_graph`` can wait
    for this node and reproduce a bag exactly (a best-effort reader never acknowledges).
    """
    from rcl_interfaces.msg import ParameterDescriptor

    reliable = node.declare_parameter('reliable_sensors', False, ParameterDescriptor(
        description='subscribe joint_states, joint_commands and <leg>/foot_wrench reliably '
                    '(exact replay with bag_replay wait_for_graph) instead of best effort',
        read_only=True)).value
    return SENSOR_RELIABLE if reliable else SENSOR


__all__ = ['CLOCK', 'DIAGNOSTICS', 'EVENTS', 'LATCHED', 'REPLAY_WAIT_PUB', 'SENSOR',
           'SENSOR_PUB', 'SENSOR_RELIABLE', 'sensor_subscription']
