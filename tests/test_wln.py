"""WLN (weighted least norm, Chan and Dubey 1995): weights, equivalence with CRMRC, limits."""

from __future__ import annotations

import numpy as np
import pytest

import solvers
from ckik_qp import Failure, InvalidInput, LoopSettings, solve
from ckik_qp.linalg import uniform_scale
from solvers.wln import limit_gradient
from tests.reference.linalg import damped_solve
from tests.reference.wln import joint_limit_cost, reference_step, reference_weights

from .problems import (
    ROBOTS,
    TABLE3,
    limit_problem,
    midrange_problem,
    near_limit_pairs,
    random_configurations,
    step_problem,
    target_of,
)


def _weights(strategy, problem):
    """Chan and Dubey's weights at ``problem.q`` against the strategy's stored previous step (numpy reference)."""
    return reference_weights(problem, strategy.previous)


def _wln(damping: float = 1e-6, scaling: bool = True):
    return solvers.create({"name": "wln", "damping": damping, "scaling": scaling})


def _H(q: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> float:
    """Chan and Dubey's criterion, written out independently of solvers.wln."""
    total = 0.0
    for qi, lo, hi in zip(q, lower, upper, strict=True):
        if np.isfinite(lo) and np.isfinite(hi):
            total += (hi - lo) ** 2 / (4.0 * (hi - qi) * (qi - lo))
    return total


def _crmrc_formula(problem, damping: float, scaling: bool) -> np.ndarray:
    """CRMRC's defining formula, eq. (11) then eq. (12), through ckik_qp.linalg."""
    qd = damped_solve(problem.jacobian, problem.twist, damping)
    return qd * (float(uniform_scale(qd, problem.qd_max)) if scaling else 1.0)


def _crmrc_tolerance(problem, damping: float) -> float:
    # The registered CRMRC solves with a compiled Cholesky/eigh kernel, WLN through
    # numpy's LU/SVD: they agree to about eps * cond of the matrix each inverts.
    J = problem.jacobian
    cond = np.linalg.cond(J @ J.T + damping * np.eye(6)) if damping > 0 else np.linalg.cond(J) ** 2
    return max(1e-12, 1e-15 * cond)


# -------------------------------------------------------------- weights 1: WLN is CRMRC


@pytest.mark.parametrize("name", sorted(ROBOTS))
@pytest.mark.parametrize("damping", [0.0, 1e-6, 1e-3, 1e-1])
@pytest.mark.parametrize("scaling", [True, False])
def test_equals_crmrc_at_mid_range(name, damping, scaling):
    # Every bounded variable at mid-range: dH/dq = 0, so W = I whatever the history.
    robot = ROBOTS[name]
    for seed in range(4):
        problem = midrange_problem(robot, seed, speed=60.0)
        step = _wln(damping, scaling).compute(problem)
        assert np.all(step.info["wln"].weights == 1.0)
        # The kernel is the registered CRMRC's kernel bit for bit ...
        ref = solvers.create({"name": "crmrc", "damping": damping, "scaling": scaling}).compute(problem)
        assert np.array_equal(step.qd, ref.qd) and step.scale == ref.scale
        # ... the numpy reference CRMRC's defining formula bit for bit ...
        numpy_step, _ = reference_step(problem, damping, scaling, None)
        assert np.all(numpy_step.info["wln"].weights == 1.0)
        assert np.array_equal(numpy_step.qd, _crmrc_formula(problem, damping, scaling))
        # ... and the two agree to rounding.
        tol = _crmrc_tolerance(problem, damping)
        np.testing.assert_allclose(step.qd, numpy_step.qd, rtol=0, atol=tol * np.abs(numpy_step.qd).max())
        assert step.scale == pytest.approx(numpy_step.scale, rel=1e-9)


@pytest.mark.parametrize("name", sorted(ROBOTS))
@pytest.mark.parametrize("damping", [1e-6, 1e-2])
def test_equals_crmrc_when_no_gradient_magnitude_increases(name, damping):
    # Second step closer to mid-range in every bounded variable: every |dH/dq| decreased,
    # Chan and Dubey's unweighted branch, W = I, although dH/dq != 0.
    robot = ROBOTS[name]
    bounded = robot.bounded
    mid = np.where(bounded, (np.where(bounded, robot.lower, 0.0) + np.where(bounded, robot.upper, 0.0)) / 2, 0.0)
    for seed, q1 in enumerate(random_configurations(robot, 5, seed=40)):
        q0 = q1.copy()
        q0[bounded] = mid[bounded] + 1.5 * (q1[bounded] - mid[bounded])  # farther out, still inside
        q0 = np.clip(q0, robot.lower + 1e-3, robot.upper - 1e-3)
        q1[bounded] = np.where(np.abs(q1 - mid)[bounded] < 1e-6, mid[bounded] + 1e-3, q1[bounded])
        strategy = _wln(damping)
        rng = np.random.default_rng(seed)
        first = step_problem(robot, q0, rng.normal(size=3), rng.normal(size=3))
        strategy.compute(first)
        problem = step_problem(robot, q1, 50 * rng.normal(size=3), rng.normal(size=3))
        step = strategy.compute(problem)
        assert not step.info["wln"].increasing.any()
        assert np.all(step.info["wln"].weights == 1.0)
        crmrc = solvers.create({"name": "crmrc", "damping": damping}).compute(problem)
        assert np.array_equal(step.qd, crmrc.qd)  # the kernel: CRMRC's kernel bit for bit
        _, previous = reference_step(first, damping, True, None)
        numpy_step, _ = reference_step(problem, damping, True, previous)
        assert not numpy_step.info["wln"].increasing.any()
        assert np.array_equal(numpy_step.qd, _crmrc_formula(problem, damping, True))  # the reference: CRMRC's formula
        assert np.any(joint_limit_cost(q1, robot.lower, robot.upper).gradient[bounded] != 0.0)


# ------------------------------------------------------------------------------ weights


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_weights_match_a_finite_difference_of_H(name):
    robot = ROBOTS[name]
    lower, upper = robot.lower, robot.upper
    qs = list(random_configurations(robot, 6, seed=11))
    near = qs[0].copy()
    near[robot.bounded] = upper[robot.bounded] - 1e-3  # steep: |dH/dq| ~ 1e2 .. 1e5
    qs.append(near)
    for q in qs:
        # First step of a run: every Delta |dH/dq| counts as >= 0, so w = 1 + |dH/dq|.
        strategy = _wln()
        w, increasing, cost = _weights(strategy, step_problem(robot, q, np.zeros(3), np.zeros(3)))
        assert np.array_equal(increasing, robot.bounded)
        assert cost.value == pytest.approx(_H(q, lower, upper), rel=1e-12)
        fd = np.zeros(robot.n)
        for i in np.flatnonzero(robot.bounded):
            e = np.zeros(robot.n)
            e[i] = 1e-4 * min(upper[i] - q[i], q[i] - lower[i])  # truncation ~ (h / distance)^2 = 1e-8
            qp, qm = q + e, q - e
            fd[i] = (_H(qp, lower, upper) - _H(qm, lower, upper)) / (qp[i] - qm[i])  # the step actually taken
        np.testing.assert_allclose(w, 1.0 + np.abs(fd), rtol=1e-6)
        assert np.all(w[~robot.bounded] == 1.0)  # phi and delta_t have no limits: weight 1


def test_weights_follow_the_direction_of_motion():
    robot = ROBOTS["paper"]
    q = np.array([75.0, 0.3, 1.2, 0.4, 1.0, -0.8])
    strategy = _wln()
    strategy.compute(step_problem(robot, q, np.zeros(3), np.zeros(3)))
    toward = q.copy()
    toward[2] += 0.01  # theta1 toward its upper limit: |dH/dq| grows, weighted
    toward[0] -= 1.0  # L0 off mid-range (75 mm, dH/dq = 0): |dH/dq| grows, weighted
    # theta2 unchanged: Delta |dH/dq| = 0, Chan and Dubey's ">= 0" branch, weighted
    w, increasing, cost = _weights(strategy, step_problem(robot, toward, np.zeros(3), np.zeros(3)))
    g = np.abs(cost.gradient)
    assert increasing[[0, 2, 4]].all()
    np.testing.assert_array_equal(w[[0, 2, 4]], 1.0 + g[[0, 2, 4]])
    strategy.compute(step_problem(robot, toward, np.zeros(3), np.zeros(3)))
    back = toward.copy()
    back[2] -= 0.005  # theta1 back toward mid-range: |dH/dq| decreases, weight 1
    w, increasing, _ = _weights(strategy, step_problem(robot, back, np.zeros(3), np.zeros(3)))
    assert not increasing[2] and w[2] == 1.0
    strategy.reset(robot)  # a new run forgets the history
    w, increasing, _ = _weights(strategy, step_problem(robot, back, np.zeros(3), np.zeros(3)))
    assert np.array_equal(increasing, robot.bounded) and w[2] > 1.0


# --------------------------------------------------------------------- exactly at a limit


def test_a_variable_exactly_at_a_limit_gives_no_nan():
    robot = ROBOTS["paper"]
    q = np.array([75.0, 0.3, robot.upper[2], 0.4, 1.0, -0.8])  # theta1 at its upper limit: H = inf
    cost = joint_limit_cost(q, robot.lower, robot.upper)
    assert cost.value == np.inf and cost.gradient[2] == np.inf and cost.at_limit.tolist() == [0, 0, 1, 0, 0, 0]
    J = step_problem(robot, q, np.zeros(3), np.zeros(3)).jacobian
    push = J[:, 2] * 0.5
    # Pushed out: theta1 is held (infinite weight), the others do what they can.
    out = _wln().compute(step_problem(robot, q, push[:3], push[3:]))
    assert np.isfinite(out.qd).all() and out.held.tolist() == [0, 0, 1, 0, 0, 0] and out.qd[2] == 0.0
    assert out.info["wln"].weights[2] == np.inf
    # Pulled in: theta1 has weight 1 (|dH/dq| decreases) and moves inward.
    inward = _wln().compute(step_problem(robot, q, -push[:3], -push[3:]))
    assert np.isfinite(inward.qd).all() and not inward.held.any() and inward.qd[2] < 0.0
    assert inward.info["wln"].weights[2] == 1.0
    # Leaving the limit is a decrease of |dH/dq| (from inf): unweighted on the next step.
    strategy = _wln()
    strategy.compute(step_problem(robot, q, -push[:3], -push[3:]))
    q_next = q + 1e-3 * inward.qd
    w, increasing, _ = _weights(strategy, step_problem(robot, q_next, np.zeros(3), np.zeros(3)))
    assert not increasing[2] and w[2] == 1.0


def test_every_bounded_variable_at_a_limit():
    robot = ROBOTS["three_segment"]
    rng = np.random.default_rng(2)
    for _ in range(20):
        q = random_configurations(robot, 1, seed=int(rng.integers(1000)))[0]
        b = robot.bounded
        q[b] = np.where(rng.uniform(size=b.sum()) < 0.5, robot.lower[b], robot.upper[b])
        step = _wln(0.0).compute(step_problem(robot, q, 100 * rng.normal(size=3), rng.normal(size=3)))
        assert np.isfinite(step.qd).all()
        q_next = q + 1e-3 * step.qd
        # held variables stay, the others at a limit move inward
        assert np.all(q_next[b] >= robot.lower[b]) and np.all(q_next[b] <= robot.upper[b])


def test_scaling_option_is_eq12():
    robot = ROBOTS["paper"]
    q = random_configurations(robot, 1, seed=8)[0]
    problem = step_problem(robot, q, np.array([300.0, -200.0, 100.0]), np.array([2.0, 0.0, -1.0]))
    raw = _wln(scaling=False).compute(problem)
    scaled = _wln(scaling=True).compute(problem)
    s = float(uniform_scale(raw.qd, robot.qd_max))
    assert raw.scale == 1.0 and 0.0 < s < 1.0 and scaled.scale == s
    np.testing.assert_array_equal(scaled.qd, raw.qd * s)
    assert np.all(np.abs(scaled.qd) <= robot.qd_max * (1 + 1e-12))


# ---------------------------------------------------------------------------- real runs


@pytest.mark.parametrize("case", sorted(TABLE3))
def test_table3_runs_finite_and_the_guard_keeps_it_inside(case):
    # WLN guarantees no limit; the loop's guard clamps (as for CRMRC). It must never give NaN.
    robot = ROBOTS["paper"]
    start, goal = TABLE3[case]
    res = solve(robot, _wln(1e-6), start, target_of(robot, goal), LoopSettings(damping=1e-6))
    assert res.failure is not Failure.NON_FINITE
    assert np.all(res.trace.q >= robot.lower) and np.all(res.trace.q <= robot.upper)
    assert np.isfinite(res.trace.q).all()


# ------------------------------------------------------------------------------ validation


def test_parameters_are_validated():
    with pytest.raises(InvalidInput, match=r"strategy\.scaling: got 'yes', expected true or false"):
        solvers.create({"name": "wln", "scaling": "yes"})
    with pytest.raises(InvalidInput, match=r"strategy\.damping: got nan, expected a finite real number >= 0"):
        solvers.create({"name": "wln", "damping": float("nan")})
    with pytest.raises(InvalidInput, match=r"strategy\.weights: got 'weights', expected one of 'damping', 'scaling'"):
        solvers.create({"name": "wln", "weights": [1, 1]})


# ------------------------------------------------ the compiled kernel against the numpy reference


def _wln_tolerance(problem, weights, damping: float) -> float | None:
    """Relative agreement expected between the kernel's and numpy's solve of eq. (11) on J D.

    A few ulps times the condition number of what each inverts (Cholesky of
    ``J D^2 J^T + lambda I`` there, LU or SVD here; with ``damping = 0`` the square of
    ``sigma_max / sigma_min`` over the singular values kept). ``None`` with ``damping = 0``
    when a singular value of ``J D`` lies within a factor 2 of the Moore-Penrose cut-off
    (``1e-6 sigma_max``): the kernel decides the rank from Cholesky pivots or eigenvalues
    of ``J D^2 J^T``, numpy from singular values, so one may keep a direction the other drops.
    """
    D = np.where(np.isinf(weights), 0.0, 1.0 / np.sqrt(np.where(np.isinf(weights), 1.0, weights)))
    JD = problem.jacobian * D
    if damping > 0.0:
        return max(1e-12, 1e-14 * float(np.linalg.cond(JD @ JD.T + damping * np.eye(6))))
    ratio = np.linalg.svd(JD, compute_uv=False)
    ratio = ratio / ratio[0]
    if np.any((ratio > 0.5e-6) & (ratio < 2e-6)):
        return None
    return max(1e-12, 1e-14 * float(ratio[ratio >= 1e-6][-1]) ** -2)


def test_limit_gradient_kernel_equals_joint_limit_cost_bit_for_bit():
    for robot in ROBOTS.values():
        qs = list(random_configurations(robot, 10, seed=3))
        for q in list(qs[:4]):
            for side in (robot.lower, robot.upper):
                for gap in (0.0, 1e-300, 1e-160, 1e-9, 1e-3):
                    x = q.copy()
                    x[robot.bounded] = side[robot.bounded] + (gap if side is robot.lower else -gap)
                    qs.append(x)
        for q in qs:
            grad = np.empty(robot.n)
            value = limit_gradient(q, robot.lower, robot.upper, grad)
            ref = joint_limit_cost(q, robot.lower, robot.upper)
            assert np.array_equal(grad, ref.gradient) and (value == ref.value or np.isnan(value) == np.isnan(ref.value))


@pytest.mark.parametrize("name", sorted(ROBOTS))
@pytest.mark.parametrize("damping", [0.0, 1e-6, 1e-3, 1e-1])
@pytest.mark.parametrize("scaling", [True, False])
def test_kernel_equals_reference_step_by_step(name, damping, scaling):
    # A sequence of steps through one strategy instance (the kernel keeps |dH/dq| in the
    # instance's state vector) against the reference fed its own previous gradient: the
    # weights, the branch taken, H and the held variables are the same formulas in the
    # same order (equal bit for bit); the velocity differs only by the solve of eq. (11).
    robot = ROBOTS[name]
    strategy = _wln(damping, scaling)
    previous = None
    skipped = 0
    problems = [limit_problem(robot, seed, at_limit=seed % 4) for seed in range(24)]
    rng = np.random.default_rng(5)
    for _ in range(6):  # every bounded variable at a limit
        q = random_configurations(robot, 1, seed=int(rng.integers(1000)))[0]
        b = robot.bounded
        q[b] = np.where(rng.uniform(size=b.sum()) < 0.5, robot.lower[b], robot.upper[b])
        problems.append(step_problem(robot, q, 100 * rng.normal(size=3), rng.normal(size=3)))
    held = 0
    for problem in problems:
        k = strategy.compute(problem)
        r, previous = reference_step(problem, damping, scaling, previous)
        ik, ir = k.info["wln"], r.info["wln"]
        assert np.array_equal(ik.weights, ir.weights) and np.array_equal(ik.increasing, ir.increasing)
        assert ik.cost == ir.cost and np.array_equal(k.held, r.held)
        held += int(k.held.sum())
        tol = _wln_tolerance(problem, ir.weights, damping)
        if tol is None:
            skipped += 1
            continue
        np.testing.assert_allclose(k.qd, r.qd, rtol=0, atol=tol * np.abs(r.qd).max())
        assert k.scale == pytest.approx(r.scale, rel=max(tol, 1e-12))
    assert skipped <= 2, skipped
    assert held > 0  # the sequence holds variables at a limit


def _reference_runs(strategy_cls):
    """A strategy class whose ``compute`` is the numpy reference (for loop comparisons)."""

    class Reference(strategy_cls):  # type: ignore[misc, valid-type]
        def reset(self, robot):
            self._previous_reference = None

        def compute(self, problem):
            step, self._previous_reference = reference_step(
                problem, self.damping, self.scaling, self._previous_reference
            )
            return step

    return Reference


@pytest.mark.parametrize("case", sorted(TABLE3))
@pytest.mark.parametrize("scaling", [True, False])
def test_loop_with_kernel_equals_loop_with_reference_on_table3(case, scaling):
    # Measured: the two trajectories agree to 1e-9 at every iteration (the steps differ by
    # rounding only), so the outcome, the iteration count and the clamps are equal.
    robot = ROBOTS["paper"]
    start, goal = TABLE3[case]
    settings = LoopSettings(damping=1e-6)
    a = solve(robot, _wln(1e-6, scaling), start, target_of(robot, goal), settings)
    b = solve(
        robot, _reference_runs(type(_wln()))(damping=1e-6, scaling=scaling), start, target_of(robot, goal), settings
    )
    assert (a.converged, a.iterations, a.failure, a.limit_violations) == (
        b.converged,
        b.iterations,
        b.failure,
        b.limit_violations,
    )
    np.testing.assert_allclose(a.trace.q, b.trace.q, rtol=0, atol=1e-9 * np.abs(b.trace.q).max())


def test_loop_with_kernel_equals_loop_with_reference_near_limits():
    # Starts with a bend exactly at a limit, targets nearby. Compared: converged, iterations,
    # failure. (On the one-segment robot, n = 4 < 6 makes J D^2 J^T singular up to the
    # damping and the two solves round apart: over 36 runs of 1000 iterations from
    # test_batch's random pairs, 3 one-segment runs separated beyond 1e-9; all 36 had the
    # same outcome.)
    reference = _reference_runs(type(_wln()))
    outcomes = []
    for name, robot in ROBOTS.items():
        starts, goals = near_limit_pairs(robot, 2, seed=7)
        for s, g in zip(starts, goals, strict=True):
            settings = LoopSettings(max_iterations=300)
            a = solve(robot, _wln(1e-6), s, g, settings, record_trace=False)
            b = solve(robot, reference(damping=1e-6), s, g, settings, record_trace=False)
            assert (a.converged, a.iterations, a.failure) == (b.converged, b.iterations, b.failure), name
            outcomes.append(a.converged)
    assert any(outcomes) and not all(outcomes)
