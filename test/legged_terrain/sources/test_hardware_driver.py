"""hardware_driver over real rclpy/DDS, fed by the controller emulator on loopback."""

import dataclasses
from pathlib import Path
import struct
import subprocess
import time
import zlib

import pytest

pytestmark = pytest.mark.ros


def _refit_crc(data: bytes) -> bytes:
    return data[:-4] + struct.pack('<I', zlib.crc32(data[:-4]))


@pytest.fixture()
def rig(rclpy_context, free_udp_port):
    from geometry_msgs.msg import WrenchStamped
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState

    from legged_terrain.ros import qos
    from legged_terrain.sources.hardware_driver import HardwareDriver

    port = free_udp_port()

    def make(robot='hade', **extra):
        overrides = [Parameter('robot', value=robot), Parameter('port', value=port),
                     Parameter('autostart', value=False),
                     Parameter('stamp_source', value='controller')]
        overrides += [Parameter(k, value=v) for k, v in extra.items()]
        driver = HardwareDriver(context=rclpy_context, parameter_overrides=overrides)
        sink = Node('sink', context=rclpy_context)
        sink.states, sink.commands, sink.wrenches = [], [], []
        sink.create_subscription(JointState, 'joint_states', sink.states.append,
                                 qos.SENSOR_RELIABLE)
        sink.create_subscription(JointState, 'joint_commands', sink.commands.append,
                                 qos.SENSOR_RELIABLE)
        leg = 'hade' if robot == 'hade' else 'rf'
        sink.create_subscription(WrenchStamped, f'{leg}/foot_wrench', sink.wrenches.append,
                                 qos.SENSOR_RELIABLE)
        executor = SingleThreadedExecutor(context=rclpy_context)
        executor.add_node(driver)
        executor.add_node(sink)
        made.append((executor, driver, sink))
        return executor, driver, sink

    made = []
    yield make, port
    for executor, driver, sink in made:
        executor.shutdown()
        driver.destroy_node()
        sink.destroy_node()


def _wait_matched(spin_until, executor, driver):
    assert spin_until(executor, lambda: driver._pub_states.get_subscription_count() > 0)


def test_lifecycle_configure_activate_stream_deactivate_cleanup(rig, spin_until):
    from rclpy.lifecycle import TransitionCallbackReturn

    from legged_terrain.sources.emulator import ControllerEmulator, pattern_samples
    from legged_terrain.sources.telemetry import HADE_LAYOUT

    make, port = rig
    executor, driver, sink = make()
    assert driver.address is None
    assert driver.trigger_configure() == TransitionCallbackReturn.SUCCESS
    assert driver.address == ('127.0.0.1', port)
    assert driver.trigger_activate() == TransitionCallbackReturn.SUCCESS
    _wait_matched(spin_until, executor, driver)
    samples = list(pattern_samples(HADE_LAYOUT, 0.05))
    with ControllerEmulator(HADE_LAYOUT, port, rate_factor=0) as emulator:
        emulator.run(samples)
        assert spin_until(executor, lambda: len(sink.wrenches) == len(samples))
        assert spin_until(executor, lambda: len(sink.states) == len(samples))
        assert spin_until(executor, lambda: len(sink.commands) == len(samples))
        first = sink.states[0]
        assert list(first.name) == list(HADE_LAYOUT.joints)
        assert list(first.position) == samples[0].position.tolist()
        assert list(first.effort) == samples[0].current.tolist()
        assert sink.wrenches[0].header.frame_id == 'hade_foot'
        assert sink.wrenches[0].header.stamp == first.header.stamp == sink.commands[0].header.stamp
        stamp = first.header.stamp
        assert stamp.sec * 10**9 + stamp.nanosec == samples[0].stamp_ns
        assert driver.trigger_deactivate() == TransitionCallbackReturn.SUCCESS
        emulator.run(samples[:5])
        executor.spin_once(timeout_sec=0.2)
        assert driver.frames_published == len(samples)
    assert driver.trigger_cleanup() == TransitionCallbackReturn.SUCCESS
    assert driver.address is None
    assert driver.trigger_configure() == TransitionCallbackReturn.SUCCESS


def test_every_malformed_frame_is_dropped_and_counted(rig, spin_until):
    from legged_terrain.sources.emulator import ControllerEmulator, pattern_samples
    from legged_terrain.sources.telemetry import FROG_LAYOUT, HADE_LAYOUT, RobotId, encode_frame

    make, port = rig
    executor, driver, sink = make()
    driver.trigger_configure()
    driver.trigger_activate()
    _wait_matched(spin_until, executor, driver)
    samples = list(pattern_samples(HADE_LAYOUT, 0.01))
    good = [encode_frame(RobotId.HADE, seq, s) for seq, s in enumerate(samples)]
    frog = encode_frame(RobotId.FROG, 99, next(iter(pattern_samples(FROG_LAYOUT, 0.01))))
    sequence = [
        good[0],
        good[1][:-7],                                           # short
        _refit_crc(good[1][:-4] + b'\0' * 12 + good[1][-4:]),   # oversized
        _refit_crc(good[1][:2] + b'\x07' + good[1][3:]),        # wrong version
        good[1][:40] + bytes([good[1][40] ^ 1]) + good[1][41:],  # bad checksum
        b'\0' * 2000,                                           # oversized datagram
        frog,                                                   # wrong robot
        good[1], good[1],                                       # duplicate
        good[3], good[2],                                       # out of order
        good[4],
    ]
    with ControllerEmulator(HADE_LAYOUT, port, rate_factor=0) as emulator:
        for data in sequence:
            emulator.send_raw(data)
    with ControllerEmulator(HADE_LAYOUT, port, source_host='127.0.0.2') as stranger:
        stranger.send_raw(good[5])
    expected = {'short': 1, 'oversized': 2, 'wrong_version': 1, 'bad_checksum': 1,
                'wrong_robot': 1, 'duplicate': 1, 'out_of_order': 1, 'unexpected_sender': 1}
    assert spin_until(executor, lambda: driver.drops.counts == expected), driver.drops.counts
    assert spin_until(executor, lambda: len(sink.states) == 4)
    assert driver.frames_published == 4
    seqs = [m.header.stamp.nanosec for m in sink.states]
    assert seqs == sorted(seqs)


def test_silent_link_is_reported_and_recovered(rig, spin_until):
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

    from legged_terrain.sources.emulator import ControllerEmulator, pattern_samples
    from legged_terrain.sources.telemetry import HADE_LAYOUT

    make, port = rig
    executor, driver, sink = make(link_timeout_s=0.1)
    statuses = []
    sink.create_subscription(DiagnosticArray, '/diagnostics',
                             lambda m: statuses.extend(m.status), 10)
    driver.trigger_configure()
    driver.trigger_activate()
    _wait_matched(spin_until, executor, driver)
    assert driver.link_state == 'waiting'
    samples = list(pattern_samples(HADE_LAYOUT, 0.02))
    with ControllerEmulator(HADE_LAYOUT, port, rate_factor=0) as emulator:
        emulator.run(samples[:20])
        assert spin_until(executor, lambda: driver.link_state == 'ok')
        assert spin_until(executor, lambda: driver.link_state == 'silent')
        assert driver.link_losses == 1
        assert spin_until(executor, lambda: any(
            s.level == DiagnosticStatus.ERROR and 'silent' in s.message for s in statuses))
        emulator.run(samples[20:])
        assert spin_until(executor, lambda: driver.link_state == 'ok')
    assert driver.link_recoveries == 1
    assert spin_until(executor, lambda: len(sink.states) == len(samples))


def test_invalid_parameters_raise_value_error(rclpy_context):
    from rclpy.parameter import Parameter

    from legged_terrain.sources.hardware_driver import HardwareDriver

    for name, value in [('robot', 'spot'), ('stamp_source', 'gps'),
                        ('controller_address', 'robot.local')]:
        with pytest.raises(ValueError, match=name if name != 'robot' else 'unknown robot'):
            HardwareDriver(context=rclpy_context, parameter_overrides=[
                Parameter(name, value=value), Parameter('autostart', value=False)])


@pytest.mark.parametrize(('name', 'value'), [('port', 0), ('port', 70000),
                                           ('link_timeout_s', 0.0), ('link_timeout_s', 0),
                                           ('link_timeout_s', float('nan')),
                                           ('link_timeout_s', float('inf'))])
def test_out_of_range_parameters_raise_value_error_naming_them(rclpy_context, name, value):
    from rclpy.parameter import Parameter

    from legged_terrain.sources.hardware_driver import HardwareDriver

    with pytest.raises(ValueError, match=name):
        HardwareDriver(context=rclpy_context, parameter_overrides=[
            Parameter(name, value=value), Parameter('autostart', value=False)])


def test_a_taken_port_refuses_configure_with_the_reason(rig):
    import socket

    from rclpy.lifecycle import TransitionCallbackReturn

    make, port = rig
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as taken:
        taken.bind(('127.0.0.1', port))
        _, driver, _ = make()
        assert driver.trigger_configure() == TransitionCallbackReturn.FAILURE
        assert driver.address is None
    assert driver.trigger_configure() == TransitionCallbackReturn.SUCCESS  # freed: it binds


def _run_driver(*parameters: str) -> subprocess.CompletedProcess:
    from ament_index_python.packages import get_package_prefix

    executable = Path(get_package_prefix('legged_terrain')) / 'lib' / 'legged_terrain'
    return subprocess.run([str(executable / 'hardware_driver'), '--ros-args',
                           *(arg for p in parameters for arg in ('-p', p))],
                          capture_output=True, text=True, timeout=30, check=False)


@pytest.mark.parametrize('parameter', ['port:=0', 'port:=70000', 'link_timeout_s:=0'])
def test_the_executable_refuses_bad_parameters_in_one_line(parameter):
    result = _run_driver(parameter)
    assert result.returncode == 1
    assert 'Traceback' not in result.stderr
    (line,) = [line for line in result.stderr.splitlines() if line.startswith('[FATAL]')]
    assert parameter.split(':=')[0] in line


def test_the_executable_exits_when_it_cannot_bind(free_udp_port):
    import socket

    port = free_udp_port()
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as taken:
        taken.bind(('127.0.0.1', port))
        began = time.monotonic()
        result = _run_driver(f'port:={port}')
    assert result.returncode == 1
    assert time.monotonic() - began < 20.0
    assert f'cannot bind UDP 127.0.0.1:{port}' in result.stderr
    assert 'Traceback' not in result.stderr


def test_frog_layout_publishes_four_feet(rig, spin_until):
    from legged_terrain.sources.emulator import ControllerEmulator, pattern_samples
    from legged_terrain.sources.telemetry import FROG_LAYOUT

    make, port = rig
    executor, driver, sink = make(robot='frog')
    driver.trigger_configure()
    driver.trigger_activate()
    _wait_matched(spin_until, executor, driver)
    samples = list(pattern_samples(FROG_LAYOUT, 0.04))
    with ControllerEmulator(FROG_LAYOUT, port, rate_factor=0) as emulator:
        emulator.run(samples)
    assert spin_until(executor, lambda: len(sink.wrenches) == len(samples))
    assert sink.wrenches[0].header.frame_id == 'rf_foot'
    assert list(sink.states[-1].name) == list(FROG_LAYOUT.joints)


def test_aligned_stamps_keep_the_controller_spacing(rig, spin_until):
    from legged_terrain.sources.emulator import ControllerEmulator, pattern_samples
    from legged_terrain.sources.telemetry import HADE_LAYOUT

    make, port = rig
    executor, driver, sink = make(stamp_source='aligned')
    driver.trigger_configure()
    driver.trigger_activate()
    _wait_matched(spin_until, executor, driver)
    samples = list(pattern_samples(HADE_LAYOUT, 0.01))
    before = driver.get_clock().now().nanoseconds
    with ControllerEmulator(HADE_LAYOUT, port, rate_factor=0) as emulator:
        emulator.run(samples)
    assert spin_until(executor, lambda: len(sink.states) == len(samples))
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in sink.states]
    offsets = {stamp - sample.stamp_ns for stamp, sample in zip(stamps, samples, strict=True)}
    assert len(offsets) == 1
    assert stamps[0] >= before


def _stamp_ns(message) -> int:
    return message.header.stamp.sec * 10**9 + message.header.stamp.nanosec


def test_stamp_window_known_answers():
    from legged_terrain.sources.hardware_driver import MAX_STAMP_NS, StampWindow

    window = StampWindow(max_ahead_s=1.0, resync_after=3)
    assert window.check(5 * 10**9, now_wall_s=100.0) == ''
    assert window.check(-1, 100.0) == 'stamp_out_of_range'              # before 1970
    assert window.check(MAX_STAMP_NS + 1, 100.0) == 'stamp_out_of_range'  # not a ROS time
    assert window.check(6 * 10**9, 100.0) == ''                          # exactly 1 s ahead
    assert window.check(7 * 10**9 + 1, 100.0) == 'stamp_out_of_range'    # 1 s + 1 ns ahead
    # 2 s of wall time later the controller's clock may be 2 s + 1 s further on.
    assert window.check(9 * 10**9, 102.0) == ''
    assert window.check(4 * 10**9, 102.0) == ''                          # behind: not its job
    assert window.newest_ns == 9 * 10**9
    # A clock stepped forward: refused twice, followed at the third frame in a row.
    assert [window.check(3600 * 10**9 + i, 102.0) for i in range(3)] == [
        'stamp_out_of_range', 'stamp_out_of_range', 'resync']
    assert window.resyncs == 1 and window.newest_ns is None
    assert window.check(3600 * 10**9 + 2, 102.0) == ''
    # A refusal in between resets the count: out, in, out is not a resync.
    assert window.check(2**63, 102.0) == 'stamp_out_of_range'
    assert window.check(3600 * 10**9 + 3, 102.0) == ''
    assert window.check(2**63, 102.0) == 'stamp_out_of_range'
    assert window.resyncs == 1


def test_frames_stamped_outside_the_window_are_refused_and_counted(rig, spin_until):
    from legged_terrain.sources.emulator import ControllerEmulator, pattern_samples
    from legged_terrain.sources.telemetry import HADE_LAYOUT, RobotId, encode_frame

    make, port = rig
    executor, driver, sink = make()   # stamp_source 'controller'
    driver.trigger_configure()
    driver.trigger_activate()
    _wait_matched(spin_until, executor, driver)
    samples = list(pattern_samples(HADE_LAYOUT, 0.01))
    last = samples[-1].stamp_ns
    bad_stamps = [2**64 - 1, 2**63, last + 10 * 10**9]
    frames = [encode_frame(RobotId.HADE, seq, s) for seq, s in enumerate(samples[:10])]
    for offset, stamp in enumerate(bad_stamps):   # valid CRC, sequence in order
        frames.append(encode_frame(RobotId.HADE, 10 + offset,
                                   dataclasses.replace(samples[10], stamp_ns=stamp)))
    frames += [encode_frame(RobotId.HADE, 13 + i, s) for i, s in enumerate(samples[10:])]
    with ControllerEmulator(HADE_LAYOUT, port, rate_factor=0) as emulator:
        for data in frames:
            emulator.send_raw(data)
    assert spin_until(executor, lambda: len(sink.states) == len(samples))
    assert spin_until(executor, lambda: len(sink.wrenches) == len(samples))
    assert driver.drops.counts == {'stamp_out_of_range': len(bad_stamps)}
    assert driver.frames_published == len(samples)
    assert [_stamp_ns(m) for m in sink.states] == [s.stamp_ns for s in samples]


def test_aligned_stamps_never_negative_after_a_wrong_first_frame(rig, spin_until):
    from legged_terrain.sources.emulator import ControllerEmulator, pattern_samples
    from legged_terrain.sources.telemetry import HADE_LAYOUT, RobotId, encode_frame

    make, port = rig
    executor, driver, sink = make(stamp_source='aligned', resync_after=5)
    driver.trigger_configure()
    driver.trigger_activate()
    _wait_matched(spin_until, executor, driver)
    samples = list(pattern_samples(HADE_LAYOUT, 0.01))
    before = driver.get_clock().now().nanoseconds
    # 2**64 - 1 aligns nothing; 2e18 ns (a year 2033 controller clock) is a ROS time and, as
    # the first frame, sets the offset; the real clock that follows would be negative after it
    # and is refused until resync_after (5) frames in a row align anew.
    frames = [encode_frame(RobotId.HADE, 0, dataclasses.replace(samples[0], stamp_ns=2**64 - 1)),
              encode_frame(RobotId.HADE, 1, dataclasses.replace(samples[0], stamp_ns=2 * 10**18))]
    frames += [encode_frame(RobotId.HADE, 2 + i, s) for i, s in enumerate(samples)]
    with ControllerEmulator(HADE_LAYOUT, port, rate_factor=0) as emulator:
        for data in frames:
            emulator.send_raw(data)
    published = 1 + len(samples) - 4
    assert spin_until(executor, lambda: len(sink.states) == published)
    assert driver.drops.counts == {'stamp_out_of_range': 1 + 4}
    assert driver.stamp_resyncs == 1
    stamps = [_stamp_ns(m) for m in sink.states]
    assert min(stamps) >= before
    # After the new alignment the controller's spacing is kept.
    realigned = stamps[1:]
    assert {b - a for a, b in zip(realigned, realigned[1:], strict=False)} == {
        samples[1].stamp_ns - samples[0].stamp_ns}
