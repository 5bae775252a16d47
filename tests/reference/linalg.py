"""Numpy references of eqs. (10) and (11): the oracles of the compiled solves of ``ckik_qp.linalg.kernels``.

All functions accept leading batch axes.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ckik_qp.linalg.kernels import PINV_RCOND
from ckik_qp.validation import FloatArray

#: Singular values of ``J`` below this fraction of the largest count as zero in the
#: Moore-Penrose branch (damping 0); the square root of the kernels' cut-off on
#: the eigenvalues of ``J J^T``, so both implementations agree.
PINV_RCOND_SV = float(np.sqrt(PINV_RCOND))


def damped_solve(J: ArrayLike, x: ArrayLike, damping: float, ref: float = 0.0) -> FloatArray:
    """Singularity-robust least-squares solution of ``J qd = x`` (eq. 11).

    .. math:: \\dot q = J^T (J J^T + \\lambda I)^{-1} x

    With ``damping == 0`` this is the Moore-Penrose solution ``J^+ x`` (computed
    by SVD with the cut-off :data:`PINV_RCOND_SV`, so it is defined and stable for
    rank-deficient ``J`` too).

    Args:
        J: ``(..., m, k)`` matrix.
        x: ``(..., m)`` right-hand side.
        damping: ``lambda >= 0`` (units of ``J`` squared).
        ref: With ``damping == 0``, singular values below
            ``PINV_RCOND_SV * max(sigma_max, sqrt(ref))`` count as zero.
    """
    J = np.asarray(J, dtype=float)
    x = np.asarray(x, dtype=float)
    m = J.shape[-2]
    if J.shape[-1] == 0:
        return np.zeros((*J.shape[:-2], 0))
    if damping > 0.0:
        A = J @ np.swapaxes(J, -1, -2) + damping * np.eye(m)
        y = np.linalg.solve(A, x[..., None])[..., 0]
        return np.asarray(np.einsum("...ji,...j->...i", J, y))
    return np.asarray(np.einsum("...ij,...j->...i", _pinv(J, ref), x))


def damped_pinv(J: ArrayLike, damping: float) -> FloatArray:
    """The damped pseudoinverse ``J^T (J J^T + lambda I)^{-1}`` (``J^+`` when 0)."""
    J = np.asarray(J, dtype=float)
    if damping > 0.0:
        A = J @ np.swapaxes(J, -1, -2) + damping * np.eye(J.shape[-2])
        return np.asarray(np.swapaxes(np.linalg.solve(A, J), -1, -2))
    return _pinv(J, 0.0)


def _pinv(J: FloatArray, ref: float) -> FloatArray:
    U, s, Vt = np.linalg.svd(J, full_matrices=False)
    cut = PINV_RCOND_SV * np.maximum(s[..., :1], np.sqrt(ref))
    inv = np.where(s > cut, 1.0 / np.where(s > cut, s, 1.0), 0.0)
    return np.asarray(np.swapaxes(Vt, -1, -2) @ (inv[..., :, None] * np.swapaxes(U, -1, -2)))


def prioritized_solve(Jv: ArrayLike, Jw: ArrayLike, v: ArrayLike, w: ArrayLike, damping: float) -> FloatArray:
    """Two-level prioritized solution of eq. (10), position over orientation.

    .. math::

        \\dot q = J_v^\\dagger v + [J_\\omega (I - J_v^\\dagger J_v)]^\\dagger (\\omega - J_\\omega J_v^\\dagger v)

    with every ``^dagger`` the damped pseudoinverse of eq. (11).

    Args:
        Jv: ``(..., 3, k)`` linear rows.
        Jw: ``(..., 3, k)`` angular rows.
        v: ``(..., 3)`` commanded linear velocity, mm/s.
        w: ``(..., 3)`` commanded angular velocity, rad/s.
        damping: ``lambda`` used in both pseudoinverses.
    """
    Jv = np.asarray(Jv, dtype=float)
    Jw = np.asarray(Jw, dtype=float)
    k = Jv.shape[-1]
    if k == 0:
        return np.zeros((*Jv.shape[:-2], 0))
    Jv_pinv = damped_pinv(Jv, damping)
    q1 = np.einsum("...ij,...j->...i", Jv_pinv, np.asarray(v, dtype=float))
    P = np.eye(k) - Jv_pinv @ Jv
    residual = np.asarray(w, dtype=float) - np.einsum("...ij,...j->...i", Jw, q1)
    # Rank cut-off of [Jw P]^+ measured against Jw (where P annihilates Jw, Jw P is noise).
    ref = float(np.sum(Jw * Jw)) if Jw.ndim == 2 else 0.0
    return np.asarray(q1 + damped_solve(Jw @ P, residual, damping, ref))
