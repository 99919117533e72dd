"""The device nodes' parameters are read-only at run time (issue 16 item 3): the link, the
device io and the LSL inlet are set up from them once, so a run-time set is refused with a
reason instead of being accepted and ignored."""

from __future__ import annotations

import pytest
from rclpy.parameter import Parameter
from srl_devices.feedback_bridges import HapticDisplayBridge, ViproBridge
from srl_devices.lsl_inlet_node import LslInletNode
from srl_devices.robot_bridges import ExtraFingerBridge, PlanarXraBridge

from srl_common.testing import check_parameters_honest


@pytest.mark.parametrize('factory', [ExtraFingerBridge, PlanarXraBridge, ViproBridge, HapticDisplayBridge,
                                     LslInletNode])
def test_device_parameters_are_refused_at_run_time_with_a_reason(ros_context, factory):
    overrides = [Parameter('autostart', value=False), Parameter('stream_type', value='EMG')]
    node = factory(context=ros_context, parameter_overrides=overrides)
    try:
        reasons = check_parameters_honest(node, {})
        assert len(reasons) >= 5
        assert all('read-only' in reason for reason in reasons.values())
    finally:
        node.destroy_node()
