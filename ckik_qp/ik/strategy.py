"""The contract between the IK loop and every strategy.

Each iteration the loop hands a strategy a :class:`StepProblem` (configuration,
Jacobian, commanded twist, limits, time step) and receives a :class:`Step`: the
joint velocity to integrate for one ``dt`` and diagnostics. A strategy subclasses
:class:`Strategy` and gives either a compiled step
(:meth:`Strategy.compiled_step`, the ABI of :mod:`ckik_qp.ik.compiled_step`), which
the loop then runs in compiled code and which also serves :meth:`Strategy.compute`,
or a Python :meth:`Strategy.compute`, or both (``compute`` with richer diagnostics).
The package's strategies live in ``solvers/``, one per file; the registry is
:mod:`ckik_qp.ik.registry`.
"""

from __future__ import annotations

import inspect
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, ClassVar

import numpy as np

from ckik_qp import validation as val
from ckik_qp.exceptions import InvalidInput, StepFailed
from ckik_qp.ik.compiled_step import STATUS, CompiledStep
from ckik_qp.ik.settings import LoopSettings
from ckik_qp.model.robot import Robot
from ckik_qp.validation import BoolArray, FloatArray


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
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, float]:
        """``(q, jacobian, v, w, lower, upper, qd_max, dt)``, the leading arguments of the compiled-step
        ABI (:mod:`ckik_qp.ik.compiled_step`), as writable C-contiguous float arrays."""
        return (
            _writable(self.q),
            _writable(self.jacobian),
            _writable(self.v),
            _writable(self.w),
            _writable(self.lower),
            _writable(self.upper),
            _writable(self.qd_max),
            float(self.dt),
        )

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


class Strategy:
    """Base class of IK strategies.

    Subclasses set :attr:`name`, take their parameters as keyword-only
    constructor arguments (validated there, stored as attributes of the same
    name) and give a compiled step (:meth:`compiled_step`), a :meth:`compute`,
    or both. The base class provides the damping parameter, parameter
    introspection, a :meth:`compute` that runs the compiled step, and
    :meth:`reset`.

    Args:
        damping: The damping ``lambda`` of eq. (11), >= 0.
    """

    name: ClassVar[str] = ""
    #: One-line description for ``--help`` and reports.
    summary: ClassVar[str] = ""
    #: The loop settings this strategy is designed for (:class:`~ckik_qp.ik.settings.LoopSettings`
    #: field -> value), used wherever the caller leaves a setting unset (:meth:`loop_settings`):
    #: ``settings=None`` in :func:`~ckik_qp.ik.loop.solve` and the other entry points, or a key
    #: absent from a configuration's ``settings:``. Empty (the paper's loop) unless a strategy
    #: says otherwise; checked when the subclass is defined.
    loop_defaults: ClassVar[Mapping[str, Any]] = MappingProxyType({})

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        where = f"{cls.__name__}.loop_defaults"
        if not isinstance(cls.loop_defaults, Mapping):
            raise InvalidInput(where, cls.loop_defaults, "a mapping of LoopSettings fields to values")
        LoopSettings.from_mapping(cls.loop_defaults, where)
        cls.loop_defaults = MappingProxyType(dict(cls.loop_defaults))

    def __init__(self, *, damping: float = 1e-6) -> None:
        self.damping = val.real("damping", damping, minimum=0.0)

    @classmethod
    def loop_settings(cls, given: Mapping[str, Any] | None = None) -> LoopSettings:
        """The loop settings to run this strategy with: :attr:`loop_defaults`, then ``given`` over them.

        Args:
            given: The settings the caller set (a configuration's ``settings:`` with
                its overrides); the other fields take this strategy's
                :attr:`loop_defaults`, then :class:`~ckik_qp.ik.settings.LoopSettings`'s.

        Raises:
            InvalidInput: An unknown field or a bad value in ``given`` (named ``settings.<field>``).
        """
        return LoopSettings.from_mapping({**cls.loop_defaults, **(given or {})})

    def compiled_step(self) -> CompiledStep | None:
        """The compiled step the loop runs for this strategy, or ``None`` (the default: :meth:`compute`).

        A strategy that gives one and overrides :meth:`compute` too must make
        both compute the same velocity (the conformance tests compare them).
        """
        return None

    def compute(self, problem: StepProblem) -> Step:
        """Return the joint velocity for this iteration.

        The default runs :meth:`compiled_step` on ``problem`` with this
        instance's state (kept between calls, cleared by :meth:`reset`); a
        failed step (negative status) raises
        :class:`~ckik_qp.exceptions.StepFailed` with the step's status text.
        """
        step = self.compiled_step()
        if step is None:
            raise NotImplementedError(f"strategy {self.name!r} gives neither compiled_step() nor compute()")
        kernel = step.kernel
        n = problem.n
        state, ws = self._step_memory(n, kernel.state_entries(n), kernel.workspace_entries(n))
        qd = np.empty(n)
        held = np.empty(n, bool)
        scale = kernel.function(*problem.kernel_inputs(), step.parameter_array(), state, ws, qd, held)
        status = kernel.status_text(state)
        if state[STATUS] < 0.0:
            raise StepFailed(self.name, status)
        return Step(qd, held=held, scale=float(scale), status=status)

    def _step_memory(self, n: int, state_entries: int, workspace_entries: int) -> tuple[FloatArray, FloatArray]:
        """This instance's compiled-step state and workspace for ``n`` variables (made on first use)."""
        memory = self.__dict__.get("_step_memory_arrays")
        if memory is None or memory[0].shape[0] != state_entries or memory[1].shape[0] != workspace_entries:
            memory = (np.zeros(state_entries), np.empty(workspace_entries))
            self.__dict__["_step_memory_arrays"] = memory
        return memory

    def reset(self, robot: Robot) -> None:
        """Called once before each IK run: clears the compiled step's state (override to rebuild more,
        calling ``super().reset(robot)``)."""
        self.__dict__.pop("_step_memory_arrays", None)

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


def _writable(a: Any) -> FloatArray:
    """``a`` as a writable C-contiguous float array (itself when it already is one), as the ABI's signature wants."""
    if type(a) is np.ndarray and a.dtype == np.float64 and a.flags.writeable and a.flags.c_contiguous:
        return a
    return np.array(a, dtype=float, order="C")
