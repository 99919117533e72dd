"""vibrotactile_node's parameters (issue 16 item 3): catch_trial acts at run time (it starts a
catch trial), every other row is refused with a reason."""

from __future__ import annotations

from srl_common.node_graph import NodeGraph
from srl_common.testing import check_parameters_honest
from vibrotactile_node.vibrotactile_node import VibrotactileNode


def test_catch_trial_takes_effect_and_the_rest_is_refused(ros_context):
    graph = NodeGraph(ros_context)
    try:
        node = graph.add(VibrotactileNode)
        assert graph.spin_until(lambda: node.runner is not None)
        effects = {'catch_trial': (True, lambda: node.runner._catch_pending
                                   or node.runner.feedback.catch_trial is not None)}
        reasons = check_parameters_honest(node, effects)
        assert {'encoding', 'stop_when_still', 'kinematic.axes'} <= set(reasons)
    finally:
        graph.close()
