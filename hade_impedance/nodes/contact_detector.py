"""contact_detector: touchdown and lift-off of each leg from its foot force (HADE Fig. 2)."""

import sys

from geometry_msgs.msg import WrenchStamped
from legged_terrain_msgs.msg import ContactState
from rclpy.node import Node

from hade_impedance.contact import PHASE_NAMES, LegContacts
from hade_impedance.nodes._params import (
    declare_clock_jump,
    declare_contact,
    declare_legs,
)
from hade_impedance.nodes.contact_msgs import contact_event_to_msg
from legged_terrain.ros import qos
from legged_terrain.ros.diagnostics import DropCounter
from legged_terrain.ros.node_main import run_node
from legged_terrain.ros.sensors import SampleError, declare_force_readings, foot_force_from_raw
from legged_terrain.ros.stamps import FUTURE_STAMP, RESTART, order_problem, restart_text
from legged_terrain.ros.subscriptions import create_sensor_subscription
from legged_terrain.ros.time import NS_PER_S


class ContactDetectorNode(Node):
    """Detect the contact phases of each leg from ``<leg>/foot_wrench``.

    Subscribes ``<leg>/foot_wrench`` (geometry_msgs/WrenchStamped, qos.SENSOR, or reliably with
    ``reliable_sensors``); the normal force is ``force_sign * force_scale * force.<force_axis>``,
    N (``legged_terrain.ros.sensors.ForceReading``; default force.z in N).
    Publishes ``<leg>/contact`` (legged_terrain_msgs/ContactState, qos.EVENTS) at every phase
    change, stamped with the message time of the sample where the phase began, and
    ``/diagnostics`` (drops by reason; phase, step count, offset and threshold per leg; with
    ``mode: adaptive`` also what was learned: ``<leg>.in_air_level``,
    ``<leg>.liftoff_threshold_n``, ``<leg>.contact_range_n``, ``<leg>.noise_n`` and the counts
    ``<leg>.air_level_updates``, ``<leg>.relearned_blind``, ``<leg>.started_in_air``).

    Parameters (read-only): ``legs`` (string[], default ``_params.DEFAULT_LEGS``, the HADE leg;
    the graph passes the description's legs), ``force_axis`` (string[], x|y|z, default ['z']),
    ``force_sign`` (integer[], +-1, default [1]), ``force_scale`` (double[], N per
    unit, default [1.0]) (each one for all legs or one per leg), the contact parameters of
    :data:`hade_impedance.nodes._params.CONTACT_PARAMETERS` (threshold, hysteresis, debounce,
    initial phase, ``mode`` 'fig2' (HADE, default) or 'adaptive' (a sensor whose in-air reading is
    unknown; a blind leg re-learns from the median range of the other legs, checked every 64
    samples), ...), and ``clock_jump_back_s`` (s, default 1). Runs on header stamps only: stamps
    that repeat are dropped as ``duplicate``, stamps that go backwards as ``stamp_backwards``,
    non-finite forces as ``non_finite``. Stamps more than ``clock_jump_back_s`` behind the newest
    are a restarted source (a bag replayed again): every leg starts afresh (offset and threshold
    learned again) and /diagnostics says so.

    ``clock_jump_forward_s`` (s, 60): a stamp this far ahead of the newest one is a glitch,
    dropped as ``future_stamp``, unless a later one within ``clock_jump_back_s`` confirms it
    (then a restart; ``legged_terrain.ros.stamps.MessageClock``).
    """

    def __init__(self, **kwargs) -> None:
        super().__init__('contact_detector', **kwargs)
        self._sensor_qos = qos.sensor_subscription(self)
        self.legs = declare_legs(self)
        self.force_readings = declare_force_readings(self, self.legs)
        self._config = declare_contact(self)
        self.clock = declare_clock_jump(self)
        self._reset()
        self.drops = DropCounter(self, health=self._health)
        self._pubs = {leg: self.create_publisher(ContactState, f'{leg}/contact', qos.EVENTS)
                      for leg in self.legs}
        # Taken raw (CDR bytes): an rclpy message object costs 20 times the force read here;
        # and each callback takes the samples queued behind its own (one executor round per
        # burst: legged_terrain.ros.subscriptions).
        self._subs = [create_sensor_subscription(
            self, WrenchStamped, f'{leg}/foot_wrench',
            lambda data, leg=leg: self._on_wrench(leg, data), self._sensor_qos)
            for leg in self.legs]
        # What each raw subscription does once its bytes are read (the offline processor
        # reads them once for every node): topic -> handler of the decoded (stamp ns, force x, y,
        # z in the sensor's unit), converted to the normal force in N by the leg's reading.
        self.sample_handlers = {
            sub.topic_name: lambda ns, fx, fy, fz, leg=leg, r=self.force_readings[leg]:
            self.handle_wrench(leg, ns, r.normal_n(fx, fy, fz))
            for sub, leg in zip(self._subs, self.legs, strict=True)}
        self.get_logger().info(f'detecting contacts of legs {self.legs}')

    def _reset(self) -> None:
        self.contacts = LegContacts(self.legs, self._config)
        self.detectors = self.contacts.detectors
        self._last_ns = {leg: -1 for leg in self.legs}

    def _on_wrench(self, leg: str, data: bytes) -> None:
        try:
            ns, force = foot_force_from_raw(data, self.force_readings[leg])
        except SampleError as error:
            self.drops.drop(error.reason)
            return
        self.handle_wrench(leg, ns, force)

    def handle_wrench(self, leg: str, ns: int, force: float) -> None:
        """Step the detector of ``leg`` with a foot force (N, finite) stamped ``ns``."""
        verdict = self.clock.observe(ns)
        if verdict == FUTURE_STAMP:     # far ahead of the newest and not confirmed: a glitch
            self.drops.drop(FUTURE_STAMP)
            return
        if verdict == RESTART:
            self._reset()
            self.drops.event('source_restart', restart_text(self.clock, f'{leg}/foot_wrench'))
        problem = order_problem(ns, self._last_ns[leg])
        if problem:
            self.drops.drop(problem)
            return
        self._last_ns[leg] = ns
        ev, events = self.contacts.step(leg, ns / NS_PER_S, force)
        if ev < 0:
            self.drops.drop('non_finite' if ev == -1 else 'stamp_backwards')
            return
        for event in events:   # a blind leg may also re-learn from the other legs' range
            self._pubs[leg].publish(contact_event_to_msg(event))

    def _health(self) -> dict[str, object]:
        out: dict[str, object] = {}
        for leg, det in self.detectors.items():
            out[f'{leg}.phase'] = PHASE_NAMES[det.phase]
            out[f'{leg}.state'] = det.state
            out[f'{leg}.steps'] = det.step_index
            out[f'{leg}.force_offset_n'] = f'{det.offset_n:.3f}'
            out[f'{leg}.threshold_n'] = f'{det.threshold_n:.3f}'
            if self._config.mode == 'adaptive':
                # What the detector learned: the in-air level, the thresholds above it, the
                # typical contact peak, the in-air noise, and how often it re-learned.
                out[f'{leg}.in_air_level'] = f'{det.offset_n:.3f}'
                out[f'{leg}.liftoff_threshold_n'] = f'{det.liftoff_threshold_n:.3f}'
                out[f'{leg}.contact_range_n'] = f'{det.range_n:.3f}'
                out[f'{leg}.noise_n'] = f'{det.noise_n:.3f}'
                for name in ('air_level_updates', 'relearned_blind', 'started_in_air'):
                    out[f'{leg}.{name}'] = det.counts[name]
        return out



def main(args=None):
    """Run the contact_detector node."""
    return run_node(ContactDetectorNode, args)


__all__ = ['ContactDetectorNode', 'main']

if __name__ == '__main__':
    sys.exit(main())
