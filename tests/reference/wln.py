"""Numpy reference of WLN (Chan and Dubey 1995), the oracle of ``solvers.wln``'s compiled kernel.

Written independently of the kernel: numpy's LU / SVD solves instead of the
Cholesky kernel, so the two agree to rounding (``tests/test_wln.py``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ckik_qp.ik.strategy import Step, StepProblem
from ckik_qp.linalg import uniform_scale
from ckik_qp.validation import BoolArray, FloatArray
from solvers.wln import WLNInfo
from tests.reference.linalg import damped_solve


@dataclass(frozen=True)
class LimitCost:
    """Chan and Dubey's joint-limit criterion at one configuration.

    Attributes:
        value: ``H(q)`` (dimensionless; ``inf`` if a bounded variable is at or
            beyond a limit).
        gradient: ``(n,)`` ``dH/dq_i`` (1/mm or 1/rad); ``+inf`` at or above an
            upper limit, ``-inf`` at or below a lower limit, 0 for variables
            without two finite limits.
        bounded: ``(n,)`` variables with two finite limits (the others do not
            enter ``H``: ``phi``, ``delta_t``).
        at_limit: ``(n,)`` bounded variables whose gradient is infinite (at or
            beyond a limit, or so close that ``dH/dq`` overflows).
    """

    value: float
    gradient: FloatArray
    bounded: BoolArray
    at_limit: BoolArray


def joint_limit_cost(q: FloatArray, lower: FloatArray, upper: FloatArray) -> LimitCost:
    """Evaluate ``H`` and ``dH/dq`` of Chan and Dubey (see the module docstring).

    Args:
        q: ``(n,)`` configuration (mm, rad).
        lower: ``(n,)`` lower limits (``-inf`` where unbounded).
        upper: ``(n,)`` upper limits (``+inf`` where unbounded).
    """
    q = np.asarray(q, dtype=float)
    bounded = np.isfinite(lower) & np.isfinite(upper)
    gradient = np.zeros(q.shape[0])
    value = 0.0
    # A scalar loop: n is small, and each case (inside, at or beyond a limit, an
    # overflowing gradient a hair from a limit) reads as what it is.
    for i in np.flatnonzero(bounded).tolist():
        qi, lo, hi = float(q[i]), float(lower[i]), float(upper[i])
        d_hi, d_lo = hi - qi, qi - lo
        if d_hi <= 0.0:
            gradient[i], value = math.inf, math.inf
            continue
        if d_lo <= 0.0:
            gradient[i], value = -math.inf, math.inf
            continue
        span2 = (hi - lo) * (hi - lo)
        side = 2.0 * qi - hi - lo
        prod = d_hi * d_lo
        if prod == 0.0 or prod * prod == 0.0:  # underflow: H, dH/dq beyond the floats
            value = value + span2 / (4.0 * prod) if prod > 0.0 else math.inf
            gradient[i] = math.copysign(math.inf, side)
            continue
        value += span2 / (4.0 * prod)
        gradient[i] = span2 * side / (4.0 * prod * prod)  # overflows to +-inf, never NaN
    at_limit = bounded & ~np.isfinite(gradient)
    return LimitCost(value, gradient, bounded, at_limit)


def reference_weights(problem: StepProblem, previous: FloatArray | None) -> tuple[FloatArray, BoolArray, LimitCost]:
    """Chan and Dubey's weights at ``problem.q`` against the previous step's ``|dH/dq|``.

    Args:
        problem: The step problem.
        previous: ``|dH/dq|`` of the previous step of this run, or ``None`` on the
            first step (every ``Delta |dH/dq_i|`` then counts as 0: weighted).

    Returns:
        ``(w, increasing, cost)``: ``w`` is ``inf`` for variables at a limit
        (their final weight is decided by the step); ``increasing`` marks the
        bounded variables in the weighted branch (never ``phi``, ``delta_t``,
        whose weight is always 1).
    """
    cost = joint_limit_cost(problem.q, problem.lower, problem.upper)
    mag = np.abs(cost.gradient)
    if previous is None or previous.shape != mag.shape:
        increasing = np.ones(mag.shape, bool)
    else:
        # Coming off a limit (previous |dH/dq| infinite) is a decrease.
        with np.errstate(invalid="ignore"):
            increasing = np.where(np.isinf(previous), np.isinf(mag), mag >= previous)
    increasing &= cost.bounded
    w = np.where(increasing, 1.0 + mag, 1.0)
    w = np.where(cost.at_limit, np.inf, w)
    return w, increasing, cost


def reference_step(
    problem: StepProblem, damping: float, scaling: bool, previous: FloatArray | None
) -> tuple[Step, FloatArray]:
    """One WLN step in numpy: the readable reference of the compiled kernel.

    :meth:`WLN.compute` runs :func:`solvers.wln.wln_velocity`, which
    computes the same formulas in scalar loops; the only difference is the solve
    of eq. (11) (a Cholesky kernel there, numpy's LU / SVD here), so the two agree
    to rounding (``tests/test_wln.py``).

    Args:
        problem: The step problem.
        damping: ``lambda`` of eq. (11), >= 0.
        scaling: Apply eq. (12).
        previous: ``|dH/dq|`` of the previous step of this run (``None`` on the first).

    Returns:
        ``(step, gradient_magnitudes)``: the step (``info["wln"]`` a
        :class:`WLNInfo`) and ``|dH/dq|`` at ``problem.q``, the ``previous`` of
        the next step.
    """
    w, increasing, cost = reference_weights(problem, previous)
    J, x = problem.jacobian, problem.twist
    at_limit = cost.at_limit
    side = np.sign(cost.gradient)  # +1 at an upper limit, -1 at a lower one
    held = np.zeros(problem.n, bool)
    # D = W^{-1/2}: qd = D (J D)^dagger x is the weighted solution (eq. 11 on J D).
    D = np.where(at_limit, 1.0, 1.0 / np.sqrt(w))
    while True:
        qd = D * damped_solve(J * D, x, damping)
        outward = at_limit & ~held & (side * qd > 0.0)
        if not outward.any():
            break
        held |= outward
        D[outward] = 0.0
    qd[held] = 0.0
    s = float(uniform_scale(qd, problem.qd_max)) if scaling else 1.0
    used = np.where(at_limit, np.where(held, np.inf, 1.0), w)
    info = WLNInfo(used, increasing & ~at_limit, cost.value)
    return Step(qd * s, held=held, scale=s, info={"wln": info}), np.abs(cost.gradient)
