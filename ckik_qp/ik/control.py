"""One control step in one call: :func:`step` and the stateful :class:`Controller`.

:func:`ckik_qp.solve` runs the IK loop to convergence. A control loop (a
teleoperation loop at 1 kHz, a robot's servo loop) needs one iteration at a time
instead: from the configuration the robot is at and the target the operator
holds, the joint velocity to command and the configuration it leads to. That is
one iteration of the loop of Fig. 2 (eqs. 4-6, 13), with the loop's own rules
(:mod:`ckik_qp.ik.rules`):

1. forward kinematics, Jacobian, pose error ``(eps_p, eps_R)`` (eq. 4) and
   commanded twist (eq. 5) at ``q`` (:func:`ckik_qp.model.kernels.evaluate`);
2. the strategy's joint velocity ``qd`` (its compiled step, or its
   :meth:`~ckik_qp.ik.strategy.Strategy.compute`);
3. the update ``q + dt qd`` and the last guard, clipping into the limits
   (:func:`~ckik_qp.ik.rules.guard_update`), then, with
   ``theta_boundary = "reflect"``, the reflection of a negative ``theta``
   (:func:`~ckik_qp.ik.rules.reflect_thetas`).

Stepping a :class:`Controller` from a start towards a fixed target therefore
visits, bit for bit, the configurations of :func:`ckik_qp.solve` (the tests
check it for every registered strategy); it never stops by itself: the result
says when the loop would have (:attr:`StepResult.converged`).

A :class:`Controller` keeps what a run keeps between iterations: the strategy's
warm state (active sets, previous solutions) and every buffer, so a call of a
compiled strategy is one call into machine code. The machine code reaches the
strategy's compiled step through its address (:data:`~ckik_qp.ik.compiled_step.step_at`),
so the cost per call is the step's own plus about a microsecond;
``ckik bench --section control`` measures it.

Example::

    import ckik_qp, solvers

    robot = ckik_qp.paper()
    controller = ckik_qp.Controller(robot, "drm")
    q = robot.check_configuration([150.0, 0.3, 0.5, 0.2, 0.4, 0.1])
    target = ckik_qp.Target.from_configuration(robot, [160.0, 0.0, 0.6, 0.4, 0.5, 0.3])
    for _ in range(2000):
        result = controller.step(q, target)
        if result.converged:
            break
        q = result.q
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from ckik_qp import validation as val
from ckik_qp.compiled.jit import HAVE_NUMBA, is_cached, jit, jit_inline
from ckik_qp.compiled.workspace import workspace
from ckik_qp.exceptions import InvalidInput, QPError
from ckik_qp.ik import rules
from ckik_qp.ik.compiled_step import STATUS, STEP_OK, CompiledStep, ok_status, step_at, step_kernel
from ckik_qp.ik.engine import step_arrays, step_limits
from ckik_qp.ik.registry import default_registry
from ckik_qp.ik.results import Failure
from ckik_qp.ik.settings import LoopSettings
from ckik_qp.ik.strategy import StepProblem, Strategy
from ckik_qp.model.kernels import evaluate
from ckik_qp.model.robot import Robot
from ckik_qp.model.task import Target, TwistMode
from ckik_qp.validation import BoolArray, FloatArray

_F64 = np.dtype(float)

#: Codes of one control iteration (those of :mod:`ckik_qp.ik.rules` where they mean the same).
STEPPED = rules.RUNNING  #: the update was applied
STEP_FAILED = rules.STEP_FAILED  #: the strategy's step failed; no update
NON_FINITE = rules.NON_FINITE  #: a NaN or an infinity in the Jacobian, error, twist or velocity; no update
BAD_CONFIGURATION = 100  #: ``q`` has the wrong length, a non-finite entry or an entry outside the limits


class StepResult(NamedTuple):
    """One control step: the velocity to command, the next configuration, and why.

    A named tuple (immutable, cheap to make): read its fields by name.

    Attributes:
        qd: ``(n,)`` the strategy's joint velocity, mm/s and rad/s (zeros when
            :attr:`failure` is set).
        q: ``(n,)`` the next configuration: ``q + dt qd``, clipped into the limits
            by the loop's guard, ``theta`` reflected when the settings say so (the
            input ``q`` when :attr:`failure` is set: no update).
        position_error: ``eps_p`` at the input ``q``, mm (eq. 4).
        orientation_error: ``eps_R`` at the input ``q``, rad.
        converged: Both errors were below the settings' tolerances at the input
            ``q``: the IK loop would have stopped there (the step is computed anyway).
        held: ``(n,)`` the variables the strategy held at a limit, or ``None`` when
            it reports none (a Python strategy's ``Step.held = None``).
        clipped: ``(n,)`` the variables the guard clipped (for DRM and the QP this
            never happens; for CRMRC it is the clamp).

    Every array is the result's own: each call writes into fresh rows of
    blocks the controller allocates (:data:`ROWS` calls per block), never into
    an earlier result's.
        scale: The uniform scaling coefficient of eq. (12) the strategy applied.
        status: The strategy's (or QP backend's) status text, ``"ok"`` normally.
        failure: ``None``, or :attr:`Failure.QP_FAILED <ckik_qp.ik.results.Failure.QP_FAILED>`
            (the step failed) or :attr:`Failure.NON_FINITE <ckik_qp.ik.results.Failure.NON_FINITE>`:
            the loop would end a run here.
        reflections: ``theta`` entries reflected at the chart boundary in this step.
    """

    qd: FloatArray
    q: FloatArray
    position_error: float
    orientation_error: float
    converged: bool
    held: BoolArray | None
    clipped: BoolArray
    scale: float
    status: str
    failure: Failure | None
    reflections: int

    @property
    def ok(self) -> bool:
        """Whether the update was applied (:attr:`failure` is ``None``)."""
        return self.failure is None


# ------------------------------------------------------------------ the compiled iteration
class _Buffers:
    """Without numba: the fields of :func:`_new_buffers` as attributes."""

    def __init__(self, **fields: Any) -> None:
        self.__dict__.update(fields)


#: Fields of a controller's buffers, in the order :func:`_new_buffers` takes them, and their kinds
#: (``int``, ``float``, ``bool``: scalars; ``vector``, ``mask``, ``matrix``, ``masks``: float, bool, 2-D float
#: and 2-D bool arrays). Each call writes its outputs into a fresh row of the ``*_rows`` blocks (``qd``,
#: ``held``, ``q_next`` and ``clipped`` are that row), so a result owns its arrays without a copy.
BUFFER_FIELDS: tuple[tuple[str, str], ...] = (
    ("step_c", "int"),  # the compiled step's C-wrapper address (0 without a compiled step)
    ("step_jit", "int"),  # its numba-ABI address
    ("params", "vector"),  # the step's parameters
    ("state", "vector"),  # the step's state, kept between calls (entry STATUS: the status code)
    ("step_ws", "vector"),  # the step's workspace
    ("model_ws", "vector"),  # the model kernels' workspace
    ("lengths", "vector"),  # (N,) segment lengths, mm
    ("offsets", "vector"),  # (N,) straight lengths after each segment, mm
    ("robot_lower", "vector"),  # (n,) the robot's lower limits: what q must respect
    ("robot_upper", "vector"),  # (n,) the robot's upper limits (also the strategy's)
    ("lower", "vector"),  # (n,) the lower limits the strategy sees (-theta_max for reflected theta)
    ("qd_max", "vector"),  # (n,) velocity limits
    ("reflectable", "mask"),  # (n,) the reflected theta entries
    ("dt", "float"),  # s
    ("v_lim", "float"),  # mm/s
    ("w_lim", "float"),  # rad/s
    ("saturated", "bool"),  # twist mode "saturated"
    ("reflect", "bool"),  # any reflectable entry
    ("J", "matrix"),  # (6, n) Jacobian at q
    ("twist", "vector"),  # (6,) commanded [v; w]
    ("qd", "vector"),  # (n,) the strategy's velocity: this call's row of qd_rows
    ("held", "mask"),  # (n,) this call's row of held_rows
    ("q_next", "vector"),  # (n,) the guarded update: this call's row of q_next_rows
    ("clipped", "mask"),  # (n,) this call's row of clipped_rows
    ("qd_rows", "matrix"),  # (ROWS, n) the qd of this block's calls
    ("held_rows", "masks"),  # (ROWS, n)
    ("q_next_rows", "matrix"),  # (ROWS, n)
    ("clipped_rows", "masks"),  # (ROWS, n)
)
#: Calls of a controller per block of output rows (a new block is allocated after that many).
ROWS = 256

if HAVE_NUMBA:
    from numba import types
    from numba.experimental import structref

    @structref.register
    class _BuffersType(types.StructRef):
        """The numba type of a controller's buffers (a mutable struct of arrays and scalars)."""

        def preprocess_fields(self, fields: Any) -> Any:
            return tuple((name, types.unliteral(typ)) for name, typ in fields)

    class _BuffersProxy(structref.StructRefProxy):
        """The Python handle of a controller's buffers (their fields are read in compiled code only)."""

    structref.define_boxing(_BuffersType, _BuffersProxy)

    _KINDS = {
        "int": types.int64,
        "float": types.float64,
        "bool": types.boolean,
        "vector": types.float64[::1],
        "mask": types.boolean[::1],
        "matrix": types.float64[:, ::1],
        "masks": types.boolean[:, ::1],
    }
    _BUFFERS = _BuffersType([(name, _KINDS[kind]) for name, kind in BUFFER_FIELDS])

    def _new_buffers_py(
        step_c: int,
        step_jit: int,
        params: FloatArray,
        state: FloatArray,
        step_ws: FloatArray,
        model_ws: FloatArray,
        lengths: FloatArray,
        offsets: FloatArray,
        robot_lower: FloatArray,
        robot_upper: FloatArray,
        lower: FloatArray,
        qd_max: FloatArray,
        reflectable: BoolArray,
        dt: float,
        v_lim: float,
        w_lim: float,
        saturated: bool,
        reflect: bool,
        J: FloatArray,
        twist: FloatArray,
        qd: FloatArray,
        held: BoolArray,
        q_next: FloatArray,
        clipped: BoolArray,
        qd_rows: FloatArray,
        held_rows: BoolArray,
        q_next_rows: FloatArray,
        clipped_rows: BoolArray,
    ) -> Any:
        c: Any = structref.new(_BUFFERS)  # type: ignore[call-arg]  # numba's typing of intrinsics
        c.step_c = step_c
        c.step_jit = step_jit
        c.params = params
        c.state = state
        c.step_ws = step_ws
        c.model_ws = model_ws
        c.lengths = lengths
        c.offsets = offsets
        c.robot_lower = robot_lower
        c.robot_upper = robot_upper
        c.lower = lower
        c.qd_max = qd_max
        c.reflectable = reflectable
        c.dt = dt
        c.v_lim = v_lim
        c.w_lim = w_lim
        c.saturated = saturated
        c.reflect = reflect
        c.J = J
        c.twist = twist
        c.qd = qd
        c.held = held
        c.q_next = q_next
        c.clipped = clipped
        c.qd_rows = qd_rows
        c.held_rows = held_rows
        c.q_next_rows = q_next_rows
        c.clipped_rows = clipped_rows
        return c

    _new_buffers: Any = jit(_new_buffers_py)
else:  # pragma: no cover - the no-numba environment runs it

    def _new_buffers(*values: Any) -> Any:
        return _Buffers(**{name: v for (name, _), v in zip(BUFFER_FIELDS, values, strict=True)})


@jit_inline
def _use_row(c: Any, k: int) -> None:
    """Make row ``k`` of the output blocks this call's ``qd``, ``held``, ``q_next`` and ``clipped``."""
    c.qd = c.qd_rows[k]
    c.held = c.held_rows[k]
    c.q_next = c.q_next_rows[k]
    c.clipped = c.clipped_rows[k]


@jit
def _use_row_call(c: Any, k: int) -> None:
    """:func:`_use_row` as a call from Python."""
    _use_row(c, k)


@jit
def _set_blocks(c: Any, qd_rows: FloatArray, held_rows: BoolArray, q_next_rows: FloatArray, clipped_rows: Any) -> None:
    """Give the buffers new output blocks (when a controller has used every row of the last ones)."""
    c.qd_rows = qd_rows
    c.held_rows = held_rows
    c.q_next_rows = q_next_rows
    c.clipped_rows = clipped_rows


@jit_inline
def _evaluate(c: Any, q: FloatArray, p_t: FloatArray, R_t: FloatArray) -> tuple[int, float, float]:
    """Check ``q``, then the model work of one iteration at ``q`` into ``c.J`` and ``c.twist``.

    Returns ``(code, eps_p, eps_R)``: :data:`BAD_CONFIGURATION` (errors NaN),
    :data:`NON_FINITE` or :data:`STEPPED` (go on).
    """
    n = c.robot_lower.shape[0]
    if q.shape[0] != n:
        return BAD_CONFIGURATION, math.nan, math.nan
    for i in range(n):
        if not (c.robot_lower[i] <= q[i] <= c.robot_upper[i]) or not math.isfinite(q[i]):
            return BAD_CONFIGURATION, math.nan, math.nan
    e_p, e_r, finite = evaluate(
        q, c.lengths, c.offsets, p_t, R_t, c.dt, c.v_lim, c.w_lim, c.saturated, c.J, c.twist, c.model_ws
    )
    return (STEPPED if finite else NON_FINITE), e_p, e_r


@jit_inline
def _advance(c: Any, q: FloatArray) -> tuple[int, float, int]:
    """The guarded update of ``c.qd`` into ``c.q_next`` and the reflections.

    Returns ``(code, largest clipped distance, reflections)``; a non-finite
    velocity gives :data:`NON_FINITE` and ``c.q_next = q``.
    """
    clip, _moved, finite = rules.guard_update(q, c.qd, c.dt, c.lower, c.robot_upper, c.q_next, c.clipped)
    if not finite:
        for i in range(q.shape[0]):
            c.q_next[i] = q[i]
        return NON_FINITE, 0.0, 0
    reflections = rules.reflect_thetas(c.q_next, c.reflectable) if c.reflect else 0
    return STEPPED, clip, reflections


def _iteration_py(
    c: Any, q: FloatArray, p_t: FloatArray, R_t: FloatArray, k: int
) -> tuple[int, float, float, float, int, float]:
    """One control iteration with the compiled step at ``c.step_c``/``c.step_jit``, outputs in row ``k``.

    Returns ``(code, eps_p, eps_R, scale, reflections, the step's status code)``; on any code but
    :data:`STEPPED`, ``c.q_next = q``, ``c.qd = 0`` and no variable is held or clipped.
    """
    _use_row(c, k)
    code, e_p, e_r = _evaluate(c, q, p_t, R_t)
    scale = 1.0
    reflections = 0
    if code == STEPPED:
        step = step_at(c.step_c, c.step_jit)
        scale = step(
            q, c.J, c.twist[0:3], c.twist[3:6], c.lower, c.robot_upper, c.qd_max, c.dt, c.params, c.state,
            c.step_ws, c.qd, c.held,
        )  # fmt: skip
        if c.state[STATUS] < 0.0:
            code = STEP_FAILED
        else:
            code, _clip, reflections = _advance(c, q)
    if code != STEPPED:
        for i in range(c.q_next.shape[0]):
            c.q_next[i] = q[i] if code != BAD_CONFIGURATION else math.nan
            c.qd[i] = 0.0
            c.held[i] = False
            c.clipped[i] = False
    return code, e_p, e_r, scale, reflections, c.state[STATUS]


@jit
def _evaluate_call(c: Any, q: FloatArray, p_t: FloatArray, R_t: FloatArray) -> tuple[int, float, float]:
    """:func:`_evaluate` as a call from Python (the path of strategies without a compiled step)."""
    return _evaluate(c, q, p_t, R_t)


@jit
def _advance_call(c: Any, q: FloatArray) -> tuple[int, float, int]:
    """:func:`_advance` as a call from Python."""
    return _advance(c, q)


_iteration: Any = jit(_iteration_py) if HAVE_NUMBA else None


# ------------------------------------------------------------------ the Python side
#: ``tuple.__new__``: makes a :class:`StepResult` from its 11 fields in one call (its ``__new__``
#: takes them as Python arguments, a few hundred nanoseconds more).
_new_result = tuple.__new__


def _strategy(spec: Any) -> Strategy:
    """``spec`` itself when it is a :class:`Strategy`, else the strategy the default registry builds from it."""
    if isinstance(spec, Strategy):
        return spec
    return default_registry().create(spec)


class Controller:
    """A strategy stepping a robot one control period at a time, with its state kept between calls.

    Build it once per robot, strategy and settings; call :meth:`step` every
    period. Everything the iteration needs is allocated here; the strategy's
    warm state (active sets, previous solutions) carries from one call to the
    next, as it does between the iterations of :func:`ckik_qp.solve`, until
    :meth:`reset`.

    Args:
        robot: The manipulator.
        strategy: A :class:`~ckik_qp.ik.strategy.Strategy` instance, or a spec the
            package's registry builds one from: ``"drm"``, ``"module:Class"`` or
            ``{"name": "hqp", "backend": "osqp"}``. The instance's parameters are
            read here: build a new controller after changing them.
        settings: Loop settings: ``dt``, the twist limits and mode, the
            tolerances behind :attr:`StepResult.converged`, ``theta_boundary``
            (``None``: the strategy's :meth:`~ckik_qp.ik.strategy.Strategy.loop_settings`,
            the defaults of Sec. IV with its ``loop_defaults`` over them).
            ``max_iterations`` and the stall settings do not apply to single steps.
        compiled: Run the strategy's compiled step when it has one (``False``: its
            :meth:`~ckik_qp.ik.strategy.Strategy.compute`, as ``solve(..., compiled=False)``).

    Raises:
        InvalidInput: A bad robot, strategy spec or settings.
    """

    __slots__ = (
        "_J",
        "_R_t",
        "_buffers",
        "_call",
        "_k",
        "_kernel",
        "_last_q",
        "_lower",
        "_orientation_tolerance",
        "_p_t",
        "_position_tolerance",
        "_qd_max",
        "_rows",
        "_state",
        "_status_text",
        "_target",
        "_twist",
        "_upper",
        "robot",
        "settings",
        "strategy",
    )

    def __init__(
        self, robot: Robot, strategy: Any, settings: LoopSettings | None = None, *, compiled: bool = True
    ) -> None:
        val.instance("robot", robot, Robot, "a ckik_qp.Robot")
        if settings is not None:
            val.instance("settings", settings, LoopSettings, "LoopSettings")
        self.robot = robot
        self.strategy = _strategy(strategy)
        self.settings = settings if settings is not None else self.strategy.loop_settings()
        n = robot.n
        cfg = self.settings
        lower, reflectable = step_limits(robot, cfg)
        fast = self.strategy.compiled_step() if compiled and HAVE_NUMBA else None
        self._kernel = fast.kernel if fast is not None else None
        entries = self._kernel.state_entries(n) if self._kernel is not None else 1
        work = self._kernel.workspace_entries(n) if self._kernel is not None else 1
        addresses = self._kernel.addresses() if self._kernel is not None else (0, 0)
        params = fast.parameter_array() if fast is not None else np.zeros(1)
        self._state = np.zeros(entries)
        self._J = np.zeros((6, n))
        self._twist = np.zeros(6)
        blocks = _blocks(n)
        self._rows = _rows_of(blocks)
        self._k = 0  # the row of the next call
        self._lower = np.ascontiguousarray(lower, dtype=float)
        self._upper = np.array(robot.upper, dtype=float)
        self._qd_max = np.array(robot.qd_max, dtype=float)
        self._buffers = _new_buffers(
            addresses[0],
            addresses[1],
            params,
            self._state,
            np.empty(work),
            workspace(n),
            np.array(robot.lengths, dtype=float),
            np.array(robot.offsets, dtype=float),
            np.array(robot.lower, dtype=float),
            self._upper,
            self._lower,
            self._qd_max,
            np.array(reflectable, dtype=bool),
            float(cfg.dt),
            float(cfg.v_lim),
            float(cfg.w_lim),
            cfg.twist is TwistMode.SATURATED,
            bool(reflectable.any()),
            self._J,
            self._twist,
            *(block[0] for block in blocks),  # qd, held, q_next, clipped: row 0 until the first call
            *blocks,
        )
        self._call = _machine_code() if self._kernel is not None else None
        status_text = self._kernel.status_text if self._kernel is not None else ok_status
        self._status_text = None if status_text is ok_status else status_text  # None: always "ok"
        self._position_tolerance = cfg.position_tolerance
        self._orientation_tolerance = cfg.orientation_tolerance
        self._target: Any = None
        self._last_q: Any = None
        self._p_t = np.zeros(3)
        self._R_t = np.eye(3)
        self.reset()

    def reset(self) -> None:
        """Forget the strategy's warm state: the next :meth:`step` starts as the first iteration of a run."""
        self._state[:] = 0.0
        if self._kernel is None:
            self.strategy.reset(self.robot)

    def step(self, q: ArrayLike, target: Target | ArrayLike) -> StepResult:
        """One control step from ``q`` towards ``target``.

        Args:
            q: ``(n,)`` the current configuration (mm, rad), within the robot's limits.
                A C-contiguous float64 array is used as is; anything else is
                validated and converted first (slower).
            target: The target pose (:class:`~ckik_qp.model.task.Target`), or a
                configuration whose forward kinematics is the target. A target
                used in consecutive calls is read once.

        Returns:
            The step; a failed one (:attr:`StepResult.failure`) applies no update.

        Raises:
            InvalidInput: ``q`` has the wrong length, a non-finite entry or an entry
                outside the limits (the message names it), or ``target`` is neither
                a ``Target`` nor a configuration.
        """
        if q is not self._last_q and (
            type(q) is not np.ndarray or q.dtype is not _F64 or q.ndim != 1 or not q.flags.c_contiguous
        ):  # (the q of the last result is known to be such an array)
            q = np.ascontiguousarray(self.robot.check_configuration(q, "q"))  # it may return a strided view
        if target is not self._target:
            self._use_target(target)
        k = self._k
        if k == ROWS:  # every row of the output blocks is some earlier result's: new blocks
            k = self._new_blocks()
        self._k = k + 1
        qd_rows, held_rows, q_next_rows, clipped_rows = self._rows
        call = self._call
        if call is not None:
            code, e_p, e_r, scale, reflections, status_code = call(self._buffers, q, self._p_t, self._R_t, k)
            text = self._status_text
            status = "ok" if text is None or status_code == STEP_OK else text(self._state)  # (the ABI: 0 is "ok")
            held: BoolArray | None = held_rows[k]
        else:
            code, e_p, e_r, scale, reflections, status, held = self._python_step(q, k)
        if code == BAD_CONFIGURATION:
            self.robot.check_configuration(q, "q")  # raises with the offending entry
            raise InvalidInput("q", np.asarray(q).tolist(), f"a configuration of {self.robot.n} finite values")
        q_next = q_next_rows[k]
        self._last_q = q_next
        return _new_result(
            StepResult,
            (
                qd_rows[k],
                q_next,
                e_p,
                e_r,
                e_p < self._position_tolerance and e_r < self._orientation_tolerance,
                held,
                clipped_rows[k],
                scale,
                status,
                None if code == STEPPED else (Failure.QP_FAILED if code == STEP_FAILED else Failure.NON_FINITE),
                reflections,
            ),
        )

    def _new_blocks(self) -> int:
        """Allocate new output blocks (the old rows stay with the results that hold them); returns row 0."""
        blocks = _blocks(self.robot.n)
        _set_blocks(self._buffers, *blocks)
        self._rows = _rows_of(blocks)
        return 0

    def _use_target(self, target: Any) -> None:
        """Read ``target`` into the controller (a ``Target``'s own arrays when they are C-contiguous)."""
        if not isinstance(target, Target):
            if isinstance(target, (str, bytes)) or not isinstance(target, (list, tuple, np.ndarray)):
                raise InvalidInput("target", target, f"a ckik_qp.Target or a configuration of {self.robot.n} values")
            target = Target.from_configuration(self.robot, target, field="target")
        p, R = target.position, target.rotation
        self._p_t = p if p.flags.c_contiguous and p.dtype is _F64 else np.ascontiguousarray(p, dtype=float)
        self._R_t = R if R.flags.c_contiguous and R.dtype is _F64 else np.ascontiguousarray(R, dtype=float)
        self._target = target

    def _python_step(self, q: FloatArray, k: int) -> tuple[int, float, float, float, int, str, BoolArray | None]:
        """One iteration through :meth:`Strategy.compute` (strategies without a compiled step, or no numba)."""
        b = self._buffers
        _use_row_call(b, k)
        code, e_p, e_r = _evaluate_call(b, q, self._p_t, self._R_t)
        scale, reflections, status, held = 1.0, 0, "ok", None
        if code == STEPPED:
            code, scale, status, held = self._compute(q, k)
            if code == STEPPED:
                code, _clip, reflections = _advance_call(b, q)
        if code != STEPPED:
            qd_rows, held_rows, q_next_rows, clipped_rows = self._rows
            qd_rows[k][:] = 0.0  # (the rows are views: write into them)
            q_next_rows[k][:] = q if code != BAD_CONFIGURATION else np.nan
            held_rows[k][:] = False
            clipped_rows[k][:] = False
            held = None
        return code, e_p, e_r, scale, reflections, status, held

    def _compute(self, q: FloatArray, k: int) -> tuple[int, float, str, BoolArray | None]:
        """The strategy's ``compute`` on this iteration's problem, checked as the loop checks it."""
        robot = self.robot
        problem = StepProblem(
            q.copy(), self._J.copy(), self._twist[:3].copy(), self._twist[3:].copy(), self._lower, self._upper,
            self._qd_max, self.settings.dt, robot.prismatic,
        )  # fmt: skip
        try:
            result = self.strategy.compute(problem)
        except QPError as e:
            return STEP_FAILED, 1.0, e.record_status, None
        except (np.linalg.LinAlgError, FloatingPointError) as e:
            return NON_FINITE, 1.0, f"{type(e).__name__}: {e}", None
        arrays = step_arrays(result, robot.n)
        if isinstance(arrays, str):
            return NON_FINITE, 1.0, arrays, None
        qd, held = arrays
        qd_rows, held_rows = self._rows[0], self._rows[1]
        qd_rows[k][:] = qd  # (the rows are views: write into them)
        if held.shape[0] == 0:
            return STEPPED, float(result.scale), result.status, None
        held_rows[k][:] = held
        return STEPPED, float(result.scale), result.status, held_rows[k]

    def __repr__(self) -> str:
        return f"Controller({self.robot.name!r}, {self.strategy!r})"


def _blocks(n: int) -> tuple[FloatArray, BoolArray, FloatArray, BoolArray]:
    """New output blocks of :data:`ROWS` rows for ``n`` variables: ``qd``, ``held``, ``q_next``, ``clipped``."""
    return np.zeros((ROWS, n)), np.zeros((ROWS, n), bool), np.zeros((ROWS, n)), np.zeros((ROWS, n), bool)


def _rows_of(blocks: tuple[Any, ...]) -> tuple[list[Any], ...]:
    """The rows of each block as a list of views, made at once (cheaper than one view per call)."""
    return tuple(list(block) for block in blocks)


def _machine_code() -> Any:
    """The compiled iteration's entry point (compiled, or loaded from the cache, on first use).

    Calling the entry point instead of the dispatcher skips numba's type
    dispatch (about a microsecond for a struct argument): :meth:`Controller.step`
    checks the argument types itself.
    """
    return _iteration.compile(_signature())


def _signature() -> tuple[Any, ...]:
    """The argument types of the compiled iteration: the buffers, ``q``, ``p_t``, ``R_t``."""
    v = types.float64[::1]
    return (_BUFFERS, v, v, types.float64[:, ::1], types.int64)


@step_kernel()
def _hold_still(
    q: FloatArray, J: FloatArray, v: FloatArray, w: FloatArray, lower: FloatArray, upper: FloatArray,
    qd_max: FloatArray, dt: float, params: FloatArray, state: FloatArray, ws: FloatArray, qd: FloatArray,
    held: BoolArray,
) -> float:  # fmt: skip
    """A compiled step that commands no motion (what :class:`ControlKernels` compiles the iteration with)."""
    for i in range(qd.shape[0]):
        qd[i] = 0.0
        held[i] = False
    return 1.0


class _ProbeStrategy(Strategy):
    """The strategy of :data:`_hold_still` (its compiled step also serves ``compute``)."""

    name = "ckik_qp.ik.control:probe"

    def compiled_step(self) -> CompiledStep:
        return CompiledStep(_hold_still, ())


class ControlKernels:
    """The compiled code of :class:`Controller`, as a :class:`~ckik_qp.compiled.precompile.Compilable`.

    The iteration (which reaches each strategy's step through its address, so
    one compiled iteration serves every strategy), the two halves the Python
    path calls, and the constructor of the buffers. ``ckik warmup`` and the test
    session compile them ahead with the strategies' kernels.
    """

    name = "ckik_qp.ik.control:CONTROL"

    @property
    def python(self) -> Callable[..., Any]:
        """The Python function of the iteration, the largest part (:func:`_iteration_py`)."""
        return _iteration_py

    def is_cached(self) -> bool:
        """Whether the compiled-code cache holds the iteration (the other parts compile with it)."""
        return not HAVE_NUMBA or is_cached(_iteration_py, _signature())

    def compile(self) -> None:
        """Compile (or load) every part by building a controller of a stateless compiled step and stepping it."""
        if not HAVE_NUMBA:
            return
        from ckik_qp.model.robot import one_segment

        robot = one_segment()
        q = np.array(robot.lower, dtype=float)
        q[~np.isfinite(q)] = 0.0
        target = Target.from_configuration(robot, q)
        for compiled in (True, False):
            Controller(robot, _ProbeStrategy(), compiled=compiled).step(q, target)


#: The compiled code of this module, for :func:`~ckik_qp.compiled.precompile.precompile`.
CONTROL = ControlKernels()


def step(
    robot: Robot, strategy: Any, q: ArrayLike, target: Target | ArrayLike, settings: LoopSettings | None = None
) -> StepResult:
    """One control step of ``strategy`` from ``q`` towards ``target`` (see :class:`Controller`).

    A strategy that keeps state between iterations (the QPs' warm starts) starts
    afresh in every call; a control loop should build one :class:`Controller`
    and call its :meth:`Controller.step` instead, which is also much cheaper.

    Args:
        robot: The manipulator.
        strategy: A strategy instance or spec (``"drm"``, ``{"name": "hqp", ...}``).
        q: ``(n,)`` the current configuration, within the limits.
        target: A :class:`~ckik_qp.model.task.Target`, or a configuration whose pose is the target.
        settings: Loop settings (``None``: the strategy's ``loop_settings()``).

    Returns:
        The step: joint velocity, next configuration, errors at ``q`` and diagnostics.
    """
    return Controller(robot, strategy, settings).step(q, target)
