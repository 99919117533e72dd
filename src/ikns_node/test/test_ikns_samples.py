"""``read_arm_sample``'s direct read against ``JointNameMap.read`` (the reference it must equal):
the same q and q-dot for rosbags arrays, rclpy ``array('d')`` and lists, names in any order and
with extra joints; and for every bad message (NaN, infinity, implausible, missing joint, length
mismatch, empty velocity with ``message``) the same refusal, cause and text."""

from __future__ import annotations

from array import array
from types import SimpleNamespace

import numpy as np
import pytest

from ikns_node.core.samples import read_arm_sample
from ikns_node.core.velocity import JointVelocityEstimator
from srl_common.conversions import (
    PLAUSIBLE_JOINT_POSITION_RAD,
    PLAUSIBLE_JOINT_VELOCITY_RAD_S,
    InvalidMessage,
    JointNameMap,
)

JOINTS = [f'j{i}' for i in range(7)]


def _reference(joint_map, msg, source):
    """The reading before: JointNameMap.read for both fields."""
    q = joint_map.read(msg, 'position', limit=PLAUSIBLE_JOINT_POSITION_RAD)
    if source == 'kalman' or (source == 'auto' and len(msg.velocity) == 0):
        return q, None
    try:
        qdot = joint_map.read(msg, 'velocity', required=source == 'message',
                              limit=PLAUSIBLE_JOINT_VELOCITY_RAD_S)
    except InvalidMessage as error:
        raise InvalidMessage('velocity_' + error.cause, str(error)) from None
    return q, qdot


def _outcome(function):
    try:
        return 'ok', function()
    except InvalidMessage as error:
        return error.cause, str(error)


def _messages(rng):
    for kind in ('ndarray', 'array', 'list'):
        for case in ('good', 'extra', 'nan', 'inf', 'implausible', 'missing', 'length', 'no_velocity',
                     'velocity_nan', 'velocity_implausible'):
            names = list(rng.permutation(JOINTS))
            position, velocity = rng.uniform(-2, 2, 7), rng.uniform(-3, 3, 7)
            if case == 'extra':
                names = [*names, 'other']
                position, velocity = np.append(position, 9.0), np.append(velocity, 1.0)
            elif case in ('nan', 'inf', 'implausible'):
                position[3] = {'nan': np.nan, 'inf': np.inf, 'implausible': 50.0}[case]
            elif case == 'missing':
                names[2] = 'unknown'
            elif case == 'length':
                position = position[:6]
            elif case == 'no_velocity':
                velocity = np.empty(0)
            elif case == 'velocity_nan':
                velocity[0] = np.nan
            elif case == 'velocity_implausible':
                velocity[6] = -500.0
            convert = {'ndarray': lambda v: v, 'array': lambda v: array('d', v.tolist()),
                       'list': lambda v: v.tolist()}[kind]
            yield SimpleNamespace(name=names, position=convert(position), velocity=convert(velocity))


@pytest.mark.parametrize('source', ['auto', 'message', 'kalman'])
def test_the_direct_read_equals_joint_name_map_read(source):
    rng = np.random.default_rng(0)
    joint_map, reference_map = JointNameMap(JOINTS), JointNameMap(JOINTS)
    estimator = JointVelocityEstimator(7)
    compared = 0
    for step, msg in enumerate(_messages(rng)):
        got = _outcome(lambda m=msg, t=step * 10**7: read_arm_sample(joint_map, estimator, m, t, source))
        expected = _outcome(lambda m=msg: _reference(reference_map, m, source))
        assert got[0] == expected[0]
        if got[0] != 'ok':
            assert got[1] == expected[1]
            continue
        compared += 1
        np.testing.assert_array_equal(got[1][0], expected[1][0])
        if expected[1][1] is not None:
            np.testing.assert_array_equal(got[1][1], expected[1][1])
        assert got[1][0].dtype == np.float64 and got[1][0].shape == (7,)
    assert compared >= 6
