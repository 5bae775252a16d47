"""Failure taxonomy of a sweep (``ckik failures``): every non-converged row in exactly one class.

Each row of a sweep store that did not converge is put in the **first** class
of :data:`RULES` whose rule holds (units mm and rad; tolerances are the row's
own ``settings``):

==========================  ==========================================================================
class                       rule
==========================  ==========================================================================
``qp_failed``               the loop ended with ``failure = 'qp_failed'`` (the strategy's step or QP failed)
``non_finite``              ``failure = 'non_finite'`` (NaN/inf in the Jacobian, error, twist or velocity)
``error``                   ``failure = 'error'``: the trial raised, no IK outcome
``theta_zero``              ``theta_boundary: limit`` and a ``theta_t`` whose lower limit is 0 ended
                            within :data:`AT_LIMIT_RELATIVE_TOLERANCE` of its range from 0
``at_limit``                a bounded variable (``L0``, ``theta_t``) ended within that tolerance of one of
                            the limits the strategies see (:func:`ckik_qp.ik.engine.step_limits`)
``orientation_starved``     ``eps_p < position_tolerance`` (the loop's own test) but ``eps_R`` is not
``needs_rerun``             ``failure = 'max_iterations'`` and no trajectory (run without ``--rerun``)
``still_improving``         ``max_iterations``; over the last :data:`TAIL_FRACTION` of the run the best
                            position error fell by at least :data:`IMPROVING_EFFICIENCY` of what the
                            commanded twist asked for (``min(v_lim dt, eps_p)`` per update, eq. 5)
``local_minimum``           ``max_iterations``, not improving, ``eps_p`` above
                            :data:`LOCAL_MINIMUM_FACTOR` x ``position_tolerance``
``near_tolerance``          ``max_iterations``, not improving, ``eps_p`` within that factor
``stalled``                 ``failure = 'stalled'`` and none of the above
==========================  ==========================================================================

The classes say where and why a run ended; a run whose position error rose more
than :data:`DIVERGENCE_MM` above its running minimum on the way (the stored
``divergence``) is also flagged *diverged*, whatever its class: a CRMRC run can
diverge and then end at a limit. The trajectory classes re-run the trial with a
trace (:func:`rerun`); the re-run must reproduce the stored outcome bit for bit,
else :class:`RerunMismatch` is raised.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path
from typing import Any

import numpy as np

from ckik_qp.exceptions import CkikError, InvalidInput, UnknownName
from ckik_qp.ik.engine import step_limits
from ckik_qp.ik.loop import solve
from ckik_qp.ik.results import IKResult, Trace
from ckik_qp.ik.settings import LoopSettings, ThetaBoundary
from ckik_qp.model.robot import Robot
from ckik_qp.model.task import Target
from experiments.config.cases import StrategySpec, build_settings
from experiments.reports.sweep import DEFAULT_DIVERGENCE_MM, default_by, plain_value
from experiments.reports.tables import markdown_table
from experiments.sweeps.store import COLUMNS, Store, TrialRow

#: A bounded variable is at a limit when it is within this fraction of its range (``upper - lower``) of
#: the limit. At Sec. IV's settings one full-speed update moves ``L0`` by 0.1 mm (6.7e-4 of its 150 mm)
#: and a bend by 1.57e-3 rad (1e-3 of theta1's range, 7.5e-4 of theta2's), so a variable a strategy stopped
#: one update short of its limit counts as at it: DRM freezes a variable *before* the step that would
#: cross, and WLN slows a variable down as it approaches.
AT_LIMIT_RELATIVE_TOLERANCE = 1e-3
#: The trajectory rules look at the last this fraction of the run's updates (1000 of 10 000: 1 s at 1 ms).
TAIL_FRACTION = 0.1
#: Still improving: over the tail, the best position error fell by at least this fraction of the approach the
#: commanded twist asked for, ``min(v_lim dt, eps_p)`` per update (eq. 5, saturated: 0.1 mm per update far
#: from the target at Sec. IV). 1 % is 1 mm/s far from the target; a run bouncing at a clamp or creeping
#: along a held variable makes a few thousandths of that.
IMPROVING_EFFICIENCY = 0.01
#: A position error that stopped improving above this many times ``position_tolerance`` (0.1 mm at Sec. IV)
#: is a local minimum; below it the run could not settle (``near_tolerance``).
LOCAL_MINIMUM_FACTOR = 10.0
#: Flag *diverged*: the stored ``divergence`` (largest rise of ``eps_p`` above its running minimum) exceeds
#: this many mm (``ckik table``'s default).
DIVERGENCE_MM = DEFAULT_DIVERGENCE_MM
#: A trajectory row's detail names the variables the loop's guard clipped, or the strategy held, in at least
#: this fraction of the tail's updates.
TAIL_CONTACT_FRACTION = 0.1


class FailureClass(StrEnum):
    """The classes of the taxonomy, in the order their rules are tried (:data:`RULES`)."""

    QP_FAILED = "qp_failed"
    NON_FINITE = "non_finite"
    ERROR = "error"
    THETA_ZERO = "theta_zero"
    AT_LIMIT = "at_limit"
    ORIENTATION_STARVED = "orientation_starved"
    NEEDS_RERUN = "needs_rerun"
    STILL_IMPROVING = "still_improving"
    LOCAL_MINIMUM = "local_minimum"
    NEAR_TOLERANCE = "near_tolerance"
    STALLED = "stalled"

    @property
    def heading(self) -> str:
        """The column heading of the class in the Markdown table."""
        return TITLES[self]


#: Column headings of the classes.
TITLES: dict[FailureClass, str] = {
    FailureClass.QP_FAILED: "QP failure",
    FailureClass.NON_FINITE: "non-finite",
    FailureClass.ERROR: "error",
    FailureClass.THETA_ZERO: "theta = 0",
    FailureClass.AT_LIMIT: "at a limit",
    FailureClass.ORIENTATION_STARVED: "orientation starved",
    FailureClass.NEEDS_RERUN: "max_iterations (needs --rerun)",
    FailureClass.STILL_IMPROVING: "still improving",
    FailureClass.LOCAL_MINIMUM: "position local minimum",
    FailureClass.NEAR_TOLERANCE: "stuck near tolerance",
    FailureClass.STALLED: "stalled",
}


@dataclass(frozen=True)
class FailedTrial(TrialRow):
    """A stored row that did not converge (:class:`~experiments.sweeps.store.TrialRow`), as the rules read it.

    Attributes:
        loop_settings: The row's ``settings`` as validated :class:`~ckik_qp.ik.settings.LoopSettings`.

    Raises:
        InvalidInput: The row converged, or its settings are not valid loop settings.
    """

    loop_settings: LoopSettings = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.converged or self.failure is None:
            raise InvalidInput(f"rows[{self.key}].converged", True, "a row that did not converge")
        object.__setattr__(self, "loop_settings", build_settings(self.settings, f"rows[{self.key}].settings"))

    @classmethod
    def from_row(cls, row: Mapping[str, Any]) -> FailedTrial:
        """The trial of a row of :func:`experiments.sweeps.store.load_trials` (a mapping of at least its columns)."""
        return cls(**{c: row[c] for c in COLUMNS})

    @property
    def diverged(self) -> bool:
        """Whether the position error rose more than :data:`DIVERGENCE_MM` above its running minimum."""
        return bool(self.divergence > DIVERGENCE_MM)


@dataclass(frozen=True)
class Verdict:
    """A rule's decision.

    Attributes:
        failure_class: The class.
        detail: Where or how (``"theta1 = 0"``, ``"L0 upper, theta2 upper"``, a QP status); ``""`` if none.
        evidence: Numbers the rule decided on (trajectory rules: tail length, drop of the best error,
            the approach commanded over the tail and the ratio of the two, contact fractions).
        limits: ``(index, "theta1 = 0" | "L0 upper" | ...)`` of every variable at a limit (``theta_zero``
            and ``at_limit``), in configuration order.
    """

    failure_class: FailureClass
    detail: str = ""
    evidence: Mapping[str, float] = field(default_factory=dict)
    limits: tuple[tuple[int, str], ...] = ()


#: A rule: the trial, its robot and its re-run trace (``None`` without ``--rerun``) -> a verdict or ``None``.
Rule = Callable[[FailedTrial, Robot, Trace | None], Verdict | None]


def limits_reached(robot: Robot, trial: FailedTrial) -> list[tuple[int, str]]:
    """``(index, "lower" | "upper")`` of every bounded variable of the final configuration at a limit.

    The limits are those the strategies see (:func:`ckik_qp.ik.engine.step_limits`: with
    ``theta_boundary: reflect`` a bend's lower limit 0 is no limit); a variable is at one when it is
    within :data:`AT_LIMIT_RELATIVE_TOLERANCE` times its range (``robot.upper - robot.lower``) of it.
    """
    if trial.final_configuration is None:
        return []
    q = np.asarray(trial.final_configuration, dtype=float)
    lower, _ = step_limits(robot, trial.loop_settings)
    out = []
    for i in np.flatnonzero(robot.bounded):
        tol = AT_LIMIT_RELATIVE_TOLERANCE * (robot.upper[i] - robot.lower[i])
        if abs(q[i] - lower[i]) <= tol:
            out.append((int(i), "lower"))
        elif abs(q[i] - robot.upper[i]) <= tol:
            out.append((int(i), "upper"))
    return out


def _straight(robot: Robot, trial: FailedTrial, at: Iterable[tuple[int, str]]) -> list[int]:
    """The bends among ``at`` that sit at a lower limit of 0 under ``theta_boundary: limit``."""
    if trial.loop_settings.theta_boundary is not ThetaBoundary.LIMIT:
        return []
    return [i for i, side in at if side == "lower" and i >= 2 and i % 2 == 0 and robot.lower[i] == 0.0]


def _limit_verdict(cls: FailureClass, robot: Robot, trial: FailedTrial) -> Verdict:
    """A verdict naming every variable at a limit: ``theta1 = 0`` for a straight bend, else ``L0 upper``."""
    at = limits_reached(robot, trial)
    straight = _straight(robot, trial, at)
    limits = tuple((i, f"{robot.names[i]} = 0" if i in straight else f"{robot.names[i]} {side}") for i, side in at)
    return Verdict(cls, ", ".join(label for _, label in limits), limits=limits)


def qp_failure(trial: FailedTrial, robot: Robot, trace: Trace | None) -> Verdict | None:
    """``failure = 'qp_failed'``: the strategy's step (a QP) returned no usable solution; detail: its status."""
    return Verdict(FailureClass.QP_FAILED, trial.status) if trial.failure == "qp_failed" else None


def non_finite(trial: FailedTrial, robot: Robot, trace: Trace | None) -> Verdict | None:
    """``failure = 'non_finite'``: a NaN or inf in the Jacobian, error, twist or velocity, or a malformed step."""
    return Verdict(FailureClass.NON_FINITE, trial.status) if trial.failure == "non_finite" else None


def raised(trial: FailedTrial, robot: Robot, trace: Trace | None) -> Verdict | None:
    """``failure = 'error'``: the trial raised (no IK outcome); detail: the exception's type."""
    if trial.failure != "error":
        return None
    return Verdict(FailureClass.ERROR, trial.status.partition(":")[0])


def theta_zero(trial: FailedTrial, robot: Robot, trace: Trace | None) -> Verdict | None:
    """A bend ended straight at its hard lower limit 0 (``theta_boundary: limit``), where its ``delta`` is lost."""
    if _straight(robot, trial, limits_reached(robot, trial)):
        return _limit_verdict(FailureClass.THETA_ZERO, robot, trial)
    return None


def at_limit(trial: FailedTrial, robot: Robot, trace: Trace | None) -> Verdict | None:
    """A bounded variable ended at a limit; detail: which, and which side (``"L0 upper, theta2 upper"``)."""
    return _limit_verdict(FailureClass.AT_LIMIT, robot, trial) if limits_reached(robot, trial) else None


def orientation_starved(trial: FailedTrial, robot: Robot, trace: Trace | None) -> Verdict | None:
    """The position converged (the loop's test, ``eps_p < position_tolerance``) and the orientation did not."""
    if trial.position_error < trial.loop_settings.position_tolerance:
        return Verdict(FailureClass.ORIENTATION_STARVED)
    return None


def needs_rerun(trial: FailedTrial, robot: Robot, trace: Trace | None) -> Verdict | None:
    """``max_iterations`` without a trajectory: the rules below need one (``--rerun``)."""
    return Verdict(FailureClass.NEEDS_RERUN) if trial.failure == "max_iterations" and trace is None else None


@dataclass(frozen=True)
class TailEvidence:
    """What the last :data:`TAIL_FRACTION` of a re-run trajectory shows.

    Attributes:
        updates: Updates in the tail.
        position_drop: How much the best (running minimum) ``eps_p`` fell over the tail, mm.
        commanded: The approach the commanded twist asked for over the tail, ``sum min(v_lim dt, eps_p)``
            over its updates, mm.
        contacts: Variable name -> fraction of the tail's updates in which the guard clipped it or the
            strategy held it, for those at or above :data:`TAIL_CONTACT_FRACTION`.
    """

    updates: int
    position_drop: float
    commanded: float
    contacts: Mapping[str, float]

    @property
    def efficiency(self) -> float:
        """``position_drop / commanded`` (0 when nothing was commanded)."""
        return self.position_drop / self.commanded if self.commanded > 0 else 0.0

    def as_mapping(self) -> dict[str, float]:
        """The numbers, flat (``contact.theta2`` for each contact)."""
        out = {"tail_updates": float(self.updates), "position_drop_mm": self.position_drop}
        out.update(commanded_mm=self.commanded, efficiency=self.efficiency)
        out.update({f"contact.{k}": v for k, v in self.contacts.items()})
        return out

    @property
    def detail(self) -> str:
        """``"in contact: L0, theta2"``: the variables clipped or held in the tail, or ``""``."""
        return ("in contact: " + ", ".join(self.contacts)) if self.contacts else ""


def tail_evidence(trial: FailedTrial, robot: Robot, trace: Trace) -> TailEvidence:
    """The :class:`TailEvidence` of a trial's re-run trace."""
    k = trace.position_error.shape[0] - 1
    tail = min(k, max(1, math.ceil(TAIL_FRACTION * k)))
    best = np.fmin.accumulate(trace.position_error)
    drop = float(best[k - tail] - best[k]) if k > 0 else 0.0
    step = trial.loop_settings.v_lim * trial.loop_settings.dt
    commanded = float(np.minimum(step, trace.position_error[k - tail : k]).sum())
    touched = (trace.clamped[k - tail :] | trace.held[k - tail :]).mean(axis=0) if k > 0 else np.zeros(robot.n)
    contacts = {robot.names[i]: float(f) for i, f in enumerate(touched) if f >= TAIL_CONTACT_FRACTION}
    return TailEvidence(tail, drop, commanded, contacts)


def _trajectory_verdict(trial: FailedTrial, robot: Robot, trace: Trace, cls: FailureClass) -> Verdict:
    ev = tail_evidence(trial, robot, trace)
    return Verdict(cls, ev.detail, ev.as_mapping())


def _improving(trial: FailedTrial, robot: Robot, trace: Trace) -> bool:
    return tail_evidence(trial, robot, trace).efficiency >= IMPROVING_EFFICIENCY


def still_improving(trial: FailedTrial, robot: Robot, trace: Trace | None) -> Verdict | None:
    """``max_iterations`` while the position error was still falling.

    Over the last :data:`TAIL_FRACTION` of the run, the best ``eps_p`` fell by at least
    :data:`IMPROVING_EFFICIENCY` of the approach the commanded twist asked for. The best value, not the
    last, so that an error bouncing at a clamp does not count as progress. Only the position counts:
    every strategy puts it first (the priority methods move orientation only once the position is
    nearly reached), and a run whose position converged is ``orientation_starved``.
    """
    if trial.failure != "max_iterations" or trace is None or not _improving(trial, robot, trace):
        return None
    return _trajectory_verdict(trial, robot, trace, FailureClass.STILL_IMPROVING)


def local_minimum(trial: FailedTrial, robot: Robot, trace: Trace | None) -> Verdict | None:
    """``max_iterations``, not improving, with ``eps_p`` above :data:`LOCAL_MINIMUM_FACTOR` x tolerance."""
    if trial.failure != "max_iterations" or trace is None:
        return None
    if trial.position_error <= LOCAL_MINIMUM_FACTOR * trial.loop_settings.position_tolerance:
        return None
    return _trajectory_verdict(trial, robot, trace, FailureClass.LOCAL_MINIMUM)


def near_tolerance(trial: FailedTrial, robot: Robot, trace: Trace | None) -> Verdict | None:
    """``max_iterations``, not improving, within :data:`LOCAL_MINIMUM_FACTOR` x tolerance: it cannot settle."""
    if trial.failure != "max_iterations" or trace is None:
        return None
    return _trajectory_verdict(trial, robot, trace, FailureClass.NEAR_TOLERANCE)


def stalled(trial: FailedTrial, robot: Robot, trace: Trace | None) -> Verdict | None:
    """``failure = 'stalled'`` (no variable moved for ``stall_iterations`` updates) and no rule above held."""
    return Verdict(FailureClass.STALLED) if trial.failure == "stalled" else None


#: The decision rule: tried in this order, the first that returns a verdict decides.
RULES: tuple[tuple[FailureClass, Rule], ...] = (
    (FailureClass.QP_FAILED, qp_failure),
    (FailureClass.NON_FINITE, non_finite),
    (FailureClass.ERROR, raised),
    (FailureClass.THETA_ZERO, theta_zero),
    (FailureClass.AT_LIMIT, at_limit),
    (FailureClass.ORIENTATION_STARVED, orientation_starved),
    (FailureClass.NEEDS_RERUN, needs_rerun),
    (FailureClass.STILL_IMPROVING, still_improving),
    (FailureClass.LOCAL_MINIMUM, local_minimum),
    (FailureClass.NEAR_TOLERANCE, near_tolerance),
    (FailureClass.STALLED, stalled),
)


def classify(trial: FailedTrial, robot: Robot, trace: Trace | None = None) -> Verdict:
    """The verdict of the first rule of :data:`RULES` that holds for ``trial``.

    Args:
        trial: A non-converged row.
        robot: The sweep's robot.
        trace: The trial's re-run trace (:func:`rerun`), or ``None``.

    Raises:
        InvalidInput: The row's failure is none the rules know.
    """
    for _, rule in RULES:
        verdict = rule(trial, robot, trace)
        if verdict is not None:
            return verdict
    raise InvalidInput(
        f"rows[{trial.key}].failure", trial.failure, "one of 'max_iterations', 'stalled', 'qp_failed', ..."
    )


class RerunMismatch(CkikError):
    """A re-run with a trace did not reproduce a stored outcome bit for bit.

    Attributes:
        key: The row's key.
        fields: ``(column, stored, re-run)`` of every column that differs.
    """

    def __init__(self, key: str, fields: Sequence[tuple[str, Any, Any]]) -> None:
        self.key = key
        self.fields = tuple(fields)
        name, stored, again = self.fields[0]
        more = f" (and {len(self.fields) - 1} more columns)" if len(self.fields) > 1 else ""
        super().__init__(
            f"the re-run of {key!r} did not reproduce the stored outcome: {name}: stored {stored!r}, "
            f"re-run {again!r}{more}; the store was written by other code or on another machine: "
            "classify without --rerun"
        )


def _same(a: Any, b: Any) -> bool:
    """Equal bit for bit (NaN equals NaN; lists element by element)."""
    if isinstance(a, (list, tuple)) or isinstance(b, (list, tuple)):
        return (
            isinstance(a, (list, tuple))
            and isinstance(b, (list, tuple))
            and len(a) == len(b)
            and all(_same(x, y) for x, y in zip(a, b, strict=True))
        )
    if isinstance(a, float) and isinstance(b, float):
        return a == b or (math.isnan(a) and math.isnan(b))
    return bool(a == b)


def outcome_mismatches(trial: FailedTrial, result: IKResult) -> list[tuple[str, Any, Any]]:
    """``(column, stored, re-run)`` for every outcome column of ``trial`` that ``result`` does not equal exactly."""
    again = {
        "failure": result.failure.value if result.failure is not None else None,
        "iterations": int(result.iterations),
        "position_error": float(result.position_error),
        "orientation_error": float(result.orientation_error),
        "divergence": float(result.divergence),
        "limit_violations": int(result.limit_violations),
        "max_limit_violation": float(result.max_limit_violation),
        "status": str(result.status),
        "final_configuration": [float(x) for x in result.configuration],
    }
    stored = {name: getattr(trial, name) for name in again}
    return [(k, stored[k], v) for k, v in again.items() if not _same(stored[k], v)]


def rerun(trial: FailedTrial, robot: Robot) -> Trace:
    """Run the trial of a stored row again, with a trace, and check it gives the stored outcome.

    The strategy is rebuilt from the row's label, name and effective parameters, the settings are the
    row's, and :func:`ckik_qp.ik.loop.solve` runs it: the engine of the sweep's batches, in a batch of one
    (which gives the same bits as any batch).

    Raises:
        RerunMismatch: Any stored outcome column differs from the re-run's, even in the last bit.
    """
    strategy = StrategySpec(trial.strategy, trial.strategy_name, dict(trial.parameters)).build(trial.loop_settings)
    target = Target(np.array(trial.target_position), np.array(trial.target_rotation))
    result = solve(robot, strategy, trial.start, target, trial.loop_settings, record_trace=True)
    mismatches = outcome_mismatches(trial, result)
    if mismatches:
        raise RerunMismatch(trial.key, mismatches)
    assert result.trace is not None  # record_trace=True
    return result.trace


@dataclass(frozen=True)
class Classified:
    """One classified row.

    Attributes:
        key: The row's key.
        verdict: Its class, detail and evidence.
        diverged: The *diverged* flag (:data:`DIVERGENCE_MM`).
        rerun: Whether it was decided on a re-run trace.
    """

    key: str
    verdict: Verdict
    diverged: bool
    rerun: bool = False

    @property
    def failure_class(self) -> FailureClass:
        """The row's class."""
        return self.verdict.failure_class


@dataclass(frozen=True)
class FailureGroup:
    """The rows of one group (grid point and strategy label).

    Attributes:
        values: Grouping column -> value (``{"theta_boundary": "limit", "strategy": "hqp"}``).
        trials: Rows in the group, converged or not.
        rows: Its non-converged rows, classified, in key order.
    """

    values: Mapping[str, Any]
    trials: int
    rows: tuple[Classified, ...]

    def count(self, cls: FailureClass) -> int:
        """Rows of class ``cls``."""
        return sum(r.failure_class is cls for r in self.rows)

    def keys(self, cls: FailureClass) -> list[str]:
        """Keys of the rows of class ``cls``."""
        return [r.key for r in self.rows if r.failure_class is cls]

    @property
    def diverged(self) -> list[str]:
        """Keys of the rows flagged *diverged*."""
        return [r.key for r in self.rows if r.diverged]

    def limits(self) -> dict[tuple[int, str], int]:
        """``(index, "theta1 = 0" | "L0 upper" | ...)`` -> rows of the group that end there.

        Counts the ``theta_zero`` and ``at_limit`` rows; a row with two variables at limits counts for both.
        """
        out: dict[tuple[int, str], int] = {}
        for r in self.rows:
            for limit in r.verdict.limits:
                out[limit] = out.get(limit, 0) + 1
        return out


@dataclass(frozen=True)
class FailureReport:
    """The taxonomy of a sweep folder.

    Attributes:
        directory: The folder (or ``.sqlite`` file) read.
        sweeps: The sweeps covered.
        by: Grouping columns (the grid columns, then ``strategy``; ``sweep`` first when several).
        groups: One per group, grid points in order, strategies in run order.
        rerun: Whether ``--rerun`` was given.
        reran: Rows re-run with a trace (each reproduced its stored outcome).
        rerun_seconds: Wall time of those re-runs, s.
    """

    directory: str
    sweeps: tuple[str, ...]
    by: tuple[str, ...]
    groups: tuple[FailureGroup, ...]
    rerun: bool
    reran: int = 0
    rerun_seconds: float = 0.0

    @property
    def trials(self) -> int:
        """Rows covered."""
        return sum(g.trials for g in self.groups)

    @property
    def failures(self) -> int:
        """Non-converged rows covered."""
        return sum(len(g.rows) for g in self.groups)

    def present(self) -> list[FailureClass]:
        """The classes with at least one row, in rule order."""
        return [c for c in FailureClass if any(g.count(c) for g in self.groups)]

    def to_json(self) -> dict[str, Any]:
        """A JSON-friendly mapping: thresholds, classes, per group counts, keys and details, per row verdicts."""
        return {
            "directory": self.directory,
            "sweeps": list(self.sweeps),
            "by": list(self.by),
            "rerun": self.rerun,
            "reran": self.reran,
            "rerun_seconds": self.rerun_seconds,
            "trials": self.trials,
            "failures": self.failures,
            "thresholds": THRESHOLDS,
            "classes": [{"name": c.value, "title": c.heading} for c in FailureClass],
            "groups": [
                {
                    **{k: plain_value(v) for k, v in g.values.items()},
                    "trials": g.trials,
                    "failures": len(g.rows),
                    "counts": {c.value: g.count(c) for c in FailureClass},
                    "keys": {c.value: g.keys(c) for c in FailureClass},
                    "diverged": g.diverged,
                    "limits": {label: n for (_, label), n in sorted(g.limits().items())},
                }
                for g in self.groups
            ],
            "rows": [
                {
                    "key": r.key,
                    "class": r.failure_class.value,
                    "detail": r.verdict.detail,
                    "diverged": r.diverged,
                    "rerun": r.rerun,
                    "evidence": dict(r.verdict.evidence),
                }
                for g in self.groups
                for r in g.rows
            ],
        }


#: The thresholds of the rules, by name (printed in the JSON output).
THRESHOLDS: dict[str, float] = {
    "at_limit_relative_tolerance": AT_LIMIT_RELATIVE_TOLERANCE,
    "tail_fraction": TAIL_FRACTION,
    "improving_efficiency": IMPROVING_EFFICIENCY,
    "local_minimum_factor": LOCAL_MINIMUM_FACTOR,
    "divergence_mm": DIVERGENCE_MM,
    "tail_contact_fraction": TAIL_CONTACT_FRACTION,
}


def failure_report(
    directory: str | Path,
    labels: Sequence[str] | None = None,
    sweep: str | None = None,
    rerun_trials: bool = False,
) -> FailureReport:
    """Classify every non-converged row of a sweep folder.

    Args:
        directory: The ``--out`` folder of ``ckik sweep`` (or its ``.sqlite`` file).
        labels: Only these strategy labels (default: all).
        sweep: Only this sweep of the folder (default: all).
        rerun_trials: Re-run the rows whose class needs a trajectory (:func:`rerun`).

    Raises:
        InvalidInput: No store there, or no rows in it.
        UnknownName: ``sweep`` or a label is not in the store (the message lists those that are).
        RerunMismatch: A re-run did not reproduce its stored outcome.
    """
    with Store(directory, create=False) as store:
        infos = store.sweeps()
        if sweep is not None and sweep not in [s.name for s in infos]:
            raise UnknownName("--sweep", sweep, [s.name for s in infos], f"sweeps in {store.path}")
        df = store.frame(sweep)
    infos = [s for s in infos if sweep is None or s.name == sweep]
    if df.empty:
        raise InvalidInput("DIR", str(directory), "a sweep folder with at least one stored row")
    order: dict[str, int] = {}
    for info in infos:
        for label in info.strategies:
            order.setdefault(label, len(order))
    present = sorted(set(df["strategy"]), key=lambda s: (order.get(s, len(order)), s))
    for label in labels or ():
        if label not in present:
            raise UnknownName("--strategy", label, present, "strategy labels in the store")
    if labels:
        df = df[df["strategy"].isin(list(labels))]
    robots = {s.name: Robot.from_mapping(s.config["robot"], f"sweeps[{s.name}].robot") for s in infos}
    by = default_by(df, infos)
    trials = {str(r["key"]): FailedTrial.from_row(r) for r in df[~df["converged"]].to_dict("records")}
    verdicts = {k: classify(t, robots[t.sweep]) for k, t in trials.items()}
    todo = [k for k, v in verdicts.items() if v.failure_class is FailureClass.NEEDS_RERUN] if rerun_trials else []
    seconds = 0.0
    if todo:
        _precompile(trials[k] for k in todo)
        t0 = time.perf_counter()
        for k in todo:
            t = trials[k]
            verdicts[k] = classify(t, robots[t.sweep], rerun(t, robots[t.sweep]))
        seconds = time.perf_counter() - t0
    reran = set(todo)
    sweep_index = {s.name: i for i, s in enumerate(infos)}
    groups = []
    for values, g in df.groupby(by, sort=False, dropna=False):
        vals = values if isinstance(values, tuple) else (values,)
        first = g.iloc[0]
        rank = (sweep_index.get(first["sweep"], 0), int(g["grid_point"].min()), order.get(first["strategy"], 0))
        rows = tuple(Classified(k, verdicts[k], trials[k].diverged, k in reran) for k in g["key"] if str(k) in verdicts)
        groups.append((rank, FailureGroup(dict(zip(by, vals, strict=True)), len(g), rows)))
    groups.sort(key=lambda x: x[0])
    return FailureReport(
        directory=str(directory),
        sweeps=tuple(s.name for s in infos),
        by=tuple(by),
        groups=tuple(g for _, g in groups),
        rerun=rerun_trials,
        reran=len(todo),
        rerun_seconds=seconds,
    )


def _precompile(trials: Iterable[FailedTrial]) -> None:
    """Compile (in parallel, once) the kernels the re-runs of ``trials`` use, as the other commands do."""
    from ckik_qp.compiled.precompile import precompile
    from ckik_qp.ik.engine import kernels_of

    specs = {(t.strategy_name, repr(sorted(t.parameters.items()))): t for t in trials}
    precompile(
        kernels_of(
            StrategySpec(t.strategy, t.strategy_name, dict(t.parameters)).build(t.loop_settings) for t in specs.values()
        )
    )


def _value(v: Any) -> str:
    v = plain_value(v)
    if v is None:
        return "-"
    return f"{v:g}" if isinstance(v, float) else str(v)


def render_markdown(report: FailureReport, keys: bool = False) -> str:
    """The text of ``ckik failures``: the class table, the where table, and with ``keys`` the keys per class."""
    what = f"sweep {report.sweeps[0]}" if len(report.sweeps) == 1 else "sweeps " + ", ".join(report.sweeps)
    lines = [
        f"Failure taxonomy of {report.directory} ({what}): {report.failures} of {report.trials} trials did not "
        "converge. Each is counted in the first class whose rule holds (docs/sweeps.md); "
        f"diverged > {DIVERGENCE_MM:g} mm is a flag, not a class.",
        "",
    ]
    classes = report.present()
    header = [*report.by, "trials", "failures", *[c.heading for c in classes], f"diverged > {DIVERGENCE_MM:g} mm"]
    rows = [
        [
            *[_value(v) for v in g.values.values()],
            g.trials,
            len(g.rows),
            *[g.count(c) for c in classes],
            len(g.diverged),
        ]
        for g in report.groups
    ]
    lines.append(markdown_table(header, rows, ["l"] * len(report.by) + ["r"] * (len(header) - len(report.by))))
    limits = sorted({limit for g in report.groups for limit in g.limits()})
    if limits:
        lines += [
            "",
            "Which limits: rows of the theta = 0 and at-a-limit classes that end with each variable at each "
            "limit (a row with two variables at limits counts for both):",
            "",
        ]
        header = [*report.by, *[label for _, label in limits]]
        rows = [
            [*[_value(v) for v in g.values.values()], *[g.limits().get(x, 0) for x in limits]] for g in report.groups
        ]
        lines.append(markdown_table(header, rows, ["l"] * len(report.by) + ["r"] * len(limits)))
    if report.reran:
        lines += [
            "",
            f"Re-ran {report.reran} trials with traces in {report.rerun_seconds:.1f} s; each reproduced its "
            "stored outcome bit for bit.",
        ]
    elif not report.rerun and any(g.count(FailureClass.NEEDS_RERUN) for g in report.groups):
        lines += ["", "max_iterations rows that no static rule explains need their trajectory: add --rerun."]
    if keys:
        lines += ["", "Keys:", ""]
        for g in report.groups:
            name = ", ".join(_value(v) for v in g.values.values())
            for c in FailureClass:
                if g.count(c):
                    lines.append(f"* {name}, {c.heading} ({g.count(c)}): " + " ".join(g.keys(c)))
            if g.diverged:
                lines.append(f"* {name}, diverged ({len(g.diverged)}): " + " ".join(g.diverged))
    return "\n".join(lines)
