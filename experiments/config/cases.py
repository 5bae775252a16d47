"""Case files: a robot, loop settings, strategies and start/target cases.

Schema (YAML)::

    robot: paper                   # preset name, or a mapping (see Robot.from_mapping)
    settings:                      # all optional; defaults of Sec. IV
      dt: 1.0e-3                   # s
      v_lim: 100                   # mm/s
      w_lim: 1.5707963             # rad/s
      position_tolerance: 0.01     # mm
      orientation_tolerance: 0.01  # rad
      max_iterations: 10000
      damping: 1.0e-6              # default damping of every strategy
      twist: saturated             # or "constant" (eq. 5 literally)
      stall_iterations: 200
      stall_step: 1.0e-12
    strategies:                    # optional; default: every registered strategy
      - crmrc
      - {name: drm, damping: 1.0e-4, label: drm-1e-4}
    clip_start: false              # true: clip a start outside the limits instead of failing
    cases:
      - name: table3-1
        title: Table III #1, the paper's Fig. 5   # optional; heads the case's figures
        start: [62.7827, 0.4484, 1.4036, 1.9846, 2.0943, -1.0885]
        target: {configuration: [74.0130, 0.0147, 1.0412, 1.4377, 2.0389, 1.7679]}
      - name: pose-target
        start: [...]
        target: {position: [x, y, z], rotation: [[...], [...], [...]]}   # or axis_angle: [rx, ry, rz]
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import Field

import solvers
from ckik_qp.exceptions import InvalidInput
from ckik_qp.ik.settings import LoopSettings
from ckik_qp.ik.strategy import Strategy
from ckik_qp.model.robot import Robot
from ckik_qp.model.task import Target
from ckik_qp.validation import FloatArray
from experiments.config.schema import Real, StrictModel, validate
from experiments.config.yamlio import load_yaml


class TargetSpec(StrictModel):
    """``target:`` of a case: a configuration, or a position with a rotation."""

    configuration: list[Real] | None = None
    position: list[Real] | None = None
    rotation: list[list[Real]] | None = None
    axis_angle: list[Real] | None = None


class CaseSpec(StrictModel):
    """One entry of ``cases:``."""

    name: str
    title: str | None = None
    start: list[Real]
    target: TargetSpec


class CaseFileSpec(StrictModel):
    """The top level of a case file."""

    robot: str | dict[str, Any] = "paper"
    settings: dict[str, Any] = Field(default_factory=dict)
    strategies: list[str | dict[str, Any]] | None = None
    clip_start: bool = False
    cases: list[CaseSpec] = Field(min_length=1)


@dataclass(frozen=True)
class StrategySpec:
    """A strategy name with parameters and the label used in reports."""

    label: str
    name: str
    params: Mapping[str, Any]

    def build(self, settings: LoopSettings) -> Strategy:
        """A fresh strategy instance; the settings' damping is the default."""
        return solvers.REGISTRY.create(
            {"name": self.name, **self.params},
            defaults={"damping": settings.damping},
            field=f"strategies[{self.label}]",
        )

    def loop_settings(self, given: Mapping[str, Any], field: str = "settings") -> LoopSettings:
        """The settings this strategy runs with: ``given`` (the file's, with overrides) over its
        :attr:`~ckik_qp.ik.strategy.Strategy.loop_defaults`, over the defaults of Sec. IV."""
        defaults = solvers.REGISTRY.get(self.name, f"strategies[{self.label}]").loop_defaults
        return LoopSettings.from_mapping({**defaults, **given}, field)


@dataclass(frozen=True)
class Case:
    """A start configuration and a target pose.

    Attributes:
        name: Case label.
        start: Start configuration (mm, rad).
        target: Target pose.
        target_configuration: The configuration the target was given as, if any.
        title: What the case is, for the titles of its figures (``title:`` in the
            file; e.g. which of the paper's figures it reproduces), if given.
    """

    name: str
    start: FloatArray
    target: Target
    target_configuration: FloatArray | None = None
    title: str | None = None


@dataclass(frozen=True)
class CaseFile:
    """A validated case file.

    Attributes:
        robot: The manipulator.
        settings: The file's ``settings:`` over the defaults of Sec. IV.
        strategies: The strategies to run.
        cases: The cases.
        source: The file.
        given: The ``settings:`` keys the file set: a strategy runs with these over its own
            ``loop_defaults`` (:meth:`settings_for`).
    """

    robot: Robot
    settings: LoopSettings
    strategies: tuple[StrategySpec, ...]
    cases: tuple[Case, ...]
    source: str = "<memory>"
    given: Mapping[str, Any] = field(default_factory=dict)

    def settings_for(self, spec: StrategySpec) -> LoopSettings:
        """The settings ``spec`` runs with (:meth:`StrategySpec.loop_settings` of :attr:`given`)."""
        return spec.loop_settings(self.given)


def build_settings(data: Mapping[str, Any], field: str = "settings") -> LoopSettings:
    """``LoopSettings`` from a mapping, naming unknown keys (:meth:`LoopSettings.from_mapping`)."""
    return LoopSettings.from_mapping(data, field)


def strategy_specs(
    items: Sequence[str | Mapping[str, Any]] | None, settings: LoopSettings, field: str = "strategies"
) -> tuple[StrategySpec, ...]:
    """Validate strategy entries (each is built once to check its parameters)."""
    if items is None:
        items = solvers.available()
    if len(items) == 0:
        raise InvalidInput(field, list(items), "a non-empty list of strategies: " + ", ".join(solvers.available()))
    specs: list[StrategySpec] = []
    for i, item in enumerate(items):
        where = f"{field}[{i}]"
        if isinstance(item, Mapping):
            params = dict(item)
            label = params.pop("label", None)
            name = params.get("name")
            built = solvers.REGISTRY.create(params, defaults={"damping": settings.damping}, field=where)
            params.pop("name")
            if label is not None and not isinstance(label, str):
                raise InvalidInput(f"{where}.label", label, "a string")
            label = label or built.name  # a plugin's "module:Class" is labelled by its registered name
        else:
            built = solvers.REGISTRY.create(item, field=where)
            name, params, label = item, {}, built.name
        specs.append(StrategySpec(str(label), str(name), params))
    labels = [s.label for s in specs]
    for i, s in enumerate(specs):
        if labels.count(s.label) > 1:
            raise InvalidInput(f"{field}[{i}].label", s.label, "a label unique among the strategies (add 'label:')")
    return tuple(specs)


def build_target(robot: Robot, spec: TargetSpec, field: str) -> tuple[Target, FloatArray | None]:
    """A :class:`Target` from a target spec."""
    forms = {k for k in ("configuration", "position", "rotation", "axis_angle") if getattr(spec, k) is not None}
    if forms == {"configuration"}:
        q = robot.check_configuration(spec.configuration, f"{field}.configuration", within_limits=False)
        return Target.from_configuration(robot, q), q
    if forms == {"position", "rotation"}:
        try:
            return Target(np.asarray(spec.position), np.asarray(spec.rotation)), None
        except InvalidInput as e:
            raise InvalidInput(f"{field}.{e.field.removeprefix('target.')}", e.value, e.expected) from None
    if forms == {"position", "axis_angle"}:
        try:
            return Target.from_axis_angle(np.asarray(spec.position), np.asarray(spec.axis_angle)), None
        except InvalidInput as e:
            raise InvalidInput(f"{field}.{e.field.removeprefix('target.')}", e.value, e.expected) from None
    raise InvalidInput(
        field,
        sorted(forms),
        "either {configuration: [...]} or {position: [...], rotation: 3x3} or {position: [...], axis_angle: [...]}",
    )


def parse_case_file(data: Any, source: str = "<memory>") -> CaseFile:
    """Validate a parsed case file (a mapping as read from YAML)."""
    spec = validate(CaseFileSpec, data)
    robot = Robot.from_mapping(spec.robot)
    settings = build_settings(spec.settings)
    strategies = strategy_specs(spec.strategies, settings)
    cases = []
    names: set[str] = set()
    for i, c in enumerate(spec.cases):
        where = f"cases[{i}]"
        if c.name in names:
            raise InvalidInput(f"{where}.name", c.name, "a case name unique in the file")
        names.add(c.name)
        start = robot.check_configuration(c.start, f"{where}.start", within_limits=not spec.clip_start)
        if spec.clip_start:
            start = robot.clip(start)
        target, q_target = build_target(robot, c.target, f"{where}.target")
        cases.append(Case(c.name, start, target, q_target, c.title))
    return CaseFile(robot, settings, strategies, tuple(cases), source, dict(spec.settings))


def load_case_file(path: str | Path) -> CaseFile:
    """Read and validate a case file."""
    return parse_case_file(load_yaml(path), str(path))
