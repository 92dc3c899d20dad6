"""frog_simulator: the FROG-I simulator as a source node publishing the standard topics."""

import math
import time

from builtin_interfaces.msg import Time
from geometry_msgs.msg import WrenchStamped
from legged_terrain_msgs.msg import GaitParameters, TerrainGroundTruth
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from frog_terrain.errors import FrogTerrainError
from frog_terrain.nodes._params import declare
from frog_terrain.nodes.sensor_msgs_frog import foot_wrench_msg, joint_state_msg
from frog_terrain.simulator import JOINT_NAMES, LEGS, FootTrajectory, FrogSimulator
from frog_terrain.substrates import SUBSTRATE_NAMES, get_substrate
from hade_impedance.nodes.ground_truth_msgs import frog_substrate_to_msg
from legged_terrain.ros import qos
from legged_terrain.ros.diagnostics import DropCounter
from legged_terrain.ros.node_main import run_node
from legged_terrain.ros.time import NS_PER_S


class FrogSimulatorNode(Node):
    """Simulate FROG-I walking the crawl gait and publish what its hardware would.

    Publishes (every sample of one 500 Hz tick with the same header stamp, qos.SENSOR_PUB):
    ``joint_states`` (sensor_msgs/JointState: joints ``<leg>_hip``, ``<leg>_knee``; position
    rad, velocity rad/s, effort = motor current A), ``joint_commands`` (commanded positions rad),
    ``<leg>/foot_wrench`` (geometry_msgs/WrenchStamped, frame ``<leg>_foot``, force.z = FSR
    normal force N) for legs rf, lf, rh, lh; ``/clock`` (qos.CLOCK) when ``publish_clock``;
    ``ground_truth/terrain`` (legged_terrain_msgs/TerrainGroundTruth, qos.LATCHED) at start and
    whenever the substrate changes; ``/diagnostics``.

    Parameters: ``substrate`` (string, one of ESBR, PS1..PS4, default ESBR; may change at run
    time), ``seed`` (int, read-only), ``real_time_factor`` (double > 0, default 1.0: message
    time advances this many times faster than wall time), ``publish_clock`` (bool, read-only,
    default true), ``publish_period_s`` (double, read-only, wall period of the publishing timer,
    default 0.01 s), ``start_time_s`` (double, read-only, message time of the first sample,
    default 0), ``follow_gait_parameters`` (bool, read-only, default false: with true the node
    subscribes ``gait/parameters`` (legged_terrain_msgs/GaitParameters, qos.LATCHED) and applies
    the touchdown angle, initial hip and knee angles, lift and drop rates and lift height to each
    leg from its next lift-off, closing the gait loop; a message with invalid values is dropped
    and counted as ``gait_parameters_invalid``). Message time is the simulation's own time.
    """

    def __init__(self, **kwargs) -> None:
        """Declare the parameters, build the simulator and start publishing."""
        super().__init__('frog_simulator', **kwargs)
        ro = {'read_only': True}
        declare(self, 'substrate', 'ESBR', ParameterDescriptor(
            description=f'ground substrate of Tab. 1, one of {", ".join(SUBSTRATE_NAMES)}'))
        declare(self, 'seed', 0, ParameterDescriptor(
            description='random seed of variability and noise', **ro,
            integer_range=[IntegerRange(from_value=0, to_value=2**31 - 1, step=1)]))
        declare(self, 'real_time_factor', 1.0, ParameterDescriptor(
            description='message time per wall time (1 = live)',
            floating_point_range=[FloatingPointRange(from_value=0.01, to_value=100.0)]))
        declare(self, 'start_time_s', 0.0, ParameterDescriptor(
            description='message time of the first sample, s', **ro,
            floating_point_range=[FloatingPointRange(from_value=0.0, to_value=1e9)]))
        declare(self, 'publish_clock', True, ParameterDescriptor(
            description='publish /clock with the simulation time', **ro))
        declare(self, 'publish_period_s', 0.01, ParameterDescriptor(
            description='wall-time period of the publishing timer, s', **ro,
            floating_point_range=[FloatingPointRange(from_value=0.001, to_value=0.5)]))
        declare(self, 'follow_gait_parameters', False, ParameterDescriptor(
            description="apply the gait adapter's gait/parameters to the simulated legs", **ro))
        substrate = self.get_parameter('substrate').value
        seed = int(self.get_parameter('seed').value)
        self._rtf = float(self.get_parameter('real_time_factor').value)
        period = float(self.get_parameter('publish_period_s').value)
        if not math.isfinite(self._rtf) or self._rtf <= 0.0:
            raise FrogTerrainError(f'real_time_factor must be > 0, got {self._rtf}')
        if not math.isfinite(period) or period <= 0.0:
            raise FrogTerrainError(f'publish_period_s must be > 0, got {period}')
        get_substrate(substrate)  # raises a clear error for an unknown name
        self.sim = FrogSimulator([substrate], seed=seed)
        self._rate = self.sim.config.sample_rate_hz
        self.drops = DropCounter(self, health=self._health)
        self._states = self.create_publisher(JointState, 'joint_states', qos.SENSOR_PUB)
        self._commands = self.create_publisher(JointState, 'joint_commands', qos.SENSOR_PUB)
        self._wrenches = [self.create_publisher(WrenchStamped, f'{leg}/foot_wrench',
                                                qos.SENSOR_PUB) for leg in LEGS]
        self._clock_pub = (self.create_publisher(Clock, '/clock', qos.CLOCK)
                       if self.get_parameter('publish_clock').value else None)
        self._truth = self.create_publisher(TerrainGroundTruth, 'ground_truth/terrain',
                                            qos.LATCHED)
        self.gaits_applied = 0
        self._gait_sub = (self.create_subscription(GaitParameters, 'gait/parameters',
                                                   self._on_gait, qos.LATCHED)
                          if self.get_parameter('follow_gait_parameters').value else None)
        self._published = 0
        self._start_ns = int(round(float(self.get_parameter('start_time_s').value) * NS_PER_S))
        self._wall0 = time.monotonic()
        self._sim0 = 0
        self._publish_truth(0)
        self.add_on_set_parameters_callback(self._on_parameters)
        self._timer = self.create_timer(period, self._on_timer)
        self.get_logger().info(f'simulating FROG-I on {substrate} at {self._rate:g} Hz '
                               f'(real-time factor {self._rtf:g})')

    def _on_parameters(self, params) -> SetParametersResult:
        """Accept a new substrate or real-time factor; reject invalid values."""
        for p in params:
            if p.name == 'substrate':
                try:
                    get_substrate(str(p.value))
                except FrogTerrainError as error:
                    return SetParametersResult(successful=False, reason=str(error))
            elif p.name == 'real_time_factor':
                if not isinstance(p.value, float) or not 0.0 < p.value <= 100.0:
                    return SetParametersResult(successful=False,
                                               reason='real_time_factor must be in (0, 100]')
        for p in params:
            if p.name == 'substrate':
                self.sim.set_substrates([str(p.value)])
                self._publish_truth(self._stamp_ns(self._published))
                self.get_logger().info(f'substrate is now {p.value}')
            elif p.name == 'real_time_factor':
                self._wall0 = time.monotonic()
                self._sim0 = self._published
                self._rtf = float(p.value)
        return SetParametersResult(successful=True)

    def _on_gait(self, msg: GaitParameters) -> None:
        """Apply new gait set-points from each leg's next lift-off; drop invalid ones."""
        try:
            gait = FootTrajectory(msg.hip_initial_angle_rad, msg.knee_initial_angle_rad,
                                  msg.touchdown_angle_rad, msg.lift_rate_m_per_s,
                                  msg.drop_rate_m_per_s, msg.lift_height_m)
        except FrogTerrainError as error:
            self.drops.drop('gait_parameters_invalid')
            self.get_logger().warning(f'gait/parameters dropped: {error}',
                                      throttle_duration_sec=5.0)
            return
        self.sim.set_gait(gait)
        self.gaits_applied += 1

    def _stamp_ns(self, tick: int) -> int:
        """Return the message time of a tick, ns."""
        return self._start_ns + int(round(tick * NS_PER_S / self._rate))

    def _publish_truth(self, stamp_ns: int) -> None:
        """Publish the latched ground truth of the current substrate."""
        self._truth.publish(frog_substrate_to_msg(get_substrate(self.sim.substrates[0]),
                                                  stamp_ns))

    def _on_timer(self) -> None:
        """Simulate and publish the samples that are due by wall time (at most 0.5 s)."""
        due = self._sim0 + int((time.monotonic() - self._wall0) * self._rtf * self._rate)
        n = due - self._published
        limit = int(0.5 * self._rate)
        if n > limit:
            # Behind schedule: drop the backlog (the schedule moves back by it, so that those
            # samples are never due again) and count it once.
            self.drops.drop('behind_real_time', n - limit)
            self._sim0 -= n - limit
            n = limit
        if n <= 0:
            return
        self.publish_ticks(n)

    def publish_ticks(self, n: int) -> int:
        """Simulate and publish the next ``n`` samples now, whatever the wall clock.

        The timer calls it to keep pace with the wall clock; ``legged-terrain demo`` calls it
        directly to run the graph as fast as the machine allows. Returns ``n``.
        """
        if n <= 0:
            return 0
        samples = self.sim.run(n)
        for i in range(n):
            stamp_ns = self._stamp_ns(self._published)
            self._states.publish(joint_state_msg(
                stamp_ns, JOINT_NAMES, samples.position_rad[i, 0], samples.velocity_rad_s[i, 0],
                samples.current_a[i, 0]))
            self._commands.publish(joint_state_msg(stamp_ns, JOINT_NAMES,
                                                   samples.command_rad[i, 0]))
            for j, leg in enumerate(LEGS):
                self._wrenches[j].publish(foot_wrench_msg(stamp_ns, leg,
                                                          samples.force_n[i, 0, j]))
            if self._clock_pub is not None:
                self._clock_pub.publish(Clock(clock=Time(sec=stamp_ns // NS_PER_S,
                                                     nanosec=stamp_ns % NS_PER_S)))
            self._published += 1
        return n

    @property
    def published_ticks(self) -> int:
        """Return the number of samples published so far (message time = ticks / rate)."""
        return self._published

    def _health(self) -> dict[str, object]:
        """Return the values reported on /diagnostics."""
        return {'substrate': self.sim.substrates[0], 'samples': self._published,
                'gaits_applied': self.gaits_applied,
                'sim_time_s': f'{self._published / self._rate:.3f}'}


def main(args=None):
    """Run the frog_simulator node."""
    return run_node(FrogSimulatorNode, args)


__all__ = ['FrogSimulatorNode', 'main']
