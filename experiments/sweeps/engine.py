"""The sweep engine: the function a worker runs on one chunk of trials.

A :class:`Job` is a chunk of trials that share one grid point and one strategy
(same robot, same loop settings, same strategy parameters), so an engine may run
them one ``solve`` after the other (:func:`run_chunk`) or in one batch
(:func:`run_batch`, the default).
An engine is any function ``engine(job: Job) -> list[TrialRow]`` that returns one
row per trial of the job, in any order, and never raises for a failing trial:
an exception while running a trial becomes a row with ``failure = "error"`` and
the exception's type and message as ``status``. Jobs and rows are plain picklable
data, so engines run in local worker processes and on Dask workers alike.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ckik_qp.ik.batch import solve_batch
from ckik_qp.ik.loop import IKResult, solve
from ckik_qp.ik.settings import LoopSettings
from ckik_qp.model.robot import Robot
from experiments.config.cases import StrategySpec
from experiments.sweeps.samplers import Pair
from experiments.sweeps.store import TrialRow


@dataclass(frozen=True)
class TrialInput:
    """One trial of a job.

    Attributes:
        key: The row key, ``"{sweep}/{trial}/{grid_point}/{label}"``.
        trial: Pair index.
        pair: Start configuration and target.
    """

    key: str
    trial: int
    pair: Pair


@dataclass(frozen=True)
class Job:
    """A chunk of trials sharing one grid point and one strategy.

    Attributes:
        sweep: Sweep name.
        grid_point: Grid point index.
        grid: Full grid key -> value applied (the keys that apply to this strategy).
        robot: The manipulator.
        settings: Loop settings at this grid point.
        strategy: Strategy label, name and parameters at this grid point.
        sampler: Sampler kind (recorded in the rows).
        seed: Sweep seed (recorded in the rows).
        trials: The trials to run.
    """

    sweep: str
    grid_point: int
    grid: Mapping[str, Any]
    robot: Robot
    settings: LoopSettings
    strategy: StrategySpec
    sampler: str
    seed: int
    trials: tuple[TrialInput, ...]

    def split(self) -> list[Job]:
        """One job per trial (used to isolate a trial that brings its worker down)."""
        return [replace(self, trials=(t,)) for t in self.trials]


def result_row(job: Job, t: TrialInput, res: IKResult) -> TrialRow:
    """The stored row of a finished IK run."""
    return TrialRow(
        **_inputs(job, t),
        parameters=dict(res.parameters),
        converged=bool(res.converged),
        iterations=int(res.iterations),
        position_error=float(res.position_error),
        orientation_error=float(res.orientation_error),
        divergence=float(res.divergence),
        limit_violations=int(res.limit_violations),
        max_limit_violation=float(res.max_limit_violation),
        failure=res.failure.value if res.failure is not None else None,
        status=str(res.status),
        final_configuration=[float(x) for x in res.configuration],
        wall_time_s=float(res.wall_time_s),
        time_per_iteration_us=float(res.time_per_iteration_us),
    )


def error_row(job: Job, t: TrialInput, reason: str, wall_time_s: float = math.nan) -> TrialRow:
    """The stored row of a trial that raised (or whose worker died): ``failure = "error"``.

    Args:
        job: The job the trial belongs to.
        t: The trial.
        reason: ``"ExceptionType: message"``.
        wall_time_s: Time until the failure, s (NaN if unknown).
    """
    try:
        parameters = job.strategy.build(job.settings).parameters()
    except Exception:  # the strategy itself may be what failed
        parameters = dict(job.strategy.params)
    return TrialRow(
        **_inputs(job, t),
        parameters=parameters,
        converged=False,
        iterations=0,
        position_error=math.nan,
        orientation_error=math.nan,
        divergence=math.nan,
        limit_violations=0,
        max_limit_violation=0.0,
        failure="error",
        status=reason,
        final_configuration=None,
        wall_time_s=wall_time_s,
        time_per_iteration_us=math.nan,
    )


def _inputs(job: Job, t: TrialInput) -> dict[str, Any]:
    p = t.pair
    return {
        "key": t.key,
        "sweep": job.sweep,
        "trial": t.trial,
        "grid_point": job.grid_point,
        "strategy": job.strategy.label,
        "strategy_name": job.strategy.name,
        "settings": job.settings.to_mapping(),
        "grid": dict(job.grid),
        "robot": job.robot.name,
        "sampler": job.sampler,
        "seed": job.seed,
        "pair": p.name,
        "start": [float(x) for x in p.start],
        "target_position": [float(x) for x in p.target.position],
        "target_rotation": [[float(x) for x in r] for r in p.target.rotation],
        "target_configuration": None if p.target_configuration is None else [float(x) for x in p.target_configuration],
    }


def describe_exception(e: BaseException) -> str:
    """``"ExceptionType: message"`` (the ``status`` of an error row)."""
    text = str(e)
    return f"{type(e).__name__}: {text}" if text else type(e).__name__


def run_chunk(job: Job) -> list[TrialRow]:
    """Run every trial of ``job`` with :func:`ckik_qp.ik.loop.solve`, one after the other.

    Each trial gets a fresh strategy instance (``solve`` also calls its
    ``reset``) and runs without a trace. Any exception raised while building the
    strategy or running the loop is caught and recorded as that trial's
    ``failure = "error"`` row; the other trials of the chunk still run.
    """
    rows: list[TrialRow] = []
    for t in job.trials:
        t0 = time.perf_counter()
        try:
            strategy = job.strategy.build(job.settings)
            res = solve(job.robot, strategy, t.pair.start, t.pair.target, job.settings, record_trace=False)
        except Exception as e:
            rows.append(error_row(job, t, describe_exception(e), time.perf_counter() - t0))
            continue
        rows.append(result_row(job, t, res))
    return rows


def run_batch(job: Job) -> list[TrialRow]:
    """Run every trial of ``job`` in one call of :func:`ckik_qp.ik.batch.solve_batch`.

    The default engine of ``ckik sweep``. Strategies with a compiled step run
    the whole chunk in one compiled call; others run trial after trial through
    the Python loop, one strategy instance per trial. Outcomes equal
    :func:`run_chunk`'s (a test compares them); each row's
    ``time_per_iteration_us`` is the chunk's time per trial-iteration and its
    ``wall_time_s`` that times the row's iterations.

    Nothing is rerun or hidden: a trial whose start is invalid, or whose
    strategy raised, becomes an error row and the others run; if the strategy cannot be built, or the batch engine
    itself raises, every trial of the chunk becomes an error row whose status
    names the exception (``"batch engine: Type: message"``), and a
    :class:`RuntimeWarning` says so.
    """
    if not job.trials:
        return []
    rows: dict[int, TrialRow] = {}
    runnable: list[TrialInput] = []
    for i, t in enumerate(job.trials):
        try:
            job.robot.check_configuration(t.pair.start, "start")
        except Exception as e:
            rows[i] = error_row(job, t, describe_exception(e))
            continue
        runnable.append(t)
    if runnable:
        t0 = time.perf_counter()
        try:
            strategy = job.strategy.build(job.settings)
            starts = np.array([t.pair.start for t in runnable], dtype=float)
            targets = [t.pair.target for t in runnable]
            batch = solve_batch(job.robot, lambda: job.strategy.build(job.settings), starts, targets, job.settings)
            results = batch.results(strategy, starts, targets)
            done = [
                result_row(job, t, res) if err is None else error_row(job, t, err)
                for t, res, err in zip(runnable, results, batch.errors, strict=True)
            ]
        except Exception as e:
            reason = f"batch engine: {describe_exception(e)}"
            warnings.warn(
                f"sweep {job.sweep!r}, grid point {job.grid_point}, strategy {job.strategy.label!r}: {reason}; "
                f"{len(runnable)} trials stored as errors",
                RuntimeWarning,
                stacklevel=2,
            )
            wall = time.perf_counter() - t0
            done = [error_row(job, t, reason, wall) for t in runnable]
        index = {id(t): i for i, t in enumerate(job.trials)}
        for t, row in zip(runnable, done, strict=True):
            rows[index[id(t)]] = row
    return [rows[i] for i in range(len(job.trials))]


#: Engines selectable with ``ckik sweep --engine``.
ENGINES: dict[str, Any] = {"batch": run_batch, "loop": run_chunk}
