"""Deterministic, fully filled instances of every legged_terrain_msgs message."""

import importlib

import legged_terrain_msgs.msg as msgs

MESSAGE_TYPES = ('ContactState', 'ImpedanceEstimate', 'StepFeatures', 'TerrainEstimate',
                 'GaitParameters', 'TerrainGroundTruth')


def _value(type_name: str, index: int):
    """Return a non-default value of the given rosidl field type."""
    if type_name.startswith('sequence<'):
        inner = type_name[len('sequence<'):-1]
        return [_value(inner, index + offset) for offset in range(3)]
    if type_name in ('double', 'float'):
        return 0.5 + index * 1.25
    if type_name == 'boolean':
        return True
    if type_name.startswith(('uint', 'int')) or type_name in ('octet', 'char'):
        return (index % 4) + 1
    if type_name == 'string':
        return f'value_{index}'
    package, _, name = type_name.partition('/')
    return sample(getattr(importlib.import_module(f'{package}.msg'), name), index)


def sample(message_class, index: int = 0):
    """Build an instance of ``message_class`` with every field set to a non-default value."""
    message = message_class()
    for offset, (field, type_name) in enumerate(message.get_fields_and_field_types().items()):
        setattr(message, field, _value(type_name, index + offset))
    return message


def all_samples() -> dict[str, object]:
    """Return one filled sample per custom message type, keyed by type name."""
    return {name: sample(getattr(msgs, name), 7) for name in MESSAGE_TYPES}
