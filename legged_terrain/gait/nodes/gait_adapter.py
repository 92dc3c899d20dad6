"""gait_adapter: gait set-points adapted to the ground, from the terrain and impedance estimates.

A thin adapter around :class:`legged_terrain.gait.adaptation.GaitAdaptation`; see
docs/gait_adaptation.md.
"""

from collections import Counter
import math
from typing import Any

from legged_terrain_msgs.msg import GaitParameters, ImpedanceEstimate, TerrainEstimate
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
from rclpy.exceptions import NameValidationException, ParameterException
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from frog_terrain.errors import FrogTerrainError
from legged_terrain.gait.adaptation import (
    ESBR_PROFILE,
    PS4_PROFILE,
    GaitAdaptation,
    GaitConfig,
    GaitMode,
    GaitOutput,
    GaitProfile,
    TerrainObservation,
    default_class_softness,
)
from legged_terrain.gait.nodes.gait_msgs import (
    gait_to_msg,
    impedance_observation_from_msg,
    terrain_observation_from_msg,
)
from legged_terrain.ros import qos
from legged_terrain.ros.diagnostics import DropCounter
from legged_terrain.ros.node_main import run_node
from legged_terrain.ros.time import StampError, stamp_to_s

GAIT_PROFILES = ('frog_i', 'none')
"""What the adapter drives: FROG-I's gait profile, or only the leg stiffness set-points."""

# Refusals that are bad input (counted as drops); the other kinds are fallbacks on valid input.
_DROP_KINDS = frozenset({'invalid', 'contradictory', 'out_of_order', 'unknown_leg'})

_PROFILE_FIELDS = (
    # (parameter suffix, GaitProfile field, is an angle in degrees, description)
    ('touchdown_angle_deg', 'touchdown_angle_rad', True, 'shank to vertical at touchdown, deg'),
    ('hip_initial_angle_deg', 'hip_initial_angle_rad', True, 'initial hip angle, deg'),
    ('knee_initial_angle_deg', 'knee_initial_angle_rad', True, 'initial knee angle, deg'),
    ('lift_rate_m_per_s', 'lift_rate_m_per_s', False, 'vertical foot speed lifting, m/s'),
    ('drop_rate_m_per_s', 'drop_rate_m_per_s', False, 'vertical foot speed dropping, m/s'),
    ('lift_height_m', 'lift_height_m', False, 'vertical lift distance of the foot, m'),
)

_DEFAULTS = GaitConfig()

# Tuning parameters that may change at run time: name -> (default, description, range).
_TUNING: dict[str, tuple[Any, str, tuple[float, float] | None]] = {
    'target_total_stiffness_n_per_m': (
        _DEFAULTS.target_total_stiffness_n_per_m,
        'total leg-ground stiffness to hold (springs in series, HADE eq. 19), N/m', (1.0, 1e7)),
    'leg_stiffness_min_n_per_m': (_DEFAULTS.leg_stiffness_min_n_per_m,
                                  'softest leg set-point the leg can do, N/m', (1.0, 1e7)),
    'leg_stiffness_max_n_per_m': (_DEFAULTS.leg_stiffness_max_n_per_m,
                                  'stiffest leg set-point the leg can do, N/m', (1.0, 1e7)),
    'identified_leg_stiffness_n_per_m': (
        _DEFAULTS.identified_leg_stiffness_n_per_m,
        'leg stiffness in force while the impedance was identified, N/m, when '
        'use_setpoint_history is false (HADE ankle spring K_s = 3113 N/m)', (1.0, 1e7)),
    'use_setpoint_history': (
        _DEFAULTS.use_setpoint_history,
        'take as leg stiffness in force the last set-point published before the contact '
        'touched down (a controller applies the set-points at the next touchdown)', None),
    'max_stiffness_step_ratio': (
        _DEFAULTS.max_stiffness_step_ratio,
        'largest relative change r of a leg set-point per final impedance estimate of that '
        'leg: within [k / (1 + r), k * (1 + r)]', (1e-3, 100.0)),
    'max_relative_stiffness_std': (
        _DEFAULTS.max_relative_stiffness_std,
        'a final impedance estimate with std/k above this is not used', (1e-3, 100.0)),
    'require_converged': (_DEFAULTS.require_converged,
                          'use only final impedance estimates that converged', None),
    'min_confidence': (_DEFAULTS.min_confidence,
                       'least classifier confidence to adapt, in [0, 1]', (0.0, 1.0)),
    'score_tolerance': (_DEFAULTS.score_tolerance,
                        'tolerance of the consistency checks of scores and confidence',
                        (1e-6, 0.5)),
    'hysteresis_count': (_DEFAULTS.hysteresis_count,
                         'consecutive agreeing terrain estimates needed to change the substrate',
                         (1, 100)),
    'softness_deadband': (_DEFAULTS.softness_deadband,
                          'least change of the target softness index that is followed',
                          (0.0, 1.0)),
    'max_softness_step': (_DEFAULTS.max_softness_step,
                          'largest change of the softness index per accepted terrain estimate',
                          (1e-3, 1.0)),
    'safe_softness': (_DEFAULTS.safe_softness,
                      'softness index of the safe default profile (1 = PS4 end, cautious)',
                      (0.0, 1.0)),
    'terrain_stale_after_s': (_DEFAULTS.terrain_stale_after_s,
                              'message-time age after which a terrain estimate is stale, s',
                              (1e-3, 1e6)),
    'impedance_stale_after_s': (_DEFAULTS.impedance_stale_after_s,
                                'message-time age after which a leg ground stiffness is stale, s',
                                (1e-3, 1e6)),
    'clock_jump_back_s': (_DEFAULTS.clock_jump_back_s,
                          'backward jump of an input stream stamps that resets the state, s',
                          (1e-3, 1e6)),
    'class_names': (list(default_class_softness()),
                    'substrate labels with a softness (same order as class_softness)', None),
    'class_softness': (list(default_class_softness().values()),
                       'softness index of each class_names entry, 0 = ESBR .. 1 = PS4 '
                       '(default from FROG-I Tab. 1: compliance and static friction)', None),
    'min_mapped_share': (_DEFAULTS.min_mapped_share,
                         'least share of the class scores on classes with a softness',
                         (0.0, 1.0)),
    'ground_stiffness_weight': (_DEFAULTS.ground_stiffness_weight,
                                'weight of the identified ground stiffness in the softness index',
                                (0.0, 1.0)),
    'firm_ground_n_per_m': (_DEFAULTS.firm_ground_n_per_m,
                            'ground stiffness taken as softness 0 (ESBR, Tab. 1: 1/c), N/m',
                            (1e-3, 1e12)),
    'soft_ground_n_per_m': (_DEFAULTS.soft_ground_n_per_m,
                            'ground stiffness taken as softness 1 (PS4, Tab. 1: 1/c), N/m',
                            (1e-3, 1e12)),
}
for _prefix, _profile, _name in (('firm', ESBR_PROFILE, 'ESBR'), ('soft', PS4_PROFILE, 'PS4')):
    for _suffix, _field, _angle, _text in _PROFILE_FIELDS:
        _value = getattr(_profile, _field)
        _TUNING[f'{_prefix}.{_suffix}'] = (
            math.degrees(_value) if _angle else _value,
            f'{_name} anchor of the gait profile (softness {0 if _prefix == "firm" else 1}): '
            f'{_text}', (-90.0, 90.0) if _angle else (1e-4, 10.0))


def _descriptor(description: str, value_range: tuple[float, float] | None,
                value: Any, read_only: bool = False) -> ParameterDescriptor:
    descriptor = ParameterDescriptor(description=description, read_only=read_only)
    if value_range is not None and isinstance(value, bool):
        pass
    elif value_range is not None and isinstance(value, int):
        descriptor.integer_range = [IntegerRange(from_value=int(value_range[0]),
                                                 to_value=int(value_range[1]), step=1)]
    elif value_range is not None:
        descriptor.floating_point_range = [FloatingPointRange(
            from_value=float(value_range[0]), to_value=float(value_range[1]), step=0.0)]
    return descriptor


def config_from_values(legs: list[str], values: dict[str, Any]) -> GaitConfig:
    """Build the core configuration from parameter values; raise FrogTerrainError if invalid."""
    names, softness = list(values['class_names']), list(values['class_softness'])
    if len(names) != len(softness):
        raise FrogTerrainError(f'class_names has {len(names)} entries but class_softness '
                               f'{len(softness)}; expected one softness per class')
    if len(set(names)) != len(names):
        raise FrogTerrainError(f'class_names must be unique, got {names}')
    profiles = {}
    for prefix in ('firm', 'soft'):
        fields = {}
        for suffix, field, angle, _ in _PROFILE_FIELDS:
            value = float(values[f'{prefix}.{suffix}'])
            fields[field] = math.radians(value) if angle else value
        profiles[prefix] = GaitProfile(**fields)
    plain = {k: v for k, v in values.items()
             if k not in ('class_names', 'class_softness') and '.' not in k}
    return GaitConfig(legs=tuple(legs), firm_profile=profiles['firm'],
                      soft_profile=profiles['soft'],
                      class_softness=dict(zip(names, (float(v) for v in softness), strict=True)),
                      **plain)


class GaitAdapter(Node):
    """Publish gait set-points adapted to the ground (see docs/gait_adaptation.md).

    Subscribes:
        ``terrain/estimate`` (legged_terrain_msgs/TerrainEstimate, latched: qos.LATCHED),
        ``<leg>/impedance`` per leg of ``legs`` (legged_terrain_msgs/ImpedanceEstimate,
        qos.EVENTS), and ``joint_states`` (sensor_msgs/JointState,
        qos.SENSOR) only when ``joint_states_clock`` is true, for its stamps.

    Publishes:
        ``gait/parameters`` (legged_terrain_msgs/GaitParameters, latched: qos.LATCHED) at start
        (the safe default) and after every input that changes it; ``/diagnostics`` once per
        ``diagnostics_period_s`` of wall time and at every mode change: WARN with the reason
        in safe default, drop counts by reason, fallback counts by kind.

    Parameters:
        ``legs`` (read only, default FROG-I's four legs, as its ``frog_i`` profile; the graph
        passes the legs of the robot description), ``gait_profile`` (read only, 'frog_i'
        (default) or 'none': the profile fields of gait/parameters are NaN and the
        ``firm.*``/``soft.*`` anchors unused; the leg stiffness set-points, target,
        ground stiffnesses, substrate and softness index are published as always),
        ``joint_states_clock`` (read only, default false),
        ``diagnostics_period_s`` (read only), ``frame_id`` (read only), and the tuning
        parameters of :data:`_TUNING` (validated together, changeable at run time).
    """

    def __init__(self, node_name: str = 'gait_adapter', **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        try:
            self._declare()
        except (ParameterException, NameValidationException) as error:
            raise ValueError(f'gait_adapter: invalid parameter: {error}') from None
        self._legs = [str(leg) for leg in self.get_parameter('legs').value]
        values = {name: self.get_parameter(name).value for name in _TUNING}
        self._core = GaitAdaptation(config_from_values(self._legs, values))
        self._frame_id = str(self.get_parameter('frame_id').value)
        self._with_profile = self.get_parameter('gait_profile').value == 'frog_i'
        self._fallbacks: Counter[str] = Counter()
        self._published = 0
        self._dropped_reported = 0
        self._last_published: GaitOutput | None = None
        self._emitted_revision = -1  # the core's revision at the last _emit

        self._publisher = self.create_publisher(GaitParameters, 'gait/parameters', qos.LATCHED)
        self._drops = DropCounter(self, float(self.get_parameter('diagnostics_period_s').value),
                                  health=self._health)
        try:
            self.create_subscription(TerrainEstimate, 'terrain/estimate', self._on_terrain,
                                     qos.LATCHED)
            for leg in self._legs:
                self.create_subscription(
                    ImpedanceEstimate, f'{leg}/impedance',
                    lambda msg, leg=leg: self._on_impedance(leg, msg), qos.EVENTS)
        except NameValidationException as error:
            raise ValueError(f'gait_adapter: legs {self._legs} give an invalid topic name: '
                             f'{error}') from None
        if self.get_parameter('joint_states_clock').value:
            self.create_subscription(JointState, 'joint_states', self._on_joint_states,
                                     qos.SENSOR)
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self._publish(self._core.output)
        self.get_logger().info(f'legs {self._legs}; safe default published '
                               f'({self._core.output.reason})')

    def _declare(self) -> None:
        self.declare_parameter('legs', ['rf', 'lf', 'rh', 'lh'], ParameterDescriptor(
            description='legs whose <leg>/impedance is used, in the order of the per-leg arrays '
                        'of gait/parameters', read_only=True,
            type=ParameterType.PARAMETER_STRING_ARRAY))
        self.declare_parameter('joint_states_clock', False, ParameterDescriptor(
            description='also advance message time with joint_states stamps (detects stale '
                        'estimates while only the source runs; costs a callback per sample)',
            read_only=True))
        self.declare_parameter('diagnostics_period_s', 1.0, _descriptor(
            'period of the /diagnostics report, s of wall time (reporting only)', (0.05, 60.0),
            1.0, read_only=True))
        self.declare_parameter('frame_id', '', ParameterDescriptor(
            description="header.frame_id of gait/parameters ('' = whole robot)", read_only=True))
        self.declare_parameter('gait_profile', 'frog_i', ParameterDescriptor(
            description="'frog_i': drive the touchdown angles and foot lift of FROG-I (Sec. "
                        "4.3, ESBR..PS4 anchors); 'none': a robot whose planner owns the gait: "
                        'only the leg stiffness set-points and the terrain fields, the profile '
                        'fields NaN', read_only=True))
        for name, (default, description, value_range) in _TUNING.items():
            self.declare_parameter(name, default, _descriptor(description, value_range, default))
        profile = self.get_parameter('gait_profile').value
        if profile not in GAIT_PROFILES:
            raise ValueError(f'gait_adapter: parameter gait_profile: expected one of '
                             f"{', '.join(GAIT_PROFILES)}, got {profile!r}")
        legs = list(self.get_parameter('legs').value)
        if not legs:
            raise ValueError("gait_adapter: parameter 'legs' is empty; expected leg names, e.g. "
                             "the legs of the robot description")

    # --- parameters --------------------------------------------------------------------------

    def _candidate(self, parameters: list[Parameter]) -> GaitConfig:
        values = {name: self.get_parameter(name).value for name in _TUNING}
        values.update({p.name: p.value for p in parameters if p.name in _TUNING})
        return config_from_values(self._legs, values)

    def _validate_parameters(self, parameters: list[Parameter]) -> SetParametersResult:
        try:
            self._candidate(parameters)
        except (FrogTerrainError, TypeError) as error:
            return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, parameters: list[Parameter]) -> None:
        if any(p.name in _TUNING for p in parameters):
            self._emit(self._core.reconfigure(self._candidate([])))

    # --- inputs ------------------------------------------------------------------------------

    def _refused(self, topic: str) -> None:
        kind, why = self._core.last_refusal
        if not kind:
            return
        if kind in _DROP_KINDS:
            self._drops.drop(f'{topic}: {kind}')
            self.get_logger().warn(f'{topic}: {why}', throttle_duration_sec=5.0)
        else:
            self._fallbacks[f'{topic}.{kind}'] += 1

    def _internal_error(self, topic: str, error: Exception) -> None:
        # Never leave the graph without a safe output: start over from the safe default.
        self._drops.drop(f'{topic}: internal error')
        self.get_logger().error(f'{topic}: internal error, back to the safe default: {error!r}')
        self._emit(self._core.fail_safe(f'internal error on {topic}: {error!r}'))

    def _on_terrain(self, message: TerrainEstimate) -> None:
        try:
            self._take_terrain(terrain_observation_from_msg(message))
        except Exception as error:  # the adapter must keep publishing
            self._internal_error('terrain/estimate', error)

    def _on_impedance(self, leg: str, message: ImpedanceEstimate) -> None:
        # The 200 Hz path: most estimates only move message time on (see GaitAdaptation).
        try:
            obs = impedance_observation_from_msg(message)
            if obs.leg and obs.leg != leg:
                self._drops.drop(f'{leg}/impedance: leg mismatch')
                self.get_logger().warn(f'{leg}/impedance carries leg {obs.leg!r}',
                                       throttle_duration_sec=5.0)
                return
            core = self._core
            try:
                core.take_impedance(leg, obs.stamp_s, obs.status, obs.stiffness_n_per_m,
                                    obs.stiffness_std_n_per_m, obs.converged,
                                    obs.touchdown_stamp_s, obs.reason)
            except (FrogTerrainError, ValueError) as error:
                self._drops.drop(f'{leg}/impedance: unreadable')
                self.get_logger().warn(f'{leg}/impedance: {error}', throttle_duration_sec=5.0)
                return
            if core.last_refusal[0]:
                self._refused(f'{leg}/impedance')
            if core.revision != self._emitted_revision:  # else only the stamp moved
                self._emit(core.output)
        except Exception as error:  # the adapter must keep publishing
            self._internal_error(f'{leg}/impedance', error)

    def _take_terrain(self, observation: TerrainObservation) -> None:
        try:
            output = self._core.update_terrain(observation)
        except (FrogTerrainError, ValueError) as error:
            self._drops.drop('terrain/estimate: unreadable')
            self.get_logger().warn(f'terrain/estimate: {error}', throttle_duration_sec=5.0)
            return
        self._refused('terrain/estimate')
        self._emit(output)

    def _on_joint_states(self, message: JointState) -> None:
        try:
            self._core.take_time(stamp_to_s(message.header.stamp), 'joint_states')
        except StampError:
            self._drops.drop('joint_states: invalid_stamp')
            return
        except FrogTerrainError:
            self._drops.drop('joint_states: bad stamp')
            return
        if self._core.revision != self._emitted_revision:  # else only the stamp moved
            self._emit(self._core.output)

    # --- outputs -----------------------------------------------------------------------------

    def _emit(self, output: GaitOutput) -> None:
        self._emitted_revision = self._core.revision
        if output.same_setpoints(self._last_published):
            return
        mode_changed = (self._last_published is None
                        or output.mode != self._last_published.mode)
        self._publish(output)
        if mode_changed:
            if output.mode == GaitMode.SAFE_DEFAULT:
                self.get_logger().warn(f'safe default: {output.reason}')
            else:
                self.get_logger().info(f'adapted to {output.substrate} '
                                       f'(softness {output.softness_index:.2f})')
            self._drops.publish()

    def _publish(self, output: GaitOutput) -> None:
        self._publisher.publish(gait_to_msg(output, self._frame_id, self._with_profile))
        self._last_published = output
        self._published += 1

    def _health(self) -> dict[str, Any]:
        output = self._core.output
        safe = output.mode == GaitMode.SAFE_DEFAULT
        # WARN with the reason in safe default; adapted: WARN while inputs were dropped since the
        # last report, OK otherwise.
        dropped = sum(self._drops.counts.values())
        new_drops, self._dropped_reported = dropped - self._dropped_reported, dropped
        health: dict[str, Any] = {'_level': 1 if safe or new_drops else 0}
        if safe:
            health['_message'] = f'safe default: {output.reason}'
        elif not new_drops:
            health['_message'] = f'adapted to {output.substrate}'
        health |= {
            'mode': 'safe_default' if safe else 'adapted',
            'gait_profile': 'frog_i' if self._with_profile else 'none',
            'reason': output.reason,
            'substrate': output.substrate,
            'softness_index': f'{output.softness_index:.3f}',
            'message_time_s': f'{self._core.now_s:.3f}',
            'published': self._published,
        }
        for leg, k_leg, k_ground in zip(output.legs, output.leg_stiffness_n_per_m,
                                        output.ground_stiffness_n_per_m, strict=True):
            health[f'{leg}.leg_stiffness_n_per_m'] = f'{k_leg:.1f}'
            health[f'{leg}.ground_stiffness_n_per_m'] = f'{k_ground:.1f}'
        health.update({f'fallback.{k}': v for k, v in sorted(self._fallbacks.items())})
        return health


def main(args=None):
    """Run the gait_adapter node until Ctrl-C."""
    return run_node(GaitAdapter, args)


if __name__ == '__main__':
    raise SystemExit(main())
