"""Type names resolve to message classes; messages flatten to rows for CSV."""

import pytest

from legged_terrain.ros.generic import flatten, message_class


def test_message_class_resolves_long_and_short_names():
    from geometry_msgs.msg import WrenchStamped

    assert message_class('geometry_msgs/msg/WrenchStamped') is WrenchStamped
    assert message_class('geometry_msgs/WrenchStamped') is WrenchStamped


@pytest.mark.parametrize('name', ['', 'WrenchStamped', 'geometry_msgs/msg/NoSuchType',
                                  'no_such_msgs/msg/X', 'a/b/c/d'])
def test_message_class_refuses_bad_names(name):
    with pytest.raises(ValueError):
        message_class(name)


def test_flatten_dots_nested_fields_and_joins_arrays():
    from legged_terrain_msgs.msg import StepFeatures

    message = StepFeatures(leg='rf', step_index=3, names=['a', 'b'], values=[1.5, float('nan')])
    message.header.stamp.sec = 2
    message.header.stamp.nanosec = 500_000_000
    row = flatten(message)
    assert row['header.stamp'] == 2.5
    assert row['leg'] == 'rf'
    assert row['step_index'] == 3
    assert row['names'] == 'a;b'
    assert row['values'] == '1.5;nan'
