"""OSQP (operator-splitting ADMM, osqp >= 1.0) with a kept solver object.

The problem is passed in OSQP's form ``l <= [I; A] x <= u`` (box rows first, the
equalities as ``l = u = b``). ``P`` (upper triangle) and the constraint matrix
are stored with a *dense* sparsity pattern, explicit zeros included, so that
:meth:`osqp.OSQP.update` can replace their values (``Px``, ``Ax``) without a new
factorisation pattern; the solver object is set up once per problem structure
and warm-started from its previous primal/dual solution afterwards
(``warm_starting``).

Accuracy. OSQP's default ``eps_abs = eps_rel = 1e-3`` leaves bounds violated by
up to about 1e-3 of the problem scale, far from the 1e-9 required here. ADMM
alone needs very many iterations for 1e-9, so the adapter uses ``eps = 1e-8``
and *polishing* (after ADMM, OSQP guesses the active set and solves its KKT
system, so active bounds and equalities hold to rounding). A result that still
fails the 1e-9 check (polishing failed), or a bounds-only problem that hits the
iteration limit, is solved once more, warm-started, with ``eps = 1e-10`` and
50 000 iterations (:attr:`OSQPBackend.retry_settings`). Problems with
equalities get at most 4000 iterations (:attr:`OSQPBackend.equality_settings`):
for level 2 of the HQP the feasible set is often a single point (level 1
saturated n - 2 bounds), where ADMM crawls; the caller's fallback handles the
reported iteration limit at a bounded cost.

Quiet. OSQP 1.x prints "Polishing not needed" to stdout, ignoring ``verbose``,
whenever it polishes a solution without active constraints (osqp/osqp issue
785), which would corrupt ``--json`` output. Each solve therefore runs with the
C-level stdout (file descriptor 1) redirected to the null device
(:func:`quiet_c_stdout`); output written to it by other threads during a solve
would be lost too.

Settings (:attr:`OSQPBackend.default_settings`): ``eps_abs = eps_rel = 1e-8``,
``polishing`` with 3 refinement steps, ``max_iter`` 20 000, warm start on,
silent. Tolerance: 1e-9.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys
from collections.abc import Iterator, Mapping
from typing import Any, ClassVar

import numpy as np

from ckik_qp.qp.problem import QPBackend, QPProblem, QPStatus, RawResult

_KIND = {
    "solved": QPStatus.SOLVED,
    "solved inaccurate": QPStatus.MAX_ITERATIONS,
    "maximum iterations reached": QPStatus.MAX_ITERATIONS,
    "run time limit reached": QPStatus.MAX_ITERATIONS,
    "primal infeasible": QPStatus.INFEASIBLE,
    "primal infeasible inaccurate": QPStatus.INFEASIBLE,
}

_LIBC: Any = None


@contextlib.contextmanager
def quiet_c_stdout() -> Iterator[None]:
    """Redirect file descriptor 1 to the null device (C-level output only) for the block."""
    global _LIBC
    try:
        if _LIBC is None:
            _LIBC = ctypes.CDLL(None)
        sys.stdout.flush()
        _LIBC.fflush(None)
        saved = os.dup(1)
    except (OSError, AttributeError, ValueError):  # no libc / no fd 1: run unsilenced
        yield
        return
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1)
        yield
    finally:
        _LIBC.fflush(None)
        os.dup2(saved, 1)
        os.close(saved)
        os.close(null)


class OSQPBackend(QPBackend):
    """OSQP with ``update``, warm start, ``eps = 1e-8``, polishing, and a tighter retry."""

    name = "osqp"
    tolerance = 1e-9
    reuses_solver = True
    default_settings: ClassVar[dict[str, Any]] = {
        "eps_abs": 1e-8,
        "eps_rel": 1e-8,
        "polishing": True,
        "polish_refine_iter": 3,
        "max_iter": 20_000,
        "warm_starting": True,
        "verbose": False,
    }
    equality_settings: ClassVar[dict[str, Any]] = {"max_iter": 4000}
    retry_settings: ClassVar[dict[str, Any]] = {"eps_abs": 1e-10, "eps_rel": 1e-10, "max_iter": 50_000}

    def __init__(self, **settings: Any) -> None:
        super().__init__(**settings)
        self._solver: Any = None
        self._p_idx: tuple[Any, Any] = (None, None)
        self._applied: dict[str, Any] = {}

    def _solve(self, problem: QPProblem, setup: bool, settings: Mapping[str, Any]) -> RawResult:
        n, m = problem.n, problem.m
        # Constraint matrix [I; A] in CSC column order: for column j, row j then rows n..n+m-1.
        Ax = np.empty((m + 1, n))
        Ax[0] = 1.0
        Ax[1:] = problem.A
        l = np.concatenate([problem.lb, problem.b])
        u = np.concatenate([problem.ub, problem.b])
        if setup:
            import osqp
            import scipy.sparse as sp

            col, row = np.tril_indices(n)  # entries (row, col), row <= col: the upper triangle, column by column
            self._p_idx = (row, col)
            indptr = np.concatenate([[0], np.cumsum(np.arange(1, n + 1))])
            P = sp.csc_matrix((problem.P[row, col], row, indptr), (n, n))
            a_rows = np.concatenate([np.arange(n)[None, :], np.repeat(np.arange(n, n + m)[:, None], n, axis=1)]).T
            A = sp.csc_matrix((Ax.T.ravel(), a_rows.ravel(), np.arange(0, (m + 1) * n + 1, m + 1)), (n + m, n))
            self._solver = osqp.OSQP()
            self._solver.setup(P, problem.q, A, l, u, **settings)
            self._applied = dict(settings)
        else:
            changed = {k: v for k, v in settings.items() if self._applied.get(k) != v}
            if changed:
                self._solver.update_settings(**changed)
                self._applied.update(changed)
            row, col = self._p_idx
            self._solver.update(q=problem.q, l=l, u=u, Px=problem.P[row, col], Ax=Ax.T.ravel())
        with quiet_c_stdout():
            res = self._solver.solve(raise_error=False)
        status = str(res.info.status)
        kind = _KIND.get(status, QPStatus.ERROR)
        if kind is QPStatus.SOLVED and res.info.status_polish < 0:
            status += " (polishing failed; ADMM solution)"
        return RawResult(np.array(res.x), kind, status, int(res.info.iter))
