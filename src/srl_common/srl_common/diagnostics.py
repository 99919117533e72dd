"""Problem reporting: once per cause in the log, continuously on /diagnostics.

A node that meets bad input (NaN, wrong size, time going backwards) must say so once per
cause, publish nothing invalid and keep running. ``ProblemTracker`` (no ROS) remembers the
causes seen; ``DiagnosticsReporter`` logs the first occurrence of each and publishes a
``diagnostic_msgs/DiagnosticArray`` with the node's status and key values periodically.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node

from srl_common import qos
from srl_common.node_log import NodeLog

# Levels as ints (the message constants are bytes); same values as DiagnosticStatus.
OK, WARN, ERROR, STALE = 0, 1, 2, 3


@dataclass
class Problem:
    """An active problem: its level, the latest message and how often it occurred."""

    level: int
    message: str
    count: int = 1


@dataclass
class ProblemTracker:
    """Active problems keyed by cause. ``report`` is True the first time a cause is seen."""

    problems: dict[str, Problem] = field(default_factory=dict)
    total: dict[str, int] = field(default_factory=dict)

    def report(self, cause: str, message: str, level: int = WARN) -> bool:
        self.total[cause] = self.total.get(cause, 0) + 1
        problem = self.problems.get(cause)
        if problem is None:
            self.problems[cause] = Problem(level, message)
            return True
        problem.level, problem.message = level, message
        problem.count += 1
        return False

    def resolve(self, cause: str) -> bool:
        """Forget ``cause``; True if it was active (a recurrence will be logged again)."""
        return self.problems.pop(cause, None) is not None

    def level(self) -> int:
        return max((p.level for p in self.problems.values()), default=OK)


class DiagnosticsReporter:
    """Publishes one ``DiagnosticStatus`` for ``node`` on ``/diagnostics`` every ``period``.

    The status level is the worst of the active problems and the summary set by the node
    (e.g. ERROR "no calibration loaded"); its values are the node's key figures.
    """

    def __init__(self, node: Node, hardware_id: str = '', period: float = 1.0) -> None:
        self._node = node
        # Logged on the callback that met the problem: rclpy's logger costs tens of ms there.
        self._log = NodeLog(node)
        self.tracker = ProblemTracker()
        self._summary = (OK, 'running')
        self._values: dict[str, str] = {}
        self._value_sources: list = []
        self._hardware_id = hardware_id
        self._publisher = node.create_publisher(DiagnosticArray, '/diagnostics', qos.DIAGNOSTICS)
        self._timer = node.create_timer(period, self.publish)

    def problem(self, cause: str, message: str, level: int = WARN) -> None:
        """Record a problem; the first occurrence of each cause is logged."""
        if self.tracker.report(cause, message, level):
            text = f'{message} (reported once; counted in /diagnostics as "{cause}")'
            if level >= ERROR:
                self._log.error(text)
            else:
                self._log.warning(text)

    def resolve(self, cause: str) -> None:
        if self.tracker.resolve(cause):
            self._log.info(f'resolved: {cause}')

    def set_summary(self, level: int, message: str) -> None:
        self._summary = (level, message)

    def set_value(self, key: str, value: object) -> None:
        self._values[key] = str(value)

    def add_value_source(self, source) -> None:
        """``source()`` returns key values (a dict), read whenever the status is built: the key
        figures a node would otherwise format on every message, read once per publication."""
        self._value_sources.append(source)

    def status(self) -> DiagnosticStatus:
        for source in self._value_sources:
            for key, value in source().items():
                self.set_value(key, value)
        level = max(self._summary[0], self.tracker.level())
        messages = [self._summary[1]] + [p.message for p in self.tracker.problems.values()]
        values = [KeyValue(key=k, value=v) for k, v in self._values.items()]
        values += [KeyValue(key=f'count.{cause}', value=str(n))
                   for cause, n in self.tracker.total.items()]
        return DiagnosticStatus(
            level=bytes([level]), name=self._node.get_fully_qualified_name(),
            message='; '.join(messages), hardware_id=self._hardware_id, values=values)

    def publish(self) -> None:
        array = DiagnosticArray()
        array.header.stamp = self._node.get_clock().now().to_msg()
        array.status = [self.status()]
        self._publisher.publish(array)

    def destroy(self) -> None:
        self._node.destroy_timer(self._timer)
        self._node.destroy_publisher(self._publisher)
