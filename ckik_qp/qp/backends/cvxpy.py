"""The cvxpy reference: the least-squares form written in cvxpy, compiled once with Parameters.

This backend does not use the ``P``, ``q`` that :class:`~ckik_qp.qp.QPProblem`
assembles: it states the problem as written,

.. math::

    \\min_x \\; \\tfrac12 \\|M x - r\\|^2 + \\tfrac{\\rho}{2} \\|x\\|^2
    \\quad \\text{s.t.} \\quad A x = b, \\quad l_i \\le x_i \\ (l_i > -\\infty),
    \\quad x_i \\le u_i \\ (u_i < \\infty),

with ``M``, ``r``, ``s = sqrt(rho w)``, ``A``, ``b`` and the finite bounds as
:class:`cvxpy.Parameter` objects, so it is an independent check of the
assembly as well as of the solvers. The problem is DPP: cvxpy compiles it on
the first solve of a structure and afterwards only substitutes the parameter
values (no recompilation). For the hierarchical QP the two levels are two
instances of this backend, i.e. (in the normalised velocity ``y = qd / qd_max``)
level 1 ``min 1/2 ||J_v D y - v||^2 + rho/2 ||y||^2`` over the box and level 2
``min 1/2 ||J_w D y - w||^2 + lambda/2 ||D y||^2`` over the box and
``J_v D y = J_v D y_1``.

Settings (:attr:`CvxpyBackend.default_settings`): solver ``CLARABEL`` with
``tol_feas``, ``tol_gap_abs``, ``tol_gap_rel`` at 1e-11 (cvxpy's conic form of
the least-squares objective is better conditioned than ``P``, so Clarabel
reaches these here), retried with Clarabel's default 1e-8 when it stops short
on a bounds-only problem or when cvxpy raises ``SolverError`` (Clarabel's
numerical trouble, seen with ``rho = 1e-6`` and the large position-only bounds
of ``velocity_limits="scaled"``) (:attr:`CvxpyBackend.retry_settings`). It is
slow (cvxpy's parameter substitution costs milliseconds per solve) and meant as
the reference in tests, not for long runs. Tolerance: 1e-9.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np

from ckik_qp.qp.problem import QPBackend, QPProblem, QPStatus, RawResult

_KIND = {
    "optimal": QPStatus.SOLVED,
    "optimal_inaccurate": QPStatus.MAX_ITERATIONS,
    "user_limit": QPStatus.MAX_ITERATIONS,
    "infeasible": QPStatus.INFEASIBLE,
    "infeasible_inaccurate": QPStatus.INFEASIBLE,
}


class CvxpyBackend(QPBackend):
    """cvxpy formulation with Parameters (DPP), solved by Clarabel."""

    name = "cvxpy"
    tolerance = 1e-9
    reuses_solver = True
    default_settings: ClassVar[dict[str, Any]] = {
        "solver": "CLARABEL",
        "tol_feas": 1e-11,
        "tol_gap_abs": 1e-11,
        "tol_gap_rel": 1e-11,
    }
    retry_settings: ClassVar[dict[str, Any]] = {"tol_feas": 1e-8, "tol_gap_abs": 1e-8, "tol_gap_rel": 1e-8}
    retry_on_error = True

    def __init__(self, **settings: Any) -> None:
        super().__init__(**settings)
        self._problem: Any = None
        self._x: Any = None
        self._params: dict[str, Any] = {}
        self._lb_idx = np.empty(0, dtype=int)
        self._ub_idx = np.empty(0, dtype=int)

    def _build(self, problem: QPProblem) -> None:
        import cvxpy as cp

        n, m, k = problem.n, problem.m, problem.M.shape[0]
        x = cp.Variable(n, name="x")
        p: dict[str, Any] = {
            "M": cp.Parameter((k, n), name="M"),
            "r": cp.Parameter(k, name="r"),
            "s": cp.Parameter(n, nonneg=True, name="s"),
        }
        objective = 0.5 * cp.sum_squares(p["M"] @ x - p["r"]) + 0.5 * cp.sum_squares(cp.multiply(p["s"], x))
        constraints = []
        self._lb_idx = np.flatnonzero(np.isfinite(problem.lb))
        self._ub_idx = np.flatnonzero(np.isfinite(problem.ub))
        if self._lb_idx.size:
            p["lb"] = cp.Parameter(self._lb_idx.size, name="lb")
            constraints.append(x[self._lb_idx] >= p["lb"])
        if self._ub_idx.size:
            p["ub"] = cp.Parameter(self._ub_idx.size, name="ub")
            constraints.append(x[self._ub_idx] <= p["ub"])
        if m:
            p["A"] = cp.Parameter((m, n), name="A")
            p["b"] = cp.Parameter(m, name="b")
            constraints.append(p["A"] @ x == p["b"])
        prob = cp.Problem(cp.Minimize(objective), constraints)
        if not prob.is_dpp():  # a programming error: the formulation above is DPP by construction
            raise RuntimeError("cvxpy reference problem is not DPP")
        self._problem, self._x, self._params = prob, x, p

    def _solve(self, problem: QPProblem, setup: bool, settings: Mapping[str, Any]) -> RawResult:
        if setup:
            self._build(problem)
        p = self._params
        p["M"].value = problem.M
        p["r"].value = problem.r
        w = np.ones(problem.n) if problem.w is None else problem.w
        p["s"].value = np.sqrt(problem.rho * w)
        if "lb" in p:
            p["lb"].value = problem.lb[self._lb_idx]
        if "ub" in p:
            p["ub"].value = problem.ub[self._ub_idx]
        if "A" in p:
            p["A"].value = problem.A
            p["b"].value = problem.b
        options = dict(settings)
        solver = options.pop("solver")
        with warnings.catch_warnings():  # "solution may be inaccurate": reported as the status instead
            warnings.simplefilter("ignore")
            self._problem.solve(solver=solver, **options)
        status = str(self._problem.status)
        x = self._x.value
        if x is None:
            x = np.full(problem.n, np.nan)
        iterations = int(getattr(self._problem.solver_stats, "num_iters", None) or 0)
        return RawResult(np.asarray(x, dtype=float), _KIND.get(status, QPStatus.ERROR), status, iterations)
