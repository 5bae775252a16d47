"""The arc functions of a constant-curvature segment, exact near ``theta = 0``.

Eq. (14) and eq. (16) contain ``sin(t)/t``, ``(1 - cos t)/t`` and their derivatives,
all of which cancel catastrophically for small ``t``. This module evaluates

.. math::

    f_s(t) = \\frac{\\sin t}{t},\\qquad
    f_c(t) = \\frac{1-\\cos t}{t},\\qquad
    f_s'(t) = \\frac{t\\cos t-\\sin t}{t^2},\\qquad
    f_c'(t) = \\frac{t\\sin t-(1-\\cos t)}{t^2}

with their Maclaurin series for ``|t| < SERIES_BELOW`` and the closed forms
elsewhere (``1 - cos t`` as ``2 sin^2(t/2)``). The series are truncated after the
``t^16`` term; at ``|t| = 0.5`` the first omitted term is below ``1e-21`` and the
closed forms lose at most ``3 eps / t^2 ~ 3e-15`` relative accuracy there, so both
branches are accurate to a few ulp across the switch. All four are exact (and
finite) at ``t = 0``: ``f_s = 1, f_c = 0, f_s' = 0, f_c' = 1/2``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from ckik_qp.validation import FloatArray

SERIES_BELOW = 0.5

_K = np.arange(9)  # terms t^0 .. t^16
# sin t / t = sum (-1)^k t^{2k} / (2k+1)!
_FS = np.array([(-1) ** k / math.factorial(2 * k + 1) for k in _K])
# (1 - cos t) / t = sum (-1)^k t^{2k+1} / (2k+2)!
_FC = np.array([(-1) ** k / math.factorial(2 * k + 2) for k in _K])


class ArcFunctions(NamedTuple):
    """Values of the four arc functions and of ``sin t``, ``cos t``, ``1 - cos t``."""

    fs: FloatArray
    fc: FloatArray
    dfs: FloatArray
    dfc: FloatArray
    sin: FloatArray
    cos: FloatArray
    one_minus_cos: FloatArray


def arc_functions(t: ArrayLike) -> ArcFunctions:
    """Evaluate the arc functions elementwise (any shape; ``t`` in rad)."""
    t = np.asarray(t, dtype=float)
    s = np.sin(t)
    c = np.cos(t)
    half = np.sin(0.5 * t)
    omc = 2.0 * half * half
    small = np.abs(t) < SERIES_BELOW
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):  # the masked branch of a tiny t
        fs = np.where(small, 0.0, s / t)
        fc = np.where(small, 0.0, omc / t)
        dfs = np.where(small, 0.0, (c - fs) / t)
        dfc = np.where(small, 0.0, (s - fc) / t)
    if np.any(small):
        t2 = np.where(small, t * t, 0.0)
        # Horner in t^2 for the four series.
        p_fs = np.zeros_like(t)
        p_fc = np.zeros_like(t)
        p_dfs = np.zeros_like(t)
        p_dfc = np.zeros_like(t)
        for k in _K[::-1]:
            p_fs = p_fs * t2 + _FS[k]
            p_fc = p_fc * t2 + _FC[k]
            if k >= 1:  # d/dt sum a_k t^{2k} = sum 2k a_k t^{2k-1}
                p_dfs = p_dfs * t2 + 2 * k * _FS[k]
            p_dfc = p_dfc * t2 + (2 * k + 1) * _FC[k]  # d/dt sum b_k t^{2k+1}
        fs = np.where(small, p_fs, fs)
        fc = np.where(small, t * p_fc, fc)
        dfs = np.where(small, t * p_dfs, dfs)
        dfc = np.where(small, p_dfc, dfc)
    return ArcFunctions(fs, fc, dfs, dfc, s, c, omc)
