"""Parameter declarations shared by the feature nodes (descriptions, typed empty lists).

rclpy's range and type errors become FrogTerrainError (a ValueError) naming the parameter.
"""

from typing import Any

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.parameter import Parameter

from frog_terrain.errors import FrogTerrainError
from frog_terrain.features import (
    FORCE_UNITS,
    LAYOUT_PARAMETERS,
    TOUCHDOWN_SOURCES,
    WINDOW_MODES,
    FeatureLayout,
    layout_from_parameters,
)

EMPTY_LIST_TYPES: dict[str, Parameter.Type] = {
    'joint_names': Parameter.Type.STRING_ARRAY, 'joints_per_leg': Parameter.Type.INTEGER_ARRAY}
"""The type of the list parameters whose default is empty (rclpy cannot infer it from [])."""

LAYOUT_DESCRIPTIONS: dict[str, str] = {
    'description': "name of the robot description the layout comes from ('' = unnamed)",
    'legs': 'leg names (topics <leg>/foot_wrench, <leg>/contact), in feature order',
    'joints': 'joint names shared by every leg: JointState names <leg>_<joint>',
    'joint_names': "JointState names of every leg's joints, leg-major (replaces joints; "
                   '[] = from joints)',
    'joints_per_leg': 'number of joint_names of each leg ([] = the same for every leg)',
    'force_scale': "N per unit of each foot's force reading, one per leg or one for all",
    'force_units': f'unit of the force features: {" or ".join(FORCE_UNITS)} (FROG-I\'s FSR '
                   'voltage)',
    'use_commands': 'the robot publishes joint_commands: position error features (eq. 17)',
    'use_efforts': 'joint_states efforts are motor currents: current features (eq. 18)',
    'use_impedance': 'impedance features: k (N/m) and b (N s/m) per leg and step from the hip '
                     'and knee angles and the foot force (frog_terrain.impedance_features)',
}
"""What each layout parameter means (units), for the parameter descriptors."""

EXTRACTOR_DESCRIPTIONS: dict[str, str] = {
    **LAYOUT_DESCRIPTIONS,
    'window_mode': f'where a step window ends: {", ".join(WINDOW_MODES)} (fixed = window_s '
                   'after touchdown; stance = lift-off + window_margin_s; gait = '
                   "window_gait_fraction of the leg's gait period)",
    'window_s': 'fixed window after touchdown; in stance and gait modes the longest window, s',
    'window_margin_s': 'time kept after lift-off in stance mode, s',
    'window_gait_fraction': 'share of the touchdown-to-touchdown period in gait mode, (0, 1]',
    'sample_rate_hz': 'nominal sample rate, Hz',
    'min_sample_fraction': 'a window with fewer samples than this share of its duration * '
                           'rate is dropped',
    'touchdown_source': f'where touchdowns come from: {" or ".join(TOUCHDOWN_SOURCES)}',
    'force_baseline': "force features relative to: none (the reading) or in_air (each foot's "
                      'median reading over its last swing)',
    'touchdown_on_n': 'touchdown force threshold (after force_scale), N',
    'touchdown_off_n': 'foot in the air below this force (after force_scale), N',
    'touchdown_min_air_s': 'minimum time in the air before a touchdown counts, s',
    'force_threshold_v': 'FSR voltage threshold of k_f, V (eq. 16; force_units fsr_volts)',
    'force_threshold_n': 'force threshold of k_f, N (eq. 16; force_units newtons)',
    'error_threshold_deg': 'position error threshold of k_e1/k_e2, deg (eq. 17)',
    'fsr_supply_v': 'FSR divider supply, V',
    'fsr_half_force_n': 'FSR force at half supply, N',
}
"""What each feature extractor parameter means (units), for the parameter descriptors."""


def declare(node: Node, name: str, default: Any, descriptor: ParameterDescriptor) -> Any:
    """Declare a parameter and return its value; an invalid override raises FrogTerrainError.

    An empty list default is declared with its type from :data:`EMPTY_LIST_TYPES`, and an
    unset one reads as [].
    """
    if isinstance(default, list) and not default:
        default = EMPTY_LIST_TYPES[name]
    try:
        value = node.declare_parameter(name, default, descriptor).value
        if value is None and isinstance(default, Parameter.Type):
            return []
        if value is None:   # '-p name:=[]': an empty list has no type, it stays unset
            raise FrogTerrainError(f'{node.get_name()}: parameter {name!r}: no value (an empty '
                                   f'list [] has no type); expected a value like {default!r}')
        return value
    except ParameterException as error:
        raise FrogTerrainError(f'{node.get_name()}: invalid parameter {name!r}: {error} '
                               f'({descriptor.description})') from None
    except TypeError as error:
        raise FrogTerrainError(f'{node.get_name()}: parameter {name!r} has the wrong type: '
                               f'{error}') from None


def declare_layout(node: Node) -> FeatureLayout:
    """Declare the layout parameters (read-only) and return the layout they give."""
    values = {name: declare(node, name, default, ParameterDescriptor(
        description=LAYOUT_DESCRIPTIONS[name], read_only=True))
        for name, default in LAYOUT_PARAMETERS.items()}
    return layout_from_parameters(values)


__all__ = ['EMPTY_LIST_TYPES', 'EXTRACTOR_DESCRIPTIONS', 'LAYOUT_DESCRIPTIONS', 'declare',
           'declare_layout']
