"""Sensor messages -> core samples: sensor_msgs/JointState and geometry_msgs/WrenchStamped.

Small independent functions; each raises :class:`SampleError` (a ``ValueError``) with a
``reason`` usable as a drop-counter key when a message cannot give the requested values.
"""

from collections.abc import Sequence
import math
import struct

from geometry_msgs.msg import WrenchStamped
from sensor_msgs.msg import JointState

from legged_terrain.ros.cdr import foot_force_from_cdr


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


def wrench_normal_force(msg: WrenchStamped) -> float:
    """Return the normal contact force force.z, N (positive pressing into the ground).

    Raises:
        SampleError: 'non_finite'.
    """
    return finite_force(float(msg.wrench.force.z))


def foot_force_from_raw(data: bytes) -> tuple[int, float]:
    """Return (stamp ns, normal force N) of a serialized WrenchStamped (a raw subscription).

    Raises:
        SampleError: 'unsupported_encoding' (not plain CDR), 'malformed_message' (bytes that
            are no WrenchStamped) or 'non_finite'.
    """
    try:
        stamp_ns, force = foot_force_from_cdr(data)
    except (ValueError, struct.error) as error:
        if str(error).startswith('unsupported CDR encapsulation'):
            raise SampleError('unsupported_encoding', str(error)) from None
        raise SampleError('malformed_message', 'not a well-formed WrenchStamped') from None
    if not math.isfinite(force):
        raise SampleError('non_finite', f'foot force.z is {force}')
    return stamp_ns, force


def finite_force(value: float) -> float:
    """Return a normal foot force, N; SampleError('non_finite') when it is not finite."""
    if not math.isfinite(value):
        raise SampleError('non_finite', f'foot force.z is {value}')
    return value


__all__ = ['SampleError', 'check_joint_state', 'finite_force', 'foot_force_from_raw',
           'joint_values', 'select_joints', 'wrench_normal_force']
