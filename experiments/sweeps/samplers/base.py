"""The sampler interface: deterministic start/target pairs for a sweep.

A sampler turns its validated options and a robot into a list of
:class:`Pair` objects. Trial ``i`` of a sweep with seed ``s`` is drawn from its
own generator, seeded with ``SeedSequence([s, i])``, so a pair depends only on
``(seed, trial)``: the first 20 trials of a 1000-trial sweep are the 20 trials of
the same sweep run with ``--trials 20``, and the order in which workers draw or
run them never matters.

Unbounded angles (``phi``, ``delta_t``) live on the circle; samplers report them
in ``[-pi, pi)``. Bounded variables (``L0``, ``theta_t``) are always drawn within
their limits.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from ckik_qp import validation as val
from ckik_qp.exceptions import InvalidInput, UnknownName
from ckik_qp.model.robot import Robot
from ckik_qp.model.task import Target
from ckik_qp.validation import FloatArray
from experiments.config.schema import StrictModel, validate


@dataclass(frozen=True)
class Pair:
    """One start configuration and target pose of a sweep.

    Attributes:
        start: Start configuration (mm, rad), within the robot's limits.
        target: Target pose of the gripper tip.
        target_configuration: The configuration the target pose was made from
            (``None`` for a target given as a pose).
        name: Optional label (pairs read from a file may have one).
    """

    start: FloatArray
    target: Target
    target_configuration: FloatArray | None = None
    name: str | None = None


def trial_rng(seed: int, trial: int) -> np.random.Generator:
    """The generator of trial ``trial`` in a sweep with seed ``seed`` (independent streams)."""
    return np.random.default_rng(np.random.SeedSequence([seed, trial]))


def wrap_angle(x: FloatArray) -> FloatArray:
    """Angles mapped onto the circle as ``[-pi, pi)``, rad."""
    return np.asarray((np.asarray(x) + math.pi) % (2 * math.pi) - math.pi, dtype=float)


def fold(x: FloatArray, low: FloatArray, high: FloatArray) -> FloatArray:
    """Reflect ``x`` into ``[low, high]`` at the limits (a triangle wave of period ``2 (high - low)``).

    A value that overshoots a limit by ``d`` ends up ``d`` inside it, so a
    distribution centred near a limit stays continuous there instead of piling
    up on the limit as clipping would.
    """
    width = high - low
    y = np.mod(x - low, 2 * width)
    # clip: ``low + width`` may exceed ``high`` by an ulp
    return np.asarray(np.clip(low + np.where(y > width, 2 * width - y, y), low, high), dtype=float)


class Sampler(ABC):
    """Base class of the samplers; one subclass per file, registered by ``kind``.

    Subclasses set :attr:`kind`, :attr:`summary` and :attr:`Options` (a
    :class:`~experiments.config.schema.StrictModel` of the keys of ``sampler:`` besides
    ``kind``), check the options against the robot in :meth:`check` and draw one
    pair in :meth:`draw`. The base class validates the options, derives every
    trial's generator and enforces :meth:`available`.

    Args:
        robot: The manipulator the pairs are for.
        options: Validated options (an instance of :attr:`Options`).
        field: Key path used in error messages (``"sampler"``).
        base_dir: Directory relative paths in the options are resolved against
            (the config file's directory).
    """

    kind: ClassVar[str] = ""
    summary: ClassVar[str] = ""
    Options: ClassVar[type[StrictModel]]

    def __init__(
        self, robot: Robot, options: StrictModel, *, field: str = "sampler", base_dir: Path | None = None
    ) -> None:
        self.robot = robot
        self.options = options
        self.field = field
        self.base_dir = base_dir if base_dir is not None else Path.cwd()
        self.check()

    @classmethod
    def from_mapping(
        cls, robot: Robot, data: Mapping[str, Any], *, field: str = "sampler", base_dir: Path | None = None
    ) -> Sampler:
        """Validate the options of ``sampler:`` (without ``kind``) and build the sampler."""
        return cls(robot, validate(cls.Options, dict(data), root=field), field=field, base_dir=base_dir)

    def check(self) -> None:  # noqa: B027 - intentionally empty default
        """Check the options against the robot; raise :class:`InvalidInput` naming the key path."""

    def available(self) -> int | None:
        """How many distinct trials this sampler can give (``None``: unlimited)."""
        return None

    def describe(self) -> dict[str, Any]:
        """JSON-friendly description, stored with the sweep and part of its fingerprint."""
        return {"kind": self.kind, **self.options.model_dump(mode="json")}

    def pairs(self, trials: int, seed: int) -> list[Pair]:
        """The pairs of trials ``0 .. trials - 1`` for ``seed`` (deterministic)."""
        n = val.integer("trials", trials, minimum=1)
        s = val.integer("seed", seed, minimum=0)
        limit = self.available()
        if limit is not None and n > limit:
            raise InvalidInput("trials", n, f"at most {limit}, the number of pairs {self.field} provides")
        return [self.draw(trial_rng(s, i), i) for i in range(n)]

    @abstractmethod
    def draw(self, rng: np.random.Generator, trial: int) -> Pair:
        """The pair of trial ``trial``, drawn from its own generator ``rng``."""

    # ----------------------------------------------------- shared helpers
    def uniform_configuration(
        self, rng: np.random.Generator, low: FloatArray | None = None, high: FloatArray | None = None
    ) -> FloatArray:
        """A configuration drawn uniformly in ``[low, high]`` per variable.

        ``low``/``high`` default to the robot's limits; where they are infinite
        (unbounded angles) the angle is drawn uniformly on the circle, ``[-pi, pi)``.
        """
        lo = self.robot.lower if low is None else low
        hi = self.robot.upper if high is None else high
        finite = np.isfinite(lo) & np.isfinite(hi)
        a = np.where(finite, lo, -math.pi)
        b = np.where(finite, hi, math.pi)
        return np.asarray(rng.uniform(a, b), dtype=float)

    def pair_from_configurations(self, start: FloatArray, target: FloatArray, name: str | None = None) -> Pair:
        """A pair whose target pose is the forward kinematics of ``target``."""
        q0 = self.robot.check_configuration(start, f"{self.field} start")
        q1 = self.robot.check_configuration(target, f"{self.field} target")
        return Pair(q0, Target.from_configuration(self.robot, q1), q1, name)

    def variable_index(self, name: str, field: str, *, bounded: bool = False) -> int:
        """Index of the configuration variable called ``name`` (``L0``, ``theta1``, ...)."""
        names = list(self.robot.names)
        valid = [n for n, b in zip(names, self.robot.bounded, strict=True) if b] if bounded else names
        if name not in valid:
            hint = "bounded variables of the robot" if bounded else "variables of the robot"
            raise UnknownName(field, name, valid, hint)
        return names.index(name)
