"""The CDR bytes the nodes write themselves decode, with rclpy, into the message they replace.

Every string length shifts the alignment of the fields after it, so the cases cover lengths
0 to 5 (mod 4 and mod 8) before every aligned field, empty and full sequences, NaN and inf.
"""

import itertools
import math

from legged_terrain_msgs.msg import GaitParameters, TerrainEstimate
import numpy as np
import pytest
from rclpy.serialization import deserialize_message

from frog_terrain.gait import GaitMode, GaitOutput, GaitProfile
from legged_terrain.conversions.gait import gait_to_cdr, gait_to_msg
from legged_terrain.conversions.terrain import (
    TerrainClassification,
    terrain_from_msg,
    terrain_to_cdr,
    terrain_to_msg,
)


def _same(a: TerrainClassification, b: TerrainClassification) -> None:
    """Assert field equality, NaN equal to NaN."""
    for name in TerrainClassification.__dataclass_fields__:
        x, y = getattr(a, name), getattr(b, name)
        if isinstance(x, float) and math.isnan(x):
            assert isinstance(y, float) and math.isnan(y), name
        else:
            assert x == y, name


@pytest.mark.parametrize('label, leg, model_id', [
    ('', '', ''), ('ESBR', 'rf', 'f7958f87eecd'), ('unknown', 'lhx', 'a' * 64),
    ('PS1', 'abcde', 'x'), ('ab', 'r', 'abc')])
def test_terrain_cdr_writer_is_what_rclpy_reads(label, leg, model_id):
    # String lengths that shift every later field's alignment, empty and full sequences,
    # every status, NaN impedance, a stamp before the epoch (clamped as the message does).
    for names, status, stamp in itertools.product(
            ((), ('ESBR',), ('ESBR', 'PS1', 'PS2', 'PS3', 'PS4'), ('a', 'bb', 'ccc')),
            (TerrainEstimate.STATUS_OK, TerrainEstimate.STATUS_UNKNOWN,
             TerrainEstimate.STATUS_LOW_CONFIDENCE, TerrainEstimate.STATUS_STALE),
            (0, 1_700_000_000_123_456_789, -5)):
        scores = tuple(0.125 * (i + 1) for i in range(len(names)))
        for stiffness, damping in ((math.nan, math.nan), (2918.4, 12.5)):
            c = TerrainClassification(stamp, label, status, 0.625, names, scores, leg,
                                      2**32 + 7, stiffness, damping, model_id)
            got = deserialize_message(terrain_to_cdr(c), TerrainEstimate)
            _same(terrain_from_msg(got), terrain_from_msg(terrain_to_msg(c)))
            assert got.step_index == 7


def _same_message(got, expected) -> None:
    """Assert two rclpy messages equal field by field, NaN equal to NaN."""
    for name in expected.get_fields_and_field_types():
        a, b = getattr(got, name), getattr(expected, name)
        if hasattr(b, 'get_fields_and_field_types'):
            _same_message(a, b)
        elif isinstance(b, float):
            assert a == b or (math.isnan(a) and math.isnan(b)), name
        elif isinstance(b, (list, np.ndarray)) or type(b).__name__ == 'array':
            assert len(a) == len(b), name
            for x, y in zip(a, b, strict=True):
                assert x == y or (isinstance(y, float) and math.isnan(x) and math.isnan(y)), name
        else:
            assert a == b, name


STRINGS = ('', 'r', 'rf', 'lhx', 'abcd', 'abcde')


def test_gait_cdr_writer_is_what_rclpy_reads():
    profile = GaitProfile(0.21, 0.2618, 0.4887, 0.05, 0.06, 0.03)
    for reason, substrate, frame in itertools.product(STRINGS, STRINGS[:4], ('', 'base')):
        for legs in ((), ('hade',), ('rf', 'lf', 'rh', 'lh')):
            n = len(legs)
            output = GaitOutput(1234.5678901234, GaitMode(len(reason) % 2), reason, substrate,
                                0.375, profile, 1500.0, legs, np.linspace(900.0, 1200.0, n),
                                np.array([math.nan, math.inf, 2918.4, 100.0][:n]))
            got = deserialize_message(gait_to_cdr(output, frame), GaitParameters)
            _same_message(got, gait_to_msg(output, frame))


def test_a_stamp_before_zero_is_written_as_the_time_it_is():
    # A source with stamps before 1970 must not stop the node that writes its output's CDR.
    from builtin_interfaces.msg import Time
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Header

    from legged_terrain.conversions import cdr

    out = bytearray(cdr.LITTLE_ENDIAN_HEADER)
    cdr.put_stamped_header(out, -1, 'ab')
    got = deserialize_message(bytes(out), Header)
    assert (got.stamp.sec, got.stamp.nanosec, got.frame_id) == (-1, 999_999_999, 'ab')
    assert bytes(out) == serialize_message(Header(stamp=Time(sec=-1, nanosec=999_999_999),
                                                  frame_id='ab'))
