"""What a view shows: one case of a case file, or one path of a tracking file, run by every strategy.

:func:`load_source` reads a YAML file, decides from its top-level keys whether
it is a case file (``cases:``, as ``ckik run`` and ``ckik plot`` take) or a
tracking file (``paths:``, as ``ckik track`` takes), picks one case or path,
runs every selected strategy on it with the trace recorded and returns a
:class:`ViewSource`: the robot, the start, the target pose of every trace entry
(one pose for a case, the moving target of a path) and one :class:`ViewRun` per
strategy, in :func:`experiments.identity.ordered` order.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np

from ckik_qp.exceptions import InvalidInput, UnknownName
from ckik_qp.ik.results import Trace
from ckik_qp.ik.settings import LoopSettings
from ckik_qp.model.robot import Robot
from ckik_qp.validation import FloatArray
from experiments.config.cases import StrategySpec
from experiments.identity import ordered

Kind = Literal["case", "track"]
#: What each kind of file holds at its top level.
KIND_KEYS: dict[str, Kind] = {"cases": "case", "paths": "track"}
_EXPECTED_FILE = (
    "a case file (with 'cases:', as ckik run takes) or a tracking file (with 'paths:', as ckik track takes)"
)


@dataclass(frozen=True)
class ViewRun:
    """One strategy's run, as the view draws it.

    Attributes:
        label: Strategy label (its name unless the file gave a ``label``).
        trace: The full trace (index 0 is the start; entry ``i`` is at ``i dt``).
        outcome: One line on how the run ended, e.g. ``"converged in 189 iterations"``.
    """

    label: str
    trace: Trace
    outcome: str

    @property
    def entries(self) -> int:
        """Number of trace entries (updates + 1)."""
        return int(self.trace.q.shape[0])


@dataclass(frozen=True)
class ViewSource:
    """One case or path with the runs of every strategy.

    Attributes:
        kind: ``"case"`` or ``"track"``.
        file: The YAML file it came from.
        name: The case or path name.
        robot: The manipulator.
        dt: Control period, s.
        start: Start configuration (mm, rad).
        target_positions: ``(K, 3)`` target position of trace entry ``i`` (``K = 1`` for a case), mm.
        target_rotations: ``(K, 3, 3)`` target rotation of trace entry ``i``.
        target_configuration: The configuration the target was given as, if any.
        thresholds: ``(position mm, orientation rad)`` convergence thresholds of a case; ``None`` for a path.
        runs: One run per strategy, in :func:`~experiments.identity.ordered` order.
    """

    kind: Kind
    file: str
    name: str
    robot: Robot
    dt: float
    start: FloatArray
    target_positions: FloatArray
    target_rotations: FloatArray
    target_configuration: FloatArray | None
    thresholds: tuple[float, float] | None
    runs: tuple[ViewRun, ...]

    def target_at(self, index: int) -> tuple[FloatArray, FloatArray]:
        """Target position and rotation of trace entry ``index`` (the last pose beyond the end)."""
        k = min(int(index), self.target_positions.shape[0] - 1)
        return self.target_positions[k], self.target_rotations[k]

    @property
    def labels(self) -> tuple[str, ...]:
        """Strategy labels, in drawing order."""
        return tuple(r.label for r in self.runs)


def file_kind(data: Any, path: str) -> Kind:
    """``"case"`` or ``"track"`` from a parsed YAML document's top-level keys.

    Raises:
        InvalidInput: The document is not a mapping, or has neither or both of ``cases:`` and ``paths:``.
    """
    if not isinstance(data, Mapping):
        raise InvalidInput(path, data, f"a mapping: {_EXPECTED_FILE}")
    kinds = {kind for key, kind in KIND_KEYS.items() if key in data}
    if not kinds:
        raise InvalidInput(path, "a mapping with neither 'cases:' nor 'paths:'", _EXPECTED_FILE)
    if len(kinds) > 1:
        raise InvalidInput(path, "a mapping with both 'cases:' and 'paths:'", _EXPECTED_FILE)
    return kinds.pop()


def load_source(
    path: str | Path,
    case: str | None = None,
    strategies: Sequence[str] | None = None,
    overrides: Mapping[str, Any] | None = None,
) -> ViewSource:
    """Read a case or tracking file and run one of its cases (or paths) with every strategy.

    Args:
        path: A case file or a tracking file.
        case: Name of the case (case file) or path (tracking file); ``None``: the first.
        strategies: Strategy names or labels to run instead of the file's.
        overrides: Settings keys to replace (``--set``), as for ``ckik track``.

    Raises:
        InvalidInput: The file is neither kind, or is invalid; an unknown case, path or
            strategy (:class:`~ckik_qp.exceptions.UnknownName`, naming the valid ones).
    """
    from experiments.config.yamlio import load_yaml

    data = load_yaml(path)
    kind = file_kind(data, str(path))
    if overrides:
        settings = data.get("settings")
        if settings is None or isinstance(settings, Mapping):
            data = {**data, "settings": {**(settings or {}), **overrides}}
    if kind == "case":
        return _case_source(data, str(path), case, strategies)
    return _track_source(data, Path(path), case, strategies)


def select_strategies(
    specs: Sequence[StrategySpec], names: Sequence[str] | None, settings: LoopSettings
) -> tuple[StrategySpec, ...]:
    """The strategies ``--strategy`` asks for: a label of the file's strategies, or any strategy name.

    A label of the file (``hqp-scaled`` in ``track_paper.yaml``) selects that entry with
    its parameters; any other name is built as ``ckik run --strategy`` builds it.

    Raises:
        UnknownName: A name that is neither, naming the file's labels and the registered strategies.
    """
    if names is None:
        return tuple(specs)
    import solvers
    from experiments.config.cases import strategy_specs

    by_label = {s.label: s for s in specs}
    out: list[StrategySpec] = []
    for i, name in enumerate(names):
        if name in by_label:
            out.append(by_label[name])
            continue
        try:
            out += strategy_specs([name], settings, f"--strategy[{i}]")
        except UnknownName:
            valid = list(dict.fromkeys([*by_label, *solvers.available()]))
            raise UnknownName(
                "--strategy", name, valid, "the file's strategy labels, registered strategies or 'module:Class'"
            ) from None
    labels = [s.label for s in out]
    for label in labels:
        if labels.count(label) > 1:
            raise InvalidInput("--strategy", label, "each strategy once")
    return tuple(out)


def _pick(names: Sequence[str], name: str | None, what: str, path: str) -> int:
    if name is None:
        return 0
    if name not in names:
        raise UnknownName("--case", name, list(names), f"{what} of {path}")
    return list(names).index(name)


def _in_order(runs: list[ViewRun]) -> tuple[ViewRun, ...]:
    by_label = {r.label: r for r in runs}
    return tuple(by_label[label] for label in ordered(list(by_label)))


def _case_source(data: Mapping[str, Any], path: str, name: str | None, strategies: Sequence[str] | None) -> ViewSource:
    from experiments.config.cases import parse_case_file
    from experiments.runner import run_case_file

    cf = parse_case_file(data, path)
    cf = replace(cf, strategies=select_strategies(cf.strategies, strategies, cf.settings))
    case = cf.cases[_pick([c.name for c in cf.cases], name, "cases", path)]
    records = run_case_file(replace(cf, cases=(case,)), record_trace=True)
    runs = []
    for rec in records:
        res = rec.result
        assert res.trace is not None  # recorded above
        if res.converged:
            outcome = f"converged in {res.iterations} iterations"
        else:
            outcome = f"not converged ({res.failure}) after {res.iterations} iterations"
        runs.append(ViewRun(rec.label, res.trace, outcome))
    s = cf.settings
    return ViewSource(
        kind="case",
        file=path,
        name=case.name,
        robot=cf.robot,
        dt=s.dt,
        start=case.start,
        target_positions=np.asarray(case.target.position, dtype=float)[None, :],
        target_rotations=np.asarray(case.target.rotation, dtype=float)[None, :, :],
        target_configuration=case.target_configuration,
        thresholds=(s.position_tolerance, s.orientation_tolerance),
        runs=_in_order(runs),
    )


def _track_source(
    data: Mapping[str, Any], path: Path, name: str | None, strategies: Sequence[str] | None
) -> ViewSource:
    from ckik_qp.compiled.precompile import precompile
    from ckik_qp.ik.engine import kernels_of
    from ckik_qp.ik.tracking import track
    from experiments.config.tracking import parse_tracking_file

    tf = parse_tracking_file(data, path.parent)
    specs = select_strategies(tf.strategies, strategies, tf.settings)
    case = tf.cases[_pick([c.name for c in tf.cases], name, "paths", str(path))]
    precompile(kernels_of(spec.build(tf.settings_for(spec)) for spec in specs))
    runs = []
    for spec in specs:
        settings = tf.settings_for(spec)
        res = track(tf.robot, spec.build(settings), case.start, case.trajectory, settings)
        if res.completed:
            outcome = f"tracked {res.periods} periods, max eps_p {res.max_position_error:.3g} mm"
        else:
            outcome = f"stopped ({res.failure}) after {res.periods} periods"
        runs.append(ViewRun(spec.label, res.trace, outcome))
    return ViewSource(
        kind="track",
        file=str(path),
        name=case.name,
        robot=tf.robot,
        dt=tf.settings.dt,
        start=case.start,
        target_positions=np.asarray(case.trajectory.positions, dtype=float),
        target_rotations=np.asarray(case.trajectory.rotations, dtype=float),
        target_configuration=None,
        thresholds=None,
        runs=_in_order(runs),
    )
