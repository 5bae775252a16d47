"""CRMRC and DRM: equivalences that theory demands, and DRM's limit handling."""

from __future__ import annotations

import numpy as np
import pytest

import solvers
from ckik_qp import InvalidInput, LoopSettings, Robot, Segment, solve
from ckik_qp.linalg import uniform_scale
from tests.reference.linalg import damped_solve, prioritized_solve

from .problems import ROBOTS, TABLE3, interior_problem, random_configurations, step_problem, target_of


def _no_bound_active(problem, qd) -> bool:
    lo, hi = problem.step_bounds()
    return bool(np.all(qd > lo) and np.all(qd < hi))


@pytest.mark.parametrize("seed", range(8))
@pytest.mark.parametrize("damping", [0.0, 1e-6, 1e-3, 1e-1])
def test_crmrc_equals_drm_where_no_bound_is_active(seed, damping):
    problem = interior_problem(seed)
    a = solvers.create({"name": "crmrc", "damping": damping}).compute(problem)
    b = solvers.create({"name": "drm", "damping": damping}).compute(problem)
    assert _no_bound_active(problem, a.qd)
    assert a.scale == 1.0 and b.scale == 1.0 and not b.held.any()
    np.testing.assert_allclose(a.qd, b.qd, rtol=0, atol=1e-9)


@pytest.mark.parametrize("seed", range(5))
def test_square_nonsingular_damping_to_zero_gives_inverse(seed):
    problem = interior_problem(seed)
    J = problem.jacobian
    assert np.linalg.cond(J) < 1e4
    exact = np.linalg.solve(J, problem.twist)
    for name in ("crmrc", "drm"):
        for damping in (0.0, 1e-12):
            qd = solvers.create({"name": name, "damping": damping}).compute(problem).qd
            np.testing.assert_allclose(qd, exact, rtol=0, atol=1e-9 * max(1.0, np.abs(exact).max()))
    # DRM with eq. (10) in every iteration reaches the same limit.
    qd = solvers.create({"name": "drm", "damping": 0.0, "priority": "always"}).compute(problem).qd
    np.testing.assert_allclose(qd, exact, rtol=0, atol=1e-9 * max(1.0, np.abs(exact).max()))


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("damping", [1e-8, 1e-6, 1e-4])
def test_eq10_all_free_equals_damped_pseudoinverse_when_square(seed, damping):
    # Both tend to J^-1 x; with damping lambda they differ by O(lambda / sigma_min^2) |qd|.
    problem = interior_problem(seed, speed=1.0)
    J = problem.jacobian
    sigma_min = np.linalg.svd(J, compute_uv=False)[-1]
    a = damped_solve(J, problem.twist, damping)
    b = prioritized_solve(J[:3], J[3:], problem.v, problem.w, damping)
    bound = 10 * damping / sigma_min**2 * np.abs(a).max()
    np.testing.assert_allclose(a, b, rtol=0, atol=bound)


def test_uniform_scale_eq12():
    qd_max = np.array([100.0, 1.5, 1.5])
    assert uniform_scale([50.0, 0.5, -0.2], qd_max) == 1.0
    assert uniform_scale([200.0, 0.5, -0.2], qd_max) == 0.5
    assert uniform_scale([10.0, 0.5, -3.0], qd_max) == 0.5
    assert uniform_scale([0.0, 0.0, 0.0], qd_max) == 1.0


def test_drm_drops_variables_that_would_pass_a_limit_and_keeps_inward_ones():
    robot = ROBOTS["paper"]
    q = np.array([75.0, 0.3, robot.upper[2], 0.4, 1.0, -0.8])  # theta1 at its upper limit
    kin_problem = step_problem(robot, q, np.zeros(3), np.zeros(3))
    # Ask for the motion that increasing theta1 would make: DRM must drop theta1.
    push = kin_problem.jacobian[:, 2] * 0.5
    p_out = step_problem(robot, q, push[:3], push[3:])
    s = solvers.create("drm").compute(p_out)
    assert s.held[2] and s.qd[2] == 0.0
    assert np.all(q + 1e-3 * s.qd <= robot.upper) and np.all(q + 1e-3 * s.qd >= robot.lower)
    # The opposite motion points inward: theta1 stays free and moves.
    p_in = step_problem(robot, q, -push[:3], -push[3:])
    s = solvers.create("drm").compute(p_in)
    assert not s.held.any() and s.qd[2] < 0


@pytest.mark.parametrize("case", sorted(TABLE3))
def test_drm_never_leaves_the_limits_on_table3(case):
    robot = ROBOTS["paper"]
    start, goal = TABLE3[case]
    res = solve(robot, solvers.create("drm"), start, target_of(robot, goal), LoopSettings(damping=1e-6))
    assert res.limit_violations == 0 and res.max_limit_violation == 0.0
    assert not res.trace.clamped.any()
    assert np.all(res.trace.q >= robot.lower) and np.all(res.trace.q <= robot.upper)


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_drm_never_leaves_the_limits_near_limits(name):
    # Starts with a bend at its limit and far targets: the guard must never act.
    robot = ROBOTS[name]
    rng = np.random.default_rng(9)
    starts = random_configurations(robot, 12, seed=21)
    goals = random_configurations(robot, 12, seed=22)
    settings = LoopSettings(max_iterations=600)
    for q0, q1 in zip(starts, goals, strict=True):
        i = 2 + 2 * rng.integers(robot.n_segments)
        q0[i] = robot.upper[i] if rng.uniform() < 0.5 else robot.lower[i]
        for priority in ("reduced", "always"):
            res = solve(
                robot, solvers.create({"name": "drm", "priority": priority}), q0, target_of(robot, q1), settings
            )
            assert res.limit_violations == 0, (q0, q1, priority)


def test_crmrc_needs_the_guard_on_table3():
    robot = ROBOTS["paper"]
    start, goal = TABLE3["#2"]
    res = solve(robot, solvers.create("crmrc"), start, target_of(robot, goal), LoopSettings(max_iterations=200))
    assert res.limit_violations > 0  # the clamp is what CRMRC relies on


def test_strategy_parameters_are_validated():
    with pytest.raises(InvalidInput, match=r"strategy: got 'dmr', expected one of 'crmrc', 'drm'"):
        solvers.create("dmr")
    with pytest.raises(InvalidInput, match=r"strategy\.dampnig: got 'dampnig', expected one of"):
        solvers.create({"name": "drm", "dampnig": 1e-3})
    with pytest.raises(InvalidInput, match=r"strategy\.damping: got -1, expected a real number >= 0"):
        solvers.create({"name": "drm", "damping": -1})
    with pytest.raises(InvalidInput, match=r"strategy\.priority: got 'sometimes', expected one of 'reduced'"):
        solvers.create({"name": "drm", "priority": "sometimes"})
    with pytest.raises(InvalidInput, match=r"strategy\.scaling: got 'yes', expected true or false"):
        solvers.create({"name": "crmrc", "scaling": "yes"})


def test_one_segment_robot_has_four_variables():
    r = Robot(segments=(Segment(30.0, (0.0, 1.0)),), gripper=5.0)
    assert r.n == 4 and r.names == ("L0", "phi", "theta1", "delta1")


@pytest.mark.parametrize("damping", [0.0, 1e-6, 1e-2])
def test_kernels_equal_the_numpy_reference_of_eqs_10_to_12(damping):
    # The compiled masked solves against ckik_qp.linalg on the reduced matrices.
    from ckik_qp.compiled.workspace import workspace
    from ckik_qp.linalg.kernels import damped_solve_masked, prioritized_masked, uniform_scale_kernel

    rng = np.random.default_rng(5)
    robot = ROBOTS["three_segment"]
    for q in random_configurations(robot, 25, seed=31):
        problem = step_problem(robot, q, rng.normal(size=3) * 50, rng.normal(size=3))
        J = problem.jacobian
        free = rng.uniform(size=robot.n) < 0.7
        out = np.empty(robot.n)
        ws = workspace(robot.n)
        damped_solve_masked(J, 0, 6, free, problem.twist, damping, out, 0.0, ws)
        ref = np.zeros(robot.n)
        ref[free] = damped_solve(J[:, free], problem.twist, damping)
        # Cholesky (kernel) and LU/SVD (numpy) agree to ~eps * cond(J_F J_F^T + lambda I).
        A = J[:, free] @ J[:, free].T + damping * np.eye(6)
        tol = max(1e-9, 1e-15 * np.linalg.cond(A)) if damping > 0 else 1e-6
        np.testing.assert_allclose(out, ref, rtol=tol, atol=tol * max(1.0, np.abs(ref).max()))
        prioritized_masked(J, free, problem.v, problem.w, damping, out, ws)
        ref[:] = 0.0
        ref[free] = prioritized_solve(J[:3, free], J[3:, free], problem.v, problem.w, damping)
        # Agreement is limited by the conditioning of the second damped solve,
        # (Jw P)(Jw P)^T + lambda I, which is singular but for lambda when fewer than 6 are free.
        Jf = J[:, free]
        Pv = np.eye(Jf.shape[1]) - np.linalg.pinv(Jf[:3]) @ Jf[:3]
        M = Jf[3:] @ Pv
        tol = max(1e-9, 1e-12 * np.linalg.cond(M @ M.T + damping * np.eye(3))) if damping > 0 else 1e-6
        np.testing.assert_allclose(out, ref, rtol=tol, atol=tol * max(1.0, np.abs(ref).max()))
        assert uniform_scale_kernel(out, robot.qd_max) == pytest.approx(float(uniform_scale(out, robot.qd_max)))


def test_theta_reflection_keeps_the_arc_and_never_needs_the_guard():
    from ckik_qp import forward

    robot = ROBOTS["paper"]
    start = np.array([60.0, 0.2, 0.0, 0.4, 1.0, -0.5])  # theta1 exactly at 0
    goal = np.array([60.0, 0.2, 0.6, 0.4 + np.pi, 1.0, -0.5])  # bent "through" 0: needs delta1 + pi
    target = target_of(robot, goal)
    limit = LoopSettings(max_iterations=4000)
    reflect = LoopSettings(max_iterations=4000, theta_boundary="reflect")
    res = solve(robot, solvers.create("drm"), start, target, reflect)
    assert res.converged and res.reflections >= 1 and res.limit_violations == 0
    assert np.all(res.trace.q[:, 2] >= 0.0)  # every stored configuration is in the paper's chart
    # The same arc: the reflection never moves the tip (FK continuous along the trace).
    tips = np.array([forward(robot, q).position for q in res.trace.q])
    assert np.max(np.linalg.norm(np.diff(tips, axis=0), axis=1)) < 0.2  # <= v_lim dt = 0.1 mm, plus rounding
    a = forward(robot, [60.0, 0.2, 0.3, 0.4, 1.0, -0.5])
    b = forward(robot, [60.0, 0.2, 0.3, 0.4 + np.pi, 1.0, -0.5])
    assert not np.allclose(a.position, b.position)  # sanity: delta + pi alone is a different arc...
    c = forward(robot, [60.0, 0.2, -0.3, 0.4 + np.pi, 1.0, -0.5])
    np.testing.assert_allclose(a.position, c.position, atol=1e-12)  # ...but with -theta it is the same
    np.testing.assert_allclose(a.rotation, c.rotation, atol=1e-12)
    baseline = solve(robot, solvers.create("drm"), start, target, limit)
    assert baseline.reflections == 0
