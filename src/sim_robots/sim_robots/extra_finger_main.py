"""Executable ``extra_finger``: the wearable extra finger simulator (lifecycle node)."""

from __future__ import annotations

from typing import Any

from sim_robots.core.extra_finger import ExtraFinger, FingerParameters
from sim_robots.core.runners import ExtraFingerRunner
from sim_robots.robot_node import RobotNode, common_specs
from srl_common.node_main import main_for
from srl_common.parameters import ParameterSpec

DEFAULTS = FingerParameters()


class ExtraFingerNode(RobotNode):
    """Closure 0 (open) .. 1 (closed); joint state position = closure, effort = grip force (N);
    ``~/contacts`` when a grasp of the object is made or broken."""

    publishes_contacts = True

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('extra_finger', **kwargs)

    def robot_specs(self) -> list[ParameterSpec]:
        return [
            *common_specs(ExtraFinger.axis_names, ('closure',)),
            ParameterSpec('max_speed', DEFAULTS.max_speed, 'actuator speed limit', 'closure/s', 0.01, 100.0),
            ParameterSpec('time_constant', DEFAULTS.time_constant, 'first-order response time constant',
                          's', 0.001, 10.0),
            ParameterSpec('max_aperture', DEFAULTS.max_aperture, 'fingertip-palm distance when open',
                          'm', 0.001, 1.0),
            ParameterSpec('object_width', DEFAULTS.object_width, 'width of the object to grasp (0: none)',
                          'm', 0.0, 1.0),
            ParameterSpec('grasp_tolerance', DEFAULTS.grasp_tolerance,
                          'setpoint past contact that counts as a grasp', 'closure', 0.0, 1.0),
            ParameterSpec('finger_length', DEFAULTS.finger_length, 'base to fingertip', 'm', 0.001, 1.0),
            ParameterSpec('frame_id', 'extra_finger_base', 'frame of the fingertip pose'),
        ]

    def make_runner(self, p: Any) -> ExtraFingerRunner:
        return ExtraFingerRunner(p)


main = main_for(ExtraFingerNode)
