"""Attributes of the compiled cores' objects that read and write one slot of their arrays."""

from collections.abc import Callable
from typing import Any


def slot_property(read: str, write: str, slot: int, doc: str,
                  kind: Callable[[Any], Any] | None = None) -> property:
    """Return a property over ``slot`` of the object's arrays.

    It reads ``getattr(obj, read)[slot]`` and writes ``getattr(obj, write)[slot]`` (a
    memoryview for fast reads and its array, or the array twice); ``kind`` (e.g. ``float``,
    ``bool``) converts the value both ways.
    """
    def get(self: Any) -> Any:
        value = getattr(self, read)[slot]
        return value if kind is None else kind(value)

    def put(self: Any, value: Any) -> None:
        getattr(self, write)[slot] = value if kind is None else kind(value)

    return property(get, put, doc=doc)


__all__ = ['slot_property']
