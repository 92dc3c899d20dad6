"""hade_simulator: a source that publishes what the HADE leg's hardware would (Sec. 4)."""

import math
import sys
import time

from geometry_msgs.msg import WrenchStamped
from legged_terrain_msgs.msg import GaitParameters, TerrainGroundTruth
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from hade_impedance.errors import ConfigError
from hade_impedance.nodes._params import (
    declare,
)
from hade_impedance.nodes.ground_truth_msgs import hade_ground_to_msg
from hade_impedance.simulator import (
    GROUNDS,
    HadeLegSimulator,
    LegConfig,
    small_signal_impedance,
)
from hade_impedance.world import WORLDS
from legged_terrain.ros import qos
from legged_terrain.ros.diagnostics import DropCounter
from legged_terrain.ros.node_main import run_node
from legged_terrain.ros.time import NS_PER_S, ns_to_stamp

_JOINTS = ('rail', 'hip', 'knee', 'ankle')


class HadeSimulatorNode(Node):
    """Simulate the HADE leg on a ground and publish the standard source topics.

    Publishes, per 2 kHz control tick and all with the same header stamp (message time of the
    simulation, from ``start_time_s``): ``joint_states`` (sensor_msgs/JointState, joints
    ``<leg>_rail`` (COM height, m), ``<leg>_hip``, ``<leg>_knee`` (SEA motor positions, m),
    ``<leg>_ankle`` (ankle-spring deflection, m, incremental); velocity m/s; effort = motor
    current A), ``joint_commands`` (commanded hip and knee positions), ``<leg>/foot_wrench``
    (geometry_msgs/WrenchStamped in ``<leg>_foot``, force.z = ankle spring x K_s, N), all with
    qos.SENSOR_PUB; ``/clock`` (qos.CLOCK, once per publishing period); ground truth on
    ``ground_truth/terrain`` (legged_terrain_msgs/TerrainGroundTruth, qos.LATCHED), never read
    by the estimators; ``/diagnostics``.

    Parameters (read-only): ``leg`` ('hade'), ``ground`` ('rigid', 'box', 'sand', 'rocks'),
    ``world`` ('ideal' default, the linear chain the sample bags use; 'realistic', the world
    of :mod:`hade_impedance.world`, whose ground truth is its small-signal impedance),
    ``apply_leg_stiffness`` (False; with the realistic world, subscribe to ``gait/parameters``
    (qos.LATCHED) and apply this leg's stiffness set-point from the next tick, the passive leg
    in SAFE_DEFAULT mode: the loop of eq. 19),
    ``seed``, ``real_time_factor`` (> 0, message time per wall time), ``start_time_s``
    (message time of the first tick), ``start_delay_s`` (wall time before publishing, for
    discovery), ``duration_s`` (message time to simulate, 0 = forever), ``publish_clock``.
    A machine too busy for real time gets at most 0.2 s of ticks per timer period; the rest of
    the wall-clock schedule is dropped and counted once (``behind_real_time``), so message time
    lags the wall clock (``behind_real_time_s`` on /diagnostics) but never skips: every
    simulated tick is published, and the schedule stays bounded.
    """

    def __init__(self, **kwargs) -> None:
        super().__init__('hade_simulator', **kwargs)
        self.leg = declare(self, 'leg', 'hade', 'leg name (topic and joint prefix)')
        ground = declare(self, 'ground', 'rigid', f'ground: {", ".join(GROUNDS)}')
        if ground not in GROUNDS:
            raise ConfigError(f'ground must be one of {", ".join(GROUNDS)}, got {ground!r}')
        seed = declare(self, 'seed', 0, 'random seed of noise and ground variability',
                       (0, 2 ** 31 - 1))
        world = declare(self, 'world', 'ideal', 'simulated world: ideal (the linear chain) or '
                        'realistic (friction, lever arm, tolerances, foot, motor tracking)')
        if world not in WORLDS:
            raise ConfigError(f'world must be one of {", ".join(WORLDS)}, got {world!r}')
        apply_leg_stiffness = declare(
            self, 'apply_leg_stiffness', False, "apply the gait adapter's leg stiffness "
            'set-point (gait/parameters) to the simulated leg: the loop of eq. (19); realistic '
            'world only')
        if apply_leg_stiffness and world == 'ideal':
            raise ConfigError('apply_leg_stiffness needs world realistic')
        self.rtf = declare(self, 'real_time_factor', 1.0, 'message time per wall time',
                           (1e-3, 100.0))
        start = declare(self, 'start_time_s', 1.0, 'message time of the first tick, s',
                        (0.0, 1e9))
        self.start_delay = declare(self, 'start_delay_s', 1.0,
                                   'wall time to wait before publishing, s', (0.0, 60.0))
        self.duration = declare(self, 'duration_s', 0.0, 'message time to simulate, s '
                                '(0 = forever)', (0.0, 1e9))
        self.publish_clock = declare(self, 'publish_clock', True, 'publish /clock')
        if not self.leg.replace('_', '').isalnum():
            raise ConfigError(f'leg must be a name of letters, digits and _, got {self.leg!r}')
        self.leg_config = LegConfig()
        self.sim = HadeLegSimulator(ground, self.leg_config, seed=seed, world=world)
        # Ground truth: the ideal chain's theory, or the realistic run's small-signal impedance.
        impedance = None
        if world != 'ideal':
            small = small_signal_impedance(ground, world, self.leg_config, seed=seed)
            impedance = (small.stiffness, small.damping)
        self._tick_ns = int(round(NS_PER_S / self.leg_config.control_rate_hz))
        self._start_ns = int(round(start * NS_PER_S))
        self._names = [f'{self.leg}_{j}' for j in _JOINTS]
        self._ticks = 0
        self._t0_wall: float | None = None
        self._skipped = 0  # ticks dropped behind schedule: never due again
        self._created = time.monotonic()
        self.drops = DropCounter(self, health=self._health)
        self._js = self.create_publisher(JointState, 'joint_states', qos.SENSOR_PUB)
        self._cmd = self.create_publisher(JointState, 'joint_commands', qos.SENSOR_PUB)
        self._wrench = self.create_publisher(WrenchStamped, f'{self.leg}/foot_wrench',
                                             qos.SENSOR_PUB)
        self._clock_pub = self.create_publisher(Clock, '/clock', qos.CLOCK)
        truth = self.create_publisher(TerrainGroundTruth, 'ground_truth/terrain', qos.LATCHED)
        truth.publish(hade_ground_to_msg(self.sim.ground, self.leg_config,
                                         self._start_ns / NS_PER_S, impedance))
        self._truth = truth
        if apply_leg_stiffness:
            self.create_subscription(GaitParameters, 'gait/parameters', self._on_gait,
                                     qos.LATCHED)
        self._timer = self.create_timer(0.01, self._on_timer)
        self.get_logger().info(f'simulating leg {self.leg} on {ground} at x{self.rtf}')

    def _on_gait(self, msg: GaitParameters) -> None:
        """Apply this leg's stiffness set-point from the next tick (passive leg in safe mode)."""
        value = math.nan
        if msg.mode == GaitParameters.MODE_ADAPTED and self.leg in msg.legs:
            index = list(msg.legs).index(self.leg)
            if index < len(msg.leg_stiffness_n_per_m):
                value = float(msg.leg_stiffness_n_per_m[index])
        if math.isfinite(value) and value > 0.0:
            self.sim.set_leg_stiffness(value)
        else:
            self.sim.set_leg_stiffness(None)

    def _on_timer(self) -> None:
        now = time.monotonic()
        if now - self._created < self.start_delay:
            return
        if self._t0_wall is None:
            self._t0_wall = now
        target = int((now - self._t0_wall) * self.rtf * self.leg_config.control_rate_hz)
        target -= self._skipped
        if self.duration > 0.0:
            target = min(target, int(self.duration * self.leg_config.control_rate_hz))
        n = target - self._ticks
        if n <= 0:
            return
        if n > 400:
            # Behind schedule: publish at most 0.2 s of ticks and drop the backlog. The schedule
            # moves back by the dropped ticks (an integer, so no rounding creeps in), so that
            # they are never due again and are counted once.
            self.drops.drop('behind_real_time', n - 400)
            self._skipped += n - 400
            n = 400
        self.publish_ticks(n)

    def publish_ticks(self, n: int) -> int:
        """Simulate and publish the next ``n`` control ticks now, whatever the wall clock.

        The timer calls it to keep pace with the wall clock; ``legged-terrain demo`` calls it
        directly to run the graph as fast as the machine allows. Honours ``duration_s``;
        returns the number of ticks published.
        """
        if self.duration > 0.0:
            n = min(n, int(self.duration * self.leg_config.control_rate_hz) - self._ticks)
        if n <= 0:
            return 0
        out = self.sim.run(n)
        last = None
        for i in range(n):
            stamp = ns_to_stamp(self._start_ns + self._ticks * self._tick_ns)
            self._ticks += 1
            js = JointState()
            js.header.stamp = stamp
            js.name = self._names
            js.position = out.position[i].tolist()
            js.velocity = out.velocity[i].tolist()
            js.effort = out.effort[i].tolist()
            self._js.publish(js)
            cmd = JointState()
            cmd.header.stamp = stamp
            cmd.name = self._names[1:3]
            cmd.position = out.command[i, 1:3].tolist()
            self._cmd.publish(cmd)
            w = WrenchStamped()
            w.header.stamp = stamp
            w.header.frame_id = f'{self.leg}_foot'
            w.wrench.force.z = float(out.force[i])
            self._wrench.publish(w)
            last = stamp
        if self.publish_clock and last is not None:
            self._clock_pub.publish(Clock(clock=last))
        return n

    @property
    def finished(self) -> bool:
        """Return whether ``duration_s`` of message time has been published (never if 0)."""
        return self.duration > 0.0 and \
            self._ticks >= int(self.duration * self.leg_config.control_rate_hz)

    def _health(self) -> dict[str, object]:
        return {'ticks': self._ticks,
                'message_time_s': f'{self._ticks / 2000.0:.3f}',
                'behind_real_time_s': f'{self._skipped / 2000.0:.3f}',
                'ground': self.sim.ground.name}


def main(args=None):
    """Run the hade_simulator node."""
    return run_node(HadeSimulatorNode, args)


__all__ = ['HadeSimulatorNode', 'main']

if __name__ == '__main__':
    sys.exit(main())
