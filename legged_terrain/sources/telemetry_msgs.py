"""Telemetry sample -> the source contract's messages (docs/source_contract.md).

One sample of one control tick becomes ``joint_states`` (position, velocity, effort = motor
current in A), ``joint_commands`` (commanded positions) and one ``<leg>/foot_wrench`` per leg
(frame ``<leg>_foot``, force in N, z the normal force, positive pressing into the ground), all
with the SAME header stamp.
"""

from dataclasses import dataclass

from geometry_msgs.msg import WrenchStamped
from sensor_msgs.msg import JointState
from std_msgs.msg import Header

from legged_terrain.ros.time import ns_to_stamp
from legged_terrain.sources.telemetry import RobotLayout, TelemetrySample


@dataclass(frozen=True)
class TickMessages:
    """The messages of one control tick: joint states, joint commands, wrenches by leg."""

    joint_states: JointState
    joint_commands: JointState | None
    foot_wrenches: tuple[tuple[str, WrenchStamped], ...]


def foot_frame(leg: str) -> str:
    """Return the frame id of the foot of ``leg``."""
    return f'{leg}_foot'


def sample_to_messages(sample: TelemetrySample, layout: RobotLayout,
                       stamp_ns: int | None = None) -> TickMessages:
    """Convert one sample to the contract's messages, stamped ``stamp_ns`` (sample's default).

    ``joint_commands`` holds the layout's commanded joints only (HADE: hip and knee); it is
    None when the sample's commanded positions are not valid.
    """
    stamp = ns_to_stamp(sample.stamp_ns if stamp_ns is None else stamp_ns)
    names = list(layout.joints)
    states = JointState()
    states.header = Header(stamp=stamp, frame_id='')
    states.name = names
    states.position = sample.position.tolist()
    states.velocity = sample.velocity.tolist()
    states.effort = sample.current.tolist()
    commands = None
    if sample.command_valid:
        commands = JointState()
        commands.header = Header(stamp=stamp, frame_id='')
        commands.name = list(layout.commanded_joints)
        commands.position = sample.command[list(layout.commanded_index)].tolist()
    wrenches = []
    force = sample.force
    for index, leg in enumerate(layout.legs):
        wrench = WrenchStamped()
        wrench.header = Header(stamp=stamp, frame_id=foot_frame(leg))
        fx, fy, fz = (float(v) for v in force[index])
        wrench.wrench.force.x = fx
        wrench.wrench.force.y = fy
        wrench.wrench.force.z = fz
        wrenches.append((leg, wrench))
    return TickMessages(states, commands, tuple(wrenches))


__all__ = ['TickMessages', 'foot_frame', 'sample_to_messages']
