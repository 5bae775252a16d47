"""The one-call control step: ``ckik_qp.step`` and ``Controller`` follow the loop bit for bit."""

from __future__ import annotations

import math

import numpy as np
import pytest

import solvers
from ckik_qp import (
    Controller,
    InvalidInput,
    LoopSettings,
    QPError,
    Step,
    Strategy,
    Target,
    UnknownName,
    paper,
    solve,
    step,
    three_segment,
)
from ckik_qp.compiled.jit import HAVE_NUMBA
from ckik_qp.ik.compiled_step import CompiledStep, step_kernel
from ckik_qp.ik.control import CONTROL
from ckik_qp.ik.results import Failure

from .problems import TABLE3, random_configurations, target_of

STRATEGIES = solvers.available()
BOUNDARIES = ("limit", "reflect")


def _follow(controller: Controller, start, target, k: int) -> list:
    """``k`` controller steps from ``start``; the results."""
    out, q = [], np.asarray(start, dtype=float)
    for _ in range(k):
        r = controller.step(q, target)
        out.append(r)
        q = r.q
    return out


def _check_against_solve(
    robot, spec, start, target, settings, *, compiled: bool = True, k: int | None = None
) -> tuple[int, int]:
    """Step a controller along ``solve``'s first ``k`` iterations (all by default); compare every one.

    Returns the clips and reflections the controller reported.
    """
    res = solve(robot, solvers.create(spec), start, target, settings, compiled=compiled)
    k = res.iterations if k is None else min(k, res.iterations)
    steps = _follow(Controller(robot, spec, settings, compiled=compiled), start, target, k)
    tr = res.trace
    for i, r in enumerate(steps):
        assert r.ok
        np.testing.assert_array_equal(r.q, tr.q[i + 1], err_msg=f"q after update {i}")
        assert r.position_error == tr.position_error[i]
        assert r.orientation_error == tr.orientation_error[i]
        np.testing.assert_array_equal(r.clipped, tr.clamped[i])
        assert r.scale == tr.scale[i]
        if r.held is not None:
            np.testing.assert_array_equal(r.held, tr.held[i])
        assert r.converged is bool(tr.position_error[i] < 0.01 and tr.orientation_error[i] < 0.01)
    if res.converged and k == res.iterations:  # the loop stopped where the controller says it would have
        assert not any(r.converged for r in steps)
        assert Controller(robot, spec, settings, compiled=compiled).step(res.configuration, target).converged
    reflections = sum(r.reflections for r in steps)
    if k == res.iterations:
        assert reflections == res.reflections
    return sum(int(r.clipped.any()) for r in steps), reflections


@pytest.mark.parametrize("boundary", BOUNDARIES)
def test_controller_steps_are_the_loop_iterations_bit_for_bit(boundary: str) -> None:
    robot = paper()
    settings = LoopSettings(theta_boundary=boundary)
    clips = 0
    for name in STRATEGIES:
        for case in ("#1", "#2"):
            start, goal = TABLE3[case]
            clips += _check_against_solve(robot, name, start, target_of(robot, goal), settings)[0]
    assert clips > 0  # the guard's clamp is exercised (CRMRC on Table III relies on it)


@pytest.mark.parametrize("name", STRATEGIES)
def test_controller_reflects_at_the_chart_boundary_as_the_loop_does(name: str) -> None:
    robot = paper()
    settings = LoopSettings(theta_boundary="reflect")
    starts = random_configurations(robot, 6, seed=3)
    starts[:, 2] = 0.0  # straight first segment: steps cross theta1 = 0
    goals = random_configurations(robot, 6, seed=4)
    reflections = 0
    for start, goal in zip(starts, goals, strict=True):
        reflections += _check_against_solve(robot, name, start, Target.from_configuration(robot, goal), settings)[1]
    assert reflections > 0


@pytest.mark.parametrize("name", STRATEGIES)
def test_controller_follows_the_loop_on_random_pairs_of_the_three_segment_robot(name: str) -> None:
    robot = three_segment()
    starts = random_configurations(robot, 3, seed=11)
    goals = random_configurations(robot, 3, seed=12)
    for start, goal in zip(starts, goals, strict=True):
        _check_against_solve(robot, name, start, Target.from_configuration(robot, goal), LoopSettings(), k=500)


@pytest.mark.parametrize("name", STRATEGIES)
def test_the_python_path_of_the_controller_is_the_python_loop(name: str) -> None:
    robot = paper()
    start, goal = TABLE3["#1"]
    _check_against_solve(robot, name, start, target_of(robot, goal), LoopSettings(), compiled=False, k=60)


def test_a_strategy_without_a_compiled_step_runs_through_compute() -> None:
    robot = paper()
    start, goal = TABLE3["#2"]
    spec = {"name": "hqp", "backend": "osqp"}
    assert solvers.create(spec).compiled_step() is None
    _check_against_solve(robot, spec, start, target_of(robot, goal), LoopSettings(), k=30)


def test_reset_starts_the_warm_state_afresh() -> None:
    robot = paper()
    start, goal = TABLE3["#1"]
    target = target_of(robot, goal)
    c = Controller(robot, "hqp")
    first = [r.q for r in _follow(c, start, target, 50)]
    c.reset()
    again = [r.q for r in _follow(c, start, target, 50)]
    np.testing.assert_array_equal(np.array(first), np.array(again))


def test_one_shot_step_is_the_first_controller_step_and_takes_specs_instances_and_configurations() -> None:
    robot = paper()
    start, goal = TABLE3["#1"]
    target = target_of(robot, goal)
    expected = Controller(robot, "drm").step(start, target)
    for strategy in ("drm", {"name": "drm"}, solvers.create("drm")):
        for tgt in (target, goal, np.array(goal)):
            r = step(robot, strategy, start, tgt)
            np.testing.assert_array_equal(r.q, expected.q)
            np.testing.assert_array_equal(r.qd, expected.qd)
    r = step(robot, {"name": "crmrc", "damping": 1e-2}, start, target)
    assert not np.array_equal(r.qd, Controller(robot, "crmrc").step(start, target).qd)


def test_a_controller_reads_a_new_target_and_any_array_layout() -> None:
    robot = paper()
    start, goal = TABLE3["#1"]
    c = Controller(robot, "drm")
    a = c.step(start, target_of(robot, goal))
    b = c.step(start, target_of(robot, TABLE3["#2"][1]))
    assert not np.array_equal(a.qd, b.qd)  # the second target was read, not the cached first one
    wide = np.zeros(2 * robot.n)
    wide[::2] = start  # a strided view
    t = target_of(robot, goal)
    transposed = Target(t.position, np.asfortranarray(t.rotation))
    frozen = np.array(start)
    frozen.flags.writeable = False
    for q in (wide[::2], list(start), tuple(start), frozen):
        r = Controller(robot, "drm").step(q, transposed)
        np.testing.assert_array_equal(r.qd, a.qd)


@pytest.mark.parametrize("compiled", [True, False])
def test_results_do_not_alias_each_other_or_the_controller(compiled: bool) -> None:
    from ckik_qp.ik.control import ROWS

    robot = paper()
    start, goal = TABLE3["#1"]
    target = target_of(robot, goal)
    c = Controller(robot, "crmrc", compiled=compiled)
    results, saved, q = [], [], np.array(start)
    for _ in range(2 * ROWS + 3):  # across new blocks of output rows
        r = c.step(q, target)
        results.append(r)
        saved.append((r.q.copy(), r.qd.copy(), r.clipped.copy(), None if r.held is None else r.held.copy()))
        q = r.q
    for r, (q_, qd_, clipped_, held_) in zip(results, saved, strict=True):
        np.testing.assert_array_equal(r.q, q_)
        np.testing.assert_array_equal(r.qd, qd_)
        np.testing.assert_array_equal(r.clipped, clipped_)
        if held_ is not None:
            np.testing.assert_array_equal(r.held, held_)
    assert sum(bool(r.clipped.any()) for r in results) > 0  # CRMRC clamps here: the masks are exercised


def test_bad_inputs_are_clear_errors() -> None:
    robot = paper()
    start, goal = TABLE3["#1"]
    target = target_of(robot, goal)
    c = Controller(robot, "drm")
    with pytest.raises(InvalidInput, match=r"q: .*a list of 6 real numbers \(got length 5\)"):
        c.step(start[:5], target)
    with pytest.raises(InvalidInput, match=r"q\[1\]: .*a finite real number"):
        c.step([62.0, math.nan, 1.4, 1.9, 2.0, -1.0], target)
    outside = np.array(start)
    outside[2] = -0.5  # theta1 below its lower limit 0
    with pytest.raises(InvalidInput, match=r"q\[2\] \(theta1\).*within the limits \[0, "):
        c.step(outside, target)
    with pytest.raises(InvalidInput, match=r"target: .*a ckik_qp.Target or a configuration of 6 values"):
        c.step(start, "home")
    with pytest.raises(InvalidInput, match=r"target: .*a list of 6 real numbers \(got length 2\)"):
        c.step(start, [1.0, 2.0])
    with pytest.raises(UnknownName, match=r"strategy.*'nope'.*drm"):
        Controller(robot, "nope")
    with pytest.raises(InvalidInput, match=r"robot.*a ckik_qp.Robot"):
        Controller("paper", "drm")  # type: ignore[arg-type]
    with pytest.raises(InvalidInput, match=r"settings.*LoopSettings"):
        Controller(robot, "drm", {"dt": 1e-3})  # type: ignore[arg-type]


class _Failing(Strategy):
    """A Python strategy whose QP fails on its third call."""

    name = "test-failing"

    def __init__(self, *, damping: float = 1e-6) -> None:
        super().__init__(damping=damping)
        self.calls = 0

    def compute(self, problem):
        self.calls += 1
        if self.calls == 3:
            raise QPError("test backend", "infeasible", "level 1")
        return Step(np.full(problem.n, 1e-3), held=None, status="fine")


class _NaN(Strategy):
    name = "test-nan"

    def compute(self, problem):
        return Step(np.full(problem.n, math.nan))


def test_a_failed_step_applies_no_update_and_says_why() -> None:
    robot = paper()
    start, goal = TABLE3["#1"]
    target = target_of(robot, goal)
    c = Controller(robot, _Failing())
    r1, r2, r3 = _follow(c, start, target, 3)
    assert r1.ok and r1.status == "fine" and r1.held is None
    assert not r3.ok and r3.failure is Failure.QP_FAILED and "infeasible" in r3.status
    np.testing.assert_array_equal(r3.q, r2.q)  # no update
    np.testing.assert_array_equal(r3.qd, np.zeros(robot.n))
    n = Controller(robot, _NaN()).step(start, target)
    assert n.failure is Failure.NON_FINITE
    np.testing.assert_array_equal(n.q, start)


@step_kernel()
def _fail_at_once(q, J, v, w, lower, upper, qd_max, dt, params, state, ws, qd, held):
    state[0] = -1.0
    for i in range(qd.shape[0]):
        qd[i] = 1.0
        held[i] = False
    return 1.0


class _CompiledFailing(Strategy):
    name = "test-compiled-failing"

    def compiled_step(self):
        return CompiledStep(_fail_at_once, ())


def test_a_failed_compiled_step_applies_no_update() -> None:
    robot = paper()
    start, goal = TABLE3["#1"]
    r = Controller(robot, _CompiledFailing()).step(start, target_of(robot, goal))
    assert r.failure is Failure.QP_FAILED
    np.testing.assert_array_equal(r.q, start)
    np.testing.assert_array_equal(r.qd, np.zeros(robot.n))


@pytest.mark.skipif(not HAVE_NUMBA, reason="the compiled iteration needs numba")
def test_the_control_kernels_are_precompilable() -> None:
    from ckik_qp.compiled.precompile import importable, resolve

    assert resolve(CONTROL.name) is CONTROL
    assert importable(CONTROL)
    CONTROL.compile()
    assert CONTROL.is_cached()
