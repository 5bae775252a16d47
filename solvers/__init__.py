"""IK strategies for ckik-qp, one per module, and their registry.

:mod:`solvers.drm` is the dimension-reduced method of "Dimension Reduced
Instantaneous Inverse Kinematics for Configuration Variable Limits of Continuum
Manipulators" (2019, IEEE; the paper) and :mod:`solvers.crmrc` its baseline;
:mod:`solvers.hqp`, :mod:`solvers.sns`, :mod:`solvers.wln` and :mod:`solvers.radial` go beyond it.

A new strategy is one module here and one ``REGISTRY.register`` line below, or
no edit at all as a plugin (``{name: "module:Class"}`` in YAML, or the
``ckik_qp.strategies`` entry-point group; :mod:`ckik_qp.ik.registry`).
"""

from __future__ import annotations

from typing import Any

from ckik_qp.ik.registry import StrategyRegistry
from ckik_qp.ik.strategy import Strategy

from .crmrc import CRMRC
from .drm import DRM
from .hqp import HQP
from .radial import RadialQP
from .sns import SNS
from .wln import WLN

REGISTRY = StrategyRegistry()
REGISTRY.register(CRMRC)
REGISTRY.register(DRM)
REGISTRY.register(HQP)
REGISTRY.register(SNS)
REGISTRY.register(WLN)
REGISTRY.register(RadialQP)


def available() -> list[str]:
    """Names of the package's registered strategies."""
    return REGISTRY.names()


def create(spec: Any, **defaults: Any) -> Strategy:
    """Build a strategy from a name, ``"module:Class"`` or a ``{name: ..., <parameter>: ...}`` mapping."""
    return REGISTRY.create(spec, defaults=defaults)


__all__ = ["CRMRC", "DRM", "HQP", "REGISTRY", "SNS", "WLN", "RadialQP", "Strategy", "available", "create"]
