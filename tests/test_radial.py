"""The radial-priority QP with stall escapes (solvers/radial.py): parameters, the fast paths, real runs."""

from __future__ import annotations

import numpy as np
import pytest

from ckik_qp import InvalidInput, LoopSettings, StepProblem, forward_and_jacobian, solve, solve_batch
from ckik_qp.qp.activeset import solve_bls
from solvers.radial import RadialQP, interior_eq_ls, one_row_box_ls

from .problems import ROBOTS, TABLE3, limit_problem, random_configurations, target_of

PLUGIN = "radial"
REFLECT = LoopSettings(theta_boundary="reflect")


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [
        ("push", 0.0, r"push: got 0\.0, expected a real number > 0 and <= 1"),
        ("push", 1.5, r"push: got 1\.5"),
        ("stall_after", 0, r"stall_after: got 0, expected an integer >= 1"),
        ("stall_after", 2.5, r"stall_after: got 2\.5, expected an integer"),
        ("escape_steps", -1, r"escape_steps: got -1"),
        ("velocity_limits", "soft", r"velocity_limits: got 'soft', expected one of 'scaled', 'hard'"),
        ("escape_fraction", 0.7, r"escape_fraction: got 0\.7, expected a real number > 0 and <= 0\.5"),
        ("grow", 0.5, r"grow: got 0\.5, expected a real number >= 1"),
        ("ratio", True, r"ratio: got True"),
        ("zone", 0.0, r"zone: got 0\.0"),
        ("escape_weight", 0.0, r"escape_weight: got 0\.0"),
        ("position_weight", -1e-4, r"position_weight: got -0\.0001"),
        ("regularization", float("nan"), r"regularization: got nan"),
        ("near_speed", -1.0, r"near_speed: got -1\.0"),
        ("damping", -1.0, r"damping: got -1\.0"),
        ("sweep_variable", -2, r"sweep_variable: got -2, expected an integer >= -1"),
        ("sweep_variable", 0.5, r"sweep_variable: got 0\.5"),
        ("sweep_fraction", 1.5, r"sweep_fraction: got 1\.5, expected a real number >= 0 and <= 1"),
        ("drift_ratio", -0.1, r"drift_ratio: got -0\.1, expected a real number >= 0"),
        ("drift_ratio", float("inf"), r"drift_ratio: got inf"),
    ],
)
def test_bad_parameters_are_refused_with_the_value_quoted(field, value, match):
    with pytest.raises(InvalidInput, match=match):
        RadialQP(**{field: value})


def test_parameters_round_trip_and_the_compiled_step_carries_them():
    s = RadialQP(push=0.25, stall_after=50, velocity_limits="hard")
    assert s.parameters()["push"] == 0.25 and s.parameters()["stall_after"] == 50
    step = s.compiled_step()
    assert len(step.params) == 16 and step.params[3] == 1.0 and step.params[6] == 0.25
    assert step.params[15] == 0.1  # drift_ratio
    assert RadialQP(drift_ratio=0.0).compiled_step().params[15] == 0.0  # no guard
    assert step.params[13] == 0.0 and step.params[14] == 0.2  # the sweep: the feed L0, a fifth of its range
    assert RadialQP.loop_defaults == {"theta_boundary": "reflect"}


def test_closed_form_level_one_equals_the_active_set_solver():
    """:func:`one_row_box_ls` is the bounded least-squares optimum of one row (the active-set solver's)."""
    rng = np.random.default_rng(7)
    for _ in range(300):
        n = int(rng.integers(2, 10))
        a = rng.normal(size=n) * rng.choice([0.0, 1.0, 100.0], size=n)
        lb = -rng.exponential(1.0, n) * rng.choice([0.0, 1.0, np.inf], size=n)
        ub = rng.exponential(1.0, n) * rng.choice([0.0, 1.0, np.inf], size=n)
        r, rho = abs(rng.normal()) * 100.0, 10.0 ** rng.uniform(-3, 1)
        y = np.zeros(n)
        assert one_row_box_ls(a, r, rho, lb, ub, y, np.zeros(n))
        ref = solve_bls(a[None, :], np.array([r]), rho, lb, ub)
        assert ref.solved
        np.testing.assert_allclose(y, ref.x, rtol=1e-8, atol=1e-8 * max(1.0, np.abs(ref.x).max()))
    assert not one_row_box_ls(np.ones(3), 1.0, 0.0, -np.ones(3), np.ones(3), np.zeros(3), np.zeros(3))


def test_interior_level_two_equals_the_active_set_solver_and_refuses_a_bound():
    rng = np.random.default_rng(11)
    for _ in range(100):
        n = 6
        M, r = rng.normal(size=(6, n)), rng.normal(size=6)
        A = rng.normal(size=(1, n))
        b = A @ rng.normal(size=n)
        d2 = np.full(n, 2.4)
        big = np.full(n, 1e9)
        y = np.zeros(n)
        assert interior_eq_ls(M, r, 1e-6, d2, A, b, -big, big, y, np.zeros(200))
        ref = solve_bls(M, r, 1e-6, -big, big, A, b, d2)
        np.testing.assert_allclose(y, ref.x, rtol=1e-9, atol=1e-9)
        tight = np.abs(ref.x).max() / 2
        assert not interior_eq_ls(M, r, 1e-6, d2, A, b, -np.full(n, tight), np.full(n, tight), y, np.zeros(200))


@pytest.mark.parametrize("case", sorted(TABLE3))
def test_table3_converges_inside_the_limits(case):
    robot = ROBOTS["paper"]
    start, goal = TABLE3[case]
    res = solve(robot, RadialQP(), start, target_of(robot, goal), REFLECT)
    assert res.converged, res
    assert res.limit_violations == 0 and res.divergence <= 1.0


def test_batch_of_pairs_never_needs_the_clamp_and_equals_the_python_path():
    """A batch on both robots: no clip by the loop's guard, no divergence; the Python path gives the same bits."""
    for name, count in (("paper", 8), ("three_segment", 4)):
        robot = ROBOTS[name]
        starts = random_configurations(robot, count, seed=5)
        goals = random_configurations(robot, count, seed=6)
        targets = [target_of(robot, g) for g in goals]
        cfg = REFLECT
        batch = solve_batch(robot, RadialQP, starts, targets, cfg)
        assert (batch.limit_violations == 0).all() and (batch.divergence <= 1.0).all()
        assert batch.converged.mean() >= 0.75, batch.failure
        one = solve(robot, RadialQP(), starts[0], targets[0], cfg, compiled=False, record_trace=True)
        assert one.iterations == batch.iterations[0] and one.limit_violations == 0
        np.testing.assert_array_equal(one.configuration, batch.configuration[0])
        q = one.trace.q
        lower = np.where(np.isfinite(robot.lower), robot.lower, -np.inf)
        lower[[2 + 2 * t for t in range(robot.n_segments)]] = -robot.upper[[2 + 2 * t for t in range(robot.n_segments)]]
        assert (q >= lower - 1e-12).all() and (q <= robot.upper + 1e-12).all()


def test_steps_at_limits_stay_inside_and_escape_a_stall():
    """Every step keeps ``q + dt qd`` in the box; a stall at a limit starts an escape that moves the variable in."""
    robot = ROBOTS["paper"]
    s = RadialQP(stall_after=3, escape_steps=5)
    for seed in range(20):
        p = limit_problem(robot, seed)
        step = s.compute(p)
        q_next = p.q + p.dt * step.qd
        assert (q_next <= p.upper).all() and (q_next >= p.lower).all()
        assert np.isfinite(step.qd).all() and step.scale <= 1.0
    # a pinned stall: theta2 at its upper limit, the twist asking for more bend only (no feed sweep)
    s = RadialQP(stall_after=3, escape_steps=50, sweep_variable=-1)
    q = np.array([60.0, 0.2, 0.8, 0.3, robot.upper[4], -0.4])
    J = forward_and_jacobian(robot, q).jacobian
    w = J[3:, 4] * 1.0  # theta2's own rotation: only more bend achieves it
    p = StepProblem.for_robot(robot, q, J, np.zeros(3), np.ascontiguousarray(w), 1e-3)
    steps = [s.compute(p) for _ in range(5)]
    assert steps[0].held[4] and steps[0].qd[4] == 0.0
    assert steps[-1].qd[4] < 0.0  # escaping: theta2 is pushed into its range


def _orientation_stall(robot, s, steps):
    """A pinned orientation stall with the position converged (``v = 0``): theta2 at its upper limit."""
    q = np.array([30.0, 0.2, 0.8, 0.3, robot.upper[4], -0.4])
    J = forward_and_jacobian(robot, q).jacobian
    w = np.ascontiguousarray(J[3:, 4] * 1.0)
    out = []
    for _ in range(steps):
        p = StepProblem.for_robot(robot, q, J, np.zeros(3), w, 1e-3)
        out.append(s.compute(p))
    return q, J, out


def test_an_orientation_stall_sweeps_the_feed_along_the_position_manifold():
    """With the position converged the escape moves only L0 (toward the middle of its range), keeping the tip."""
    robot = ROBOTS["paper"]
    _q, J, steps = _orientation_stall(robot, RadialQP(stall_after=3, escape_steps=50), 6)
    last = steps[-1].qd
    assert last[0] > 0.0  # L0 = 30 < 75: pushed up
    assert np.linalg.norm(J[:3] @ last) < 1e-6 * np.linalg.norm(last)  # the tip does not move
    # without the sweep the held theta2 is pushed in instead, L0 not driven
    _q, J, steps = _orientation_stall(robot, RadialQP(stall_after=3, escape_steps=50, sweep_variable=-1), 6)
    assert steps[-1].qd[4] < 0.0


def test_the_drift_estimate_is_the_second_order_rise_of_the_distance():
    """``_drifting``: moving the tip by ``d`` across ``u`` raises the distance by ``|d|^2 / (2 eps)`` and turns
    ``u`` by ``|d| / eps``; the estimate ``|d| |du| / 2`` from those two is that rise."""
    from solvers.radial import _S_LAST_ACROSS2, _S_LAST_U, _drifting, radial_state_size

    dt, eps = 1e-3, 0.8
    target = np.array([0.0, 0.0, eps])
    for d in (0.01, 0.1, 0.3):
        tip = np.array([d, 0.0, 0.0])  # moved across u = +z by d
        rise = np.linalg.norm(target - tip) - eps
        state = np.zeros(radial_state_size(8))
        state[_S_LAST_U : _S_LAST_U + 3] = [0.0, 0.0, 1.0]
        state[_S_LAST_ACROSS2] = d * d
        v = 100.0 * (target - tip) / np.linalg.norm(target - tip)  # saturated: |v| hides eps
        commanded = 100.0 * dt
        estimate = None
        for ratio in np.geomspace(1e-4, 10.0, 400):  # the largest ratio still drifting is estimate / commanded
            if _drifting(v, dt, ratio, state):
                estimate = ratio * commanded
        assert estimate is not None
        assert estimate == pytest.approx(rise, rel=0.05 + d / eps)
        state[_S_LAST_ACROSS2] = 0.0
        assert not _drifting(v, dt, 1e-9, state)  # no previous step (a zero state), no estimate


def test_the_drift_guard_keeps_a_three_segment_run_within_a_millimetre():
    """Design pair 701 of three-segment seed 6 (experiments/configs/radial_design/radial_three_segment_seed6.yaml):
    0.25-1.3 mm from the target, L0 and theta1 at limits, the radial row met, and level 2 moving the tip
    sideways at hundreds of mm/s. Without the guard the distance rises 1.04 mm above its best value."""
    from experiments.config.cases import parse_case_file

    start = [0.0, -3.1032591249003314, 1.307726913049921, -0.9779302640995668, 0.09963105072824874]
    start += [-0.38813333467057554, 0.0, -2.996918635788598]
    goal = [9.852573676500072, 3.1351040505951726, 1.5219930667644483, -1.0730055740289268, 0.07448217473356156]
    goal += [-0.65849552902539, 0.1928924900617931, -2.875040595187647]
    cf = parse_case_file(
        {
            "robot": "three_segment",
            "settings": {"theta_boundary": "reflect"},
            "strategies": ["radial"],
            "cases": [{"name": "701", "start": start, "target": {"configuration": goal}}],
        }
    )
    target = cf.cases[0].target
    guarded = solve(cf.robot, RadialQP(), start, target)
    unguarded = solve(cf.robot, RadialQP(drift_ratio=0.0), start, target)
    assert guarded.converged and guarded.limit_violations == 0
    assert guarded.divergence < 1.0 < unguarded.divergence
