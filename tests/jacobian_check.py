"""One reusable central-difference check of a model's Jacobian.

The linear rows are compared with ``(p(q + h e_i) - p(q - h e_i)) / 2h`` and the
angular rows with ``log(R(q + h e_i) R(q - h e_i)^T) / 2h`` (world-frame angular
velocity). With ``h = 1e-6`` the truncation error is ``O(h^2)`` and the rounding
error about ``eps |p| / h ~ 3e-8`` mm for this robot's size, so ``atol = 2e-6``
(mm or rad per unit) leaves a margin without hiding a wrong column (a wrong
column is off by O(1)).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ckik_qp.model.rotations import log_so3

Pose = tuple[np.ndarray, np.ndarray]


def numerical_jacobian(fk: Callable[[np.ndarray], Pose], q: np.ndarray, h: float = 1e-6) -> np.ndarray:
    """Central-difference world Jacobian ``(6, n)`` of a pose function."""
    n = q.shape[0]
    J = np.zeros((6, n))
    for i in range(n):
        e = np.zeros(n)
        e[i] = h
        p1, R1 = fk(q + e)
        p0, R0 = fk(q - e)
        J[:3, i] = (p1 - p0) / (2 * h)
        J[3:, i] = log_so3(R1 @ R0.T) / (2 * h)
    return J


def assert_jacobian_matches(
    fk: Callable[[np.ndarray], Pose], jac: Callable[[np.ndarray], np.ndarray], q: np.ndarray, atol: float = 2e-6
) -> None:
    """Assert the analytic Jacobian equals central differences at ``q``."""
    J = jac(q)
    assert np.isfinite(J).all(), f"non-finite Jacobian at q={q}"
    Jn = numerical_jacobian(fk, q)
    err = np.abs(J - Jn)
    worst = np.unravel_index(np.argmax(err), err.shape)
    assert err.max() <= atol, f"Jacobian entry {worst} off by {err.max():.3e} at q={q.tolist()}"
