"""Weighted least-norm (WLN) joint-limit avoidance (Chan and Dubey, 1995).

T. F. Chan and R. V. Dubey, "A weighted least-norm solution based scheme for
avoiding joint limits for redundant joint manipulators", IEEE Trans. Robotics and
Automation 11(2), 1995. The joint velocity minimises ``qd^T W qd`` subject to the
task; with the damping of eq. (11) of our paper,

.. math::

    \\dot q = W^{-1} J^T (J W^{-1} J^T + \\lambda I)^{-1} [v; \\omega]
    \\;=\\; \\arg\\min_{\\dot q}\\ \\|J \\dot q - [v; \\omega]\\|^2 + \\lambda\\, \\dot q^T W \\dot q,

with the joint-limit performance criterion over the bounded variables

.. math::

    H(q) = \\sum_i \\frac{(q_{i,max} - q_{i,min})^2}{4 (q_{i,max} - q_i)(q_i - q_{i,min})},
    \\qquad
    \\frac{\\partial H}{\\partial q_i} =
        \\frac{(q_{i,max} - q_{i,min})^2 (2 q_i - q_{i,max} - q_{i,min})}
             {4 (q_{i,max} - q_i)^2 (q_i - q_{i,min})^2}

and the diagonal weights ``w_i = 1 + |dH/dq_i|`` if ``Delta |dH/dq_i| >= 0`` (the
variable moved toward a limit since the previous step) and ``w_i = 1`` otherwise.
``H`` is 1 per variable at mid-range and infinite at a limit, so a variable slows
down as it approaches a limit and moves freely away from it. WLN does not
guarantee the limits: the loop's guard clamps, as for CRMRC. Optionally the result
is scaled by eq. (12).

:meth:`WLN.compute` runs the compiled kernel :func:`ckik_qp.kernels_wln.wln_velocity`;
:func:`reference_step` and :func:`joint_limit_cost` here are the readable numpy
reference the tests compare it with.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ckik_qp import validation as val
from ckik_qp.compiled import KERNEL_WLN
from ckik_qp.kernels_wln import wln_velocity
from ckik_qp.linalg import damped_solve, uniform_scale
from ckik_qp.robot import Robot
from ckik_qp.strategy import Step, StepProblem, Strategy
from ckik_qp.validation import BoolArray, FloatArray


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


@dataclass(frozen=True)
class WLNInfo:
    """Diagnostics of one WLN step (``Step.info["wln"]``).

    Attributes:
        weights: ``(n,)`` the diagonal of ``W`` used (``inf`` for variables held
            at a limit).
        increasing: ``(n,)`` bounded variables, not at a limit, whose ``|dH/dq|``
            did not decrease since the previous step (weighted).
        cost: ``H(q)``.
    """

    weights: FloatArray
    increasing: BoolArray
    cost: float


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

    :meth:`WLN.compute` runs :func:`ckik_qp.kernels_wln.wln_velocity`, which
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


class WLN(Strategy):
    """Weighted least-norm joint-limit avoidance; limits handled by the loop's clamp.

    The strategy remembers ``|dH/dq|`` of the previous step (cleared by
    :meth:`reset`, which the loop calls before each run). On the first step there
    is no previous value and every ``Delta |dH/dq_i|`` counts as 0, i.e. as
    non-decreasing (weighted), Chan and Dubey's ``>= 0`` branch.

    A variable exactly at a limit has ``H = inf``: it is given weight 1 if the
    resulting velocity points into its range (``|dH/dq|`` decreases: Chan and
    Dubey's unweighted branch) and an infinite weight, i.e. it is held still, if
    it would point out of its range; the solve is repeated until no held variable
    remains to add. No NaN arises, and ``Step.held`` marks those variables.

    :meth:`compute` runs the compiled kernel :func:`ckik_qp.kernels_wln.wln_velocity`
    (also used by the batched engine through :meth:`batch_kernel`, with the
    history in the per-trial state vector); :func:`reference_step` is the same
    algorithm in numpy.

    Args:
        damping: ``lambda`` of eq. (11), >= 0 (0: the weighted Moore-Penrose solution).
        scaling: Apply the uniform scaling of eq. (12) (default ``True``, as CRMRC).
    """

    name = "wln"
    summary = "weighted least-norm joint-limit avoidance (Chan and Dubey 1995), clamped at the limits"

    def __init__(self, *, damping: float = 1e-6, scaling: bool = True) -> None:
        super().__init__(damping=damping)
        self.scaling = val.flag("scaling", scaling)
        #: Per-run state of the kernel: ``[has history, |dH/dq| of the previous step]``.
        self._state: FloatArray | None = None

    def reset(self, robot: Robot) -> None:
        """Forget the previous step's gradient (called before each run)."""
        self._state = None

    @property
    def previous(self) -> FloatArray | None:
        """``|dH/dq|`` of the previous step of this run (``None`` before the first)."""
        st = self._state
        return None if st is None or st[0] == 0.0 else st[1:].copy()

    def weights(self, problem: StepProblem) -> tuple[FloatArray, BoolArray, LimitCost]:
        """Chan and Dubey's weights at ``problem.q`` against the stored previous step.

        :func:`reference_weights` with :attr:`previous`; does not update the
        stored gradient (:meth:`compute` does).
        """
        return reference_weights(problem, self.previous)

    def compute(self, problem: StepProblem) -> Step:
        n = problem.n
        st = self._state
        if st is None or st.shape[0] != n + 1:
            st = self._state = np.zeros(n + 1)
        qd = np.empty(n)
        held = np.empty(n, bool)
        report = np.empty(1 + 2 * n)
        s = wln_velocity(
            *problem.kernel_inputs(),
            self.damping,
            self.scaling,
            st,
            qd,
            held,
            report,
            self._workspace(n)[0],
        )
        info = WLNInfo(report[1 : 1 + n].copy(), report[1 + n :] != 0.0, float(report[0]))
        return Step(qd, held=held, scale=s, info={"wln": info})

    def batch_kernel(self) -> tuple[int, tuple[float, ...]]:
        return KERNEL_WLN, (self.damping, float(self.scaling))
