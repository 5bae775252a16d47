"""The reflection of ``theta_boundary: reflect``: ``(theta, delta) -> (-theta, delta + pi)`` is the same arc.

The loop applies :func:`ckik_qp.ik.rules.reflect_thetas` to every negative
reflectable ``theta``. These tests check the mapping itself on configurations
far from ``theta = 0`` (where a wrong mapping is plainly visible): the gripper
pose and the range of the Jacobian must not change, to 1e-9.
"""

from __future__ import annotations

import numpy as np
import pytest

from ckik_qp import forward, jacobian, paper, three_segment
from ckik_qp.ik.engine import step_limits
from ckik_qp.ik.rules import reflect_thetas
from ckik_qp.ik.settings import LoopSettings, ThetaBoundary


def _projector(J: np.ndarray) -> np.ndarray:
    """Orthogonal projector onto the range of ``J``."""
    U, s, _ = np.linalg.svd(J, full_matrices=False)
    U = U[:, s > 1e-9 * s[0]]
    return U @ U.T


@pytest.mark.parametrize("make", [paper, three_segment], ids=["paper", "three_segment"])
@pytest.mark.parametrize("seed", range(20))
def test_a_reflection_changes_neither_the_pose_nor_the_jacobian_range(make, seed):
    robot = make()
    settings = LoopSettings(theta_boundary=ThetaBoundary.REFLECT)
    lower, reflectable = step_limits(robot, settings)
    rng = np.random.default_rng(seed)
    lo = np.where(np.isfinite(lower), lower, -np.pi)  # phi and delta are unbounded
    hi = np.where(np.isfinite(robot.upper), robot.upper, np.pi)
    q = rng.uniform(lo, hi)
    thetas = np.flatnonzero(reflectable)
    q[thetas] = -rng.uniform(0.2, 1.0, thetas.size) * robot.upper[thetas]  # clearly negative
    reflected = q.copy()
    assert reflect_thetas(reflected, reflectable) == thetas.size
    assert (reflected[thetas] > 0).all() and (np.abs(reflected[thetas + 1]) <= np.pi).all()
    before, after = forward(robot, q), forward(robot, reflected)
    np.testing.assert_allclose(after.position, before.position, rtol=0, atol=1e-9)
    np.testing.assert_allclose(after.rotation, before.rotation, rtol=0, atol=1e-9)
    np.testing.assert_allclose(_projector(jacobian(robot, reflected)), _projector(jacobian(robot, q)), atol=1e-9)


def test_only_negative_reflectable_thetas_are_touched():
    robot = paper()
    _, reflectable = step_limits(robot, LoopSettings(theta_boundary=ThetaBoundary.REFLECT))
    q = np.array([100.0, 0.3, 0.4, -3.0, -0.5, 3.0])
    mask = reflectable.copy()
    mask[4] = False  # the second theta is not reflectable here
    out = q.copy()
    assert reflect_thetas(out, mask) == 0  # theta1 = 0.4 is positive, theta2 is not reflectable
    np.testing.assert_array_equal(out, q)
    out[2] = -0.4
    assert reflect_thetas(out, mask) == 1
    np.testing.assert_array_equal(out, [100.0, 0.3, 0.4, -3.0 + np.pi, -0.5, 3.0])
