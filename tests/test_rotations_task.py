"""Rotation log/exp, pose error (eq. 4), commanded twist (eq. 5) and their kernels."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ckik_qp import InvalidInput, Target, TwistMode, commanded_twist, paper, pose_error
from ckik_qp.compiled.workspace import workspace
from ckik_qp.model.kernels import error_and_twist, log_so3_scalar
from ckik_qp.model.rotations import angle_axis, exp_so3, log_so3


def _random_rotvecs(count: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    axes = rng.normal(size=(count, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    angles = np.concatenate(
        [
            rng.uniform(0, math.pi, count - 8),
            [0.0, 1e-12, 1e-8, 1e-4, math.pi - 1e-3, math.pi - 1e-7, math.pi - 1e-10, math.pi],
        ]
    )
    return axes * angles[:, None]


def test_exp_log_round_trip_including_near_pi():
    r = _random_rotvecs(400, 0)
    R = exp_so3(r)
    np.testing.assert_allclose(R @ np.swapaxes(R, -1, -2), np.broadcast_to(np.eye(3), R.shape), atol=1e-14)
    back = log_so3(R)
    angle = np.linalg.norm(r, axis=1)
    for i in range(len(r)):
        if angle[i] > math.pi - 1e-6:  # r and -r are the same rotation at pi
            np.testing.assert_allclose(exp_so3(back[i]), R[i], atol=1e-9)
        else:
            np.testing.assert_allclose(back[i], r[i], atol=1e-9)
        out = np.empty(3)
        log_so3_scalar(np.ascontiguousarray(R[i]), out)
        np.testing.assert_allclose(out, back[i], atol=1e-12)


def test_angle_axis_of_identity_is_zero():
    angle, axis = angle_axis(np.eye(3))
    assert angle == 0.0 and not axis.any()


def test_twist_saturated_equals_eq5_far_and_full_step_near():
    robot = paper()
    target = Target.from_configuration(robot, [70.0, 0.1, 1.0, 0.5, 1.0, 0.2])
    for q, far in ([[40.0, 0.1, 1.0, 0.5, 1.0, 0.2], True], [[70.00001, 0.1, 1.0, 0.5, 1.0, 0.2], False]):
        from ckik_qp import forward

        pose = forward(robot, q)
        err = pose_error(target, pose.position, pose.rotation)
        v_sat, _ = commanded_twist(err, 1e-3, 100.0, math.pi / 2, TwistMode.SATURATED)
        v_con, _ = commanded_twist(err, 1e-3, 100.0, math.pi / 2, TwistMode.CONSTANT)
        np.testing.assert_allclose(np.linalg.norm(v_con), 100.0)
        if far:
            np.testing.assert_allclose(v_sat, v_con)
        else:  # a full step: v dt equals the error
            np.testing.assert_allclose(v_sat * 1e-3, err.position_vector, atol=1e-15)


@pytest.mark.parametrize("mode", list(TwistMode))
def test_error_and_twist_kernel_matches_reference(mode):
    rng = np.random.default_rng(7)
    for r1, r2 in zip(_random_rotvecs(50, 1), _random_rotvecs(50, 2), strict=True):
        R, Rt = exp_so3(r1), exp_so3(r2)
        p, pt = rng.normal(size=3) * 50, rng.normal(size=3) * 50
        if rng.uniform() < 0.3:
            pt = p + 1e-6 * rng.normal(size=3)
        target = Target(pt, Rt)
        err = pose_error(target, p, R)
        v, w = commanded_twist(err, 1e-3, 100.0, 1.5, mode)
        e_out, tw = np.empty(6), np.empty(6)
        ep, er = error_and_twist(p, R, pt, Rt, 1e-3, 100.0, 1.5, mode is TwistMode.SATURATED, e_out, tw, workspace(6))
        np.testing.assert_allclose([ep, er], [err.position, err.orientation], atol=1e-12)
        np.testing.assert_allclose(tw, np.concatenate([v, w]), atol=1e-9)


def test_target_rejects_non_rotation():
    with pytest.raises(InvalidInput, match=r"target\.rotation: .*orthonormal"):
        Target(np.zeros(3), 2 * np.eye(3))
    with pytest.raises(InvalidInput, match=r"target\.position: .*3 real numbers"):
        Target(np.zeros(2), np.eye(3))
    with pytest.raises(InvalidInput, match=r"twist: got 'literal', expected one of 'saturated', 'constant'"):
        TwistMode.parse("literal")
