"""The dimension-reduced method (DRM) of the paper, Sec. II.B and Fig. 3.

One iteration:

1. start with every variable free;
2. solve for the free variables' velocity with the reduced Jacobian (eq. 9):
   the damped pseudoinverse of eq. (11) while at least as many variables are
   free as there are task dimensions, the position-over-orientation prioritized
   solution of eq. (10) (damped as eq. 11) when fewer are (the paper applies
   eq. 10 "when the number of the remaining configuration variables is less than
   the dimension of the desired task vector"; ``priority="always"`` uses it in
   every iteration);
3. scale by eq. (12);
4. drop every free variable whose update (eq. 13) would leave its limits and
   repeat from 2 until none would. Dropped variables keep their value; a variable
   at its limit whose step points inward stays free.
"""

from __future__ import annotations

import numpy as np

from ckik_qp import validation as val
from ckik_qp.compiled import KERNEL_DRM
from ckik_qp.kernels import drm_velocity
from ckik_qp.strategy import Step, StepProblem, Strategy

PRIORITY_MODES = ("reduced", "always")


class DRM(Strategy):
    """Dimension reduction with scaling (the paper's method).

    Args:
        damping: ``lambda`` of eq. (11), >= 0.
        scaling: Apply the uniform scaling of eq. (12) (default ``True``).
        priority: ``"reduced"`` (default): eq. (10) only when fewer variables are
            free than the 6 task dimensions, plain eq. (11) otherwise;
            ``"always"``: eq. (10) in every iteration.
    """

    name = "drm"
    summary = "dimension reduction: drop variables that would pass a limit (paper)"

    def __init__(self, *, damping: float = 1e-6, scaling: bool = True, priority: str = "reduced") -> None:
        super().__init__(damping=damping)
        self.scaling = val.flag("scaling", scaling)
        self.priority = val.choice("priority", priority, PRIORITY_MODES)

    def compute(self, problem: StepProblem) -> Step:
        n = problem.n
        qd = np.empty(n)
        free = np.empty(n, bool)
        s = drm_velocity(
            *problem.kernel_inputs(),
            problem.dt,
            self.damping,
            self.scaling,
            self.priority == "always",
            qd,
            free,
            self._workspace(n)[0],
        )
        return Step(qd, held=~free, scale=s)

    def batch_kernel(self) -> tuple[int, tuple[float, ...]]:
        return KERNEL_DRM, (self.damping, float(self.scaling), float(self.priority == "always"))
