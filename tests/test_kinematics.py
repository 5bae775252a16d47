"""Forward kinematics and Jacobian (paper eqs. 14-19)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ckik_qp import backbone, forward, forward_and_jacobian, frames
from ckik_qp.model.arc import SERIES_BELOW, arc_functions
from ckik_qp.model.kernels import arc_scalar
from ckik_qp.model.kinematics import forward_and_jacobian_reference

from .jacobian_check import assert_jacobian_matches
from .problems import ROBOTS, random_configurations, special_configurations


# ----------------------------------------------------------------- independent FK
def _rx(a: float) -> np.ndarray:
    return np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])


def _ry(a: float) -> np.ndarray:
    return np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])


def _rz(a: float) -> np.ndarray:
    return np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])


def _T(R: np.ndarray, p) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p
    return T


def _segment_transform(theta: float, delta: float, L: float) -> np.ndarray:
    """The arc as an integral of its unit tangent (Gauss-Legendre), not eq. (14).

    The bending plane at angle -delta about z: the backbone frame at arc length s
    is Rz(-delta) Ry(s theta / L) Rz(delta); its z axis is the tangent.
    """
    x, wts = np.polynomial.legendre.leggauss(40)
    s = 0.5 * (x + 1.0)
    tangent = lambda u: _rz(-delta) @ _ry(u * theta) @ np.array([0.0, 0.0, 1.0])  # noqa: E731
    p = 0.5 * L * sum(w * tangent(u) for u, w in zip(s, wts, strict=True))
    return _T(_rz(-delta) @ _ry(theta) @ _rz(delta), p)


def independent_fk(robot, q) -> np.ndarray:
    T = _T(_rz(q[1]), [0, 0, q[0]])
    for t, seg in enumerate(robot.segments):
        T = T @ _segment_transform(q[2 + 2 * t], q[3 + 2 * t], seg.length)
        off = robot.stems[t] if t < len(robot.stems) else robot.gripper
        T = T @ _T(np.eye(3), [0, 0, off])
    return T


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_fk_equals_composition_of_homogeneous_transforms(name):
    robot = ROBOTS[name]
    qs = np.vstack([random_configurations(robot, 40, seed=5), special_configurations(robot)])
    for q in qs:
        T = independent_fk(robot, q)
        pose = forward(robot, q)
        np.testing.assert_allclose(pose.position, T[:3, 3], atol=1e-9)
        np.testing.assert_allclose(pose.rotation, T[:3, :3], atol=1e-12)


def test_paper_robot_straight_and_home():
    robot = ROBOTS["paper"]
    pose = forward(robot, np.zeros(6))
    np.testing.assert_allclose(pose.position, [0, 0, 40 + 20 + 60 + 20])
    np.testing.assert_allclose(pose.rotation, np.eye(3))


def test_segment_bends_towards_cos_delta_minus_sin_delta():
    # Eq. (14): the tip of a bent segment moves along (cos delta, -sin delta) in its base frame.
    robot = ROBOTS["one_segment"]
    delta = 0.7
    p = forward(robot, [0.0, 0.0, 0.5, delta]).position
    d = p[:2] / np.linalg.norm(p[:2])
    np.testing.assert_allclose(d, [math.cos(delta), -math.sin(delta)], atol=1e-12)


# ----------------------------------------------------------------------- Jacobian
@pytest.mark.parametrize("name", sorted(ROBOTS))
@pytest.mark.parametrize("impl", ["kernel", "reference"])
def test_jacobian_matches_central_differences(name, impl):
    robot = ROBOTS[name]
    fk = lambda q: tuple(forward(robot, q))  # noqa: E731
    jac = {
        "kernel": lambda q: forward_and_jacobian(robot, q).jacobian,
        "reference": lambda q: forward_and_jacobian_reference(robot, q).jacobian,
    }[impl]
    qs = np.vstack([random_configurations(robot, 60, seed=11), special_configurations(robot)])
    for q in qs:
        assert_jacobian_matches(fk, jac, q)


@pytest.mark.parametrize("theta", [0.0, 1e-12, 1e-9, 1e-6, 1e-3])
def test_jacobian_at_small_theta_is_exact_limit(theta):
    # As theta -> 0 the delta column of a segment vanishes and the theta column
    # tends to a finite limit: the Jacobian must be continuous there.
    robot = ROBOTS["paper"]
    q = np.array([50.0, 0.2, theta, 0.9, 1.0, 0.3])
    J = forward_and_jacobian(robot, q).jacobian
    J0 = forward_and_jacobian(robot, np.array([50.0, 0.2, 0.0, 0.9, 1.0, 0.3])).jacobian
    assert np.isfinite(J).all()
    np.testing.assert_allclose(J, J0, rtol=0, atol=500 * theta + 1e-12)  # |dJ/dtheta| < 500 here
    if theta == 0.0:
        np.testing.assert_allclose(J0[3:, 3], 0.0, atol=1e-15)  # delta1 does not rotate the tip


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_kernel_equals_reference_and_batches(name):
    robot = ROBOTS[name]
    qs = np.vstack([random_configurations(robot, 30, seed=2), special_configurations(robot)])
    batch = forward_and_jacobian(robot, qs.reshape(-1, 1, robot.n))
    for i, q in enumerate(qs):
        single = forward_and_jacobian(robot, q)
        for a, b in zip(single, batch, strict=True):
            np.testing.assert_allclose(a, b[i, 0], atol=1e-12)


def test_frames_and_backbone_come_from_the_model():
    robot = ROBOTS["three_segment"]
    for q in random_configurations(robot, 10, seed=4):
        fr = frames(robot, q)
        pose = forward(robot, q)
        np.testing.assert_allclose(fr.tip[:3, 3], pose.position, atol=1e-12)
        parts = backbone(robot, q)
        np.testing.assert_allclose(parts[-1][-1], pose.position, atol=1e-9)
        for t in range(robot.n_segments):  # each arc ends at its segment's end frame
            np.testing.assert_allclose(parts[1 + 2 * t][-1], fr.segment_ends[t, :3, 3], atol=1e-9)


# ---------------------------------------------------------------- arc functions
def test_arc_functions_exact_at_zero():
    a = arc_functions(0.0)
    assert (a.fs, a.fc, a.dfs, a.dfc) == (1.0, 0.0, 0.0, 0.5)
    assert arc_scalar(0.0)[:4] == (1.0, 0.0, 0.0, 0.5)


@pytest.mark.parametrize("t", [1e-9, 1e-6, 1e-3, 0.1, 0.3, SERIES_BELOW - 1e-12, SERIES_BELOW, 1.0, 2.5, -0.2, -1.7])
def test_arc_functions_match_high_precision(t):
    from fractions import Fraction

    # Reference: the series summed in exact rational arithmetic to 30 terms.
    x = Fraction(t)
    fs = sum(Fraction((-1) ** k, math.factorial(2 * k + 1)) * x ** (2 * k) for k in range(30))
    fc = sum(Fraction((-1) ** k, math.factorial(2 * k + 2)) * x ** (2 * k + 1) for k in range(30))
    dfs = sum(Fraction((-1) ** k * 2 * k, math.factorial(2 * k + 1)) * x ** (2 * k - 1) for k in range(1, 30))
    dfc = sum(Fraction((-1) ** k * (2 * k + 1), math.factorial(2 * k + 2)) * x ** (2 * k) for k in range(30))
    a = arc_functions(t)
    s = arc_scalar(t)
    for got, want in [(a.fs, fs), (a.fc, fc), (a.dfs, dfs), (a.dfc, dfc)]:
        assert abs(float(got) - float(want)) <= 4e-15 * max(1.0, abs(float(want)))
    for got, want in zip(s[:4], (fs, fc, dfs, dfc), strict=True):
        assert abs(got - float(want)) <= 4e-15 * max(1.0, abs(float(want)))


def test_kernels_without_numba_match_reference():
    # The plain-Python path of ckik_qp.model.kernels (no numba) must give the same numbers.
    import os
    import subprocess
    import sys

    code = (
        "import numpy as np, ckik_qp.compiled as cc; assert not cc.HAVE_NUMBA\n"
        "from ckik_qp import paper, forward_and_jacobian\n"
        "from ckik_qp.model.kinematics import forward_and_jacobian_reference as ref\n"
        "r = paper(); q = np.array([50.0, 0.3, 1e-7, 0.2, 1.9, -2.0])\n"
        "a, b = forward_and_jacobian(r, q), ref(r, q)\n"
        "print(max(float(np.abs(x - y).max()) for x, y in zip(a, b)))\n"
    )
    env = dict(os.environ, CKIK_NO_NUMBA="1")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert float(out.stdout) < 1e-12
