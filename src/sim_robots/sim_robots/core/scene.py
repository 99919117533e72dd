"""What each robot shows on ``~/markers`` (no rclpy): the robot itself, drawn from the
simulator's state, and its targets, all in the robot's ``frame_id``.

The robot is drawn as lines and spheres, so a bag without TF (the wheel route has no tf2)
still shows it moving in Foxglove or RViz; with robot_state_publisher the URDF
(``descriptions``) draws it too. Namespaces: ``<robot>`` (links, tool), ``<robot>/state``
(text), ``targets`` and ``command_target`` (XRA), ``target`` (Panda). Built by the runners
(``runners``), so the node and the offline core publish the same markers.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from sim_robots.core.contacts import SphereTarget
from sim_robots.core.extra_finger import ExtraFinger
from sim_robots.core.panda import PandaSimulator
from sim_robots.core.planar_xra import PlanarXra
from srl_common.markers import Marker, delete, line_strip, sphere, text

ROBOT = (0.2, 0.5, 0.9, 1.0)
GRASP = (0.9, 0.3, 0.2, 1.0)
LABEL = (1.0, 1.0, 1.0, 1.0)
TARGET = (0.3, 0.6, 1.0, 0.35)
TOUCHED = (0.2, 0.9, 0.3, 0.6)
COMMAND_TARGET = (1.0, 0.6, 0.1, 0.5)
LINK_WIDTH = 0.01  # m
TEXT_HEIGHT = 0.015  # m


def extra_finger_markers(finger: ExtraFinger, frame_id: str) -> list[Marker]:
    """The phalanx (base to tip), the tip (red while grasping) and the closure and grip."""
    tip, _ = finger.fingertip()
    colour = GRASP if finger.grasping else ROBOT
    return [
        line_strip('extra_finger', 0, frame_id, [(0.0, 0.0, 0.0), tip], LINK_WIDTH, ROBOT),
        sphere('extra_finger', 1, frame_id, tip, 0.01, colour),
        text('extra_finger/state', 0, frame_id, tip + np.array([0.0, 0.0, 0.03]),
             f'closure {finger.closure:.2f}, grip {finger.grip_force:.1f} N', TEXT_HEIGHT, LABEL),
    ]


def planar_xra_markers(xra: PlanarXra, frame_id: str, targets: Sequence[SphereTarget],
                       command_target: SphereTarget | None, touched: set[str]) -> list[Marker]:
    """The arm (base, band to the end effector), the fixed targets (green while touched) and
    the latest command's target sphere."""
    base = np.asarray(xra.parameters.base_position, dtype=float)
    tip, _ = xra.end_effector()
    markers = [
        sphere('planar_xra', 0, frame_id, base, 0.025, ROBOT),
        line_strip('planar_xra', 1, frame_id, [base, tip], LINK_WIDTH, ROBOT),
        sphere('planar_xra', 2, frame_id, tip, 0.015, ROBOT),
    ]
    for k, target in enumerate(targets):
        colour = TOUCHED if target.target_id in touched else TARGET
        markers.append(sphere('targets', k, frame_id, target.centre, target.radius, colour))
        markers.append(text('targets/labels', k, frame_id,
                            np.asarray(target.centre) + np.array([0.0, 0.0, target.radius + 0.02]),
                            target.target_id, TEXT_HEIGHT, LABEL))
    if command_target is not None:
        colour = TOUCHED if command_target.target_id in touched else COMMAND_TARGET
        markers.append(sphere('command_target', 0, frame_id, command_target.centre, command_target.radius,
                              colour))
    return markers


class PandaMarkers:
    """The arm as a line through its joint origins to the tool, and the position target: the
    tool where the joints with a target (the ViPro move's goal) reach it, the others held."""

    def __init__(self, simulator: PandaSimulator) -> None:
        self.sim = simulator
        self.data = simulator.model.createData()  # its own: the simulator's data stays as it is

    def tool_position(self, q: np.ndarray) -> np.ndarray:
        model = self.sim.model
        pin.forwardKinematics(model, self.data, q)
        return pin.updateFramePlacement(model, self.data, self.sim.tool_frame).translation.copy()

    def markers(self, frame_id: str) -> list[Marker]:
        sim = self.sim
        tool = self.tool_position(sim.q)
        joints = [self.data.oMi[i].translation.copy() for i in range(1, sim.model.njoints)]
        markers = [
            line_strip('panda', 0, frame_id, [np.zeros(3), *joints, tool], LINK_WIDTH, ROBOT),
            sphere('panda', 1, frame_id, tool, 0.015, ROBOT),
        ]
        targets = sim.position_targets
        if np.isfinite(targets).any():
            goal = np.where(np.isfinite(targets), targets, sim.q)
            markers.append(sphere('target', 0, frame_id, self.tool_position(goal), 0.02, COMMAND_TARGET))
        else:
            markers.append(delete('target', 0, frame_id))
        return markers
