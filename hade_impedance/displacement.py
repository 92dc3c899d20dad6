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


__all__ = ['HADE_GAINS', 'HADE_JOINTS', 'DisplacementModel']
