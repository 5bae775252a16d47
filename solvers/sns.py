"""Saturation in the Null Space (SNS) with task scaling, position over orientation.

F. Flacco, A. De Luca, O. Khatib, "Control of Redundant Robots Under Hard Joint
Constraints: Saturation in the Null Space", IEEE Trans. Robotics 31(3), 2015
(the "T-RO paper" below). The joint velocity must lie in the box
``qd_min <= qd <= qd_max`` of :meth:`~ckik_qp.ik.strategy.StepProblem.step_bounds`
(position limits over ``dt`` combined with velocity limits). Tasks are solved in
priority order, position ``(J_v, v)`` first, orientation ``(J_w, w)`` second.

For task ``k`` with Jacobian ``J_k``, reference ``x_k``, the velocity ``qd_{k-1}``
of the tasks above it and an orthonormal basis ``Z`` of their null space
(``P_{k-1} = Z Z^T``; ``Z = I`` for the first task), one SNS pass is:

1. no joint saturated, ``W_k = I``;
2. with the saturated set ``S`` (values ``qd_N``), move the saturated joints to
   their bounds without disturbing the higher tasks, then solve the task with the
   joints that remain:

   .. math::

       \\tilde{\\dot q} &= \\dot q_{k-1} + ((I - W_k) P_{k-1})^{+} (\\dot q_N - \\dot q_{k-1}) \\\\
       \\bar P &= P_{k-1} - ((I - W_k) P_{k-1})^{+} ((I - W_k) P_{k-1}) \\\\
       \\dot q(s) &= \\tilde{\\dot q} + (J_k \\bar P)^{\\dagger} (s\\, x_k - J_k \\tilde{\\dot q})
                = s\\, a + b

   (``^+`` exact Moore-Penrose, ``^dagger`` the damped pseudoinverse of eq. 11);
3. if ``qd(1)`` is inside the box, done (task scale 1);
4. otherwise record the largest feasible scale ``s`` of ``s a + b`` (the T-RO
   paper's *task scaling factor*) if it beats the best so far, saturate the most
   critical joint at the bound it violates, and go to 2; when the task can no
   longer be realised by the remaining joints (``rank(J_k P_bar) < m_k``) return the
   best scaled solution found, and if there is none the task is not executed
   (``qd_k = qd_{k-1}``, scale 0).

Then ``P_k = P_{k-1} - (J_k P_{k-1})^+ (J_k P_{k-1})``. The returned velocity is
inside the box exactly: :func:`~ckik_qp.ik.strategy.integrate` of it stays within the position limits,
so the loop's guard never acts. Choices the T-RO paper leaves open are listed in
``docs/strategies.md`` and at the constants of :mod:`solvers.sns`.

The loop runs the compiled step :func:`sns_step` (the kernels are in
:mod:`solvers._sns_kernels`); :meth:`SNS.compute` runs the same kernel and adds
``Step.info["sns"]``. An independent numpy version is the test oracle
(``tests/reference/sns.py``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from ckik_qp import validation as val
from ckik_qp.compiled.workspace import workspace_size
from ckik_qp.exceptions import InvalidInput
from ckik_qp.ik.compiled_step import CompiledStep, step_kernel
from ckik_qp.ik.strategy import Step, StepProblem, Strategy
from ckik_qp.validation import BoolArray, FloatArray
from solvers._sns_kernels import RANK_RTOL, REACH_TOL, VIOLATION_RTOL, sns_velocity

#: ``"per_task"``: every task starts with no saturated joint (T-RO paper, multi-task
#: algorithm: ``W_k = I``); a lower task may move a joint a higher task saturated,
#: inward or along its bound, but only in the higher tasks' null space.
#: ``"inherited"``: a lower task also keeps every joint the higher tasks saturated
#: at its saturated velocity (it works in the null space of the higher tasks *and*
#: of their saturated joints).
SATURATION_MODES = ("per_task", "inherited")


class TaskScales(NamedTuple):
    """Task scaling factors of one SNS step, in ``[0, 1]`` (0: task not executed)."""

    position: float
    orientation: float


@dataclass(frozen=True)
class SNSInfo:
    """Diagnostics of one SNS step (``Step.info["sns"]``).

    Attributes:
        scales: Task scaling factors (position, orientation).
        saturated_position: Joints saturated by the position pass.
        saturated_orientation: Joints saturated by the orientation pass.
        clipped: Largest change made by the final clip into the box (rounding
            only; mm/s or rad/s).
    """

    scales: TaskScales
    saturated_position: BoolArray
    saturated_orientation: BoolArray
    clipped: float


def _outside_limits(problem: StepProblem, i: int) -> InvalidInput:
    q, lower, upper = problem.q, problem.lower, problem.upper
    return InvalidInput(f"problem.q[{i}]", float(q[i]), f"a value within the limits [{lower[i]:g}, {upper[i]:g}]")


def sns_workspace_entries(n: int) -> int:
    """Workspace entries of :func:`sns_step`: its report (``3 + 2 n``) and the kernel's scratch."""
    return 3 + 2 * n + workspace_size(n)


@step_kernel(workspace_size=sns_workspace_entries, allocates=False)
def sns_step(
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
    """The compiled step (ABI of :mod:`ckik_qp.ik.compiled_step`); ``params = (damping, inherited)``.

    The kernel's report is carved from ``ws``. A ``q`` outside its limits gives a
    NaN velocity, which the loop ends as ``non_finite``.
    """
    k = 3 + 2 * q.shape[0]
    return sns_velocity(q, J, v, w, lower, upper, qd_max, dt, params[0], params[1] != 0.0, qd, held, ws[:k], ws[k:])


class SNS(Strategy):
    """Saturation in the null space with task scaling (Flacco, De Luca, Khatib 2015).

    Position task above orientation task; the joint velocity is always inside the
    box of :meth:`StepProblem.step_bounds` (so the loop's guard never acts).
    ``Step.held`` marks the joints SNS saturated whose final velocity is on a bound
    of the box (they move *at* their bound, e.g. onto a position limit, rather than
    being held still as in DRM); ``Step.scale`` is the position task's scaling
    factor and ``Step.info["sns"]`` an :class:`SNSInfo` with both factors.

    The loop runs the compiled step :func:`sns_step`; :meth:`compute` runs the
    same kernel and adds ``Step.info["sns"]``.

    Args:
        damping: ``lambda`` of eq. (11) in every task pseudoinverse, >= 0. The
            null-space projectors are exact (undamped), so a lower task never
            disturbs a higher one.
        saturation: ``"per_task"`` (default, the T-RO paper) or ``"inherited"``;
            see :data:`SATURATION_MODES`.
    """

    name = "sns"
    summary = "saturation in the null space with task scaling, position over orientation (Flacco et al. 2015)"

    def __init__(self, *, damping: float = 1e-6, saturation: str = "per_task") -> None:
        super().__init__(damping=damping)
        self.saturation = val.choice("saturation", saturation, SATURATION_MODES)

    def compute(self, problem: StepProblem) -> Step:
        n = problem.n
        qd = np.empty(n)
        held = np.empty(n, bool)
        report = np.empty(3 + 2 * n)
        s = sns_velocity(
            *problem.kernel_inputs(),
            self.damping,
            self.saturation == "inherited",
            qd,
            held,
            report,
            self._step_memory(n, 1, workspace_size(n))[1],
        )
        if s != s:  # nan: q outside its limits
            raise _outside_limits(problem, int(report[0]))
        saturated = report[3:].reshape(2, n) != 0.0
        info = SNSInfo(TaskScales(float(report[0]), float(report[1])), saturated[0], saturated[1], float(report[2]))
        return Step(qd, held=held, scale=s, info={"sns": info})

    def compiled_step(self) -> CompiledStep:
        return CompiledStep(sns_step, (self.damping, float(self.saturation == "inherited")))


__all__ = ["RANK_RTOL", "REACH_TOL", "SATURATION_MODES", "SNS", "VIOLATION_RTOL", "SNSInfo", "TaskScales"]
