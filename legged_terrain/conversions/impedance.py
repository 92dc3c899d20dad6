"""ImpedanceEstimate messages <-> the identification core (hade_impedance.identification)."""

from __future__ import annotations

import functools
import math
import struct
from typing import TYPE_CHECKING

from legged_terrain_msgs.msg import ImpedanceEstimate
import numpy as np

from legged_terrain.conversions import cdr
from legged_terrain.conversions.time import NS_PER_S, s_to_ns, s_to_stamp

if TYPE_CHECKING:   # the nodes that only read estimates (the gait adapter) need no numba
    from hade_impedance.identification import Estimate, ProvisionalFields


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


@functools.lru_cache(maxsize=64)   # one per leg and outcome: never many
def _layout_offsets(frame_id: bytes, leg: bytes, reason: bytes,
                    form: bytes) -> tuple[struct.Struct, dict[str, int]]:
    """Return the struct of an ImpedanceEstimate's CDR bytes for these strings (UTF-8).

    With it the byte offsets of the fields that are not strings, by name (not to be changed:
    the result is cached).
    """
    fields = cdr.StructLayout()
    fields.field('iI', 8, 4, 'stamp')          # header.stamp
    fields.string(frame_id)
    fields.string(leg)
    fields.field('IB', 5, 4, 'step_status')    # step_index, status
    fields.string(reason)
    fields.field('5d', 40, 8, 'doubles')   # stiffness, damping, their stds, normalized error
    fields.field('B', 1, 1, 'converged')
    fields.field('d', 8, 8, 'convergence_time')    # convergence_time_s
    fields.field('I', 4, 4, 'sample_count')
    fields.field('iI', 8, 4, 'touchdown')      # touchdown_stamp
    fields.field('d', 8, 8, 'duration')        # contact_duration_s
    fields.string(form)
    return fields.struct(), fields.offsets


def _layout(frame_id: bytes, leg: bytes, reason: bytes, form: bytes) -> struct.Struct:
    """Return the struct of an ImpedanceEstimate's CDR bytes for these strings (UTF-8)."""
    return _layout_offsets(frame_id, leg, reason, form)[0]


def estimate_to_cdr(estimate: Estimate) -> bytes:
    """Return the CDR bytes of ``estimate_to_msg(estimate)`` (little endian).

    rclpy decodes them into that message (they differ from its own serialization only in the
    uninitialised padding). The impedance estimator publishes these bytes: building the message
    object and serializing it was most of its publishing callback, on every provisional
    estimate of a contact.

    Raises:
        struct.error: a step index or sample count outside uint32.
    """
    leg = estimate.leg
    frame_b, leg_b, reason_b, form_b = strings = (
        f'{leg}_foot'.encode(), leg.encode(), estimate.reason.encode(),
        estimate.model_form.encode())
    layout = _layout(*strings)
    err = float(estimate.normalized_error)
    return layout.pack(
        cdr.LITTLE_ENDIAN_HEADER, *divmod(s_to_ns(max(estimate.t_end, 0.0)), NS_PER_S),
        len(frame_b) + 1, frame_b, len(leg_b) + 1, leg_b,
        int(estimate.step), int(estimate.status), len(reason_b) + 1, reason_b,
        float(estimate.stiffness), float(estimate.damping), float(estimate.stiffness_std),
        float(estimate.damping_std), err if math.isfinite(err) else math.nan,
        1 if estimate.converged else 0, float(estimate.convergence_time),
        int(estimate.n_samples), *divmod(s_to_ns(max(estimate.t_start, 0.0)), NS_PER_S),
        float(estimate.t_end - estimate.t_start), len(form_b) + 1, form_b)


_SEC_LIMIT_NS = float(2**31 * NS_PER_S)
"""The first stamp whose seconds an int32 cannot hold, ns."""


class _Provisional:
    """One provisional estimate's fields, what ``estimate_to_cdr`` reads of an Estimate."""

    def __init__(self, fields: ProvisionalFields, i: int) -> None:
        self.leg, self.model_form, self.status, self.reason = (
            fields.leg, fields.model_form, 0, '')
        self.step, self.n_samples = int(fields.step[i]), int(fields.n_samples[i])
        self.t_start, self.t_end = float(fields.t_start[i]), float(fields.t_end[i])
        self.stiffness, self.damping = float(fields.stiffness[i]), float(fields.damping[i])
        self.stiffness_std = float(fields.stiffness_std[i])
        self.damping_std = float(fields.damping_std[i])
        self.normalized_error = float(fields.normalized_error[i])
        self.converged = bool(fields.converged[i])
        self.convergence_time = float(fields.convergence_time[i])


@functools.lru_cache(maxsize=64)   # one per leg: never many
def _provisional_template(leg: str, model_form: str) -> tuple[bytes, dict[str, int]]:
    """Return a provisional estimate's CDR bytes with zero numbers, and the field offsets.

    Every byte but the variable fields, which ``provisional_estimates_to_cdr`` writes over.
    """
    frame_b, leg_b, form_b = f'{leg}_foot'.encode(), leg.encode(), model_form.encode()
    layout, offsets = _layout_offsets(frame_b, leg_b, b'', form_b)
    template = layout.pack(cdr.LITTLE_ENDIAN_HEADER, 0, 0, len(frame_b) + 1, frame_b,
                           len(leg_b) + 1, leg_b, 0, 0, 1, b'', *([0.0] * 5), 0, 0.0, 0,
                           0, 0, 0.0, len(form_b) + 1, form_b)
    return template, offsets


def provisional_estimates_to_cdr(fields: ProvisionalFields) -> list[bytes]:
    """Return the CDR bytes of each provisional estimate of ``fields``, in order.

    The bytes ``estimate_to_cdr`` writes for each (status STATUS_IDENTIFYING, reason ''),
    written column-wise with numpy: the offline processor's batches, where a contact's 200 Hz
    provisional estimates are most of the estimator's output. Values ``estimate_to_cdr`` could
    not write the same way (a time not finite, a stamp or count outside its CDR type) go
    through it one by one, so that it raises what it raises.

    Raises:
        ValueError, struct.error: as ``estimate_to_cdr`` on the first estimate it refuses.
    """
    count = len(fields.t_end)
    if not count:
        return []
    t_end, t_start = fields.t_end, fields.t_start
    step, samples = fields.step, fields.n_samples
    end_ns = np.rint(np.maximum(t_end, 0.0) * NS_PER_S)   # round(): half to even
    start_ns = np.rint(np.maximum(t_start, 0.0) * NS_PER_S)
    with np.errstate(invalid='ignore'):
        plain = bool(np.isfinite(end_ns).all() and np.isfinite(start_ns).all()
                     and (end_ns < _SEC_LIMIT_NS).all() and (start_ns < _SEC_LIMIT_NS).all()
                     and (step > -1.0).all() and (step < 2.0**32).all()
                     and (samples > -1.0).all() and (samples < 2.0**32).all())
    if not plain:
        return [estimate_to_cdr(_Provisional(fields, i)) for i in range(count)]
    template, offsets = _provisional_template(fields.leg, fields.model_form)
    size = len(template)
    rows = np.frombuffer(template * count, dtype=np.uint8).reshape(count, size).copy()

    def column(name: str, dtype: str, width: int, at: int = 0) -> np.ndarray:
        offset = offsets[name] + at
        return rows[:, offset:offset + width].view(dtype)

    end_ns, start_ns = end_ns.astype(np.int64), start_ns.astype(np.int64)
    column('stamp', '<i4', 4)[:, 0] = end_ns // NS_PER_S
    column('stamp', '<u4', 4, 4)[:, 0] = end_ns % NS_PER_S
    column('step_status', '<u4', 4)[:, 0] = step.astype(np.int64)   # int() truncates too
    doubles = column('doubles', '<f8', 40)
    doubles[:, 0], doubles[:, 1] = fields.stiffness, fields.damping
    doubles[:, 2], doubles[:, 3] = fields.stiffness_std, fields.damping_std
    error = fields.normalized_error
    doubles[:, 4] = np.where(np.isfinite(error), error, math.nan)
    column('converged', 'u1', 1)[:, 0] = fields.converged
    column('convergence_time', '<f8', 8)[:, 0] = fields.convergence_time
    column('sample_count', '<u4', 4)[:, 0] = samples.astype(np.int64)
    column('touchdown', '<i4', 4)[:, 0] = start_ns // NS_PER_S
    column('touchdown', '<u4', 4, 4)[:, 0] = start_ns % NS_PER_S
    column('duration', '<f8', 8)[:, 0] = t_end - t_start
    data = rows.tobytes()
    return [data[k:k + size] for k in range(0, count * size, size)]


EstimateFields = tuple[int, str, str, int, int, str, float, float, float, float, float, bool,
                       float, int, int, float, str]
"""Every field of an ImpedanceEstimate, in message order, as :func:`estimate_from_cdr` reads it:
(header stamp ns, header frame_id, leg, step_index, status, reason, stiffness_n_per_m,
damping_n_s_per_m, stiffness_std_n_per_m, damping_std_n_s_per_m, normalized_error, converged,
convergence_time_s, sample_count, touchdown_stamp ns, contact_duration_s, model_form)."""

_STEP_STATUS_REASON = {o: struct.Struct(o + 'IB3xI') for o in '<>'}
"""step_index, status and the reason's length: status is followed by the 4-aligned length."""
_ESTIMATE_TAIL = {o: struct.Struct(o + '5dB7xdIiI4xd') for o in '<>'}
"""From the 8-aligned stiffness to contact_duration_s: the same layout whatever the strings
before it (the five doubles, converged, convergence_time_s, sample_count, touchdown_stamp,
contact_duration_s)."""
_TAIL_SIZE = _ESTIMATE_TAIL['<'].size
_PREFIX_SEEN: list[tuple[str, bytes, str, str, int]] = []
"""The frame_id and leg last read: (byte order, their bytes from the frame_id length on,
frame_id, leg, offset of step_index). A stream's are the same in every message."""


def estimate_from_cdr(data: bytes) -> EstimateFields:
    """Return every field of a serialized ImpedanceEstimate (see :data:`EstimateFields`).

    The same values as ``deserialize_message(data, ImpedanceEstimate)`` (stamps as integer
    ns), without building the message object: the gait adapter's raw subscription to the
    200 Hz estimates of a contact (about 1 us, a tenth of rclpy's). The frame_id and leg are
    the same in every message of a stream: when their bytes are those last read (one
    comparison), they are not decoded again. The fields are read with ``cdr``'s readers.

    Raises:
        ValueError: bytes that are not a well-formed ImpedanceEstimate (truncated, a string
            without its NUL or not UTF-8, a bool that is neither 0 nor 1: bytes no rclpy
            writer gives).
    """
    try:
        order, stamp_ns, header_end = cdr.header(data)
        seen = _PREFIX_SEEN[0] if _PREFIX_SEEN else None
        if seen is not None and seen[0] == order and data.startswith(seen[1], 12):
            frame_id, leg, offset = seen[2], seen[3], seen[4]
        else:
            frame_id, _ = cdr.string(data, order, 12)
            leg, prefix_end = cdr.string(data, order, header_end)
            offset = cdr.align(prefix_end, 4)
            _PREFIX_SEEN[:] = [(order, data[12:prefix_end], frame_id, leg, offset)]
        step_index, status, _ = _STEP_STATUS_REASON[order].unpack_from(data, offset)
        reason, offset = cdr.string(data, order, offset + 8)
        offset = cdr.align(offset, 8)
        (stiffness, damping, stiffness_std, damping_std, error, converged, convergence_s,
         sample_count, touchdown_sec, touchdown_nanosec,
         duration_s) = _ESTIMATE_TAIL[order].unpack_from(data, offset)
        model_form, _ = cdr.string(data, order, offset + _TAIL_SIZE)
    except (struct.error, UnicodeDecodeError) as error:
        raise ValueError(f'not a well-formed ImpedanceEstimate: {error}') from None
    if converged > 1:
        raise ValueError(f'not a well-formed ImpedanceEstimate: bool byte {converged}')
    return (stamp_ns, frame_id, leg, step_index, status, reason, stiffness,
            damping, stiffness_std, damping_std, error, converged == 1, convergence_s,
            sample_count, touchdown_sec * NS_PER_S + touchdown_nanosec, duration_s, model_form)


_STAMP = {o: struct.Struct(o + 'iI') for o in '<>'}


class SameLayout:
    """Read the stamp and status of serialized ImpedanceEstimates laid out as one read before.

    Built from ``data``, a well-formed ImpedanceEstimate (:func:`estimate_from_cdr` reads it).
    ``read(other)`` returns (header stamp ns, status) when ``other`` has the same length and
    the same bytes as ``data`` everywhere but in the numeric fields (the stamps, step index,
    status, the doubles, the sample count) and its converged byte is 0 or 1: then
    :func:`estimate_from_cdr` would read ``other`` without error, with the strings (frame_id,
    leg, reason, model_form) of ``data`` and these values. Else None, and ``other`` needs
    :func:`estimate_from_cdr`. For the gait adapter's offline runs of the estimates of a
    contact (one stream's provisional estimates all have one layout): a few byte comparisons
    instead of a parse. ``fields`` are those of ``data``.
    """

    def __init__(self, data: bytes) -> None:
        self.fields = fields = estimate_from_cdr(data)
        # Where the writer puts each field for these strings (the same in either byte order).
        _, at = _layout_offsets(*(fields[i].encode() for i in (1, 2, 5, 16)))
        self._order = cdr.header(data)[0]
        self._length = len(data)
        self._status = at['step_status'] + 4
        self._converged = at['converged']
        # Every byte but the numeric fields': the encapsulation, the strings and the padding.
        self._same = [(start, data[start:end]) for start, end in (
            (0, 4), (12, at['step_status']), (at['step_status'] + 5, at['doubles']),
            (at['converged'] + 1, at['convergence_time']),
            (at['touchdown'] + 8, at['duration']), (at['duration'] + 8, len(data)))]

    def read(self, other: bytes) -> tuple[int, int] | None:
        """Return (header stamp ns, status) of ``other``, or None (see the class)."""
        if len(other) != self._length or other[self._converged] > 1:
            return None
        for at, part in self._same:
            if not other.startswith(part, at):
                return None
        sec, nanosec = _STAMP[self._order].unpack_from(other, 4)
        return sec * NS_PER_S + nanosec, other[self._status]


__all__ = ['EstimateFields', 'SameLayout', 'estimate_from_cdr', 'estimate_to_cdr',
           'estimate_to_msg', 'provisional_estimates_to_cdr']
