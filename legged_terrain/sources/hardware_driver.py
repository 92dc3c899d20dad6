"""hardware_driver: the robots' UDP telemetry decoded into the source contract's topics.

A lifecycle node (ros2/demos lifecycle_py shape): ``on_configure`` checks the parameters, binds
the UDP socket and creates the publishers; ``on_activate`` starts streaming (a receiver thread
decodes each datagram with ``legged_terrain.sources.telemetry`` and publishes it);
``on_deactivate`` stops; ``on_cleanup`` closes the socket. With ``autostart`` (default) the node
configures and activates itself at start, since not every machine has the ``ros2 lifecycle``
command.

Topics (published with qos.SENSOR_PUB, docs/source_contract.md):
    joint_states (sensor_msgs/JointState): position, velocity, effort = motor current, A.
    joint_commands (sensor_msgs/JointState): commanded positions.
    <leg>/foot_wrench (geometry_msgs/WrenchStamped): frame <leg>_foot, force in N.
    /diagnostics: drops by reason (short, oversized, bad_magic, wrong_version, bad_checksum,
        wrong_robot, duplicate, out_of_order, unexpected_sender, stamp_out_of_range), link
        state, frame counts, stamp resyncs.

Parameters:
    robot (a key of telemetry.LAYOUTS, read-only, default the HADE layout's): the telemetry
        layout and joint names.
    bind_address (str, read-only, default 127.0.0.1), port (int 1..65535, default 15600).
    controller_address (str, default 127.0.0.1): the only sender accepted; controller_port
        (int 0..65535, default 0 = any port).
    link_timeout_s (float 0.01..10 s, default 0.25): silence after which the link is reported
        lost (ERROR on /diagnostics); it recovers at the next valid frame.
    stamp_source ('aligned' | 'controller' | 'receive', default 'aligned'): message time from
        the controller's clock shifted to the node's clock at the first frame after (re)connect,
        from the controller's clock as is (clocks synchronised, e.g. PTP, or offline tests), or
        the node's clock at receipt.
    resync_after (int 1..10000, default 20): consecutive late frames after which a restarted
        controller's numbering is followed; likewise consecutive frames stamped too far ahead
        (below) after which a controller clock that was stepped is followed ('controller') or
        aligned anew ('aligned').
    max_stamp_ahead_s (float 0.001..3600 s, default 1.0): how far a frame's message time may
        lie ahead of the newest accepted one, beyond the wall time elapsed since that frame.

Stamp window: a frame with a valid CRC is still refused, counted as ``stamp_out_of_range`` and
never published, when its controller stamp or its message time (after the conversion of
``stamp_source``) is not a ROS time (before 1970, i.e. negative, or after MAX_STAMP_NS, the
largest builtin_interfaces/Time: int32 seconds), or when its message time lies more than
``max_stamp_ahead_s`` plus the wall time elapsed ahead of the newest accepted frame's (a
controller clock cannot run faster than time). After a silent link the window starts afresh.
    autostart (bool, default true): configure and activate at start.
"""

from __future__ import annotations

import ipaddress
import socket
import threading
import time

from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import WrenchStamped
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from sensor_msgs.msg import JointState

from legged_terrain.ros import qos
from legged_terrain.ros.diagnostics import DropCounter
from legged_terrain.ros.node_main import run_node
from legged_terrain.sources.telemetry import (
    HADE_LAYOUT,
    LAYOUTS,
    SequenceTracker,
    TelemetryError,
    check_layout,
    decode_frame,
    layout_for,
)
from legged_terrain.sources.telemetry_msgs import sample_to_messages

STAMP_SOURCES = ('aligned', 'controller', 'receive')
RECV_BUFFER = 65536
NS_PER_S = 1_000_000_000
MAX_STAMP_NS = (2**31 - 1) * NS_PER_S + NS_PER_S - 1
"""Largest stamp a builtin_interfaces/Time holds (int32 seconds, year 2038), ns."""


class StampWindow:
    """Refuse message times outside a sane window; follow a clock that was stepped.

    ``check(stamp_ns, now_wall_s)`` returns '' for a stamp to publish, 'stamp_out_of_range'
    for one to refuse, or 'resync' when ``resync_after`` stamps in a row were refused: the
    window is then reset, and the caller follows the new clock (or aligns anew) and checks
    again. Stamps in integer ns, wall time in s (time.monotonic).
    """

    def __init__(self, max_ahead_s: float, resync_after: int) -> None:
        self.max_ahead_ns = round(max_ahead_s * NS_PER_S)
        self.resync_after = resync_after
        self.newest_ns: int | None = None
        self.newest_wall_s = 0.0
        self.resyncs = 0
        self._refused_in_row = 0

    def reset(self) -> None:
        """Forget the newest stamp (after a silent link any representable stamp is taken)."""
        self.newest_ns = None
        self._refused_in_row = 0

    def check(self, stamp_ns: int, now_wall_s: float) -> str:
        """Return '', 'stamp_out_of_range' or 'resync' for ``stamp_ns`` (see the class)."""
        newest = self.newest_ns
        refused = not 0 <= stamp_ns <= MAX_STAMP_NS
        if not refused and newest is not None:
            elapsed_ns = max(0, round((now_wall_s - self.newest_wall_s) * NS_PER_S))
            refused = stamp_ns - newest > self.max_ahead_ns + elapsed_ns
        if refused:
            self._refused_in_row += 1
            if self._refused_in_row >= self.resync_after:
                self.resyncs += 1
                self.reset()
                return 'resync'
            return 'stamp_out_of_range'
        self._refused_in_row = 0
        if newest is None or stamp_ns > newest:
            self.newest_ns, self.newest_wall_s = stamp_ns, now_wall_s
        return ''



def _float_range(low: float, high: float) -> list[FloatingPointRange]:
    return [FloatingPointRange(from_value=low, to_value=high, step=0.0)]


def _int_range(low: int, high: int) -> list[IntegerRange]:
    return [IntegerRange(from_value=low, to_value=high, step=1)]


class HardwareDriver(LifecycleNode):
    """Decode the controller's UDP telemetry into joint_states, joint_commands, foot wrenches.

    See the module docstring for topics, parameters and QoS.
    """

    def __init__(self, node_name: str = 'hardware_driver', **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        try:
            self._declare_parameters()
        except (InvalidParameterTypeException, InvalidParameterValueException) as error:
            # Out of range or of the wrong type (port 0 or 70000, link_timeout_s 0 or nan):
            # one line on stderr and exit status 1, not a traceback.
            raise ValueError(f'{node_name}: {error}') from None
        self._read_parameters()
        self._configure_error = ''

        self._socket: socket.socket | None = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._pub_states = None
        self._pub_commands = None
        self._pub_wrenches: list = []
        self._tracker = SequenceTracker(self.resync_after)
        self._window = StampWindow(self.max_stamp_ahead_s, self.resync_after)
        self._offset_ns: int | None = None
        self._last_frame_wall: float | None = None
        self._link = 'waiting'
        self._reset_requested = False
        self.frames_received = 0
        self.frames_published = 0
        self.link_losses = 0
        self.link_recoveries = 0
        self._reported_drops = 0
        self.drops = DropCounter(self, health=self._health)
        self._monitor = self.create_timer(min(0.05, self.link_timeout_s / 4), self._watch_link)
        if self.get_parameter('autostart').value:
            if self.trigger_configure() != TransitionCallbackReturn.SUCCESS:
                # Nothing would ever configure this node: end the process, saying why.
                raise OSError(f'{node_name}: cannot configure: {self._configure_error}')
            self.trigger_activate()

    def _declare_parameters(self) -> None:
        """Declare the parameters with their ranges (rclpy refuses values outside them)."""
        declare = self.declare_parameter
        declare('robot', HADE_LAYOUT.name, ParameterDescriptor(
            description=f'robot whose telemetry arrives: one of {sorted(LAYOUTS)}',
            read_only=True))
        declare('bind_address', '127.0.0.1', ParameterDescriptor(
            description='local address the UDP socket binds to', read_only=True))
        declare('port', 15600, ParameterDescriptor(
            description='local UDP port', integer_range=_int_range(1, 65535), read_only=True))
        declare('controller_address', '127.0.0.1', ParameterDescriptor(
            description='IP address of the controller; frames from other senders are refused'))
        declare('controller_port', 0, ParameterDescriptor(
            description='UDP port of the controller, 0 = any',
            integer_range=_int_range(0, 65535)))
        declare('link_timeout_s', 0.25, ParameterDescriptor(
            description='silence after which the link is reported lost, s',
            floating_point_range=_float_range(0.01, 10.0)))
        declare('stamp_source', 'aligned', ParameterDescriptor(
            description=f'message time source, one of {STAMP_SOURCES}'))
        declare('resync_after', 20, ParameterDescriptor(
            description='consecutive late frames after which a new numbering is followed',
            integer_range=_int_range(1, 10000)))
        declare('max_stamp_ahead_s', 1.0, ParameterDescriptor(
            description='how far ahead of the newest accepted frame, beyond the wall time '
                        'elapsed, a frame may be stamped, s',
            floating_point_range=_float_range(0.001, 3600.0)))
        declare('autostart', True, ParameterDescriptor(
            description='configure and activate at start', read_only=True))

    # ------------------------------------------------------------------ parameters

    def _read_parameters(self) -> None:
        get = self.get_parameter
        robot = get('robot').value
        self.layout = layout_for(robot)
        self.bind_address = self._check_ip('bind_address', get('bind_address').value)
        self.port = int(get('port').value)
        self.controller_address = self._check_ip('controller_address',
                                                 get('controller_address').value)
        self.controller_port = int(get('controller_port').value)
        self.link_timeout_s = float(get('link_timeout_s').value)
        self.stamp_source = get('stamp_source').value
        if self.stamp_source not in STAMP_SOURCES:
            raise ValueError(f'stamp_source must be one of {STAMP_SOURCES}, got '
                             f'{self.stamp_source!r}')
        self.resync_after = int(get('resync_after').value)
        self.max_stamp_ahead_s = float(get('max_stamp_ahead_s').value)

    @staticmethod
    def _check_ip(name: str, value: str) -> str:
        try:
            return str(ipaddress.ip_address(value))
        except ValueError:
            raise ValueError(f'{name} must be a numeric IP address, got {value!r}') from None

    # ------------------------------------------------------------------ lifecycle

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Check the parameters, bind the socket, create the publishers."""
        try:
            self._read_parameters()
        except ValueError as error:
            return self._refuse(str(error))
        family = socket.AF_INET6 if ':' in self.bind_address else socket.AF_INET
        sock = socket.socket(family, socket.SOCK_DGRAM)
        try:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 * 1024 * 1024)
            sock.bind((self.bind_address, self.port))
        except OSError as error:
            sock.close()
            return self._refuse(f'cannot bind UDP {self.bind_address}:{self.port}: {error}')
        sock.settimeout(0.05)
        self._socket = sock
        self._tracker = SequenceTracker(self.resync_after)
        self._window = StampWindow(self.max_stamp_ahead_s, self.resync_after)
        self._pub_states = self.create_lifecycle_publisher(
            JointState, 'joint_states', qos.SENSOR_PUB)
        self._pub_commands = self.create_lifecycle_publisher(
            JointState, 'joint_commands', qos.SENSOR_PUB)
        self._pub_wrenches = [self.create_lifecycle_publisher(
            WrenchStamped, f'{leg}/foot_wrench', qos.SENSOR_PUB) for leg in self.layout.legs]
        self.get_logger().info(
            f'configured for {self.layout.name} telemetry on udp://{self.bind_address}:'
            f'{self.port} from {self.controller_address}')
        return TransitionCallbackReturn.SUCCESS

    def _refuse(self, reason: str) -> TransitionCallbackReturn:
        """Log why the configuration is refused, keep it for autostart, return FAILURE."""
        self._configure_error = reason
        self.get_logger().error(f'cannot configure: {reason}')
        return TransitionCallbackReturn.FAILURE

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Start streaming: drop what queued while inactive, start the receiver thread."""
        result = super().on_activate(state)
        self._flush_socket()
        self._link = 'waiting'
        self._last_frame_wall = None
        self._offset_ns = None
        self._tracker.reset()
        self._window.reset()
        self._stop.clear()
        self._thread = threading.Thread(target=self._receive_loop, name='telemetry',
                                        daemon=True)
        self._thread.start()
        return result

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Stop streaming."""
        self._stop_thread()
        return super().on_deactivate(state)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Close the socket and destroy the publishers."""
        self._release()
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Stop and release everything."""
        self._release()
        return TransitionCallbackReturn.SUCCESS

    def _release(self) -> None:
        self._stop_thread()
        if self._socket is not None:
            self._socket.close()
            self._socket = None
        for publisher in [self._pub_states, self._pub_commands] + self._pub_wrenches:
            if publisher is not None:
                self.destroy_lifecycle_publisher(publisher)
        self._pub_states = self._pub_commands = None
        self._pub_wrenches = []

    def _stop_thread(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None

    def destroy_node(self) -> None:
        """Stop the receiver and close the socket before destroying the node."""
        self._stop_thread()
        if self._socket is not None:
            self._socket.close()
            self._socket = None
        super().destroy_node()

    @property
    def address(self) -> tuple[str, int] | None:
        """Return the bound (address, port), or None when not configured."""
        return self._socket.getsockname()[:2] if self._socket is not None else None

    @property
    def stamp_resyncs(self) -> int:
        """Return how often the stamp window followed (or aligned to) a new controller clock."""
        return self._window.resyncs

    @property
    def link_state(self) -> str:
        """Return 'waiting' (no frame yet), 'ok' or 'silent'."""
        return self._link

    # ------------------------------------------------------------------ receiving

    def _flush_socket(self) -> None:
        if self._socket is None:
            return
        self._socket.setblocking(False)
        try:
            while True:
                self._socket.recvfrom(RECV_BUFFER)
        except (BlockingIOError, OSError):
            pass
        finally:
            self._socket.settimeout(0.05)

    def _receive_loop(self) -> None:
        sock = self._socket
        while not self._stop.is_set() and sock is not None:
            try:
                data, sender = sock.recvfrom(RECV_BUFFER)
            except TimeoutError:
                continue
            except OSError:
                break
            try:
                self.handle_datagram(data, sender)
            except Exception as error:  # noqa: BLE001 - a bad frame must never kill the link
                self.drops.drop('internal_error')
                self.get_logger().error(f'frame handling failed: {error!r}',
                                        throttle_duration_sec=5.0)

    def handle_datagram(self, data: bytes, sender: tuple) -> str:
        """Check, decode and publish one datagram from ``sender``; return the verdict.

        The verdict is 'published' or the drop reason.
        """
        self.frames_received += 1
        if sender[0] != self.controller_address or (
                self.controller_port and sender[1] != self.controller_port):
            self.drops.drop('unexpected_sender')
            self.get_logger().warn(f'refused a frame from unexpected sender {sender[0]}:'
                                   f'{sender[1]}', throttle_duration_sec=5.0)
            return 'unexpected_sender'
        try:
            frame = decode_frame(data)
            check_layout(frame, self.layout)
        except TelemetryError as error:
            self.drops.drop(error.reason)
            return error.reason
        now_wall = time.monotonic()
        with self._lock:
            if self._reset_requested:
                self._tracker.reset()
                self._window.reset()
                self._offset_ns = None
                self._reset_requested = False
            # The stamp first: a refused frame leaves the sequence numbering as it was.
            stamp_ns = self._message_stamp(frame.sample.stamp_ns, now_wall)
            verdict = ('stamp_out_of_range' if stamp_ns is None
                       else self._tracker.accept(frame.sequence))
        if verdict != 'ok':
            self.drops.drop(verdict)
            if verdict == 'stamp_out_of_range':
                self.get_logger().warn(
                    f'refused frame {frame.sequence}: controller stamp {frame.sample.stamp_ns} '
                    'ns gives a message time outside the sane window', throttle_duration_sec=5.0)
            return verdict
        if self._link == 'silent':
            silent_s = now_wall - (self._last_frame_wall or now_wall)
            self.link_recoveries += 1
            self.get_logger().info(f'telemetry link recovered after {silent_s:.2f} s of silence')
        self._link = 'ok'
        self._last_frame_wall = now_wall
        sample = frame.sample
        messages = sample_to_messages(sample, self.layout, stamp_ns)
        states, commands, wrenches = self._pub_states, self._pub_commands, self._pub_wrenches
        if states is None:
            return 'not_configured'
        states.publish(messages.joint_states)
        if messages.joint_commands is not None:
            commands.publish(messages.joint_commands)
        for publisher, (_, wrench) in zip(wrenches, messages.foot_wrenches, strict=True):
            publisher.publish(wrench)
        self.frames_published += 1
        return 'published'

    def _message_stamp(self, controller_ns: int, now_wall: float) -> int | None:
        """Return the message time of a frame stamped ``controller_ns``, None to refuse it.

        Called under the lock. A controller stamp that is no ROS time is refused whatever the
        stamp source (2**64 - 1 never aligns anything). After ``resync_after`` refusals in a
        row (a first frame that set a wrong offset, a stepped controller clock) 'aligned'
        aligns anew and 'controller' follows the new clock.
        """
        if not 0 <= controller_ns <= MAX_STAMP_NS:
            return None
        for _ in range(2):
            if self.stamp_source == 'controller':
                stamp_ns = controller_ns
            elif self.stamp_source == 'receive':
                stamp_ns = self.get_clock().now().nanoseconds
            else:
                if self._offset_ns is None:
                    self._offset_ns = self.get_clock().now().nanoseconds - controller_ns
                stamp_ns = controller_ns + self._offset_ns
            verdict = self._window.check(stamp_ns, now_wall)
            if verdict == '':
                return stamp_ns
            if verdict != 'resync':
                return None
            self._offset_ns = None  # 'aligned' aligns anew; 'controller' follows the clock
            self.get_logger().warn(f'{self.resync_after} frames in a row outside the stamp '
                                   'window: following the controller clock anew')
        return None

    def _watch_link(self) -> None:
        last = self._last_frame_wall
        if self._link != 'ok' or last is None:
            return
        silent_s = time.monotonic() - last
        if silent_s > self.link_timeout_s:
            self._link = 'silent'
            self.link_losses += 1
            with self._lock:
                self._reset_requested = True
            self.get_logger().error(
                f'telemetry link silent for {silent_s:.2f} s (timeout {self.link_timeout_s} s)')
            self.drops.publish()

    def _health(self) -> dict[str, object]:
        values: dict[str, object] = {
            'link': self._link, 'frames_received': self.frames_received,
            'frames_published': self.frames_published, 'frames_lost': self._tracker.lost,
            'sequence_resyncs': self._tracker.resyncs, 'stamp_resyncs': self._window.resyncs,
            'link_losses': self.link_losses,
            'link_recoveries': self.link_recoveries, 'robot': self.layout.name,
        }
        # Levels as int: DropCounter's own default does int() on the bytes constants of Jazzy.
        total = sum(self.drops.counts.values())
        new_drops, self._reported_drops = total - self._reported_drops, total
        values['_level'] = DiagnosticStatus.WARN if new_drops else DiagnosticStatus.OK
        if new_drops:
            values['_message'] = f'{new_drops} frames dropped in the last period'
        if self._link == 'silent':
            values['_level'] = DiagnosticStatus.ERROR
            values['_message'] = f'telemetry link silent (timeout {self.link_timeout_s} s)'
        elif self._link == 'waiting':
            values['_message'] = 'waiting for telemetry'
        return values


def main(args=None) -> int:
    """Run the hardware_driver lifecycle node (configured and activated at start by default)."""
    return run_node(HardwareDriver, args)


__all__ = ['HardwareDriver', 'MAX_STAMP_NS', 'STAMP_SOURCES', 'StampWindow', 'main']
