"""Numpy form of eq. (12), the uniform scaling, for arrays with leading batch axes.

The compiled forms of eqs. (10)-(12) are in :mod:`ckik_qp.linalg.kernels`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ckik_qp.validation import FloatArray


def uniform_scale(qd: ArrayLike, qd_max: ArrayLike) -> FloatArray:
    """Scaling-down coefficient of eq. (12): ``s = min(qd_max_i / |qd_i|, 1)``.

    Args:
        qd: ``(..., n)`` joint velocities.
        qd_max: ``(n,)`` velocity limits (same units).

    Returns:
        ``(...,)`` coefficients in ``(0, 1]``.
    """
    speed = np.abs(np.asarray(qd, dtype=float))
    limit = np.asarray(qd_max, dtype=float)
    moving = speed > 0
    ratio = np.where(moving, limit / np.where(moving, speed, 1.0), np.inf)
    return np.asarray(np.minimum(np.min(ratio, axis=-1), 1.0))
