"""ImpedanceEstimate messages <-> the identification core (hade_impedance.identification)."""

import math

from legged_terrain_msgs.msg import ImpedanceEstimate

from hade_impedance.identification import Estimate
from legged_terrain.conversions.time import s_to_stamp


def estimate_to_msg(estimate: Estimate) -> ImpedanceEstimate:
    """Return an ImpedanceEstimate (stamp: message time of the last sample used)."""
    msg = ImpedanceEstimate()
    msg.header.stamp = s_to_stamp(max(estimate.t_end, 0.0))
    msg.header.frame_id = f'{estimate.leg}_foot'
    msg.leg = estimate.leg
    msg.step_index = int(estimate.step)
    msg.status = int(estimate.status)
    msg.reason = estimate.reason
    msg.stiffness_n_per_m = float(estimate.stiffness)
    msg.damping_n_s_per_m = float(estimate.damping)
    msg.stiffness_std_n_per_m = float(estimate.stiffness_std)
    msg.damping_std_n_s_per_m = float(estimate.damping_std)
    err = estimate.normalized_error
    msg.normalized_error = float(err) if math.isfinite(err) else math.nan
    msg.converged = bool(estimate.converged)
    msg.convergence_time_s = float(estimate.convergence_time)
    msg.sample_count = int(estimate.n_samples)
    msg.touchdown_stamp = s_to_stamp(max(estimate.t_start, 0.0))
    msg.contact_duration_s = float(estimate.t_end - estimate.t_start)
    msg.model_form = estimate.model_form
    return msg


__all__ = ['estimate_to_msg']
