"""DropCounter reports drops and health on /diagnostics with the right level."""

import pytest

pytestmark = pytest.mark.ros


@pytest.mark.parametrize('health_level', [None, 'int', 'byte'])
def test_drop_counter_publishes_counts_and_levels(rclpy_context, health_level):
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    from legged_terrain.ros import qos
    from legged_terrain.ros.diagnostics import DropCounter

    def health():
        values = {'estimator.samples': 12}
        if health_level == 'int':
            values['_level'] = 2
        elif health_level == 'byte':
            values['_level'] = DiagnosticStatus.ERROR
            values['_message'] = 'broken'
        return values

    node = Node('lt_diag_test', context=rclpy_context)
    received = []
    node.create_subscription(DiagnosticArray, '/diagnostics', received.append, qos.DIAGNOSTICS)
    counter = DropCounter(node, period_s=3600.0, health=health)
    counter.drop('nan')
    counter.drop('nan')
    counter.drop('stamp_backwards')
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    for _ in range(50):
        counter.publish()
        executor.spin_once(timeout_sec=0.1)
        if received:
            break
    assert received, 'no diagnostics received'
    status = received[0].status[0]
    values = {kv.key: kv.value for kv in status.values}
    assert values['dropped.nan'] == '2'
    assert values['dropped.stamp_backwards'] == '1'
    assert values['dropped.total'] == '3'
    assert values['estimator.samples'] == '12'
    expected = {None: DiagnosticStatus.WARN, 'int': DiagnosticStatus.ERROR,
                'byte': DiagnosticStatus.ERROR}[health_level]
    assert status.level == expected
    assert counter.counts == {'nan': 2, 'stamp_backwards': 1}
    executor.shutdown()
    node.destroy_node()


def test_an_event_is_counted_and_reported_once_as_a_warning(rclpy_context):
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    from legged_terrain.ros import qos
    from legged_terrain.ros.diagnostics import DropCounter

    node = Node('lt_diag_event_test', context=rclpy_context)
    received = []
    node.create_subscription(DiagnosticArray, '/diagnostics', received.append, qos.DIAGNOSTICS)
    counter = DropCounter(node, period_s=3600.0)
    counter.event('source_restart', 'message time jumped back 4.5 s: state reset')
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    for _ in range(50):
        if len(received) >= 2:
            break
        counter.publish()
        executor.spin_once(timeout_sec=0.1)
    assert len(received) >= 2, 'no diagnostics received'
    first, later = received[0].status[0], received[-1].status[0]
    assert first.level == DiagnosticStatus.WARN
    assert first.message == 'message time jumped back 4.5 s: state reset'
    assert {kv.key: kv.value for kv in first.values}['events.source_restart'] == '1'
    # Reported once; the count stays.
    assert later.level == DiagnosticStatus.OK and later.message == 'ok'
    assert {kv.key: kv.value for kv in later.values}['events.source_restart'] == '1'
    assert counter.events == {'source_restart': 1} and counter.counts == {}
    node.destroy_node()
