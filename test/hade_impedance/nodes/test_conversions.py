"""Message <-> core conversions and the stamp join of impedance_estimator (no DDS needed)."""

import math

import pytest

pytest.importorskip('rclpy')
pytest.importorskip('legged_terrain_msgs')

from geometry_msgs.msg import WrenchStamped  # noqa: E402
from legged_terrain_msgs.msg import ContactState, ImpedanceEstimate  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from hade_impedance.contact import ContactEvent  # noqa: E402
from hade_impedance.identification import STATUS_FINAL, Estimate  # noqa: E402
from hade_impedance.join import StampJoin  # noqa: E402
from hade_impedance.nodes.contact_msgs import contact_event_to_msg  # noqa: E402
from hade_impedance.nodes.ground_truth_msgs import hade_ground_to_msg  # noqa: E402
from hade_impedance.nodes.impedance_msgs import estimate_to_msg  # noqa: E402
from hade_impedance.simulator import GROUNDS, LegConfig  # noqa: E402
from legged_terrain.ros.sensors import (  # noqa: E402
    SampleError,
    joint_values,
    wrench_normal_force,
)


def test_joint_values_and_errors():
    msg = JointState(name=['a', 'b', 'c'], position=[1.0, 2.0, 3.0])
    assert joint_values(msg, ['c', 'a']) == [3.0, 1.0]
    with pytest.raises(SampleError) as err:
        joint_values(msg, ['d'])
    assert err.value.reason == 'missing_joint'
    with pytest.raises(SampleError) as err:
        joint_values(JointState(name=['a', 'b'], position=[1.0]), ['a'])
    assert err.value.reason == 'bad_array_length'
    with pytest.raises(SampleError) as err:
        joint_values(JointState(name=['a'], position=[math.nan]), ['a'])
    assert err.value.reason == 'non_finite'
    with pytest.raises(SampleError) as err:
        joint_values(msg, ['a'], field='velocity')     # empty velocity array
    assert err.value.reason == 'bad_array_length'


def test_wrench_force():
    w = WrenchStamped()
    w.wrench.force.z = 12.5
    assert wrench_normal_force(w) == 12.5
    w.wrench.force.z = math.inf
    with pytest.raises(SampleError):
        wrench_normal_force(w)


def test_contact_and_estimate_messages():
    msg = contact_event_to_msg(ContactEvent('hade', ContactState.PHASE_COLLIDING, 3, 1.25, 1.25,
                                            4.0, 2.0))
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (1, 250_000_000)
    assert msg.header.frame_id == 'hade_foot' and msg.step_index == 3 and msg.phase == 2
    est = Estimate(leg='hade', step=3, status=STATUS_FINAL, reason='', t_start=1.25,
                   t_end=1.75, stiffness=2900.0, damping=1.5, stiffness_std=1.0,
                   damping_std=0.1, normalized_error=1e-4, converged=True,
                   convergence_time=0.01, n_samples=100, model_form='displacement',
                   theta=(1.5 / 2900.0, 1 / 2900.0))
    m = estimate_to_msg(est)
    assert m.status == ImpedanceEstimate.STATUS_FINAL and m.stiffness_n_per_m == 2900.0
    assert m.contact_duration_s == pytest.approx(0.5) and m.sample_count == 100
    assert m.touchdown_stamp.nanosec == 250_000_000 and m.model_form == 'displacement'
    truth = hade_ground_to_msg(GROUNDS['sand'], LegConfig(), 1.0)
    assert truth.label == 'sand' and math.isnan(truth.stiffness_n_per_m)


def _release_all(join, parts):
    out = []
    for kind, ns, value in parts:
        assert join.add(kind, ns, value) is None
        join.expire()
        out += join.release()
    return out


def test_join_is_independent_of_arrival_order():
    stamps = [1000 + 10 * i for i in range(50)]
    forces = [('force', ns, float(i)) for i, ns in enumerate(stamps)]
    disps = [('disp', ns, -float(i)) for i, ns in enumerate(stamps)]
    in_order = [p for pair in zip(forces, disps, strict=True) for p in pair]
    forces_first = forces[:25] + disps[:25] + forces[25:] + disps[25:]
    disp_late = forces + disps
    results = [_release_all(StampJoin(10_000), order)
               for order in (in_order, forces_first, disp_late)]
    assert results[0] == results[1] == results[2]
    assert [r[0] for r in results[0]] == stamps
    assert all(f == -d for _, f, d in results[0])


def test_join_drops_unmatched_and_refuses_old_stamps():
    join = StampJoin(window_ns=100)
    assert join.add('disp', 10, 0.0) is None            # its force never comes
    for ns in range(20, 400, 10):
        join.add('force', ns, 1.0)
        join.add('disp', ns, 0.0)
    dropped = join.expire()
    assert dropped == {'unmatched_joint_states': 1}
    released = join.release()
    assert [r[0] for r in released] == list(range(20, 400, 10))
    assert join.add('force', 390, 1.0) == 'duplicate'
    assert join.add('force', 100, 1.0) == 'stamp_backwards'
    assert join.add('disp', -5, 0.0) == 'negative_stamp'  # a clock before 1970


def test_estimate_read_back_from_its_message_and_bytes():
    from legged_terrain_msgs.msg import ImpedanceEstimate
    from rclpy.serialization import deserialize_message, serialize_message

    from hade_impedance.nodes.impedance_msgs import estimate_from_msg

    est = Estimate(leg='hade', step=2, status=STATUS_FINAL, reason='', t_start=1.5,
                   t_end=1.75, stiffness=3000.0, damping=20.0, stiffness_std=3.0,
                   damping_std=0.5, normalized_error=math.inf, converged=True,
                   convergence_time=0.1, n_samples=50, model_form='force', theta=(0.0, 0.0))
    fields = estimate_from_msg(estimate_to_msg(est))
    assert fields[:6] == (1_750_000_000, 'hade_foot', 'hade', 2, STATUS_FINAL, '')
    assert fields[6:10] == (3000.0, 20.0, 3.0, 0.5) and math.isnan(fields[10])
    assert fields[11:] == (True, 0.1, 50, 1_500_000_000, 0.25, 'force')
    data = serialize_message(estimate_to_msg(est))
    assert estimate_from_msg(deserialize_message(data, ImpedanceEstimate))[:10] == fields[:10]


def test_messages_refuse_what_a_stamp_cannot_hold():
    with pytest.raises(ValueError):   # a phase time that is NaN
        contact_event_to_msg(ContactEvent('hade', 1, 1, math.nan, 0.0, 1.0, 2.0))
    msg = contact_event_to_msg(ContactEvent('hade', 1, 0, -1.0, math.nan, 0.0, 2.0))
    assert msg.header.stamp.sec == 0 and msg.touchdown_stamp.sec == 0   # clamped, no touchdown
