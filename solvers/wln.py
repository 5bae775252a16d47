"""Weighted least-norm (WLN) joint-limit avoidance (Chan and Dubey, 1995).

T. F. Chan and R. V. Dubey, "A weighted least-norm solution based scheme for
avoiding joint limits for redundant joint manipulators", IEEE Trans. Robotics and
Automation 11(2), 1995. The joint velocity minimises ``qd^T W qd`` subject to the
task; with the damping of eq. (11) of the paper ckik-qp implements ("Dimension
Reduced Instantaneous Inverse Kinematics for Configuration Variable Limits of
Continuum Manipulators", 2019, IEEE),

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

Compiled step
-------------

The step is one compiled kernel (:func:`wln_velocity`), run by the loop through
the compiled-step ABI and by :meth:`WLN.compute`. The previous step's
``|dH/dq|`` is per-run state: ``state[1]`` is 1 once a step has been taken (0 at
the start of a run: no history), ``state[2:]`` the magnitudes (``state[0]`` is the
ABI's status entry). The same formulas in the same order as Chan and Dubey's
criterion and weights (including the cases at or a hair from a limit), the
holding loop for variables at a limit, eq. (11) on the column-scaled Jacobian
(:func:`ckik_qp.linalg.kernels.damped_solve_flat`) and eq. (12); with every
weight 1 the kernel is CRMRC's bit for bit. An independent numpy version is the
test oracle (``tests/reference/wln.py``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ckik_qp import validation as val
from ckik_qp.compiled.jit import jit_noalloc
from ckik_qp.compiled.workspace import workspace_size
from ckik_qp.ik.compiled_step import CompiledStep, step_kernel
from ckik_qp.ik.strategy import Step, StepProblem, Strategy
from ckik_qp.linalg.kernels import damped_solve_flat, uniform_scale_kernel
from ckik_qp.model.robot import Robot
from ckik_qp.validation import BoolArray, FloatArray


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


def wln_state_size(n: int) -> int:
    """State entries of a WLN trial for ``n`` variables: the ABI's status, a flag and ``|dH/dq|``."""
    return n + 2


@jit_noalloc
def limit_gradient(q: FloatArray, lower: FloatArray, upper: FloatArray, grad: FloatArray) -> float:
    """Chan and Dubey's ``H(q)`` (returned) and ``dH/dq`` (into ``grad``).

    .. math::

        H = \\sum_i \\frac{(q_{i,max} - q_{i,min})^2}{4 (q_{i,max} - q_i)(q_i - q_{i,min})},\\quad
        \\frac{\\partial H}{\\partial q_i} =
            \\frac{(q_{i,max} - q_{i,min})^2 (2 q_i - q_{i,max} - q_{i,min})}
                 {4 (q_{i,max} - q_i)^2 (q_i - q_{i,min})^2}

    over the variables with two finite limits (0 for the others); ``+inf`` at or
    above an upper limit, ``-inf`` at or below a lower one, ``+-inf`` where the
    product of the distances underflows (as ``joint_limit_cost`` of the numpy oracle ``tests/reference/wln.py``).
    """
    value = 0.0
    for i in range(q.shape[0]):
        grad[i] = 0.0
        lo = lower[i]
        hi = upper[i]
        if not (math.isfinite(lo) and math.isfinite(hi)):
            continue
        qi = q[i]
        d_hi = hi - qi
        d_lo = qi - lo
        if d_hi <= 0.0:
            grad[i] = math.inf
            value = math.inf
            continue
        if d_lo <= 0.0:
            grad[i] = -math.inf
            value = math.inf
            continue
        span2 = (hi - lo) * (hi - lo)
        side = 2.0 * qi - hi - lo
        prod = d_hi * d_lo
        if prod == 0.0 or prod * prod == 0.0:  # underflow: H, dH/dq beyond the floats
            value = value + span2 / (4.0 * prod) if prod > 0.0 else math.inf
            grad[i] = math.copysign(math.inf, side)
            continue
        value += span2 / (4.0 * prod)
        grad[i] = span2 * side / (4.0 * prod * prod)
    return value


@jit_noalloc
def wln_velocity(
    q: FloatArray,
    J: FloatArray,
    v: FloatArray,
    w: FloatArray,
    lower: FloatArray,
    upper: FloatArray,
    qd_max: FloatArray,
    damping: float,
    scaling: bool,
    state: FloatArray,
    out: FloatArray,
    held: Any,
    report: FloatArray,
    ws: FloatArray,
) -> float:
    """WLN's joint velocity; updates the per-run ``state``; returns the scale of eq. (12).

    .. math:: \\dot q = D (J D)^{\\dagger} [v; \\omega], \\qquad D = W^{-1/2}

    with ``w_i = 1 + |dH/dq_i|`` if ``|dH/dq_i|`` did not decrease since the
    previous step (or there is none) and 1 otherwise; a variable at a limit gets
    ``D_i = 1`` and is held (``D_i = 0``) once the solution would push it out,
    repeating the solve until no further variable has to be held.

    Args:
        q: ``(n,)`` configuration (mm, rad).
        J: ``(6, n)`` world Jacobian at the tip, linear rows first.
        v: ``(3,)`` commanded linear velocity, mm/s.
        w: ``(3,)`` commanded angular velocity, rad/s.
        lower: ``(n,)`` lower position limits.
        upper: ``(n,)`` upper position limits.
        qd_max: ``(n,)`` velocity limits, mm/s and rad/s.
        damping: ``lambda`` of eq. (11).
        scaling: Apply eq. (12).
        state: ``(n + 1,)`` the history (the ABI state of :func:`wln_state_size` without its status entry), zero at the
            start of a run.
        out: ``(n,)`` receives the joint velocity.
        held: ``(n,)`` boolean, receives the variables held at a limit.
        report: ``(1 + 2 n,)`` receives ``[H(q), weights used (inf: held),
            increasing (1.0/0.0: bounded, not at a limit, weighted branch)]``.
        ws: Workspace (:func:`ckik_qp.compiled.workspace.workspace`).
    """
    n = q.shape[0]
    grad = ws[0:n]
    D = ws[n : 2 * n]
    ones = ws[2 * n : 3 * n]
    y = ws[3 * n : 4 * n]
    side = ws[4 * n : 5 * n]  # sign of dH/dq where at a limit, 0 elsewhere
    JD = ws[5 * n : 11 * n]  # J D, flat row-major (6, n)
    twist = ws[11 * n : 11 * n + 6]
    rest = ws[11 * n + 6 :]
    value = limit_gradient(q, lower, upper, grad)
    have_prev = state[0] != 0.0
    for i in range(n):
        g = grad[i]
        mag = abs(g)
        bounded = math.isfinite(lower[i]) and math.isfinite(upper[i])
        at_limit = bounded and not math.isfinite(g)
        if have_prev:
            prev = state[1 + i]
            # Coming off a limit (previous |dH/dq| infinite) is a decrease.
            increasing = math.isinf(mag) if math.isinf(prev) else mag >= prev
        else:
            increasing = True
        increasing = increasing and bounded
        wi = 1.0 + mag if increasing else 1.0
        side[i] = 0.0
        if at_limit:
            wi = math.inf
            side[i] = 1.0 if g > 0.0 else -1.0
        D[i] = 1.0 if at_limit else 1.0 / math.sqrt(wi)
        report[1 + i] = wi
        report[1 + n + i] = 1.0 if increasing and not at_limit else 0.0
        held[i] = False
        ones[i] = 1.0
    for i in range(3):
        twist[i] = v[i]
        twist[3 + i] = w[i]
    while True:
        for r in range(6):
            for c in range(n):
                JD[n * r + c] = J[r, c] * D[c]
        damped_solve_flat(JD, n, ones, twist, damping, y, 0.0, rest)
        for i in range(n):
            out[i] = D[i] * y[i]
        outward = False
        for i in range(n):
            if side[i] != 0.0 and not held[i] and side[i] * out[i] > 0.0:
                held[i] = True
                D[i] = 0.0
                outward = True
        if not outward:
            break
    for i in range(n):
        if held[i]:
            out[i] = 0.0
    s = uniform_scale_kernel(out, qd_max) if scaling else 1.0
    state[0] = 1.0
    for i in range(n):
        state[1 + i] = abs(grad[i])
        out[i] *= s
        if side[i] != 0.0:
            report[1 + i] = math.inf if held[i] else 1.0
    report[0] = value
    return s


def _report_size(n: int) -> int:
    return 1 + 2 * n


def wln_workspace_size(n: int) -> int:
    """Workspace entries of :func:`wln_step`: its report and the kernel's scratch."""
    return _report_size(n) + workspace_size(n)


@step_kernel(state_size=wln_state_size, workspace_size=wln_workspace_size, allocates=False)
def wln_step(
    q: FloatArray,
    J: FloatArray,
    v: FloatArray,
    w: FloatArray,
    lower: FloatArray,
    upper: FloatArray,
    qd_max: FloatArray,
    dt: float,
    params: FloatArray,
    state: FloatArray,
    ws: FloatArray,
    qd: FloatArray,
    held: Any,
) -> float:
    """The compiled step (ABI of :mod:`ckik_qp.ik.compiled_step`); ``params = (damping, scaling)``.

    The kernel's history is ``state[1:]``; its report is carved from ``ws``.
    """
    k = 1 + 2 * q.shape[0]
    return wln_velocity(
        q, J, v, w, lower, upper, qd_max, params[0], params[1] != 0.0, state[1:], qd, held, ws[:k], ws[k:]
    )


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

    The loop runs the compiled step :func:`wln_step` (history in the per-trial
    state); :meth:`compute` runs the same kernel and adds ``Step.info["wln"]``.

    Args:
        damping: ``lambda`` of eq. (11), >= 0 (0: the weighted Moore-Penrose solution).
        scaling: Apply the uniform scaling of eq. (12) (default ``True``, as CRMRC).
    """

    name = "wln"
    summary = "weighted least-norm joint-limit avoidance (Chan and Dubey 1995), clamped at the limits"

    def __init__(self, *, damping: float = 1e-6, scaling: bool = True) -> None:
        super().__init__(damping=damping)
        self.scaling = val.flag("scaling", scaling)
        self._state: FloatArray | None = None  # compute()'s state: the ABI state of wln_step

    def reset(self, robot: Robot) -> None:
        """Forget the previous step's gradient (called before each run)."""
        super().reset(robot)
        self._state = None

    @property
    def previous(self) -> FloatArray | None:
        """``|dH/dq|`` of the previous step of this run (``None`` before the first)."""
        st = self._state
        return None if st is None or st[1] == 0.0 else st[2:].copy()

    def compute(self, problem: StepProblem) -> Step:
        n = problem.n
        st = self._state
        if st is None or st.shape[0] != wln_state_size(n):
            st = self._state = np.zeros(wln_state_size(n))
        qd = np.empty(n)
        held = np.empty(n, bool)
        report = np.empty(1 + 2 * n)
        s = wln_velocity(
            *problem.kernel_inputs()[:7],
            self.damping,
            self.scaling,
            st[1:],
            qd,
            held,
            report,
            self._step_memory(n, 1, workspace_size(n))[1],
        )
        info = WLNInfo(report[1 : 1 + n].copy(), report[1 + n :] != 0.0, float(report[0]))
        return Step(qd, held=held, scale=s, info={"wln": info})

    def compiled_step(self) -> CompiledStep:
        return CompiledStep(wln_step, (self.damping, float(self.scaling)))
