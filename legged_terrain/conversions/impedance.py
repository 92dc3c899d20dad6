"""ImpedanceEstimate messages <-> the identification core (hade_impedance.identification)."""

import math
import struct

from legged_terrain_msgs.msg import ImpedanceEstimate

from hade_impedance.identification import Estimate
from legged_terrain.conversions import cdr
from legged_terrain.conversions.time import s_to_ns, s_to_stamp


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


_STEP_STATUS = struct.Struct('<IB')
_FIVE_DOUBLES = struct.Struct('<5d')
_DOUBLE = struct.Struct('<d')
_COUNT = struct.Struct('<I')


def estimate_to_cdr(estimate: Estimate) -> bytes:
    """Return the CDR bytes of ``estimate_to_msg(estimate)`` (little endian).

    rclpy decodes them into that message (they differ from its own serialization only in the
    uninitialised padding). The impedance estimator publishes these bytes: building the message
    object and serializing it was most of its publishing callback, on every provisional
    estimate of a contact.

    Raises:
        struct.error: a step index or sample count outside uint32.
    """
    out = bytearray(cdr.LITTLE_ENDIAN_HEADER)
    cdr.put_stamped_header(out, s_to_ns(max(estimate.t_end, 0.0)), f'{estimate.leg}_foot')
    cdr.put_string(out, estimate.leg)
    cdr.pad(out, 4)
    out += _STEP_STATUS.pack(int(estimate.step), int(estimate.status))
    cdr.put_string(out, estimate.reason)
    cdr.pad(out, 8)
    err = float(estimate.normalized_error)
    out += _FIVE_DOUBLES.pack(float(estimate.stiffness), float(estimate.damping),
                              float(estimate.stiffness_std), float(estimate.damping_std),
                              err if math.isfinite(err) else math.nan)
    out.append(1 if estimate.converged else 0)
    cdr.pad(out, 8)
    out += _DOUBLE.pack(float(estimate.convergence_time))
    out += _COUNT.pack(int(estimate.n_samples))
    cdr.put_time(out, s_to_ns(max(estimate.t_start, 0.0)))
    cdr.pad(out, 8)
    out += _DOUBLE.pack(float(estimate.t_end - estimate.t_start))
    cdr.put_string(out, estimate.model_form)
    return bytes(out)


__all__ = ['estimate_to_cdr', 'estimate_to_msg']
