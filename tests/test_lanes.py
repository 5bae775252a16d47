"""The lanes engine (trials side by side in SIMD lanes) gives the compiled loop's outcomes, bit for bit."""

from __future__ import annotations

import math

import numpy as np
import pytest

import solvers
from ckik_qp import LoopSettings, Target, forward_and_jacobian
from ckik_qp.compiled.jit import HAVE_NUMBA
from ckik_qp.compiled.lanes import CAP
from ckik_qp.exceptions import InvalidInput
from ckik_qp.ik.batch import BatchResult, solve_batch
from ckik_qp.ik.compiled_step import CompiledStep
from ckik_qp.ik.engine import LANES_MIN_TRIALS, uses_lanes
from ckik_qp.ik.lanes import STATE_ROWS
from ckik_qp.ik.strategy import Strategy

from .problems import ROBOTS, near_limit_pairs, random_configurations, random_pairs_half_at_limit

pytestmark = pytest.mark.skipif(not HAVE_NUMBA, reason="the lanes engine is compiled code")

FIELDS = (
    "converged",
    "iterations",
    "configuration",
    "position_error",
    "orientation_error",
    "divergence",
    "limit_violations",
    "max_limit_violation",
    "reflections",
)

#: The registered strategies with a compiled step: each runs in the lanes engine, with its own lane
#: kernel or lane by lane (``defer_all``).
COMPILED = [n for n in solvers.available() if solvers.create(n).compiled_step() is not None]
#: Those whose step has a lane kernel of its own.
LANE_STRATEGIES = [n for n in COMPILED if solvers.create(n).compiled_step().lanes is not None]

SPECS = [
    *COMPILED,
    {"name": "crmrc", "scaling": False, "damping": 0.0},
    {"name": "drm", "damping": 0.0},
    {"name": "drm", "priority": "always", "damping": 1e-3},
]


def _bits(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a)
    return a.view(np.uint8) if a.dtype.kind == "f" else a


def assert_same_bits(loop: BatchResult, lanes: BatchResult) -> None:
    """Every per-trial outcome of the two runs is the same, floats compared by their bytes."""
    assert loop.engine == "loop" and lanes.engine == "lanes"
    for name in FIELDS:
        np.testing.assert_array_equal(_bits(getattr(loop, name)), _bits(getattr(lanes, name)), err_msg=name)
    assert loop.failure == lanes.failure
    assert loop.status == lanes.status


def run_both(spec, robot, starts, targets, settings) -> tuple[BatchResult, BatchResult]:
    make = lambda: solvers.create(spec)  # noqa: E731
    loop = solve_batch(robot, make, starts, targets, settings, engine="loop")
    lanes = solve_batch(robot, make, starts, targets, settings, engine="lanes")
    return loop, lanes


def uniform_pairs(robot, count: int, seed: int) -> tuple[np.ndarray, list[Target]]:
    starts = random_configurations(robot, count, seed)
    goals = random_configurations(robot, count, seed + 1)
    return starts, [Target.from_configuration(robot, g) for g in goals]


@pytest.mark.parametrize("spec", SPECS)
def test_uniform_pairs_more_than_one_lanes_array(spec):
    robot = ROBOTS["paper"]
    # Uniform pairs (which mostly run to the last iteration) mixed with near-limit pairs (which mostly
    # converge, after different numbers of iterations): lanes end at different times and are refilled.
    starts, targets = uniform_pairs(robot, CAP + 37, seed=11)
    s2, t2 = near_limit_pairs(robot, CAP + 19, seed=12)
    order = np.random.default_rng(13).permutation(len(starts) + len(s2))
    starts = np.vstack([starts, s2])[order]
    targets = [(targets + t2)[i] for i in order]
    loop, lanes = run_both(spec, robot, starts, targets, LoopSettings(max_iterations=600))
    assert_same_bits(loop, lanes)
    assert 0 < lanes.converged.sum() < len(starts)


@pytest.mark.parametrize("boundary", ["limit", "reflect"])
@pytest.mark.parametrize("spec", SPECS)
def test_near_limit_pairs_and_theta_boundary(spec, boundary):
    robot = ROBOTS["paper"]
    starts, targets = near_limit_pairs(robot, 60, seed=21)
    s2, t2 = random_pairs_half_at_limit(robot, 60, seed=22)
    starts = np.vstack([starts, s2])
    targets = targets + t2
    starts[::3, 2] = 0.0  # straight first segments: a vanishing delta column, reflections
    settings = LoopSettings(max_iterations=800, theta_boundary=boundary)
    loop, lanes = run_both(spec, robot, starts, targets, settings)
    assert_same_bits(loop, lanes)
    assert lanes.limit_violations.sum() > 0 or spec != "crmrc"
    if boundary == "reflect":
        assert lanes.reflections.sum() > 0


def test_stall_constant_twist_and_rotations_near_pi():
    robot = ROBOTS["paper"]
    starts = random_configurations(robot, 40, seed=31)
    targets = []
    for i, q in enumerate(starts):
        kin = forward_and_jacobian(robot, q)
        axis = np.array([math.cos(i), math.sin(i), 0.3])
        axis /= np.linalg.norm(axis)
        angle = math.pi - 1e-3 * (i % 5)  # log(R_t R^T) on its branch near pi
        K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        rot = np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K
        targets.append(Target(kin.position + 5.0, rot @ kin.rotation))
    for spec in ("crmrc", "drm"):
        for settings in (
            LoopSettings(max_iterations=300, stall_iterations=5, stall_step=1e-3),
            LoopSettings(max_iterations=300, twist="constant"),
        ):
            loop, lanes = run_both(spec, robot, starts, targets, settings)
            assert_same_bits(loop, lanes)


def test_unsupported_runs_go_to_the_compiled_loop():
    robot = ROBOTS["three_segment"]
    starts, targets = uniform_pairs(robot, 4, seed=41)
    res = solve_batch(robot, lambda: solvers.create("drm"), starts, targets, LoopSettings(max_iterations=50))
    assert res.engine == "loop"
    res = solve_batch(
        ROBOTS["paper"],
        lambda: solvers.create("hqp"),
        *uniform_pairs(ROBOTS["paper"], 2, 42),
        LoopSettings(max_iterations=5),
    )
    assert res.engine == "loop"  # fewer than LANES_MIN_TRIALS trials


def test_every_compiled_strategys_state_fits_the_lanes_and_a_larger_one_goes_to_the_loop():
    paper = ROBOTS["paper"]
    for name in COMPILED:
        step = solvers.create(name).compiled_step()
        entries = step.kernel.state_entries(paper.n)
        assert uses_lanes(paper, step, entries, follow=False, record=False), name
    step = solvers.create("drm").compiled_step()
    assert uses_lanes(paper, step, STATE_ROWS, follow=False, record=False)
    assert not uses_lanes(paper, step, STATE_ROWS + 1, follow=False, record=False)


@pytest.mark.parametrize("name", LANE_STRATEGIES)
def test_a_lane_kernel_deferring_every_lane_gives_the_same_bits(name, monkeypatch):
    """The engine's scalar path (``defer_all``) on steps that have lane kernels of their own."""
    robot = ROBOTS["paper"]
    starts, targets = uniform_pairs(robot, CAP + 9, seed=45)
    settings = LoopSettings(max_iterations=400, theta_boundary="reflect")
    own = solve_batch(robot, lambda: solvers.create(name), starts, targets, settings, engine="lanes")

    def deferring() -> Strategy:
        strategy = solvers.create(name)
        step = strategy.compiled_step()
        monkeypatch.setattr(strategy, "compiled_step", lambda: CompiledStep(step.kernel, step.params))
        return strategy

    deferred = solve_batch(robot, deferring, starts, targets, settings, engine="lanes")
    assert deferred.engine == "lanes"
    loop = solve_batch(robot, deferring, starts, targets, settings, engine="loop")
    assert_same_bits(loop, deferred)
    for field in FIELDS:
        np.testing.assert_array_equal(_bits(getattr(own, field)), _bits(getattr(deferred, field)), err_msg=field)


@pytest.mark.parametrize("count", [1, CAP, CAP + 1])
def test_batch_sizes_at_the_lanes_capacity(count):
    robot = ROBOTS["paper"]
    starts, targets = near_limit_pairs(robot, count, seed=51)
    for spec in ("crmrc", "drm"):
        loop, lanes = run_both(spec, robot, starts, targets, LoopSettings(max_iterations=400))
        assert_same_bits(loop, lanes)


def test_auto_takes_the_lanes_engine_from_lanes_min_trials_on():
    robot = ROBOTS["paper"]
    starts, targets = uniform_pairs(robot, LANES_MIN_TRIALS, seed=61)
    settings = LoopSettings(max_iterations=50)
    for name in COMPILED:
        make = lambda name=name: solvers.create(name)  # noqa: E731
        few = solve_batch(robot, make, starts[: LANES_MIN_TRIALS - 1], targets[: LANES_MIN_TRIALS - 1], settings)
        enough = solve_batch(robot, make, starts, targets, settings)
        assert (few.engine, enough.engine) == ("loop", "lanes")


def test_an_unknown_engine_is_refused_by_name():
    robot = ROBOTS["paper"]
    starts, targets = uniform_pairs(robot, 2, seed=62)
    with pytest.raises(InvalidInput, match=r"engine.*'simd'.*one of auto, loop, lanes"):
        solve_batch(robot, lambda: solvers.create("drm"), starts, targets, engine="simd")
