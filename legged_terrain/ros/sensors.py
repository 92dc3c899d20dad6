"""Sensor messages -> core samples: sensor_msgs/JointState and geometry_msgs/WrenchStamped.

Small independent functions; each raises :class:`SampleError` (a ``ValueError``) with a
``reason`` usable as a drop-counter key when a message cannot give the requested values.

A foot's normal force is read in one place, :class:`ForceReading`: the wrench's force axis, the
sign that makes a foot pressing on the ground positive and the newtons per published unit (a
robot description's ``legs.<leg>.force``). Every node that reads foot forces declares them with
:func:`declare_force_readings` (``force_axis``, ``force_sign``, ``force_scale``) and converts
through it, live and offline.
"""

from collections.abc import Callable, Sequence
from dataclasses import dataclass
import math
import struct
from typing import TypeVar

from geometry_msgs.msg import WrenchStamped
import numpy as np
from numpy.typing import NDArray
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from sensor_msgs.msg import JointState

from legged_terrain.ros.cdr import foot_force_from_cdr, foot_wrench_from_cdr
from legged_terrain.ros.time import StampError

_T = TypeVar('_T')

FORCE_AXES = ('x', 'y', 'z')


class SampleError(ValueError):
    """A sensor message cannot give the requested sample; ``reason`` names why."""

    def __init__(self, reason: str, message: str) -> None:
        super().__init__(message)
        self.reason = reason


def check_joint_state(msg: JointState, fields: Sequence[str] = ('position',)) -> None:
    """Raise SampleError('bad_array_length') unless each field has one value per name.

    Empty ``velocity``/``effort`` arrays are allowed by the JointState convention; a field
    listed in ``fields`` must have exactly ``len(msg.name)`` values.
    """
    n = len(msg.name)
    for field in fields:
        values = getattr(msg, field)
        if len(values) != n:
            raise SampleError('bad_array_length',
                              f'JointState.{field} has {len(values)} values for {n} names')


def joint_values(msg: JointState, joints: Sequence[str], field: str = 'position') -> list[float]:
    """Return ``field`` (position, velocity or effort) of the named joints, in that order.

    Raises:
        SampleError: 'bad_array_length', 'missing_joint' or 'non_finite'.
    """
    check_joint_state(msg, (field,))
    return select_joints(msg.name, getattr(msg, field), joints, field)


def select_joints(names: Sequence[str], values: Sequence[float], joints: Sequence[str],
                  field: str = 'position') -> list[float]:
    """Return the ``values`` (one per name) of the named ``joints``, in that order.

    Raises:
        SampleError: 'bad_array_length', 'missing_joint' or 'non_finite'.
    """
    if len(values) != len(names):
        raise SampleError('bad_array_length',
                          f'JointState.{field} has {len(values)} values for {len(names)} names')
    out = []
    for joint in joints:
        try:
            value = float(values[names.index(joint)])
        except ValueError:
            raise SampleError('missing_joint',
                              f'joint {joint!r} missing from JointState') from None
        if not math.isfinite(value):
            raise SampleError('non_finite', f'joint {joint!r} {field} is {value}')
        out.append(value)
    return out


@dataclass(frozen=True)
class ForceReading:
    """How one foot's normal force is read from its WrenchStamped.

    normal force (N) = sign * scale_n_per_unit * force.<axis>; the identity (z, +1, 1.0) gives
    force.z bit for bit.

    Attributes:
        axis: the wrench's force component normal to the ground, 'x', 'y' or 'z'.
        sign: +1 or -1, so that a foot pressing on the ground reads positive.
        scale_n_per_unit: N per published unit (> 0; 1.0 for newtons).
    """

    axis: str = 'z'
    sign: int = 1
    scale_n_per_unit: float = 1.0

    def __post_init__(self) -> None:
        """Raise ValueError naming the bad field."""
        if self.axis not in FORCE_AXES:
            raise ValueError(f'force_axis: expected one of x, y, z, got {self.axis!r}')
        if self.sign not in (1, -1) or isinstance(self.sign, bool):
            raise ValueError(f'force_sign: expected 1 or -1, got {self.sign!r}')
        if not (math.isfinite(self.scale_n_per_unit) and self.scale_n_per_unit > 0):
            raise ValueError(f'force_scale: expected a finite number > 0 (N per unit), got '
                             f'{self.scale_n_per_unit!r}')

    @property
    def index(self) -> int:
        """Return the index of the axis in (x, y, z)."""
        return FORCE_AXES.index(self.axis)

    @property
    def is_identity(self) -> bool:
        """Return whether the reading is force.z as published."""
        return self.axis == 'z' and self.sign == 1 and self.scale_n_per_unit == 1.0

    def normal_n(self, fx: float, fy: float, fz: float) -> float:
        """Return the normal force, N, of a wrench's force (fx, fy, fz) in the sensor's unit."""
        value = (fx, fy, fz)[self.index]
        if self.is_identity:
            return value
        return self.sign * self.scale_n_per_unit * value

    def normal_n_array(self, forces: NDArray[np.float64]) -> NDArray[np.float64]:
        """Return the normal forces, N, shape (N,), of wrench forces of shape (N, 3)."""
        column = forces[:, self.index]
        if self.is_identity:
            return column
        return self.sign * self.scale_n_per_unit * column


IDENTITY = ForceReading()


def wrench_normal_force(msg: WrenchStamped, reading: ForceReading = IDENTITY) -> float:
    """Return the normal contact force, N (positive pressing into the ground).

    Raises:
        SampleError: 'non_finite'.
    """
    f = msg.wrench.force
    return finite_force(reading.normal_n(float(f.x), float(f.y), float(f.z)), reading.axis)


def _read_wrench(read: Callable[[bytes], _T], data: bytes) -> _T:
    """Return ``read(data)`` (a CDR wrench reader), its errors as SampleError drop reasons.

    Raises:
        SampleError: 'invalid_stamp', 'unsupported_encoding' or 'malformed_message'.
    """
    try:
        return read(data)
    except StampError as error:
        raise SampleError(error.reason, str(error)) from None
    except (ValueError, struct.error) as error:
        if str(error).startswith('unsupported CDR encapsulation'):
            raise SampleError('unsupported_encoding', str(error)) from None
        raise SampleError('malformed_message', 'not a well-formed WrenchStamped') from None


def foot_wrench_from_raw(data: bytes) -> tuple[int, float, float, float]:
    """Return (stamp ns, force x, y, z) of a serialized WrenchStamped, in the sensor's unit.

    The offline fast path's reader: the nodes' handlers convert with their ForceReading.

    Raises:
        SampleError: 'unsupported_encoding', 'malformed_message', 'invalid_stamp' or
            'non_finite' (any of the three components: the node's raw callback then reads the
            message itself).
    """
    stamp_ns, fx, fy, fz = _read_wrench(foot_wrench_from_cdr, data)
    if not (math.isfinite(fx) and math.isfinite(fy) and math.isfinite(fz)):
        raise SampleError('non_finite', f'foot force is ({fx}, {fy}, {fz})')
    return stamp_ns, fx, fy, fz


def foot_force_from_raw(data: bytes, reading: ForceReading = IDENTITY) -> tuple[int, float]:
    """Return (stamp ns, normal force N) of a serialized WrenchStamped (a raw subscription).

    Raises:
        SampleError: 'unsupported_encoding' (not plain CDR), 'malformed_message' (bytes that
            are no WrenchStamped), 'invalid_stamp' (see legged_terrain.ros.time.checked_ns) or
            'non_finite'.
    """
    if reading.is_identity:
        stamp_ns, force = _read_wrench(foot_force_from_cdr, data)
    else:
        stamp_ns, fx, fy, fz = _read_wrench(foot_wrench_from_cdr, data)
        force = reading.normal_n(fx, fy, fz)
    return stamp_ns, finite_force(force, reading.axis)


def finite_force(value: float, axis: str = 'z') -> float:
    """Return a normal foot force, N; SampleError('non_finite') when it is not finite."""
    if not math.isfinite(value):
        raise SampleError('non_finite', f'foot force.{axis} is {value}')
    return value


def _per_leg(name: str, values: list, legs: Sequence[str]) -> list:
    if len(values) == 1:
        return list(values) * len(legs)
    if len(values) != len(legs):
        raise ValueError(f'parameter {name}: expected one value or one per leg ({len(legs)}: '
                         f'{", ".join(legs)}), got {len(values)}')
    return list(values)


FORCE_PARAMETERS = ('force_axis', 'force_sign', 'force_scale')
"""The parameters of a node's ForceReadings (one value for all legs or one per leg)."""


def force_readings(values: dict[str, list], legs: Sequence[str]) -> dict[str, ForceReading]:
    """Return leg -> ForceReading of parameter values.

    ``force_axis``, ``force_sign``, ``force_scale``: each absent one at its default, each one
    value for all legs or one per leg.

    Raises:
        ValueError: one line naming the parameter (and the leg).
    """
    per_leg = {name: _per_leg(name, list(values.get(name, default)), legs)
               for name, default in (('force_axis', ['z']), ('force_sign', [1]),
                                     ('force_scale', [1.0]))}
    readings = {}
    for i, leg in enumerate(legs):
        try:
            readings[leg] = ForceReading(str(per_leg['force_axis'][i]),
                                         per_leg['force_sign'][i],
                                         float(per_leg['force_scale'][i]))
        except (ValueError, TypeError) as error:
            raise ValueError(f'parameter {error} (leg {leg})') from None
    return readings


def declare_force_readings(node: Node, legs: Sequence[str],
                           scale: bool = True) -> dict[str, ForceReading]:
    """Declare ``force_axis``, ``force_sign`` (and ``force_scale``) and return leg -> reading.

    Each is read-only, one value for all legs or one per leg: ``force_axis`` (string[],
    default ['z']), ``force_sign`` (integer[], default [1]), ``force_scale`` (double[], N per
    unit, default [1.0]). With ``scale`` false the node applies its own ``force_scale`` (the
    feature extractor's layout) and the readings keep 1.0.

    Raises:
        ValueError: one line naming the parameter.
    """
    texts = {'force_axis': ("the wrench's force component normal to the ground, x, y or z; "
                            'one for all legs or one per leg', ['z']),
             'force_sign': ('+1 or -1 so that a foot pressing on the ground reads positive; '
                            'one for all legs or one per leg', [1])}
    if scale:
        texts['force_scale'] = ("N per unit of each foot's force reading, one for all legs or "
                                'one per leg', [1.0])
    values = {}
    for name, (text, default) in texts.items():
        try:
            param = node.declare_parameter(
                name, default, ParameterDescriptor(description=text, read_only=True))
        except Exception as error:  # rclpy raises several exception types for invalid values
            raise ValueError(f'parameter {name}: {error}') from None
        if param.value is None:   # '-p name:=[]': an empty list has no type, it stays unset
            raise ValueError(f'parameter {name}: no value (an empty list [] has no type); '
                             f'expected a list like {default!r}')
        values[name] = list(param.value)
    return force_readings(values, legs)


__all__ = ['FORCE_AXES', 'FORCE_PARAMETERS', 'IDENTITY', 'ForceReading', 'SampleError',
           'check_joint_state',
           'declare_force_readings', 'finite_force', 'force_readings', 'foot_force_from_raw',
           'foot_wrench_from_raw', 'joint_values', 'select_joints', 'wrench_normal_force']
