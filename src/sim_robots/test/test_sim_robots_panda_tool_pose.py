"""``PandaRunner.tool`` (one ``pin.SE3ToXYZQUAT`` call) against what it replaced, the translation
and ``pin.Quaternion(rotation).coeffs()`` of Pinocchio's tool placement, bit for bit, over random
joint positions (beyond the limits too, so every branch of the matrix-to-quaternion conversion
is met), and against a hand check: the quaternion rotates as the placement's rotation matrix."""

import numpy as np
import pinocchio as pin

from sim_robots.core.runners import PandaRunner
from sim_robots.offline import PandaCore


def test_the_tool_pose_has_the_bits_of_the_placement_and_its_quaternion():
    runner = PandaRunner(PandaCore.resolve(overrides={'mode': 'joint_velocity'}))
    sim, rng = runner.robot, np.random.default_rng(4)
    lower, upper = sim.q_lower - 2.0, sim.q_upper + 2.0
    largest = set()
    for q in rng.uniform(lower, upper, size=(5000, 7)):
        sim.q = q
        position, quaternion = runner.tool()
        placement = sim.tool_pose()
        assert np.array_equal(position, placement.translation)
        assert np.array_equal(quaternion, pin.Quaternion(placement.rotation).coeffs())
        x, y, z, w = quaternion
        by_hand = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
        np.testing.assert_allclose(by_hand, placement.rotation, rtol=0, atol=1e-12)
        largest.add(int(np.argmax(np.abs(quaternion))))
    assert largest == {0, 1, 2, 3}  # the conversion's four branches
