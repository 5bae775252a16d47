"""Target pose, pose error (eq. 4) and commanded twist (eq. 5).

Eq. (5) as printed commands a constant speed ``v_lim`` along the error direction.
With ``dt = 1 ms`` and ``v_lim = 100 mm/s`` that is a 0.1 mm step, ten times the
0.01 mm threshold, so the literal loop can never settle. The default
(``"saturated"``) therefore commands

.. math::

    v = \\min\\left(v_{lim}, \\frac{\\varepsilon_p}{\\Delta t}\\right) \\frac{p_t - p_c}{\\|p_t - p_c\\|},
    \\qquad
    \\omega = \\min\\left(\\omega_{lim}, \\frac{\\varepsilon_R}{\\Delta t}\\right) \\hat r

which equals eq. (5) far from the target and asks for a full step near it. The
literal form is available as ``"constant"``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from ckik_qp import validation as val
from ckik_qp.exceptions import InvalidInput
from ckik_qp.model.kinematics import forward
from ckik_qp.model.robot import Robot
from ckik_qp.model.rotations import exp_so3, log_so3
from ckik_qp.validation import FloatArray


class TwistMode(val.Option):
    """How the commanded twist is formed from the pose error."""

    SATURATED = "saturated"  #: ``min(v_lim, eps/dt)`` along the error (default)
    CONSTANT = "constant"  #: eq. (5) literally: ``v_lim`` along the error

    @classmethod
    def parse(cls, value: Any, field: str = "twist") -> TwistMode:
        """Return the mode named ``value`` or raise with the valid names."""
        return super().parse(value, field)


@dataclass(frozen=True)
class Target:
    """A target pose of the gripper tip in the world frame.

    Attributes:
        position: ``(3,)`` position in mm.
        rotation: ``(3, 3)`` rotation matrix (orthonormal, det +1).
    """

    position: FloatArray
    rotation: FloatArray

    def __post_init__(self) -> None:
        p = val.vector("target.position", self.position, 3)
        R = val.matrix("target.rotation", self.rotation, (3, 3))
        if not np.allclose(R @ R.T, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
            raise InvalidInput("target.rotation", R.tolist(), "an orthonormal 3x3 matrix with determinant +1")
        object.__setattr__(self, "position", p)
        object.__setattr__(self, "rotation", R)

    @classmethod
    def from_configuration(cls, robot: Robot, q: ArrayLike, *, field: str = "target.configuration") -> Target:
        """The pose the gripper tip has at configuration ``q`` (mm, rad)."""
        qa = robot.check_configuration(q, field, within_limits=False)
        pose = forward(robot, qa)
        return cls(pose.position, pose.rotation)

    @classmethod
    def from_axis_angle(cls, position: ArrayLike, axis_angle: ArrayLike) -> Target:
        """A target from a position (mm) and a rotation vector (axis times angle, rad).

        Raises:
            InvalidInput: The rotation vector's norm (the angle) exceeds
                :data:`MAX_ROTATION_ANGLE`: far beyond one turn, ``sin`` and ``cos`` of
                it keep no correct digit of the rotation meant.
        """
        r = val.vector("target.axis_angle", axis_angle, 3)
        angle = math.hypot(*(float(x) for x in r))  # no overflow for components up to 1e308
        if not angle <= MAX_ROTATION_ANGLE:
            raise InvalidInput(
                "target.axis_angle",
                [float(x) for x in r],
                f"a rotation vector (unit axis times angle) of norm at most {MAX_ROTATION_ANGLE:g} rad",
            )
        return cls(val.vector("target.position", position, 3), exp_so3(r))


#: Largest angle of a rotation vector, rad (about 16 000 turns).
MAX_ROTATION_ANGLE = 1e5


class PoseError(NamedTuple):
    """Pose error of eq. (4), world frame, with leading batch axes.

    Attributes:
        position_vector: ``p_t - p_c`` in mm.
        position: ``eps_p = ||p_t - p_c||`` in mm.
        rotation_vector: ``log(R_t R_c^T)``, angle times axis, rad.
        orientation: ``eps_R``, the angle of ``R_t R_c^T`` in rad.
    """

    position_vector: FloatArray
    position: FloatArray
    rotation_vector: FloatArray
    orientation: FloatArray


def pose_error(target: Target, position: ArrayLike, rotation: ArrayLike) -> PoseError:
    """Eq. (4) for a current pose (or a batch of them).

    Args:
        target: The target pose.
        position: Current position(s), mm.
        rotation: Current rotation(s).
    """
    dp = target.position - np.asarray(position, dtype=float)
    r = log_so3(target.rotation @ np.swapaxes(np.asarray(rotation, dtype=float), -1, -2))
    return PoseError(dp, np.linalg.norm(dp, axis=-1), r, np.linalg.norm(r, axis=-1))


def commanded_twist(
    error: PoseError, dt: float, v_lim: float, w_lim: float, mode: TwistMode = TwistMode.SATURATED
) -> tuple[FloatArray, FloatArray]:
    """Commanded linear (mm/s) and angular (rad/s) velocity of eq. (5).

    Args:
        error: The pose error.
        dt: Time step in s.
        v_lim: Largest linear speed in mm/s.
        w_lim: Largest angular speed in rad/s.
        mode: :class:`TwistMode`; see the module docstring.

    Returns:
        ``(v, w)``, each ``(..., 3)``; zero where the corresponding error is zero.
    """
    return _along(error.position_vector, error.position, dt, v_lim, mode), _along(
        error.rotation_vector, error.orientation, dt, w_lim, mode
    )


def _along(vec: FloatArray, norm: FloatArray, dt: float, limit: float, mode: TwistMode) -> FloatArray:
    safe = np.where(norm > 0, norm, 1.0)
    gain = limit / safe
    if mode is TwistMode.SATURATED:
        gain = np.minimum(gain, 1.0 / dt)
    return np.asarray(np.where((norm > 0)[..., None], vec * gain[..., None], 0.0))
