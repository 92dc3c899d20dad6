"""FROG-I source contract <-> arrays: JointState and WrenchStamped messages.

Used by the simulator and the feature extractor (joints ``<leg>_<joint>``, efforts = motor
currents in A, foot force.z = normal force in N).
"""

from collections.abc import Sequence
import struct

from geometry_msgs.msg import WrenchStamped
import numpy as np
import numpy.typing as npt
from sensor_msgs.msg import JointState

from legged_terrain.conversions import cdr
from legged_terrain.conversions.time import ns_to_stamp, stamp_to_ns


def joint_state_msg(stamp_ns: int, names: Sequence[str], position: npt.ArrayLike,
                    velocity: npt.ArrayLike | None = None,
                    effort: npt.ArrayLike | None = None) -> JointState:
    """Return a JointState (positions rad, velocities rad/s, efforts = motor currents A)."""
    msg = JointState()
    msg.header.stamp = ns_to_stamp(stamp_ns)
    msg.name = list(names)
    msg.position = np.asarray(position, dtype=np.float64).tolist()
    msg.velocity = [] if velocity is None else np.asarray(velocity, dtype=np.float64).tolist()
    msg.effort = [] if effort is None else np.asarray(effort, dtype=np.float64).tolist()
    return msg


def foot_wrench_msg(stamp_ns: int, leg: str, normal_force_n: float) -> WrenchStamped:
    """Return the WrenchStamped of a foot: frame ``<leg>_foot``, force.z = normal force (N)."""
    msg = WrenchStamped()
    msg.header.stamp = ns_to_stamp(stamp_ns)
    msg.header.frame_id = f'{leg}_foot'
    msg.wrench.force.z = float(normal_force_n)
    return msg


def joint_state_arrays(msg: JointState) -> tuple[int, list[str], list[float], list[float]]:
    """Return (stamp ns, names, positions rad, efforts A) of a JointState."""
    return (stamp_to_ns(msg.header.stamp), list(msg.name), list(msg.position),
            list(msg.effort))


def foot_force(msg: WrenchStamped) -> tuple[int, float]:
    """Return (stamp ns, normal force N) of a foot wrench."""
    return stamp_to_ns(msg.header.stamp), float(msg.wrench.force.z)




# -- Fast path: the CDR bytes of a raw subscription (legged_terrain.conversions.cdr).


_LAYOUTS: dict[int, tuple] = {}
"""The last JointState layout read, by message length: a stream's layout rarely changes."""
_MAX_LAYOUTS = 64


def joint_state_from_cdr(data: bytes) -> tuple[int, list[str], npt.NDArray[np.float64],
                                                npt.NDArray[np.float64]]:
    """Return (stamp ns, names, positions rad, efforts A) of a serialized JointState.

    The layout of a message (where its names end and its arrays start) is kept by message
    length: a message of the same length whose bytes from the frame_id to the position count,
    and whose velocity and effort counts, are those of the kept layout has that layout, and its
    arrays are read at once; any other message is read field by field (and its layout kept).

    Raises:
        ValueError: bytes that are not a well-formed JointState.
    """
    order, stamp, offset = cdr.header(data)
    layout = _LAYOUTS.get(len(data))
    if layout is not None:
        (known_order, prefix_end, prefix, names, position_at, positions, velocity_count_at,
         velocities, effort_count_at, effort_at, efforts) = layout
        if (known_order == order and data[12:prefix_end] == prefix
                and struct.unpack_from(order + 'I', data, velocity_count_at)[0] == velocities
                and struct.unpack_from(order + 'I', data, effort_count_at)[0] == efforts):
            dtype = np.dtype(np.float64).newbyteorder(order)
            position = np.frombuffer(data, dtype=dtype, count=positions, offset=position_at)
            effort = np.frombuffer(data, dtype=dtype, count=efforts, offset=effort_at)
            return stamp, list(names), position.astype(np.float64), effort.astype(np.float64)
    offset = cdr.align(offset, 4)
    (count,) = struct.unpack_from(order + 'I', data, offset)
    offset += 4
    names = []
    for _ in range(count):
        name, offset = cdr.string(data, order, offset)
        names.append(name)
    prefix_end = cdr.align(offset, 4) + 4  # after the position count
    position, offset = cdr.doubles(data, order, offset)
    velocity_count_at = cdr.align(offset, 4)
    velocity, offset = cdr.doubles(data, order, offset)
    effort_count_at = cdr.align(offset, 4)
    effort, offset = cdr.doubles(data, order, offset)
    if len(_LAYOUTS) >= _MAX_LAYOUTS:
        _LAYOUTS.clear()
    effort_at = offset - 8 * len(effort)
    _LAYOUTS[len(data)] = (order, prefix_end, data[12:prefix_end], tuple(names),
                           prefix_end if not len(position) else cdr.align(prefix_end, 8),
                           len(position), velocity_count_at, len(velocity), effort_count_at,
                           effort_at, len(effort))
    return stamp, names, position, effort


def foot_force_from_cdr(data: bytes) -> tuple[int, float]:
    """Return (stamp ns, force.z N) of a serialized WrenchStamped.

    Raises:
        ValueError: bytes that are not a well-formed WrenchStamped.
    """
    order, stamp, offset = cdr.header(data)
    offset = cdr.align(offset, 8)
    if offset + 48 > len(data):
        raise ValueError('truncated CDR wrench')
    (fz,) = _DOUBLE[order].unpack_from(data, offset + 16)
    return stamp, fz


_DOUBLE = {'<': struct.Struct('<d'), '>': struct.Struct('>d')}


__all__ = ['foot_force', 'foot_force_from_cdr', 'foot_wrench_msg', 'joint_state_arrays',
           'joint_state_from_cdr', 'joint_state_msg']
