"""Shared adapter for backends reached through :func:`qpsolvers.solve_problem`.

qpsolvers has no persistent solver objects: each call builds the library's
problem anew (that is the price of these backends; the adapters that keep a
solver object talk to their library directly). Subclasses name the qpsolvers
solver, its settings and whether it wants sparse matrices.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np

from ckik_qp.qp.problem import QPBackend, QPProblem, QPStatus, RawResult


class QpsolversBackend(QPBackend):
    """A backend solved by ``qpsolvers.solve_problem(..., solver=solver, **settings)``."""

    #: The qpsolvers solver name.
    solver: ClassVar[str] = ""
    #: Pass ``P`` and ``A`` as ``scipy.sparse.csc_matrix`` (for sparse-only solvers).
    sparse: ClassVar[bool] = False

    def _status(self, solution: Any) -> str:
        """The library's status text, from ``solution.extras`` where the adapter keeps it."""
        return "found" if solution.found else "not found"

    def _solve(self, problem: QPProblem, setup: bool, settings: Mapping[str, Any]) -> RawResult:
        import qpsolvers

        P: Any = problem.P
        A: Any = problem.A if problem.m else None
        if self.sparse:
            import scipy.sparse as sp

            P = sp.csc_matrix(P)
            A = sp.csc_matrix(A) if A is not None else None
        qp = qpsolvers.Problem(P, problem.q, None, None, A, problem.b if problem.m else None, problem.lb, problem.ub)
        with warnings.catch_warnings():  # the status is reported in the result instead
            warnings.simplefilter("ignore")
            sol = qpsolvers.solve_problem(qp, solver=self.solver, **settings)
        x = sol.x if sol.x is not None else np.full(problem.n, np.nan)
        return RawResult(np.asarray(x, dtype=float), self._kind(sol), self._status(sol))

    def _kind(self, solution: Any) -> QPStatus:
        return QPStatus.SOLVED if solution.found else QPStatus.ERROR
