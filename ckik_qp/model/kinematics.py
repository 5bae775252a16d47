"""Forward kinematics and world-frame Jacobian at the gripper tip (paper Sec. III).

Frames follow Sec. III.A. For segment ``t`` with bending angle ``theta`` and
bending-plane angle ``delta`` (base frame ``{tb}`` to end frame ``{te}``):

.. math::

    {}^{tb}p_{te} = L_t\\,[\\cos\\delta\\, f_c(\\theta),\\ -\\sin\\delta\\, f_c(\\theta),\\ f_s(\\theta)]^T
    \\qquad \\text{(eq. 14)}

with ``f_s = sin t / t`` and ``f_c = (1 - cos t)/t`` (:mod:`ckik_qp.model.arc`), and
``{}^{tb}R_{te}`` the rotation by ``theta`` about the bending-plane normal
``n = (sin delta, cos delta, 0)`` (eq. 15; equivalently
``R_z(-delta) R_y(theta) R_z(delta)``). The chain is eq. (18)::

    {w} --R_z(phi), (0,0,L0)--> {1b} --seg 1--> {1e} --(0,0,Lr1)--> {2b} ... {Ne} --(0,0,Lg)--> {g}

The Jacobian (eq. 19) maps configuration velocity to the world-frame twist of the
gripper tip, linear rows first (mm/s per unit, then rad/s per unit). Its columns
are built from the segment Jacobians of eqs. (16), (17) rotated into the world,
plus the lever arm ``omega x (p_g - p_te)`` (the ``T_t`` blocks of eq. 19).

Every function accepts a single configuration ``(n,)`` or a batch ``(..., n)``.
"""

from __future__ import annotations

from typing import NamedTuple, cast

import numpy as np
from numpy.typing import ArrayLike

from ckik_qp.compiled.workspace import workspace
from ckik_qp.exceptions import InvalidInput
from ckik_qp.model.arc import arc_functions
from ckik_qp.model.kernels import fk_jacobian
from ckik_qp.model.robot import Robot
from ckik_qp.validation import FloatArray


class Pose(NamedTuple):
    """Position (mm, ``(..., 3)``) and rotation matrix (``(..., 3, 3)``) in the world frame."""

    position: FloatArray
    rotation: FloatArray


class Kinematics(NamedTuple):
    """FK and Jacobian of one evaluation (shapes ``(...,3)``, ``(...,3,3)``, ``(...,6,n)``)."""

    position: FloatArray
    rotation: FloatArray
    jacobian: FloatArray


class SegmentGeometry(NamedTuple):
    """Local geometry of one segment (base-frame quantities, shapes with leading axes)."""

    position: FloatArray  # (..., 3)  tb_p_te, mm
    rotation: FloatArray  # (..., 3, 3)  tb_R_te
    dp_dtheta: FloatArray  # (..., 3)  mm/rad
    dp_ddelta: FloatArray  # (..., 3)  mm/rad
    w_theta: FloatArray  # (..., 3)  eq. (17), first column
    w_delta: FloatArray  # (..., 3)  eq. (17), second column


def segment_geometry(theta: ArrayLike, delta: ArrayLike, length: float) -> SegmentGeometry:
    """Eqs. (14)-(17) for one segment, exact at ``theta = 0``.

    Args:
        theta: Bending angle in rad (any shape).
        delta: Bending-plane angle in rad (same shape).
        length: Backbone length ``L_t`` in mm.
    """
    a = arc_functions(theta)
    delta = np.asarray(delta, dtype=float)
    cd, sd = np.cos(delta), np.sin(delta)
    zero = np.zeros_like(cd)
    L = length
    p = np.stack([L * cd * a.fc, -L * sd * a.fc, L * a.fs], -1)
    dp_t = np.stack([L * cd * a.dfc, -L * sd * a.dfc, L * a.dfs], -1)
    dp_d = np.stack([-L * sd * a.fc, -L * cd * a.fc, zero], -1)
    w_t = np.stack([sd, cd, zero], -1)
    w_d = np.stack([cd * a.sin, -sd * a.sin, -a.one_minus_cos], -1)
    omc = a.one_minus_cos
    s = a.sin
    R = np.stack(
        [
            np.stack([1.0 - omc * cd * cd, omc * sd * cd, s * cd], -1),
            np.stack([omc * sd * cd, 1.0 - omc * sd * sd, -s * sd], -1),
            np.stack([-s * cd, s * sd, a.cos], -1),
        ],
        axis=-2,
    )
    return SegmentGeometry(p, R, dp_t, dp_d, w_t, w_d)


def _as_batch(robot: Robot, q: ArrayLike) -> FloatArray:
    arr = np.asarray(q, dtype=float)
    if arr.ndim == 0 or arr.shape[-1] != robot.n:
        raise InvalidInput("configuration", q, f"an array whose last axis has {robot.n} entries {robot.names}")
    return arr


def _rot_z(phi: FloatArray) -> FloatArray:
    c, s = np.cos(phi), np.sin(phi)
    z, o = np.zeros_like(c), np.ones_like(c)
    return np.stack([np.stack([c, -s, z], -1), np.stack([s, c, z], -1), np.stack([z, z, o], -1)], -2)


def _mv(R: FloatArray, v: FloatArray) -> FloatArray:
    return np.asarray(np.einsum("...ij,...j->...i", R, v))


class Frames(NamedTuple):
    """World frames along the chain, for drawing and for tests.

    Attributes:
        segment_bases: ``(..., N, 4, 4)`` homogeneous transforms of ``{tb}``.
        segment_ends: ``(..., N, 4, 4)`` homogeneous transforms of ``{te}``.
        tip: ``(..., 4, 4)`` transform of the gripper tip ``{g}``.
    """

    segment_bases: FloatArray
    segment_ends: FloatArray
    tip: FloatArray


def _chain(
    robot: Robot, q: FloatArray, want_jacobian: bool, want_frames: bool = False
) -> tuple[FloatArray, FloatArray, FloatArray | None, Frames | None]:
    shape = q.shape[:-1]
    R = _rot_z(q[..., 1])
    p = np.zeros((*shape, 3))
    p[..., 2] = q[..., 0]
    # Per column: world angular velocity, world linear velocity of its reference point,
    # and that reference point (the lever arm is p_g - point).
    omegas: list[FloatArray] = []
    v_points: list[FloatArray] = []
    points: list[FloatArray] = []
    ez = np.zeros((*shape, 3))
    ez[..., 2] = 1.0
    zero3 = np.zeros((*shape, 3))
    if want_jacobian:
        omegas += [zero3, ez]
        v_points += [ez, zero3]
        points += [zero3, zero3]
    bases, ends = [], []
    for t, seg in enumerate(robot.segments):
        g = segment_geometry(q[..., 2 + 2 * t], q[..., 3 + 2 * t], seg.length)
        if want_frames:
            bases.append(_homogeneous(R, p))
        p_end = p + _mv(R, g.position)
        if want_jacobian:
            omegas += [_mv(R, g.w_theta), _mv(R, g.w_delta)]
            v_points += [_mv(R, g.dp_dtheta), _mv(R, g.dp_ddelta)]
            points += [p_end, p_end]
        R = R @ g.rotation
        p = p_end
        if want_frames:
            ends.append(_homogeneous(R, p))
        stem = robot.stems[t] if t < len(robot.stems) else robot.gripper
        p = p + stem * R[..., :, 2]
    J = None
    if want_jacobian:
        W = np.stack(omegas, -1)  # (..., 3, n)
        V = np.stack(v_points, -1)
        P = np.stack(points, -1)
        arm = p[..., :, None] - P
        V = V + np.cross(W, arm, axis=-2)
        J = np.concatenate([V, W], axis=-2)
    frames = None
    if want_frames:
        frames = Frames(np.stack(bases, -3), np.stack(ends, -3), _homogeneous(R, p))
    return p, R, J, frames


def _homogeneous(R: FloatArray, p: FloatArray) -> FloatArray:
    T = np.zeros((*R.shape[:-2], 4, 4))
    T[..., :3, :3] = R
    T[..., :3, 3] = p
    T[..., 3, 3] = 1.0
    return T


def forward(robot: Robot, q: ArrayLike) -> Pose:
    """Gripper-tip pose in the world frame (eq. 18).

    Args:
        robot: The manipulator.
        q: Configuration(s) ``(..., n)`` in mm and rad.

    Returns:
        Position in mm and rotation matrix.
    """
    p, R, _, _ = _chain(robot, _as_batch(robot, q), want_jacobian=False)
    return Pose(p, R)


def jacobian(robot: Robot, q: ArrayLike) -> FloatArray:
    """World-frame Jacobian of the gripper tip, ``(..., 6, n)``, linear rows first (eq. 19)."""
    return forward_and_jacobian(robot, q).jacobian


def forward_and_jacobian(robot: Robot, q: ArrayLike) -> Kinematics:
    """FK and Jacobian sharing one pass along the chain.

    A single configuration goes through the compiled kernel of
    :mod:`ckik_qp.model.kernels`; a batch through the array code of this module.
    """
    qa = _as_batch(robot, q)
    if qa.ndim == 1:
        p = np.empty(3)
        R = np.empty((3, 3))
        J = np.empty((6, robot.n))
        fk_jacobian(np.ascontiguousarray(qa), robot.lengths, robot.offsets, p, R, J, workspace(robot.n))
        return Kinematics(p, R, J)
    return forward_and_jacobian_reference(robot, qa)


def forward_and_jacobian_reference(robot: Robot, q: ArrayLike) -> Kinematics:
    """The array implementation of :func:`forward_and_jacobian` (any leading axes)."""
    p, R, J, _ = _chain(robot, _as_batch(robot, q), want_jacobian=True)
    return Kinematics(p, R, cast(FloatArray, J))


def frames(robot: Robot, q: ArrayLike) -> Frames:
    """World transforms of every segment base and end and of the gripper tip."""
    _, _, _, fr = _chain(robot, _as_batch(robot, q), want_jacobian=False, want_frames=True)
    return cast(Frames, fr)


def backbone(robot: Robot, q: ArrayLike, samples: int = 24) -> list[FloatArray]:
    """Points along the manipulator's backbone for drawing, one array per part.

    Returns, for a single configuration, a list ``[stem0, arc1, stem1, arc2, ...,
    gripper]`` of ``(k, 3)`` arrays in mm: the base stem from the world origin to
    ``{1b}``, each bent segment sampled at ``samples`` points along its arc (the
    arc of length ``s L_t`` has bending angle ``s theta_t``, so every sample is a
    point of the model, eq. 14), the rigid stems, and the gripper.
    """
    qa = _as_batch(robot, q)
    if qa.ndim != 1:
        raise InvalidInput("configuration", q, "a single configuration for drawing")
    fr = frames(robot, qa)
    parts: list[FloatArray] = [np.array([[0.0, 0.0, 0.0], fr.segment_bases[0, :3, 3]])]
    s = np.linspace(0.0, 1.0, samples)
    for t, seg in enumerate(robot.segments):
        Tb = fr.segment_bases[t]
        g = segment_geometry(s * qa[2 + 2 * t], np.full_like(s, qa[3 + 2 * t]), 1.0)
        local = g.position * (s * seg.length)[:, None]  # length s*L at angle s*theta
        parts.append(Tb[:3, 3] + local @ Tb[:3, :3].T)
        end = fr.segment_ends[t]
        nxt = fr.segment_bases[t + 1, :3, 3] if t + 1 < robot.n_segments else fr.tip[:3, 3]
        parts.append(np.array([end[:3, 3], nxt]))
    return parts
