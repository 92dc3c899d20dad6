"""Strict readers of the 2 kHz sensor inputs (WrenchStamped, JointState) from CDR bytes.

Building an rclpy message object costs more than the work a node does with a 2 kHz sample, so
the sensor subscriptions are raw and read the few fields they need from the bytes here. Every
output is published as a message object and serialized by rclpy.
Plain CDR (XCDR1) as rmw_fastrtps writes it: a 4-byte encapsulation header, 00 01 00 00
(little endian) or 00 00 00 00 (big endian), then the fields, each aligned to its own size
relative to the end of that header. Any other encapsulation (PL_CDR, XCDR2, ...) is refused.
"""

import operator
import struct

from legged_terrain.ros.time import checked_ns


def align(offset: int, size: int) -> int:
    """Return ``offset`` aligned to ``size`` relative to the CDR payload (after 4 bytes)."""
    rel = offset - 4
    return 4 + ((rel + size - 1) // size) * size


_HEADER = {'<': struct.Struct('<iII'), '>': struct.Struct('>iII')}
"""stamp.sec, stamp.nanosec and the frame_id length, in one read (called for every message)."""
ENCAPSULATIONS = {b'\x00\x01\x00\x00': '<', b'\x00\x00\x00\x00': '>'}
"""The encapsulation headers of plain CDR, little and big endian, and their byte orders."""


def byte_order(data: bytes) -> str:
    """Return the ``struct`` byte order ('<' or '>') of plain CDR ``data``.

    Raises:
        ValueError: 'unsupported CDR encapsulation ...' for any other encapsulation header
            (PL_CDR, XCDR2, ...), or fewer than 4 bytes.
    """
    order = ENCAPSULATIONS.get(bytes(data[:4]))
    if order is None:
        raise ValueError(f'unsupported CDR encapsulation {bytes(data[:4]).hex(" ")}: expected '
                         'plain CDR, 00 01 00 00 (little endian) or 00 00 00 00 (big endian)')
    return order


def header(data: bytes) -> tuple[str, int, int]:
    """Return (byte order, header stamp ns, offset after the std_msgs/Header) of ``data``.

    Raises:
        StampError: a stamp with ``nanosec`` >= 10^9 (drop reason 'invalid_stamp').
        ValueError: bytes that are not plain CDR starting with a std_msgs/Header.
    """
    order = ENCAPSULATIONS.get(bytes(data[:4]))
    if order is None:
        order = byte_order(data)  # raises the error that names the encapsulation
    if len(data) < 16:
        raise ValueError('truncated CDR header')
    sec, nanosec, length = _HEADER[order].unpack_from(data, 4)
    end = 16 + length
    if end > len(data):
        raise ValueError('truncated CDR header')
    return order, checked_ns(sec, nanosec, 'header.stamp'), end


def string(data: bytes, order: str, offset: int) -> tuple[str, int]:
    """Read a string at ``offset``; return it and the offset after it.

    Raises:
        ValueError: a truncated string or one without its terminating NUL.
        UnicodeDecodeError: bytes that are not UTF-8.
    """
    offset += -(offset - 4) % 4  # align to 4 after the encapsulation header
    if offset + 4 > len(data):
        raise ValueError('truncated CDR string')
    (length,) = struct.unpack_from(order + 'I', data, offset)
    offset += 4
    end = offset + length
    if length == 0 or end > len(data) or data[end - 1] != 0:
        raise ValueError('truncated CDR string')
    return data[offset:end - 1].decode('utf-8'), end


def doubles(data: bytes, order: str, offset: int) -> tuple[tuple[float, ...], int]:
    """Read a float64 sequence at ``offset``; return its values and the offset after it.

    A tuple of floats: the callers take a few values by index, which a tuple serves faster
    than a numpy array for the 2-12 values of a joint state.

    Raises:
        ValueError: a truncated sequence.
    """
    values, _, end = _doubles(data, order, offset)
    return values, end


def _doubles(data: bytes, order: str, offset: int) -> tuple[tuple[float, ...], int, int]:
    """Return the values of the float64 sequence at ``offset``, where they start and end."""
    offset += -(offset - 4) % 4
    if offset + 4 > len(data):
        raise ValueError('truncated CDR sequence')
    (count,) = struct.unpack_from(order + 'I', data, offset)
    offset += 4
    if not count:
        return (), offset, offset
    offset += -(offset - 4) % 8
    end = offset + 8 * count
    if end > len(data):
        raise ValueError('truncated CDR sequence')
    return struct.unpack_from(f'{order}{count}d', data, offset), offset, end


def _joint_state(data: bytes) -> tuple[str, int, list[str], list[tuple[tuple[float, ...], int,
                                                                          int]]]:
    """Return byte order, stamp ns, names and (values, start, end) of the three sequences."""
    order, stamp, offset = header(data)
    offset += -(offset - 4) % 4
    if offset + 4 > len(data):
        raise ValueError('truncated CDR sequence')
    (count,) = struct.unpack_from(order + 'I', data, offset)
    offset += 4
    names = []
    for _ in range(count):
        name, offset = string(data, order, offset)
        names.append(name)
    sequences = []
    for _ in range(3):  # position, velocity, effort
        sequence = _doubles(data, order, offset)
        offset = sequence[2]
        sequences.append(sequence)
    return order, stamp, names, sequences


def joint_state_from_cdr(data: bytes) -> tuple[int, list[str], tuple[float, ...],
                                                tuple[float, ...]]:
    """Return (stamp ns, names, positions rad, efforts A) of a serialized JointState.

    sensor_msgs/JointState: Header, string[] name, float64[] position, velocity, effort.
    The values are tuples of floats, one per name when the message is consistent (the caller
    checks the lengths: an empty effort is allowed by the JointState convention).

    Raises:
        ValueError: bytes that are not a well-formed plain-CDR JointState.
    """
    _, stamp, names, (position, _, effort) = _joint_state(data)
    return stamp, names, position[0], effort[0]


class JointStateReader:
    """Read serialized JointStates as :func:`joint_state_from_cdr` does, faster for a stream.

    A stream repeats one layout: the same joint names, frame id and sequence lengths. The
    reader remembers the layout of the last message it read in full; one ``struct`` call reads
    a message of the same length as that one's: its stamp, its float64 values, and the bytes
    between them, which must equal the remembered message's for the values to be taken (then
    the layout is the same). Any other message is read in full and its layout remembered. The
    same values either way.
    """

    def __init__(self) -> None:
        self._size = -1
        self._struct = struct.Struct('')
        self._fixed = operator.itemgetter(0, 0)
        """Picks the bytes between the values out of what ``_struct`` reads."""
        self._fixed_bytes: tuple[bytes, ...] = ()
        self._position = self._effort = slice(0)
        self._names: list[str] = []

    def read(self, data: bytes) -> tuple[int, list[str], tuple[float, ...], tuple[float, ...]]:
        """Return (stamp ns, names, positions rad, efforts A) of a serialized JointState.

        Raises:
            ValueError: bytes that are not a well-formed plain-CDR JointState.
        """
        if len(data) == self._size:
            fields = self._struct.unpack_from(data)
            if self._fixed(fields) == self._fixed_bytes:
                return (checked_ns(fields[1], fields[2], 'header.stamp'), list(self._names),
                        fields[self._position], fields[self._effort])
        order, stamp, names, sequences = _joint_state(data)
        self._remember(data, order, names, sequences)
        return stamp, names, sequences[0][0], sequences[2][0]

    def _remember(self, data: bytes, order: str, names: list[str],
                  sequences: list[tuple[tuple[float, ...], int, int]]) -> None:
        """Keep the layout of ``data``: the struct that reads it, where its values lie."""
        # Fields: encapsulation, sec, nanosec, then (bytes before, values) per sequence, rest.
        layout, fixed, index, offset = [order, '4siI'], [0], 3, 12
        spans = []
        for values, start, end in sequences:
            layout.append(f'{start - offset}s{len(values)}d')
            fixed.append(index)
            spans.append(slice(index + 1, index + 1 + len(values)))
            index += 1 + len(values)
            offset = end
        layout.append(f'{len(data) - offset}s')
        fixed.append(index)
        self._struct = struct.Struct(''.join(layout))
        self._fixed = operator.itemgetter(*fixed)
        self._fixed_bytes = self._fixed(self._struct.unpack_from(data))
        self._size = len(data)
        self._position, self._effort = spans[0], spans[2]
        self._names = list(names)


def _wrench_force(data: bytes) -> tuple[str, int, int]:
    """Return (byte order, stamp ns, offset of force.x) of a serialized WrenchStamped.

    geometry_msgs/WrenchStamped: Header, then force x y z and torque x y z (float64, 8-aligned).

    Raises:
        ValueError: bytes that are not a well-formed plain-CDR WrenchStamped.
    """
    order, stamp, offset = header(data)
    offset += -(offset - 4) % 8  # force.x, aligned to 8 after the encapsulation header
    if offset + 48 > len(data):
        raise ValueError('truncated CDR wrench')
    return order, stamp, offset


def foot_force_from_cdr(data: bytes) -> tuple[int, float]:
    """Return (stamp ns, force.z N) of a serialized WrenchStamped.

    Raises:
        ValueError: bytes that are not a well-formed plain-CDR WrenchStamped.
    """
    order, stamp, offset = _wrench_force(data)
    return stamp, _DOUBLE[order].unpack_from(data, offset + 16)[0]


def foot_wrench_from_cdr(data: bytes) -> tuple[int, float, float, float]:
    """Return (stamp ns, force.x, force.y, force.z) of a serialized WrenchStamped, in its unit.

    Raises:
        ValueError: bytes that are not a well-formed plain-CDR WrenchStamped.
    """
    order, stamp, offset = _wrench_force(data)
    fx, fy, fz = _FORCE[order].unpack_from(data, offset)
    return stamp, fx, fy, fz


_DOUBLE = {'<': struct.Struct('<d'), '>': struct.Struct('>d')}
_FORCE = {'<': struct.Struct('<3d'), '>': struct.Struct('>3d')}


__all__ = ['ENCAPSULATIONS', 'JointStateReader', 'align', 'byte_order', 'doubles',
           'foot_force_from_cdr', 'foot_wrench_from_cdr', 'header', 'joint_state_from_cdr',
           'string']
