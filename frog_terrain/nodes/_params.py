"""Parameter declaration shared by the FROG-I nodes: rclpy's range errors become ValueError."""

from typing import Any

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.exceptions import ParameterException
from rclpy.node import Node

from frog_terrain.errors import FrogTerrainError


def declare(node: Node, name: str, default: Any, descriptor: ParameterDescriptor) -> Any:
    """Declare a parameter and return its value; an invalid override raises FrogTerrainError."""
    try:
        return node.declare_parameter(name, default, descriptor).value
    except ParameterException as error:
        raise FrogTerrainError(f'{node.get_name()}: invalid parameter {name!r}: {error} '
                               f'({descriptor.description})') from None
    except TypeError as error:
        raise FrogTerrainError(f'{node.get_name()}: parameter {name!r} has the wrong type: '
                               f'{error}') from None


__all__ = ['declare']
