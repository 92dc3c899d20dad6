"""Parameter declarations shared by the hade_impedance nodes (descriptors, ranges, reading)."""

from typing import Any

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
)
from rclpy.node import Node
from rclpy.parameter import Parameter

from hade_impedance.contact import ContactConfig
from hade_impedance.errors import ConfigError
from legged_terrain.ros.stamps import MessageClock

# HADE defaults: the leg rests on the ground at start under its weight (simulator: 10 kg).
HADE_INITIAL_LOAD_N = 10.0 * 9.81

# name: (default, description, (min, max) or None)
CONTACT_PARAMETERS: dict[str, tuple[Any, str, tuple[float, float] | None]] = {
    'initial_phase': ('contact', "leg state at start: 'auto', 'contact' (resting on the ground "
                                 "under initial_load_n, as HADE) or 'swing'", None),
    'initial_load_n': (HADE_INITIAL_LOAD_N, 'static foot force at start when initial_phase is '
                                            "'contact', N", (0.0, 1e6)),
    'initial_offset_n': (0.0, 'force reading in the air assumed before it is learned, N',
                         (-1e6, 1e6)),
    'offset_known': (False, 'the force reads initial_offset_n in the air (sole or FSR sensor): '
                            'never learn the offset, detect touchdowns from the start', None),
    'init_duration_s': (0.05, 'initialization window, s', (1e-4, 10.0)),
    'threshold_sigma': (5.0, 'touchdown threshold in standard deviations of the in-air force',
                        (0.1, 100.0)),
    'min_threshold_n': (2.0, 'lower bound of the touchdown threshold, N', (1e-6, 1e5)),
    'hysteresis': (0.5, 'lift-off threshold as a fraction of the touchdown threshold',
                   (1e-3, 1.0)),
    'debounce_samples': (3, 'consecutive samples that confirm touchdown or lift-off', (1, 1000)),
    'settle_s': (0.02, 'wait after lift-off before learning the force offset, s', (0.0, 10.0)),
    'steady_window_s': (0.05, 'window in which the in-air force must be steady, s',
                        (1e-3, 10.0)),
    'mode': ('fig2', "'fig2' (HADE, Fig. 2: offset and threshold learned at each lift-off) or "
                     "'adaptive' (unknown, drifting in-air reading, sample-and-hold sensors, "
                     'bounces: in-air level and thresholds learned from the force itself; the '
                     'default for a robot whose in-air reading is not known)', None),
    'on_fraction': (0.15, 'adaptive: touchdown threshold as a fraction of the typical contact '
                          'peak above the in-air level', (1e-3, 0.999)),
    'off_fraction': (0.08, 'adaptive: lift-off threshold, same fraction (<= on_fraction)',
                     (1e-3, 0.999)),
    'touchdown_confirm_s': (0.004, 'adaptive: time above the touchdown threshold that '
                                   'confirms a touchdown (at least one held value), s',
                            (0.0, 1.0)),
    'liftoff_confirm_s': (0.05, 'adaptive: time below the lift-off threshold that confirms a '
                                'lift-off (longer than a bounce), s', (1e-4, 1.0)),
    'air_window_s': (0.06, 'adaptive: window in which the in-air force must be steady to be '
                           'the in-air level (at least five held values), s', (1e-3, 10.0)),
    'blind_after_s': (2.0, 'adaptive: time without a touchdown after which a leg whose force '
                           "swings over half the other legs' contact range re-learns, s",
                      (1e-3, 1e3)),

}



def descriptor(description: str, value_range: tuple[float, float] | None, default: Any,
               read_only: bool = False) -> ParameterDescriptor:
    """Return a ParameterDescriptor with a numeric range matching the default's type."""
    d = ParameterDescriptor(description=description, read_only=read_only)
    if value_range is not None:
        if isinstance(default, bool):
            pass
        elif isinstance(default, int):
            d.integer_range = [IntegerRange(from_value=int(value_range[0]),
                                            to_value=int(value_range[1]), step=1)]
        else:
            d.floating_point_range = [FloatingPointRange(from_value=float(value_range[0]),
                                                         to_value=float(value_range[1]),
                                                         step=0.0)]
    return d


def declare(node: Node, name: str, default: Any, description: str,
            value_range: tuple[float, float] | None = None, read_only: bool = True,
            choices: tuple[str, ...] = ()) -> Any:
    """Declare a parameter and return its value.

    Raises:
        ConfigError: one line naming the parameter: a value rclpy refuses (type, range), or
            one not in ``choices`` when they are given (the accepted values listed).
    """
    try:
        param = node.declare_parameter(name, default,
                                       descriptor(description, value_range, default, read_only))
    except Exception as error:  # rclpy raises several exception types for invalid values
        raise ConfigError(f'parameter {name}: {error}') from error
    if param.type_ == Parameter.Type.NOT_SET:
        # '-p name:=[]': an empty list has no type, and rclpy leaves the parameter unset.
        raise ConfigError(f'parameter {name}: no value (an empty list [] has no type); '
                          f'expected a value like {default!r}')
    if choices and param.value not in choices:
        raise ConfigError(f'parameter {name}: expected one of {", ".join(choices)}, got '
                          f'{param.value!r}')
    return param.value


def declare_contact(node: Node) -> ContactConfig:
    """Declare the contact-detector parameters and return the ContactConfig."""
    values = {name: declare(node, name, default, text, rng)
              for name, (default, text, rng) in CONTACT_PARAMETERS.items()}
    try:
        return ContactConfig(**values)
    except TypeError as error:
        raise ConfigError(f'contact parameters: {error}') from error


def declare_clock_jump(node: Node) -> MessageClock:
    """Declare ``clock_jump_back_s`` and ``clock_jump_forward_s``; return the MessageClock."""
    jump = declare(node, 'clock_jump_back_s', 1.0, 'stamps this far behind the newest one are '
                   'a restarted source: the state is reset, s', (1e-3, 1e6))
    forward = declare(node, 'clock_jump_forward_s', 60.0, 'a stamp this far ahead of the newest '
                      'one is dropped (future_stamp) unless the next one confirms it, s',
                      (1e-3, 1e9))
    return MessageClock(jump, forward)


# The nodes' other defaults (contact settings, <leg>_rail/_hip/_knee displacement) are the HADE
# leg's, so the default leg is too; the graph passes every robot's legs from its description.
DEFAULT_LEGS = ('hade',)


def declare_legs(node: Node) -> list[str]:
    """Declare ``legs`` (read-only string array, default DEFAULT_LEGS) and validate it."""
    legs = list(declare(node, 'legs', list(DEFAULT_LEGS), 'names of the legs handled by this '
                        'node; topics are <leg>/foot_wrench etc.'))
    if not legs or any(not leg or not leg.replace('_', '').isalnum() for leg in legs):
        raise ConfigError(f'legs must be a non-empty list of names (letters, digits, _), '
                          f'got {legs}')
    if len(set(legs)) != len(legs):
        raise ConfigError(f'legs must be distinct, got {legs}')
    return legs


__all__ = ['CONTACT_PARAMETERS', 'DEFAULT_LEGS', 'declare', 'declare_clock_jump',
           'declare_contact', 'declare_legs', 'descriptor']
