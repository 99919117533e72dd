"""Executable ``extra_finger``: the wearable extra finger simulator (lifecycle node)."""

from __future__ import annotations

from typing import Any

from sim_robots.core.runners import ExtraFingerRunner
from sim_robots.parameters import extra_finger_specs
from sim_robots.robot_node import RobotNode
from srl_common.node_main import main_for
from srl_common.parameters import ParameterSpec


class ExtraFingerNode(RobotNode):
    """Closure 0 (open) .. 1 (closed) commanded; joint state ``extra_finger_flexion`` = closure
    x pi/2 (rad), effort = grip torque (grip force x finger_length, N m); ``~/contacts`` when a
    grasp of the object is made or broken."""

    publishes_contacts = True

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('extra_finger', **kwargs)

    def robot_specs(self) -> list[ParameterSpec]:
        return extra_finger_specs()

    def make_runner(self, p: Any) -> ExtraFingerRunner:
        return ExtraFingerRunner(p)


main = main_for(ExtraFingerNode)
