"""Example planner: subscribe to terrain/estimate and gait/parameters, say what it would do.

Run it next to the graph (after ``source env.sh``)::

    python examples/planner_subscriber.py --ros-args -p use_sim_time:=true  # bag/simulator
    python examples/planner_subscriber.py --ros-args -p max_age_s:=5.0      # live hardware

With a bag replay or a simulator as the source, ``use_sim_time:=true`` (the standard parameter
of every node) is needed: those sources stamp with bag or simulation time and publish it on
``/clock``; on the wall clock every estimate would look stale.

Both topics are latched (RELIABLE + TRANSIENT_LOCAL + KEEP_LAST depth 1, ``legged_terrain.ros.qos.
LATCHED``): the planner must subscribe with the same durability, and then gets the latest
estimate at once when it starts, however late it joins. The contract is docs/planner_contract.md.

The decisions printed here are illustrative, not a planner: a real one would change its speed,
foothold costs or route with them.
"""

from dataclasses import dataclass
import math
import sys

from legged_terrain_msgs.msg import GaitParameters, TerrainEstimate
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
from rclpy.node import Node

from legged_terrain.ros import qos
from legged_terrain.ros.node_main import run_node
from legged_terrain.ros.time import stamp_to_ns


@dataclass(frozen=True)
class TerrainDecision:
    """What the example planner does with one terrain estimate."""

    action: str  # 'proceed', 'slow_down' or 'cautious'
    text: str


def decide(estimate: TerrainEstimate, age_s: float, max_age_s: float) -> TerrainDecision:
    """Return the planner's decision for ``estimate``, ``age_s`` old (NaN if not known).

    ``max_age_s`` = 0 leaves the age unchecked (the estimate's own status still counts).
    """
    label = estimate.label
    if estimate.status == TerrainEstimate.STATUS_UNKNOWN or label == TerrainEstimate.LABEL_UNKNOWN:
        return TerrainDecision('cautious', 'ground unknown: plan as for soft, slippery ground')
    too_old = max_age_s > 0.0 and math.isfinite(age_s) and age_s > max_age_s
    if estimate.status == TerrainEstimate.STATUS_STALE or too_old:
        return TerrainDecision('cautious', f'estimate of {label!r} is stale: do not rely on it')
    stiffness = (f', combined stiffness {estimate.stiffness_n_per_m:.0f} N/m'
                 if math.isfinite(estimate.stiffness_n_per_m) else '')
    if estimate.status == TerrainEstimate.STATUS_LOW_CONFIDENCE:
        return TerrainDecision('slow_down', f'probably {label!r} (confidence '
                                            f'{estimate.confidence:.2f}){stiffness}: slow down')
    return TerrainDecision('proceed', f'on {label!r} (confidence {estimate.confidence:.2f})'
                                      f'{stiffness}: proceed')


class PlannerSubscriber(Node):
    """Example planner node.

    Subscribes ``terrain/estimate`` and ``gait/parameters``, both with ``qos.LATCHED``, and logs
    a decision for each message. Parameter ``max_age_s`` (default 10 s, 0 = no check): an
    estimate older than this against the node's clock is treated as stale. The node's clock is
    ROS time: live it is the robot computer's clock, which the sources stamp with; in a replay
    run it with ``use_sim_time:=true`` so that it follows ``/clock``, i.e. message time.
    """

    def __init__(self, **kwargs) -> None:
        super().__init__('planner_subscriber', **kwargs)
        self.declare_parameter('max_age_s', 10.0, ParameterDescriptor(
            description='age after which the planner ignores an estimate, s (0 = no check)',
            floating_point_range=[FloatingPointRange(from_value=0.0, to_value=1e6, step=0.0)]))
        self.max_age_s = float(self.get_parameter('max_age_s').value)
        self.last_estimate: TerrainEstimate | None = None
        self.last_decision: TerrainDecision | None = None
        self.last_gait: GaitParameters | None = None
        self.create_subscription(TerrainEstimate, 'terrain/estimate', self.on_estimate,
                                 qos.LATCHED)
        self.create_subscription(GaitParameters, 'gait/parameters', self.on_gait, qos.LATCHED)
        sim_time = bool(self.get_parameter('use_sim_time').value)
        self.get_logger().info(
            'clock: /clock (use_sim_time:=true), for a bag or simulator source' if sim_time else
            'clock: wall clock, for a live source; with a bag or simulator source run with '
            '--ros-args -p use_sim_time:=true, or every estimate looks stale')

    def on_estimate(self, estimate: TerrainEstimate) -> None:
        """Decide on a new terrain estimate and log the decision."""
        now_ns = self.get_clock().now().nanoseconds
        stamp_ns = stamp_to_ns(estimate.header.stamp)
        age_s = (now_ns - stamp_ns) / 1e9 if stamp_ns and now_ns else math.nan
        self.last_estimate = estimate
        self.last_decision = decide(estimate, age_s, self.max_age_s)
        self.get_logger().info(f'terrain: {self.last_decision.action}: {self.last_decision.text}')

    def on_gait(self, gait: GaitParameters) -> None:
        """Log the gait set-points a gait controller would apply at the next step."""
        self.last_gait = gait
        mode = 'adapted' if gait.mode == GaitParameters.MODE_ADAPTED else 'SAFE DEFAULT'
        legs = ', '.join(f'{leg} {k:.0f} N/m' for leg, k in
                         zip(gait.legs, gait.leg_stiffness_n_per_m, strict=False))
        self.get_logger().info(
            f'gait: {mode} for {gait.substrate!r} (softness {gait.softness_index:.2f}): hip '
            f'{math.degrees(gait.hip_initial_angle_rad):.1f} deg, knee '
            f'{math.degrees(gait.knee_initial_angle_rad):.1f} deg, touchdown '
            f'{math.degrees(gait.touchdown_angle_rad):.1f} deg, lift {gait.lift_height_m:.3f} m; '
            f'legs {legs}' + (f'; because {gait.reason}' if gait.reason else ''))


def main(args=None):
    """Run the example planner until Ctrl-C."""
    return run_node(PlannerSubscriber, args)


if __name__ == '__main__':
    sys.exit(main())
