"""Displacement model: joint positions -> combined robot-ground displacement delta.

The paper (Sec. 4.1, Fig. 9) takes the COM as the origin and measures the "ground penetration"
as ``delta = z_foot - z_ankle = delta_ground + delta_robot``. Here this is generalised to a
linear map of joint positions, which covers the HADE leg and any robot whose leg length is
(locally) linear in its joint positions:

    d(q) = offset + sum_j gain_j * q_j                     [m]
    delta(t) = d(q(t)) - d(q(t_touchdown))                 (positive into the ground)

For HADE (the defaults): ``hade_rail`` is the COM height on the vertical rail (gain -1: the COM
rising at fixed leg length unloads the leg), ``hade_hip`` and ``hade_knee`` are the SEA motor-side
positions, which set the kinematic leg length ``L = L0 + 0.5 q_hip + 0.5 q_knee`` (gains 0.5).
Then ``delta = L - (z_com - z_ground)`` = ankle-spring compression + SEA-spring compression +
ground penetration, the combined displacement the paper identifies. A user points this at
their own robot by naming the joints and gains (e.g. one prismatic leg joint with gain 1, or the
partial derivatives of their leg-length kinematics at the stance posture).

A leg of 2 or 3 revolute joints in one plane (the sagittal plane of a quadruped's thigh and calf)
uses :class:`PlanarLegModel` instead: ``d`` is the vertical distance from the first joint to the
foot computed from the link lengths,

    phi_i = s_1 q_1 + ... + s_i q_i                        (link i's angle from straight down)
    d(q) = offset + sum_i L_i cos(phi_i)                   [m]

where the sign ``s_j`` of a joint is +1 when its angle turns the same way as the one before it
(the model's relative angles) and -1 when the robot measures it the other way round (FROG-I's
knee angle, measured from the thigh backwards),

so a foot pushed into the ground while the body holds its height extends the leg and gives a
positive delta, as with the linear map. Body motion is not in ``d`` (no body height is read).
"""

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
import math

import numpy as np
import numpy.typing as npt

from hade_impedance.errors import ConfigError

FloatArray = npt.NDArray[np.float64]

HADE_JOINTS = ('hade_rail', 'hade_hip', 'hade_knee')
HADE_GAINS = (-1.0, 0.5, 0.5)


@dataclass(frozen=True)
class DisplacementModel:
    """Linear map from joint positions to the displacement d (m), see the module docstring.

    Attributes:
        joints: joint names, as in sensor_msgs/JointState.name.
        gains: m of displacement per unit of each joint's position (same length as joints).
        offset_m: constant added, m (cancels in delta, kept for reporting leg length).
    """

    joints: tuple[str, ...] = HADE_JOINTS
    gains: tuple[float, ...] = HADE_GAINS
    offset_m: float = 0.0

    def __post_init__(self) -> None:
        """Validate."""
        if not self.joints:
            raise ConfigError('a displacement model needs at least one joint')
        if len(self.joints) != len(self.gains):
            raise ConfigError(f'displacement model: {len(self.joints)} joints but '
                              f'{len(self.gains)} gains')
        if len(set(self.joints)) != len(self.joints):
            raise ConfigError(f'displacement model: duplicate joint names in {self.joints}')
        if not all(math.isfinite(g) for g in self.gains) or not math.isfinite(self.offset_m):
            raise ConfigError('displacement model gains and offset must be finite')

    @classmethod
    def for_leg(cls, leg: str) -> 'DisplacementModel':
        """Return the HADE-shaped default of a leg: joints ``<leg>_rail, _hip, _knee``."""
        return cls(joints=tuple(f'{leg}_{j}' for j in ('rail', 'hip', 'knee')), gains=HADE_GAINS)

    def evaluate(self, positions: Sequence[float] | FloatArray) -> float:
        """Return d (m) for positions given in the order of ``joints``."""
        if len(positions) != len(self.gains):
            raise ConfigError(f'expected {len(self.gains)} positions, got {len(positions)}')
        return self.offset_m + sum(g * float(q) for g, q in zip(self.gains, positions,
                                                                    strict=True))

    def evaluate_named(self, positions: Mapping[str, float]) -> float:
        """Return d (m) from a name -> position mapping; KeyError names a missing joint."""
        return self.offset_m + sum(g * float(positions[j]) for g, j in zip(self.gains,
                                                                             self.joints,
                                                                             strict=True))


@dataclass(frozen=True)
class PlanarLegModel:
    """Planar kinematics from joint angles (rad) to the leg's vertical extension d (m).

    Attributes:
        joints: joint names, hip first, as in sensor_msgs/JointState.name (2 or 3).
        link_lengths_m: length of each link, m, in the order of ``joints`` (same count).
        offset_m: constant added, m.
        joint_signs: +1 or -1 per joint, the direction of its angle in the chain (see the
            module docstring); empty = all +1.
    """

    joints: tuple[str, ...]
    link_lengths_m: tuple[float, ...]
    offset_m: float = 0.0
    joint_signs: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        """Validate."""
        if len(self.joints) not in (2, 3):
            raise ConfigError(f'planar leg kinematics: expected 2 or 3 joints, got '
                              f'{len(self.joints)}')
        if len(self.link_lengths_m) != len(self.joints):
            raise ConfigError(f'planar leg kinematics: {len(self.joints)} joints but '
                              f'{len(self.link_lengths_m)} link lengths')
        if len(set(self.joints)) != len(self.joints):
            raise ConfigError(f'planar leg kinematics: duplicate joint names in {self.joints}')
        if not all(math.isfinite(x) and x > 0.0 for x in self.link_lengths_m):
            raise ConfigError(f'planar leg kinematics: link lengths must be finite and > 0 m, '
                              f'got {self.link_lengths_m}')
        if not math.isfinite(self.offset_m):
            raise ConfigError('planar leg kinematics: offset must be finite')
        if self.joint_signs and len(self.joint_signs) != len(self.joints):
            raise ConfigError(f'planar leg kinematics: {len(self.joints)} joints but '
                              f'{len(self.joint_signs)} joint signs')
        if any(s not in (1.0, -1.0) for s in self.joint_signs):
            raise ConfigError(f'planar leg kinematics: joint signs must be 1 or -1, got '
                              f'{self.joint_signs}')

    @property
    def signs(self) -> tuple[float, ...]:
        """Return the sign of each joint's angle (all +1 when none were given)."""
        return self.joint_signs or (1.0,) * len(self.joints)

    def evaluate(self, positions: Sequence[float] | FloatArray) -> float:
        """Return d (m) for joint angles (rad) given in the order of ``joints``."""
        if len(positions) != len(self.link_lengths_m):
            raise ConfigError(f'expected {len(self.link_lengths_m)} positions, '
                              f'got {len(positions)}')
        d, phi = self.offset_m, 0.0
        for length, sign, q in zip(self.link_lengths_m, self.signs, positions, strict=True):
            phi += sign * float(q)  # relative joint angles add up along the chain
            d += length * math.cos(phi)
        return d

    def evaluate_array(self, positions: FloatArray) -> FloatArray:
        """Return d (m) for each row of ``positions`` (samples x joints, rad): vectorised."""
        q = np.asarray(positions, dtype=np.float64)
        if q.ndim != 2 or q.shape[1] != len(self.joints):
            raise ConfigError(f'expected samples x {len(self.joints)} positions, got shape '
                              f'{q.shape}')
        phi = np.cumsum(q * np.asarray(self.signs), axis=1)
        return self.offset_m + np.cos(phi) @ np.asarray(self.link_lengths_m)

    def evaluate_named(self, positions: Mapping[str, float]) -> float:
        """Return d (m) from a name -> angle (rad) mapping; KeyError names a missing joint."""
        return self.evaluate([positions[j] for j in self.joints])


__all__ = ['HADE_GAINS', 'HADE_JOINTS', 'DisplacementModel', 'PlanarLegModel']
