"""Batched IK: many trials of one strategy configuration in one call, for sweeps.

All trials of a batch share the robot, the strategy (with its parameters) and the
loop settings; each has its own start and target. :func:`solve_batch` runs them
through :func:`ckik_qp.ik.engine.run_trials`, the same engine (same rules, same
compiled step, same order of floating-point operations) as the single-trial
:func:`ckik_qp.ik.loop.solve`, so a trial's outcome (converged, iterations,
final configuration, errors, divergence, clamps) equals the single-trial run's
bit for bit. A strategy with a compiled step runs the whole batch in one
compiled call; any other runs trial after trial through the Python loop, with a
fresh strategy instance per trial (so per-trial solver state such as QP warm
starts stays separate).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ckik_qp import validation as val
from ckik_qp.exceptions import InvalidInput
from ckik_qp.ik import rules
from ckik_qp.ik.engine import run_trials
from ckik_qp.ik.results import Failure, IKResult, failure_of
from ckik_qp.ik.settings import LoopSettings
from ckik_qp.ik.strategy import Strategy
from ckik_qp.model.robot import Robot
from ckik_qp.model.task import Target
from ckik_qp.validation import BoolArray, FloatArray


@dataclass(frozen=True)
class BatchResult:
    """Outcomes of a batch, one entry per trial (arrays with a leading trial axis).

    Attributes:
        converged: ``(B,)`` both thresholds met.
        iterations: ``(B,)`` updates applied.
        configuration: ``(B, n)`` final configurations.
        position_error: ``(B,)`` final ``eps_p``, mm.
        orientation_error: ``(B,)`` final ``eps_R``, rad.
        divergence: ``(B,)`` largest rise of ``eps_p`` above its running minimum, mm.
        limit_violations: ``(B,)`` updates in which the guard clipped.
        max_limit_violation: ``(B,)`` largest clipped distance.
        reflections: ``(B,)`` chart-boundary reflections (``theta_boundary: reflect``).
        failure: ``(B,)`` failure per trial (``None`` when converged).
        status: ``(B,)`` last strategy/backend status text.
        errors: ``(B,)`` ``None``, or ``"Type: message"`` of the exception a trial's strategy
            raised (a bug in it: that trial is not an IK outcome; the others still ran).
        wall_time_s: Wall time of the whole batch, s.
        time_per_trial_iteration_us: ``wall_time_s / sum(iterations)`` in microseconds.
        compiled: Whether the compiled path ran.
    """

    converged: BoolArray
    iterations: np.ndarray
    configuration: FloatArray
    position_error: FloatArray
    orientation_error: FloatArray
    divergence: FloatArray
    limit_violations: np.ndarray
    max_limit_violation: FloatArray
    reflections: np.ndarray
    failure: tuple[Failure | None, ...]
    status: tuple[str, ...]
    errors: tuple[str | None, ...]
    wall_time_s: float
    time_per_trial_iteration_us: float
    compiled: bool
    #: The driver that ran: ``"lanes"``, ``"loop"`` or ``"python"`` (:attr:`ckik_qp.ik.engine.Outcome.engine`).
    engine: str = "loop"

    def __len__(self) -> int:
        return int(self.converged.shape[0])

    def results(self, strategy: Strategy, starts: ArrayLike, targets: Sequence[Target]) -> list[IKResult]:
        """Per-trial :class:`~ckik_qp.ik.loop.IKResult` (no trace), with the batch's time split evenly."""
        S = np.asarray(starts, dtype=float)
        out = []
        for i in range(len(self)):
            it = int(self.iterations[i])
            out.append(
                IKResult(
                    strategy=strategy.name,
                    parameters=strategy.parameters(),
                    start=S[i].copy(),
                    target=targets[i],
                    converged=bool(self.converged[i]),
                    iterations=it,
                    configuration=self.configuration[i].copy(),
                    position_error=float(self.position_error[i]),
                    orientation_error=float(self.orientation_error[i]),
                    divergence=float(self.divergence[i]),
                    limit_violations=int(self.limit_violations[i]),
                    max_limit_violation=float(self.max_limit_violation[i]),
                    reflections=int(self.reflections[i]),
                    failure=self.failure[i],
                    status=self.status[i],
                    wall_time_s=self.time_per_trial_iteration_us * 1e-6 * it,
                    time_per_iteration_us=self.time_per_trial_iteration_us,
                    trace=None,
                )
            )
        return out


def _targets_arrays(targets: Sequence[Target], B: int) -> tuple[FloatArray, FloatArray]:
    if not isinstance(targets, Sequence):
        raise InvalidInput("targets", targets, f"a list of {B} ckik_qp.Target, one per start")
    if len(targets) != B:
        raise InvalidInput("targets", f"{len(targets)} targets", f"one target per start ({B})")
    for i, t in enumerate(targets):
        val.instance(f"targets[{i}]", t, Target, "a ckik_qp.Target")
    P = np.ascontiguousarray(np.array([t.position for t in targets], dtype=float).reshape(B, 3))
    R = np.ascontiguousarray(np.array([t.rotation for t in targets], dtype=float).reshape(B, 3, 3))
    return P, R


def solve_batch(
    robot: Robot,
    make_strategy: Callable[[], Strategy],
    starts: ArrayLike,
    targets: Sequence[Target],
    settings: LoopSettings | None = None,
    *,
    compiled: bool = True,
    engine: str = "auto",
) -> BatchResult:
    """Run the IK loop for every (start, target) pair.

    Args:
        robot: The manipulator.
        make_strategy: Returns a fresh strategy (called once per trial on the
            Python path, once in all on the compiled path).
        starts: ``(B, n)`` start configurations within the limits.
        targets: ``B`` target poses.
        settings: Loop settings (``None``: the strategy's
            :meth:`~ckik_qp.ik.strategy.Strategy.loop_settings`).
        compiled: Use the compiled step when the strategy has one.
        engine: ``"auto"``, ``"loop"`` or ``"lanes"`` (:func:`ckik_qp.ik.engine.run_trials`):
            whether a compiled strategy runs in the lanes engine (``"auto"``: from
            :data:`~ckik_qp.ik.engine.LANES_MIN_TRIALS` trials on); both give the same bits.

    Returns:
        The per-trial outcomes; they equal :func:`ckik_qp.ik.loop.solve`'s.
    """
    val.instance("robot", robot, Robot, "a ckik_qp.Robot")
    if not callable(make_strategy):
        raise InvalidInput("make_strategy", make_strategy, "a function returning a fresh Strategy (e.g. solvers.DRM)")
    if settings is not None:
        val.instance("settings", settings, LoopSettings, "LoopSettings")
    try:
        S = np.asarray(starts, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInput("starts", starts, f"an array of shape (B, {robot.n})") from None
    if S.ndim != 2 or S.shape[1] != robot.n:
        raise InvalidInput("starts", getattr(S, "shape", S), f"an array of shape (B, {robot.n})")
    B = S.shape[0]
    for i in range(B):
        robot.check_configuration(S[i], f"starts[{i}]")
    P_t, R_t = _targets_arrays(targets, B)
    first = make_strategy()
    val.instance("make_strategy()", first, Strategy, "a ckik_qp.Strategy")
    cfg = settings if settings is not None else first.loop_settings()
    out = run_trials(
        robot,
        make_strategy,
        S,
        P_t[:, None],
        R_t[:, None],
        cfg,
        compiled=compiled,
        first=first,
        isolate=True,
        engine=engine,
    )
    tr = out.setup.trials
    total = int(tr.updates.sum())
    return BatchResult(
        converged=tr.outcome == rules.CONVERGED,
        iterations=tr.updates,
        configuration=tr.q,
        position_error=tr.position_error,
        orientation_error=tr.orientation_error,
        divergence=tr.divergence,
        limit_violations=tr.limit_violations,
        max_limit_violation=tr.max_limit_violation,
        reflections=tr.reflections,
        failure=tuple(failure_of(int(c)) for c in tr.outcome),
        status=tuple(out.status),
        errors=tuple(out.errors),
        wall_time_s=out.wall_time_s,
        time_per_trial_iteration_us=1e6 * out.wall_time_s / max(total, 1),
        compiled=out.compiled,
        engine=out.engine,
    )


__all__ = ["BatchResult", "solve_batch"]
