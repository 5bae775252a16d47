"""The batched lockstep engine gives the single-trial loop's outcomes."""

from __future__ import annotations

import numpy as np
import pytest

import solvers
from ckik_qp import InvalidInput, LoopSettings, Target, solve
from ckik_qp.ik.batch import solve_batch

from .problems import (
    ROBOTS,
    TABLE3,
    assert_batch_trial_equals_single,
    random_pairs_half_at_limit,
)


@pytest.mark.parametrize("robot_name", ["paper", "three_segment"])
@pytest.mark.parametrize("spec", ["crmrc", "drm", {"name": "drm", "priority": "always", "damping": 1e-3}])
def test_batch_outcomes_equal_single_trial_loop(robot_name, spec):
    robot = ROBOTS[robot_name]
    starts, targets = random_pairs_half_at_limit(robot, 24, seed=40)
    settings = LoopSettings(max_iterations=1500)
    make = lambda: solvers.create(spec)  # noqa: E731
    batch = solve_batch(robot, make, starts, targets, settings)
    assert batch.compiled
    python = solve_batch(robot, make, starts, targets, settings, compiled=False)
    assert not python.compiled
    for i in range(len(starts)):
        single = solve(robot, make(), starts[i], targets[i], settings, record_trace=False, compiled=False)
        assert_batch_trial_equals_single(batch, i, single)
        assert_batch_trial_equals_single(python, i, single)
    if robot_name == "paper" and isinstance(spec, str):  # the sample holds both outcomes
        assert 0 < batch.converged.sum() < len(starts)


def test_batch_on_table3_and_results_view():
    robot = ROBOTS["paper"]
    starts = np.array([TABLE3[c][0] for c in sorted(TABLE3)])
    targets = [Target.from_configuration(robot, TABLE3[c][1]) for c in sorted(TABLE3)]
    for name, expect in (("crmrc", False), ("drm", True)):
        batch = solve_batch(robot, lambda n=name: solvers.create(n), starts, targets, LoopSettings())
        assert list(batch.converged) == [expect, expect]
        results = batch.results(solvers.create(name), starts, targets)
        assert [r.converged for r in results] == [expect, expect]
        assert results[0].record()["iterations"] == int(batch.iterations[0])


def test_stalled_trials_match():
    # Straight robot with L0 at its upper limit, target further up the axis: DRM drops
    # L0, no other variable moves the tip along z -> no motion -> stalled.
    robot = ROBOTS["one_segment"]
    start = np.array([robot.upper[0], 0.0, 0.0, 0.0])
    here = Target.from_configuration(robot, start)
    beyond = Target(here.position + np.array([0.0, 0.0, 30.0]), here.rotation)
    settings = LoopSettings(stall_iterations=50)
    single = solve(robot, solvers.create("drm"), start, beyond, settings)
    batch = solve_batch(robot, lambda: solvers.create("drm"), start[None], [beyond], settings)
    assert single.failure is not None and single.failure.value == "stalled"
    assert_batch_trial_equals_single(batch, 0, single)


def test_batch_input_errors():
    robot = ROBOTS["paper"]
    with pytest.raises(InvalidInput, match=r"starts: got \(3,\), expected an array of shape \(B, 6\)"):
        solve_batch(robot, lambda: solvers.create("drm"), np.zeros(3), [])
    with pytest.raises(InvalidInput, match=r"targets: got '0 targets', expected one target per start \(1\)"):
        solve_batch(robot, lambda: solvers.create("drm"), np.zeros((1, 6)), [])
    with pytest.raises(InvalidInput, match=r"starts\[0\]\[2\] \(theta1\): got 2\.0"):
        solve_batch(
            robot, lambda: solvers.create("drm"), np.array([[0, 0, 2.0, 0, 0, 0]]), [Target(np.zeros(3), np.eye(3))]
        )


@pytest.mark.parametrize("name", ["crmrc", "drm"])
def test_batch_equals_loop_with_theta_reflection(name):
    robot = ROBOTS["paper"]
    starts, targets = random_pairs_half_at_limit(robot, 16, seed=70)
    starts[:, 2] = 0.0  # straight first segment: the delta1 column vanishes
    settings = LoopSettings(max_iterations=1500, theta_boundary="reflect")
    make = lambda: solvers.create(name)  # noqa: E731
    batch = solve_batch(robot, make, starts, targets, settings)
    python = solve_batch(robot, make, starts, targets, settings, compiled=False)
    for i in range(len(starts)):
        single = solve(robot, make(), starts[i], targets[i], settings, record_trace=False, compiled=False)
        assert_batch_trial_equals_single(batch, i, single)
        assert_batch_trial_equals_single(python, i, single)
        assert batch.reflections[i] == single.reflections == python.reflections[i]
