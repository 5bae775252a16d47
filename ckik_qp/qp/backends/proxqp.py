"""ProxSuite ProxQP, dense backend with native box constraints, kept and warm-started.

One :class:`proxsuite.proxqp.dense.QP` per problem structure, built with
``n_eq = m`` equalities, no general inequalities and ``box_constraints=True``
(the bounds are handled by the solver's box, not as ``n`` extra rows); later
calls use :meth:`proxsuite.proxqp.dense.QP.update` (the preconditioner of the first problem is kept) and
``WARM_START_WITH_PREVIOUS_RESULT``.


Settings (:attr:`ProxQPBackend.default_settings`). ProxQP's default absolute
``eps_abs = 1e-5`` would leave bound violations of that order. Bounds-only
problems (level 1) use ``eps_abs = eps_rel = 1e-10`` (1-5 warm-started
iterations on Table III steps), problems with equalities (level 2,
:attr:`ProxQPBackend.equality_settings`) ``1e-11`` and
``primal_infeasibility_solving``: on a degenerate level 2 (the feasible set is
the single point ``qd_1``) ProxQP then stops within a few hundred iterations with
``PROXQP_SOLVED_CLOSEST_PRIMAL_FEASIBLE`` (reported as infeasible; the caller
falls back) instead of running into millions of inner iterations.
``max_iter`` 1000 outer and ``max_iter_in`` 200 inner iterations bound the cost
of a hard step; the duality-gap check is off (the residual criteria bound the
bound violation). ProxQP's preconditioner is *off*
(``compute_preconditioner=False``): the HQP's problems are already scaled
(normalised velocities), and with the equilibration on, ProxQP's termination
test is made in the scaled space, which let box bounds be violated by ~100x
``eps`` on Table III steps (1.5e-8 at ``eps = 1e-9``; 8e-11 without it). A
solution failing the 1e-9 check is re-solved once with ``eps = 1e-12``
(:attr:`ProxQPBackend.retry_settings`). Infinite bounds are accepted as they
are. Tolerance: 1e-9.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np

from ckik_qp.qp.problem import QPBackend, QPProblem, QPStatus, RawResult


class ProxQPBackend(QPBackend):
    """ProxQP dense with box constraints, ``update`` and warm start."""

    name = "proxqp"
    tolerance = 1e-9
    reuses_solver = True
    default_settings: ClassVar[dict[str, Any]] = {
        "eps_abs": 1e-10,
        "eps_rel": 1e-10,
        "check_duality_gap": False,
        "max_iter": 1000,
        "max_iter_in": 200,
        "verbose": False,
    }
    equality_settings: ClassVar[dict[str, Any]] = {
        "eps_abs": 1e-11,
        "eps_rel": 1e-11,
        "primal_infeasibility_solving": True,
    }
    retry_settings: ClassVar[dict[str, Any]] = {"eps_abs": 1e-12, "eps_rel": 1e-12}

    def __init__(self, **settings: Any) -> None:
        super().__init__(**settings)
        self._qp: Any = None

    def _solve(self, problem: QPProblem, setup: bool, settings: Mapping[str, Any]) -> RawResult:
        from proxsuite import proxqp

        A = problem.A if problem.m else None
        b = problem.b if problem.m else None
        if setup:
            qp = proxqp.dense.QP(problem.n, problem.m, 0, True)
            qp.settings.initial_guess = proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
            for key, value in settings.items():
                setattr(qp.settings, key, value)
            qp.init(problem.P, problem.q, A, b, None, None, None, problem.lb, problem.ub, compute_preconditioner=False)
            self._qp = qp
        else:
            for key, value in settings.items():
                setattr(self._qp.settings, key, value)
            self._qp.update(
                problem.P, problem.q, A, b, None, None, None, problem.lb, problem.ub, update_preconditioner=False
            )
        self._qp.solve()
        info = self._qp.results.info
        out = proxqp.QPSolverOutput
        kind = {
            out.PROXQP_SOLVED: QPStatus.SOLVED,
            out.PROXQP_MAX_ITER_REACHED: QPStatus.MAX_ITERATIONS,
            out.PROXQP_PRIMAL_INFEASIBLE: QPStatus.INFEASIBLE,
            out.PROXQP_SOLVED_CLOSEST_PRIMAL_FEASIBLE: QPStatus.INFEASIBLE,
        }.get(info.status, QPStatus.ERROR)
        return RawResult(np.array(self._qp.results.x), kind, str(info.status.name), int(info.iter))
