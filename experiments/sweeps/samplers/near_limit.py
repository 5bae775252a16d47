"""``near_limit``: starts with bounded variables exactly at a limit, targets nearby.

Each trial draws a start configuration uniformly (as ``uniform``), then puts
``count`` of the candidate ``variables`` (default: every bounded variable, ``L0``
and each ``theta_t``), chosen at random without repetition, exactly at one of
their limits (``side``: the lower, the upper, or either at random). The target
configuration is the start plus a uniform offset in ``[-spread, spread]`` on every
variable (``spread.length`` in mm for ``L0``, ``spread.angle`` in rad for every
angle), reflected back into the limits for bounded variables
(:func:`~experiments.sweeps.samplers.base.fold`) and wrapped onto the circle for
unbounded ones; the target pose is its forward kinematics. These are the
situations of the paper's Table III: a start at a limit with a target a short way
off, where clamping and dimension reduction behave differently.

YAML::

    sampler:
      kind: near_limit
      variables: [L0, theta1, theta2]   # optional; names of bounded variables
      count: [1, 2]                     # how many at a limit: an integer or [min, max]
      side: both                        # lower | upper | both
      spread: {length: 10.0, angle: 0.3}  # mm, rad
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field

from ckik_qp import validation as val
from ckik_qp.exceptions import InvalidInput
from experiments.config.schema import Real, StrictModel
from experiments.sweeps.samplers.base import Pair, Sampler, fold, wrap_angle


class Spread(StrictModel):
    """Half-widths of the target offset: ``length`` in mm (``L0``), ``angle`` in rad (every angle)."""

    length: Real = 10.0
    angle: Real = 0.3


class NearLimitOptions(StrictModel):
    """Keys of ``sampler:`` for ``kind: near_limit``."""

    variables: list[str] | None = None
    count: int | list[int] = 1
    side: Literal["lower", "upper", "both"] = "both"
    spread: Spread = Field(default_factory=Spread)


class NearLimitSampler(Sampler):
    """Starts with one or more bounded variables at a limit, targets a short way off."""

    kind = "near_limit"
    summary = "start with bounded variables exactly at a limit, target within a configurable spread"
    Options = NearLimitOptions
    options: NearLimitOptions

    def check(self) -> None:
        opts, f = self.options, self.field
        bounded = [n for n, b in zip(self.robot.names, self.robot.bounded, strict=True) if b]
        names = opts.variables if opts.variables is not None else bounded
        if not names:
            raise InvalidInput(f"{f}.variables", names, "a non-empty list of bounded variables: " + ", ".join(bounded))
        idx = [self.variable_index(n, f"{f}.variables[{i}]", bounded=True) for i, n in enumerate(names)]
        if len(set(idx)) != len(idx):
            raise InvalidInput(f"{f}.variables", names, "names without repeats")
        if isinstance(opts.count, int):
            lo = hi = val.integer(f"{f}.count", opts.count, minimum=1)
        else:
            if len(opts.count) != 2:
                got = f"got a list of length {len(opts.count)}"
                raise InvalidInput(f"{f}.count", opts.count, f"an integer or [min, max] ({got})")
            lo = val.integer(f"{f}.count[0]", opts.count[0], minimum=1)
            hi = val.integer(f"{f}.count[1]", opts.count[1], minimum=1)
            if lo > hi:
                raise InvalidInput(f"{f}.count", opts.count, "[min, max] with min <= max (inverted)")
        if hi > len(idx):
            raise InvalidInput(f"{f}.count", opts.count, f"at most {len(idx)}, the number of candidate variables")
        length = val.real(f"{f}.spread.length", opts.spread.length, minimum=0.0, strict=True)
        angle = val.real(f"{f}.spread.angle", opts.spread.angle, minimum=0.0, strict=True)
        self.candidates = np.array(idx)
        self.count_range = (lo, hi)
        self.spread = np.where(self.robot.prismatic, length, angle)

    def draw(self, rng: np.random.Generator, trial: int) -> Pair:
        robot = self.robot
        start = self.uniform_configuration(rng)
        lo, hi = self.count_range
        k = int(rng.integers(lo, hi + 1))
        chosen = rng.choice(self.candidates, size=k, replace=False)
        sides = rng.integers(0, 2, size=k)  # drawn whatever `side` is, so streams do not depend on it
        for i, s in zip(chosen, sides, strict=True):
            upper = self.options.side == "upper" or (self.options.side == "both" and s == 1)
            start[i] = robot.upper[i] if upper else robot.lower[i]
        target = start + rng.uniform(-1.0, 1.0, size=robot.n) * self.spread
        b = robot.bounded
        target[b] = fold(target[b], robot.lower[b], robot.upper[b])
        target[~b] = wrap_angle(target[~b])
        return self.pair_from_configurations(start, target)
