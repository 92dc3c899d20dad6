"""Tests of the pure telemetry protocol: round trip and every kind of malformed frame."""

import struct
import zlib

import numpy as np
import pytest

from legged_terrain.sources import telemetry as tm
from legged_terrain.sources.emulator import pattern_samples


def _sample(layout):
    return next(iter(pattern_samples(layout, 0.01)))


@pytest.mark.parametrize('layout', [tm.HADE_LAYOUT, tm.FROG_LAYOUT])
def test_round_trip_is_exact_for_float32_values(layout):
    sample = _sample(layout)
    data = tm.encode_frame(layout.robot, 41, sample)
    assert len(data) == layout.frame_size
    frame = tm.decode_frame(data)
    tm.check_layout(frame, layout)
    assert frame.sequence == 41 and frame.robot == int(layout.robot)
    assert frame.sample.stamp_ns == sample.stamp_ns
    for name in ('position', 'velocity', 'command', 'current', 'force'):
        np.testing.assert_array_equal(getattr(frame.sample, name), getattr(sample, name))


def test_frame_sizes_are_documented():
    assert tm.HADE_LAYOUT.frame_size == 100
    assert tm.FROG_LAYOUT.frame_size == 200


def _refit_crc(data: bytes) -> bytes:
    body = data[:-4]
    return body + struct.pack('<I', zlib.crc32(body))


@pytest.mark.parametrize('kind', ['short', 'short_header', 'oversized', 'oversized_mtu',
                                  'wrong_version', 'bad_checksum', 'bad_magic'])
def test_malformed_frames_are_refused_with_a_reason(kind):
    good = tm.encode_frame(tm.RobotId.HADE, 1, _sample(tm.HADE_LAYOUT))
    bad = {
        'short': good[:-9],
        'short_header': good[:10],
        'oversized': _refit_crc(good[:-4] + b'\0' * 8 + good[-4:]),
        'oversized_mtu': b'\0' * (tm.MAX_DATAGRAM_BYTES + 1),
        'wrong_version': _refit_crc(good[:2] + bytes([9]) + good[3:]),
        'bad_checksum': good[:30] + bytes([good[30] ^ 0xFF]) + good[31:],
        'bad_magic': _refit_crc(b'XX' + good[2:]),
    }[kind]
    with pytest.raises(tm.TelemetryError) as info:
        tm.decode_frame(bad)
    expected = {'short_header': 'short', 'oversized_mtu': 'oversized'}.get(kind, kind)
    assert info.value.reason == expected
    assert str(info.value)


def test_wrong_robot_is_refused():
    frame = tm.decode_frame(tm.encode_frame(tm.RobotId.FROG, 1, _sample(tm.FROG_LAYOUT)))
    with pytest.raises(tm.TelemetryError) as info:
        tm.check_layout(frame, tm.HADE_LAYOUT)
    assert info.value.reason == 'wrong_robot'


def test_sequence_tracker_drops_duplicates_and_late_frames_and_wraps():
    tracker = tm.SequenceTracker(resync_after=3)
    assert tracker.accept(2**32 - 2) == 'ok'
    assert tracker.accept(2**32 - 2) == 'duplicate'
    assert tracker.accept(2**32 - 1) == 'ok'
    assert tracker.accept(1) == 'ok'  # wrapped, frame 0 lost
    assert tracker.lost == 1
    assert tracker.accept(0) == 'out_of_order'
    assert tracker.accept(2) == 'ok'


def test_sequence_tracker_resyncs_after_a_controller_restart():
    tracker = tm.SequenceTracker(resync_after=3)
    for seq in range(1000, 1010):
        assert tracker.accept(seq) == 'ok'
    assert [tracker.accept(s) for s in (0, 1, 2, 3)] == [
        'out_of_order', 'out_of_order', 'ok', 'ok']
    assert tracker.resyncs == 1


def test_layout_names_follow_the_contract():
    assert tm.HADE_LAYOUT.joints == ('hade_rail', 'hade_hip', 'hade_knee', 'hade_ankle')
    assert tm.FROG_LAYOUT.joints[:2] == ('rf_hip', 'rf_knee')
    assert tm.layout_for('frog').legs == ('rf', 'lf', 'rh', 'lh')
    with pytest.raises(ValueError, match='unknown robot'):
        tm.layout_for('spot')
