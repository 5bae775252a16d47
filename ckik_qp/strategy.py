"""The contract between the IK loop and every strategy, and the strategy registry.

Each iteration the loop hands a strategy a :class:`StepProblem` (configuration,
Jacobian, commanded twist, limits, time step) and receives a :class:`Step`: the
joint velocity to integrate for one ``dt`` and diagnostics. Strategies live in
the ``solvers`` package, one per file; they subclass :class:`Strategy`, write only
:meth:`Strategy.compute`, and are registered by one line in ``solvers/__init__.py``.
"""

from __future__ import annotations

import inspect
from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from . import validation as val
from .exceptions import InvalidInput, UnknownName
from .kernels import bool_workspace, workspace
from .robot import Robot
from .validation import BoolArray, FloatArray


def integrate(q: FloatArray, qd: FloatArray, dt: float) -> FloatArray:
    """The update of eqs. (6) and (13): ``q + dt * qd``.

    Strategies that check limits on the next configuration must use this very
    function, so that their check and the loop's update agree to the last bit.
    """
    return q + dt * qd


@dataclass(slots=True)
class StepProblem:
    """Everything a strategy may use in one iteration (treat it as read-only).

    Not frozen: it is built every iteration, and a frozen dataclass costs
    microseconds to construct.

    Attributes:
        q: ``(n,)`` current configuration (mm, rad).
        jacobian: ``(6, n)`` world-frame Jacobian at the gripper tip, linear rows first.
        v: ``(3,)`` commanded linear velocity, mm/s.
        w: ``(3,)`` commanded angular velocity, rad/s.
        lower: ``(n,)`` lower position limits (``-inf`` where unbounded).
        upper: ``(n,)`` upper position limits (``+inf`` where unbounded).
        qd_max: ``(n,)`` velocity limits (mm/s, rad/s).
        dt: Time step, s.
        prismatic: ``(n,)`` mask of prismatic variables (for eq. 12).
    """

    q: FloatArray
    jacobian: FloatArray
    v: FloatArray
    w: FloatArray
    lower: FloatArray
    upper: FloatArray
    qd_max: FloatArray
    dt: float
    prismatic: BoolArray | None = None

    @property
    def n(self) -> int:
        """Number of configuration variables."""
        return int(self.q.shape[0])

    @property
    def twist(self) -> FloatArray:
        """``[v; w]``, the commanded 6-vector."""
        return np.concatenate([self.v, self.w])

    @property
    def Jv(self) -> FloatArray:
        """Linear rows of the Jacobian, ``(3, n)``."""
        return self.jacobian[:3]

    @property
    def Jw(self) -> FloatArray:
        """Angular rows of the Jacobian, ``(3, n)``."""
        return self.jacobian[3:]

    def kernel_inputs(
        self,
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
        """``(q, jacobian, v, w, lower, upper, qd_max)``, the leading arguments of every
        compiled step kernel (``ckik_qp/kernels*.py``, ``ckik_qp/hqp_step.py``)."""
        return self.q, self.jacobian, self.v, self.w, self.lower, self.upper, self.qd_max

    def step_bounds(self) -> tuple[FloatArray, FloatArray]:
        """Velocity bounds that keep ``q + dt qd`` within the position limits.

        .. math:: \\max(-\\dot q_{max}, (q_{min} - q)/\\Delta t) \\le \\dot q
                  \\le \\min(\\dot q_{max}, (q_{max} - q)/\\Delta t)
        """
        lo = np.maximum(-self.qd_max, (self.lower - self.q) / self.dt)
        hi = np.minimum(self.qd_max, (self.upper - self.q) / self.dt)
        return lo, hi

    @classmethod
    def for_robot(
        cls, robot: Robot, q: FloatArray, jacobian: FloatArray, v: FloatArray, w: FloatArray, dt: float
    ) -> StepProblem:
        """Build the problem for ``robot`` with its own limits."""
        return cls(q, jacobian, v, w, robot.lower, robot.upper, robot.qd_max, dt, robot.prismatic)


@dataclass(slots=True)
class Step:
    """What a strategy returns for one iteration.

    Attributes:
        qd: ``(n,)`` joint velocity to integrate over ``dt`` (already scaled).
        held: ``(n,)`` mask of variables the strategy held still because of a
            limit (DRM's dropped variables, the QP's active position bounds), or
            ``None`` when the strategy does not hold any.
        scale: The uniform scaling coefficient of eq. (12) that was applied (1 if none).
        status: ``"ok"`` or a strategy/backend status text.
        info: Further strategy-specific diagnostics (e.g. QP fallbacks).
    """

    qd: FloatArray
    held: BoolArray | None = None
    scale: float = 1.0
    status: str = "ok"
    info: Mapping[str, Any] = field(default_factory=dict)


class Strategy(ABC):
    """Base class of IK strategies.

    Subclasses set :attr:`name`, take their parameters as keyword-only
    constructor arguments (validated there, stored as attributes of the same
    name) and implement :meth:`compute`. The base class provides the damping
    parameter, parameter introspection and a no-op :meth:`reset`.

    Args:
        damping: The damping ``lambda`` of eq. (11), >= 0.
    """

    name: ClassVar[str] = ""
    #: One-line description for ``--help`` and reports.
    summary: ClassVar[str] = ""

    def __init__(self, *, damping: float = 1e-6) -> None:
        self.damping = val.real("damping", damping, minimum=0.0)

    @abstractmethod
    def compute(self, problem: StepProblem) -> Step:
        """Return the joint velocity for this iteration."""

    def _workspace(self, n: int) -> tuple[FloatArray, BoolArray]:
        """Float and boolean workspaces for the compiled kernels, kept per instance."""
        ws = self.__dict__.get("_ws")
        if ws is None or ws[1].shape[0] != n:
            ws = (workspace(n), bool_workspace(n))
            self.__dict__["_ws"] = ws
        return ws

    def reset(self, robot: Robot) -> None:  # noqa: B027 - intentionally empty default
        """Called once before each IK run (strategies with solver state rebuild it here)."""

    def batch_kernel(self) -> tuple[int, tuple[float, ...]] | None:
        """The compiled step the batched engine may use instead of :meth:`compute`.

        Returns ``(kind, params)`` with ``kind`` one of the ``KERNEL_*`` codes of
        :mod:`ckik_qp.compiled` and ``params`` its float parameters, or ``None``
        (the default): the batched engine then calls :meth:`compute` per trial.
        A strategy that returns a kernel must compute exactly what
        :meth:`compute` computes (a test compares both engines).
        """
        return None

    @classmethod
    def parameter_names(cls) -> tuple[str, ...]:
        """Names of the keyword parameters the constructor accepts."""
        names: list[str] = []
        for klass in cls.__mro__:
            init = klass.__dict__.get("__init__")
            if init is None:
                continue
            for p in inspect.signature(init).parameters.values():
                if p.kind is inspect.Parameter.KEYWORD_ONLY and p.name not in names:
                    names.append(p.name)
        return tuple(names)

    def parameters(self) -> dict[str, Any]:
        """The parameter values of this instance (plain Python types)."""
        out: dict[str, Any] = {}
        for k in self.parameter_names():
            v = getattr(self, k)
            out[k] = v.value if hasattr(v, "value") else v
        return out

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.parameters().items())
        return f"{type(self).__name__}({args})"


class StrategyRegistry:
    """Name -> strategy class, with construction from config mappings."""

    def __init__(self) -> None:
        self._classes: dict[str, type[Strategy]] = {}

    def register(self, cls: type[Strategy]) -> type[Strategy]:
        """Add a strategy class under ``cls.name`` (usable as a decorator)."""
        if not cls.name:
            raise InvalidInput("Strategy.name", cls.name, "a non-empty name")
        self._classes[cls.name] = cls
        return cls

    def names(self) -> list[str]:
        """Registered names, in registration order."""
        return list(self._classes)

    def get(self, name: Any, field: str = "strategy") -> type[Strategy]:
        """The class registered as ``name``."""
        if not isinstance(name, str) or name not in self._classes:
            raise UnknownName(field, name, self.names(), "registered strategies")
        return self._classes[name]

    def create(self, spec: Any, *, defaults: Mapping[str, Any] | None = None, field: str = "strategy") -> Strategy:
        """Build a strategy from a name or a mapping ``{name: ..., <parameter>: ...}``.

        Args:
            spec: ``"drm"`` or ``{"name": "drm", "damping": 1e-4}``.
            defaults: Parameter values used where ``spec`` gives none and the
                strategy accepts them (e.g. the settings' ``damping``).
            field: Name used in error messages.
        """
        if isinstance(spec, str):
            name, params = spec, {}
        elif isinstance(spec, Mapping):
            params = dict(spec)
            if "name" not in params:
                raise InvalidInput(
                    f"{field}.name", None, "the name of a registered strategy: " + ", ".join(self.names())
                )
            name = params.pop("name")
        else:
            raise InvalidInput(field, spec, "a strategy name or a mapping {name: ..., <parameter>: ...}")
        cls = self.get(name, f"{field}.name" if isinstance(spec, Mapping) else field)
        valid = cls.parameter_names()
        for key in params:
            if key not in valid:
                raise UnknownName(f"{field}.{key}", key, list(valid), f"parameters of {name!r}")
        merged = {k: v for k, v in (defaults or {}).items() if k in valid}
        merged.update(params)
        try:
            return cls(**merged)
        except InvalidInput as e:
            raise InvalidInput(f"{field}.{e.field}", e.value, e.expected) from None
