"""Reading fields straight from the CDR bytes of a raw subscription (no message objects).

rclpy spends much of a fast stream's CPU, and of an event's latency, building Python message
objects; the nodes that subscribe raw read the few fields they need from the bytes instead.
XCDR1 as rmw_fastrtps writes it: a 4-byte encapsulation header (byte 1 bit 0: little endian),
then the fields, each aligned to its own size relative to the end of that header.
"""

import struct

import numpy as np
import numpy.typing as npt

from legged_terrain.conversions.time import NS_PER_S


def align(offset: int, size: int) -> int:
    """Return ``offset`` aligned to ``size`` relative to the CDR payload (after 4 bytes)."""
    rel = offset - 4
    return 4 + ((rel + size - 1) // size) * size


_HEADER = {'<': struct.Struct('<iII'), '>': struct.Struct('>iII')}
"""stamp.sec, stamp.nanosec and the frame_id length, in one read (called for every message)."""


def header(data: bytes) -> tuple[str, int, int]:
    """Return (byte order, header stamp ns, offset after the std_msgs/Header) of ``data``.

    Raises:
        ValueError: bytes that do not start with a CDR-encoded Header.
    """
    if len(data) < 16 or data[0] != 0:
        raise ValueError('not a CDR message with a header')
    order = '<' if data[1] & 1 else '>'
    sec, nanosec, length = _HEADER[order].unpack_from(data, 4)
    end = 16 + length
    if end > len(data):
        raise ValueError('truncated CDR header')
    return order, sec * NS_PER_S + nanosec, end


def string(data: bytes, order: str, offset: int) -> tuple[str, int]:
    """Read a string at ``offset``; return it and the offset after it.

    Raises:
        ValueError: a truncated string or one without its terminating NUL.
        UnicodeDecodeError: bytes that are not UTF-8.
    """
    offset = align(offset, 4)
    (length,) = struct.unpack_from(order + 'I', data, offset)
    offset += 4
    if length == 0 or offset + length > len(data) or data[offset + length - 1] != 0:
        raise ValueError('truncated CDR string')
    return data[offset:offset + length - 1].decode('utf-8'), offset + length


def doubles(data: bytes, order: str, offset: int) -> tuple[npt.NDArray[np.float64], int]:
    """Read a float64 sequence at ``offset``; return it (a native copy) and the offset after it.

    Raises:
        ValueError: a truncated sequence.
    """
    offset = align(offset, 4)
    (count,) = struct.unpack_from(order + 'I', data, offset)
    offset += 4
    if count:
        offset = align(offset, 8)
    end = offset + 8 * count
    if end > len(data):
        raise ValueError('truncated CDR sequence')
    values = np.frombuffer(data, dtype=np.dtype(np.float64).newbyteorder(order), count=count,
                           offset=offset)
    return values.astype(np.float64), end


__all__ = ['align', 'doubles', 'header', 'string']
