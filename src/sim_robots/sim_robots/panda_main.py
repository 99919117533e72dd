"""Executable ``panda``: the Franka Panda arm simulator (lifecycle node)."""

from __future__ import annotations

from typing import Any

import numpy as np

from sim_robots.core.panda import CARTESIAN_AXES, MODES, PandaParameters
from sim_robots.core.runners import PandaRunner
from sim_robots.core.singularity import DlsParameters
from sim_robots.robot_node import RobotNode, common_specs
from srl_common.node_main import main_for
from srl_common.parameters import ParameterSpec, declare_parameters
from srl_common.robot_models import panda_arm_model

DEFAULTS = PandaParameters()
DLS = DlsParameters()
#: Default command DoF per mode: IKNS 'velocity' on the last joint, EMG 'dof1'/'dof2' on the
#: planar joints, and no Cartesian binding (set command_dofs for the Cartesian axes).
DEFAULT_DOFS = {'joint_velocity': ('velocity',), 'planar': ('dof1', 'dof2'),
                'cartesian': ('',) * len(CARTESIAN_AXES)}


class PandaNode(RobotNode):
    """Joints panda_joint1..7; efforts are the gravity torques (N m)."""

    def __init__(self, **kwargs: Any) -> None:
        self.arm = panda_arm_model()
        super().__init__('panda', **kwargs)

    def robot_specs(self) -> list[ParameterSpec]:
        # The axes depend on the mode, so the mode is declared (and checked) first.
        mode = ParameterSpec('mode', DEFAULTS.mode, 'control mode', choices=MODES, read_only=True)
        chosen = self.mode = declare_parameters(self, [mode]).mode
        axes = (CARTESIAN_AXES if chosen == 'cartesian' else
                (f'panda_joint{DEFAULTS.single_joint}',) if chosen == 'joint_velocity' else
                ('panda_joint2', 'panda_joint4'))
        return [
            *common_specs(axes, DEFAULT_DOFS[chosen]),
            ParameterSpec('internal_rate', DEFAULTS.rate, 'integration rate', 'Hz', 10.0, 20000.0),
            ParameterSpec('single_joint', DEFAULTS.single_joint, 'joint of joint_velocity mode (1..7)',
                          minimum=1, maximum=7),
            ParameterSpec('single_joint_speed', float(np.rad2deg(DEFAULTS.single_joint_speed)),
                          'joint_velocity speed at command 1', 'deg/s', 0.1, 150.0),
            ParameterSpec('planar_speed', DEFAULTS.planar_speed, 'planar joint speed at velocity command 1',
                          'rad/s', 0.01, 2.0),
            ParameterSpec('move_duration', DEFAULTS.move_duration, 'minimum-jerk move duration', 's',
                          0.05, 60.0),
            ParameterSpec('linear_speed', DEFAULTS.linear_speed, 'Cartesian speed at command 1', 'm/s',
                          0.001, 1.0),
            ParameterSpec('angular_speed', DEFAULTS.angular_speed, 'Cartesian angular speed at command 1',
                          'rad/s', 0.001, 3.0),
            ParameterSpec('joint_limit_margin', DEFAULTS.joint_limit_margin,
                          'stop a joint this close to its limit', 'rad', 0.0, 0.5),
            ParameterSpec('initial_positions', list(DEFAULTS.initial_positions), 'start configuration',
                          'rad', -4.0, 4.0),
            ParameterSpec('damping', DLS.max_damping, 'DLS maximum damping k_max', '', 0.0, 1.0),
            ParameterSpec('damping_threshold', DLS.damping_threshold,
                          'smallest singular value below which damping starts', '', 1e-6, 1.0),
            ParameterSpec('slow_condition', DLS.slow_condition, 'Jacobian condition number where '
                          'Cartesian motion starts to slow (MoveIt Servo: 17)', '', 1.0, 1e6),
            ParameterSpec('halt_condition', DLS.halt_condition, 'Jacobian condition number where '
                          'Cartesian motion halts (MoveIt Servo: 30)', '', 1.0, 1e6),
            ParameterSpec('frame_id', 'panda_link0', 'frame of the end-effector pose'),
        ]

    def make_runner(self, p: Any) -> PandaRunner:
        return PandaRunner(p, mode=self.mode, arm=self.arm)


main = main_for(PandaNode)
