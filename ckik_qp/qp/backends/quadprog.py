"""quadprog (Goldfarb-Idnani dual active set) through qpsolvers, rebuilt per call.

quadprog has no reusable solver object and no warm start; qpsolvers turns the
bounds into inequality rows. It needs a positive definite Hessian, so both
levels of the hierarchical QP need a positive weight on ``||x||^2``: the HQP
strategy refuses ``damping = 0`` and ``regularization = 0`` (its default, exact
priority) with this backend, asking for e.g. ``regularization = 1e-2`` (the
regularised form). As an active-set method it
meets active constraints exactly up to rounding; qpsolvers reports a failure
only when quadprog finds the constraints inconsistent. No settings.
Tolerance: 1e-9.
"""

from __future__ import annotations

from typing import Any

from ckik_qp.qp.backends.qpsolvers_adapter import QpsolversBackend
from ckik_qp.qp.problem import QPStatus


class QuadprogBackend(QpsolversBackend):
    """quadprog through :func:`qpsolvers.solve_problem` (dense, no reuse)."""

    name = "quadprog"
    solver = "quadprog"
    tolerance = 1e-9
    needs_definite_hessian = True

    def _status(self, solution: Any) -> str:
        return "solved" if solution.found else "constraints are inconsistent"

    def _kind(self, solution: Any) -> QPStatus:
        return QPStatus.SOLVED if solution.found else QPStatus.INFEASIBLE
