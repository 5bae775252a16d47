"""Tracking files: a robot, settings, strategies and moving-target paths.

Schema (YAML)::

    robot: paper
    settings: {dt: 1.0e-3, damping: 1.0e-6}     # LoopSettings; max_iterations and tolerances unused
    strategies: [crmrc, drm, hqp]               # optional; default every registered strategy
    paths:
      - name: circle
        start: [L0, phi, theta1, delta1, ...]   # the path starts at this configuration's tip pose
        path: {type: circle, radius: 10, normal: [0, 0, 1], speed: 20, turns: 1}
                                                # mm, -, mm/s; optional center: [x, y, z], rotate: [rx, ry, rz]
      - name: line
        start: [...]
        path: {type: line, by: [0, 0, 20], speed: 20}   # or to: [x, y, z] (mm); optional rotate
      - name: recorded
        start: [...]
        path: {type: file, file: poses.csv}     # columns t, x, y, z, rx, ry, rz (s, mm, axis-angle rad);
                                                # relative paths are relative to the YAML file
"""

from __future__ import annotations

import csv
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import Field

from ckik_qp import validation as val
from ckik_qp.exceptions import InvalidInput
from ckik_qp.ik.settings import LoopSettings
from ckik_qp.model import paths
from ckik_qp.model.kinematics import forward
from ckik_qp.model.paths import Trajectory
from ckik_qp.model.robot import Robot
from ckik_qp.validation import FloatArray
from experiments.config.cases import StrategySpec, build_settings, strategy_specs
from experiments.config.schema import Real, StrictModel, validate
from experiments.config.yamlio import load_yaml


class LinePath(StrictModel):
    """A straight line from the start tip position."""

    type: Literal["line"]
    to: list[Real] | None = None
    by: list[Real] | None = None
    speed: Real
    rotate: list[Real] = Field(default_factory=lambda: [0.0, 0.0, 0.0])


class CirclePath(StrictModel):
    """A circle through the start tip position."""

    type: Literal["circle"]
    radius: Real = 10.0
    normal: list[Real] = Field(default_factory=lambda: [0.0, 0.0, 1.0])
    speed: Real
    turns: Real = 1.0
    center: list[Real] | None = None
    rotate: list[Real] = Field(default_factory=lambda: [0.0, 0.0, 0.0])


class FilePath(StrictModel):
    """Timed poses from a CSV file."""

    type: Literal["file"]
    file: str


class PathCase(StrictModel):
    """One entry of ``paths:``."""

    name: str
    start: list[Real]
    path: LinePath | CirclePath | FilePath = Field(discriminator="type")


class TrackingFileSpec(StrictModel):
    """Top level of a tracking file."""

    robot: str | dict[str, Any] = "paper"
    settings: dict[str, Any] = Field(default_factory=dict)
    strategies: list[str | dict[str, Any]] | None = None
    paths: list[PathCase] = Field(min_length=1)


@dataclass(frozen=True)
class TrackingCase:
    """A start configuration and the trajectory to follow from it."""

    name: str
    start: FloatArray
    trajectory: Trajectory


@dataclass(frozen=True)
class TrackingFile:
    """A validated tracking file.

    Attributes:
        robot: The manipulator.
        settings: The file's ``settings:`` (with the overrides) over the defaults of Sec. IV.
        strategies: The strategies to run.
        cases: The paths.
        given: The settings keys the file and the overrides set: a strategy runs with these
            over its own ``loop_defaults`` (:meth:`settings_for`).
    """

    robot: Robot
    settings: LoopSettings
    strategies: tuple[StrategySpec, ...]
    cases: tuple[TrackingCase, ...]
    given: Mapping[str, Any] = field(default_factory=dict)

    def settings_for(self, spec: StrategySpec) -> LoopSettings:
        """The settings ``spec`` runs with (:meth:`StrategySpec.loop_settings` of :attr:`given`)."""
        return spec.loop_settings(self.given)


def read_pose_csv(path: Path, field: str) -> tuple[list[float], FloatArray, FloatArray]:
    """Rows ``t, x, y, z, rx, ry, rz`` of a CSV file (a header row is allowed)."""
    try:
        with path.open(newline="", encoding="utf-8") as f:
            rows = [r for r in csv.reader(f) if r and not r[0].lstrip().startswith("#")]
    except (OSError, UnicodeDecodeError, csv.Error) as e:
        raise InvalidInput(
            field, str(path), f"a readable CSV file of t, x, y, z, rx, ry, rz ({type(e).__name__})"
        ) from None
    if rows and not _is_number(rows[0][0]):
        rows = rows[1:]
    data = []
    for i, r in enumerate(rows):
        if len(r) != 7 or not all(_is_number(x) for x in r):
            raise InvalidInput(f"{field} row {i + 1}", r, "7 numbers: t, x, y, z, rx, ry, rz")
        data.append([float(x) for x in r])
    if len(data) < 2:
        raise InvalidInput(field, str(path), "at least two rows of t, x, y, z, rx, ry, rz")
    arr = np.array(data)
    return arr[:, 0].tolist(), arr[:, 1:4], arr[:, 4:7]


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def build_trajectory(robot: Robot, case: PathCase, dt: float, base: Path, field: str) -> Trajectory:
    """The trajectory of one path entry, starting at the start configuration's tip pose."""
    q0 = robot.check_configuration(case.start, f"{field}.start")
    pose = forward(robot, q0)
    spec = case.path
    try:
        if isinstance(spec, LinePath):
            if (spec.to is None) == (spec.by is None):
                raise InvalidInput(f"{field}.path", "to/by", "exactly one of 'to' (absolute) or 'by' (relative), mm")
            end = np.asarray(spec.to) if spec.to is not None else pose.position + val.vector("path.by", spec.by, 3)
            return paths.line(pose.position, pose.rotation, end, spec.speed, dt, spec.rotate)
        if isinstance(spec, CirclePath):
            return paths.circle(
                pose.position,
                pose.rotation,
                spec.radius,
                spec.normal,
                spec.speed,
                dt,
                spec.turns,
                spec.center,
                spec.rotate,
            )
        file = Path(spec.file)
        t, P, A = read_pose_csv(file if file.is_absolute() else base / file, f"{field}.path.file")
        return paths.from_samples(t, P, A, dt)
    except InvalidInput as e:
        if e.field.startswith(field):
            raise
        raise InvalidInput(f"{field}.{e.field}", e.value, e.expected) from None


def parse_tracking_file(data: Any, base: Path = Path("."), overrides: dict[str, Any] | None = None) -> TrackingFile:
    """Validate a parsed tracking file; ``overrides`` replace keys of its ``settings``."""
    spec = validate(TrackingFileSpec, data)
    robot = Robot.from_mapping(spec.robot)
    given = {**spec.settings, **(overrides or {})}
    settings = build_settings(given)
    strategies = strategy_specs(spec.strategies, settings)
    cases = []
    names: set[str] = set()
    for i, c in enumerate(spec.paths):
        where = f"paths[{i}]"
        if c.name in names:
            raise InvalidInput(f"{where}.name", c.name, "a path name unique in the file")
        names.add(c.name)
        traj = build_trajectory(robot, c, settings.dt, base, where)
        cases.append(TrackingCase(c.name, robot.check_configuration(c.start, f"{where}.start"), traj))
    return TrackingFile(robot, settings, strategies, tuple(cases), given)


def load_tracking_file(path: str | Path, overrides: dict[str, Any] | None = None) -> TrackingFile:
    """Read and validate a tracking file (``overrides``: settings keys to replace)."""
    p = Path(path)
    return parse_tracking_file(load_yaml(p), p.parent, overrides)
