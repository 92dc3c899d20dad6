"""legged_terrain_msgs/TerrainEstimate <-> the classifier's core (``frog_terrain.knn``)."""

from collections.abc import Sequence
from dataclasses import dataclass
import math
import struct

from legged_terrain_msgs.msg import TerrainEstimate

from legged_terrain.conversions import cdr
from legged_terrain.conversions.time import ns_to_stamp, stamp_to_ns


@dataclass(frozen=True)
class TerrainClassification:
    """What the substrate classifier says about the ground, before it becomes a message.

    Attributes:
        stamp_ns: message time of the evidence (end of the classified window), ns.
        label: class name or 'unknown'.
        status: one of TerrainEstimate.STATUS_* (OK, UNKNOWN, LOW_CONFIDENCE, STALE).
        confidence: share of the rank-weighted votes won by label, [0, 1]; 0 when unknown.
        class_names, class_scores: every class and its vote share.
        leg, step_index: the step that produced it.
        stiffness_n_per_m, damping_n_s_per_m: latest combined impedance (NaN when unknown).
        model_id: the model file's content hash.
    """

    stamp_ns: int
    label: str
    status: int
    confidence: float
    class_names: tuple[str, ...]
    class_scores: tuple[float, ...]
    leg: str = ''
    step_index: int = 0
    stiffness_n_per_m: float = math.nan
    damping_n_s_per_m: float = math.nan
    model_id: str = ''


def unknown_classification(stamp_ns: int, class_names: Sequence[str], model_id: str = '',
                           leg: str = '', step_index: int = 0) -> TerrainClassification:
    """Return the 'unknown' estimate (no evidence, or input that could not be classified)."""
    return TerrainClassification(stamp_ns, TerrainEstimate.LABEL_UNKNOWN,
                                 TerrainEstimate.STATUS_UNKNOWN, 0.0, tuple(class_names),
                                 tuple(0.0 for _ in class_names), leg, step_index,
                                 model_id=model_id)


def terrain_to_msg(c: TerrainClassification) -> TerrainEstimate:
    """Return the TerrainEstimate message of a classification."""
    msg = TerrainEstimate()
    msg.header.stamp = ns_to_stamp(max(int(c.stamp_ns), 0))
    msg.header.frame_id = ''
    msg.label = c.label
    msg.status = int(c.status)
    msg.confidence = float(c.confidence)
    msg.class_names = list(c.class_names)
    msg.class_scores = [float(s) for s in c.class_scores]
    msg.leg = c.leg
    msg.step_index = int(c.step_index) & 0xFFFFFFFF
    msg.stiffness_n_per_m = float(c.stiffness_n_per_m)
    msg.damping_n_s_per_m = float(c.damping_n_s_per_m)
    msg.model_id = c.model_id
    return msg


_CLASS_NAMES_WRITTEN: dict[tuple[str, ...], bytes] = {}
"""The CDR of each class-name sequence written (one per model)."""
_DOUBLE = struct.Struct('<d')
_UINT32 = struct.Struct('<I')


def terrain_to_cdr(c: TerrainClassification) -> bytes:
    """Return the CDR bytes of ``terrain_to_msg(c)`` (little endian).

    rclpy decodes them into that message (they differ from its own serialization only in the
    uninitialised padding). The classifier publishes these bytes: building the message object
    and serializing it was a fifth of the callback that ends each step's hop to the planner.
    """
    out = bytearray(cdr.LITTLE_ENDIAN_HEADER)
    cdr.put_stamped_header(out, max(int(c.stamp_ns), 0))
    cdr.put_string(out, c.label)
    out.append(int(c.status))
    cdr.pad(out, 8)
    out += _DOUBLE.pack(float(c.confidence))
    cdr.put_string_sequence(out, tuple(c.class_names), _CLASS_NAMES_WRITTEN)
    cdr.put_doubles(out, [float(s) for s in c.class_scores])
    cdr.put_string(out, c.leg)
    cdr.pad(out, 4)
    out += _UINT32.pack(int(c.step_index) & 0xFFFFFFFF)
    cdr.pad(out, 8)
    out += _DOUBLE.pack(float(c.stiffness_n_per_m))
    out += _DOUBLE.pack(float(c.damping_n_s_per_m))
    cdr.put_string(out, c.model_id)
    return bytes(out)


def terrain_from_msg(msg: TerrainEstimate) -> TerrainClassification:
    """Return the core view of a TerrainEstimate message."""
    return TerrainClassification(
        stamp_to_ns(msg.header.stamp), str(msg.label), int(msg.status), float(msg.confidence),
        tuple(str(n) for n in msg.class_names), tuple(float(s) for s in msg.class_scores),
        str(msg.leg), int(msg.step_index), float(msg.stiffness_n_per_m),
        float(msg.damping_n_s_per_m), str(msg.model_id))


_STATUS = struct.Struct('B')
_CONFIDENCE = {o: struct.Struct(o + 'd') for o in '<>'}
_COUNT = {o: struct.Struct(o + 'I') for o in '<>'}
_IMPEDANCE = {o: struct.Struct(o + 'dd') for o in '<>'}
_NAMES_READ: list[tuple[str, bytes, tuple[str, ...]]] = []
"""The class-name sequence last read: (byte order, its bytes, names)."""


def terrain_from_cdr(data: bytes) -> TerrainClassification:
    """Return the core view of a serialized TerrainEstimate (a raw subscription).

    The same as ``terrain_from_msg(deserialize_message(data, TerrainEstimate))``, without the
    message object. The class names are those of the classifier's model in every message:
    when their bytes are those last read (one comparison) they are not decoded again.

    Raises:
        ValueError: bytes that are not a well-formed TerrainEstimate (truncated, a string
            without its NUL or not UTF-8).
    """
    try:
        order, stamp_ns, offset = cdr.header(data)
        if offset - 16 < 1 or data[offset - 1] != 0:
            raise ValueError('truncated CDR string')
        data[16:offset - 1].decode('utf-8')  # the frame_id, not kept: only checked
        label, offset = cdr.string(data, order, offset)
        (status,) = _STATUS.unpack_from(data, offset)
        offset = cdr.align(offset + 1, 8)
        (confidence,) = _CONFIDENCE[order].unpack_from(data, offset)
        names_at = offset + 8
        seen = _NAMES_READ[0] if _NAMES_READ else None
        if seen is not None and seen[0] == order and data.startswith(seen[1], names_at):
            names, offset = seen[2], names_at + len(seen[1])
        else:
            (count,) = _COUNT[order].unpack_from(data, names_at)
            offset = names_at + 4
            read = []
            for _ in range(count):
                name, offset = cdr.string(data, order, offset)
                read.append(name)
            names = tuple(read)
            _NAMES_READ[:] = [(order, data[names_at:offset], names)]
        offset = cdr.align(offset, 4)
        (count,) = _COUNT[order].unpack_from(data, offset)
        offset = cdr.align(offset + 4, 8) if count else offset + 4
        if offset + 8 * count > len(data):
            raise ValueError('truncated CDR sequence')
        scores = struct.unpack_from(f'{order}{count}d', data, offset)  # Python floats
        offset += 8 * count
        leg, offset = cdr.string(data, order, offset)
        offset = cdr.align(offset, 4)
        (step_index,) = _COUNT[order].unpack_from(data, offset)
        offset = cdr.align(offset + 4, 8)
        stiffness, damping = _IMPEDANCE[order].unpack_from(data, offset)
        model_id, _ = cdr.string(data, order, offset + 16)
    except (struct.error, UnicodeDecodeError) as error:
        raise ValueError(f'not a well-formed TerrainEstimate: {error}') from None
    return TerrainClassification(stamp_ns, label, status, confidence, names, scores, leg,
                                 step_index, stiffness, damping, model_id)


__all__ = ['TerrainClassification', 'terrain_from_cdr', 'terrain_from_msg', 'terrain_to_cdr',
           'terrain_to_msg', 'unknown_classification']
