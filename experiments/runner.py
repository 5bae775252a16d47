"""Run every case of a case file with every strategy."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from importlib import resources
from pathlib import Path
from typing import Any

from ckik_qp.compiled.precompile import precompile
from ckik_qp.ik.engine import kernels_of
from ckik_qp.ik.loop import IKResult, solve
from ckik_qp.ik.settings import LoopSettings
from experiments.config.cases import CaseFile, StrategySpec, load_case_file, strategy_specs


@dataclass(frozen=True)
class RunRecord:
    """One (case, strategy) run.

    Attributes:
        case: Case name.
        label: Strategy label (its name unless the file gave a ``label``).
        result: The loop's full result, trace included.
        settings: The loop settings it ran with (the file's over the strategy's ``loop_defaults``),
            or ``None`` when not known.
    """

    case: str
    label: str
    result: IKResult
    settings: LoopSettings | None = None

    def record(self) -> dict[str, Any]:
        """JSON-friendly record: ``strategy``, ``case`` and the outcome fields."""
        out = {"strategy": self.label, "case": self.case}
        out.update({k: v for k, v in self.result.record().items() if k != "strategy"})
        out["name"] = self.result.strategy
        return out


def config_path(name: str) -> Path:
    """Path of a shipped config in ``experiments/configs``."""
    return Path(str(resources.files("experiments") / "configs" / name))


def with_strategies(cf: CaseFile, names: Sequence[str] | None, params: dict[str, Any] | None = None) -> CaseFile:
    """The case file with its strategies replaced by ``names`` (and extra parameters).

    Args:
        cf: The case file.
        names: Strategy names to use instead of the file's (``None`` keeps them).
        params: Parameters added to every strategy that accepts them (e.g.
            ``{"backend": "osqp"}`` from ``--backend``).
    """
    specs = cf.strategies if names is None else strategy_specs(list(names), cf.settings, field="--strategy")
    if params:
        import solvers

        new = []
        for s in specs:
            valid = solvers.REGISTRY.get(s.name).parameter_names()
            extra = {k: v for k, v in params.items() if k in valid}
            new.append(StrategySpec(s.label, s.name, {**s.params, **extra}))
        specs = tuple(new)
    return replace(cf, strategies=specs)


def run_case_file(
    cf: CaseFile,
    *,
    record_trace: bool = True,
    on_result: Callable[[RunRecord], None] | None = None,
    warm_up: bool = True,
) -> list[RunRecord]:
    """Run every case with every strategy of ``cf`` (cases outer, strategies inner), each with
    :meth:`~experiments.config.cases.CaseFile.settings_for` its settings.

    Args:
        cf: A validated case file.
        record_trace: Keep every run's trace (needed for plots).
        on_result: Called after each run, e.g. to print progress.
        warm_up: First run each strategy for one untimed iteration on the first
            case, so that loading its compiled code (milliseconds, once per
            process) is not counted in the first run's ``time_per_iteration_us``.
            Kernels missing from the cache are first compiled together, in
            parallel (:func:`~ckik_qp.compiled.precompile.precompile`).
    """
    settings = {spec.label: cf.settings_for(spec) for spec in cf.strategies}
    if warm_up and cf.cases:
        precompile(kernels_of(spec.build(settings[spec.label]) for spec in cf.strategies))
        first = cf.cases[0]
        for spec in cf.strategies:
            one = replace(settings[spec.label], max_iterations=1)
            solve(cf.robot, spec.build(one), first.start, first.target, one, record_trace=False)
    out: list[RunRecord] = []
    for case in cf.cases:
        for spec in cf.strategies:
            s = settings[spec.label]
            res = solve(cf.robot, spec.build(s), case.start, case.target, s, record_trace=record_trace)
            rec = RunRecord(case.name, spec.label, res, s)
            out.append(rec)
            if on_result is not None:
                on_result(rec)
    return out


def run_file(path: str | Path, strategies: Sequence[str] | None = None, **kwargs: Any) -> list[RunRecord]:
    """Load a case file and run it (see :func:`run_case_file`)."""
    return run_case_file(with_strategies(load_case_file(path), strategies), **kwargs)
