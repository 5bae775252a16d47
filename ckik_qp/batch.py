"""Batched lockstep IK: many trials stepped together, for sweeps.

All trials of a batch share the robot, the strategy (with its parameters) and the
loop settings; each has its own start and target. Every outer iteration advances
every still-active trial by one update of exactly the loop of
:func:`ckik_qp.loop.solve` (same kernels, same order of floating-point
operations), so a trial's outcome — converged, iterations, final configuration,
errors, divergence, clamps — equals the single-trial loop's bit for bit. Finished
trials are masked out; DRM's reduction is a per-trial column mask.

Two paths:

* strategies that declare a compiled step (:meth:`Strategy.batch_kernel`, e.g.
  CRMRC and DRM) run inside one numba kernel per batch, about a microsecond per
  trial-iteration;
* any other strategy runs in a Python lockstep loop with one strategy instance
  per trial (so per-trial solver state such as QP warm starts stays separate),
  calling :meth:`Strategy.compute` for every active trial in each outer iteration.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from . import validation as val
from .compiled import compiled_step, state_size, step_failed, step_status
from .exceptions import InvalidInput, QPError
from .kernels import (
    evaluate,
    guard_update,
    jit,
    reflect_thetas,
    workspace,
)
from .loop import Failure, IKResult, malformed_step, step_limits
from .robot import Robot
from .settings import LoopSettings
from .strategy import StepProblem, Strategy
from .task import Target, TwistMode
from .validation import BoolArray, FloatArray

#: Integer codes of the outcome array (0 = converged).
CONVERGED = 0
_CODES: dict[int, Failure] = {
    1: Failure.MAX_ITERATIONS,
    2: Failure.STALLED,
    3: Failure.QP_FAILED,
    4: Failure.NON_FINITE,
}
_RUNNING = -1


@dataclass(frozen=True)
class BatchResult:
    """Outcomes of a batch, one entry per trial (arrays with a leading trial axis).

    Attributes:
        converged: ``(B,)`` both thresholds met.
        iterations: ``(B,)`` updates applied.
        configuration: ``(B, n)`` final configurations.
        position_error: ``(B,)`` final ``eps_p``, mm.
        orientation_error: ``(B,)`` final ``eps_R``, rad.
        divergence: ``(B,)`` largest rise of ``eps_p`` above its running minimum, mm.
        limit_violations: ``(B,)`` updates in which the guard clipped.
        max_limit_violation: ``(B,)`` largest clipped distance.
        reflections: ``(B,)`` chart-boundary reflections (``theta_boundary: reflect``).
        failure: ``(B,)`` failure per trial (``None`` when converged).
        status: ``(B,)`` last strategy/backend status text.
        wall_time_s: Wall time of the whole batch, s.
        time_per_trial_iteration_us: ``wall_time_s / sum(iterations)`` in microseconds.
        compiled: Whether the compiled path ran.
    """

    converged: BoolArray
    iterations: np.ndarray
    configuration: FloatArray
    position_error: FloatArray
    orientation_error: FloatArray
    divergence: FloatArray
    limit_violations: np.ndarray
    max_limit_violation: FloatArray
    reflections: np.ndarray
    failure: tuple[Failure | None, ...]
    status: tuple[str, ...]
    wall_time_s: float
    time_per_trial_iteration_us: float
    compiled: bool

    def __len__(self) -> int:
        return int(self.converged.shape[0])

    def results(self, strategy: Strategy, starts: ArrayLike, targets: Sequence[Target]) -> list[IKResult]:
        """Per-trial :class:`~ckik_qp.loop.IKResult` (no trace), with the batch's time split evenly."""
        S = np.asarray(starts, dtype=float)
        out = []
        for i in range(len(self)):
            it = int(self.iterations[i])
            out.append(
                IKResult(
                    strategy=strategy.name,
                    parameters=strategy.parameters(),
                    start=S[i].copy(),
                    target=targets[i],
                    converged=bool(self.converged[i]),
                    iterations=it,
                    configuration=self.configuration[i].copy(),
                    position_error=float(self.position_error[i]),
                    orientation_error=float(self.orientation_error[i]),
                    divergence=float(self.divergence[i]),
                    limit_violations=int(self.limit_violations[i]),
                    max_limit_violation=float(self.max_limit_violation[i]),
                    reflections=int(self.reflections[i]),
                    failure=self.failure[i],
                    status=self.status[i],
                    wall_time_s=self.time_per_trial_iteration_us * 1e-6 * it,
                    time_per_iteration_us=self.time_per_trial_iteration_us,
                    trace=None,
                )
            )
        return out


@jit
def _run_compiled(
    Q: FloatArray,
    P_t: FloatArray,
    R_t: FloatArray,
    lengths: FloatArray,
    offsets: FloatArray,
    lower: FloatArray,
    upper: FloatArray,
    reflectable: Any,
    qd_max: FloatArray,
    dt: float,
    v_lim: float,
    w_lim: float,
    saturated: bool,
    tol_p: float,
    tol_r: float,
    kmax: int,
    stall_step: float,
    stall_after: int,
    kind: int,
    params: FloatArray,
    code: np.ndarray,
    iterations: np.ndarray,
    ep_out: FloatArray,
    er_out: FloatArray,
    rise: FloatArray,
    violations: np.ndarray,
    max_violation: FloatArray,
    reflections: np.ndarray,
    state: FloatArray,
) -> None:
    """The loop of :func:`ckik_qp.loop.solve` for every row of ``Q``, in lockstep (in place).

    ``state``: ``(B, state_size(kind, n))`` zeros, the trials' step states (read afterwards for statuses).
    """
    B, n = Q.shape
    reflect = False
    for i in range(n):
        if reflectable[i]:
            reflect = True
    J = np.empty((6, n))
    twist = np.empty(6)
    qd = np.empty(n)
    free = np.empty(n, np.bool_)
    q_new = np.empty(n)
    clipped = np.empty(n, np.bool_)
    ws = workspace(n)
    still = np.zeros(B, np.int64)
    best = np.full(B, np.inf)
    active = B
    while active > 0:
        for b in range(B):
            if code[b] != -1:
                continue
            q = Q[b]
            e_p, e_r, finite = evaluate(q, lengths, offsets, P_t[b], R_t[b], dt, v_lim, w_lim, saturated, J, twist, ws)
            ep_out[b] = e_p
            er_out[b] = e_r
            if e_p < best[b]:
                best[b] = e_p
            elif e_p - best[b] > rise[b]:
                rise[b] = e_p - best[b]
            k = iterations[b]
            done = -1
            if e_p < tol_p and e_r < tol_r:
                done = 0
            elif not finite:
                done = 4
            elif k >= kmax:
                done = 1
            if done != -1:
                code[b] = done
                active -= 1
                continue
            compiled_step(kind, params, q, J, twist[:3], twist[3:], lower, upper, qd_max, dt, qd, free, state[b], ws)
            if step_failed(kind, state[b]):  # a QPError in the single-trial loop: qp_failed, no update
                code[b] = 3
                active -= 1
                continue
            worst, moved, ok = guard_update(q, qd, dt, lower, upper, q_new, clipped)
            if not ok:
                code[b] = 4
                active -= 1
                continue
            if worst > 0.0:
                violations[b] += 1
                if worst > max_violation[b]:
                    max_violation[b] = worst
            if reflect:
                reflections[b] += reflect_thetas(q_new, reflectable)
            for i in range(n):
                Q[b, i] = q_new[i]
            iterations[b] = k + 1
            if moved <= stall_step:
                still[b] += 1
            else:
                still[b] = 0
            if stall_after > 0 and still[b] >= stall_after:
                e_p, e_r, finite = evaluate(
                    Q[b], lengths, offsets, P_t[b], R_t[b], dt, v_lim, w_lim, saturated, J, twist, ws
                )
                ep_out[b] = e_p
                er_out[b] = e_r
                if e_p - best[b] > rise[b]:
                    rise[b] = e_p - best[b]
                code[b] = 2
                active -= 1


def _targets_arrays(targets: Sequence[Target], B: int) -> tuple[FloatArray, FloatArray]:
    if not isinstance(targets, Sequence):
        raise InvalidInput("targets", targets, f"a list of {B} ckik_qp.Target, one per start")
    if len(targets) != B:
        raise InvalidInput("targets", f"{len(targets)} targets", f"one target per start ({B})")
    for i, t in enumerate(targets):
        val.instance(f"targets[{i}]", t, Target, "a ckik_qp.Target")
    P = np.ascontiguousarray(np.array([t.position for t in targets], dtype=float).reshape(B, 3))
    R = np.ascontiguousarray(np.array([t.rotation for t in targets], dtype=float).reshape(B, 3, 3))
    return P, R


def solve_batch(
    robot: Robot,
    make_strategy: Callable[[], Strategy],
    starts: ArrayLike,
    targets: Sequence[Target],
    settings: LoopSettings | None = None,
    *,
    compiled: bool = True,
) -> BatchResult:
    """Run the IK loop for every (start, target) pair in lockstep.

    Args:
        robot: The manipulator.
        make_strategy: Returns a fresh strategy (called once per trial on the
            Python path, once in all on the compiled path).
        starts: ``(B, n)`` start configurations within the limits.
        targets: ``B`` target poses.
        settings: Loop settings (Sec. IV defaults).
        compiled: Use the compiled path when the strategy offers one.

    Returns:
        The per-trial outcomes; they equal :func:`ckik_qp.loop.solve`'s.
    """
    val.instance("robot", robot, Robot, "a ckik_qp.Robot")
    if not callable(make_strategy):
        raise InvalidInput("make_strategy", make_strategy, "a function returning a fresh Strategy (e.g. solvers.DRM)")
    if settings is not None:
        val.instance("settings", settings, LoopSettings, "LoopSettings")
    cfg = settings or LoopSettings()
    try:
        S = np.asarray(starts, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInput("starts", starts, f"an array of shape (B, {robot.n})") from None
    if S.ndim != 2 or S.shape[1] != robot.n:
        raise InvalidInput("starts", getattr(S, "shape", S), f"an array of shape (B, {robot.n})")
    B = S.shape[0]
    for i in range(B):
        robot.check_configuration(S[i], f"starts[{i}]")
    P_t, R_t = _targets_arrays(targets, B)
    first = make_strategy()
    val.instance("make_strategy()", first, Strategy, "a ckik_qp.Strategy")
    spec = first.batch_kernel() if compiled else None
    code = np.full(B, _RUNNING, np.int64)
    iterations = np.zeros(B, np.int64)
    ep = np.zeros(B)
    er = np.zeros(B)
    rise = np.zeros(B)
    violations = np.zeros(B, np.int64)
    max_violation = np.zeros(B)
    reflections = np.zeros(B, np.int64)
    lower, reflectable = step_limits(robot, cfg)
    Q = np.ascontiguousarray(S.copy())
    status = ["ok"] * B
    t0 = time.perf_counter()
    if spec is not None:
        kind, params = spec
        state = np.zeros((B, state_size(kind, robot.n)))
        _run_compiled(
            Q,
            P_t,
            R_t,
            robot.lengths,
            robot.offsets,
            lower,
            robot.upper,
            reflectable,
            robot.qd_max,
            cfg.dt,
            cfg.v_lim,
            cfg.w_lim,
            cfg.twist is TwistMode.SATURATED,
            cfg.position_tolerance,
            cfg.orientation_tolerance,
            cfg.max_iterations,
            cfg.stall_step,
            cfg.stall_iterations,
            kind,
            np.asarray(params, dtype=float),
            code,
            iterations,
            ep,
            er,
            rise,
            violations,
            max_violation,
            reflections,
            state,
        )
        status = [step_status(kind, state[b]) for b in range(B)]
    else:
        strategies = [first] + [make_strategy() for _ in range(B - 1)]
        _run_python(
            robot,
            strategies,
            Q,
            P_t,
            R_t,
            cfg,
            code,
            iterations,
            ep,
            er,
            rise,
            violations,
            max_violation,
            reflections,
            status,
        )
    wall = time.perf_counter() - t0
    total = int(iterations.sum())
    return BatchResult(
        converged=code == CONVERGED,
        iterations=iterations,
        configuration=Q,
        position_error=ep,
        orientation_error=er,
        divergence=rise,
        limit_violations=violations,
        max_limit_violation=max_violation,
        reflections=reflections,
        failure=tuple(_CODES.get(int(c)) for c in code),
        status=tuple(status),
        wall_time_s=wall,
        time_per_trial_iteration_us=1e6 * wall / max(total, 1),
        compiled=spec is not None,
    )


def _run_python(
    robot: Robot,
    strategies: list[Strategy],
    Q: FloatArray,
    P_t: FloatArray,
    R_t: FloatArray,
    cfg: LoopSettings,
    code: np.ndarray,
    iterations: np.ndarray,
    ep: FloatArray,
    er: FloatArray,
    rise: FloatArray,
    violations: np.ndarray,
    max_violation: FloatArray,
    reflections: np.ndarray,
    status: list[str],
) -> None:
    """Lockstep loop for strategies without a compiled step (same logic as the kernel)."""
    B, n = Q.shape
    lower, reflectable = step_limits(robot, cfg)
    reflect = bool(reflectable.any())
    for s in strategies:
        s.reset(robot)
    still = np.zeros(B, np.int64)
    best = np.full(B, np.inf)
    saturated = cfg.twist is TwistMode.SATURATED
    clipped = np.empty(n, bool)
    ws = workspace(n)

    def evaluate_trial(b: int, J: FloatArray, twist: FloatArray) -> tuple[float, float, bool]:
        """FK, Jacobian, error and twist of trial ``b`` at ``Q[b]`` (``J``, ``twist`` written)."""
        return evaluate(
            Q[b], robot.lengths, robot.offsets, P_t[b], R_t[b], cfg.dt, cfg.v_lim, cfg.w_lim, saturated, J, twist, ws
        )

    active = list(range(B))
    while active:
        problems: list[StepProblem] = []
        stepping: list[int] = []
        for b in active:
            J = np.empty((6, n))
            twist = np.empty(6)
            e_p, e_r, finite = evaluate_trial(b, J, twist)
            ep[b], er[b] = e_p, e_r
            if e_p < best[b]:
                best[b] = e_p
            elif e_p - best[b] > rise[b]:
                rise[b] = e_p - best[b]
            if e_p < cfg.position_tolerance and e_r < cfg.orientation_tolerance:
                code[b] = CONVERGED
            elif not finite:
                code[b] = 4
            elif iterations[b] >= cfg.max_iterations:
                code[b] = 1
            else:
                stepping.append(b)
                problems.append(
                    StepProblem(
                        Q[b].copy(),
                        J,
                        twist[:3],
                        twist[3:],
                        lower,
                        robot.upper,
                        robot.qd_max,
                        cfg.dt,
                        robot.prismatic,
                    )
                )
        steps = _compute_each(strategies, stepping, problems, code, status)
        still_active = []
        for b, step in zip(stepping, steps, strict=True):
            if step is None and code[b] != _RUNNING:  # the strategy raised; code and status are set
                continue
            bad = malformed_step(step, n)
            if bad is not None:
                code[b], status[b] = 4, bad
                continue
            status[b] = step.status
            q_new = np.empty(n)
            worst, moved, ok = guard_update(Q[b], step.qd, cfg.dt, lower, robot.upper, q_new, clipped)
            if not ok:
                code[b] = 4
                continue
            if worst > 0.0:
                violations[b] += 1
                max_violation[b] = max(max_violation[b], worst)
            if reflect:
                reflections[b] += reflect_thetas(q_new, reflectable)
            Q[b] = q_new
            iterations[b] += 1
            still[b] = still[b] + 1 if moved <= cfg.stall_step else 0
            if cfg.stall_iterations and still[b] >= cfg.stall_iterations:
                e_p, e_r, _ = evaluate_trial(b, np.empty((6, n)), np.empty(6))
                ep[b], er[b] = e_p, e_r
                rise[b] = max(rise[b], e_p - best[b])
                code[b] = 2
                continue
            still_active.append(b)
        active = still_active


def _compute_each(
    strategies: list[Strategy], stepping: list[int], problems: list[StepProblem], code: np.ndarray, status: list[str]
) -> list[Any]:
    """Each stepping trial's :class:`~ckik_qp.strategy.Step` (as returned), or ``None`` where it raised."""
    out: list[Any] = []
    for b, problem in zip(stepping, problems, strict=True):
        try:
            out.append(strategies[b].compute(problem))
        except QPError as e:
            code[b] = 3
            status[b] = f"{e.backend}: {e.status}"
            out.append(None)
        except (np.linalg.LinAlgError, FloatingPointError) as e:
            code[b] = 4
            status[b] = f"{type(e).__name__}: {e}"
            out.append(None)
    return out


__all__ = ["BatchResult", "solve_batch"]
