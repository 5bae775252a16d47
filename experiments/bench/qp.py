"""Per-iteration time of the hierarchical QP strategy per backend, on real IK runs.

Each backend runs the HQP strategy through the real loop on the cases of a case
file (by default the paper's Table III, ``experiments/configs/paper_table3.yaml``,
with its settings) through the Python driver (``solve(..., compiled=False)``), so
that every call of :meth:`~solvers.hqp.HQP.compute` is timed (the ``activeset``
backend's compiled step is the same kernel ``compute`` calls), and
the row reports the median and 90th percentile over the run, the backends' own
solve times per level (from ``Step.info``; none for ``activeset``, whose fused
step solves both levels in one compiled call), the loop's wall time per
iteration (FK, Jacobian and twist included) and how often level 2 fell back.
Each backend first runs 3 untimed iterations (loading compiled code and
libraries). A backend the strategy refuses at the given parameters (quadprog,
which needs a definite Hessian, at the default ``regularization`` 0) gets one
row per case with failure ``"refused"`` and the message as its status. Figures
depend on the machine and its load; no test asserts them.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ckik_qp.exceptions import InvalidInput
from ckik_qp.ik.loop import solve
from ckik_qp.ik.settings import LoopSettings
from ckik_qp.ik.strategy import Step, StepProblem, Strategy
from ckik_qp.qp import backend_class, check_backend, installed_backends
from experiments.config.cases import CaseFile, load_case_file
from experiments.reports.tables import markdown_table
from experiments.runner import config_path

TABLE3_CONFIG = "paper_table3.yaml"


@dataclass(frozen=True)
class QPBenchRow:
    """Timing of the HQP strategy with one backend on one case.

    Attributes:
        backend: QP backend name.
        case: Case name.
        iterations: Loop iterations (updates) of the run.
        converged: Whether the run converged.
        failure: The loop's failure reason, ``None`` when converged; ``"refused"`` when the strategy
            does not take the parameters with this backend (quadprog at ``regularization`` 0, the
            default: it needs a definite Hessian), with the message in ``status``.
        status: The last strategy/backend status of the run (the QP status on ``qp_failed``).
        median_us: Median wall time of one ``compute`` call (both levels and the
            strategy's own work), microseconds.
        p90_us: 90th percentile of the same, microseconds.
        level1_median_us: Median backend time of level 1 (update and solve), microseconds; NaN for
            ``activeset``, whose fused step solves both levels in one call (``median_us`` is that call).
        level2_median_us: Median backend time of level 2, microseconds (NaN for ``activeset``).
        loop_us: The loop's wall time per iteration (includes FK and twist), microseconds.
        fallbacks: Iterations in which level 2 fell back to the level-1 solution.
        limit_violations: Updates the loop's guard had to clip (must be 0).
    """

    backend: str
    case: str
    iterations: int
    converged: bool
    failure: str | None
    status: str
    median_us: float
    p90_us: float
    level1_median_us: float
    level2_median_us: float
    loop_us: float
    fallbacks: int
    limit_violations: int

    def record(self) -> dict[str, Any]:
        """Plain mapping (JSON-friendly)."""
        return asdict(self)


class _Timing:
    """Collects per-call wall times and level diagnostics of a strategy's ``compute``."""

    def __init__(self, strategy: Strategy) -> None:
        self.compute_s: list[float] = []
        self.level1_s: list[float] = []
        self.level2_s: list[float] = []
        self.fallbacks = 0
        inner = strategy.compute

        def timed(problem: StepProblem) -> Step:
            t0 = time.perf_counter()
            step = inner(problem)
            self.compute_s.append(time.perf_counter() - t0)
            info = step.info
            if "level1_time_s" in info:  # the generic layer; the fused step (activeset) has no per-level times
                self.level1_s.append(info["level1_time_s"])
                self.level2_s.append(info["level2_time_s"])
            if "fallback" in info:
                self.fallbacks += info["fallback"] is not None
            return step

        strategy.compute = timed  # type: ignore[method-assign]


def _refused(backend: str, case: str, message: str) -> QPBenchRow:
    """The row of a backend the strategy refuses at these parameters (nothing ran)."""
    nan = float("nan")
    return QPBenchRow(backend, case, 0, False, "refused", message, nan, nan, nan, nan, nan, 0, 0)


def _us(values: Sequence[float], q: float = 0.5) -> float:
    if not values:
        return float("nan")
    if q == 0.5:
        return 1e6 * statistics.median(values)
    return 1e6 * float(np.quantile(np.asarray(values), q))


def bench_hqp(
    backends: Sequence[str] | None = None,
    *,
    case_file: CaseFile | str | Path | None = None,
    max_iterations: int | None = None,
    strategy_params: Mapping[str, Any] | None = None,
) -> list[QPBenchRow]:
    """Time the HQP strategy with each backend on every case of a case file.

    Args:
        backends: Backend names (default: every installed one, the cvxpy
            reference included).
        case_file: A case file or its path (default: Table III).
        max_iterations: Cap on the loop iterations (default: the file's settings).
        strategy_params: Further HQP parameters (``damping`` defaults to the file's).

    Returns:
        One row per (backend, case), backends outer.
    """
    import solvers

    names = [check_backend(b, "--backend") for b in backends] if backends else installed_backends()
    if case_file is None:
        case_file = config_path(TABLE3_CONFIG)
    cf = case_file if isinstance(case_file, CaseFile) else load_case_file(case_file)
    settings = cf.settings
    if max_iterations is not None:
        settings = LoopSettings(**{**settings.to_mapping(), "max_iterations": max_iterations})
    rows: list[QPBenchRow] = []
    warm_up = LoopSettings(**{**settings.to_mapping(), "max_iterations": min(settings.max_iterations, 3)})
    for backend in names:
        params = {"damping": settings.damping, **(strategy_params or {}), "backend": backend}
        try:
            solvers.REGISTRY.create({"name": "hqp", **params}, field="hqp")
        except InvalidInput as e:  # e.g. quadprog at the default regularization 0: it needs a definite Hessian
            if not backend_class(backend).needs_definite_hessian:
                raise
            rows += [_refused(backend, case.name, str(e)) for case in cf.cases]
            continue
        if cf.cases:  # load compiled code / libraries outside the timing (numba cache, cvxpy compilation)
            first = cf.cases[0]
            strategy = solvers.REGISTRY.create({"name": "hqp", **params}, field="hqp")
            solve(cf.robot, strategy, first.start, first.target, warm_up, record_trace=False, compiled=False)
        for case in cf.cases:
            strategy = solvers.REGISTRY.create({"name": "hqp", **params}, field="hqp")
            timing = _Timing(strategy)
            res = solve(cf.robot, strategy, case.start, case.target, settings, record_trace=False, compiled=False)
            rows.append(
                QPBenchRow(
                    backend=backend,
                    case=case.name,
                    iterations=res.iterations,
                    converged=res.converged,
                    failure=res.failure.value if res.failure else None,
                    status=res.status,
                    median_us=_us(timing.compute_s),
                    p90_us=_us(timing.compute_s, 0.9),
                    level1_median_us=_us(timing.level1_s),
                    level2_median_us=_us(timing.level2_s),
                    loop_us=res.time_per_iteration_us,
                    fallbacks=timing.fallbacks,
                    limit_violations=res.limit_violations,
                )
            )
    return rows


BENCH_COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("backend", "backend", "l"),
    ("case", "case", "l"),
    ("converged", "converged", "l"),
    ("failure", "failure", "l"),
    ("iterations", "iterations", "r"),
    ("median_us", "HQP us/iter (median)", "r"),
    ("p90_us", "p90", "r"),
    ("level1_median_us", "level 1 us", "r"),
    ("level2_median_us", "level 2 us", "r"),
    ("loop_us", "loop us/iter", "r"),
    ("fallbacks", "level-2 fallbacks", "r"),
    ("limit_violations", "clamped updates", "r"),
)


def bench_table(rows: Sequence[QPBenchRow]) -> str:
    """The Markdown table ``ckik bench`` prints."""
    body = [[r.record()[k] for k, _, _ in BENCH_COLUMNS] for r in rows]
    return markdown_table([h for _, h, _ in BENCH_COLUMNS], body, [a for _, _, a in BENCH_COLUMNS])
