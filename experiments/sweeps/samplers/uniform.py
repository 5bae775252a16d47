"""``uniform``: start and target configurations drawn uniformly within the limits.

Every trial draws a start configuration and, independently, a target
configuration; the target pose is the forward kinematics of the latter, so every
target is reachable. Bounded variables (``L0``, ``theta_t``) are uniform within
their limits (or within a narrower ``ranges`` entry); unbounded angles (``phi``,
``delta_t``) are uniform on the circle, reported in ``[-pi, pi)``, unless a
``ranges`` entry restricts them.

YAML::

    sampler:
      kind: uniform
      ranges:               # optional, per variable: [low, high] in mm or rad
        L0: [20, 130]       # must lie within the robot's limits for bounded variables
        phi: [-0.5, 0.5]
"""

from __future__ import annotations

import numpy as np
from pydantic import Field

from ckik_qp import validation as val
from ckik_qp.exceptions import InvalidInput
from experiments.config.schema import Real, StrictModel
from experiments.sweeps.samplers.base import Pair, Sampler


class UniformOptions(StrictModel):
    """Keys of ``sampler:`` for ``kind: uniform``."""

    ranges: dict[str, list[Real]] = Field(default_factory=dict)


class UniformSampler(Sampler):
    """Independent uniform start and target configurations."""

    kind = "uniform"
    summary = "start and target configurations uniform within the limits (angles on the circle)"
    Options = UniformOptions
    options: UniformOptions

    def check(self) -> None:
        opts = self.options
        lo, hi = self.robot.lower.copy(), self.robot.upper.copy()
        for name, value in opts.ranges.items():
            where = f"{self.field}.ranges.{name}"
            i = self.variable_index(name, where)
            a, b = val.interval(where, value)
            if self.robot.bounded[i] and (a < self.robot.lower[i] or b > self.robot.upper[i]):
                raise InvalidInput(
                    where,
                    [a, b],
                    f"an interval within the limits of {name} [{self.robot.lower[i]:g}, {self.robot.upper[i]:g}]",
                )
            lo[i], hi[i] = a, b
        self.low, self.high = lo, hi

    def draw(self, rng: np.random.Generator, trial: int) -> Pair:
        start = self.uniform_configuration(rng, self.low, self.high)
        target = self.uniform_configuration(rng, self.low, self.high)
        return self.pair_from_configurations(start, target)
