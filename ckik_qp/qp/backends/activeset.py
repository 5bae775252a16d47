"""The project's own dense primal active-set solver (:mod:`ckik_qp.qp.activeset`), compiled with numba.

The problem is handed over in its least-squares form (``M``, ``r``, ``rho``,
``w``, ``A``, ``b``, bounds), not as ``P``, ``q``: the solver works with ``M``
directly (the reduced Hessian is formed from ``M Z``). Problems without
equalities start from the previous solution of the same structure (0 at
first), clipped into the box; with equalities, a phase 1 (``min ||A x - b||^2``
over the box by the same method) first finds a feasible point. The working set
of the previous solve (``-1/0/+1`` per variable) is the warm start; it lives,
with the workspace, in the solver object kept per problem structure.

Settings (:attr:`ActiveSetBackend.default_settings`): ``max_iterations``
(``None``: :func:`ckik_qp.qp.activeset.default_max_iterations`, ``5 (n + m) + 10``
subproblem solves, both phases together).

Accuracy. Iterates stay in the box exactly (variables in the working set sit
on their bound, the others are clipped after each step), so bounds hold
without any violation; the equality residual is that of rounding (a feasible
start is kept feasible by steps in the null space of the free columns), about
1e-15 relative. Optimality: the reduced gradient on the null space vanishes to
rounding and no bound multiplier is below ``-1e-13`` times its rounding scale
(:data:`ckik_qp.qp.activeset.RELEASE_RCOND`). Tolerance (the layer's check):
1e-9, like every backend. The hierarchical QP uses the same solver through a
fused compiled step (:mod:`solvers.hqp`) when its backend is ``"activeset"``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np

from ckik_qp.qp import activeset as aset
from ckik_qp.qp.problem import QPBackend, QPProblem, QPStatus, RawResult

_KIND = {
    aset.SOLVED: QPStatus.SOLVED,
    aset.MAX_ITERATIONS: QPStatus.MAX_ITERATIONS,
    aset.INFEASIBLE: QPStatus.INFEASIBLE,
    aset.NON_FINITE: QPStatus.ERROR,
    aset.WORKSPACE_TOO_SMALL: QPStatus.ERROR,
    aset.INACCURATE: QPStatus.INACCURATE,
}


def qp_status(code: int) -> QPStatus:
    """The layer's :class:`~ckik_qp.qp.QPStatus` of a solver status code."""
    return _KIND.get(int(code), QPStatus.ERROR)


class _Solver:
    """Workspace, warm-start point and working set of one problem structure."""

    def __init__(self, n: int, m: int, k: int) -> None:
        self.ws = np.empty(aset.any_start_workspace_size(n, m, k))
        self.x = np.zeros(n)
        self.state = np.zeros(n)
        self.mult = np.zeros(m + n)


class ActiveSetBackend(QPBackend):
    """Dense primal active set (null-space steps, exact bounds), warm-started from its last working set."""

    name = "activeset"
    tolerance = 1e-9
    reuses_solver = True
    default_settings: ClassVar[dict[str, Any]] = {"max_iterations": None}

    def __init__(self, **settings: Any) -> None:
        super().__init__(**settings)
        self._solver: _Solver | None = None

    def _solve(self, problem: QPProblem, setup: bool, settings: Mapping[str, Any]) -> RawResult:
        n, m, k = problem.n, problem.m, problem.M.shape[0]
        if setup or self._solver is None:
            self._solver = _Solver(n, m, k)
        s = self._solver
        cap = settings.get("max_iterations")
        cap = aset.default_max_iterations(n, m) if cap is None else int(cap)
        w = np.ones(n) if problem.w is None else np.ascontiguousarray(problem.w, dtype=float)
        x = s.x.copy()
        status, iterations = aset.bls_solve_any_start(
            np.ascontiguousarray(problem.M, dtype=float),
            np.ascontiguousarray(problem.r, dtype=float),
            float(problem.rho),
            w,
            np.ascontiguousarray(problem.A, dtype=float),
            np.ascontiguousarray(problem.b, dtype=float),
            np.ascontiguousarray(problem.lb, dtype=float),
            np.ascontiguousarray(problem.ub, dtype=float),
            x,
            s.state,
            s.mult,
            cap,
            s.ws,
        )
        if status == aset.SOLVED:
            s.x[:] = x
        else:  # do not warm-start from a failure
            s.x[:] = 0.0
            s.state[:] = 0.0
        return RawResult(x, qp_status(status), aset.STATUS_TEXT[status], int(iterations))
