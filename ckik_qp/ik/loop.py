"""The single-trial IK run (Fig. 2, eq. 6 / eq. 13): :func:`solve`.

Each iteration: forward kinematics and Jacobian at the current configuration,
pose error (eq. 4); stop if both thresholds hold; otherwise the commanded twist
(eq. 5), the strategy's joint velocity, the update ``q + dt qd`` and, as a last
guard, clipping into the position limits. The guard is what *clamped* RMRC relies
on; for DRM and the QP it must never change anything, and every change it makes
is counted in :attr:`~ckik_qp.ik.results.IKResult.limit_violations`.

:func:`solve` is a batch of one of :func:`ckik_qp.ik.engine.run_trials`: a
strategy with a compiled step runs the compiled loop (the single-trial cost is
the compiled cost), any other strategy the Python loop; the rules are those of
:mod:`ckik_qp.ik.rules` either way.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ckik_qp import validation as val
from ckik_qp.ik import rules
from ckik_qp.ik.engine import Outcome, run_trials
from ckik_qp.ik.results import IKResult, Trace, failure_of
from ckik_qp.ik.settings import LoopSettings
from ckik_qp.ik.strategy import Strategy
from ckik_qp.model.robot import Robot
from ckik_qp.model.task import Target
from ckik_qp.validation import FloatArray


def run_one(
    robot: Robot,
    strategy: Strategy,
    q0: FloatArray,
    target_positions: FloatArray,
    target_rotations: FloatArray,
    cfg: LoopSettings,
    *,
    record_trace: bool,
    follow: bool = False,
    compiled: bool = True,
) -> Outcome:
    """One trial from the validated ``q0`` towards ``K`` targets (``(K, 3)``, ``(K, 3, 3)``).

    ``follow=False``: towards target 0 until both thresholds hold, a failure, or
    ``max_iterations``. ``follow=True``: one update per target (``K - 1`` in
    all), never stopping at the thresholds, no stall check.
    """
    return run_trials(
        robot,
        lambda: strategy,
        q0[None],
        target_positions[None],
        target_rotations[None],
        cfg,
        follow=follow,
        record=record_trace,
        compiled=compiled,
        first=strategy,
    )


def trace_of(outcome: Outcome, b: int = 0) -> Trace:
    """The :class:`~ckik_qp.ik.results.Trace` of trial ``b`` of a recorded run."""
    h = outcome.setup.history
    k = int(outcome.setup.trials.updates[b])
    return Trace(
        h.q[b, : k + 1].copy(),
        h.position_error[b, : k + 1].copy(),
        h.orientation_error[b, : k + 1].copy(),
        h.held[b, :k].copy(),
        h.clamped[b, :k].copy(),
        h.scale[b, :k].copy(),
    )


def solve(
    robot: Robot,
    strategy: Strategy,
    start: ArrayLike,
    target: Target,
    settings: LoopSettings | None = None,
    *,
    record_trace: bool = True,
    compiled: bool = True,
) -> IKResult:
    """Run the IK loop from ``start`` towards ``target``.

    Args:
        robot: The manipulator.
        strategy: The IK strategy (``reset`` is called first on the Python path).
        start: Start configuration (mm, rad), within the limits.
        target: Target pose.
        settings: Loop settings (``None``: the strategy's
            :meth:`~ckik_qp.ik.strategy.Strategy.loop_settings`, the defaults of Sec. IV
            with its :attr:`~ckik_qp.ik.strategy.Strategy.loop_defaults` over them).
        record_trace: Keep the full history in :attr:`IKResult.trace`.
        compiled: Run the strategy's compiled step when it has one (``False``:
            its :meth:`~ckik_qp.ik.strategy.Strategy.compute`, through the Python loop).

    Returns:
        The result; failures are reported in it, never raised (bad *input*
        raises :class:`~ckik_qp.exceptions.InvalidInput` before the loop starts):
        a non-finite pose error, Jacobian, twist or update, a ``LinAlgError`` or
        ``FloatingPointError`` from the strategy, or a malformed :class:`Step`
        (:func:`~ckik_qp.ik.engine.malformed_step`) end the run with
        ``non_finite``; a failed step (a :class:`~ckik_qp.exceptions.QPError`
        from ``compute``, a negative status from a compiled step) ends it with
        ``qp_failed`` and the solver's status. Any other exception raised by a
        strategy is a bug in it and propagates (a sweep records it as
        ``failure = "error"``).
    """
    val.instance("robot", robot, Robot, "a ckik_qp.Robot")
    val.instance("strategy", strategy, Strategy, "a ckik_qp.Strategy (e.g. solvers.create('drm'))")
    val.instance("target", target, Target, "a ckik_qp.Target")
    if settings is not None:
        val.instance("settings", settings, LoopSettings, "LoopSettings")
    cfg = settings if settings is not None else strategy.loop_settings()
    q0 = robot.check_configuration(start, "start")
    out = run_one(
        robot,
        strategy,
        q0,
        target.position[None],
        target.rotation[None],
        cfg,
        record_trace=record_trace,
        compiled=compiled,
    )
    tr = out.setup.trials
    code = int(tr.outcome[0])
    k = int(tr.updates[0])
    return IKResult(
        strategy=strategy.name,
        parameters=strategy.parameters(),
        start=np.asarray(start, dtype=float),
        target=target,
        converged=code == rules.CONVERGED,
        iterations=k,
        configuration=tr.q[0].copy(),
        position_error=float(tr.position_error[0]),
        orientation_error=float(tr.orientation_error[0]),
        divergence=float(tr.divergence[0]),
        limit_violations=int(tr.limit_violations[0]),
        max_limit_violation=float(tr.max_limit_violation[0]),
        reflections=int(tr.reflections[0]),
        failure=failure_of(code),
        status=out.status[0],
        wall_time_s=out.wall_time_s,
        time_per_iteration_us=1e6 * out.wall_time_s / max(k, 1),
        trace=trace_of(out) if record_trace else None,
    )
