"""Executable ``planar_xra``: the chest-worn planar extra arm of seed 002 (lifecycle node)."""

from __future__ import annotations

from typing import Any

import numpy as np

from sim_robots.core.planar_xra import PlanarXra, XraParameters
from sim_robots.core.runners import PlanarXraRunner
from sim_robots.robot_node import RobotNode, common_specs
from srl_common.node_main import main_for
from srl_common.parameters import ParameterSpec

DEFAULTS = XraParameters()


class PlanarXraNode(RobotNode):
    """Joints xra_rotation (rad) and xra_extension (m); end effector in the chest frame;
    ``~/contacts`` with the fixed targets and the command's target sphere."""

    publishes_contacts = True

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('planar_xra', **kwargs)

    def robot_specs(self) -> list[ParameterSpec]:
        return [
            *common_specs(PlanarXra.axis_names, ('rotation', 'extension')),
            ParameterSpec('rotation_span', float(np.rad2deg(DEFAULTS.rotation_span)),
                          'base rotation span, centred on the chest forward axis', 'deg', 1.0, 180.0),
            ParameterSpec('rotation_speed', float(np.rad2deg(DEFAULTS.rotation_speed)),
                          'base rotation speed limit', 'deg/s', 0.1, 360.0),
            ParameterSpec('extension_range', DEFAULTS.extension_range, 'band travel', 'm', 0.01, 2.0),
            ParameterSpec('extension_speed', DEFAULTS.extension_speed, 'band speed limit', 'm/s',
                          0.001, 1.0),
            ParameterSpec('extension_resolution', DEFAULTS.extension_resolution, 'band position grid',
                          'm', 1e-5, 0.1),
            ParameterSpec('base_position', list(DEFAULTS.base_position), 'base in the chest frame (x, y, z)',
                          'm', -2.0, 2.0),
            ParameterSpec('reach_offset', DEFAULTS.reach_offset, 'base to end effector at zero extension',
                          'm', 0.0, 1.0),
            ParameterSpec('aim_at_command_target', False, 'set the rotation to the bearing of the '
                          "command's target when no command DoF drives it (seed 002's simplified "
                          'XRA)'),
            ParameterSpec('target_ids', [''], 'ids of fixed contact targets (empty string: none)'),
            ParameterSpec('target_positions', [0.0, 0.0, 0.0],
                          'target centres, x y z per target, chest frame', 'm'),
            ParameterSpec('target_radii', [0.05], 'target sphere radii', 'm', 0.0, 1.0),
            ParameterSpec('command_target_radius', 0.05, "radius of the command's target sphere "
                          '(seed 002: 5 cm; 0: ignore command targets)', 'm', 0.0, 1.0),
            ParameterSpec('frame_id', 'chest', 'frame of the end effector and targets'),
        ]

    def make_runner(self, p: Any) -> PlanarXraRunner:
        return PlanarXraRunner(p)


main = main_for(PlanarXraNode)
