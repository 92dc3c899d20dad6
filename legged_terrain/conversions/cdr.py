"""Reading and writing messages as CDR bytes, without rclpy message objects.

rclpy spends much of a fast stream's CPU, and of an event's latency, building Python message
objects; the nodes that subscribe raw read the few fields they need from the bytes instead, and
the nodes whose callback latency matters write their output's bytes themselves.
Plain CDR (XCDR1) as rmw_fastrtps writes it: a 4-byte encapsulation header, 00 01 00 00
(little endian) or 00 00 00 00 (big endian), then the fields, each aligned to its own size
relative to the end of that header. Any other encapsulation (PL_CDR, XCDR2, ...) is refused.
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
        ValueError: bytes that are not plain CDR starting with a std_msgs/Header.
    """
    order = byte_order(data)
    if len(data) < 16:
        raise ValueError('truncated CDR header')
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
    if offset + 4 > len(data):
        raise ValueError('truncated CDR string')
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
    if offset + 4 > len(data):
        raise ValueError('truncated CDR sequence')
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


# -- Writing: append fields to a bytearray that starts with the 4-byte encapsulation header.


LITTLE_ENDIAN_HEADER = b'\x00\x01\x00\x00'
"""The encapsulation header of little-endian CDR, what every writer here starts with."""


def pad(out: bytearray, size: int) -> None:
    """Append the zero bytes that align ``out``'s end to ``size`` (relative to the payload)."""
    out += bytes(align(len(out), size) - len(out))


def put_string(out: bytearray, text: str) -> None:
    """Append a string: aligned length (with its NUL), UTF-8 bytes, NUL."""
    encoded = text.encode('utf-8')
    pad(out, 4)
    out += _COUNT.pack(len(encoded) + 1)
    out += encoded
    out += b'\0'


def put_stamped_header(out: bytearray, stamp_ns: int, frame_id: str = '') -> None:
    """Append a std_msgs/Header of message time ``stamp_ns`` (ns) to a new message.

    A stamp before 0 is written as the Time it is (negative sec, nanosec in [0, 1e9)), so a
    node fed such stamps keeps running; the writers whose message conversion clamps the stamp
    at 0 clamp it before calling this.
    """
    put_time(out, stamp_ns)
    put_string(out, frame_id)


def put_time(out: bytearray, stamp_ns: int) -> None:
    """Append a builtin_interfaces/Time of ``stamp_ns`` (ns): aligned sec, then nanosec."""
    pad(out, 4)
    out += _STAMP.pack(*divmod(int(stamp_ns), NS_PER_S))


def put_string_sequence(out: bytearray, texts: tuple[str, ...],
                        cache: dict[tuple[str, ...], bytes] | None = None) -> None:
    """Append a string sequence: aligned count, then the strings.

    The sequence starts 4-aligned and its strings need no more, so its bytes do not depend on
    where it lands: with ``cache`` (one dict per kind of sequence, e.g. a model's class names)
    a sequence is encoded once and its bytes are copied after that.
    """
    pad(out, 4)
    block = cache.get(texts) if cache is not None else None
    if block is None:
        encoded = bytearray(LITTLE_ENDIAN_HEADER)  # so that alignment is relative to a payload
        encoded += _COUNT.pack(len(texts))
        for text in texts:
            put_string(encoded, text)
        block = bytes(encoded[4:])
        if cache is not None:
            if len(cache) >= _CACHED_SEQUENCES:  # one per configuration: never many
                cache.clear()
            cache[texts] = block
    out += block


_CACHED_SEQUENCES = 16


def put_doubles(out: bytearray, values: npt.ArrayLike) -> None:
    """Append a float64 sequence: aligned count, then the values aligned to 8 (when any)."""
    array = np.asarray(values, dtype='<f8')
    pad(out, 4)
    out += _COUNT.pack(len(array))
    if len(array):
        pad(out, 8)
        out += array.tobytes()


_COUNT = struct.Struct('<I')
_STAMP = struct.Struct('<iI')


class StructLayout:
    """The ``struct`` format of a little-endian CDR message whose strings are known.

    For the writers that pack a whole message in one call: a message type's field sequence is
    fixed, and only its strings' lengths move the alignment of the fields after them, so one
    ``struct.Struct`` per set of strings (cached by the writer) packs any message with those
    strings. Starts after the 4-byte encapsulation header (a ``4s`` field). ``offsets`` maps
    the names given to ``field`` to their byte offsets.
    """

    def __init__(self) -> None:
        self._format = ['<4s']
        self.size = 4
        self.offsets: dict[str, int] = {}

    def field(self, code: str, size: int, align_to: int, name: str = '') -> None:
        """Append ``size`` bytes of struct ``code``, aligned to ``align_to``."""
        padded = align(self.size, align_to)
        if padded > self.size:
            self._format.append(f'{padded - self.size}x')
        self._format.append(code)
        if name:
            self.offsets[name] = padded
        self.size = padded + size

    def string(self, text: bytes) -> None:
        """Append a string of these UTF-8 bytes: its length (with the NUL), bytes and NUL."""
        self.field('I', 4, 4)
        self.field(f'{len(text) + 1}s', len(text) + 1, 1)   # 's' pads the NUL

    def struct(self) -> struct.Struct:
        """Return the ``struct.Struct`` of the fields so far."""
        return struct.Struct(''.join(self._format))


# -- Whole sensor messages of the source contract.


def joint_state_from_cdr(data: bytes) -> tuple[int, list[str], npt.NDArray[np.float64],
                                                npt.NDArray[np.float64]]:
    """Return (stamp ns, names, positions rad, efforts A) of a serialized JointState.

    sensor_msgs/JointState: Header, string[] name, float64[] position, velocity, effort.

    Raises:
        ValueError: bytes that are not a well-formed plain-CDR JointState.
    """
    order, stamp, offset = header(data)
    offset = align(offset, 4)
    if offset + 4 > len(data):
        raise ValueError('truncated CDR sequence')
    (count,) = struct.unpack_from(order + 'I', data, offset)
    offset += 4
    names = []
    for _ in range(count):
        name, offset = string(data, order, offset)
        names.append(name)
    position, offset = doubles(data, order, offset)
    _, offset = doubles(data, order, offset)  # velocity
    effort, offset = doubles(data, order, offset)
    return stamp, names, position, effort


def foot_force_from_cdr(data: bytes) -> tuple[int, float]:
    """Return (stamp ns, force.z N) of a serialized WrenchStamped.

    geometry_msgs/WrenchStamped: Header, then force x y z and torque x y z (float64, 8-aligned).

    Raises:
        ValueError: bytes that are not a well-formed plain-CDR WrenchStamped.
    """
    order, stamp, offset = header(data)
    offset = align(offset, 8)
    if offset + 48 > len(data):
        raise ValueError('truncated CDR wrench')
    (fz,) = _DOUBLE[order].unpack_from(data, offset + 16)
    return stamp, fz


_DOUBLE = {'<': struct.Struct('<d'), '>': struct.Struct('>d')}


__all__ = ['ENCAPSULATIONS', 'LITTLE_ENDIAN_HEADER', 'StructLayout', 'align', 'byte_order',
           'doubles', 'foot_force_from_cdr',
           'header', 'joint_state_from_cdr', 'pad', 'put_doubles', 'put_stamped_header',
           'put_string', 'put_string_sequence', 'put_time', 'string']
