"""Samplers of start/target pairs for sweeps, one per module, and their registry.

``sampler: {kind: NAME, <options>}`` in a sweep config picks one by name:

* ``uniform`` (:mod:`.uniform`): start and target uniform within the limits;
* ``near_limit`` (:mod:`.near_limit`): bounded variables of the start exactly at a limit, target nearby;
* ``file`` (:mod:`.file`): pairs read from a CSV or YAML file.

A new sampler is one module here and one line in :data:`SAMPLERS`.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ckik_qp.exceptions import InvalidInput, UnknownName
from ckik_qp.model.robot import Robot
from experiments.sweeps.samplers.base import Pair, Sampler, fold, trial_rng, wrap_angle
from experiments.sweeps.samplers.file import FileSampler
from experiments.sweeps.samplers.near_limit import NearLimitSampler
from experiments.sweeps.samplers.uniform import UniformSampler

#: kind -> sampler class.
SAMPLERS: dict[str, type[Sampler]] = {cls.kind: cls for cls in (UniformSampler, NearLimitSampler, FileSampler)}


def available() -> list[str]:
    """Registered sampler kinds."""
    return list(SAMPLERS)


def create(spec: Any, robot: Robot, *, field: str = "sampler", base_dir: Path | None = None) -> Sampler:
    """Build a sampler from ``{kind: NAME, <options>}`` (as read from YAML).

    Raises:
        InvalidInput: Not a mapping, missing or unknown ``kind``, or bad options;
            the message names the key path.
    """
    if not isinstance(spec, Mapping):
        raise InvalidInput(field, spec, "a mapping {kind: " + " | ".join(SAMPLERS) + ", <options>}")
    data = dict(spec)
    if "kind" not in data:
        raise InvalidInput(f"{field}.kind", None, "one of " + ", ".join(repr(k) for k in SAMPLERS))
    kind = data.pop("kind")
    if not isinstance(kind, str) or kind not in SAMPLERS:
        raise UnknownName(f"{field}.kind", kind, list(SAMPLERS), "samplers")
    return SAMPLERS[kind].from_mapping(robot, data, field=field, base_dir=base_dir)


__all__ = [
    "SAMPLERS",
    "FileSampler",
    "NearLimitSampler",
    "Pair",
    "Sampler",
    "UniformSampler",
    "available",
    "create",
    "fold",
    "trial_rng",
    "wrap_angle",
]
