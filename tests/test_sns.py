"""SNS (saturation in the null space): equivalences that theory demands and its box guarantee."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import solvers
from ckik_qp import InvalidInput, LoopSettings, StepProblem, solve
from ckik_qp.compiled.workspace import workspace
from ckik_qp.ik.strategy import Step, integrate
from solvers._sns_kernels import complement_inplace, safe_bounds, small_svd, sns_workspace_size
from solvers.sns import SNS
from tests.reference.linalg import damped_pinv, damped_solve
from tests.reference.sns import reference_step, safe_step_bounds, scale_interval, task_scaling_factor

from .problems import (
    ROBOTS,
    TABLE3,
    interior_problem,
    limit_problem,
    near_limit_pairs,
    random_configurations,
    step_problem,
    target_of,
)

MODES = ("per_task", "inherited")


def _sns(damping: float, saturation: str = "per_task"):
    return solvers.create({"name": "sns", "damping": damping, "saturation": saturation})


def _exact_projector_recursion(problem: StepProblem, damping: float) -> np.ndarray:
    """Position then orientation with damped task inverses and the exact projector.

    .. math:: \\dot q = J_v^\\dagger v + (J_w P)^\\dagger (w - J_w J_v^\\dagger v), \\quad P = I - J_v^+ J_v
    """
    Jv, Jw = problem.Jv, problem.Jw
    q1 = damped_pinv(Jv, damping) @ problem.v
    P = np.eye(problem.n) - np.linalg.pinv(Jv) @ Jv
    return q1 + damped_pinv(Jw @ P, damping) @ (problem.w - Jw @ q1)


# ------------------------------------------------------------- equivalences, no bound active


@pytest.mark.parametrize("seed", range(8))
@pytest.mark.parametrize("mode", MODES)
def test_equals_drm_eq10_with_no_bound_active_at_damping_zero(seed, mode):
    # Undamped, the SNS recursion is eq. (10) term by term.
    problem = interior_problem(seed)
    a = _sns(0.0, mode).compute(problem)
    b = solvers.create({"name": "drm", "damping": 0.0, "priority": "always"}).compute(problem)
    assert a.info["sns"].scales == (1.0, 1.0) and not a.held.any()
    assert b.scale == 1.0 and not b.held.any()
    np.testing.assert_allclose(a.qd, b.qd, rtol=0, atol=1e-10 * np.abs(b.qd).max())


@pytest.mark.parametrize("seed", range(8))
@pytest.mark.parametrize("damping", [1e-8, 1e-6, 1e-4, 1e-2])
def test_equals_the_exact_projector_recursion_at_any_damping(seed, damping):
    # What SNS computes when nothing saturates: damped task inverses, exact null-space projector.
    problem = interior_problem(seed)
    qd = _sns(damping).compute(problem).qd
    ref = _exact_projector_recursion(problem, damping)
    np.testing.assert_allclose(qd, ref, rtol=0, atol=1e-10 * np.abs(ref).max())


@pytest.mark.parametrize("seed", range(8))
def test_differs_from_damped_eq10_by_order_lambda(seed):
    # Eq. (10) damps the projector too (P = I - Jv^dagger Jv); SNS keeps it exact so that
    # orientation never disturbs position. The two agree only as damping -> 0, linearly.
    problem = interior_problem(seed)
    sigma_v = np.linalg.svd(problem.Jv, compute_uv=False)[-1]
    gaps = []
    dampings = (1e-8, 1e-7, 1e-6, 1e-5)
    for damping in dampings:
        a = _sns(damping).compute(problem).qd
        b = solvers.create({"name": "drm", "damping": damping, "priority": "always"}).compute(problem).qd
        gap = float(np.abs(a - b).max())
        gaps.append(gap)
        # |P_lambda - P_0| = lambda / (sigma^2 + lambda) <= lambda / sigma_min(Jv)^2.
        assert gap <= 1e3 * damping / sigma_v**2 * np.abs(b).max()
    ratios = np.array(gaps[1:]) / np.array(gaps[:-1])
    np.testing.assert_allclose(ratios, 10.0, rtol=0.05)  # first order in lambda
    assert gaps[-1] > 1e4 * 1e-16 * np.abs(b).max()  # far above rounding: not an identity


@pytest.mark.parametrize("seed", range(4))
def test_orientation_never_disturbs_position_even_with_large_damping(seed):
    problem = interior_problem(seed)
    damping = 1e-2
    qd = _sns(damping).compute(problem).qd
    position_only = damped_solve(problem.Jv, problem.v, damping)
    np.testing.assert_allclose(problem.Jv @ qd, problem.Jv @ position_only, rtol=0, atol=1e-12)
    eq10 = solvers.create({"name": "drm", "damping": damping, "priority": "always"}).compute(problem).qd
    assert np.abs(problem.Jv @ eq10 - problem.Jv @ position_only).max() > 1e-9  # eq. (10) damped does


@pytest.mark.parametrize("seed", range(5))
def test_square_nonsingular_damping_to_zero_gives_inverse(seed):
    problem = interior_problem(seed)
    J = problem.jacobian
    assert np.linalg.cond(J) < 1e4
    exact = np.linalg.solve(J, problem.twist)
    for mode in MODES:
        for damping in (0.0, 1e-12):
            qd = _sns(damping, mode).compute(problem).qd
            np.testing.assert_allclose(qd, exact, rtol=0, atol=1e-9 * max(1.0, np.abs(exact).max()))


def test_inherited_saturation_equals_drm_eq10_when_a_variable_at_its_limit_is_pushed_out():
    # theta1 exactly at its upper limit, the task asks for the motion of increasing theta1:
    # DRM drops theta1 and applies eq. (10) to the others; SNS saturates it at qd = 0 (its
    # box is [.., 0]) and, keeping it there in the orientation pass, solves the same
    # two-level problem on the others. Undamped, the two coincide.
    robot = ROBOTS["paper"]
    q = np.array([75.0, 0.3, robot.upper[2], 0.4, 1.0, -0.8])
    J = step_problem(robot, q, np.zeros(3), np.zeros(3)).jacobian
    push = J[:, 2] * 0.01
    problem = step_problem(robot, q, push[:3], push[3:])
    drm = solvers.create({"name": "drm", "damping": 0.0, "priority": "always"}).compute(problem)
    assert drm.held[2] and drm.held.sum() == 1 and drm.scale == 1.0
    sns = _sns(0.0, "inherited").compute(problem)
    assert sns.held[2] and sns.held.sum() == 1 and sns.qd[2] == 0.0
    assert sns.info["sns"].scales == (1.0, 1.0)
    np.testing.assert_allclose(sns.qd, drm.qd, rtol=0, atol=1e-10 * np.abs(drm.qd).max())


# ------------------------------------------------------------------ the box guarantee


def _box_problems():
    for name, robot in ROBOTS.items():
        for seed in range(12):
            for at_limit in (0, 1, 3):
                yield name, limit_problem(robot, seed, at_limit=at_limit)


@pytest.mark.parametrize("damping", [0.0, 1e-6, 1e-2])
@pytest.mark.parametrize("mode", MODES)
def test_never_leaves_the_box_and_scales_within_0_1(damping, mode):
    scaled = 0
    for name, problem in _box_problems():
        step = _sns(damping, mode).compute(problem)
        lo, hi = problem.step_bounds()
        assert np.all(step.qd >= lo) and np.all(step.qd <= hi), name
        q_next = integrate(problem.q, step.qd, problem.dt)
        assert np.all(q_next >= problem.lower) and np.all(q_next <= problem.upper), name
        info = step.info["sns"]
        s_v, s_w = info.scales
        assert 0.0 <= s_v <= 1.0 and 0.0 <= s_w <= 1.0 and step.scale == s_v
        assert info.clipped <= 1e-11 * problem.qd_max.max()  # the final clip only removes rounding
        on_bound = (step.qd == lo) | (step.qd == hi)
        assert not (step.held & ~on_bound).any()
        scaled += s_v < 1.0
        # With the joints not at a limit spanning the position task (well conditioned), a
        # positive fraction of it is always feasible: saturating the blocked joints at 0
        # leaves 0 strictly inside every remaining joint's box.
        at_limit = (problem.q == problem.lower) | (problem.q == problem.upper)
        Jf = problem.Jv[:, ~at_limit]
        if Jf.shape[1] >= 3 and np.linalg.svd(Jf, compute_uv=False)[2] > 1e-3 * np.linalg.norm(problem.Jv):
            assert s_v > 0.0, name
    assert scaled > 20  # the problems do exercise infeasible position tasks


@pytest.mark.parametrize("mode", MODES)
def test_scaled_position_task_keeps_its_direction(mode):
    # Task scaling, undamped: J_v qd = s_v v exactly (the orientation pass works in the null space).
    checked = 0
    for _, problem in _box_problems():
        Jv = problem.Jv
        if np.linalg.svd(Jv, compute_uv=False)[2] < 1e-3 * np.linalg.norm(Jv):
            continue  # a singular position task (e.g. straight segments) is solved in least squares
        step = _sns(0.0, mode).compute(problem)
        s_v = step.info["sns"].scales.position
        np.testing.assert_allclose(Jv @ step.qd, s_v * problem.v, rtol=0, atol=1e-8 * np.linalg.norm(problem.v))
        checked += 1
    assert checked > 60


def test_position_scale_is_at_least_the_uniform_box_scale():
    # SNS's first candidate is the unsaturated solution scaled into the box; it only improves on it.
    checked = 0
    for _, problem in _box_problems():
        if np.linalg.svd(problem.Jv, compute_uv=False)[2] < 1e-3 * np.linalg.norm(problem.Jv):
            continue  # ill-conditioned: SNS's SVD and damped_solve's LU round apart by more than 1e-9
        lo, hi = safe_step_bounds(problem)
        a = damped_solve(problem.Jv, problem.v, 1e-6)
        smin, smax = scale_interval(a, np.zeros_like(a), lo, hi)
        uniform = task_scaling_factor(smin, smax)
        assert uniform is not None
        assert _sns(1e-6).compute(problem).info["sns"].scales.position >= uniform * (1 - 1e-9)
        checked += 1
    assert checked > 60


def test_safe_bounds_keep_the_update_inside_even_where_rounding_would_not():
    robot = ROBOTS["paper"]
    q = random_configurations(robot, 1, seed=4)[0]
    q[0] = np.nextafter(robot.upper[0], 0.0)  # one ulp below 150 mm
    q[2] = robot.upper[2] - 3e-17 * 7  # a hair below the bend limit
    q[4] = 1e-300  # a hair above 0
    problem = step_problem(robot, q, np.zeros(3), np.zeros(3))
    lo, hi = safe_step_bounds(problem)
    assert np.all(integrate(q, hi, problem.dt) <= robot.upper)
    assert np.all(integrate(q, lo, problem.dt) >= robot.lower)
    assert np.all(lo <= 0.0) and np.all(hi >= 0.0)
    raw_lo, raw_hi = problem.step_bounds()
    assert np.all(hi <= raw_hi) and np.all(lo >= raw_lo)
    np.testing.assert_allclose(hi, raw_hi, rtol=0, atol=1e-9)


def test_task_scaling_factor_cases():
    lo, hi = np.array([-1.0, -1.0]), np.array([1.0, 1.0])
    smin, smax = scale_interval(np.array([2.0, 0.5]), np.zeros(2), lo, hi)
    assert task_scaling_factor(smin, smax) == 0.5
    smin, smax = scale_interval(np.array([0.0, -4.0]), np.array([0.5, 0.0]), lo, hi)
    assert task_scaling_factor(smin, smax) == 0.25  # a = 0 inside the box: no restriction
    smin, smax = scale_interval(np.array([0.0, 1.0]), np.array([2.0, 0.0]), lo, hi)
    assert task_scaling_factor(smin, smax) is None  # a = 0 outside the box: infeasible for every s
    smin, smax = scale_interval(np.array([1.0]), np.array([-3.0]), lo[:1], hi[:1])
    assert task_scaling_factor(smin, smax) is None  # feasible only for s in [2, 4], beyond 1


# --------------------------------------------------------------- real runs: the guard never acts


@pytest.mark.parametrize("case", sorted(TABLE3))
@pytest.mark.parametrize("mode", MODES)
def test_never_needs_the_guard_on_table3(case, mode):
    robot = ROBOTS["paper"]
    start, goal = TABLE3[case]
    res = solve(robot, _sns(1e-6, mode), start, target_of(robot, goal), LoopSettings(damping=1e-6))
    assert res.limit_violations == 0 and res.max_limit_violation == 0.0
    assert not res.trace.clamped.any()
    assert res.failure is None or res.failure.value in ("max_iterations", "stalled")


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_never_needs_the_guard_near_limits(name):
    robot = ROBOTS[name]
    rng = np.random.default_rng(9)
    starts = random_configurations(robot, 3, seed=21)
    goals = random_configurations(robot, 3, seed=22)
    settings = LoopSettings(max_iterations=300)
    for q0, q1 in zip(starts, goals, strict=True):
        i = 2 + 2 * rng.integers(robot.n_segments)
        q0[i] = robot.upper[i] if rng.uniform() < 0.5 else robot.lower[i]
        for mode in MODES:
            res = solve(robot, _sns(1e-6, mode), q0, target_of(robot, q1), settings)
            assert res.limit_violations == 0, (q0, q1, mode)


# ------------------------------------------------------------------------------ validation


def test_parameters_are_validated():
    with pytest.raises(InvalidInput, match=r"strategy\.saturation: got 'always', expected one of 'per_task', 'inh"):
        solvers.create({"name": "sns", "saturation": "always"})
    with pytest.raises(InvalidInput, match=r"strategy\.damping: got -0\.1, expected a real number >= 0"):
        solvers.create({"name": "sns", "damping": -0.1})
    with pytest.raises(InvalidInput, match=r"strategy\.scaling: got 'scaling', expected one of 'damping', 'sat"):
        solvers.create({"name": "sns", "scaling": True})


def test_a_configuration_outside_the_limits_is_refused():
    robot = ROBOTS["paper"]
    q = np.array([75.0, 0.3, 0.7, 0.4, 1.0, -0.8])
    q[2] = robot.upper[2] + 1e-3
    problem = step_problem(robot, q, np.ones(3), np.zeros(3))
    with pytest.raises(InvalidInput, match=r"problem\.q\[2\]: got 1\.57179.*, expected a value within the limits"):
        _sns(1e-6).compute(problem)


# ------------------------------------------------ the compiled kernel against the numpy reference


def _generic_problem(robot, seed: int, at_limit: int):
    """``limit_problem`` without the structural degeneracies of a straight segment.

    Bounded variables at (or within 1e-5 of) a limit, the loop's largest twist, but every
    bend at its *upper* limit when chosen (``theta = 0``, the lower limit, makes the
    Jacobian exactly rank deficient, where SNS's decisions can hinge on rounding noise).
    """
    rng = np.random.default_rng(seed)
    q = random_configurations(robot, 1, seed + 1000)[0]
    bounded = np.flatnonzero(robot.bounded)
    for k, i in enumerate(rng.permutation(bounded)[: at_limit + 1]):
        upper = i >= 2 or rng.uniform() < 0.5
        q[i] = robot.upper[i] if upper else robot.lower[i]
        if k == at_limit:  # one more variable near a limit
            q[i] += -1e-5 if upper else 1e-5
    v, w = rng.normal(size=3), rng.normal(size=3)
    return step_problem(robot, q, 100.0 * v / np.linalg.norm(v), 1.5 * w / np.linalg.norm(w))


def _gap(a, b) -> float:
    """Relative difference of two steps: velocity (to max|qd|) and position scale."""
    rel = float(np.abs(a.qd - b.qd).max() / max(float(np.abs(b.qd).max()), 1e-300))
    return max(rel, abs(a.scale - b.scale))


def _ulp_perturbed(problem: StepProblem, t: int) -> StepProblem:
    """The problem with about half the Jacobian entries moved by one ulp (seed ``t``)."""
    rng = np.random.default_rng(t)
    J = problem.jacobian
    moved = np.nextafter(J, np.where(rng.uniform(size=J.shape) < 0.5, -np.inf, np.inf))
    return dataclasses.replace(problem, jacobian=np.where(rng.uniform(size=J.shape) < 0.5, J, moved))


def test_jacobi_svd_matches_lapack():
    rng = np.random.default_rng(0)
    N = 9
    for trial in range(400):
        m, r = int(rng.integers(1, 7)), int(rng.integers(0, 9))
        A = rng.normal(size=(m, r)) * 10.0 ** rng.uniform(-3, 3)
        if trial % 3 == 0 and m > 1 and r > 1:
            A[-1] = 2.0 * A[0]  # rank deficient
        buf = np.zeros((N, N))
        buf[:m, :r] = A
        sig, U, Vr, X, V = np.zeros(N), np.zeros((N, N)), np.zeros((N, N)), np.zeros((N, N)), np.zeros((N, N))
        p = small_svd(buf, m, r, sig, U, Vr, X, V)
        assert p == min(m, r)
        if p == 0:
            continue
        ref = np.linalg.svd(A, compute_uv=False)
        top = ref[0]
        np.testing.assert_allclose(np.sort(sig[:p])[::-1], ref, rtol=0, atol=4e-15 * top)
        np.testing.assert_allclose((U[:m, :p] * sig[:p]) @ Vr[:p, :r], A, rtol=0, atol=4e-15 * top)
        kept = sig[:p] > 1e-8 * top  # singular vectors of (numerically) zero singular values are arbitrary
        np.testing.assert_allclose(Vr[:p][kept] @ Vr[:p][kept].T, np.eye(kept.sum()), rtol=0, atol=1e-14)
        np.testing.assert_allclose(U[:m, :p][:, kept].T @ U[:m, :p][:, kept], np.eye(kept.sum()), rtol=0, atol=1e-14)


def test_householder_complement_is_an_orthonormal_basis_of_the_complement():
    rng = np.random.default_rng(1)
    N = 9
    for _ in range(200):
        L = int(rng.integers(2, 9))
        cnt = int(rng.integers(0, L))
        Q, _ = np.linalg.qr(rng.normal(size=(L, L)))
        vecs = np.zeros((N, N))
        vecs[:cnt, :L] = Q[:cnt] * (1.0 if cnt != 1 else 1e-6)  # one row: any norm
        B = rng.normal(size=(5, L))
        M = np.zeros((N, N))
        M[:5, :L] = B
        Y = np.zeros((N, N))
        Y[:L, :L] = np.eye(L)
        W, u = np.zeros((N, N)), np.zeros(N)
        assert complement_inplace(Y, L, L, vecs, cnt, W, u) == L - cnt
        assert complement_inplace(M, 5, L, vecs, cnt, W, u) == L - cnt
        Yc = Y[:L, : L - cnt]
        np.testing.assert_allclose(Yc.T @ Yc, np.eye(L - cnt), rtol=0, atol=1e-14)
        np.testing.assert_allclose(Q[:cnt] @ Yc, 0.0, rtol=0, atol=1e-14)
        np.testing.assert_allclose(M[:5, : L - cnt], B @ Yc, rtol=0, atol=1e-13)


def test_kernel_safe_bounds_equal_the_reference_bit_for_bit():
    robot = ROBOTS["paper"]
    qs = list(random_configurations(robot, 20, seed=5))
    hair = qs[0].copy()
    hair[0] = np.nextafter(robot.upper[0], 0.0)
    hair[2] = robot.upper[2] - 3e-17 * 7
    hair[4] = 1e-300
    qs.append(hair)
    for _, problem in _box_problems():
        qs.append(problem.q)
    for dt in (1e-3, 0.7e-3, 3e-2):
        for q in qs:
            problem = step_problem(robot, q, np.zeros(3), np.zeros(3), dt=dt) if q.shape[0] == 6 else None
            if problem is None:
                continue
            lo, hi = np.empty(6), np.empty(6)
            safe_bounds(problem.q, problem.lower, problem.upper, problem.qd_max, dt, lo, hi)
            ref_lo, ref_hi = safe_step_bounds(problem)
            assert np.array_equal(lo, ref_lo) and np.array_equal(hi, ref_hi)


def test_workspace_is_large_enough_for_the_kernel_and_its_report():
    for n in range(1, 40):
        assert workspace(n).shape[0] >= sns_workspace_size(n) + 3 + 2 * n


@pytest.mark.parametrize("mode", MODES)
def test_kernel_equals_reference_on_generic_problems(mode):
    # Same formulas in a different order (Jacobi SVD and Householder complements in scalar
    # loops against LAPACK): on problems without structural degeneracy the two agree to
    # rounding, 1e-11 relative (largest seen over 3600 such problems, seeds 0-99: 1.6e-12), and make
    # the same decisions (the same joints saturated by each pass).
    robots = ("paper", "three_segment") if mode == "per_task" else ("three_segment",)
    checked = scaled = saturated = 0
    for name in robots:
        robot = ROBOTS[name]
        for seed in range(20):
            for at_limit in range(4):
                problem = _generic_problem(robot, seed, at_limit)
                for damping in (0.0, 1e-6, 1e-2):
                    k = _sns(damping, mode).compute(problem)
                    r = reference_step(problem, damping, mode)
                    assert _gap(k, r) <= 1e-11, (name, seed, at_limit, damping)
                    ik, ir = k.info["sns"], r.info["sns"]
                    assert abs(ik.scales.orientation - ir.scales.orientation) <= 1e-11
                    assert np.array_equal(ik.saturated_position, ir.saturated_position)
                    assert np.array_equal(ik.saturated_orientation, ir.saturated_orientation)
                    # `held` is "saturated and on a bound": compared away from the bounds only
                    lo, hi = safe_step_bounds(problem)
                    away = np.minimum(np.abs(r.qd - lo), np.abs(r.qd - hi)) > 1e-11 * problem.qd_max
                    assert np.array_equal(k.held[away], r.held[away])
                    checked += 1
                    scaled += ir.scales.position < 1.0
                    saturated += bool(ir.saturated_position.any() or ir.saturated_orientation.any())
    # the problems do exercise saturation and task scaling
    assert scaled > checked // 10 and saturated > checked // 2, (checked, scaled, saturated)


def test_kernel_equals_reference_near_limits_up_to_rounding_decided_states():
    # On the shared near-limit problems (bends exactly at theta = 0 too: rank-deficient
    # Jacobians) some of SNS's decisions hinge on rounding noise: e.g. a joint exactly at a
    # limit (box side 0) that the orientation task moves by 1e-16 one way or the other is
    # feasible or blocks the whole task. There the kernel must give what the reference
    # gives for the same problem with the Jacobian moved by one ulp in some entries (J is
    # itself computed with errors of a few ulps); or, where the difference is continuous
    # (rank-deficient J with damping: noise singular values times 1/lambda), differ from
    # the reference by no more than the reference's own change under such perturbations.
    total = tight = 0
    for name, robot in ROBOTS.items():
        for seed in range(15):
            for at_limit in (0, 1, 2, 3):
                problem = limit_problem(robot, seed, at_limit=at_limit)
                for damping in (0.0, 1e-6, 1e-2):
                    for mode in MODES:
                        total += 1
                        k = _sns(damping, mode).compute(problem)
                        r = reference_step(problem, damping, mode)
                        gap = _gap(k, r)
                        if gap <= 1e-9:
                            tight += 1
                            continue
                        spread = 0.0
                        with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
                            for t in range(64):
                                rt = reference_step(_ulp_perturbed(problem, t), damping, mode)
                                if _gap(k, rt) <= 1e-9:
                                    break
                                spread = max(spread, _gap(rt, r))
                            else:
                                assert gap <= 10.0 * spread, (name, seed, at_limit, damping, mode, gap, spread)
    assert tight >= 0.95 * total, (tight, total)  # measured: 99.0 % over 7200 such problems (seeds 0-99)


def test_a_rounding_decided_state():
    # Paper robot, theta2 = 0 (straight distal segment) and theta1 exactly at its upper
    # limit; the position task is scaled to 0. In the orientation pass theta1's velocity per
    # unit task scale is, in exact arithmetic for these float inputs, 4.6e-17: LAPACK's
    # rounding gives +2.4e-16 (theta1 would leave its box [.., 0]: orientation not executed),
    # the kernel's -9.7e-18 (feasible: orientation scale 0.012). One-ulp changes of J flip
    # the reference between the two.
    problem = limit_problem(ROBOTS["paper"], 22, at_limit=2)
    k, r = _sns(1e-2).compute(problem), reference_step(problem, 1e-2)
    assert problem.q[4] == 0.0 and problem.q[2] == ROBOTS["paper"].upper[2]
    assert k.info["sns"].scales.position == 0.0 and r.info["sns"].scales.position == 0.0
    assert r.info["sns"].scales.orientation == 0.0 and np.all(r.qd == 0.0)
    assert k.info["sns"].scales.orientation == pytest.approx(0.011997152, rel=1e-6)
    flipped = reference_step(_ulp_perturbed(problem, 1), 1e-2)
    assert _gap(k, flipped) <= 1e-9 and flipped.info["sns"].scales.orientation == pytest.approx(0.011997152, rel=1e-6)


class _ReferenceSNS(SNS):
    """SNS whose ``compute`` is the numpy reference (for loop comparisons)."""

    def compute(self, problem: StepProblem) -> Step:
        return reference_step(problem, self.damping, self.saturation)


@pytest.mark.parametrize("case", sorted(TABLE3))
@pytest.mark.parametrize("mode", MODES)
def test_loop_with_kernel_equals_loop_with_reference_on_table3(case, mode):
    # The two trajectories agree to 1e-9 at every iteration, so outcome, iteration count
    # and failure (#1 per_task: stalled after 1078 updates) agree.
    robot = ROBOTS["paper"]
    start, goal = TABLE3[case]
    settings = LoopSettings(damping=1e-6)
    a = solve(robot, _sns(1e-6, mode), start, target_of(robot, goal), settings)
    b = solve(robot, _ReferenceSNS(damping=1e-6, saturation=mode), start, target_of(robot, goal), settings)
    assert (a.converged, a.iterations, a.failure) == (b.converged, b.iterations, b.failure)
    assert a.limit_violations == b.limit_violations == 0
    np.testing.assert_allclose(a.trace.q, b.trace.q, rtol=0, atol=1e-9 * np.abs(b.trace.q).max())


def test_loop_with_kernel_equals_loop_with_reference_near_limits():
    # Starts with a bend exactly at a limit, targets nearby. Compared: converged, iterations,
    # failure. The trajectories themselves may separate beyond rounding where a step is
    # rounding-decided (see test_a_rounding_decided_state): over 24 such runs (4 pairs per
    # robot, both modes, 400 iterations) none did; over 36 runs of 1000 iterations from
    # test_batch's random pairs (6 per robot, both modes) 9 separated beyond 1e-9, after
    # 306 to 967 iterations, all 36 with the same outcome.
    outcomes = []
    for name, robot in ROBOTS.items():
        starts, goals = near_limit_pairs(robot, 2, seed=7)
        for i, (s, g) in enumerate(zip(starts, goals, strict=True)):
            mode = MODES[i % 2]
            settings = LoopSettings(max_iterations=300)
            a = solve(robot, _sns(1e-6, mode), s, g, settings, record_trace=False)
            b = solve(robot, _ReferenceSNS(damping=1e-6, saturation=mode), s, g, settings, record_trace=False)
            assert (a.converged, a.iterations, a.failure) == (b.converged, b.iterations, b.failure), (name, i)
            outcomes.append(a.converged)
    assert any(outcomes) and not all(outcomes)
