"""The same downstream node behind each source, on the same data, gives the same output.

Test 1: three sources. The live hade_simulator node is recorded (recorder) while
contact_detector runs behind it; the recording then feeds bag_replay and, through the
controller emulator, hardware_driver; contact_detector's outputs must be equal behind all three.

Test 2: 3 s of the HADE leg simulator core (rigid ground) as per-tick samples. Sources:
bag_replay of a bag of those samples (wait-for-graph mode), and
hardware_driver fed with the same samples as UDP frames by the controller emulator (lossless
float64 frames, controller clock as message time). Downstream: hade_impedance's real
contact_detector. Its ContactState outputs must be identical, field by field.
"""

import threading
import time

import pytest

pytestmark = pytest.mark.ros

DURATION_S = 3.0
RATE = 0.5
"""Both sources run at half real time: contact_detector subscribes best effort, and on a loaded
2-core machine one Python process hosting source, detector and collector must not fall behind."""


def _contact_fields(message):
    stamp = message.header.stamp
    touchdown = message.touchdown_stamp
    return (message.leg, int(message.phase), message.step_index,
            stamp.sec * 10**9 + stamp.nanosec, touchdown.sec * 10**9 + touchdown.nanosec,
            message.force_n, message.threshold_n, message.header.frame_id)


@pytest.fixture(scope='module')
def samples():
    from legged_terrain.sources.emulator import samples_from_simulator

    pytest.importorskip('hade_impedance.simulator')
    return list(samples_from_simulator('hade', DURATION_S, 'rigid', seed=1))


def _downstream(context):
    from legged_terrain_msgs.msg import ContactState
    from rclpy.node import Node
    from rclpy.parameter import Parameter

    from legged_terrain.ros import qos

    detector_module = pytest.importorskip('hade_impedance.nodes.contact_detector')
    # Reliable sensor subscriptions: the sources are compared, not best-effort DDS losses (one
    # sample lost while the detector learns the in-air level changes its offset and threshold).
    detector = detector_module.ContactDetectorNode(
        context=context, parameter_overrides=[Parameter('reliable_sensors', value=True)])
    collector = Node('collector', context=context)
    outputs = []
    collector.create_subscription(ContactState, 'hade/contact', outputs.append, qos.EVENTS)
    return detector, collector, outputs


def _settle(executor, outputs, done, spin_until):
    assert spin_until(executor, done, guard_s=30)
    # Let the last outputs arrive: stop after 0.5 s without a new one.
    last, since = len(outputs), time.monotonic()
    while time.monotonic() - since < 0.5:
        executor.spin_once(timeout_sec=0.01)
        if len(outputs) != last:
            last, since = len(outputs), time.monotonic()


def _run_replay(context, bag, spin_until, ticks=int(DURATION_S * 2000)):
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from legged_terrain.sources.bag_replay import BagReplay

    detector, collector, outputs = _downstream(context)
    executor = SingleThreadedExecutor(context=context)
    for node in (detector, collector):
        executor.add_node(node)
    replay = BagReplay(context=context, parameter_overrides=[
        Parameter('bag', value=str(bag)), Parameter('wait_for_graph', value=True),
        Parameter('rate', value=RATE), Parameter('topics', value=['/hade/foot_wrench'])])
    executor.add_node(replay)
    try:
        _settle(executor, outputs, replay.done.is_set, spin_until)
        assert replay.published == ticks
    finally:
        replay.stop()
        executor.shutdown()
        for node in (replay, detector, collector):
            node.destroy_node()
    return [_contact_fields(m) for m in outputs], detector.drops.counts


def _run_driver(context, samples, port, spin_until):
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from legged_terrain.sources.emulator import ControllerEmulator
    from legged_terrain.sources.hardware_driver import HardwareDriver
    from legged_terrain.sources.telemetry import HADE_LAYOUT

    detector, collector, outputs = _downstream(context)
    driver = HardwareDriver(context=context, parameter_overrides=[
        Parameter('port', value=port), Parameter('stamp_source', value='controller'),
        Parameter('link_timeout_s', value=2.0)])
    executor = SingleThreadedExecutor(context=context)
    for node in (driver, detector, collector):
        executor.add_node(node)
    finished = threading.Event()

    def stream():
        with ControllerEmulator(HADE_LAYOUT, port, rate_factor=RATE, float64=True) as emulator:
            emulator.run(samples)
        finished.set()

    try:
        assert spin_until(executor, lambda: driver._pub_wrenches[0].get_subscription_count()
                          >= 1)
        thread = threading.Thread(target=stream, daemon=True)
        thread.start()
        _settle(executor, outputs,
                lambda: finished.is_set() and driver.frames_published == len(samples),
                spin_until)
        assert driver.drops.counts == {}
    finally:
        executor.shutdown()
        for node in (driver, detector, collector):
            node.destroy_node()
    return [_contact_fields(m) for m in outputs], detector.drops.counts


def test_contact_detector_output_is_identical_behind_replay_and_driver(
        rclpy_context, tmp_path, samples, write_contract_bag, free_udp_port, spin_until):
    from legged_terrain.sources.telemetry import HADE_LAYOUT

    bag = write_contract_bag(tmp_path / 'bag', HADE_LAYOUT, samples)
    replayed, replay_drops = _run_replay(rclpy_context, bag, spin_until)
    driven, driver_drops = _run_driver(rclpy_context, samples, free_udp_port(), spin_until)
    assert replay_drops == {} and driver_drops == {}
    assert len(replayed) >= 2, 'the data should contain contact transitions'
    assert driven == replayed


def test_three_sources_simulator_replay_driver_give_the_same_contacts(
        rclpy_context, tmp_path, free_udp_port, spin_until):
    """Record the live hade_simulator (while contact_detector runs behind it), then feed the
    recording to bag_replay and, through the emulator, to hardware_driver."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from legged_terrain.sources.emulator import samples_from_bag
    from legged_terrain.sources.recorder import Recorder
    from legged_terrain.sources.telemetry import HADE_LAYOUT

    simulator_module = pytest.importorskip('hade_impedance.nodes.hade_simulator')
    duration_s = 2.3  # rest, lift-off, air: the detector learns its offset and threshold
    detector, collector, outputs = _downstream(rclpy_context)
    bag = tmp_path / 'live'
    recorder = Recorder(context=rclpy_context, parameter_overrides=[
        Parameter('output', value=str(bag)), Parameter('topics', value=['*/foot_wrench']),
        Parameter('discovery_period_s', value=0.05)])
    executor = SingleThreadedExecutor(context=rclpy_context)
    for node in (detector, collector, recorder):
        executor.add_node(node)
    simulator = simulator_module.HadeSimulatorNode(context=rclpy_context, parameter_overrides=[
        Parameter('ground', value='rigid'), Parameter('seed', value=4),
        Parameter('duration_s', value=duration_s), Parameter('real_time_factor', value=RATE),
        Parameter('start_delay_s', value=0.5), Parameter('publish_clock', value=False)])
    executor.add_node(simulator)
    ticks = int(duration_s * 2000)
    try:
        _settle(executor, outputs,
                lambda: recorder.counts.get('/hade/foot_wrench', 0) == ticks, spin_until)
    finally:
        executor.shutdown()
        for node in (simulator, recorder, detector, collector):
            node.destroy_node()
    live = [_contact_fields(m) for m in outputs]
    replayed, replay_drops = _run_replay(rclpy_context, bag, spin_until, ticks)
    samples = list(samples_from_bag(bag, HADE_LAYOUT))
    assert len(samples) == ticks
    driven, driver_drops = _run_driver(rclpy_context, samples, free_udp_port(), spin_until)
    assert replay_drops == {} and driver_drops == {}
    assert len(live) >= 2, 'the data should contain contact transitions'
    assert replayed == live
    assert driven == live
