"""Diagnostics shared by the nodes: counters of dropped input and health, on /diagnostics."""

from collections import Counter
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node

from legged_terrain.ros import qos

LOG_THROTTLE_S = 5.0
"""Wall-clock seconds between two log lines of the same drop reason (the counts stay exact)."""


def _level_byte(level: object) -> bytes:
    """Return a diagnostic level (int, or the 1-byte constants of DiagnosticStatus) as a byte."""
    if isinstance(level, (bytes, bytearray)):
        return bytes(level[:1])
    return bytes([int(level)])


class DropCounter:
    """Count dropped or refused input by reason, and report it on /diagnostics.

    Publishes one ``DiagnosticStatus`` named ``<node name>`` once per ``period_s`` of wall time
    (reporting only: no estimate depends on it): level WARN while any drop happened in the last
    period, OK otherwise, with every counter and every extra value from ``health()`` as key/values.
    Events that are not drops but need a user's attention (a restarted source) are recorded with
    :meth:`event`: counted, logged and reported as WARN with their text in the next status.
    """

    def __init__(self, node: Node, period_s: float = 1.0, health=None) -> None:
        self._node = node
        self._counts: Counter[str] = Counter()
        self._reported: Counter[str] = Counter()
        self._health = health
        self._events: Counter[str] = Counter()
        self._unreported_events: list[str] = []
        self._next_log_s: dict[str, float] = {}
        self._publisher = node.create_publisher(DiagnosticArray, '/diagnostics', qos.DIAGNOSTICS)
        self._timer = node.create_timer(period_s, self.publish)

    def drop(self, reason: str, count: int = 1) -> None:
        """Record ``count`` dropped inputs for ``reason`` and log it, at most every 5 s per reason.

        Throttled here, before the logger: rclpy's own ``throttle_duration_sec`` still looks up
        the caller's file on every call (milliseconds each), too slow for a drop per 2 kHz sample.
        """
        self._counts[reason] += count
        now_s = time.monotonic()
        if now_s >= self._next_log_s.get(reason, 0.0):
            self._next_log_s[reason] = now_s + LOG_THROTTLE_S
            self._node.get_logger().warn(
                f'dropped input: {reason} ({self._counts[reason]} so far)')

    def event(self, name: str, text: str) -> None:
        """Record an event ``name`` (e.g. 'source_restart'), log ``text`` and report it."""
        self._events[name] += 1
        self._unreported_events.append(text)
        self._node.get_logger().warn(text)

    @property
    def events(self) -> dict[str, int]:
        """Return the event counts by name since the node started."""
        return dict(self._events)

    @property
    def counts(self) -> dict[str, int]:
        """Return the drop counts by reason since the node started."""
        return dict(self._counts)

    def publish(self) -> None:
        """Publish the current status on /diagnostics."""
        status = DiagnosticStatus()
        status.name = self._node.get_fully_qualified_name()
        status.hardware_id = 'legged_terrain'
        new_drops = sum(self._counts.values()) - sum(self._reported.values())
        extra = dict(self._health()) if self._health is not None else {}
        level = extra.pop('_level', None)
        message = extra.pop('_message', None)
        events, self._unreported_events = self._unreported_events, []
        if level is None:
            level = DiagnosticStatus.WARN if new_drops or events else DiagnosticStatus.OK
        status.level = _level_byte(level)
        default = (f'{new_drops} inputs dropped in the last period' if new_drops else 'ok')
        if events:
            default = '; '.join(events[-3:]) + (f'; {default}' if new_drops else '')
        status.message = message or default
        values = [KeyValue(key=f'dropped.{k}', value=str(v))
                  for k, v in sorted(self._counts.items())]
        values.append(KeyValue(key='dropped.total', value=str(sum(self._counts.values()))))
        values += [KeyValue(key=f'events.{k}', value=str(v))
                   for k, v in sorted(self._events.items())]
        values += [KeyValue(key=str(k), value=str(v)) for k, v in extra.items()]
        status.values = values
        self._reported = Counter(self._counts)
        array = DiagnosticArray()
        array.header.stamp = self._node.get_clock().now().to_msg()
        array.status = [status]
        self._publisher.publish(array)


__all__ = ['DropCounter']
