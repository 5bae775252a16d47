"""The IK iteration (Fig. 2, eq. 6 / eq. 13) and its typed result.

Each iteration: forward kinematics and Jacobian at the current configuration,
pose error (eq. 4); stop if both thresholds hold; otherwise the commanded twist
(eq. 5), the strategy's joint velocity, the update ``q + dt qd`` and, as a last
guard, clipping into the position limits. The guard is what *clamped* RMRC relies
on; for DRM and the QP it must never change anything, and every change it makes
is counted in :attr:`IKResult.limit_violations`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any, cast

import numpy as np
from numpy.typing import ArrayLike

from . import validation as val
from .exceptions import QPError
from .kernels import evaluate, guard_update, jit, reflect_thetas, workspace
from .robot import Robot
from .settings import LoopSettings, ThetaBoundary
from .strategy import Step, StepProblem, Strategy
from .task import Target, TwistMode
from .validation import BoolArray, FloatArray


class Failure(StrEnum):
    """Why a run did not converge."""

    MAX_ITERATIONS = "max_iterations"  #: thresholds not met within ``max_iterations``
    STALLED = "stalled"  #: no variable moved for ``stall_iterations`` updates
    QP_FAILED = "qp_failed"  #: the QP backend returned no usable solution
    NON_FINITE = "non_finite"  #: NaN/inf in the Jacobian, error or velocity


@dataclass(frozen=True)
class Trace:
    """Per-iteration history of one run (index 0 is the start).

    Attributes:
        q: ``(k+1, n)`` configurations (mm, rad).
        position_error: ``(k+1,)`` ``eps_p`` in mm.
        orientation_error: ``(k+1,)`` ``eps_R`` in rad.
        held: ``(k, n)`` variables the strategy held at a limit in each update.
        clamped: ``(k, n)`` variables the loop's guard had to clip in each update.
        scale: ``(k,)`` uniform scaling coefficient applied in each update.
    """

    q: FloatArray
    position_error: FloatArray
    orientation_error: FloatArray
    held: BoolArray
    clamped: BoolArray
    scale: FloatArray

    def time(self, dt: float) -> FloatArray:
        """Simulated time of every entry, s."""
        return np.arange(self.q.shape[0], dtype=float) * dt


@dataclass(frozen=True)
class IKResult:
    """Outcome of one IK run (the record of DESIGN.md "Results").

    Attributes:
        strategy: Strategy name.
        parameters: The strategy's parameters.
        start: Start configuration.
        target: Target pose.
        converged: Both thresholds met.
        iterations: Updates applied (0 if the start already meets the thresholds).
        configuration: Final configuration.
        position_error: Final ``eps_p``, mm.
        orientation_error: Final ``eps_R``, rad.
        divergence: Largest rise of ``eps_p`` above its running minimum, mm.
        limit_violations: Updates in which the guard had to clip (before clamping,
            the configuration was outside its limits).
        max_limit_violation: Largest distance clipped by the guard (mm or rad).
        reflections: ``theta`` reflections at the chart boundary (``theta_boundary:
            reflect``; always 0 otherwise).
        failure: Why it failed, ``None`` when converged.
        status: Last strategy/backend status text (e.g. the QP status on failure).
        wall_time_s: Wall time of the loop, s.
        time_per_iteration_us: ``wall_time_s / max(iterations, 1)`` in microseconds.
        trace: The full history, or ``None`` when not recorded.
    """

    strategy: str
    parameters: dict[str, Any]
    start: FloatArray
    target: Target
    converged: bool
    iterations: int
    configuration: FloatArray
    position_error: float
    orientation_error: float
    divergence: float
    limit_violations: int
    max_limit_violation: float
    reflections: int
    failure: Failure | None
    status: str
    wall_time_s: float
    time_per_iteration_us: float
    trace: Trace | None = field(default=None, repr=False)

    def record(self) -> dict[str, Any]:
        """Flat JSON-friendly summary (no trace)."""
        return {
            "strategy": self.strategy,
            "parameters": dict(self.parameters),
            "converged": self.converged,
            "iterations": self.iterations,
            "position_error": self.position_error,
            "orientation_error": self.orientation_error,
            "divergence": self.divergence,
            "limit_violations": self.limit_violations,
            "max_limit_violation": self.max_limit_violation,
            "reflections": self.reflections,
            "configuration": [float(x) for x in self.configuration],
            "start": [float(x) for x in self.start],
            "failure": self.failure.value if self.failure else None,
            "status": self.status,
            "wall_time_s": self.wall_time_s,
            "time_per_iteration_us": self.time_per_iteration_us,
        }


def step_limits(robot: Robot, settings: LoopSettings) -> tuple[FloatArray, BoolArray]:
    """Lower limits the strategies see, and the mask of reflectable ``theta`` entries.

    With ``theta_boundary = "limit"`` these are the robot's limits and no entry is
    reflectable. With ``"reflect"``, every ``theta_t`` whose lower limit is 0 gets
    the lower limit ``-theta_t,max`` and is marked reflectable.
    """
    lower = robot.lower.copy()
    mask = np.zeros(robot.n, bool)
    if settings.theta_boundary is ThetaBoundary.REFLECT:
        for t in range(robot.n_segments):
            i = 2 + 2 * t
            if robot.lower[i] == 0.0:
                lower[i] = -robot.upper[i]
                mask[i] = True
    lower.setflags(write=False)
    return lower, mask


def largest_rise(errors: ArrayLike) -> float:
    """Largest rise of a sequence above its running minimum (0 if it never rises).

    Non-finite entries (a run that ended ``non_finite``) are treated as the
    batched engine treats them, comparison by comparison: a NaN never becomes the
    minimum and never counts as a rise, an infinite error after a finite one is an
    infinite rise, and ``inf - inf`` is no rise.
    """
    e = np.asarray(errors, dtype=float)
    if e.size == 0:
        return 0.0
    with np.errstate(invalid="ignore"):
        rise = e - np.fmin.accumulate(e)
    return float(np.max(np.where(np.isnan(rise), 0.0, rise)))


def malformed_step(step: object, n: int) -> str | None:
    """Why ``step`` is not a usable :class:`~ckik_qp.strategy.Step` for ``n`` variables, or ``None``.

    A strategy must return a ``Step`` whose ``qd`` is a real ``(n,)`` array and
    whose ``held`` is ``None`` or an ``(n,)`` array. The loops end a run whose
    strategy returns anything else with :attr:`Failure.NON_FINITE` and this text
    as the status (instead of failing deep inside the update).
    """
    if not isinstance(step, Step):
        return f"strategy returned {type(step).__name__}, not a Step"
    qd = step.qd
    if not isinstance(qd, np.ndarray) or qd.dtype.kind not in "fi":
        return f"strategy returned a velocity of type {type(qd).__name__}, not a real array"
    if qd.shape != (n,):
        return f"strategy returned a velocity of shape {qd.shape}, not ({n},)"
    held = step.held
    if held is not None and (not isinstance(held, np.ndarray) or held.shape != (n,)):
        return f"strategy returned a held mask of shape {np.shape(held)}, not ({n},)"
    return None


def solve(
    robot: Robot,
    strategy: Strategy,
    start: ArrayLike,
    target: Target,
    settings: LoopSettings | None = None,
    *,
    record_trace: bool = True,
) -> IKResult:
    """Run the IK loop from ``start`` towards ``target``.

    Args:
        robot: The manipulator.
        strategy: The IK strategy (``reset`` is called first).
        start: Start configuration (mm, rad), within the limits.
        target: Target pose.
        settings: Loop settings (defaults of Sec. IV).
        record_trace: Keep the full history in :attr:`IKResult.trace`.

    Returns:
        The result; failures are reported in it, never raised (bad *input*
        raises :class:`~ckik_qp.exceptions.InvalidInput` before the loop starts):
        a non-finite pose error, Jacobian, twist or update, a ``LinAlgError`` or
        ``FloatingPointError`` from the strategy, or a malformed :class:`Step`
        (:func:`malformed_step`) end the run with ``non_finite``; a
        :class:`~ckik_qp.exceptions.QPError` ends it with ``qp_failed`` and the
        backend's status. Any other exception raised by a strategy is a bug in it
        and propagates (a sweep records it as ``failure = "error"``).
    """
    val.instance("robot", robot, Robot, "a ckik_qp.Robot")
    val.instance("strategy", strategy, Strategy, "a ckik_qp.Strategy (e.g. solvers.create('drm'))")
    val.instance("target", target, Target, "a ckik_qp.Target")
    if settings is not None:
        val.instance("settings", settings, LoopSettings, "LoopSettings")
    cfg = settings or LoopSettings()
    q0 = robot.check_configuration(start, "start")
    run = iterate(robot, strategy, q0, target.position[None], target.rotation[None], cfg, record_trace=record_trace)
    return IKResult(
        strategy=strategy.name,
        parameters=strategy.parameters(),
        start=np.asarray(start, dtype=float),
        target=target,
        converged=run.converged,
        iterations=run.iterations,
        configuration=run.configuration,
        position_error=run.position_error,
        orientation_error=run.orientation_error,
        divergence=largest_rise(run.position_errors),
        limit_violations=run.limit_violations,
        max_limit_violation=run.max_limit_violation,
        reflections=run.reflections,
        failure=run.failure,
        status=run.status,
        wall_time_s=run.wall_time_s,
        time_per_iteration_us=1e6 * run.wall_time_s / max(run.iterations, 1),
        trace=run.trace,
    )


@dataclass(frozen=True)
class Run:
    """Raw outcome of :func:`iterate` (what :class:`IKResult` and tracking are built from)."""

    converged: bool
    iterations: int
    configuration: FloatArray
    position_errors: FloatArray  # (iterations + 1,) mm
    orientation_errors: FloatArray  # (iterations + 1,) rad
    limit_violations: int
    max_limit_violation: float
    reflections: int
    failure: Failure | None
    status: str
    wall_time_s: float
    trace: Trace | None

    @property
    def position_error(self) -> float:
        """Final ``eps_p``, mm."""
        return float(self.position_errors[-1])

    @property
    def orientation_error(self) -> float:
        """Final ``eps_R``, rad."""
        return float(self.orientation_errors[-1])


#: Codes of the compiled steps of :func:`iterate` (the batch engine's outcome codes, plus one).
_RUNNING = -1
_CONVERGED = 0
_LAST = 1  # k reached the last iteration: max_iterations, or the end of a followed path
_STALLED = 2
_NON_FINITE = 4  # non-finite Jacobian, error or twist
_UNUSABLE = 5  # non-finite velocity: no update
_FAILURES = {_LAST: Failure.MAX_ITERATIONS, _STALLED: Failure.STALLED, _NON_FINITE: Failure.NON_FINITE}
_FAILURES[_UNUSABLE] = Failure.NON_FINITE
_F64 = np.dtype(float)
_NO_HELD = np.zeros(0, bool)
#: Rows of the per-iteration arrays allocated at once (see :func:`iterate`).
_CHUNK = 64

# The run's integers (``ints``): counters, then settings.
_K, _ROW, _VIOLATIONS, _REFLECTIONS, _STILL = 0, 1, 2, 3, 4
_KMAX, _STALL_AFTER, _SATURATED, _FOLLOW, _REFLECT, _RECORD, _N_SEG, _N_TARGETS = 5, 6, 7, 8, 9, 10, 11, 12
# The run's floats (``floats``): settings and the largest clip, then the arrays of :func:`_layout`.
_DT, _V_LIM, _W_LIM, _TOL_P, _TOL_R, _STALL_STEP, _WORST, _HEAD = 0, 1, 2, 3, 4, 5, 6, 7


@jit
def _layout(ints: Any, n: int) -> tuple[int, int, int, int, int, int, int, int, int]:
    """Offsets in ``floats`` of lengths, offsets, lower, upper, targets (12 per target:
    position, then rotation row-major), errors (``2 x (kmax + 1)``: eps_p, eps_R),
    the trace's configurations and scales (no entries when not recorded) and the
    workspace; and its end."""
    n_seg, kmax, record = ints[_N_SEG], ints[_KMAX], ints[_RECORD]
    o_len = _HEAD
    o_off = o_len + n_seg
    o_lo = o_off + n_seg
    o_up = o_lo + n
    o_tgt = o_up + n
    o_err = o_tgt + 12 * ints[_N_TARGETS]
    o_qs = o_err + 2 * (kmax + 1)
    o_sc = o_qs + (kmax + 1) * n * record
    o_ws = o_sc + kmax * record
    return o_len, o_off, o_lo, o_up, o_tgt, o_err, o_qs, o_sc, o_ws


@jit
def _evaluate_at(q: FloatArray, J: FloatArray, v: FloatArray, w: FloatArray, floats: FloatArray, ints: Any) -> int:
    """Iteration ``k = ints[_K]``'s model work and stopping tests.

    FK, Jacobian, error and twist at ``q`` into ``J``, ``v``, ``w``, the errors
    (and the trace's configuration) of iteration ``k``. Returns
    :data:`_CONVERGED` (both thresholds, not when following),
    :data:`_NON_FINITE`, :data:`_LAST` (``k >= kmax``) or :data:`_RUNNING`.
    """
    n = q.shape[0]
    k = ints[_K]
    kmax = ints[_KMAX]
    o_len, o_off, o_lo, _, o_tgt, o_err, o_qs, _, o_ws = _layout(ints, n)
    follow = ints[_FOLLOW] != 0
    t = o_tgt + 12 * (k if follow else 0)
    ws = floats[o_ws:]
    twist = ws[0:6]
    e_p, e_r, finite = evaluate(  # the module's name: fault-injection tests replace it (without numba)
        q,
        floats[o_len:o_off],
        floats[o_off:o_lo],
        floats[t : t + 3],
        floats[t + 3 : t + 12].reshape(3, 3),
        floats[_DT],
        floats[_V_LIM],
        floats[_W_LIM],
        ints[_SATURATED] != 0,
        J,
        twist,
        ws[6:],
    )
    for i in range(3):
        v[i] = twist[i]
        w[i] = twist[3 + i]
    floats[o_err + k] = e_p
    floats[o_err + kmax + 1 + k] = e_r
    if ints[_RECORD] != 0:
        for i in range(n):
            floats[o_qs + n * k + i] = q[i]
    if e_p < floats[_TOL_P] and e_r < floats[_TOL_R] and not follow:
        return _CONVERGED
    if not finite:
        return _NON_FINITE
    if k >= kmax:
        return _LAST
    return _RUNNING


@jit
def _start(Q: FloatArray, J: FloatArray, V: FloatArray, W: FloatArray, floats: FloatArray, ints: Any) -> int:
    """:func:`_evaluate_at` for row ``ints[_ROW]`` of the per-iteration arrays."""
    r = ints[_ROW]
    return _evaluate_at(Q[r], J[r], V[r], W[r], floats, ints)


@jit
def _advance(
    Q: FloatArray,
    J: FloatArray,
    V: FloatArray,
    W: FloatArray,
    qd: FloatArray,
    step_held: Any,
    scale: float,
    floats: FloatArray,
    ints: Any,
    masks: Any,
) -> int:
    """Apply a strategy's velocity to row ``r = ints[_ROW]`` and evaluate row ``r + 1``.

    The update and last guard (:func:`~ckik_qp.kernels.guard_update`) of
    ``Q[r]`` into ``Q[r + 1]``, the limit-violation tally, the ``theta``
    reflections, the trace row ``k`` (clipped mask, scale, the held mask unless
    ``step_held`` is empty), ``k += 1``, the stall count, then
    :func:`_evaluate_at` into row ``r + 1`` of ``J``, ``V``, ``W``. Returns
    :data:`_UNUSABLE` (no update) for a non-finite velocity, :data:`_STALLED`
    (after that evaluation), or the code of :func:`_evaluate_at`.

    ``masks``: the clipped mask, the reflectable mask (``n`` each), then, when
    recorded, the trace's held and clipped masks (``kmax x n`` each).
    """
    n = qd.shape[0]
    r = ints[_ROW]
    k = ints[_K]
    kmax = ints[_KMAX]
    _, _, o_lo, o_up, o_tgt, _, _, o_sc, _ = _layout(ints, n)
    q_new = Q[r + 1]
    outside = masks[0:n]
    clip, moved, finite = guard_update(Q[r], qd, floats[_DT], floats[o_lo:o_up], floats[o_up:o_tgt], q_new, outside)
    if not finite:
        return _UNUSABLE
    if clip > 0.0:
        ints[_VIOLATIONS] += 1
        if clip > floats[_WORST]:
            floats[_WORST] = clip
    if ints[_REFLECT] != 0:
        ints[_REFLECTIONS] += reflect_thetas(q_new, masks[n : 2 * n])
    if ints[_RECORD] != 0:
        o_held = 2 * n + n * k
        o_clip = 2 * n + n * kmax + n * k
        for i in range(n):
            masks[o_clip + i] = outside[i]
        if step_held.shape[0] > 0:
            for i in range(n):
                masks[o_held + i] = step_held[i]
        floats[o_sc + k] = scale
    ints[_K] = k + 1
    ints[_ROW] = r + 1
    if moved <= floats[_STALL_STEP]:
        ints[_STILL] += 1
    else:
        ints[_STILL] = 0
    code = _evaluate_at(q_new, J[r + 1], V[r + 1], W[r + 1], floats, ints)
    if ints[_STALL_AFTER] > 0 and ints[_STILL] >= ints[_STALL_AFTER]:
        return _STALLED
    return code


def _step_arrays(step: object, n: int) -> tuple[FloatArray, BoolArray] | str:
    """``(qd, held)`` of a strategy's step as :func:`_advance` takes them, or why it is malformed.

    ``held`` is a zero-length array when the step holds nothing. Velocities of
    another real dtype are converted to float (exactly; the update would
    convert them entry by entry).
    """
    if type(step) is Step:
        qd, held = step.qd, step.held
        if type(qd) is np.ndarray and qd.dtype is _F64 and qd.shape == (n,):
            if held is None:
                return qd, _NO_HELD
            if type(held) is np.ndarray and held.dtype == np.bool_ and held.shape == (n,):
                return qd, held
    bad = malformed_step(step, n)
    if bad is not None:
        return bad
    step = cast(Step, step)  # malformed_step checked it
    return (
        np.ascontiguousarray(step.qd, dtype=float),
        _NO_HELD if step.held is None else np.ascontiguousarray(step.held, dtype=bool),
    )


def _chunk(n: int) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Fresh per-iteration arrays for :data:`_CHUNK` iterations: q, J, v, w."""
    return np.empty((_CHUNK, n)), np.empty((_CHUNK, 6, n)), np.empty((_CHUNK, 3)), np.empty((_CHUNK, 3))


def iterate(
    robot: Robot,
    strategy: Strategy,
    q0: FloatArray,
    target_positions: FloatArray,
    target_rotations: FloatArray,
    cfg: LoopSettings,
    *,
    record_trace: bool = True,
    follow: bool = False,
) -> Run:
    """The iteration itself, towards a fixed target or along a moving one.

    Per iteration, Python builds the :class:`StepProblem`, calls the strategy and
    checks its :class:`Step`; everything else (update, guard, bookkeeping, trace,
    the next FK/Jacobian/twist and the stopping tests) is one compiled call,
    :func:`_advance`. A numba call costs about 0.1 us per argument, so the run's
    settings, counters and trace travel in three packed arrays (``floats``,
    ``ints``, ``masks``), and each iteration's q, J, v, w are rows of arrays
    allocated :data:`_CHUNK` iterations at a time (every iteration still gets
    arrays of its own: a strategy may keep references to its problem's).

    Args:
        robot: The manipulator.
        strategy: The strategy (``reset`` is called first).
        q0: Validated start configuration.
        target_positions: ``(K, 3)`` target positions, mm; ``K = 1`` for a fixed target.
        target_rotations: ``(K, 3, 3)`` target rotations.
        cfg: Loop settings.
        record_trace: Keep the full history.
        follow: ``False``: iterate towards target 0 until both thresholds hold
            (or a failure, or ``max_iterations``). ``True``: one update per control
            period towards target ``k`` (the pose at period ``k``), exactly
            ``K - 1`` updates, never stopping at the thresholds; no stall check.
    """
    strategy.reset(robot)
    n = robot.n
    n_targets = target_positions.shape[0]
    kmax = n_targets - 1 if follow else cfg.max_iterations
    lower, reflectable = step_limits(robot, cfg)
    upper = robot.upper
    ints = np.zeros(13, np.int64)
    ints[_KMAX], ints[_STALL_AFTER] = kmax, (0 if follow else cfg.stall_iterations)
    ints[_SATURATED], ints[_FOLLOW] = cfg.twist is TwistMode.SATURATED, follow
    ints[_REFLECT], ints[_RECORD] = reflectable.any(), record_trace
    ints[_N_SEG], ints[_N_TARGETS] = robot.n_segments, n_targets
    o_len, o_off, o_lo, o_up, o_tgt, o_err, o_qs, o_sc, o_ws = _layout(ints, n)
    ws = workspace(n)
    floats = np.empty(o_ws + ws.shape[0])
    tolerances = (cfg.position_tolerance, cfg.orientation_tolerance)
    floats[:_HEAD] = (cfg.dt, cfg.v_lim, cfg.w_lim, *tolerances, cfg.stall_step, 0.0)
    floats[o_len:o_off], floats[o_off:o_lo] = robot.lengths, robot.offsets
    floats[o_lo:o_up], floats[o_up:o_tgt] = lower, upper
    targets = floats[o_tgt:o_err].reshape(n_targets, 12)
    targets[:, :3] = target_positions
    targets[:, 3:] = np.reshape(target_rotations, (n_targets, 9))
    rows = kmax if record_trace else 0
    errors = floats[o_err:o_qs].reshape(2, kmax + 1)  # eps_p (mm), eps_R (rad) of every evaluated configuration
    qs = floats[o_qs:o_sc].reshape(-1, n)
    scales = floats[o_sc:o_ws]
    scales[:] = 1.0
    masks = np.zeros(2 * n + 2 * rows * n, bool)
    masks[n : 2 * n] = reflectable
    held = masks[2 * n : 2 * n + rows * n].reshape(rows, n)
    clamped = masks[2 * n + rows * n :].reshape(rows, n)
    failure: Failure | None = None
    status = "ok"
    qd_max, prismatic, dt = robot.qd_max, robot.prismatic, cfg.dt
    Q, J, V, W = _chunk(n)
    Q[0] = q0
    r = 0
    t0 = time.perf_counter()
    code = _start(Q, J, V, W, floats, ints)
    while code == _RUNNING:
        problem = StepProblem(Q[r], J[r], V[r], W[r], lower, upper, qd_max, dt, prismatic)
        try:
            step = strategy.compute(problem)
        except QPError as e:
            failure, status = Failure.QP_FAILED, f"{e.backend}: {e.status}"
            break
        except (np.linalg.LinAlgError, FloatingPointError) as e:
            failure, status = Failure.NON_FINITE, f"{type(e).__name__}: {e}"
            break
        arrays = _step_arrays(step, n)
        if isinstance(arrays, str):
            failure, status = Failure.NON_FINITE, arrays
            break
        status = step.status
        if r == _CHUNK - 1:  # continue in fresh arrays, from a copy of this configuration
            q = Q[r]
            Q, J, V, W = _chunk(n)
            Q[0] = q
            r = 0
            ints[_ROW] = 0
        code = _advance(Q, J, V, W, arrays[0], arrays[1], float(step.scale), floats, ints, masks)
        if code != _UNUSABLE:
            r += 1
    wall = time.perf_counter() - t0
    k = int(ints[_K])
    if code != _RUNNING:  # else the strategy's failure, set above
        failure = None if code == _CONVERGED or (follow and code == _LAST) else _FAILURES[code]
    ep, er = errors[0], errors[1]
    trace = None
    if record_trace:
        trace = Trace(
            qs[: k + 1].copy(),
            ep[: k + 1].copy(),
            er[: k + 1].copy(),
            held[:k].copy(),
            clamped[:k].copy(),
            scales[:k].copy(),
        )
    return Run(
        converged=code == _CONVERGED,
        iterations=k,
        configuration=Q[r].copy(),
        position_errors=ep[: k + 1].copy(),
        orientation_errors=er[: k + 1].copy(),
        limit_violations=int(ints[_VIOLATIONS]),
        max_limit_violation=float(floats[_WORST]),
        reflections=int(ints[_REFLECTIONS]),
        failure=failure,
        status=status,
        wall_time_s=wall,
        trace=trace,
    )
