"""The contact_detector node in adaptive mode over real DDS: contacts of a synthetic raw-count
foot, and what the detector learned reported on /diagnostics."""

import time

import pytest

rclpy = pytest.importorskip('rclpy')
pytest.importorskip('legged_terrain_msgs')

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import WrenchStamped  # noqa: E402
from legged_terrain_msgs.msg import ContactState  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

from hade_impedance.foot_force_traces import SessionConfig, make_session  # noqa: E402
from hade_impedance.nodes.contact_detector import ContactDetectorNode  # noqa: E402
from legged_terrain.ros import qos  # noqa: E402
from legged_terrain.ros.time import ns_to_stamp  # noqa: E402


def _spin_until(executor, predicate, timeout=15.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.01)
        if predicate():
            return True
    return predicate()


def test_adaptive_node_detects_contacts_and_reports_what_it_learned(rclpy_context):
    trace = make_session(7, SessionConfig(legs=('FR',), duration_s=4.0))['FR']
    node = ContactDetectorNode(context=rclpy_context, parameter_overrides=[
        Parameter('legs', Parameter.Type.STRING_ARRAY, ['FR']),
        Parameter('mode', Parameter.Type.STRING, 'adaptive'),
        Parameter('reliable_sensors', Parameter.Type.BOOL, True)])
    driver = rclpy.create_node('contact_adaptive_driver', context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    executor.add_node(driver)
    contacts, statuses = [], []
    try:
        pub = driver.create_publisher(WrenchStamped, 'FR/foot_wrench', qos.REPLAY_WAIT_PUB)
        driver.create_subscription(ContactState, 'FR/contact', contacts.append, qos.EVENTS)
        driver.create_subscription(DiagnosticArray, '/diagnostics', statuses.append,
                                   qos.DIAGNOSTICS)
        assert _spin_until(executor, lambda: pub.get_subscription_count() > 0
                           and node.count_subscribers('FR/contact') > 0)
        for i, (t, counts) in enumerate(zip(trace.t_s, trace.counts, strict=True)):
            msg = WrenchStamped()
            msg.header.stamp = ns_to_stamp(1_000_000_000 + int(round(t * 1e9)))
            msg.wrench.force.z = float(counts)
            pub.publish(msg)
            if i % 20 == 19:
                executor.spin_once(timeout_sec=0.0)
        touchdowns = [td for td in trace.touchdown_s if td < 3.9]
        assert _spin_until(executor, lambda: sum(
            m.phase == ContactState.PHASE_COLLIDING for m in contacts) >= len(touchdowns))
        detected = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 - 1.0
                    for m in contacts if m.phase == ContactState.PHASE_COLLIDING]
        assert len(detected) == len(touchdowns)
        assert detected == pytest.approx(touchdowns, abs=0.03)
        # The last lift-off came through; the samples after it are read before the status.
        assert _spin_until(executor, lambda: contacts[-1].phase == ContactState.PHASE_SWING)
        end = time.monotonic() + 1.0
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.01)
        statuses.clear()
        node.drops.publish()
        assert _spin_until(executor, lambda: any(
            s.name.endswith('contact_detector') for a in statuses for s in a.status))
        status = [s for a in statuses for s in a.status if s.name.endswith('contact_detector')][-1]
        values = {kv.key: kv.value for kv in status.values}
        # The in-air reading, learned in counts, within 5 % of the contact range of the truth.
        in_air = float(values['FR.in_air_level'])
        assert abs(in_air - trace.in_air_counts[-1]) < 0.05 * float(values['FR.contact_range_n'])
        assert float(values['FR.threshold_n']) > float(values['FR.liftoff_threshold_n']) > 0.0
        assert values['FR.relearned_blind'] == '0' and float(values['FR.noise_n']) > 0.0
    finally:
        executor.shutdown()
        driver.destroy_node()
        node.destroy_node()


def test_a_blind_leg_of_the_node_relearns_from_the_other_legs(rclpy_context):
    session = make_session(11, SessionConfig(duration_s=8.0))
    legs = list(session)
    node = ContactDetectorNode(context=rclpy_context, parameter_overrides=[
        Parameter('legs', Parameter.Type.STRING_ARRAY, legs),
        Parameter('mode', Parameter.Type.STRING, 'adaptive')])
    try:
        fr = session['FR']
        counts = fr.counts.copy()
        # A glitch of one held value while standing: 100 times the force range on FR.
        counts[(fr.t_s >= 0.5) & (fr.t_s < 0.52)] = 1e5
        for k, t in enumerate(fr.t_s):
            ns = 1_000_000_000 + int(round(t * 1e9))
            for leg in legs:
                node.handle_wrench(leg, ns, float(counts[k] if leg == 'FR'
                                                  else session[leg].counts[k]))
        dets = node.detectors
        assert dets['FR'].counts['relearned_blind'] == 1
        assert all(dets[leg].counts['relearned_blind'] == 0 for leg in legs if leg != 'FR')
        # FR sees its last contacts again; the others saw all theirs.
        late = [td for td in fr.touchdown_s if 5.0 < td < 7.5]
        assert dets['FR'].step_index >= len(late)
        for leg in legs[1:]:
            assert dets[leg].step_index == len(session[leg].touchdown_s)
    finally:
        node.destroy_node()
