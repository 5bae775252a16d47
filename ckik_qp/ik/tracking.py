"""Tracking a moving target, one IK iteration per control period.

The paper's motivation is real-time teleoperation: the operator's pose command
moves, and the IK has one iteration per control period ``dt`` to follow it. At
period ``k`` the loop of :mod:`ckik_qp.ik.loop` takes one update towards the target
pose of that period (the commanded twist of eq. 5 with the saturated form, so a
small error is corrected in one period). Metrics per run:

* tracking error over time: position ``eps_p(t_k)`` (mm) and orientation
  ``eps_R(t_k)`` (rad), their maxima and RMS over all periods;
* limit contacts: periods in which a variable was held at a limit by the
  strategy (DRM's dropped variables, the QP's active bounds) or clipped by the
  loop's guard (CRMRC);
* time per period, microseconds (wall time of the update, not asserted anywhere).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ckik_qp import validation as val
from ckik_qp.exceptions import InvalidInput
from ckik_qp.ik.loop import run_one, trace_of
from ckik_qp.ik.results import Failure, Trace, failure_of
from ckik_qp.ik.settings import LoopSettings
from ckik_qp.ik.strategy import Strategy
from ckik_qp.model.paths import Trajectory
from ckik_qp.model.robot import Robot


@dataclass(frozen=True)
class TrackingResult:
    """Outcome of tracking one trajectory with one strategy.

    Attributes:
        strategy: Strategy name.
        parameters: Strategy parameters.
        periods: Control periods run (updates applied).
        completed: Whether every period ran (no numerical or QP failure).
        failure: Why it stopped early, ``None`` if it completed.
        status: Last strategy/backend status.
        max_position_error: mm.
        rms_position_error: mm.
        max_orientation_error: rad.
        rms_orientation_error: rad.
        final_position_error: mm, at the last period.
        limit_contact_periods: Periods with a held or clipped variable.
        clamped_periods: Periods in which the loop's guard clipped a variable.
        time_per_period_us: Wall time per update, microseconds.
        trace: The full history (times are ``k dt``).
    """

    strategy: str
    parameters: dict[str, Any]
    periods: int
    completed: bool
    failure: Failure | None
    status: str
    max_position_error: float
    rms_position_error: float
    max_orientation_error: float
    rms_orientation_error: float
    final_position_error: float
    limit_contact_periods: int
    clamped_periods: int
    time_per_period_us: float
    trace: Trace

    def record(self) -> dict[str, Any]:
        """Flat JSON-friendly summary (no trace)."""
        return {
            "strategy": self.strategy,
            "parameters": dict(self.parameters),
            "periods": self.periods,
            "completed": self.completed,
            "failure": self.failure.value if self.failure else None,
            "status": self.status,
            "max_position_error": self.max_position_error,
            "rms_position_error": self.rms_position_error,
            "max_orientation_error": self.max_orientation_error,
            "rms_orientation_error": self.rms_orientation_error,
            "final_position_error": self.final_position_error,
            "limit_contact_periods": self.limit_contact_periods,
            "clamped_periods": self.clamped_periods,
            "time_per_period_us": self.time_per_period_us,
        }


def track(
    robot: Robot,
    strategy: Strategy,
    start: ArrayLike,
    trajectory: Trajectory,
    settings: LoopSettings | None = None,
    *,
    compiled: bool = True,
) -> TrackingResult:
    """Follow ``trajectory`` from ``start``, one update per control period.

    Args:
        robot: The manipulator.
        strategy: The strategy (reset first).
        start: Start configuration (mm, rad) within the limits.
        trajectory: Target poses sampled at the settings' ``dt``.
        settings: Loop settings; ``dt`` must equal the trajectory's sample period
            (``None``: the strategy's :meth:`~ckik_qp.ik.strategy.Strategy.loop_settings`).
        compiled: Run the strategy's compiled step when it has one (``False``: its ``compute``).
    """
    val.instance("robot", robot, Robot, "a ckik_qp.Robot")
    val.instance("strategy", strategy, Strategy, "a ckik_qp.Strategy (e.g. solvers.create('drm'))")
    val.instance(
        "trajectory", trajectory, Trajectory, "a ckik_qp.model.paths.Trajectory (paths.line, circle, from_samples)"
    )
    if settings is not None:
        val.instance("settings", settings, LoopSettings, "LoopSettings")
    cfg = settings if settings is not None else strategy.loop_settings()
    q0 = robot.check_configuration(start, "start")
    period = float(trajectory.times[1] - trajectory.times[0])
    if abs(period - cfg.dt) > 1e-12 * max(1.0, cfg.dt):
        raise InvalidInput("trajectory", f"sampled every {period:g} s", f"samples every settings.dt = {cfg.dt:g} s")
    run = run_one(
        robot,
        strategy,
        q0,
        trajectory.positions,
        trajectory.rotations,
        cfg,
        record_trace=True,
        follow=True,
        compiled=compiled,
    )
    trace = trace_of(run)
    ep, er = trace.position_error, trace.orientation_error
    contact = trace.held.any(axis=1) | trace.clamped.any(axis=1)
    k = int(run.setup.trials.updates[0])
    failure = failure_of(int(run.setup.trials.outcome[0]), follow=True)
    return TrackingResult(
        strategy=strategy.name,
        parameters=strategy.parameters(),
        periods=k,
        completed=failure is None and k == trajectory.times.shape[0] - 1,
        failure=failure,
        status=run.status[0],
        max_position_error=float(np.max(ep)),
        rms_position_error=float(np.sqrt(np.mean(ep**2))),
        max_orientation_error=float(np.max(er)),
        rms_orientation_error=float(np.sqrt(np.mean(er**2))),
        final_position_error=float(ep[-1]),
        limit_contact_periods=int(contact.sum()),
        clamped_periods=int(trace.clamped.any(axis=1).sum()),
        time_per_period_us=1e6 * run.wall_time_s / max(k, 1),
        trace=trace,
    )
