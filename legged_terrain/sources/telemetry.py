"""The UDP telemetry protocol of the robots' embedded controllers (pure: struct and numpy).

One datagram carries one control tick of one robot (docs/telemetry_protocol.md). All fields are
little-endian::

    offset size  field
    0      2     magic b'LT'
    2      1     protocol version (PROTOCOL_VERSION)
    3      1     robot id (RobotId: 1 = HADE leg, 2 = FROG-I)
    4      2     flags (bit 0: commanded positions valid; bit 1: values are float64)
    6      1     joint count J
    7      1     foot count F
    8      4     sequence number, uint32, +1 per frame, wraps
    12     8     controller timestamp, uint64 nanoseconds of the controller's clock
    20     4*J   joint positions, float32 (m for prismatic joints, rad for revolute ones)
    ..     4*J   joint velocities, float32 (m/s, rad/s)
    ..     4*J   commanded joint positions, float32 (NaN for a joint that is not commanded)
    ..     4*J   motor currents, float32, A
    ..     12*F  foot forces (x, y, z) in the foot frame, float32, N; z is the normal force,
                 positive pressing into the ground
    end-4  4     CRC-32 (zlib.crc32) of every byte before it

With flag bit 1 every value is a float64 (8 bytes) instead (lossless, for emulation and tests).
HADE (4 joints, 1 foot) frames are 100 bytes, FROG-I (8 joints, 4 feet) frames 200 bytes
(176 and 380 bytes with float64 values).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import IntEnum
import struct
import zlib

import numpy as np
import numpy.typing as npt

MAGIC = b'LT'
PROTOCOL_VERSION = 1
HEADER = struct.Struct('<2sBBHBBIQ')
HEADER_SIZE = HEADER.size
CRC = struct.Struct('<I')
CRC_SIZE = CRC.size
MAX_DATAGRAM_BYTES = 1472
"""Largest frame accepted: one Ethernet MTU of UDP payload, never fragmented."""
FLAG_COMMAND_VALID = 0x0001
FLAG_FLOAT64 = 0x0002
SEQUENCE_MODULO = 1 << 32

FloatArray = npt.NDArray[np.float64]


class TelemetryError(ValueError):
    """A datagram that is not a valid telemetry frame; ``reason`` names the drop counter."""

    def __init__(self, reason: str, message: str) -> None:
        super().__init__(message)
        self.reason = reason


class RobotId(IntEnum):
    """Robot identifiers carried in the frame header."""

    HADE = 1
    FROG = 2


@dataclass(frozen=True)
class RobotLayout:
    """Names, sizes and rate of one robot's telemetry (the source contract's naming)."""

    robot: RobotId
    name: str
    legs: tuple[str, ...]
    joints: tuple[str, ...]
    rate_hz: float
    commanded: tuple[str, ...] = ()
    """Joints with a commanded position (published on joint_commands); all when empty."""

    @property
    def commanded_joints(self) -> tuple[str, ...]:
        """Return the joints that appear in joint_commands."""
        return self.commanded or self.joints

    @property
    def commanded_index(self) -> tuple[int, ...]:
        """Return the indices of ``commanded_joints`` in ``joints``."""
        return tuple(self.joints.index(j) for j in self.commanded_joints)

    @property
    def joint_count(self) -> int:
        """Return the number of joints J."""
        return len(self.joints)

    @property
    def foot_count(self) -> int:
        """Return the number of feet F (one per leg)."""
        return len(self.legs)

    @property
    def frame_size(self) -> int:
        """Return the size of one encoded frame, bytes."""
        return frame_size(self.joint_count, self.foot_count)


# The controllers' wire formats: the robot id, joint order and rate are fixed by their firmware
# (docs/telemetry_protocol.md); each layout's name is the name of its robot description file.
HADE_LAYOUT = RobotLayout(RobotId.HADE, 'hade', ('hade',),
                          ('hade_rail', 'hade_hip', 'hade_knee', 'hade_ankle'), 2000.0,
                          ('hade_hip', 'hade_knee'))
FROG_LAYOUT = RobotLayout(
    RobotId.FROG, 'frog', ('rf', 'lf', 'rh', 'lh'),  # wire-format tag, as above
    tuple(f'{leg}_{joint}' for leg in ('rf', 'lf', 'rh', 'lh') for joint in ('hip', 'knee')),
    500.0)
LAYOUTS = {layout.name: layout for layout in (HADE_LAYOUT, FROG_LAYOUT)}
"""The telemetry layouts by robot (description) name."""


def layout_for(name: str) -> RobotLayout:
    """Return the layout of robot ``name`` (a key of :data:`LAYOUTS`); ValueError otherwise."""
    try:
        return LAYOUTS[name]
    except KeyError:
        raise ValueError(f'unknown robot {name!r}: expected one of {sorted(LAYOUTS)}') from None


def frame_size(joint_count: int, foot_count: int, float64: bool = False) -> int:
    """Return the encoded size of a frame with ``joint_count`` joints and ``foot_count`` feet."""
    return HEADER_SIZE + (8 if float64 else 4) * (4 * joint_count + 3 * foot_count) + CRC_SIZE


@dataclass(frozen=True)
class TelemetrySample:
    """One control tick as the controller sees it, before framing.

    Arrays: ``position``, ``velocity``, ``command``, ``current`` of shape (J,), ``force`` of
    shape (F, 3) in N (foot frame, z normal, positive pressing into the ground).
    ``stamp_ns`` is the controller's time of the tick, integer nanoseconds.
    """

    stamp_ns: int
    position: FloatArray
    velocity: FloatArray
    command: FloatArray
    current: FloatArray
    force: FloatArray
    command_valid: bool = True


@dataclass(frozen=True)
class TelemetryFrame:
    """A decoded frame: a sample plus its header fields."""

    robot: int
    sequence: int
    sample: TelemetrySample
    version: int = PROTOCOL_VERSION
    flags: int = field(default=FLAG_COMMAND_VALID)


def encode_frame(robot: int, sequence: int, sample: TelemetrySample,
                 float64: bool = False) -> bytes:
    """Encode one sample as a frame (values rounded to float32 unless ``float64``)."""
    dtype = '<f8' if float64 else '<f4'
    position = np.asarray(sample.position, dtype=dtype).ravel()
    joints = position.size
    force = np.asarray(sample.force, dtype=dtype).reshape(-1, 3)
    feet = force.shape[0]
    arrays = [position, np.asarray(sample.velocity, dtype=dtype).ravel(),
              np.asarray(sample.command, dtype=dtype).ravel(),
              np.asarray(sample.current, dtype=dtype).ravel()]
    if any(a.size != joints for a in arrays):
        raise ValueError('position, velocity, command and current must have the same length')
    if joints > 255 or feet > 255:
        raise ValueError(f'at most 255 joints and feet, got {joints} and {feet}')
    flags = (FLAG_COMMAND_VALID if sample.command_valid else 0) | (
        FLAG_FLOAT64 if float64 else 0)
    header = HEADER.pack(MAGIC, PROTOCOL_VERSION, int(robot), flags, joints, feet,
                         int(sequence) % SEQUENCE_MODULO, int(sample.stamp_ns))
    body = header + np.concatenate(arrays + [force.ravel()]).tobytes()
    return body + CRC.pack(zlib.crc32(body))


def decode_frame(data: bytes | bytearray | memoryview) -> TelemetryFrame:
    """Decode and check one datagram.

    Raises:
        TelemetryError: with ``reason`` one of 'short', 'oversized', 'bad_magic',
            'wrong_version', 'bad_checksum'.
    """
    size = len(data)
    if size > MAX_DATAGRAM_BYTES:
        raise TelemetryError('oversized', f'datagram of {size} bytes > {MAX_DATAGRAM_BYTES}')
    if size < HEADER_SIZE + CRC_SIZE:
        raise TelemetryError('short', f'datagram of {size} bytes is shorter than a header')
    magic, version, robot, flags, joints, feet, sequence, stamp_ns = HEADER.unpack_from(data)
    if magic != MAGIC:
        raise TelemetryError('bad_magic', f'bad magic {bytes(magic)!r}, expected {MAGIC!r}')
    if version != PROTOCOL_VERSION:
        raise TelemetryError('wrong_version',
                             f'protocol version {version}, expected {PROTOCOL_VERSION}')
    wide = bool(flags & FLAG_FLOAT64)
    expected = frame_size(joints, feet, wide)
    if size < expected:
        raise TelemetryError('short', f'frame of {size} bytes, header announces {expected}')
    if size > expected:
        raise TelemetryError('oversized', f'frame of {size} bytes, header announces {expected}')
    (crc,) = CRC.unpack_from(data, size - CRC_SIZE)
    if zlib.crc32(memoryview(data)[:size - CRC_SIZE]) != crc:
        raise TelemetryError('bad_checksum', 'CRC-32 mismatch')
    values = np.frombuffer(data, dtype='<f8' if wide else '<f4', count=4 * joints + 3 * feet,
                           offset=HEADER_SIZE).astype(np.float64)
    j = joints
    sample = TelemetrySample(
        stamp_ns=stamp_ns, position=values[:j], velocity=values[j:2 * j],
        command=values[2 * j:3 * j], current=values[3 * j:4 * j],
        force=values[4 * j:].reshape(feet, 3), command_valid=bool(flags & FLAG_COMMAND_VALID))
    return TelemetryFrame(robot=robot, sequence=sequence, sample=sample, version=version,
                          flags=flags)


def check_layout(frame: TelemetryFrame, layout: RobotLayout) -> None:
    """Raise TelemetryError('wrong_robot') when ``frame`` does not fit ``layout``."""
    sample = frame.sample
    if (frame.robot != int(layout.robot) or sample.position.size != layout.joint_count
            or sample.force.shape[0] != layout.foot_count):
        raise TelemetryError(
            'wrong_robot',
            f'frame of robot {frame.robot} with {sample.position.size} joints and '
            f'{sample.force.shape[0]} feet; expected {layout.name} (robot {int(layout.robot)}, '
            f'{layout.joint_count} joints, {layout.foot_count} feet)')


class SequenceTracker:
    """Accept frames in sequence order; drop duplicates and late (out-of-order) frames.

    Sequence numbers wrap at 2**32 and are compared by serial-number arithmetic. A frame whose
    sequence is up to 2**31 ahead is new (frames in between count as ``lost``); one behind the
    newest is out of order, unless ``resync_after`` such frames come in a row (a controller
    restarted), after which the tracker follows the new numbering.
    """

    def __init__(self, resync_after: int = 20) -> None:
        self.resync_after = resync_after
        self.last: int | None = None
        self.lost = 0
        self.resyncs = 0
        self._behind_in_row = 0

    def reset(self) -> None:
        """Forget the last sequence (after a silent link, any numbering is accepted)."""
        self.last = None
        self._behind_in_row = 0

    def accept(self, sequence: int) -> str:
        """Return 'ok', 'duplicate' or 'out_of_order' for ``sequence`` and update the state."""
        if self.last is None:
            self.last = sequence
            return 'ok'
        delta = (sequence - self.last) % SEQUENCE_MODULO
        if delta == 0:
            return 'duplicate'
        if delta < SEQUENCE_MODULO // 2:
            self.lost += delta - 1
            self.last = sequence
            self._behind_in_row = 0
            return 'ok'
        self._behind_in_row += 1
        if self._behind_in_row >= self.resync_after:
            self.resyncs += 1
            self.last = sequence
            self._behind_in_row = 0
            return 'ok'
        return 'out_of_order'


__all__ = [
    'CRC_SIZE', 'FLAG_COMMAND_VALID', 'FLAG_FLOAT64', 'FROG_LAYOUT', 'HADE_LAYOUT',
    'HEADER_SIZE', 'LAYOUTS',
    'MAGIC', 'MAX_DATAGRAM_BYTES', 'PROTOCOL_VERSION', 'RobotId', 'RobotLayout',
    'SequenceTracker', 'TelemetryError', 'TelemetryFrame', 'TelemetrySample', 'check_layout',
    'decode_frame', 'encode_frame', 'frame_size', 'layout_for',
]
