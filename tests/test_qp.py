"""The QP layer: problem assembly (no solver), every installed backend on known QPs, reuse, failures."""

from __future__ import annotations

import numpy as np
import pytest

from ckik_qp import qp
from ckik_qp.exceptions import InvalidInput, QPError, UnknownName
from ckik_qp.qp import QPBackend, QPProblem, QPStatus, RawResult

BACKENDS = qp.installed_backends()
RNG = np.random.default_rng(42)


def _box_problem(c: np.ndarray, lb: np.ndarray, ub: np.ndarray, rho: float = 0.0) -> QPProblem:
    """``min 1/2 ||x - c||^2 + rho/2 ||x||^2`` over a box: the answer is ``clip(c / (1 + rho), lb, ub)``."""
    n = c.size
    return QPProblem.least_squares(np.eye(n), c, rho, lb, ub)


def _equality_problem() -> tuple[QPProblem, np.ndarray]:
    """``min 1/2 ||x - c||^2`` s.t. ``sum(x) = 1``, ``x >= 0``: projection onto the simplex (known in closed form)."""
    c = np.array([0.9, 0.6, -0.4, 0.1])
    # Simplex projection: x = max(c - tau, 0) with tau such that sum = 1 -> tau = 0.25 (support {0, 1}).
    expected = np.array([0.65, 0.35, 0.0, 0.0])
    problem = QPProblem.least_squares(
        np.eye(4), c, 0.0, np.zeros(4), np.full(4, np.inf), A=np.ones((1, 4)), b=np.array([1.0])
    )
    return problem, expected


def test_least_squares_assembly_without_a_solver():
    M = RNG.normal(size=(3, 5))
    r = RNG.normal(size=3)
    w = np.array([1.0, 2.0, 3.0, 4.0, 5.0])
    lb, ub = -np.ones(5), np.ones(5)
    A, b = RNG.normal(size=(2, 5)), RNG.normal(size=2)
    p = QPProblem.least_squares(M, r, 0.5, lb, ub, A, b, w)
    np.testing.assert_allclose(p.P, M.T @ M + 0.5 * np.diag(w), rtol=1e-15, atol=1e-15)
    np.testing.assert_allclose(p.q, -M.T @ r, rtol=1e-15)
    assert (p.n, p.m) == (5, 2)
    # The standard form differs from the least-squares objective by the constant 1/2 |r|^2.
    for _ in range(3):
        x = RNG.normal(size=5)
        assert 0.5 * x @ p.P @ x + p.q @ x + 0.5 * r @ r == pytest.approx(p.objective(x), rel=1e-12)
    q0 = QPProblem.least_squares(M, r, 0.5, lb, ub)
    assert q0.m == 0 and q0.A.shape == (0, 5) and q0.structure != p.structure
    q_inf = QPProblem.least_squares(M, r, 0.5, np.full(5, -np.inf), ub)
    assert q_inf.structure != q0.structure  # which bounds are finite is part of the structure


def test_violation_residual_scale_and_active_bounds():
    p = QPProblem.least_squares(np.eye(3), np.zeros(3), 0.0, np.array([-1.0, -np.inf, 0.0]), np.array([2.0, 50.0, 1.0]))
    assert p.bound_scale() == 50.0
    assert p.bound_violation(np.array([0.0, 0.0, 0.5])) == 0.0
    assert p.bound_violation(np.array([-1.5, 0.0, 1.25])) == 0.5
    lo, hi = p.active_bounds(np.array([-1.0, 50.0, 0.5]), 1e-9)
    assert lo.tolist() == [True, False, False] and hi.tolist() == [False, True, False]
    e, _ = _equality_problem()
    assert e.equality_residual(np.array([0.5, 0.5, 0.0, 0.0])) == 0.0
    assert e.equality_residual(np.array([1.0, 0.5, 0.0, 0.0])) == 0.5


@pytest.mark.parametrize("backend", BACKENDS)
def test_box_qp_has_the_clipped_answer(backend):
    be = qp.create_backend(backend)
    lb = np.array([-1.0, -np.inf, 0.0, -2.0])
    ub = np.array([1.0, 3.0, np.inf, 2.0])
    c = np.array([2.5, -7.0, -1.0, 0.3])
    p = _box_problem(c, lb, ub, rho=0.25)
    sol = be.solve(p)
    assert sol.found, sol.status
    assert sol.kind is QPStatus.SOLVED and sol.backend == backend
    np.testing.assert_allclose(sol.x, np.clip(c / 1.25, lb, ub), rtol=0, atol=1e-7)
    assert sol.bound_violation <= be.tolerance * p.bound_scale()


@pytest.mark.parametrize("backend", BACKENDS)
def test_equality_and_bounds(backend):
    be = qp.create_backend(backend)
    p, expected = _equality_problem()
    sol = be.solve(p)
    assert sol.found, sol.status
    np.testing.assert_allclose(sol.x, expected, rtol=0, atol=1e-7)
    assert sol.equality_residual <= be.tolerance * p.equality_scale(sol.x)
    assert sol.bound_violation <= be.tolerance * p.bound_scale()


@pytest.mark.parametrize("backend", BACKENDS)
def test_solver_object_is_reused_and_stays_correct(backend):
    be = qp.create_backend(backend)
    n = 5
    lb, ub = -np.ones(n), np.ones(n)
    handles = []
    for _ in range(6):
        M = RNG.normal(size=(3, n)) * 10
        r = RNG.normal(size=3) * 20
        p = QPProblem.least_squares(M, r, 1e-2, lb, ub)
        sol = be.solve(p)
        assert sol.found, sol.status
        ref = qp.create_backend("quadprog" if "quadprog" in BACKENDS else "daqp").solve(p)
        # Compare on the task (M x), which the regularised optimum fixes tightly, and on x.
        np.testing.assert_allclose(M @ sol.x, M @ ref.x, rtol=0, atol=1e-5)
        handles.append(_solver_handle(be))
    if be.reuses_solver:
        assert all(h is handles[0] for h in handles) and handles[0] is not None
    # A new structure (another size) is set up anew and solved correctly.
    p = _box_problem(np.array([3.0, -3.0]), -np.ones(2), np.ones(2))
    sol = be.solve(p)
    assert sol.found and np.allclose(sol.x, [1.0, -1.0], atol=1e-7)


def _solver_handle(be: QPBackend) -> object:
    for attr in ("_solver", "_qp", "_model", "_problem"):
        if hasattr(be, attr):
            return getattr(be, attr)
    return None


@pytest.mark.parametrize("backend", BACKENDS)
def test_infeasible_problem_is_reported_not_returned(backend):
    be = qp.create_backend(backend)
    # x1 + x2 = 3 with both in [0, 1]: infeasible.
    p = QPProblem.least_squares(
        np.eye(2), np.zeros(2), 1.0, np.zeros(2), np.ones(2), A=np.ones((1, 2)), b=np.array([3.0])
    )
    sol = be.solve(p)
    assert not sol.found
    assert sol.kind in (QPStatus.INFEASIBLE, QPStatus.MAX_ITERATIONS, QPStatus.ERROR, QPStatus.INACCURATE)
    assert sol.status and sol.backend == backend
    with pytest.raises(QPError, match=rf"QP backend '{backend}' failed with status 'level 2: ") as info:
        sol.raise_if_failed(p, "level 2")
    assert info.value.problem is p and info.value.backend == backend


class _Scripted(QPBackend):
    """A backend that returns what it is told (to test the checks of the base class)."""

    name = "scripted"

    def __init__(self, raw: RawResult | Exception) -> None:
        super().__init__()
        self.raw = raw

    def _solve(self, problem, setup, settings):
        if isinstance(self.raw, Exception):
            raise self.raw
        return self.raw


def test_a_solution_outside_the_tolerance_is_not_found():
    p = _box_problem(np.array([5.0, 0.0]), -np.ones(2), np.ones(2))
    sol = _Scripted(RawResult(np.array([1.0 + 1e-6, 0.0]), QPStatus.SOLVED, "optimal")).solve(p)
    assert not sol.found and sol.kind is QPStatus.INACCURATE
    assert "bound violated by 1e-06 > 1e-09" in sol.status
    sol = _Scripted(RawResult(np.array([1.0 + 1e-10, 0.0]), QPStatus.SOLVED, "optimal")).solve(p)
    assert sol.found and sol.bound_violation == pytest.approx(1e-10, rel=1e-3)
    e, _ = _equality_problem()
    sol = _Scripted(RawResult(np.array([0.7, 0.35, 0.0, 0.0]), QPStatus.SOLVED, "optimal")).solve(e)
    assert not sol.found and "equality residual" in sol.status


def test_backend_exceptions_and_nan_become_statuses():
    p = _box_problem(np.zeros(2), -np.ones(2), np.ones(2))
    sol = _Scripted(RuntimeError("boom")).solve(p)
    assert not sol.found and sol.kind is QPStatus.ERROR and sol.status == "RuntimeError: boom"
    assert np.isnan(sol.x).all() and sol.x.shape == (2,)
    sol = _Scripted(RawResult(np.array([np.nan, 0.0]), QPStatus.SOLVED, "optimal")).solve(p)
    assert not sol.found and sol.kind is QPStatus.ERROR and "non-finite" in sol.status
    sol = _Scripted(RawResult(np.zeros(3), QPStatus.SOLVED, "optimal")).solve(p)
    assert not sol.found and "no solution vector" in sol.status


def test_retry_settings_are_used_once_after_a_failed_check():
    class Flaky(QPBackend):
        name = "flaky"
        retry_settings = {"tight": True}  # noqa: RUF012 - test double

        def __init__(self):
            super().__init__()
            self.seen = []

        def _solve(self, problem, setup, settings):
            self.seen.append(dict(settings))
            good = settings.get("tight", False)
            return RawResult(np.zeros(problem.n) + (0.0 if good else 2.0), QPStatus.SOLVED, "ok")

    be = Flaky()
    sol = be.solve(_box_problem(np.zeros(2), -np.ones(2), np.ones(2)))
    assert sol.found and be.seen == [{}, {"tight": True}]
    assert sol.status.startswith("ok (retry after: ok (bound violated by 1")


def test_unknown_backend_lists_installed_ones_and_how_to_install(monkeypatch):
    with pytest.raises(UnknownName, match=r"backend: got 'gurobi', expected one of 'daqp'.*installed backends") as e:
        qp.check_backend("gurobi")
    assert set(e.value.valid) == set(BACKENDS)
    with pytest.raises(InvalidInput, match=r"backend: got 3, expected one of"):
        qp.check_backend(3)
    missing = qp.BackendInfo("daqp", qp.BACKENDS["daqp"].load, ("no_such_module_xyz",), "pip install daqp", "")
    monkeypatch.setitem(qp.BACKENDS, "daqp", missing)
    with pytest.raises(UnknownName, match=r"'daqp' is supported but not installed: pip install daqp"):
        qp.check_backend("daqp")
    with pytest.raises(UnknownName, match=r"also supported once installed: daqp \(pip install daqp\)"):
        qp.check_backend("nope")


def test_every_supported_backend_has_an_adapter_with_documented_settings():
    assert {"osqp", "proxqp", "daqp", "quadprog", "clarabel", "cvxpy"} <= set(qp.supported_backends())
    assert qp.DEFAULT_BACKEND in BACKENDS
    for name in BACKENDS:
        cls = qp.backend_class(name)
        assert cls.name == name and 0 < cls.tolerance <= 1e-9
        assert cls.__doc__ and cls.__module__.startswith("ckik_qp.qp.backends.")
    # OSQP's default eps of 1e-3 is not what the adapter uses.
    osqp_cls = qp.backend_class("osqp") if "osqp" in BACKENDS else None
    if osqp_cls is not None:
        assert osqp_cls.default_settings["eps_abs"] <= 1e-8 and osqp_cls.default_settings["polishing"]
