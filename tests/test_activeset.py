"""The project's active-set solver, its backend adapter, and the fused HQP step built on it.

Tolerances. The solver is exact up to rounding: bounds hold exactly, the equality
residual is ~1e-15 relative, and the reduced gradient vanishes on the free
variables to ~cond * eps. Against Clarabel (through cvxpy, tolerances 1e-12) the
objectives agree to :data:`OBJECTIVE_RTOL` (measured worst 5e-13 over the random
problems below). The fused HQP step and the generic layer with the same solver
differ only by the order of floating-point operations and their phase-1 start:
:data:`FUSED_TOL` on ``qd`` (measured worst 5e-14 mm/s on the shared problems, 3e-12 along a
Table III run).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import cvxpy as cp
import numpy as np
import pytest

import solvers
from ckik_qp import InvalidInput, LoopSettings, paper, solve
from ckik_qp.ik.batch import solve_batch
from ckik_qp.ik.compiled_step import STATUS
from ckik_qp.ik.strategy import integrate
from ckik_qp.qp import QPProblem, QPStatus
from ckik_qp.qp import activeset as aset
from ckik_qp.qp import problem as qpmod
from solvers.hqp import HQP, hqp_state_size

from .problems import ROBOTS, TABLE3, limit_problem, qp_problems, random_configurations, target_of

OBJECTIVE_RTOL = 1e-9
FUSED_TOL = 1e-9  # mm/s or rad/s
PROBLEMS = qp_problems()
ROOT = Path(__file__).resolve().parents[1]


def _reference(M, r, rho, lb, ub, A=None, b=None, w=None):
    """Clarabel through cvxpy at tight tolerances: (x, objective)."""
    n = M.shape[1]
    x = cp.Variable(n)
    w = np.ones(n) if w is None else w
    objective = 0.5 * cp.sum_squares(M @ x - r) + 0.5 * rho * cp.sum(cp.multiply(w, cp.square(x)))
    cons = [x >= lb, x <= ub] + ([A @ x == b] if A is not None else [])
    prob = cp.Problem(cp.Minimize(objective), cons)
    prob.solve(solver="CLARABEL", tol_feas=1e-12, tol_gap_abs=1e-12, tol_gap_rel=1e-12)
    assert prob.status == "optimal", prob.status
    return x.value, prob.value


def _objective(M, r, rho, w, x):
    return 0.5 * float(np.sum((M @ x - r) ** 2)) + 0.5 * rho * float(w @ (x * x))


def _check_kkt(res, M, r, rho, lb, ub, A, b, w):
    """Feasibility, stationarity, complementarity and multiplier signs, from the returned certificate."""
    x, z, mu = res.x, res.reduced_gradient, res.mu
    assert np.all(x >= lb) and np.all(x <= ub)  # exactly
    if A is not None:
        scale = max(1.0, np.abs(b).max(), (np.abs(A) @ np.abs(x)).max())
        assert np.abs(A @ x - b).max() <= 1e-12 * scale
    g = M.T @ (M @ x - r) + rho * w * x
    zz = g + (A.T @ mu if A is not None else 0.0)
    gscale = np.abs(M).T @ (np.abs(M) @ np.abs(x) + np.abs(r)) + rho * w * np.abs(x) + 1e-300
    if A is not None:
        gscale = gscale + np.abs(A).T @ np.abs(mu)
    np.testing.assert_allclose(z, zz, rtol=0, atol=1e-12 * gscale.max())  # the certificate is what it says
    ws = res.working_set
    assert set(np.unique(ws)) <= {-1.0, 0.0, 1.0}
    assert np.all(x[ws < 0] == lb[ws < 0]) and np.all(x[ws > 0] == ub[ws > 0])  # working set exactly on its bound
    free = ws == 0
    assert np.all(np.abs(zz[free]) <= 1e-8 * gscale[free])  # stationarity on the free variables
    assert np.all(zz[ws < 0] >= -1e-10 * gscale[ws < 0])  # at a lower bound: z >= 0
    assert np.all(zz[ws > 0] <= 1e-10 * gscale[ws > 0])  # at an upper bound: z <= 0


def _random_problem(rng, equalities: int):
    n = int(rng.integers(2, 13))
    k = int(rng.integers(1, 7))
    M = rng.normal(size=(k, n)) * 10
    r = rng.normal(size=k) * 30
    rho = 10 ** rng.uniform(-4, 0)
    w = rng.uniform(0.5, 2.0, n)
    lb = -rng.uniform(0.1, 1.0, n)
    ub = rng.uniform(0.1, 1.0, n)
    lb[rng.uniform(size=n) < 0.15] = -np.inf
    A = b = None
    if equalities:
        m = min(equalities, n - 1)
        A = rng.normal(size=(m, n))
        b = A @ rng.uniform(np.maximum(lb, -1), np.minimum(ub, 1))
    return M, r, rho, lb, ub, A, b, w


# ----------------------------------------------------------------------------- the solver
@pytest.mark.parametrize("equalities", [0, 1, 3])
def test_random_problems_are_solved_to_optimality_with_kkt(equalities):
    rng = np.random.default_rng(100 + equalities)
    for _ in range(40):
        M, r, rho, lb, ub, A, b, w = _random_problem(rng, equalities)
        res = aset.solve_bls(M, r, rho, lb, ub, A, b, w)
        assert res.solved, res.text
        _check_kkt(res, M, r, rho, lb, ub, A, b, w)
        _, f_ref = _reference(M, r, rho, lb, ub, A, b, w)
        f = _objective(M, r, rho, w, res.x)
        assert f <= f_ref + OBJECTIVE_RTOL * max(1.0, abs(f_ref))
        assert f >= f_ref - OBJECTIVE_RTOL * max(1.0, abs(f_ref))  # ...and Clarabel is no better


def test_all_variables_at_bounds():
    n = 5
    lb, ub = -np.ones(n), np.ones(n)
    c = np.array([3.0, -4.0, 2.0, -9.0, 5.0])  # min |x - c|^2: every variable pushed out of the box
    res = aset.solve_bls(np.eye(n), c, 0.0, lb, ub)
    assert res.solved
    np.testing.assert_array_equal(res.x, np.clip(c, lb, ub))
    np.testing.assert_array_equal(res.working_set, np.sign(c))
    np.testing.assert_allclose(res.reduced_gradient, np.clip(c, lb, ub) - c)
    # Warm-started from the right working set, one subproblem (the multiplier check) suffices.
    warm = aset.solve_bls(np.eye(n), c, 0.0, lb, ub, working_set=np.sign(c))
    assert warm.solved and warm.iterations == 1 and np.array_equal(warm.x, res.x)


def test_rank_deficient_equalities():
    # Row 3 is twice row 1, and rows 1, 2 differ only in x2, which they fix at its upper bound 0.5.
    A = np.array([[1.0, 1.0, 0.0, 0.0], [1.0, 1.0, 1.0, 0.0], [2.0, 2.0, 0.0, 0.0]])
    b = np.array([0.5, 1.0, 1.0])  # consistent: x0 + x1 = 0.5, x2 = 0.5
    M = np.eye(4)
    r = np.array([2.0, -1.0, 3.0, 0.2])
    lb, ub = -np.ones(4), np.array([1.0, 1.0, 0.5, 1.0])
    res = aset.solve_bls(M, r, 1e-3, lb, ub, A, b)
    assert res.solved, res.text
    assert abs(res.x[2] - 0.5) <= 1e-15
    _check_kkt(res, M, r, 1e-3, lb, ub, A, b, np.ones(4))
    x_ref, f_ref = _reference(M, r, 1e-3, lb, ub, A, b)
    np.testing.assert_allclose(res.x, x_ref, rtol=0, atol=1e-7)
    assert _objective(M, r, 1e-3, np.ones(4), res.x) <= f_ref + 1e-10


def test_a_single_feasible_point():
    # {x1 + x2 + x3 = 3} meets [0, 1]^3 only in (1, 1, 1); with a feasible start and with phase 1.
    A, b = np.ones((1, 3)), np.array([3.0])
    M = np.array([[1.0, -2.0, 0.5]])
    for kw in ({"x0": np.ones(3), "feasible_start": True}, {}):
        res = aset.solve_bls(M, np.array([4.0]), 1e-2, np.zeros(3), np.ones(3), A, b, **kw)
        assert res.solved, res.text
        np.testing.assert_array_equal(res.x, np.ones(3))


@pytest.mark.parametrize("seed", range(6))
def test_a_single_feasible_point_with_rank_deficient_free_columns(seed):
    # Level 2 of the HQP in miniature: 3 equalities on 4 variables leave a line through x*, and the
    # bounds of x2 and x3 cut it on both sides of x*: x* is the only feasible point, and with x2, x3
    # fixed, A_F (3 x 2) has rank 2 < 3.
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(3, 4))
    u = np.linalg.svd(A)[2][-1]  # the null direction
    lb, ub = -np.ones(4), np.ones(4)
    x_star = rng.uniform(-0.5, 0.5, 4)
    x_star[2] = ub[2] if u[2] > 0 else lb[2]  # blocks +u
    x_star[3] = lb[3] if u[3] > 0 else ub[3]  # blocks -u
    b = A @ x_star
    M, r = rng.normal(size=(3, 4)), rng.normal(size=3) * 5
    for kw in ({"x0": x_star, "feasible_start": True}, {}):
        res = aset.solve_bls(M, r, 1e-6, lb, ub, A, b, np.full(4, 2.0), **kw)
        assert res.solved, res.text
        np.testing.assert_allclose(res.x, x_star, rtol=0, atol=1e-12)
        if kw:  # from the feasible point itself, the two bounds are met exactly (phase 1 to rounding)
            assert res.x[2] == x_star[2] and res.x[3] == x_star[3]
        _check_kkt(res, M, r, 1e-6, lb, ub, A, b, np.full(4, 2.0))


def test_infeasible_by_rounding_and_really_infeasible():
    A = np.ones((1, 2))
    M, r = np.eye(2), np.array([0.3, -0.2])
    lb, ub = np.zeros(2), np.ones(2)
    # 2 + 4 ulp: the only "feasible" point (1, 1) misses it by rounding only -> solved, within the layer's check.
    b = np.array([2.0 + 4 * np.spacing(2.0)])
    res = aset.solve_bls(M, r, 0.0, lb, ub, A, b)
    assert res.solved and np.array_equal(res.x, [1.0, 1.0])
    sol = qpmod.create_backend("activeset").solve(QPProblem.least_squares(M, r, 0.0, lb, ub, A, b))
    assert sol.found and sol.equality_residual == 4 * np.spacing(2.0)  # the unavoidable miss, nothing more
    # 1e-6 away: infeasible, reported as such.
    res = aset.solve_bls(M, r, 0.0, lb, ub, A, np.array([2.000001]))
    assert res.status == aset.INFEASIBLE and res.text == "infeasible"
    res = aset.solve_bls(M, r, 0.0, np.array([0.0, 2.0]), np.array([1.0, 1.0]))  # empty box
    assert res.status == aset.INFEASIBLE


def _rows_of_very_different_norms(rng: np.random.Generator, near_vertex: bool):
    """Two equalities of norms 787 and 8.6e-5 (those of issue 14's case) with a feasible point in the box."""
    n = 6
    A = rng.standard_normal((2, n))
    A[0] *= 787.0 / np.linalg.norm(A[0])
    A[1] *= 8.6e-5 / np.linalg.norm(A[1])
    if near_vertex:
        x_feasible = np.sign(rng.standard_normal(n)) * rng.uniform(0.95, 1.0, n)
    else:
        x_feasible = rng.uniform(-1.0, 1.0, n)
    M, r = rng.standard_normal((3, n)), 10.0 * rng.standard_normal(3)
    return M, r, -np.ones(n), np.ones(n), A, A @ x_feasible, x_feasible


@pytest.mark.parametrize("near_vertex", [False, True])
def test_phase1_judges_each_equality_on_its_own_scale(near_vertex):
    """On the plain ||A x - b||^2 phase 1 stopped short of the small row: 51 of 2000 starts reported infeasible."""
    rng = np.random.default_rng(14)
    for _ in range(40):
        M, r, lb, ub, A, b, x_feasible = _rows_of_very_different_norms(rng, near_vertex)
        reference = aset.solve_bls(M, r, 1e-6, lb, ub, A, b, x0=x_feasible, feasible_start=True)
        assert reference.solved
        for _ in range(10):
            res = aset.solve_bls(M, r, 1e-6, lb, ub, A, b, x0=rng.uniform(-3.0, 3.0, 6))
            assert res.solved, res.text
            assert np.all(np.abs(A @ res.x - b) <= 1e-9 * np.linalg.norm(A, axis=1))
            assert 0.5 * np.sum((M @ res.x - r) ** 2) <= 0.5 * np.sum((M @ reference.x - r) ** 2) + 1e-8
    # The small row alone pushed 1e-6 (in distance) beyond the box: still infeasible.
    M, r, lb, ub, A, b, _ = _rows_of_very_different_norms(rng, True)
    far = np.sign(A[1]) * 1.0
    b = np.array([A[0] @ np.zeros(6), A[1] @ far + 1e-6 * np.linalg.norm(A[1])])
    assert aset.solve_bls(M, r, 1e-6, lb, ub, A, b).status == aset.INFEASIBLE


def test_warm_start_gives_the_cold_solution():
    rng = np.random.default_rng(7)
    M, r, rho, lb, ub, A, b, w = _random_problem(rng, 2)
    state = None
    x_prev = None
    warm_its = cold_its = 0
    for _ in range(30):  # a slowly changing sequence, as in the IK loop
        M = M + 0.05 * rng.normal(size=M.shape)
        r = r + 0.5 * rng.normal(size=r.shape)
        cold = aset.solve_bls(M, r, rho, lb, ub, A, b, w)
        warm = aset.solve_bls(M, r, rho, lb, ub, A, b, w, x0=x_prev, working_set=state)
        assert cold.solved and warm.solved
        np.testing.assert_allclose(warm.x, cold.x, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(warm.working_set, cold.working_set)
        state, x_prev = warm.working_set, warm.x
        warm_its += warm.iterations
        cold_its += cold.iterations
    assert warm_its < cold_its


def test_iteration_cap_and_input_errors():
    c = np.array([3.0, -4.0, 2.0, -9.0, 5.0])
    res = aset.solve_bls(np.eye(5), c, 0.0, -np.ones(5), np.ones(5), max_iterations=2)
    assert res.status == aset.MAX_ITERATIONS and res.text == "iteration limit" and res.iterations == 2
    with pytest.raises(InvalidInput, match=r"r: got \(2,\), expected an array of shape \(3,\)"):
        aset.solve_bls(np.eye(3), np.zeros(2), 0.0, -np.ones(3), np.ones(3))
    with pytest.raises(InvalidInput, match=r"rho: got -1.0, expected a real number >= 0"):
        aset.solve_bls(np.eye(3), np.zeros(3), -1.0, -np.ones(3), np.ones(3))
    with pytest.raises(InvalidInput, match=r"M: got \(3,\), expected a 2-d array"):
        aset.solve_bls(np.zeros(3), np.zeros(3), 0.0, -np.ones(3), np.ones(3))


# ----------------------------------------------------------------------------- the backend adapter
def test_backend_is_registered_with_its_tolerance_and_maps_statuses():
    assert "activeset" in qpmod.installed_backends()
    be = qpmod.create_backend("activeset")
    assert be.tolerance == 1e-9 and be.reuses_solver
    p = QPProblem.least_squares(np.eye(5), np.array([3.0, -4.0, 2.0, -9.0, 5.0]), 0.0, -np.ones(5), np.ones(5))
    sol = qpmod.create_backend("activeset", max_iterations=2).solve(p)
    assert not sol.found and sol.kind is QPStatus.MAX_ITERATIONS and sol.status == "iteration limit"
    sol = be.solve(p)
    assert sol.found and sol.bound_violation == 0.0 and sol.iterations >= 1
    again = be.solve(p)  # warm: the working set of the previous solve is the optimal one
    assert again.found and again.iterations == 1 and np.array_equal(again.x, sol.x)


# ----------------------------------------------------------------------------- the fused HQP step
@pytest.mark.parametrize("name", sorted(PROBLEMS))
@pytest.mark.parametrize("mode", ["hard", "scaled"])
def test_fused_step_equals_the_generic_layer_with_the_same_solver(name, mode):
    p = PROBLEMS[name]
    fused = HQP(backend="activeset", velocity_limits=mode).compute(p)
    generic = HQP(backend="activeset", velocity_limits=mode).compute_generic(p)
    assert fused.info["fused"] and "fused" not in generic.info
    np.testing.assert_allclose(fused.qd, generic.qd, rtol=0, atol=FUSED_TOL)
    assert np.array_equal(fused.held, generic.held) and fused.scale == pytest.approx(generic.scale, rel=1e-12)
    assert np.array_equal(fused.info["velocity_active"], generic.info["velocity_active"])
    assert fused.status == generic.status == "ok"
    assert fused.info["level1"] == generic.info["level1"] == "optimal" and fused.info["fallback"] is None
    q_next = integrate(p.q, fused.qd, p.dt)
    assert np.all(q_next >= p.lower) and np.all(q_next <= p.upper)


def test_fused_step_matches_the_other_backends_on_task_residuals():
    # daqp at the default (exact priority, a semi-definite level 1 that DAQP meets to its tolerance: measured
    # 1.2e-8 on one_bound); quadprog needs a definite Hessian: the regularised form for both.
    for backend, params, tol in (("daqp", {}, 1e-7), ("quadprog", {"regularization": 1e-2}, 1e-8)):
        for name, p in PROBLEMS.items():
            fused = HQP(backend="activeset", **params).compute(p)
            other = HQP(backend=backend, **params).compute(p)
            np.testing.assert_allclose(p.jacobian @ fused.qd, p.jacobian @ other.qd, rtol=0, atol=tol, err_msg=name)


def test_fused_and_generic_agree_along_a_run_with_warm_starts():
    # Feed both the problems of a real run (near limits): warm-started working sets included.
    robot = paper()
    start, goal = TABLE3["#2"]
    fused, generic = HQP(backend="activeset"), HQP(backend="activeset")
    worst = 0.0
    inner = fused.compute

    def compute(problem):
        a = inner(problem)
        b = generic.compute_generic(problem)
        nonlocal worst
        worst = max(worst, float(np.abs(a.qd - b.qd).max()))
        assert a.status == b.status and np.array_equal(a.held, b.held)
        return a

    fused.compute = compute
    res = solve(robot, fused, start, target_of(robot, goal), LoopSettings(max_iterations=150))
    assert res.iterations == 150 and worst <= FUSED_TOL


def test_fused_step_info_reset_and_compiled_step():
    h = HQP(backend="activeset")
    step = h.compute(PROBLEMS["one_bound"])
    assert set(step.info) == {
        "level1", "level2", "fallback", "level2_rescue", "level1_iterations", "level2_iterations", "velocity_active",
        "nudged", "fused",
    }  # fmt: skip
    assert step.info["level2"] == "optimal" and np.flatnonzero(step.held).tolist() == [2]
    assert h._state is not None and h._state[hqp_state_size(6) - 6 :].any()  # level-2 working set kept
    h.reset(paper())
    assert h._state is None
    assert h.compiled_step().params == (h.regularization, h.damping, 1.0)
    assert HQP(backend="activeset", velocity_limits="scaled").compiled_step().params[2] == 0.0
    assert HQP(backend="daqp").compiled_step() is None


def test_compiled_step_reports_a_failure_through_its_state():
    p = PROBLEMS["interior"]
    n = p.n
    kernel = HQP(backend="activeset").compiled_step().kernel
    state = np.zeros(kernel.state_entries(n))
    out, held = np.empty(n), np.empty(n, bool)
    params = np.array([1e-2, 1e-6, 1.0])
    args = (*p.kernel_inputs(), params, state)
    kernel.function(*args, np.empty(kernel.workspace_entries(n)), out, held)
    assert state[STATUS] == 0 and kernel.status_text(state) == "ok"
    kernel.function(*args, np.empty(10), out, held)  # a workspace far too small
    assert state[STATUS] < 0
    assert kernel.status_text(state) == "activeset: level 1: workspace too small"
    assert np.isnan(out).all()


# ----------------------------------------------------------------------------- runs
@pytest.mark.parametrize("case", sorted(TABLE3))
def test_table3_converges_and_the_guard_never_acts(case):
    robot = paper()
    start, goal = TABLE3[case]
    h = solvers.create({"name": "hqp", "backend": "activeset"})
    fallbacks = 0
    inner = h.compute

    def compute(problem):
        nonlocal fallbacks
        step = inner(problem)
        fallbacks += step.info["fallback"] is not None
        return step

    h.compute = compute
    res = solve(robot, h, start, target_of(robot, goal), LoopSettings(damping=1e-6))
    assert res.converged and res.iterations < 10_000 and res.divergence < 1e-3
    assert res.limit_violations == 0 and not res.trace.clamped.any()
    assert fallbacks == 0  # the degenerate level 2 (a single feasible point) is solved, not fallen back from
    daqp = solve(robot, solvers.create({"name": "hqp", "backend": "daqp"}), start, target_of(robot, goal))
    assert res.iterations == daqp.iterations  # same steps to ~1e-12: the same run


def test_fallback_steps_of_daqp_are_solved_and_equal_the_reference():
    # Where DAQP reports level 2 infeasible (a single feasible point), activeset solves it; both give y1.
    robot = paper()
    start, goal = TABLE3["#2"]
    d = solvers.create({"name": "hqp", "backend": "daqp"})
    seen = []
    inner = d.compute

    def compute(problem):
        step = inner(problem)
        if step.info["fallback"] is not None and len(seen) < 5:
            seen.append((problem, step))
        return step

    d.compute = compute
    solve(robot, d, start, target_of(robot, goal), LoopSettings(max_iterations=80))
    assert len(seen) >= 3
    for problem, step in seen:
        fused = HQP(backend="activeset").compute(problem)
        assert fused.status == "ok"
        np.testing.assert_allclose(fused.qd, step.qd, rtol=0, atol=1e-8)


def _pairs(robot, count, seed):
    starts = random_configurations(robot, count, seed=seed)
    goals = random_configurations(robot, count, seed=seed + 1)
    for i in range(count // 2):  # half of the starts near limits
        starts[i] = limit_problem(robot, seed=seed + i, at_limit=2, near_limit=1).q
    return starts, [target_of(robot, g) for g in goals]


@pytest.mark.parametrize("robot_name", ["paper", "three_segment"])
@pytest.mark.parametrize("mode", ["hard", "scaled"])
def test_batch_equals_the_single_trial_loop_bit_for_bit(robot_name, mode):
    robot = ROBOTS[robot_name]
    starts, targets = _pairs(robot, 8, seed=11)
    settings = LoopSettings(max_iterations=300)
    make = lambda: solvers.create({"name": "hqp", "backend": "activeset", "velocity_limits": mode})  # noqa: E731
    batch = solve_batch(robot, make, starts, targets, settings)
    assert batch.compiled
    for i in range(len(starts)):
        single = solve(robot, make(), starts[i], targets[i], settings, record_trace=False)
        assert batch.converged[i] == single.converged and batch.iterations[i] == single.iterations
        assert batch.failure[i] == single.failure and batch.status[i] == single.status
        np.testing.assert_array_equal(batch.configuration[i], single.configuration)
        assert batch.position_error[i] == single.position_error and batch.divergence[i] == single.divergence
        assert batch.limit_violations[i] == single.limit_violations == 0


# ----------------------------------------------------------------------------- without numba
_NO_NUMBA_SCRIPT = textwrap.dedent(
    """
    import json, sys
    import numpy as np
    sys.path.insert(0, {root!r})
    import solvers
    from ckik_qp import LoopSettings, paper, solve
    from ckik_qp.qp import activeset as aset
    from ckik_qp.compiled import HAVE_NUMBA
    from tests.problems import TABLE3, qp_problems, target_of

    out = {{"numba": HAVE_NUMBA, "steps": {{}}}}
    for name, p in sorted(qp_problems().items()):
        step = solvers.create({{"name": "hqp", "backend": "activeset"}}).compute(p)
        out["steps"][name] = [float(x).hex() for x in step.qd]
    robot = paper()
    start, goal = TABLE3["#2"]
    res = solve(robot, solvers.create({{"name": "hqp", "backend": "activeset"}}), start, target_of(robot, goal),
                LoopSettings(max_iterations={iterations}), record_trace=False)
    out["run"] = [float(x).hex() for x in res.configuration]
    rng = np.random.default_rng(3)
    M, r = rng.normal(size=(3, 7)), rng.normal(size=3) * 10
    A = rng.normal(size=(2, 7))
    b = A @ rng.uniform(-0.5, 0.5, 7)
    sol = aset.solve_bls(M, r, 1e-3, -np.ones(7), np.ones(7), A, b)
    out["bls"] = [float(x).hex() for x in sol.x]
    if {failure}:  # a level-1 failure (iteration cap 0) in the plain-Python kernels: loop and batch agree
        import solvers.hqp as hs
        from ckik_qp import QPError
        from ckik_qp.ik.batch import solve_batch
        hs.default_max_iterations = lambda n, m: 0
        make = lambda: solvers.create({{"name": "hqp", "backend": "activeset"}})
        single = solve(robot, make(), start, target_of(robot, goal), LoopSettings(max_iterations=5), compiled=False)
        batch = solve_batch(robot, make, np.array([start]), [target_of(robot, goal)], LoopSettings(max_iterations=5))
        try:
            make().compute(qp_problems()["interior"])
            problem = None
        except QPError as e:
            problem = type(e.problem).__name__
        out["failure"] = [single.failure.value, single.status, single.iterations, batch.failure[0].value,
                          batch.status[0], int(batch.iterations[0]), problem]
    print(json.dumps(out))
    """
)


def _run_script(no_numba: bool, iterations: int, failure: bool) -> dict:
    env = dict(os.environ)
    env.pop("CKIK_NO_NUMBA", None)
    if no_numba:
        env["CKIK_NO_NUMBA"] = "1"
    code = _NO_NUMBA_SCRIPT.format(root=str(ROOT), iterations=iterations, failure=failure)
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env)
    return json.loads(done.stdout)


def test_without_numba_the_same_numbers():
    plain = _run_script(no_numba=True, iterations=15, failure=True)
    assert plain["numba"] is False
    compiled = _run_script(no_numba=False, iterations=15, failure=False)
    assert compiled["numba"] is True
    assert plain["steps"] == compiled["steps"] and plain["run"] == compiled["run"] and plain["bls"] == compiled["bls"]
    status = "activeset: level 1: iteration limit"
    assert plain["failure"] == ["qp_failed", status, 0, "qp_failed", status, 0, "QPProblem"]
