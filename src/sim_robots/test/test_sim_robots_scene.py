"""The robots' markers (sim_robots.core.scene through the runners): where the robot and its
targets are drawn, checked against the published pose, the parameters and Pinocchio."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pinocchio as pin
import pytest

from sim_robots.core.runners import ExtraFingerRunner, PandaRunner, PlanarXraRunner
from sim_robots.parameters import PANDA_MODE, extra_finger_specs, panda_specs, planar_xra_specs
from srl_common.conversions import MODE_POSITION
from srl_common.markers import DELETE, LINE_STRIP, SPHERE
from srl_common.parameters import resolve_parameters
from srl_common.robot_models import panda_arm_model

MS = 1_000_000


def command(stamp_ns, names, values, target=None):
    sec, nanosec = divmod(stamp_ns, 10**9)
    point = SimpleNamespace(x=0.0, y=0.0, z=0.0) if target is None else SimpleNamespace(
        x=target[0], y=target[1], z=target[2])
    return SimpleNamespace(header=SimpleNamespace(stamp=SimpleNamespace(sec=sec, nanosec=nanosec)),
                           source='test', dof_names=list(names), dof_modes=[MODE_POSITION] * len(names),
                           values=np.array(values, dtype=float), valid=True, has_target=target is not None,
                           target_id='cup' if target is not None else '', target=point)


def by_id(markers):
    return {(m.namespace, m.marker_id): m for m in markers}


def drive(runner, names, values, seconds, target=None, rate=100):
    runner.step(0.0)
    for k in range(1, round(seconds * rate) + 1):
        now_ns = k * (10**9 // rate)
        runner.command(command(now_ns, names, values, target), now_ns)
        runner.step(now_ns * 1e-9)
        runner.contact_changes()


def test_the_finger_is_drawn_from_its_base_to_the_published_fingertip():
    runner = ExtraFingerRunner(resolve_parameters(extra_finger_specs(), 'extra_finger', (),
                                                  {'object_width': 0.04}))
    drive(runner, ['closure'], [1.0], 1.0)
    markers = by_id(runner.markers())
    tip, _ = runner.tool()
    link, sphere = markers['extra_finger', 0], markers['extra_finger', 1]
    assert link.kind == LINE_STRIP and link.frame_id == 'extra_finger_base'
    np.testing.assert_allclose(link.points, [(0.0, 0.0, 0.0), tip], atol=1e-15)
    assert sphere.kind == SPHERE and sphere.position == pytest.approx(tip)
    assert sphere.colour[0] > sphere.colour[2]   # red: grasping the 4 cm object
    assert markers['extra_finger/state', 0].text == 'closure 0.60, grip 8.0 N'   # 20 N x 0.4 squeeze


def test_the_xra_draws_its_targets_and_the_command_target_and_colours_the_touched_one():
    params = resolve_parameters(planar_xra_specs(), 'planar_xra', (), {
        'target_ids': ['left', 'right'], 'target_positions': [0.3, 0.08, 0.0, 0.3, -0.08, 0.0],
        'target_radii': [0.04, 0.06]})
    runner = PlanarXraRunner(params)
    before = by_id(runner.markers())
    assert [before['targets', k].position for k in (0, 1)] == [(0.3, 0.08, 0.0), (0.3, -0.08, 0.0)]
    assert [before['targets', k].scale[0] for k in (0, 1)] == [0.08, 0.12]
    assert ('command_target', 0) not in before
    # Extension 0.375 of 0.40 m: the end effector reaches x = 0.30 m, inside the command's 5 cm
    # target sphere at (0.30, 0, 0); rotation centred, so outside both fixed targets.
    drive(runner, ['rotation', 'extension'], [0.5, 0.375], 3.0, target=(0.30, 0.0, 0.0))
    after = by_id(runner.markers())
    tip, _ = runner.tool()
    assert after['planar_xra', 2].position == pytest.approx(tip)
    np.testing.assert_allclose(after['planar_xra', 1].points, [(0.10, 0.0, 0.0), tip], atol=1e-15)
    touched = after['command_target', 0]
    assert touched.position == (0.30, 0.0, 0.0) and touched.scale[0] == pytest.approx(0.10)
    assert touched.colour != after['targets', 0].colour == before['targets', 0].colour


def test_the_panda_is_drawn_through_its_joints_and_shows_the_move_target_it_then_reaches():
    arm = panda_arm_model()
    params = resolve_parameters([PANDA_MODE, *panda_specs('planar')], 'panda', (),
                                {'mode': 'planar', 'command_dofs': ['dof1', 'dof2'],
                                 'command_scales': [1.0, 1.0], 'command_signs': [1.0, 1.0]})
    runner = PandaRunner(params, arm=arm)
    first = by_id(runner.markers())
    assert first['target', 0].action == DELETE   # no move yet
    drive(runner, ['dof1', 'dof2'], [0.7, 0.4], 0.1)
    target = by_id(runner.markers())['target', 0]
    # Where the two planar joints' goals put the tool, the others where they are (Pinocchio).
    goal = runner.robot.q.copy()
    for joint, value in enumerate(runner.robot.position_targets):
        goal[joint] = value if np.isfinite(value) else goal[joint]
    data = arm.model.createData()
    pin.framesForwardKinematics(arm.model, data, goal)
    np.testing.assert_allclose(target.position, data.oMf[arm.tool_frame_id].translation, atol=1e-12)
    # The 4 s minimum-jerk move ends there.
    drive(runner, ['dof1', 'dof2'], [0.7, 0.4], 4.5)
    markers = by_id(runner.markers())
    tip, _ = runner.tool()
    np.testing.assert_allclose(tip, target.position, atol=1e-3)
    # The arm's line runs from the base through the 7 joint origins to the tool.
    line = markers['panda', 0]
    pin.framesForwardKinematics(arm.model, data, runner.robot.q)
    expected = [np.zeros(3), *(data.oMi[i].translation for i in range(1, 8)), tip]
    np.testing.assert_allclose(line.points, expected, atol=1e-12)
