"""feature_extractor: one named feature vector per step of a moving leg (FROG-I eqs. 15-18)."""

import struct

from geometry_msgs.msg import WrenchStamped
from legged_terrain_msgs.msg import ContactState, StepFeatures
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
from rclpy.node import Node
from sensor_msgs.msg import JointState

from frog_terrain.errors import FrogTerrainError
from frog_terrain.features import (
    EXTRACTOR_PARAMETERS,
    StepWindowExtractor,
    config_from_parameters,
)
from frog_terrain.join import JoinedSample, SampleJoiner
from frog_terrain.nodes._params import EXTRACTOR_DESCRIPTIONS, declare
from frog_terrain.nodes.features_msgs import step_features_to_msg
from legged_terrain.ros import qos
from legged_terrain.ros.cdr import JointStateReader
from legged_terrain.ros.diagnostics import DropCounter
from legged_terrain.ros.node_main import run_node
from legged_terrain.ros.sensors import SampleError, declare_force_readings, foot_force_from_raw
from legged_terrain.ros.stamps import FUTURE_STAMP, RESTART, MessageClock, restart_text
from legged_terrain.ros.subscriptions import create_sensor_subscription
from legged_terrain.ros.time import StampError, stamp_to_ns


def _range(low: float, high: float) -> list[FloatingPointRange]:
    """Return a floating point range for a descriptor."""
    return [FloatingPointRange(from_value=low, to_value=high)]


class FeatureExtractorNode(Node):
    """Extract the eq. (15)-(18) features of every step window, on message time.

    Subscribes ``joint_states`` (positions rad, efforts = motor currents A) and
    ``joint_commands`` (commanded positions rad) (sensor_msgs/JointState, qos.SENSOR; only
    those the layout's feature groups need),
    ``<leg>/foot_wrench`` (geometry_msgs/WrenchStamped, qos.SENSOR: ``force_sign *
    force.<force_axis>`` in the sensor's unit, times ``force_scale``), and with
    ``touchdown_source = 'contact'`` ``<leg>/contact`` (legged_terrain_msgs/ContactState,
    qos.EVENTS; a COLLIDING message opens a window at its touchdown_stamp). Samples are joined
    by exact header stamp; a window ``[touchdown, touchdown + window_s]`` closes when the first
    complete sample past its end arrives, and its features are published at once on
    ``step_features`` (legged_terrain_msgs/StepFeatures, qos.EVENTS). ``/diagnostics`` counts
    drops by reason (missing_joint, incomplete_sample, window_incomplete,
    touchdown_in_input_gap, invalid_sample, ...).

    Parameters (all read-only; defaults are FROG-I's; each is documented with its unit in
    docs/frog_terrain.md): the layout ``description``, ``legs`` (rf, lf, rh, lh), ``joints``
    (hip, knee: JointState names ``<leg>_<joint>``) or ``joint_names`` with
    ``joints_per_leg`` (any names and count per leg), ``force_scale`` (N per unit, per leg),
    ``force_axis`` (x|y|z, default z), ``force_sign`` (+-1, default 1) (one for all legs or
    one per leg), ``force_units`` ('fsr_volts' or 'newtons'), ``force_baseline``,
    ``use_impedance`` (k and b per leg and step, ``frog_terrain.impedance_features``),
    ``use_commands`` / ``use_efforts`` (position error and current groups; without them
    ``joint_commands`` / efforts are not read, and with neither nor ``use_impedance``
    ``joint_states`` is not); the window ``window_mode`` ('fixed', 'stance', 'gait'),
    ``window_s`` (s, 2.2, the paper's window at 0.06 m/s; the longest window in the other
    modes), ``window_margin_s`` (s), ``window_gait_fraction``; ``sample_rate_hz`` (Hz, 500),
    ``min_sample_fraction`` (0.9), ``touchdown_source`` ('force' = detect from the foot force
    here, the default, as in training; or 'contact', whose SWING messages are the lift-offs),
    ``touchdown_on_n`` / ``touchdown_off_n`` (N, 40 / 15), ``touchdown_min_air_s`` (s, 0.25),
    ``force_threshold_v`` (V, 3.0) or ``force_threshold_n`` (N, 180) of eq. (16),
    ``error_threshold_deg`` (deg, 1.0, eq. 17), ``fsr_supply_v`` (V, 5.0) and
    ``fsr_half_force_n`` (N, 120) of the FSR calibration (``frog_terrain.fsr``), and
    ``clock_jump_back_s`` (s, 1): stamps this far behind the newest one are a restarted source (a
    bag replayed again): the open windows are abandoned, the node starts afresh and says so on
    /diagnostics.

    ``clock_jump_forward_s`` (s, 60): a stamp this far ahead of the newest one is a glitch,
    dropped as ``future_stamp``, unless a later one within ``clock_jump_back_s`` confirms it
    (then a restart; ``legged_terrain.ros.stamps.MessageClock``).
    """

    def __init__(self, **kwargs) -> None:
        """Declare and check the parameters, then subscribe."""
        super().__init__('feature_extractor', **kwargs)
        self._sensor_qos = qos.sensor_subscription(self)
        ro = {'read_only': True}
        values = {name: declare(self, name, default, ParameterDescriptor(
            description=EXTRACTOR_DESCRIPTIONS[name], **ro))
            for name, default in EXTRACTOR_PARAMETERS.items()}
        self.config = config_from_parameters(values)
        self.layout = self.config.feature_layout
        # The force's axis and sign (force_scale is the layout's, applied by the core).
        self.force_readings = declare_force_readings(self, self.config.legs, scale=False)
        # Only the streams the layout needs: no joint_commands without position errors, no
        # joint_states when no joint feature is computed.
        self._needs_states = bool(set(self.layout.groups) & {'error', 'current', 'impedance'})
        self._needs_commands = 'error' in self.layout.groups
        declare(self, 'clock_jump_back_s', 1.0, ParameterDescriptor(
            description='stamps this far behind the newest one are a restarted source: the '
                        'state is reset, s', floating_point_range=_range(1e-3, 1e6), **ro))
        declare(self, 'clock_jump_forward_s', 60.0, ParameterDescriptor(
            description='a stamp this far ahead of the newest one is dropped (future_stamp) '
                        'unless the next one confirms it, s', floating_point_range=_range(
                            1e-3, 1e9), **ro))
        self.clock = MessageClock(float(self.get_parameter('clock_jump_back_s').value),
                                  float(self.get_parameter('clock_jump_forward_s').value))
        self._reset()
        topics = (['joint_states'] if self._needs_states else []) + (
            ['joint_commands'] if self._needs_commands else [])
        topics += [f'{leg}/foot_wrench' for leg in self.config.legs]
        self.received: dict[str, int] = dict.fromkeys(topics, 0)
        self.published = 0
        self.drops = DropCounter(self, health=self._health)
        self._pub = self.create_publisher(StepFeatures, 'step_features', qos.EVENTS)
        self._joint_states, self._joint_commands = JointStateReader(), JointStateReader()
        # The 500 Hz streams are taken raw (CDR bytes) and read by legged_terrain.ros.cdr:
        # building rclpy message objects would be most of this node's CPU at 3000 messages/s.
        # What each raw subscription does once its bytes are read (the offline processor
        # reads them once for every node): topic -> handler of the decoded values.
        self._subs = []
        self.sample_handlers = {}
        raw = []
        if self._needs_states:
            raw.append(('joint_states', JointState, self._on_state, self.handle_state))
        if self._needs_commands:
            raw.append(('joint_commands', JointState, self._on_command, self.handle_command))
        for leg in self.config.legs:
            raw.append((f'{leg}/foot_wrench', WrenchStamped,
                        lambda data, leg=leg: self._on_wrench(leg, data),
                        lambda ns, fx, fy, fz, leg=leg, r=self.force_readings[leg]:
                        self.handle_wrench(leg, ns, r.normal_n(fx, fy, fz))))
        # Each callback also takes the samples queued behind its own (legged_terrain.ros.
        # subscriptions): one executor round per burst, not per sample, so that a busy machine
        # does not make the node fall behind and its queue overflow.
        for topic, msg_type, callback, handler in raw:
            sub = create_sensor_subscription(self, msg_type, topic, callback, self._sensor_qos)
            self._subs.append(sub)
            self.sample_handlers[sub.topic_name] = handler
        if self.config.touchdown_source == 'contact':
            for leg in self.config.legs:
                self._subs.append(self.create_subscription(
                    ContactState, f'{leg}/contact',
                    lambda msg, leg=leg: self._on_contact(leg, msg), qos.EVENTS))
        self.get_logger().info(
            f'extracting {len(self.config.names)} features ({", ".join(self.layout.groups)}) '
            f'per step of {len(self.config.legs)} legs, {self.config.window.mode} windows '
            f'(longest {self.config.window_s} s; touchdowns from '
            f'{self.config.touchdown_source})')

    def _reset(self) -> None:
        """Start afresh: no open window, no pending sample."""
        self.extractor = StepWindowExtractor(self.config)
        self.joiner = SampleJoiner(self.config.legs, self.config.joint_names,
                                   commands=self._needs_commands,
                                   efforts='current' in self.layout.groups,
                                   states=self._needs_states)
        self._reported: dict[str, int] = {}

    def _accept(self, stamp_ns: int, topic: str) -> bool:
        """Return whether a sample of ``topic`` stamped ``stamp_ns`` may be joined.

        A stamp before 1970 is dropped (``negative_stamp``: message time starts at 0, and no
        message can carry it). A stamp that shows a restarted source starts afresh (windows
        open are lost).
        """
        if stamp_ns < 0:
            self.drops.drop('negative_stamp')
            return False
        verdict = self.clock.observe(stamp_ns)
        if verdict == FUTURE_STAMP:     # far ahead of the newest and not confirmed: a glitch
            self.drops.drop(FUTURE_STAMP)
            return False
        if verdict == RESTART:
            self._sync_joiner_drops()
            self._reset()
            self.drops.event('source_restart', restart_text(self.clock, topic))
        return True

    def _on_state(self, data: bytes) -> None:
        """Join a joint_states message (CDR bytes)."""
        try:
            stamp, names, position, effort = self._joint_states.read(data)
        except StampError as error:
            self.received['joint_states'] += 1
            self.drops.drop(error.reason)
            return
        except (ValueError, struct.error):  # UnicodeDecodeError is a ValueError
            self.received['joint_states'] += 1
            self.drops.drop('malformed_message')
            return
        self.handle_state(stamp, names, position, effort)

    def handle_state(self, stamp: int, names: list[str], position: tuple[float, ...],
                     effort: tuple[float, ...]) -> None:
        """Join joint positions (rad) and efforts (motor currents, A) stamped ``stamp`` ns."""
        self.received['joint_states'] += 1
        if not self._accept(stamp, 'joint_states'):
            return
        self.extract(self.joiner.add_joint_state(stamp, names, position, effort))

    def _on_command(self, data: bytes) -> None:
        """Join a joint_commands message (CDR bytes)."""
        try:
            stamp, names, position, effort = self._joint_commands.read(data)
        except StampError as error:
            self.received['joint_commands'] += 1
            self.drops.drop(error.reason)
            return
        except (ValueError, struct.error):  # UnicodeDecodeError is a ValueError
            self.received['joint_commands'] += 1
            self.drops.drop('malformed_message')
            return
        self.handle_command(stamp, names, position, effort)

    def handle_command(self, stamp: int, names: list[str], position: tuple[float, ...],
                       effort: object = None) -> None:
        """Join commanded joint positions (rad) stamped ``stamp`` ns."""
        self.received['joint_commands'] += 1
        if not self._accept(stamp, 'joint_commands'):
            return
        self.extract(self.joiner.add_joint_command(stamp, names, position))

    def _on_wrench(self, leg: str, data: bytes) -> None:
        """Join a foot wrench (CDR bytes)."""
        try:
            stamp, force = foot_force_from_raw(data, self.force_readings[leg])
        except SampleError as error:
            self.received[f'{leg}/foot_wrench'] += 1
            self.drops.drop(error.reason)
            return
        self.handle_wrench(leg, stamp, force)

    def handle_wrench(self, leg: str, stamp: int, force: float) -> None:
        """Join the normal foot force of ``leg`` (N, finite) stamped ``stamp`` ns."""
        self.received[f'{leg}/foot_wrench'] += 1
        if not self._accept(stamp, f'{leg}/foot_wrench'):
            return
        self.extract(self.joiner.add_force(leg, stamp, force))

    def _on_contact(self, leg: str, msg: ContactState) -> None:
        """Open a window at a touchdown reported by the contact detector (end it at lift-off)."""
        try:
            stamp = stamp_to_ns(msg.header.stamp, 'header.stamp')
            touchdown = stamp_to_ns(msg.touchdown_stamp, 'touchdown_stamp')
        except StampError as error:
            self.drops.drop(error.reason)
            return
        if msg.phase == ContactState.PHASE_SWING:
            self.extractor.add_liftoff(leg, stamp)
            return
        if msg.phase != ContactState.PHASE_COLLIDING:
            return
        reason = self.extractor.add_touchdown(leg, int(msg.step_index), touchdown)
        if reason and reason != 'duplicate_touchdown':
            self.drops.drop(reason)

    def extract(self, samples: list[JoinedSample]) -> None:
        """Run complete samples through the extractor and publish closed windows.

        What the joiner emits (the offline processor's batch emits the same samples).
        """
        self._sync_joiner_drops()
        for s in samples:
            try:
                results = self.extractor.add_sample(s.stamp_ns, s.force_n, s.position_rad,
                                                    s.command_rad, s.current_a)
            except FrogTerrainError:
                self.drops.drop('invalid_sample')
                continue
            for r in results:
                if r.values is None:
                    self.drops.drop(r.drop_reason)
                    continue
                self._pub.publish(step_features_to_msg(r, self.config.names))
                self.published += 1

    def _sync_joiner_drops(self) -> None:
        """Report the joiner's new drops on /diagnostics."""
        for reason, count in self.joiner.drops.items():
            new = count - self._reported.get(reason, 0)
            if new > 0:
                self.drops.drop(reason, new)
                self._reported[reason] = count

    def open_work(self) -> list[str]:
        """Describe the step windows still open (for the end of a bag: never classified)."""
        windows = self.extractor.open_windows
        if not windows:
            return []
        steps = ', '.join(f'{leg} step {step}' for leg, step, _ in windows)
        return [f'{len(windows)} step window(s) still open ({steps}): not classified']

    def _health(self) -> dict[str, object]:
        """Return the values reported on /diagnostics."""
        health: dict[str, object] = {'published_steps': self.published,
                                     'last_sample_stamp_ns': self.extractor.last_stamp_ns or 0}
        # Messages per input topic: a leg or stream that never arrives shows as 0 here (and every
        # sample then ends as 'incomplete_sample').
        health.update({f'received.{topic}': n for topic, n in self.received.items()})
        return health


def main(args=None):
    """Run the feature_extractor node."""
    return run_node(FeatureExtractorNode, args)


__all__ = ['FeatureExtractorNode', 'main']
