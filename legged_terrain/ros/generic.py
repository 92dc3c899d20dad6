"""Conversions that work for any message type: type names to classes, messages to flat rows."""

import array
from collections.abc import Iterator
import importlib
import math
from typing import Any

from legged_terrain.ros.time import stamp_to_ns


def message_class(msgtype: str) -> type:
    """Return the rclpy message class of a type name like ``geometry_msgs/msg/WrenchStamped``.

    Raises:
        ValueError: when the name is malformed or the package or message is not installed.
    """
    parts = msgtype.split('/')
    if len(parts) == 2:
        parts = [parts[0], 'msg', parts[1]]
    if len(parts) != 3 or not all(parts):
        raise ValueError(f'not a message type name: {msgtype!r} (expected pkg/msg/Name)')
    package, kind, name = parts
    try:
        module = importlib.import_module(f'{package}.{kind}')
        return getattr(module, name)
    except (ImportError, AttributeError) as error:
        raise ValueError(f'message type {msgtype!r} is not installed: {error}') from None


def _flatten(prefix: str, value: Any) -> Iterator[tuple[str, Any]]:
    if hasattr(value, 'get_fields_and_field_types'):
        if type(value).__name__ == 'Time' and hasattr(value, 'nanosec'):
            yield prefix, stamp_to_ns(value) / 1e9
            return
        for field in value.get_fields_and_field_types():
            yield from _flatten(f'{prefix}.{field}' if prefix else field, getattr(value, field))
    elif isinstance(value, (list, tuple, array.array)) or type(value).__name__ == 'ndarray':
        yield prefix, ';'.join(_scalar_text(item) for item in value)
    else:
        yield prefix, value


def _scalar_text(value: Any) -> str:
    if isinstance(value, float):
        return 'nan' if math.isnan(value) else repr(value)
    return str(value)


def flatten(message: Any) -> dict[str, Any]:
    """Return a message as one flat row: nested fields dotted, stamps in s, arrays ';'-joined."""
    return dict(_flatten('', message))


__all__ = ['flatten', 'message_class']
