"""ImpedanceEstimate messages <-> the identification core (hade_impedance.identification)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from legged_terrain_msgs.msg import ImpedanceEstimate

from legged_terrain.ros.time import s_to_stamp, stamp_to_ns

if TYPE_CHECKING:   # the nodes that only read estimates (the gait adapter) need not import it
    from hade_impedance.identification import Estimate


def estimate_to_msg(estimate: Estimate) -> ImpedanceEstimate:
    """Return an ImpedanceEstimate (stamp: message time of the last sample used).

    Raises:
        ValueError: a time that is NaN.
    """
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


EstimateFields = tuple[int, str, str, int, int, str, float, float, float, float, float, bool,
                       float, int, int, float, str]
"""Every field of an ImpedanceEstimate, in message order, as :func:`estimate_from_msg` reads it:
(header stamp ns, header frame_id, leg, step_index, status, reason, stiffness_n_per_m,
damping_n_s_per_m, stiffness_std_n_per_m, damping_std_n_s_per_m, normalized_error, converged,
convergence_time_s, sample_count, touchdown_stamp ns, contact_duration_s, model_form)."""


def estimate_from_msg(msg: ImpedanceEstimate) -> EstimateFields:
    """Return every field of an ImpedanceEstimate message (see :data:`EstimateFields`)."""
    return (stamp_to_ns(msg.header.stamp), msg.header.frame_id, msg.leg, msg.step_index,
            msg.status, msg.reason, msg.stiffness_n_per_m, msg.damping_n_s_per_m,
            msg.stiffness_std_n_per_m, msg.damping_std_n_s_per_m, msg.normalized_error,
            msg.converged, msg.convergence_time_s, msg.sample_count,
            stamp_to_ns(msg.touchdown_stamp), msg.contact_duration_s, msg.model_form)


__all__ = ['EstimateFields', 'estimate_from_msg', 'estimate_to_msg']
