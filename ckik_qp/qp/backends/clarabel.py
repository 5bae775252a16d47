"""Clarabel (interior point) through qpsolvers, rebuilt per call.

qpsolvers builds a new :class:`clarabel.DefaultSolver` for every call (bounds
as a non-negative cone, equalities as a zero cone); there is no warm start for
interior-point methods anyway.

Settings (:attr:`ClarabelBackend.default_settings`): ``tol_feas``,
``tol_gap_abs`` and ``tol_gap_rel`` at 1e-10 (Clarabel's defaults are 1e-8),
``max_iter`` 200 (default), silent. An interior point approaches active bounds
from inside, so bounds hold far better than the tolerances; what the tight
tolerances buy is the accuracy of the task residuals. When Clarabel stops short
of them (``AlmostSolved``, ``InsufficientProgress``) on a bounds-only problem,
the solve is repeated with Clarabel's default 1e-8
(:attr:`ClarabelBackend.retry_settings`); the 1e-9 bound check still applies.
Tolerance: 1e-9.
"""

from __future__ import annotations

from typing import Any, ClassVar

from ckik_qp.qp.backends.qpsolvers_adapter import QpsolversBackend
from ckik_qp.qp.problem import QPStatus

_KIND = {
    "Solved": QPStatus.SOLVED,
    "AlmostSolved": QPStatus.MAX_ITERATIONS,
    "MaxIterations": QPStatus.MAX_ITERATIONS,
    "MaxTime": QPStatus.MAX_ITERATIONS,
    "InsufficientProgress": QPStatus.MAX_ITERATIONS,
    "PrimalInfeasible": QPStatus.INFEASIBLE,
    "AlmostPrimalInfeasible": QPStatus.INFEASIBLE,
}


class ClarabelBackend(QpsolversBackend):
    """Clarabel through :func:`qpsolvers.solve_problem` with tolerances 1e-10."""

    name = "clarabel"
    solver = "clarabel"
    sparse = True
    tolerance = 1e-9
    default_settings: ClassVar[dict[str, Any]] = {
        "tol_feas": 1e-10,
        "tol_gap_abs": 1e-10,
        "tol_gap_rel": 1e-10,
        "max_iter": 200,
        "verbose": False,
    }
    retry_settings: ClassVar[dict[str, Any]] = {"tol_feas": 1e-8, "tol_gap_abs": 1e-8, "tol_gap_rel": 1e-8}

    def _status(self, solution: Any) -> str:
        return str(solution.extras.get("status", "no status"))

    def _kind(self, solution: Any) -> QPStatus:
        return _KIND.get(self._status(solution), QPStatus.ERROR)
