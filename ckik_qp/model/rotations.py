"""Rotation exponential and logarithm (the ``rot^-1`` of eq. 4).

All functions accept leading batch axes. Angles are in rad.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ckik_qp.validation import FloatArray


def skew(p: ArrayLike) -> FloatArray:
    """Skew-symmetric matrix ``p^`` with ``p^ x = p x x`` (shape ``(..., 3, 3)``)."""
    p = np.asarray(p, dtype=float)
    z = np.zeros(p.shape[:-1])
    x, y, w = p[..., 0], p[..., 1], p[..., 2]
    return np.stack(
        [np.stack([z, -w, y], -1), np.stack([w, z, -x], -1), np.stack([-y, x, z], -1)],
        axis=-2,
    )


def exp_so3(r: ArrayLike) -> FloatArray:
    """Rotation matrix of the rotation vector ``r`` (axis times angle, rad).

    .. math:: R = I + \\frac{\\sin\\alpha}{\\alpha} r^\\wedge + \\frac{1-\\cos\\alpha}{\\alpha^2} (r^\\wedge)^2,
        \\quad \\alpha = \\|r\\|

    evaluated with series coefficients near ``alpha = 0``.
    """
    r = np.asarray(r, dtype=float)
    a = np.linalg.norm(r, axis=-1)
    small = a < 1e-4
    a_safe = np.where(small, 1.0, a)
    a2 = a * a
    c1 = np.where(small, 1.0 - a2 / 6.0 + a2 * a2 / 120.0, np.sin(a_safe) / a_safe)
    c2 = np.where(small, 0.5 - a2 / 24.0 + a2 * a2 / 720.0, 2.0 * np.sin(0.5 * a_safe) ** 2 / a_safe**2)
    k = skew(r)
    eye = np.broadcast_to(np.eye(3), k.shape)
    return np.asarray(eye + c1[..., None, None] * k + c2[..., None, None] * (k @ k))


def log_so3(R: ArrayLike) -> FloatArray:
    """Rotation vector ``alpha * axis`` of a rotation matrix, ``alpha in [0, pi]``.

    The angle is ``atan2(|vee(R - R^T)| / 2, (tr R - 1) / 2)``, accurate over the
    whole range. The axis comes from ``vee(R - R^T)`` except near ``alpha = pi``,
    where that vector vanishes; there it is read from the symmetric part
    ``(R + R^T)/2 - cos(alpha) I = (1 - cos alpha) n n^T`` (largest column), with
    its sign taken from ``vee(R - R^T)``.
    """
    R = np.asarray(R, dtype=float)
    vee = 0.5 * np.stack(
        [R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]], axis=-1
    )
    s = np.linalg.norm(vee, axis=-1)
    c = 0.5 * (np.trace(R, axis1=-2, axis2=-1) - 1.0)
    angle = np.arctan2(s, c)
    # Regular branch: r = vee * angle / sin(angle); angle/sin -> 1 near 0.
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(s < 1e-12, 1.0 + s * s / 6.0, angle / np.where(s < 1e-12, 1.0, s))
    r = vee * ratio[..., None]
    near_pi = c < -0.99
    if np.any(near_pi):
        sym = 0.5 * (R + np.swapaxes(R, -1, -2)) - c[..., None, None] * np.eye(3)
        diag = np.diagonal(sym, axis1=-2, axis2=-1)
        j = np.argmax(diag, axis=-1)
        col = np.take_along_axis(sym, j[..., None, None], axis=-1)[..., 0]
        norm = np.linalg.norm(col, axis=-1, keepdims=True)
        n = col / np.where(norm > 0, norm, 1.0)
        sign = np.sign(np.sum(n * vee, axis=-1))
        sign = np.where(sign == 0, 1.0, sign)
        r_pi = n * (sign * angle)[..., None]
        r = np.where(near_pi[..., None], r_pi, r)
    return np.asarray(r)


def angle_axis(R: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """``rot_theta^-1`` and ``rot_r^-1`` of eq. (4): angle in ``[0, pi]`` and unit axis.

    The axis of the identity is returned as zeros.
    """
    r = log_so3(R)
    angle = np.linalg.norm(r, axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        axis = np.where(angle[..., None] > 0, r / np.where(angle > 0, angle, 1.0)[..., None], 0.0)
    return angle, axis
