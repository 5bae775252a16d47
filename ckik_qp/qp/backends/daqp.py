"""DAQP (dual active-set), a kept :class:`daqp.Model` warm-started from its last working set.

DAQP solves ``min 1/2 x^T H x + f^T x`` s.t. ``blower <= [x; A x] <= bupper``:
the first ``n`` bounds are simple bounds on ``x`` and the equalities are rows
of ``A`` with ``sense = 5``. The model is set up once per problem structure;
later calls :meth:`daqp.Model.update` the data without a sense array, so the
working set of the previous solve is the warm start.

Settings (:attr:`DAQPBackend.default_settings`): ``primal_tol = 1e-11``
(absolute; DAQP's default 1e-6 would let inactive bounds be violated by that
much), ``iter_limit`` 10 000; the other settings are DAQP's defaults (in
particular ``eps_prox = -1e-6``: proximal-point iterations only if the Hessian
is singular, which the regularised levels never are). Active-set solutions
meet their active bounds and equalities exactly up to rounding. Tolerance: 1e-9.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np

from ckik_qp.qp.problem import QPBackend, QPProblem, QPStatus, RawResult

#: DAQP exit flags (include/constants.h of DAQP).
_KIND = {
    1: (QPStatus.SOLVED, "optimal"),
    2: (QPStatus.SOLVED, "soft optimal"),
    -1: (QPStatus.INFEASIBLE, "infeasible"),
    -2: (QPStatus.ERROR, "cycling"),
    -3: (QPStatus.ERROR, "unbounded"),
    -4: (QPStatus.MAX_ITERATIONS, "iteration limit"),
    -5: (QPStatus.ERROR, "non-convex"),
    -6: (QPStatus.ERROR, "overdetermined initial active set"),
}


class DAQPBackend(QPBackend):
    """DAQP ``Model`` with ``update`` and working-set warm start, ``primal_tol = 1e-11``."""

    name = "daqp"
    tolerance = 1e-9
    reuses_solver = True
    default_settings: ClassVar[dict[str, Any]] = {"primal_tol": 1e-11, "iter_limit": 10_000}

    def __init__(self, **settings: Any) -> None:
        super().__init__(**settings)
        self._model: Any = None
        self._applied: dict[str, Any] = {}

    def _solve(self, problem: QPProblem, setup: bool, settings: Mapping[str, Any]) -> RawResult:
        bupper = np.concatenate([problem.ub, problem.b])
        blower = np.concatenate([problem.lb, problem.b])
        if setup:
            import daqp

            sense = np.zeros(problem.n + problem.m, dtype=np.int32)
            sense[problem.n :] = 5  # equality rows
            model = daqp.Model()
            model.settings = dict(settings)
            model.setup(problem.P, problem.q, problem.A, bupper, blower, sense)
            self._model = model
            self._applied = dict(settings)
        else:
            if settings != self._applied:
                self._model.settings = dict(settings)
                self._applied = dict(settings)
            A = problem.A if problem.m else None  # daqp rejects an update with a 0-row A
            flag = self._model.update(H=problem.P, f=problem.q, A=A, bupper=bupper, blower=blower)
            if flag is not None and flag < 0:
                return RawResult(np.full(problem.n, np.nan), QPStatus.ERROR, f"update failed ({flag})")
        x, _, exitflag, info = self._model.solve()
        kind, text = _KIND.get(int(exitflag), (QPStatus.ERROR, "unknown"))
        return RawResult(np.array(x), kind, f"{text} ({int(exitflag)})", int(info["iterations"]))
