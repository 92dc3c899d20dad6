"""The TerrainEstimate bytes the classifier writes itself are the message rclpy would send."""

import itertools
import math

from legged_terrain_msgs.msg import TerrainEstimate
import pytest
from rclpy.serialization import deserialize_message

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
