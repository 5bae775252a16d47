"""Sweep configs: robot, settings, strategies, a parameter grid, a sampler, seed, trials.

Schema (YAML; every error names the key path, quotes the bad value and says what
was expected; the full description with examples is ``docs/sweeps.md``)::

    name: near_limit              # optional; default: the file stem. Rows are keyed by it.
    description: free text        # optional
    robot: paper                  # preset, {preset: ..., <overrides>} or a full description (as in case files)
    settings: {max_iterations: 10000, damping: 1.0e-6}   # LoopSettings, as in case files
    strategies:                   # optional; default: every registered strategy
      - crmrc
      - {name: drm, priority: always, label: drm-always}
    grid:                         # optional; the Cartesian product of every key's values
      strategy.damping: [1.0e-6, 1.0e-4]     # strategy.<parameter>: every strategy that has it
      settings.dt: [1.0e-3, 5.0e-4]          # settings.<field>
    sampler: {kind: near_limit, count: [1, 2]}   # uniform | near_limit | file (experiments/samplers)
    seed: 0                       # integer in [0, 2^63 - 1]; pairs depend only on (seed, trial)
    trials: 1000                  # pairs; default for the file sampler: every pair of the file

A grid point sets ``settings.<field>`` for every strategy and ``strategy.<parameter>``
for every strategy that accepts the parameter (overriding the strategy's own
value). A strategy that does not accept a ``strategy.*`` key would give the same
row at each of its values, so it runs only at the key's first value and its
column is ``None`` there.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import Field

import solvers
from ckik_qp import validation as val
from ckik_qp.exceptions import InvalidInput, UnknownName
from ckik_qp.ik.settings import LoopSettings
from ckik_qp.model.robot import Robot
from experiments.config.cases import StrategySpec, build_settings, strategy_specs
from experiments.config.schema import StrictModel, validate
from experiments.config.yamlio import load_yaml
from experiments.sweeps import samplers
from experiments.sweeps.samplers import Sampler
from experiments.sweeps.store import COLUMNS, grid_column

GRID_SCOPES = ("settings", "strategy")
#: Most trials of one sweep: the pairs are drawn up front (about 1 kB each), so more
#: would exhaust memory before the first trial ran.
MAX_TRIALS = 1_000_000
#: Largest seed: the store keeps it as a signed 64-bit SQLite integer.
MAX_SEED = 2**63 - 1


class SweepSpec(StrictModel):
    """The top level of a sweep config (validated with pydantic, then checked semantically)."""

    name: str | None = None
    description: str | None = None
    robot: str | dict[str, Any] = "paper"
    settings: dict[str, Any] = Field(default_factory=dict)
    strategies: list[str | dict[str, Any]] | None = None
    grid: dict[str, Annotated[list[Any], Field(min_length=1)]] = Field(default_factory=dict)
    sampler: dict[str, Any]
    seed: int = Field(0, ge=0, le=MAX_SEED)
    trials: int | None = Field(None, ge=1, le=MAX_TRIALS)


@dataclass(frozen=True)
class GridAxis:
    """One key of ``grid:``.

    Attributes:
        key: The full key, ``"settings.dt"`` or ``"strategy.damping"``.
        scope: ``"settings"`` or ``"strategy"``.
        name: The setting or parameter name (also the column name in the store).
        values: The values, in file order.
    """

    key: str
    scope: Literal["settings", "strategy"]
    name: str
    values: tuple[Any, ...]

    @property
    def column(self) -> str:
        """Column of this key in :func:`experiments.sweeps.store.load_trials`."""
        return grid_column(self.key)


@dataclass(frozen=True)
class GridPoint:
    """One point of the grid's Cartesian product.

    Attributes:
        index: Position in the product (last key varies fastest); 0 without a grid.
        positions: Index of the value taken on every axis.
        values: The value taken on every axis.
    """

    index: int
    positions: tuple[int, ...]
    values: tuple[Any, ...]


@dataclass(frozen=True)
class Run:
    """What one (grid point, strategy) combination runs on every trial.

    Attributes:
        point: The grid point.
        settings: Loop settings with the point's ``settings.*`` values (over the config's
            ``settings:``, over the strategy's ``loop_defaults``).
        strategy: The strategy with the point's ``strategy.*`` values in its parameters.
        grid: Full key -> value of the keys that apply to this strategy.
    """

    point: GridPoint
    settings: LoopSettings
    strategy: StrategySpec
    grid: dict[str, Any]


@dataclass(frozen=True)
class SweepConfig:
    """A validated sweep config.

    Attributes:
        name: Sweep name (rows are keyed by it).
        robot: The manipulator.
        settings: Base loop settings.
        strategies: Strategies with their labels and parameters.
        grid: The grid axes (empty: one point).
        sampler: The pair sampler.
        sampler_spec: ``sampler:`` as given (kind and options).
        seed: Seed of the pairs.
        trials: Number of pairs.
        description: Free text.
        source: The config file.
        given: The ``settings:`` keys the config set: each strategy runs with these (and the
            grid point's) over its own ``loop_defaults`` (:meth:`run`).
    """

    name: str
    robot: Robot
    settings: LoopSettings
    strategies: tuple[StrategySpec, ...]
    grid: tuple[GridAxis, ...]
    sampler: Sampler
    sampler_spec: Mapping[str, Any]
    seed: int
    trials: int
    description: str = ""
    source: str = "<memory>"
    given: Mapping[str, Any] = field(default_factory=dict)

    # --------------------------------------------------------------- grid
    def points(self) -> list[GridPoint]:
        """Every grid point, in order (one point, index 0, without a grid)."""
        axes = [range(len(a.values)) for a in self.grid]
        return [
            GridPoint(i, tuple(pos), tuple(a.values[j] for a, j in zip(self.grid, pos, strict=True)))
            for i, pos in enumerate(itertools.product(*axes))
        ]

    def applies(self, axis: GridAxis, spec: StrategySpec) -> bool:
        """Whether ``axis`` changes what ``spec`` runs."""
        return axis.scope == "settings" or axis.name in solvers.REGISTRY.get(spec.name).parameter_names()

    def run(self, point: GridPoint, spec: StrategySpec) -> Run | None:
        """The (grid point, strategy) combination, or ``None`` when it would repeat another one.

        A combination repeats when a ``strategy.*`` key that ``spec`` does not
        accept is at another value than its first.
        """
        settings_over: dict[str, Any] = {}
        params: dict[str, Any] = dict(spec.params)
        grid: dict[str, Any] = {}
        for axis, pos, value in zip(self.grid, point.positions, point.values, strict=True):
            if not self.applies(axis, spec):
                if pos != 0:
                    return None
                continue
            grid[axis.key] = value
            if axis.scope == "settings":
                settings_over[axis.name] = value
            else:
                params[axis.name] = value
        where = f"grid point {point.index} ({', '.join(f'{k}={v!r}' for k, v in grid.items()) or 'no grid'})"
        strategy = StrategySpec(spec.label, spec.name, params)
        settings = strategy.loop_settings({**self.given, **settings_over}, field=f"{where}: settings")
        try:
            strategy.build(settings)
        except InvalidInput as e:
            raise InvalidInput(f"{where}: {e.field}", e.value, e.expected) from None
        return Run(point, settings, strategy, grid)

    def runs(self) -> list[Run]:
        """Every (grid point, strategy) combination that runs, grid points outer."""
        out = []
        for point in self.points():
            for spec in self.strategies:
                r = self.run(point, spec)
                if r is not None:
                    out.append(r)
        return out

    # ------------------------------------------------------- bookkeeping
    def with_trials(self, trials: int, field: str = "--trials") -> SweepConfig:
        """The same sweep with another number of trials (e.g. ``--trials 20``)."""
        n = val.integer(field, trials, minimum=1, maximum=MAX_TRIALS)
        limit = self.sampler.available()
        if limit is not None and n > limit:
            raise InvalidInput(field, n, f"at most {limit}, the number of pairs the {self.sampler.kind} sampler has")
        return replace(self, trials=n)

    def with_strategies(self, labels: list[str], field: str = "--strategy") -> SweepConfig:
        """The same sweep restricted to some strategy labels."""
        known = [s.label for s in self.strategies]
        for label in labels:
            if label not in known:
                raise UnknownName(field, label, known, "strategy labels of the sweep")
        return replace(self, strategies=tuple(s for s in self.strategies if s.label in labels))

    def describe(self) -> dict[str, Any]:
        """JSON-friendly description (stored with the sweep)."""
        return {
            "name": self.name,
            "description": self.description,
            "robot": self.robot.to_mapping(),
            "settings": self.settings.to_mapping(),
            "strategies": [{"label": s.label, "name": s.name, **s.params} for s in self.strategies],
            "grid": [{"key": a.key, "values": list(a.values)} for a in self.grid],
            "sampler": self.sampler.describe(),
            "seed": self.seed,
            "trials": self.trials,
        }

    def fingerprint(self) -> str:
        """sha256 of what pins every row's inputs: robot, settings, grid, sampler and seed.

        The number of trials and the strategies are not part of it: a rerun with
        more trials extends the sweep, and strategies are pinned per label.
        """
        d = self.describe()
        pinned = {k: d[k] for k in ("robot", "settings", "grid", "sampler", "seed")}
        text = json.dumps(pinned, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()


def _is_scalar(v: Any) -> bool:
    return isinstance(v, (str, bool, int)) or (isinstance(v, float) and math.isfinite(v))


def build_grid(
    data: Mapping[str, list[Any]], settings: Mapping[str, Any], strategies: tuple[StrategySpec, ...]
) -> tuple[GridAxis, ...]:
    """Validate ``grid:``: key forms, applicability, every value on its own."""
    base = build_settings(settings)
    axes: list[GridAxis] = []
    columns: dict[str, str] = {}
    for key, values in data.items():
        where = f"grid.{key}"
        scope, _, name = key.partition(".")
        if scope not in GRID_SCOPES or not name or "." in name:
            raise InvalidInput(where, key, "a key 'settings.<field>' or 'strategy.<parameter>'")
        if scope == "settings" and name not in LoopSettings.field_names():
            raise UnknownName(where, name, list(LoopSettings.field_names()), "settings fields")
        col = grid_column(key)
        if col in columns:
            raise InvalidInput(where, key, f"a key whose column {col!r} no other key has (also {columns[col]!r})")
        if col in COLUMNS:
            raise InvalidInput(where, key, f"a key whose last component is not the stored column {col!r}")
        columns[col] = key
        for j, v in enumerate(values):
            if not _is_scalar(v):
                raise InvalidInput(f"{where}[{j}]", v, "a number, string or bool (finite)")
        dumped = [json.dumps(v) for v in values]
        if len(set(dumped)) != len(dumped):
            raise InvalidInput(where, values, "values without repeats")
        if scope == "settings":
            for j, v in enumerate(values):
                try:
                    LoopSettings(**{**base.to_mapping(), name: v})
                except InvalidInput as e:
                    raise InvalidInput(f"{where}[{j}]", v, e.expected) from None
        else:
            takers = [s for s in strategies if name in solvers.REGISTRY.get(s.name).parameter_names()]
            if not takers:
                params = {s.label: list(solvers.REGISTRY.get(s.name).parameter_names()) for s in strategies}
                raise InvalidInput(where, name, f"a parameter of at least one strategy of the sweep ({params})")
            for s in takers:
                for j, v in enumerate(values):
                    try:
                        StrategySpec(s.label, s.name, {**s.params, name: v}).build(base)
                    except InvalidInput as e:
                        raise InvalidInput(f"{where}[{j}]", v, e.expected) from None
        axes.append(GridAxis(key, "settings" if scope == "settings" else "strategy", name, tuple(values)))
    return tuple(axes)


def parse_sweep(data: Any, source: str = "<memory>", base_dir: Path | None = None) -> SweepConfig:
    """Validate a parsed sweep config (a mapping as read from YAML).

    Args:
        data: The parsed YAML.
        source: The config file (its stem is the default name).
        base_dir: Directory relative paths (``sampler.path``) are resolved against.

    Raises:
        InvalidInput: With the key path, the bad value and what was expected.
    """
    spec = validate(SweepSpec, data)
    name = spec.name if spec.name is not None else Path(source).stem
    if not name or "/" in name:
        raise InvalidInput("name", name, "a non-empty sweep name without '/'")
    robot = Robot.from_mapping(spec.robot)
    settings = build_settings(spec.settings)
    strategies = strategy_specs(spec.strategies, settings)
    for i, s in enumerate(strategies):
        if not s.label:
            raise InvalidInput(f"strategies[{i}].label", s.label, "a non-empty label")
    grid = build_grid(spec.grid, spec.settings, strategies)
    sampler = samplers.create(spec.sampler, robot, field="sampler", base_dir=base_dir)
    limit = sampler.available()
    if spec.trials is None:
        if limit is None:
            raise InvalidInput("trials", None, f"the number of pairs to draw (an integer >= 1) for {sampler.kind!r}")
        trials = limit
    elif limit is not None and spec.trials > limit:
        raise InvalidInput("trials", spec.trials, f"at most {limit}, the number of pairs in {sampler.kind!r}'s file")
    else:
        trials = spec.trials
    return SweepConfig(
        name=name,
        robot=robot,
        settings=settings,
        strategies=strategies,
        grid=grid,
        sampler=sampler,
        sampler_spec=dict(spec.sampler),
        seed=spec.seed,
        trials=trials,
        description=spec.description or "",
        source=source,
        given=dict(spec.settings),
    )


def load_sweep(path: str | Path) -> SweepConfig:
    """Read and validate a sweep config file."""
    p = Path(path)
    return parse_sweep(load_yaml(p), str(p), base_dir=p.parent)
