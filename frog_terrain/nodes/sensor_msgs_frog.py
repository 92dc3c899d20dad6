"""FROG-I source contract <-> arrays: JointState and WrenchStamped messages.

Their raw (CDR) readers, used by the nodes of both robots, are in
``legged_terrain.ros.cdr``.

Used by the simulator and the feature extractor (joints ``<leg>_<joint>``, efforts = motor
currents in A, foot force.z = normal force in N).
"""

from collections.abc import Sequence

from geometry_msgs.msg import WrenchStamped
import numpy as np
import numpy.typing as npt
from sensor_msgs.msg import JointState

from legged_terrain.ros.time import ns_to_stamp, stamp_to_ns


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




__all__ = ['foot_force', 'foot_wrench_msg', 'joint_state_arrays', 'joint_state_msg']
