"""A node for a capability that has not been built yet: it says so and does nothing else.

Each node package ships its executable from the start so that graphs, ``ros2 run`` and
remappings can be wired; until its decoder lands the executable runs this node, which
publishes only a /diagnostics ERROR naming the issue that will deliver it, and never
publishes a command. Nothing here pretends to decode.
"""

from __future__ import annotations

from rclpy.node import Node

from srl_common.diagnostics import ERROR, DiagnosticsReporter


class UnavailableNode(Node):
    """Reports on /diagnostics that ``capability`` is not available in this build."""

    def __init__(self, node_name: str, capability: str, issue: int) -> None:
        super().__init__(node_name)
        message = (f'{capability} is not available in this build yet (issue #{issue}); '
                   'this node publishes diagnostics only, never a command')
        self.diagnostics = DiagnosticsReporter(self)
        self.diagnostics.set_summary(ERROR, message)
        self.get_logger().error(message)
