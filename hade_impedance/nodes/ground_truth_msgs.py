"""TerrainGroundTruth messages of the simulators' grounds (evaluation only)."""

import math

from legged_terrain_msgs.msg import TerrainGroundTruth

from frog_terrain.substrates import Substrate
from hade_impedance.simulator import Ground, LegConfig, theoretical_impedance
from legged_terrain.ros.time import ns_to_stamp, s_to_stamp


def hade_ground_to_msg(ground: Ground, leg: LegConfig, since_s: float,
                       impedance: tuple[float, float] | None = None) -> TerrainGroundTruth:
    """Return the ground truth of a simulated HADE ground (combined k, b; NaN if nonlinear).

    ``impedance`` (k N/m, b N*s/m) replaces the ideal chain's theory (a realistic world's
    small-signal impedance).
    """
    msg = TerrainGroundTruth()
    msg.header.stamp = s_to_stamp(max(since_s, 0.0))
    msg.label = ground.name
    k, b = impedance if impedance is not None else theoretical_impedance(leg, ground)
    msg.stiffness_n_per_m = float(k)
    msg.damping_n_s_per_m = float(b)
    msg.compliance_m_per_n = math.nan
    msg.hunt_crossley_damping = (float(ground.damping * ground.stiffness)
                                 if ground.kind == 'hunt_crossley' else math.nan)
    msg.mu_kinetic = math.nan
    msg.mu_viscous = math.nan
    msg.mu_static = math.nan
    return msg


def frog_substrate_to_msg(substrate: Substrate, stamp_ns: int) -> TerrainGroundTruth:
    """Return the ground truth of a FROG-I substrate (Tab. 1) in effect from ``stamp_ns``.

    The damping is NaN: Hunt-Crossley damping is nonlinear (FROG-I eq. 4).
    """
    msg = TerrainGroundTruth()
    msg.header.stamp = ns_to_stamp(stamp_ns)
    msg.label = substrate.name
    msg.stiffness_n_per_m = float(substrate.stiffness_n_per_m)
    msg.damping_n_s_per_m = math.nan
    msg.compliance_m_per_n = float(substrate.compliance_m_per_n)
    msg.hunt_crossley_damping = float(substrate.hunt_crossley_damping)
    msg.mu_kinetic = float(substrate.mu_kinetic)
    msg.mu_viscous = float(substrate.mu_viscous)
    msg.mu_static = float(substrate.mu_static)
    return msg


__all__ = ['frog_substrate_to_msg', 'hade_ground_to_msg']
