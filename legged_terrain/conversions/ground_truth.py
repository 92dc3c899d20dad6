"""TerrainGroundTruth messages from the HADE simulator's ground (evaluation only)."""

import math

from legged_terrain_msgs.msg import TerrainGroundTruth

from hade_impedance.simulator import Ground, LegConfig, theoretical_impedance
from legged_terrain.conversions.time import s_to_stamp


def hade_ground_to_msg(ground: Ground, leg: LegConfig, since_s: float) -> TerrainGroundTruth:
    """Return the ground truth of a simulated HADE ground (combined k, b; NaN if nonlinear)."""
    msg = TerrainGroundTruth()
    msg.header.stamp = s_to_stamp(max(since_s, 0.0))
    msg.label = ground.name
    k, b = theoretical_impedance(leg, ground)
    msg.stiffness_n_per_m = float(k)
    msg.damping_n_s_per_m = float(b)
    msg.compliance_m_per_n = math.nan
    msg.hunt_crossley_damping = (float(ground.damping * ground.stiffness)
                                 if ground.kind == 'hunt_crossley' else math.nan)
    msg.mu_kinetic = math.nan
    msg.mu_viscous = math.nan
    msg.mu_static = math.nan
    return msg


__all__ = ['hade_ground_to_msg']
