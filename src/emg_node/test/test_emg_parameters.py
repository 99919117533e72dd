"""emg_node's parameters are read-only at run time (issue 16 item 3): the filters, channel
tables and decoder are built from them at configure; a run-time set is refused with a reason."""

from __future__ import annotations

from emg_node.emg_node import EmgNode
from srl_common.node_graph import NodeGraph
from srl_common.testing import check_parameters_honest


def test_every_emg_parameter_is_refused_at_run_time_with_a_reason(ros_context):
    graph = NodeGraph(ros_context)
    try:
        node = graph.add(EmgNode)
        # Configured and active (autostart, on the first spins), whatever the machine's speed.
        assert graph.spin_until(lambda: node._state_machine.current_state[1] == 'active', timeout=20.0)
        reasons = check_parameters_honest(node, {})
        assert {'band_low_hz', 'v_max', 'calibration_file'} <= set(reasons)
    finally:
        graph.close()
