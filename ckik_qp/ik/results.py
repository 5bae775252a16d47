"""The typed results of IK runs: why a run failed, its trace, its record.

:data:`FAILURES` is the one table from the outcome codes of
:mod:`ckik_qp.ik.rules` to :class:`Failure`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ckik_qp.ik import rules
from ckik_qp.model.task import Target
from ckik_qp.validation import BoolArray, FloatArray


class Failure(StrEnum):
    """Why a run did not converge."""

    MAX_ITERATIONS = "max_iterations"  #: thresholds not met within ``max_iterations``
    STALLED = "stalled"  #: no variable moved for ``stall_iterations`` updates
    QP_FAILED = "qp_failed"  #: the QP backend returned no usable solution
    NON_FINITE = "non_finite"  #: NaN/inf in the Jacobian, error or velocity


@dataclass(frozen=True)
class Trace:
    """Per-iteration history of one run (index 0 is the start).

    Attributes:
        q: ``(k+1, n)`` configurations (mm, rad).
        position_error: ``(k+1,)`` ``eps_p`` in mm.
        orientation_error: ``(k+1,)`` ``eps_R`` in rad.
        held: ``(k, n)`` variables the strategy held at a limit in each update.
        clamped: ``(k, n)`` variables the loop's guard had to clip in each update.
        scale: ``(k,)`` uniform scaling coefficient applied in each update.
    """

    q: FloatArray
    position_error: FloatArray
    orientation_error: FloatArray
    held: BoolArray
    clamped: BoolArray
    scale: FloatArray

    def time(self, dt: float) -> FloatArray:
        """Simulated time of every entry, s."""
        return np.arange(self.q.shape[0], dtype=float) * dt


@dataclass(frozen=True)
class IKResult:
    """Outcome of one IK run .

    Attributes:
        strategy: Strategy name.
        parameters: The strategy's parameters.
        start: Start configuration.
        target: Target pose.
        converged: Both thresholds met.
        iterations: Updates applied (0 if the start already meets the thresholds).
        configuration: Final configuration.
        position_error: Final ``eps_p``, mm.
        orientation_error: Final ``eps_R``, rad.
        divergence: Largest rise of ``eps_p`` above its running minimum, mm.
        limit_violations: Updates in which the guard had to clip (before clamping,
            the configuration was outside its limits).
        max_limit_violation: Largest distance clipped by the guard (mm or rad).
        reflections: ``theta`` reflections at the chart boundary (``theta_boundary:
            reflect``; always 0 otherwise).
        failure: Why it failed, ``None`` when converged.
        status: Last strategy/backend status text (e.g. the QP status on failure).
        wall_time_s: Wall time of the loop, s.
        time_per_iteration_us: ``wall_time_s / max(iterations, 1)`` in microseconds.
        trace: The full history, or ``None`` when not recorded.
    """

    strategy: str
    parameters: dict[str, Any]
    start: FloatArray
    target: Target
    converged: bool
    iterations: int
    configuration: FloatArray
    position_error: float
    orientation_error: float
    divergence: float
    limit_violations: int
    max_limit_violation: float
    reflections: int
    failure: Failure | None
    status: str
    wall_time_s: float
    time_per_iteration_us: float
    trace: Trace | None = field(default=None, repr=False)

    def record(self) -> dict[str, Any]:
        """Flat JSON-friendly summary (no trace)."""
        return {
            "strategy": self.strategy,
            "parameters": dict(self.parameters),
            "converged": self.converged,
            "iterations": self.iterations,
            "position_error": self.position_error,
            "orientation_error": self.orientation_error,
            "divergence": self.divergence,
            "limit_violations": self.limit_violations,
            "max_limit_violation": self.max_limit_violation,
            "reflections": self.reflections,
            "configuration": [float(x) for x in self.configuration],
            "start": [float(x) for x in self.start],
            "failure": self.failure.value if self.failure else None,
            "status": self.status,
            "wall_time_s": self.wall_time_s,
            "time_per_iteration_us": self.time_per_iteration_us,
        }


def largest_rise(errors: ArrayLike) -> float:
    """Largest rise of a sequence above its running minimum (0 if it never rises).

    Non-finite entries (a run that ended ``non_finite``) are treated as the
    batched engine treats them, comparison by comparison: a NaN never becomes the
    minimum and never counts as a rise, an infinite error after a finite one is an
    infinite rise, and ``inf - inf`` is no rise.
    """
    e = np.asarray(errors, dtype=float)
    if e.size == 0:
        return 0.0
    with np.errstate(invalid="ignore"):
        rise = e - np.fmin.accumulate(e)
    return float(np.max(np.where(np.isnan(rise), 0.0, rise)))


#: Outcome code (:mod:`ckik_qp.ik.rules`) -> failure; converged trials have none.
FAILURES: dict[int, Failure | None] = {
    rules.CONVERGED: None,
    rules.LAST: Failure.MAX_ITERATIONS,
    rules.STALLED: Failure.STALLED,
    rules.STEP_FAILED: Failure.QP_FAILED,
    rules.NON_FINITE: Failure.NON_FINITE,
    rules.RAISED: None,  # not an IK failure: the record is an error (BatchResult.errors)
}


def failure_of(code: int, *, follow: bool = False) -> Failure | None:
    """The failure of a trial that ended with outcome ``code`` (reaching the path's end is none when following)."""
    if follow and code == rules.LAST:
        return None
    return FAILURES[int(code)]
