"""The hierarchical QP strategy: built problems, cross-backend equivalence, equivalence with CRMRC/DRM, runs.

Tolerances. ``J_v`` is 3 x n, so level 1 is degenerate without regularisation and
different backends may return different ``qd`` with the same ``J_v qd``: the
backends are compared with the cvxpy reference on the *task residuals*
``J_v qd - v`` (mm/s) and ``J_w qd - w`` (rad/s), within :data:`RESIDUAL_TOL`
(measured agreement on the shared problems, times ~10-50).

The default ``regularization`` is 0 (exact priority: the position level is the
position-only bounded least-squares optimum; checked against scipy's BVLS at the
end). The regularised form (``rho > 0``, here the former default
:data:`REGULARISED`, ``rho = 1e-2``) has a unique level-1 point, so it is the one
compared with closed forms. HQP equals CRMRC and DRM only in the limit
``regularization, damping -> 0``: with ``rho`` and ``lambda`` the lexicographic
solution moves by ``O(rho/sigma^2)`` (``sigma`` the smallest singular value of
the free columns of ``J_v D``), which on these problems is ~1e-3 relative at
``rho = 1e-2``. Two kinds of test therefore:

* with small ``(rho, lambda)`` every backend's ``qd`` equals CRMRC's / DRM's to a
  state tolerance (``dt |qd_hqp - qd_ref| <= 2e-9`` mm or rad); smaller values
  still break particular backends (DAQP's proximal iterations for a nearly
  singular Hessian, ProxQP's and OSQP's iteration counts), larger ones leave the
  bias above the tolerance;
* at ``rho = 1e-2`` and the default ``lambda`` every backend equals the exact regularised
  lexicographic solution, computed here in closed form from the KKT systems,
  and that closed form is checked to tend to CRMRC's and DRM's answer as
  ``rho, lambda -> 0``.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from scipy.optimize import lsq_linear

import solvers
import solvers.hqp as hqp_module
from ckik_qp import Failure, InvalidInput, LoopSettings, paper, solve
from ckik_qp.ik.strategy import integrate
from ckik_qp.qp import QPBackend, QPStatus, RawResult
from ckik_qp.qp import activeset as aset
from ckik_qp.qp import problem as qpmod
from ckik_qp.qp.backends.daqp import DAQPBackend
from ckik_qp.qp.backends.osqp import OSQPBackend
from experiments.bench.qp import QPBenchRow, bench_hqp
from experiments.cli import main
from solvers.hqp import HQP, keep_inside

from .problems import ROBOTS, TABLE3, limit_problem, qp_problems, random_configurations, step_problem, target_of

BACKENDS = qpmod.installed_backends()
REFERENCE = "cvxpy"
PROBLEMS = qp_problems()

#: Largest disagreement with the cvxpy reference on the task residuals (mm/s, rad/s) at
#: :data:`REGULARISED`. Measured maxima over the shared problems: daqp 2e-10, quadprog 2e-10,
#: activeset 2e-10, proxqp 1e-7, osqp 3e-7, clarabel 2e-7.
RESIDUAL_TOL = {
    "daqp": 1e-8, "quadprog": 1e-8, "activeset": 1e-8, "proxqp": 2e-6, "osqp": 1e-5, "clarabel": 1e-5, "cvxpy": 0.0,
}  # fmt: skip
#: Largest ``|qd - closed form|`` (mm/s, rad/s) at :data:`REGULARISED` where no bound is active.
#: Measured: daqp/quadprog/activeset 1e-13, clarabel 5e-8, proxqp 5e-9, cvxpy 2e-6 (n = 8), osqp 2e-5 (n = 8).
CLOSED_FORM_TOL = {
    "daqp": 1e-9, "quadprog": 1e-9, "activeset": 1e-9, "proxqp": 1e-6, "osqp": 1e-4, "clarabel": 1e-6, "cvxpy": 1e-5,
}  # fmt: skip
#: Small parameters for the direct comparisons with CRMRC / DRM (see the module docstring).
SMALL_NO_BOUND = {"regularization": 1e-6, "damping": 1e-10}
SMALL_WITH_BOUNDS = {"regularization": 1e-8, "damping": 1e-12}
STATE_TOL = 2e-9  # mm or rad, on dt * qd
#: The regularised form (the default before exact priority became it): a unique level-1 point.
REGULARISED = {"regularization": 1e-2}


def hqp(backend: str, **params) -> HQP:
    strategy = solvers.create({"name": "hqp", "backend": backend, **params})
    assert isinstance(strategy, HQP)
    return strategy


def at_default(backend: str) -> dict[str, float]:
    """The default parameters where the backend takes them, else (quadprog: definite Hessian) :data:`REGULARISED`."""
    return REGULARISED if qpmod.backend_class(backend).needs_definite_hessian else {}


def test_tolerance_tables_cover_the_installed_backends():
    assert set(BACKENDS) <= set(RESIDUAL_TOL) and set(BACKENDS) <= set(CLOSED_FORM_TOL)
    assert REFERENCE in BACKENDS


# ----------------------------------------------------------------------------- construction
def test_registered_with_validated_parameters():
    assert "hqp" in solvers.available()
    s = solvers.create("hqp")
    assert s.parameters() == {
        "damping": 1e-6,
        "backend": qpmod.DEFAULT_BACKEND,
        "regularization": 0.0,
        "velocity_limits": "hard",
    }
    with pytest.raises(InvalidInput, match=r"strategy\.backend: got 'gurobi', expected one of 'daqp', .*'cvxpy'"):
        solvers.create({"name": "hqp", "backend": "gurobi"})
    with pytest.raises(InvalidInput, match=r"strategy\.regularization: got -1, expected a real number >= 0"):
        solvers.create({"name": "hqp", "regularization": -1})
    with pytest.raises(InvalidInput, match=r"strategy\.velocity_limits: got 'soft', expected one of 'hard', 'scaled'"):
        solvers.create({"name": "hqp", "velocity_limits": "soft"})
    with pytest.raises(InvalidInput, match=r"strategy\.damping: got -1, expected a real number >= 0"):
        solvers.create({"name": "hqp", "damping": -1})
    if "quadprog" in BACKENDS:
        with pytest.raises(InvalidInput, match=r"damping: got 0.0, expected a damping > 0 with backend 'quadprog'"):
            solvers.create({"name": "hqp", "backend": "quadprog", "damping": 0.0})


def test_built_problems_can_be_inspected_without_a_solver():
    p = PROBLEMS["one_bound"]
    h = HQP(regularization=0.5, damping=0.25)
    lo, hi = h.bounds(p)
    np.testing.assert_array_equal(lo, np.maximum(-p.qd_max, (p.lower - p.q) / p.dt))
    np.testing.assert_array_equal(hi, np.minimum(p.qd_max, (p.upper - p.q) / p.dt))
    assert hi[2] == 0.0  # theta1 sits on its upper limit
    d = p.qd_max
    qp1 = h.build_level1(p, lo, hi)
    np.testing.assert_allclose(qp1.M, p.Jv * d)
    np.testing.assert_allclose(qp1.P, (p.Jv * d).T @ (p.Jv * d) + 0.5 * np.eye(6), rtol=1e-14)
    np.testing.assert_allclose(qp1.q, -(p.Jv * d).T @ p.v, rtol=1e-14)
    np.testing.assert_array_equal(qp1.lb, lo / d)
    np.testing.assert_array_equal(qp1.ub, hi / d)
    assert qp1.m == 0
    y1 = np.clip(np.linspace(-1, 1, 6), qp1.lb, qp1.ub)
    qp2 = h.build_level2(p, qp1, y1)
    np.testing.assert_allclose(qp2.A, p.Jv * d)
    np.testing.assert_allclose(qp2.b, (p.Jv * d) @ y1)
    Jw = p.Jw * d
    np.testing.assert_allclose(qp2.P, Jw.T @ Jw + 0.25 * np.diag(d * d), rtol=1e-14)
    np.testing.assert_allclose(qp2.q, -Jw.T @ p.w, rtol=1e-14)
    # The equality is exactly consistent with y1, which lies in the box.
    assert qp2.bound_violation(y1) == 0.0 and qp2.equality_residual(y1) == 0.0
    # "scaled": only the position bounds (none for the unbounded angles).
    lo_s, hi_s = HQP(velocity_limits="scaled").bounds(p)
    np.testing.assert_array_equal(hi_s, (p.upper - p.q) / p.dt)
    assert np.isinf(lo_s[[1, 3, 5]]).all() and np.isinf(hi_s[[1, 3, 5]]).all()


# ----------------------------------------------------------------------------- cross-backend
@pytest.fixture(scope="module")
def reference_steps():
    return {name: hqp(REFERENCE, **REGULARISED).compute(p) for name, p in PROBLEMS.items()}


@pytest.mark.parametrize("name", sorted(PROBLEMS))
@pytest.mark.parametrize("backend", BACKENDS)
def test_backends_agree_with_cvxpy_on_task_residuals(backend, name, reference_steps):
    p = PROBLEMS[name]
    ref = reference_steps[name]
    step = hqp(backend, **REGULARISED).compute(p)
    tol = RESIDUAL_TOL[backend]
    np.testing.assert_allclose(p.Jv @ step.qd - p.v, p.Jv @ ref.qd - p.v, rtol=0, atol=tol + 1e-12)
    np.testing.assert_allclose(p.Jw @ step.qd - p.w, p.Jw @ ref.qd - p.w, rtol=0, atol=tol + 1e-12)
    assert np.array_equal(step.held, ref.held)


def test_the_shared_problems_are_what_they_claim(reference_steps):
    r = reference_steps
    for name in ("interior", "redundant_interior"):
        assert not r[name].held.any() and not r[name].info["velocity_active"].any()
    assert np.flatnonzero(r["one_bound"].held).tolist() == [2]
    assert np.flatnonzero(r["several_bounds"].held).tolist() == [2, 4]
    assert r["velocity_bound"].info["velocity_active"].any() and not r["velocity_bound"].held.any()
    p = PROBLEMS["unreachable"]
    assert np.linalg.norm(p.Jv @ r["unreachable"].qd - p.v) > 10.0  # the position task cannot be met


@pytest.mark.parametrize("name", sorted(PROBLEMS))
@pytest.mark.parametrize("backend", BACKENDS)
def test_no_backend_violates_a_bound(backend, name):
    p = PROBLEMS[name]
    h = hqp(backend, **at_default(backend))
    lo, hi = h.bounds(p)
    level1, level2 = h.levels
    qp1 = h.build_level1(p, lo, hi)
    s1 = level1.solve(qp1)
    assert s1.found, s1.status
    assert s1.bound_violation <= level1.tolerance * qp1.bound_scale()
    qp2 = h.build_level2(p, qp1, np.clip(s1.x, qp1.lb, qp1.ub))
    s2 = level2.solve(qp2)
    if s2.found:
        assert s2.bound_violation <= level2.tolerance * qp2.bound_scale()
        assert s2.equality_residual <= level2.tolerance * qp2.equality_scale(s2.x)
    else:
        assert s2.kind is not QPStatus.ERROR, s2.status  # would be a QPError, not a fallback
    step = hqp(backend, **at_default(backend)).compute(p)
    q_next = integrate(p.q, step.qd, p.dt)
    assert np.all(q_next >= p.lower) and np.all(q_next <= p.upper)  # exactly, not within a tolerance
    assert np.all(np.abs(step.qd) <= p.qd_max * (1 + 1e-15))


# ----------------------------------------------------------------------------- CRMRC / DRM
def closed_form(p, rho: float, lam: float, free: np.ndarray | None = None) -> np.ndarray:
    """The exact lexicographic solution when no bound is active (on the ``free`` variables only).

    Level 1: ``y1 = (A^T A + rho I)^-1 A^T v``; level 2 from its KKT system
    ``[B^T B + lam D^2, A^T; A, 0] [y; mu] = [B^T w; A y1]``, ``A = J_v D``, ``B = J_w D``.
    """
    free = np.ones(p.n, bool) if free is None else free
    d = p.qd_max[free]
    A, B, k = p.Jv[:, free] * d, p.Jw[:, free] * d, int(free.sum())
    y1 = np.linalg.solve(A.T @ A + rho * np.eye(k), A.T @ p.v)
    K = np.block([[B.T @ B + lam * np.diag(d * d), A.T], [A, np.zeros((3, 3))]])
    y = np.linalg.solve(K, np.concatenate([B.T @ p.w, A @ y1]))[:k]
    qd = np.zeros(p.n)
    qd[free] = d * y
    return qd


@pytest.mark.parametrize("backend", BACKENDS)
def test_interior_hqp_equals_crmrc_and_drm_for_small_parameters(backend):
    p = PROBLEMS["interior"]
    crmrc = solvers.create({"name": "crmrc", "damping": 0.0}).compute(p).qd
    drm = solvers.create({"name": "drm", "damping": 0.0}).compute(p)
    assert not drm.held.any()
    step = hqp(backend, **SMALL_NO_BOUND).compute(p)
    assert step.status == "ok" and not step.held.any() and not step.info["velocity_active"].any()
    assert np.abs(p.dt * (step.qd - crmrc)).max() <= STATE_TOL
    assert np.abs(p.dt * (step.qd - drm.qd)).max() <= STATE_TOL


@pytest.mark.parametrize("name", ["interior", "redundant_interior"])
@pytest.mark.parametrize("backend", BACKENDS)
def test_interior_hqp_equals_the_exact_regularised_solution(backend, name):
    p = PROBLEMS[name]
    h = hqp(backend, **REGULARISED)
    step = h.compute(p)
    assert not step.held.any() and not step.info["velocity_active"].any()
    exact = closed_form(p, h.regularization, h.damping)
    np.testing.assert_allclose(step.qd, exact, rtol=0, atol=CLOSED_FORM_TOL[backend])


@pytest.mark.parametrize(
    ("name", "rhos", "last"),
    # n = 8: the KKT system of level 2 becomes singular as lambda -> 0 (2-dim null space of J), so the
    # closed form itself is only accurate down to rho ~ 1e-4 there.
    [("interior", (1e-2, 1e-4, 1e-6), 1e-6), ("redundant_interior", (1e-2, 1e-3, 1e-4), 1e-7)],
)
def test_the_exact_solution_tends_to_crmrc_and_drm(name, rhos, last):
    p = PROBLEMS[name]
    crmrc = solvers.create({"name": "crmrc", "damping": 0.0}).compute(p).qd
    drm = solvers.create({"name": "drm", "damping": 0.0}).compute(p).qd
    np.testing.assert_allclose(crmrc, drm, rtol=0, atol=1e-12)
    gaps = [np.abs(closed_form(p, rho, rho * 1e-4) - crmrc).max() for rho in rhos]
    assert gaps[0] > gaps[1] > gaps[2]  # the bias shrinks with the parameters...
    assert gaps[1] <= 2 * rhos[1] / rhos[0] * gaps[0]  # ...linearly...
    assert gaps[2] <= last  # ...to the CRMRC/DRM answer


@pytest.mark.parametrize("name", ["one_bound", "several_bounds"])
@pytest.mark.parametrize("backend", BACKENDS)
def test_hqp_equals_drm_where_drms_dropped_set_is_the_active_set(backend, name):
    p = PROBLEMS[name]
    drm = solvers.create({"name": "drm", "damping": 0.0}).compute(p)
    step = hqp(backend, **SMALL_WITH_BOUNDS).compute(p)
    # The premise: DRM drops exactly the variables at their limits whose step points outward,
    # these are the QP's active position bounds, and no velocity bound is active.
    at_limit = (p.q == p.upper) | (p.q == p.lower)
    assert np.array_equal(drm.held, at_limit) and drm.held.sum() < 6  # eq. (10) is used
    assert np.array_equal(step.held, drm.held) and not step.info["velocity_active"].any()
    assert step.status == "ok"
    assert np.abs(p.dt * (step.qd - drm.qd)).max() <= STATE_TOL
    # At rho = 1e-2, HQP is the exact regularised solution on DRM's free set...
    h = hqp(backend, **REGULARISED)
    exact = closed_form(p, h.regularization, h.damping, ~drm.held)
    np.testing.assert_allclose(h.compute(p).qd, exact, rtol=0, atol=10 * CLOSED_FORM_TOL[backend])
    # ...which tends to DRM's eq. (10) as the parameters vanish.
    assert np.abs(closed_form(p, 1e-9, 1e-13, ~drm.held) - drm.qd).max() <= 1e-6


@pytest.mark.parametrize("backend", BACKENDS)
def test_velocity_limits_scaled_equals_drm_and_hard_differs(backend):
    p = PROBLEMS["velocity_bound"]
    drm = solvers.create({"name": "drm", "damping": 0.0}).compute(p)
    assert drm.scale < 1 and not drm.held.any()
    scaled = hqp(backend, velocity_limits="scaled", **SMALL_NO_BOUND).compute(p)
    assert scaled.scale == pytest.approx(drm.scale, rel=1e-6)
    assert np.abs(p.dt * (scaled.qd - drm.qd)).max() <= STATE_TOL
    # Per-joint bounds instead of uniform scaling: a different step, with some joint at its limit.
    hard = hqp(backend, **SMALL_NO_BOUND).compute(p)
    assert hard.scale == 1.0 and hard.info["velocity_active"].any()
    assert np.isclose(np.abs(hard.qd), p.qd_max).any() and np.abs(hard.qd - drm.qd).max() > 1.0


# ----------------------------------------------------------------------------- diagnostics
def test_step_reports_held_variables_statuses_and_times():
    step = HQP(backend="daqp").compute(PROBLEMS["one_bound"])  # the generic layer (the fused step: test_activeset)
    assert step.status == "ok" and step.scale == 1.0
    assert np.flatnonzero(step.held).tolist() == [2] and step.qd[2] <= 0.0
    info = step.info
    assert info["fallback"] is None and info["level1"] and info["level2"]
    assert info["level1_time_s"] > 0 and info["level2_time_s"] > 0
    assert {"level1_iterations", "level2_iterations", "velocity_active", "nudged"} <= set(info)


def test_reset_builds_new_solver_objects():
    h = HQP()
    before = h.levels
    h.reset(paper())
    assert h.levels[0] is not before[0] and h.levels[1] is not before[1]
    assert h.levels[0] is not h.levels[1]  # one per level, each warm-starts from its own past


@pytest.mark.parametrize("side", ["upper", "lower"])
def test_keep_inside_corrects_rounding_past_a_limit(side):
    rng = np.random.default_rng(5)
    dt = 1e-3
    found = 0
    for _ in range(2000):
        limit = rng.uniform(1.0, 150.0) * (1 if side == "upper" else -1)
        q = np.array([rng.uniform(-abs(limit), abs(limit))])
        qd = (limit - q) / dt  # the exact step bound; q + dt*qd may round past the limit
        lower, upper = (
            (np.array([-np.inf]), np.array([limit])) if side == "upper" else (np.array([limit]), np.array([np.inf]))
        )
        fixed, count = keep_inside(q, qd, dt, lower, upper)
        q_next = integrate(q, fixed, dt)[0]
        assert lower[0] <= q_next <= upper[0]
        move = max(np.spacing(abs(limit)) / dt, np.spacing(abs(qd[0])))
        assert abs(fixed[0] - qd[0]) <= 16 * move  # a few ulps, never the zero fallback here
        outside = not (lower[0] <= integrate(q, qd, dt)[0] <= upper[0])
        found += outside
        assert (count >= 1) if outside else (count == 0 and fixed is qd)
    assert found > 5  # the rounding case occurs (often when q is far from the limit), and is corrected


def test_the_fused_step_corrects_rounding_past_a_limit():
    """The fused kernel's own keep-inside: ``L0`` just above its lower limit (0 mm) and pushed hard through it.

    The level-1 optimum sits on the step bound ``(limit - q) / dt``, and for many
    distances ``q + dt * qd`` rounds past the limit; the kernel must move ``qd``
    inward (``info["nudged"]``) so that the update never leaves the limits.
    """
    from .problems import _twist_problem

    robot = paper()
    rng = np.random.default_rng(11)
    limit, sign = float(robot.lower[0]), -1.0  # (at its upper limit, 150 mm, these updates round inward)
    strategy = solvers.create("hqp")  # the fused active-set step
    nudged = 0
    for _ in range(3000):
        q0 = limit - sign * rng.uniform(1e-6, 0.09)
        p = _twist_problem(robot, [q0, 0.3, 0.8, 0.4, 1.0, -0.8], [sign * 95.0, 0.1, 0.1, 0.15, 0.1, -0.05])
        strategy.reset(robot)
        step = strategy.compute(p)
        assert step.info["fused"] and step.status == "ok"
        q_next = integrate(p.q, step.qd, p.dt)[0]
        assert robot.lower[0] <= q_next <= robot.upper[0], (q0, step.qd[0])
        nudged += step.info["nudged"] > 0
    assert nudged > 5  # the correction really runs (without it, those updates leave the limit)


def test_the_fused_step_falls_back_to_the_clipped_level1_solution_on_badly_scaled_problems():
    """Rows and columns of ``J`` scaled over 16 orders of magnitude make level 2 fail its checks often;
    the fused kernel must then return level 1's solution, clipped, as the generic layer computes it
    (``clip(qd_max * y1, lo, hi)``), and still keep the update inside the limits."""
    from dataclasses import replace

    base = PROBLEMS["several_bounds"]
    fused, generic = hqp("activeset"), hqp("activeset")
    rng = np.random.default_rng(0)
    n, fallbacks = 6, 0
    for _ in range(60):
        J = rng.normal(size=(6, n)) * 10.0 ** rng.uniform(-8, 8, (6, 1)) * 10.0 ** rng.uniform(-6, 6, (1, n))
        v, w = rng.normal(size=3) * 10.0 ** rng.uniform(-3, 3), rng.normal(size=3) * 10.0 ** rng.uniform(-3, 3)
        p = replace(base, jacobian=J, v=v, w=w)
        fused.reset(paper())
        step = fused.compute_fused(p)
        q_next = integrate(p.q, step.qd, p.dt)
        assert np.all((p.lower <= q_next) & (q_next <= p.upper))
        if step.status != "level2_fallback":
            continue
        fallbacks += 1
        generic.reset(paper())  # no warm start from the previous problem
        lo, hi = generic.bounds(p)
        qp1 = generic.build_level1(p, lo, hi)
        y1 = np.clip(generic.levels[0].solve(qp1).x, qp1.lb, qp1.ub)
        expected = np.clip(y1 * p.qd_max, lo, hi)
        # the same level-1 optimum to the rounding these condition numbers (up to 1e16) allow
        np.testing.assert_allclose(step.qd, expected, rtol=0, atol=1e-6 * max(np.abs(expected).max(), 1e-300))
    assert fallbacks >= 10, fallbacks  # the branch really runs


# ----------------------------------------------------------------------------- failure paths
class _FailingLevel2(DAQPBackend):
    """DAQP that reports level 2 (the problem with equalities) as infeasible or as an error."""

    name = "daqp-failing"
    kind = QPStatus.INFEASIBLE

    def _solve(self, problem, setup, settings):
        if problem.m:
            return RawResult(np.full(problem.n, np.nan), self.kind, f"forced {self.kind.value}")
        return super()._solve(problem, setup, settings)


class _Error(_FailingLevel2):
    name = "daqp-error"
    kind = QPStatus.ERROR


class _OneIterationOSQP(OSQPBackend):
    """Real OSQP that is allowed one ADMM iteration: a genuine backend failure status."""

    name = "osqp-1it"
    default_settings = {**OSQPBackend.default_settings, "max_iter": 1}  # noqa: RUF012
    retry_settings = {"max_iter": 1}  # noqa: RUF012


def _register(monkeypatch, cls: type[QPBackend]) -> None:
    monkeypatch.setitem(qpmod.BACKENDS, cls.name, qpmod.BackendInfo(cls.name, lambda: cls, (), "", "test double"))


def test_a_level2_the_backend_gives_up_on_is_solved_from_the_feasible_level1_point(monkeypatch):
    """The backend's failure is reported, and the step is still the level-2 optimum (issue 14)."""
    _register(monkeypatch, _FailingLevel2)
    for p in PROBLEMS.values():
        step = hqp("daqp-failing").compute(p)
        assert step.status == "level2_fallback" and step.info["fallback"] == "forced infeasible"
        assert step.info["level2_rescue"] == "activeset: optimal"
        reference = hqp(qpmod.DEFAULT_BACKEND).compute(p)  # the fused step: both levels solved
        for rows, task in ((slice(0, 3), p.v), (slice(3, 6), p.w)):
            got, best = (np.linalg.norm(p.jacobian[rows] @ x - task) for x in (step.qd, reference.qd))
            assert got <= best + 1e-9 * max(np.linalg.norm(task), 1.0), (rows, got, best)


def test_when_the_rescue_fails_too_the_step_is_the_clipped_level1_solution(monkeypatch):
    _register(monkeypatch, _FailingLevel2)
    z = np.zeros(6)
    failed = aset.BLSResult(z, aset.MAX_ITERATIONS, "iteration limit", 1, z, np.zeros(3), z)
    monkeypatch.setattr(hqp_module, "solve_bls", lambda *a, **k: failed)
    p = PROBLEMS["one_bound"]
    step = hqp("daqp-failing").compute(p)
    assert step.status == "level2_fallback" and step.info["fallback"] == "forced infeasible"
    assert step.info["level2_rescue"] is None
    h = hqp("daqp")
    lo, hi = h.bounds(p)
    qp1 = h.build_level1(p, lo, hi)
    y1 = np.clip(h.levels[0].solve(qp1).x, qp1.lb, qp1.ub)
    np.testing.assert_allclose(step.qd, np.clip(y1 * p.qd_max, lo, hi), rtol=0, atol=1e-12)
    assert np.all(integrate(p.q, step.qd, p.dt) <= p.upper)
    # Whole runs survive a level 2 that always fails: position is still pursued, never a limit passed.
    robot = paper()
    start, goal = TABLE3["#2"]
    res = solve(robot, hqp("daqp-failing"), start, target_of(robot, goal), LoopSettings(max_iterations=300))
    assert res.failure is not Failure.QP_FAILED and res.limit_violations == 0
    assert res.status == "level2_fallback" and res.trace.position_error[-1] < 0.5 * res.trace.position_error[0]


def test_the_fallbacks_on_table3_are_the_level2_optimum():
    # With DAQP, level 2 reports "infeasible" on many #2 steps: level 1 saturated n - 2 bounds, so
    # {J_v qd = J_v qd_1} meets the box in (about) the single point qd_1. There the fallback *is* the
    # level-2 solution; the cvxpy reference (an interior point) confirms it.
    robot = paper()
    start, goal = TABLE3["#2"]
    h = solvers.create({"name": "hqp", "backend": "daqp"})
    seen = []
    inner = h.compute

    def compute(problem):
        step = inner(problem)
        if step.info["fallback"] is not None and len(seen) < 6:
            lo, hi = h.bounds(problem)
            qp1 = h.build_level1(problem, lo, hi)
            y1 = np.clip(qpmod.create_backend("daqp").solve(qp1).x, qp1.lb, qp1.ub)
            seen.append((h.build_level2(problem, qp1, y1), y1))
        return step

    h.compute = compute
    solve(robot, h, start, target_of(robot, goal), LoopSettings(max_iterations=80))
    assert len(seen) >= 3
    ref = qpmod.create_backend(REFERENCE)
    for qp2, y1 in seen:
        sol = ref.solve(qp2)
        assert sol.found, sol.status
        np.testing.assert_allclose(sol.x, y1, rtol=0, atol=1e-8)


def test_a_level2_backend_error_is_a_qp_failure(monkeypatch):
    _register(monkeypatch, _Error)
    robot = paper()
    start, goal = TABLE3["#1"]
    res = solve(robot, hqp("daqp-error"), start, target_of(robot, goal), LoopSettings(max_iterations=50))
    assert res.failure is Failure.QP_FAILED and res.iterations == 0
    assert res.status == "daqp-error: level 2: forced error"


def test_a_real_backend_failure_ends_the_run_as_qp_failed(monkeypatch):
    _register(monkeypatch, _OneIterationOSQP)
    robot = paper()
    start, goal = TABLE3["#1"]
    res = solve(robot, hqp("osqp-1it"), start, target_of(robot, goal), LoopSettings(max_iterations=50))
    assert not res.converged and res.failure is Failure.QP_FAILED and res.iterations == 0
    assert res.status.startswith("osqp-1it: level 1: maximum iterations reached")


# ----------------------------------------------------------------------------- runs
@pytest.mark.parametrize("case", sorted(TABLE3))
def test_table3_converges_with_the_default_backend_inside_the_limits(case):
    robot = paper()
    start, goal = TABLE3[case]
    res = solve(robot, solvers.create("hqp"), start, target_of(robot, goal), LoopSettings(damping=1e-6))
    assert res.converged and res.failure is None and res.iterations < 10_000
    assert res.position_error < 0.01 and res.orientation_error < 0.01
    assert res.limit_violations == 0 and res.max_limit_violation == 0.0 and not res.trace.clamped.any()
    assert np.all(res.trace.q >= robot.lower) and np.all(res.trace.q <= robot.upper)
    assert res.divergence < 1e-3  # no rise of the position error, like DRM


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_the_loop_guard_never_acts_near_limits(name):
    # Starts with two variables exactly on a limit and one within 1e-5 of one, random far targets.
    robot = ROBOTS[name]
    goals = random_configurations(robot, 4, seed=32)
    for i, q1 in enumerate(goals):
        q0 = limit_problem(robot, seed=i, at_limit=2, near_limit=1).q
        res = solve(robot, solvers.create("hqp"), q0, target_of(robot, q1), LoopSettings(max_iterations=150))
        assert res.failure is not Failure.QP_FAILED, res.status
        assert res.limit_violations == 0, (q0, q1)


@pytest.mark.parametrize("backend", [b for b in BACKENDS if b != REFERENCE])
def test_every_backend_stays_inside_on_a_table3_prefix(backend):
    robot = paper()
    start, goal = TABLE3["#2"]
    strategy = hqp(backend, **at_default(backend))
    res = solve(robot, strategy, start, target_of(robot, goal), LoopSettings(max_iterations=120))
    assert res.failure in (None, Failure.MAX_ITERATIONS), res.status
    assert res.limit_violations == 0 and res.trace.position_error[-1] < res.trace.position_error[0]


# ----------------------------------------------------------------------------- CLI and bench
CASE = """\
settings: {max_iterations: 30}
strategies: [drm, hqp]
cases:
  - name: t2
    start: [29.0030, -1.0068, 1.3054, -1.3332, 2.0943, -1.5215]
    target: {configuration: [41.8520, -1.0461, 1.5276, -1.3863, 2.0940, -1.5534]}
"""


def test_run_accepts_a_backend(tmp_path, capsys):
    path = tmp_path / "case.yaml"
    path.write_text(CASE)
    assert main(["run", str(path), "--backend", "proxqp", "--json"]) == 0
    records = json.loads(capsys.readouterr().out)
    by = {r["strategy"]: r for r in records}
    assert by["hqp"]["parameters"]["backend"] == "proxqp" and "backend" not in by["drm"]["parameters"]
    assert main(["run", str(path), "--backend", "nope"]) == 2
    assert "--backend: got 'nope', expected one of 'daqp'" in capsys.readouterr().err
    assert main(["run", str(path), "--strategy", "drm", "--backend", "daqp"]) == 2
    assert "expected a run with a strategy that takes a backend: hqp" in capsys.readouterr().err


def test_osqp_json_output_is_not_corrupted_by_its_prints(tmp_path):
    # OSQP 1.x prints "Polishing not needed" from C; the adapter silences file descriptor 1.
    path = tmp_path / "case.yaml"
    path.write_text(CASE.replace("max_iterations: 30", "max_iterations: 60"))
    cmd = [sys.executable, "-m", "experiments.cli", "run", str(path), "--backend", "osqp", "--json"]
    out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
    assert "Polishing" not in out
    assert {r["strategy"] for r in json.loads(out)} == {"drm", "hqp"}


def test_bench_returns_typed_rows_and_prints_them(capsys):
    rows = bench_hqp(["daqp"], max_iterations=20)
    assert [r.case for r in rows] == ["#1", "#2"] and all(isinstance(r, QPBenchRow) for r in rows)
    assert all(r.backend == "daqp" and r.iterations == 20 and r.median_us > 0 for r in rows)
    assert all(r.level1_median_us > 0 and r.limit_violations == 0 for r in rows)
    args = ["bench", "--section", "backends", "--backend", "daqp", "--max-iterations", "5"]
    assert main([*args, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)["backends"]
    assert [r["case"] for r in out] == ["#1", "#2"] and out[0]["iterations"] == 5
    assert main(args) == 0
    assert "| backend | case |" in capsys.readouterr().out
    assert main(["bench", "--backend", "nope"]) == 2
    assert "--backend: got 'nope'" in capsys.readouterr().err


# ----------------------------------------------------------------------------- exact priority (issue 14)
#: Largest position gap to the bounded least-squares optimum, relative to |v|, with rho = 0 (docs/hqp.md):
#: the active-set solver and cvxpy's reference solve meet 1e-9; the others stop at their tolerances.
EXACT_PRIORITY_GAP = {"activeset": 1e-12, "cvxpy": 1e-9, "daqp": 2e-7, "proxqp": 2e-7, "osqp": 2e-7, "clarabel": 2e-7}


def test_every_semidefinite_backend_has_an_exactness_bound():
    assert set(qpmod.semidefinite_backends()) <= set(EXACT_PRIORITY_GAP)


def _exactness_problems(count: int = 40):
    """Step problems on the paper robot at random configurations, some with straight segments, full-speed twists."""
    robot = ROBOTS["paper"]
    rng = np.random.default_rng(1414)
    qs = random_configurations(robot, count, seed=1415)
    qs[: count // 3, 2] = 0.0
    qs[count // 3 : count // 2, 4] = 0.0
    problems = []
    for q in qs:
        v, w = rng.normal(size=3), rng.normal(size=3)
        problems.append(step_problem(robot, q, 100.0 * v / np.linalg.norm(v), 1.5 * w / np.linalg.norm(w)))
    return robot, problems


def _position_gap(h: HQP, p) -> float:
    """``(|J_v qd - v| - min_box |J_v qd - v|) / |v|``, the optimum from scipy's BVLS on the box of level 1."""
    d = p.qd_max
    lo, hi = h.bounds(p)
    best = lsq_linear(p.Jv * d, p.v, bounds=(lo / d, hi / d), method="bvls", tol=1e-14).x
    optimum = np.linalg.norm(p.Jv @ (best * d) - p.v)
    return float((np.linalg.norm(p.Jv @ h.compute(p).qd - p.v) - optimum) / np.linalg.norm(p.v))


def test_the_default_hqp_meets_the_position_only_optimum_to_1e9():
    """Issue 14 item 3: with no ``regularization`` given, the position level is the bounded least-squares
    optimum to 1e-9 of ``|v|`` (exact priority is the default; with the former default 1e-2 this fails)."""
    robot, problems = _exactness_problems()
    h = HQP()
    h.reset(robot)
    gaps = np.array([_position_gap(h, p) for p in problems])
    assert gaps.max() <= 1e-9, gaps.max()


@pytest.mark.parametrize("backend", qpmod.semidefinite_backends())
def test_the_default_regularization_gives_the_position_only_optimum(backend):
    """At the default rho = 0 the position level is the bounded least-squares optimum, to the backend's tolerance."""
    robot, problems = _exactness_problems()
    h = hqp(backend)
    assert h.regularization == 0.0
    h.reset(robot)
    gaps = np.array([_position_gap(h, p) for p in problems])
    assert gaps.max() <= EXACT_PRIORITY_GAP[backend], (backend, gaps.max())


def test_the_regularised_form_trades_position_for_conditioning():
    """The regularised form (rho = 1e-2) is only approximately strict: the gap the exact form removes is real."""
    robot, problems = _exactness_problems()
    h = hqp(qpmod.DEFAULT_BACKEND, **REGULARISED)
    h.reset(robot)
    gaps = np.array([_position_gap(h, p) for p in problems])
    assert (gaps > 1e-9).sum() >= 5 and gaps.max() < 1e-3


@pytest.mark.parametrize("backend", qpmod.installed_backends())
def test_no_backend_loses_orientation_on_a_level2_it_cannot_solve(backend):
    """Fallback steps are the level-2 optimum: orientation as good as the fused active-set step's."""
    robot, problems = _exactness_problems()
    params = at_default(backend)  # the same level 1 for both
    h, fused = hqp(backend, **params), hqp(qpmod.DEFAULT_BACKEND, **params)
    h.reset(robot)
    fused.reset(robot)
    for p in problems:
        step, best = h.compute(p), fused.compute(p)
        worse = np.linalg.norm(p.Jw @ step.qd - p.w) - np.linalg.norm(p.Jw @ best.qd - p.w)
        assert worse <= 1e-6, (backend, worse, step.info)
        if step.status == "level2_fallback":
            assert step.info["level2_rescue"] == "activeset: optimal"


def test_quadprog_refuses_exact_priority_and_names_the_backends_that_accept_it():
    if "quadprog" not in qpmod.installed_backends():
        pytest.skip("quadprog is not installed (extra 'backends')")
    message = (
        r"regularization: got 0\.0, expected a regularization > 0 with backend 'quadprog': it needs a definite "
        r"Hessian, so pass regularization > 0, e\.g\. regularization=1e-2; regularization 0 \(the default: exact "
        r"priority\) works with: .*activeset"
    )
    with pytest.raises(InvalidInput, match=message):
        HQP(backend="quadprog")  # the default regularization, 0
    with pytest.raises(InvalidInput, match=message):
        HQP(backend="quadprog", regularization=0.0)
    with pytest.raises(InvalidInput, match=r"strategy\.regularization: got 0\.0, expected .* regularization=1e-2"):
        solvers.create({"name": "hqp", "backend": "quadprog"})
    assert HQP(backend="quadprog", **REGULARISED).regularization == 1e-2  # the regularised form is accepted


def test_bench_reports_a_backend_that_refuses_the_default():
    if "quadprog" not in qpmod.installed_backends():
        pytest.skip("quadprog is not installed (extra 'backends')")
    rows = bench_hqp(["quadprog"], max_iterations=5)
    assert [(r.case, r.failure, r.converged, r.iterations) for r in rows] == [
        ("#1", "refused", False, 0),
        ("#2", "refused", False, 0),
    ]
    assert "pass regularization > 0, e.g. regularization=1e-2" in rows[0].status
    rows = bench_hqp(["quadprog"], max_iterations=5, strategy_params=REGULARISED)
    assert all(r.failure != "refused" and r.iterations == 5 for r in rows)
