"""srl_common.diagnostics: once per cause in the log, every cause counted on /diagnostics."""

import rclpy
from diagnostic_msgs.msg import DiagnosticArray

from srl_common import qos
from srl_common.diagnostics import ERROR, OK, WARN, DiagnosticsReporter, ProblemTracker


def test_tracker_reports_each_cause_once_until_resolved():
    tracker = ProblemTracker()
    assert tracker.report('non_finite', 'NaN in block')
    assert not tracker.report('non_finite', 'NaN in block')
    assert tracker.report('rate', 'wrong rate', ERROR)
    assert tracker.level() == ERROR
    assert tracker.problems['non_finite'].count == 2
    assert tracker.resolve('rate') and tracker.level() == WARN
    assert tracker.resolve('non_finite') and tracker.level() == OK
    assert tracker.report('non_finite', 'NaN again')  # a recurrence is news again
    assert tracker.total == {'non_finite': 3, 'rate': 1}


def test_reporter_publishes_level_message_and_counts(ros_node, ros_context):
    context = ros_context
    node = rclpy.create_node('reporting', context=context)
    reporter = DiagnosticsReporter(node, hardware_id='belt', period=0.05)
    reporter.set_value('input_rate_hz', 512.0)
    reporter.problem('non_finite', 'belt block contains NaN')
    reporter.problem('non_finite', 'belt block contains NaN')
    reporter.problem('device', 'belt unplugged', ERROR)  # another severity, same reporter
    reporter.resolve('device')
    arrays = []
    ros_node.node.create_subscription(DiagnosticArray, '/diagnostics', arrays.append, qos.DIAGNOSTICS)
    from rclpy.experimental import EventsExecutor

    executor = EventsExecutor(context=context)
    executor.add_node(node)

    def published():
        executor.spin_once(timeout_sec=0.02)
        return any(s.name == '/reporting' for a in arrays for s in a.status)

    assert ros_node.spin_until(published, timeout=30)
    status = next(s for a in arrays for s in a.status if s.name == '/reporting')
    values = {kv.key: kv.value for kv in status.values}
    assert status.level == bytes([WARN]) and status.hardware_id == 'belt'
    assert 'belt block contains NaN' in status.message
    assert values['input_rate_hz'] == '512.0' and values['count.non_finite'] == '2'
    executor.shutdown()
    node.destroy_node()


def test_value_sources_are_read_when_the_status_is_built_not_before(ros_context):
    node = rclpy.create_node('sourced', context=ros_context)
    reporter = DiagnosticsReporter(node, period=3600.0)
    reads = []

    def source():
        reads.append(True)
        return {'state': 'REST', 'blocks': 7}

    reporter.add_value_source(source)
    reporter.set_value('fixed', 1.5)
    assert reads == []  # nothing formatted until a status is wanted
    values = {kv.key: kv.value for kv in reporter.status().values}
    assert values == {'fixed': '1.5', 'state': 'REST', 'blocks': '7'} and len(reads) == 1
    reporter.destroy()
    node.destroy_node()
