"""legged_terrain_msgs/StepFeatures <-> the feature extractor core (``frog_terrain.features``)."""

from dataclasses import dataclass
import struct

from legged_terrain_msgs.msg import StepFeatures
import numpy as np
import numpy.typing as npt

from frog_terrain.features import StepResult
from legged_terrain.conversions import cdr
from legged_terrain.conversions.time import NS_PER_S, ns_to_stamp, stamp_to_ns


@dataclass(frozen=True)
class StepFeatureVector:
    """A named feature vector as received on step_features.

    Attributes:
        stamp_ns: message time at which the window closed, ns.
        leg, step_index: the moving leg and its contact index.
        window_start_ns, window_end_ns: stamps of the window's first and last samples, ns.
        names: feature names; values: (len(names),) values.
        force_sample_count, joint_sample_count: samples in the window.
    """

    stamp_ns: int
    leg: str
    step_index: int
    window_start_ns: int
    window_end_ns: int
    names: tuple[str, ...]
    values: npt.NDArray[np.float64]
    force_sample_count: int
    joint_sample_count: int


def step_features_to_msg(result: StepResult, names: tuple[str, ...]) -> StepFeatures:
    """Return the StepFeatures message of a published window (``result.values`` not None)."""
    if result.values is None:
        raise ValueError(f'window of {result.leg} step {result.step_index} was dropped '
                         f'({result.drop_reason}); it has no features to publish')
    msg = StepFeatures()
    msg.header.stamp = ns_to_stamp(result.closed_ns)
    msg.header.frame_id = ''
    msg.leg = result.leg
    msg.step_index = int(result.step_index) & 0xFFFFFFFF
    msg.window_start = ns_to_stamp(result.start_ns)
    msg.window_end = ns_to_stamp(result.end_ns)
    msg.names = list(names)
    msg.values = [float(v) for v in result.values]
    msg.force_sample_count = int(result.sample_count)
    msg.joint_sample_count = int(result.sample_count)
    return msg


def step_features_from_msg(msg: StepFeatures) -> StepFeatureVector:
    """Return the core view of a StepFeatures message (values as float64, NaN kept)."""
    return StepFeatureVector(
        stamp_ns=stamp_to_ns(msg.header.stamp), leg=str(msg.leg), step_index=int(msg.step_index),
        window_start_ns=stamp_to_ns(msg.window_start), window_end_ns=stamp_to_ns(msg.window_end),
        names=tuple(str(n) for n in msg.names),
        values=np.asarray(msg.values, dtype=np.float64),
        force_sample_count=int(msg.force_sample_count),
        joint_sample_count=int(msg.joint_sample_count))


_NAMES_WRITTEN: dict[tuple[str, ...], bytes] = {}
"""The CDR of each names sequence written (one per extractor configuration)."""


def step_features_to_cdr(result: StepResult, names: tuple[str, ...]) -> bytes:
    """Return the CDR bytes of ``step_features_to_msg(result, names)`` (little endian).

    rclpy (and any CDR reader) decodes them into that message; they differ from rclpy's own
    serialization only in the padding bytes, which rclpy leaves uninitialised. The feature
    extractor publishes these bytes: building the message object (100 names, each checked by
    its setter) and serializing it was most of the work of the callback that closes a window.
    The names sequence is encoded once per run (``cdr.put_string_sequence``).
    """
    if result.values is None:
        raise ValueError(f'window of {result.leg} step {result.step_index} was dropped '
                         f'({result.drop_reason}); it has no features to publish')
    out = bytearray(cdr.LITTLE_ENDIAN_HEADER)
    cdr.put_stamped_header(out, result.closed_ns)
    cdr.put_string(out, result.leg)
    cdr.pad(out, 4)
    out += struct.pack('<I', int(result.step_index) & 0xFFFFFFFF)
    cdr.put_time(out, result.start_ns)
    cdr.put_time(out, result.end_ns)
    cdr.put_string_sequence(out, names, _NAMES_WRITTEN)
    cdr.put_doubles(out, result.values)
    cdr.pad(out, 4)
    count = int(result.sample_count)
    out += struct.pack('<II', count, count)
    return bytes(out)


_NAMES_SEEN: list[tuple[str, int, bytes, tuple[str, ...]]] = []
"""The names sequence last read from CDR: (byte order, its offset mod 8, its bytes, names)."""


def step_features_from_cdr(data: bytes) -> StepFeatureVector:
    """Return the core view of a serialized StepFeatures (a raw subscription).

    The same as ``step_features_from_msg(deserialize_message(data, StepFeatures))``. The names
    are the same in every message of a run, so when the bytes of the names sequence are those
    last read (one comparison) their decoding is skipped.

    Raises:
        ValueError: bytes that are not a well-formed StepFeatures.
    """
    try:
        order, stamp_ns, offset = cdr.header(data)
        leg, offset = cdr.string(data, order, offset)
        offset = cdr.align(offset, 4)
        step_index, start_s, start_ns, end_s, end_ns = struct.unpack_from(
            order + 'IiIiI', data, offset)
        names_at = offset + 20
        seen = _NAMES_SEEN[0] if _NAMES_SEEN else None
        if (seen is not None and seen[0] == order and seen[1] == names_at % 8
                and data.startswith(seen[2], names_at)):
            names, offset = seen[3], names_at + len(seen[2])
        else:
            (count,) = struct.unpack_from(order + 'I', data, names_at)
            offset = names_at + 4
            read = []
            for _ in range(count):
                name, offset = cdr.string(data, order, offset)
                read.append(name)
            names = tuple(read)
            _NAMES_SEEN[:] = [(order, names_at % 8, data[names_at:offset], names)]
        values, offset = cdr.doubles(data, order, offset)
        force_count, joint_count = struct.unpack_from(order + 'II', data, cdr.align(offset, 4))
    except (struct.error, UnicodeDecodeError) as error:
        raise ValueError(f'not a well-formed StepFeatures: {error}') from None
    return StepFeatureVector(
        stamp_ns=stamp_ns, leg=leg, step_index=step_index,
        window_start_ns=start_s * NS_PER_S + start_ns, window_end_ns=end_s * NS_PER_S + end_ns,
        names=names, values=values, force_sample_count=force_count,
        joint_sample_count=joint_count)


__all__ = ['StepFeatureVector', 'step_features_from_cdr', 'step_features_from_msg',
           'step_features_to_cdr', 'step_features_to_msg']
