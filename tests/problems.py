"""Shared test problems: robots, configurations, the Table III cases, step problems."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ckik_qp import Robot, Segment, StepProblem, Target, forward_and_jacobian, one_segment, paper, three_segment

ROBOTS: dict[str, Robot] = {"one_segment": one_segment(), "paper": paper(), "three_segment": three_segment()}

#: Delicate bending angles (rad): 0 and tiny values, where the closed forms of ``sin t / t`` and
#: ``(1 - cos t)/t`` cancel catastrophically, and both sides of the series switch at
#: ``ckik_qp.model.arc.SERIES_BELOW = 0.5``.
DELICATE_THETAS = (0.0, 1e-9, 1e-6, 1e-3, 0.1, 0.4999, 0.5, 0.5001)

TABLE3 = {
    "#1": (
        [62.7827, 0.4484, 1.4036, 1.9846, 2.0943, -1.0885],
        [74.0130, 0.0147, 1.0412, 1.4377, 2.0389, 1.7679],
    ),
    "#2": (
        [29.0030, -1.0068, 1.3054, -1.3332, 2.0943, -1.5215],
        [41.8520, -1.0461, 1.5276, -1.3863, 2.0940, -1.5534],
    ),
}


def random_configurations(robot: Robot, count: int, seed: int = 0) -> np.ndarray:
    """Random configurations within the limits (angles without limits in [-pi, pi])."""
    rng = np.random.default_rng(seed)
    lo = np.where(np.isfinite(robot.lower), robot.lower, -math.pi)
    hi = np.where(np.isfinite(robot.upper), robot.upper, math.pi)
    return rng.uniform(lo, hi, size=(count, robot.n))


def special_configurations(robot: Robot, seed: int = 1) -> np.ndarray:
    """Configurations with every bending angle at a delicate value or at a limit."""
    base = random_configurations(robot, 1, seed)[0]
    out = []
    for t in range(robot.n_segments):
        i = 2 + 2 * t
        for th in (*DELICATE_THETAS, robot.lower[i], robot.upper[i]):
            q = base.copy()
            q[i] = th
            out.append(q)
    q = base.copy()
    q[2::2] = 0.0  # straight manipulator
    out.append(q)
    q = base.copy()
    q[0] = robot.lower[0]
    out.append(q)
    q[0] = robot.upper[0]
    out.append(q.copy())
    return np.array(out)


def planar_robot_square() -> Robot:
    """A one-segment robot (4 DoF) used where a simple, different geometry helps."""
    return Robot(segments=(Segment(50.0, (0.0, 2.0)),), gripper=10.0, name="test")


def step_problem(robot: Robot, q: np.ndarray, v: np.ndarray, w: np.ndarray, dt: float = 1e-3) -> StepProblem:
    """The step problem the loop would build at ``q`` for a commanded twist."""
    kin = forward_and_jacobian(robot, q)
    return StepProblem.for_robot(
        robot, np.asarray(q, float), kin.jacobian, np.asarray(v, float), np.asarray(w, float), dt
    )


def interior_problem(seed: int = 3, speed: float = 1e-3) -> StepProblem:
    """Paper robot well inside its limits with a small twist: no bound is active."""
    robot = paper()
    q = np.array([75.0, 0.3, 0.7, 0.4, 1.0, -0.8])
    rng = np.random.default_rng(seed)
    return step_problem(robot, q, speed * rng.normal(size=3), speed * rng.normal(size=3) / 50)


def target_of(robot: Robot, q: list[float]) -> Target:
    """Target pose of a configuration."""
    return Target.from_configuration(robot, q)


def midrange_problem(robot: Robot, seed: int = 0, speed: float = 1.0) -> StepProblem:
    """Every bounded variable exactly at mid-range (``dH/dq = 0`` of Chan and Dubey), a random twist.

    ``(lower + upper) / 2`` is exact in floating point for the presets' limits, so
    ``2 q - upper - lower`` is exactly 0. Unbounded angles are random in [-pi, pi].
    """
    rng = np.random.default_rng(seed)
    q = random_configurations(robot, 1, seed)[0]
    bounded = np.isfinite(robot.lower) & np.isfinite(robot.upper)
    q[bounded] = (robot.lower[bounded] + robot.upper[bounded]) / 2
    return step_problem(robot, q, speed * rng.normal(size=3), speed * rng.normal(size=3) / 50)


def limit_problem(
    robot: Robot, seed: int, at_limit: int = 2, near_limit: int = 1, v_lim: float = 100.0, w_lim: float = math.pi / 2
) -> StepProblem:
    """A configuration with some bounded variables at a limit and a large twist.

    ``at_limit`` bounded variables sit exactly on a limit (lower or upper at random),
    ``near_limit`` others within ``1e-5`` of one (so that ``(q_max - q)/dt`` is a
    small active bound), the rest are random within the limits; the twist has the
    loop's largest magnitudes ``v_lim`` (mm/s) and ``w_lim`` (rad/s) in random
    directions, which is usually infeasible within the velocity box.
    """
    rng = np.random.default_rng(seed)
    q = random_configurations(robot, 1, seed + 1000)[0]
    bounded = np.flatnonzero(np.isfinite(robot.lower) & np.isfinite(robot.upper))
    chosen = rng.permutation(bounded)
    for k, i in enumerate(chosen[: at_limit + near_limit]):
        upper_side = rng.uniform() < 0.5
        q[i] = robot.upper[i] if upper_side else robot.lower[i]
        if k >= at_limit:
            q[i] += -1e-5 if upper_side else 1e-5
    v = rng.normal(size=3)
    w = rng.normal(size=3)
    return step_problem(robot, q, v_lim * v / np.linalg.norm(v), w_lim * w / np.linalg.norm(w))


def _twist_problem(robot: Robot, q: list[float], qd_wanted: list[float]) -> StepProblem:
    """The step problem whose commanded twist is ``J(q) qd_wanted`` (what ``qd_wanted`` would do)."""
    qa = np.asarray(q, float)
    J = forward_and_jacobian(robot, qa).jacobian
    x = J @ np.asarray(qd_wanted, float)
    return step_problem(robot, qa, x[:3], x[3:])


def qp_problems() -> dict[str, StepProblem]:
    """Shared QP test problems (paper robot; mm, rad, s; dt = 1 ms).

    Each twist is ``J qd_wanted`` for a chosen joint velocity, so the unconstrained
    answer is known (``J`` is square and non-singular at these configurations):

    * ``interior``: well inside every limit, slow; no bound is active.
    * ``one_bound``: ``theta1`` exactly at its upper limit and pushed outward.
    * ``several_bounds``: ``theta1`` and ``theta2`` at their upper limits, both pushed outward.
    * ``velocity_bound``: inside the limits, ``theta1`` asked for 3 rad/s (> pi/2).
    * ``unreachable``: ``L0``, ``theta1``, ``theta2`` at their upper limits, all pushed
      outward: the remaining angles cannot produce the commanded linear velocity.
    * ``redundant_interior``: the three-segment robot (n = 8) inside its limits, slow.
    """
    robot = paper()
    th1, th2 = float(robot.upper[2]), float(robot.upper[4])
    slow = [5.0, 0.1, -0.2, 0.15, 0.1, -0.05]
    r3 = three_segment()
    q3 = [60.0, 0.2, 0.5, 0.3, 0.6, -0.4, 0.7, 1.1]
    return {
        "interior": _twist_problem(robot, [75.0, 0.3, 0.7, 0.4, 1.0, -0.8], slow),
        "one_bound": _twist_problem(robot, [75.0, 0.3, th1, 0.4, 1.0, -0.8], [5.0, 0.1, 0.5, 0.15, 0.1, -0.05]),
        "several_bounds": _twist_problem(robot, [75.0, 0.3, th1, 0.4, th2, -0.8], [5.0, 0.1, 0.5, 0.15, 0.4, -0.05]),
        "velocity_bound": _twist_problem(robot, [75.0, 0.3, 0.7, 0.4, 1.0, -0.8], [5.0, 0.1, 3.0, 0.15, 0.1, -0.05]),
        "unreachable": _twist_problem(robot, [150.0, 0.3, th1, 0.4, th2, -0.8], [50.0, 0.0, 1.0, 0.0, 1.0, 0.0]),
        "redundant_interior": _twist_problem(r3, q3, [4.0, 0.1, -0.2, 0.15, 0.1, -0.05, 0.2, 0.1]),
    }


def near_limit_pairs(robot: Robot, count: int, seed: int = 0) -> tuple[np.ndarray, list[Target]]:
    """Starts with one bend exactly at a limit and targets a short way off.

    Each start is random within the limits with one ``theta_t`` set to its lower or upper
    limit; its goal configuration moves every variable by up to 20 mm / 0.4 rad (clipped
    into the limits), so a good part of the runs converge within a few hundred iterations
    (with SNS and WLN a third to a half within 400) while others run into the limits.
    """
    rng = np.random.default_rng(seed)
    starts = random_configurations(robot, count, seed=seed)
    goals = []
    for q in starts:
        i = 2 + 2 * int(rng.integers(robot.n_segments))
        q[i] = robot.upper[i] if rng.uniform() < 0.5 else robot.lower[i]
        step = np.where(robot.prismatic, 20.0, 0.4) * rng.uniform(-1.0, 1.0, robot.n)
        goals.append(Target.from_configuration(robot, np.clip(q + step, robot.lower, robot.upper)))
    return starts, goals


def random_pairs_half_at_limit(robot: Robot, count: int, seed: int) -> tuple[np.ndarray, list[Target]]:
    """Random start/goal pairs within the limits, half of the starts with a bend exactly at a limit."""
    starts = random_configurations(robot, count, seed=seed)
    goals = random_configurations(robot, count, seed=seed + 1)
    rng = np.random.default_rng(seed)
    for q in starts[: count // 2]:
        i = 2 + 2 * rng.integers(robot.n_segments)
        q[i] = robot.upper[i] if rng.uniform() < 0.5 else robot.lower[i]
    return starts, [Target.from_configuration(robot, g) for g in goals]


def assert_batch_trial_equals_single(batch: Any, i: int, single: Any) -> None:
    """Trial ``i`` of a :class:`~ckik_qp.ik.batch.BatchResult` has the single-trial loop's outcome, bit for bit."""
    assert batch.converged[i] == single.converged
    assert batch.iterations[i] == single.iterations
    assert batch.failure[i] == single.failure
    np.testing.assert_array_equal(batch.configuration[i], single.configuration)
    assert batch.position_error[i] == single.position_error
    assert batch.orientation_error[i] == single.orientation_error
    assert batch.divergence[i] == single.divergence
    assert batch.limit_violations[i] == single.limit_violations
    assert batch.max_limit_violation[i] == single.max_limit_violation
