"""Hierarchical QP (HQP): position task strictly above orientation, hard bounds.

Each iteration solves two QPs in the joint velocity ``qd`` (mm/s, rad/s) over
the box that keeps the next configuration inside its limits and every velocity
inside its limit,

.. math::

    l = \\max(-\\dot q_{max}, (q_{min} - q)/\\Delta t), \\qquad
    u = \\min(\\dot q_{max}, (q_{max} - q)/\\Delta t)

(:meth:`~ckik_qp.ik.strategy.StepProblem.step_bounds`):

* level 1 (position):
  :math:`\\dot q_1 = \\arg\\min_{l \\le \\dot q \\le u} \\|J_v \\dot q - v\\|^2 + \\rho \\|D^{-1} \\dot q\\|^2`
  (``rho = 0`` by default: exact priority);
* level 2 (orientation):
  :math:`\\dot q = \\arg\\min \\|J_\\omega \\dot q - \\omega\\|^2 + \\lambda \\|\\dot q\\|^2`
  s.t. :math:`l \\le \\dot q \\le u,\\; J_v \\dot q = J_v \\bar q_1`,

with :math:`D = \\mathrm{diag}(\\dot q_{max})`. Both QPs are handed to the backend
in the *normalised* velocity :math:`y = D^{-1} \\dot q` (dimensionless, in
``[-1, 1]`` with hard velocity limits): the prismatic column of ``J_v`` is about
1 (mm/s per mm/s) while a bending column is about 100 (mm/s per rad/s), and
``J_v D`` has columns of comparable size, so the QPs are far better conditioned
for first-order backends. The change of variables does not change the
minimisers.

**Exact priority (the default, ``regularization = 0``).** Level 1 is then the
position-only bounded least-squares problem. ``J_v`` is 3 x n, so its optimum is
a set, not a point, and backends return different ``qd``, but every element has
the same ``J_v qd``; level 2 keeps that achieved velocity as an equality and so
chooses the best orientation among *all* position-optimal velocities. The
active-set solver (the default backend) meets the optimum to ~1e-12 of ``|v|``;
the first-order and interior-point backends to their tolerances (docs/hqp.md).

**The regularised form (``regularization = rho > 0``, e.g. 1e-2).** The weight
``rho`` (in (mm/s)^2, on the *normalised* velocity, so that a prismatic and a
revolute variable are penalised alike) picks one element of that set, makes
level 1 strictly convex (condition number about ``|J_v D|^2 / rho``, ~1e6 at
``1e-2``) and shifts the position task by ``O(rho / sigma^2)`` relative,
``sigma`` the smallest singular value of the free columns of ``J_v D``
(~1e-5..1e-3 on the test problems; docs/hqp.md has the measurements). quadprog
needs it (:attr:`~ckik_qp.qp.QPBackend.needs_definite_hessian`): it refuses
``regularization = 0`` at construction with a message saying what to pass. Level 2 keeps the *achieved* linear velocity,
``J_v qd = J_v qbar_1``, where ``qbar_1`` is the level-1 solution clipped into the
box: the equality then has an exactly feasible point, whatever tolerance the
backend met. ``damping`` (``lambda``, on the plain ``||qd||^2`` as in eq. 11)
selects, as ``lambda -> 0``, the minimum-norm solution among the level-2 optima.

Level 2 is feasible in exact arithmetic, but a backend may still fail on it
(e.g. the feasible set is the single point ``qbar_1``, or ``J_v`` is rank
deficient). **Fallback:** when level 2 is reported infeasible, hits an
iteration limit, or fails the tolerance check, it is solved again by the
project's active-set solver from ``qbar_1``, which is exactly feasible
(:func:`level2_from_feasible_start`): the step is the level-2 optimum.
``Step.status`` is ``"level2_fallback"``, ``Step.info["fallback"]`` holds the
backend status and ``Step.info["level2_rescue"]`` the active-set solver's; only
if that fails too is the step ``qbar_1`` (the position task alone,
``level2_rescue`` ``None``). A hard backend error (exception, non-convexity) at either
level, and any failure at level 1 (a convex QP over a non-empty box),
raises :class:`~ckik_qp.exceptions.QPError`; the loop ends the run with
``qp_failed``.

**Exactly inside.** The solution is clipped into ``[l, u]`` (it violates the box
by at most the backend's documented tolerance, relative to the normalised
bounds, before that), and any component
for which ``integrate(q, qd, dt)`` still leaves the limits by rounding is moved
inward by the smallest change that moves the rounded update (:func:`keep_inside`;
doubled a few times if needed, then 0, which keeps the variable where it is).
The loop's guard therefore never acts.

``velocity_limits="scaled"`` puts only the position bounds into the QPs and then
applies the uniform scaling of eq. (12), as DRM does, for comparison.

``Step.held`` marks the variables whose *position* bound is active (the bound
is the position one and the solution is on it); ``Step.info`` has the level
statuses (``level1``, ``level2``), ``fallback`` (``None`` or the level-2
status), ``level2_rescue`` (``None`` or the active-set re-solve's status),
backend solve times in s (``level1_time_s``, ``level2_time_s``),
backend iterations, ``velocity_active`` (mask of active velocity bounds) and
``nudged`` (components moved inward for rounding).

**Fused step.** With ``backend="activeset"`` (the project's own active-set
solver, :mod:`ckik_qp.qp.activeset`), both levels and everything above are one
compiled kernel (:func:`hqp_step`) instead of :class:`~ckik_qp.qp.QPProblem`
objects handed to the generic layer (:meth:`HQP.compute_generic`, which the other
backends use and which gives the same step to rounding). The loop runs it as the
strategy's compiled step (:func:`hqp_abi_step`); :meth:`HQP.compute` runs it too.
Its ``Step.info`` is smaller: ``level1``, ``level2`` (solver status texts, e.g.
``"optimal"``), ``fallback``, ``level2_rescue`` (``None``), ``level1_iterations``, ``level2_iterations``,
``velocity_active``, ``nudged`` and ``fused = True``; there are no per-level
solve times (both levels are one call). The working sets of both levels are kept
between iterations as warm starts: in each trial's ABI state (zero at its start)
in the compiled loop, and on the instance, cleared by :meth:`HQP.reset`, for
:meth:`HQP.compute`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ckik_qp import validation as val
from ckik_qp.compiled.jit import jit_noalloc
from ckik_qp.exceptions import InvalidInput, QPError
from ckik_qp.ik.compiled_step import CompiledStep, step_kernel
from ckik_qp.ik.strategy import Step, StepProblem, Strategy, integrate
from ckik_qp.linalg import uniform_scale
from ckik_qp.linalg.kernels import uniform_scale_kernel
from ckik_qp.model.robot import Robot
from ckik_qp.qp.activeset import (
    INACCURATE,
    NON_FINITE,
    SOLVED,
    STATUS_TEXT,
    WORKSPACE_TOO_SMALL,
    bls_solve,
    default_max_iterations,
    equality_residual,
    solve_bls,
    workspace_size,
)
from ckik_qp.qp.backends.activeset import qp_status
from ckik_qp.qp.problem import (
    DEFAULT_BACKEND,
    QPBackend,
    QPProblem,
    QPStatus,
    backend_class,
    check_backend,
    create_backend,
    semidefinite_backends,
)
from ckik_qp.validation import BoolArray, FloatArray

VELOCITY_MODES = ("hard", "scaled")

#: Default level-1 weight ``rho`` on ``||qd / qd_max||^2``, (mm/s)^2: 0, exact priority (the position
#: level is the position-only bounded least-squares optimum). ``rho > 0`` is the regularised form
#: (1e-2 was the default before issue 14: condition number of level 1 about ``|J_v D|^2 / rho`` ~ 1e6
#: on the paper's robot, position task moved by ``O(rho / sigma^2)`` relative); quadprog needs it.
DEFAULT_REGULARIZATION = 0.0

#: Times a component is moved inward (the move doubling each time) before it is set to 0.
_MAX_NUDGES = 4


def keep_inside(
    q: FloatArray, qd: FloatArray, dt: float, lower: FloatArray, upper: FloatArray
) -> tuple[FloatArray, int]:
    """Make ``integrate(q, qd, dt)`` lie within ``[lower, upper]`` exactly, in floating point.

    A component whose update leaves a limit by rounding is moved inward by
    ``max(spacing(limit) / dt, spacing(qd_i))`` -- the smallest change that moves
    the rounded update -- doubling the move up to a few times, and set to 0 (the
    variable stays at ``q``, which is inside) if that does not suffice.

    Args:
        q: ``(n,)`` configuration within the limits (mm, rad).
        qd: ``(n,)`` velocity (mm/s, rad/s), already within the step bounds up to rounding.
        dt: Time step, s.
        lower: ``(n,)`` lower limits.
        upper: ``(n,)`` upper limits.

    Returns:
        The corrected velocity (``qd`` itself when nothing was needed) and the
        number of corrections made.
    """
    q_next = integrate(q, qd, dt)
    over, under = q_next > upper, q_next < lower
    if not (over.any() or under.any()):
        return qd, 0
    qd = qd.copy()
    count = 0
    factor = 1.0
    for _ in range(_MAX_NUDGES):
        qd[over] -= factor * np.maximum(np.abs(np.spacing(upper[over])) / dt, np.abs(np.spacing(qd[over])))
        qd[under] += factor * np.maximum(np.abs(np.spacing(lower[under])) / dt, np.abs(np.spacing(qd[under])))
        count += int(over.sum() + under.sum())
        q_next = integrate(q, qd, dt)
        over, under = q_next > upper, q_next < lower
        if not (over.any() or under.any()):
            return qd, count
        factor *= 2.0
    qd[over | under] = 0.0
    return qd, count + int((over | under).sum())


def level2_from_feasible_start(qp2: QPProblem, y1: FloatArray) -> tuple[FloatArray, str | None]:
    """Level 2 solved by the project's active-set solver from ``y1``, for a backend that did not solve it.

    ``y1`` (the clipped level-1 solution) satisfies level 2's equality exactly and
    lies in its box, so the primal active-set method (:func:`ckik_qp.qp.activeset.solve_bls`
    with ``feasible_start``) starts feasible and cannot report the problem
    infeasible; where a backend gives up on a feasible set that is (about) a single
    point, or stops short of its tolerances, this returns the level-2 optimum.

    Returns:
        The solution clipped into the box and ``"activeset: optimal"``, or, if the
        active-set solver fails too (or misses the tolerance of :data:`TOLERANCE`),
        ``y1`` itself and ``None`` (the position task alone, as before).
    """
    res = solve_bls(qp2.M, qp2.r, qp2.rho, qp2.lb, qp2.ub, qp2.A, qp2.b, qp2.w, x0=y1, feasible_start=True)
    if not res.solved:
        return y1, None
    if qp2.bound_violation(res.x) > TOLERANCE * qp2.scale:
        return y1, None
    if qp2.equality_residual(res.x) > TOLERANCE * qp2.equality_scale(res.x):
        return y1, None
    return np.clip(res.x, qp2.lb, qp2.ub), f"activeset: {res.text}"


# --------------------------------------------------------------------------- the fused, compiled step
# The fused, compiled step of the hierarchical QP (both levels, one kernel).
#
# :func:`hqp_step` computes what :meth:`HQP.compute_generic` computes through the
# generic QP layer with backend ``"activeset"`` (:mod:`ckik_qp.qp.activeset` on each
# level), without building :class:`~ckik_qp.qp.QPProblem` objects: the box, both
# levels in the normalised velocity ``y = qd / qd_max``, the clip of the level-1
# solution, the level-2 fallback, the tolerance checks of :class:`~ckik_qp.qp.QPBackend`,
# the masks of active position and velocity bounds, ``velocity_limits`` hard or
# scaled (eq. 12) and the rounding correction of :func:`keep_inside` (the module
# docstring has the maths). The loop runs it through :func:`hqp_abi_step` and
# ``HQP.compute`` calls it directly, so both run the same floating-point operations.
#
# Warm starts: the per-trial ``state`` holds ``[code, detail, W1 (n), W2 (n)]``:
# the step code of the last call (:data:`STEP_OK`, :data:`STEP_FALLBACK`,
# :data:`STEP_LEVEL1_FAILED`, :data:`STEP_LEVEL2_FAILED`), the solver status behind
# a fallback or failure, and the working sets (``-1/0/+1`` per variable) of both
# levels, which start the next call. Level 1 starts from 0 (inside the box when
# ``q`` is within its limits) with its warm working set moved onto the bounds;
# level 2 starts from the clipped level-1 solution ``y1``, which satisfies the
# equality exactly, keeping the warm entries that ``y1`` meets.

#: Step codes written to ``state[0]``.
STEP_OK = 0
STEP_FALLBACK = 1  #: level 2 not solved: the step is the clipped level-1 solution
STEP_LEVEL1_FAILED = -1  #: level 1 not solved (a QP failure)
STEP_LEVEL2_FAILED = -2  #: level 2 hit a hard error (a QP failure)

#: Tolerance of the checks (that of the ``activeset`` backend, :attr:`ckik_qp.qp.QPBackend.tolerance`).
TOLERANCE = 1e-9
#: Per-trial state entries for ``n`` variables.
STATE_HEADER = 2


@jit_noalloc
def hqp_state_size(n: int) -> int:
    """Entries of the per-trial state: code, detail and two working sets."""
    return STATE_HEADER + 2 * n


@jit_noalloc
def hqp_workspace_size(n: int) -> int:
    """Float workspace entries :func:`hqp_step` needs."""
    return 15 * n + 9 + workspace_size(n, 3, 3)


@jit_noalloc
def _keep_inside(q: FloatArray, qd: FloatArray, dt: float, lower: FloatArray, upper: FloatArray) -> int:
    """:func:`keep_inside` in place, component by component; returns the corrections made."""
    count = 0
    for i in range(q.shape[0]):
        qn = q[i] + dt * qd[i]
        if not (qn > upper[i] or qn < lower[i]):
            continue
        factor = 1.0
        fixed = False
        for _ in range(4):
            if qn > upper[i]:
                qd[i] -= factor * max(abs(np.spacing(upper[i])) / dt, abs(np.spacing(qd[i])))
            else:
                qd[i] += factor * max(abs(np.spacing(lower[i])) / dt, abs(np.spacing(qd[i])))
            count += 1
            qn = q[i] + dt * qd[i]
            if not (qn > upper[i] or qn < lower[i]):
                fixed = True
                break
            factor *= 2.0
        if not fixed:
            qd[i] = 0.0
            count += 1
    return count


@jit_noalloc
def _finite_check(x: FloatArray, lb: FloatArray, ub: FloatArray, scale: float) -> bool:
    """The bound check of :meth:`ckik_qp.qp.QPBackend._checked`: finite and within ``TOLERANCE * scale``."""
    tol = TOLERANCE * scale
    for i in range(x.shape[0]):
        if not np.isfinite(x[i]):
            return False
        if lb[i] - x[i] > tol or x[i] - ub[i] > tol:
            return False
    return True


@jit_noalloc
def _failed(
    state: FloatArray,
    code: int,
    detail: int,
    out: FloatArray,
    held: Any,
    vel: Any,
    scale: float,
    s1: int,
    s2: int,
    it1: int,
    it2: int,
) -> tuple[float, int, int, int, int, int, int]:
    """A failed step: ``out`` all NaN, no mask set, ``state`` holding ``code`` and the solver status ``detail``."""
    for i in range(out.shape[0]):
        out[i] = np.nan
        held[i] = False
        vel[i] = False
    state[0] = code
    state[1] = detail
    return scale, code, s1, s2, it1, it2, 0


@jit_noalloc
def _levels_data(
    q: FloatArray,
    J: FloatArray,
    lower: FloatArray,
    upper: FloatArray,
    qd_max: FloatArray,
    dt: float,
    hard: bool,
    lo: FloatArray,
    hi: FloatArray,
    lb: FloatArray,
    ub: FloatArray,
    ones: FloatArray,
    d2: FloatArray,
    M1: FloatArray,
    M2: FloatArray,
) -> float:
    """The data both levels share, in the normalised velocity ``y = D^{-1} qd``, ``D = diag(qd_max)``.

    The box of ``qd`` (:meth:`~ckik_qp.ik.strategy.StepProblem.step_bounds`, velocity limits only when
    ``hard``) into ``lo``, ``hi`` and that of ``y`` into ``lb = lo / qd_max``, ``ub = hi / qd_max``; the
    level-1 weights (``ones``), the level-2 weights ``d2 = qd_max^2`` (the damping acts on ``||D y||^2``),
    ``M1 = J_v D`` and ``M2 = J_w D``. Returns the bound scale ``max(1, |finite bounds of y|)``.
    """
    bscale = 1.0
    for i in range(q.shape[0]):
        plo = (lower[i] - q[i]) / dt
        phi = (upper[i] - q[i]) / dt
        if hard:
            plo = max(-qd_max[i], plo)
            phi = min(qd_max[i], phi)
        lo[i] = plo
        hi[i] = phi
        di = qd_max[i]
        lb[i] = plo / di
        ub[i] = phi / di
        if abs(lb[i]) < np.inf:
            bscale = max(bscale, abs(lb[i]))
        if abs(ub[i]) < np.inf:
            bscale = max(bscale, abs(ub[i]))
        ones[i] = 1.0
        d2[i] = di * di
        for a in range(3):
            M1[a, i] = J[a, i] * di
            M2[a, i] = J[3 + a, i] * di
    return bscale


@jit_noalloc
def _checked_level2(
    s2: int, y2: FloatArray, lb: FloatArray, ub: FloatArray, bscale: float, M1: FloatArray, b2: FloatArray
) -> int:
    """Level 2's status after the checks of :class:`~ckik_qp.qp.QPBackend`: a solved ``y2`` outside the box by
    more than ``TOLERANCE * bscale``, or off ``M1 y = b2`` by more than ``TOLERANCE`` times its scale, is
    ``INACCURATE``."""
    if s2 != SOLVED:
        return s2
    if not _finite_check(y2, lb, ub, bscale):
        return INACCURATE
    resid, escale = equality_residual(M1, b2, y2)
    if resid > TOLERANCE * escale:
        return INACCURATE
    return s2


@jit_noalloc
def _velocity_and_active_bounds(
    q: FloatArray,
    lower: FloatArray,
    upper: FloatArray,
    qd_max: FloatArray,
    dt: float,
    hard: bool,
    y: FloatArray,
    lb: FloatArray,
    ub: FloatArray,
    lo: FloatArray,
    hi: FloatArray,
    tol: float,
    out: FloatArray,
    held: Any,
    vel: Any,
) -> None:
    """``qd = clip(D y, lo, hi)`` into ``out``, and the masks of the bounds ``y`` is on (within ``tol``).

    An active bound is a position bound (``held``) when the position limit is the tighter side of the
    box, else a velocity bound (``vel``); with ``hard`` false every bound is a position bound.
    """
    for i in range(q.shape[0]):
        at_lo = y[i] <= lb[i] + tol
        at_hi = y[i] >= ub[i] - tol
        if hard:
            pos_lo = (lower[i] - q[i]) / dt >= -qd_max[i]
            pos_hi = (upper[i] - q[i]) / dt <= qd_max[i]
            held[i] = (at_lo and pos_lo) or (at_hi and pos_hi)
            vel[i] = (at_lo and not pos_lo) or (at_hi and not pos_hi)
        else:
            held[i] = at_lo or at_hi
            vel[i] = False
        out[i] = min(max(y[i] * qd_max[i], lo[i]), hi[i])


@jit_noalloc
def hqp_step(
    q: FloatArray,
    J: FloatArray,
    v: FloatArray,
    w: FloatArray,
    lower: FloatArray,
    upper: FloatArray,
    qd_max: FloatArray,
    dt: float,
    rho: float,
    lam: float,
    hard: bool,
    out: FloatArray,
    held: Any,
    vel: Any,
    state: FloatArray,
    ws: FloatArray,
) -> tuple[float, int, int, int, int, int, int]:
    """One HQP step (see the module docstring and :mod:`solvers.hqp`).

    Args:
        q: ``(n,)`` configuration (mm, rad).
        J: ``(6, n)`` Jacobian, linear rows first.
        v: ``(3,)`` commanded linear velocity, mm/s.
        w: ``(3,)`` commanded angular velocity, rad/s.
        lower: ``(n,)`` lower limits.
        upper: ``(n,)`` upper limits.
        qd_max: ``(n,)`` velocity limits (mm/s, rad/s).
        dt: Time step, s.
        rho: Level-1 regularisation on ``||qd / qd_max||^2``, (mm/s)^2.
        lam: Level-2 damping on ``||qd||^2``.
        hard: Velocity limits as bounds (``"hard"``) or eq. (12) afterwards (``"scaled"``).
        out: ``(n,)`` receives the joint velocity.
        held: ``(n,)`` boolean, receives the mask of active position bounds.
        vel: ``(n,)`` boolean (or float: 1.0 / 0.0), receives the mask of active velocity bounds.
        state: ``(hqp_state_size(n),)`` warm-start state (all 0 before a run), updated.
        ws: Float workspace of :func:`hqp_workspace_size` entries.

    Returns:
        ``(scale, code, status1, status2, iterations1, iterations2, nudged)``:
        eq. (12)'s scale (1 with hard limits), the step code, the solver status
        and iterations of each level (``status2 = -1`` if level 2 did not run)
        and the number of rounding corrections.
    """
    n = q.shape[0]
    st1 = state[STATE_HEADER : STATE_HEADER + n]
    st2 = state[STATE_HEADER + n : STATE_HEADER + 2 * n]
    if ws.shape[0] < hqp_workspace_size(n):
        return _failed(
            state, STEP_LEVEL1_FAILED, WORKSPACE_TOO_SMALL, out, held, vel, 1.0, WORKSPACE_TOO_SMALL, -1, 0, 0
        )
    o = 0
    lo = ws[o : o + n]
    o += n
    hi = ws[o : o + n]
    o += n
    lb = ws[o : o + n]
    o += n
    ub = ws[o : o + n]
    o += n
    ones = ws[o : o + n]
    o += n
    d2 = ws[o : o + n]
    o += n
    y1 = ws[o : o + n]
    o += n
    y2 = ws[o : o + n]
    o += n
    M1 = ws[o : o + 3 * n].reshape(3, n)
    o += 3 * n
    M2 = ws[o : o + 3 * n].reshape(3, n)
    o += 3 * n
    b2 = ws[o : o + 3]
    o += 3
    mult = ws[o : o + n + 3]
    o += n + 3
    none = ws[o : o + 3]  # empty equality data of level 1 (views of length 0)
    o += 3
    rest = ws[o:]
    bscale = _levels_data(q, J, lower, upper, qd_max, dt, hard, lo, hi, lb, ub, ones, d2, M1, M2)
    # Level 1: min 1/2 |J_v D y - v|^2 + rho/2 |y|^2 over the box, from y = 0.
    y1[:] = 0.0
    cap1 = default_max_iterations(n, 0)
    s1, it1 = bls_solve(M1, v, rho, ones, none[0:0].reshape(0, n), none[0:0], lb, ub, y1, st1, mult, cap1, rest)
    if s1 == SOLVED and not _finite_check(y1, lb, ub, bscale):
        s1 = INACCURATE
    if s1 != SOLVED:
        st1[:] = 0.0
        st2[:] = 0.0
        return _failed(state, STEP_LEVEL1_FAILED, s1, out, held, vel, 1.0, s1, -1, it1, 0)
    for i in range(n):
        y1[i] = min(max(y1[i], lb[i]), ub[i])
        y2[i] = y1[i]
    # Level 2: min 1/2 |J_w D y - w|^2 + lam/2 |D y|^2 over the box and J_v D y = J_v D y1, from y1.
    for a in range(3):
        s = 0.0
        for i in range(n):
            s += M1[a, i] * y1[i]
        b2[a] = s
    cap2 = default_max_iterations(n, 3)
    s2, it2 = bls_solve(M2, w, lam, d2, M1, b2, lb, ub, y2, st2, mult, cap2, rest)
    s2 = _checked_level2(s2, y2, lb, ub, bscale, M1, b2)
    code = STEP_OK
    y = y2
    if s2 == SOLVED:
        for i in range(n):
            y2[i] = min(max(y2[i], lb[i]), ub[i])
    elif s2 in (NON_FINITE, WORKSPACE_TOO_SMALL):
        st2[:] = 0.0
        return _failed(state, STEP_LEVEL2_FAILED, s2, out, held, vel, 1.0, s1, s2, it1, it2)
    else:  # iteration limit, infeasible or inaccurate: the clipped level-1 solution
        code = STEP_FALLBACK
        y = y1
        st2[:] = 0.0
    _velocity_and_active_bounds(
        q, lower, upper, qd_max, dt, hard, y, lb, ub, lo, hi, TOLERANCE * bscale, out, held, vel
    )
    scale = 1.0
    if not hard:  # eq. (12)
        scale = uniform_scale_kernel(out, qd_max)
        for i in range(n):
            out[i] = out[i] * scale
    nudged = _keep_inside(q, out, dt, lower, upper)
    state[0] = code
    state[1] = 0.0 if code == STEP_OK else s2
    return scale, code, s1, s2, it1, it2, nudged


def level1_solution(ws: FloatArray, n: int) -> FloatArray:
    """The clipped level-1 solution ``y1`` that the last :func:`hqp_step` call left in its workspace ``ws``."""
    return ws[6 * n : 7 * n]


def step_status(state: FloatArray) -> str:
    """The status text of the last step of a trial, from its ``state`` (what ``Step.status`` or the loop says).

    ``"ok"``, ``"level2_fallback"``, or ``"activeset: level 1: <solver status>"``
    (``level 2`` likewise), the status :func:`ckik_qp.ik.loop.solve` records for a
    :class:`~ckik_qp.exceptions.QPError` of the fused step.
    """
    code = int(state[0])
    if code == STEP_OK:
        return "ok"
    if code == STEP_FALLBACK:
        return "level2_fallback"
    level = 1 if code == STEP_LEVEL1_FAILED else 2
    return f"activeset: level {level}: {STATUS_TEXT[int(state[1])]}"


def hqp_abi_workspace_size(n: int) -> int:
    """Workspace entries of :func:`hqp_abi_step`: the velocity-active mask and :func:`hqp_step`'s."""
    return n + int(hqp_workspace_size(n))


def hqp_state_entries(n: int) -> int:
    """State entries of a trial (:func:`hqp_state_size`)."""
    return int(hqp_state_size(n))


@step_kernel(
    state_size=hqp_state_entries, workspace_size=hqp_abi_workspace_size, status_text=step_status, allocates=False
)
def hqp_abi_step(
    q: FloatArray,
    J: FloatArray,
    v: FloatArray,
    w: FloatArray,
    lower: FloatArray,
    upper: FloatArray,
    qd_max: FloatArray,
    dt: float,
    params: FloatArray,
    state: FloatArray,
    ws: FloatArray,
    qd: FloatArray,
    held: Any,
) -> float:
    """The compiled step (ABI of :mod:`ckik_qp.ik.compiled_step`); ``params = (rho, lambda, hard)``.

    ``state`` is :func:`hqp_step`'s (its entry 0, the step code, is the ABI's
    status: negative when a level failed); the velocity-active mask is carved
    from ``ws``.
    """
    n = q.shape[0]
    res = hqp_step(
        q, J, v, w, lower, upper, qd_max, dt, params[0], params[1], params[2] != 0.0, qd, held, ws[:n], state, ws[n:]
    )
    return res[0]


class HQP(Strategy):
    """Two-level lexicographic QP, position over orientation (see the module docstring).

    Args:
        damping: ``lambda >= 0``, level-2 weight on ``||qd||^2`` (the analogue of eq. 11's damping).
        backend: QP backend name (:func:`ckik_qp.qp.installed_backends`; ``"cvxpy"`` is the reference;
            the default ``"activeset"`` runs the fused compiled step).
        regularization: ``rho >= 0``, level-1 weight on ``||qd / qd_max||^2``, (mm/s)^2. ``0`` gives
            exact priority: the position level is then the position-only bounded least-squares
            optimum, and level 2 chooses among all its minimisers (backends that need a definite
            Hessian, :attr:`~ckik_qp.qp.QPBackend.needs_definite_hessian`, refuse it with a
            message naming a value to pass). The default is ``0``; ``rho > 0`` (e.g. ``1e-2``)
            is the regularised form, which trades up to about 1e-5 |v| of position for conditioning.
        velocity_limits: ``"hard"`` (default): velocity limits are bounds of both QPs;
            ``"scaled"``: only position bounds in the QPs, then eq. (12).
    """

    name = "hqp"
    summary = "hierarchical QP: position over orientation, hard position and velocity bounds"

    def __init__(
        self,
        *,
        damping: float = 1e-6,
        backend: str = DEFAULT_BACKEND,
        regularization: float = DEFAULT_REGULARIZATION,
        velocity_limits: str = "hard",
    ) -> None:
        super().__init__(damping=damping)
        self.backend = check_backend(backend, "backend")
        self.regularization = val.real("regularization", regularization, minimum=0.0)
        self.velocity_limits = val.choice("velocity_limits", velocity_limits, VELOCITY_MODES)
        if backend_class(self.backend).needs_definite_hessian:
            for field, value, example in (("damping", damping, "1e-6"), ("regularization", regularization, "1e-2")):
                if value == 0:
                    what = " (the default: exact priority)" if field == "regularization" else ""
                    raise InvalidInput(
                        field,
                        value,
                        f"a {field} > 0 with backend {self.backend!r}: it needs a definite Hessian, so pass "
                        f"{field} > 0, e.g. {field}={example}; {field} 0{what} works with: "
                        f"{', '.join(semidefinite_backends())}",
                    )
        self._levels: tuple[QPBackend, QPBackend] | None = None
        self._state: FloatArray | None = None  # warm start of the fused step (backend "activeset")

    #: Backend whose steps run fused in one compiled kernel (:mod:`solvers.hqp`).
    FUSED_BACKEND = "activeset"

    def reset(self, robot: Robot) -> None:
        """New solver objects for a new run (one per level, so each warm-starts from its own past)."""
        super().reset(robot)
        self._levels = (create_backend(self.backend), create_backend(self.backend))
        self._state = None

    @property
    def levels(self) -> tuple[QPBackend, QPBackend]:
        """The level-1 and level-2 backend instances (created on first use)."""
        if self._levels is None:
            self._levels = (create_backend(self.backend), create_backend(self.backend))
        return self._levels

    def bounds(self, problem: StepProblem) -> tuple[FloatArray, FloatArray]:
        """The box ``[l, u]`` of both levels (velocity limits included only when ``"hard"``)."""
        if self.velocity_limits == "hard":
            return problem.step_bounds()
        return (problem.lower - problem.q) / problem.dt, (problem.upper - problem.q) / problem.dt

    def build_level1(self, problem: StepProblem, lo: FloatArray, hi: FloatArray) -> QPProblem:
        """Level 1 in ``y = qd / qd_max``: ``min 1/2 ||J_v D y - v||^2 + rho/2 ||y||^2``, ``lo <= D y <= hi``."""
        d = problem.qd_max
        return QPProblem.least_squares(problem.Jv * d, problem.v, self.regularization, lo / d, hi / d)

    def build_level2(self, problem: StepProblem, qp1: QPProblem, y1: FloatArray) -> QPProblem:
        """Level 2 in ``y``: ``min 1/2 ||J_w D y - w||^2 + lambda/2 ||D y||^2`` s.t. box, ``J_v D y = J_v D y1``.

        ``y1`` must already lie in the box of ``qp1`` (then the equality is feasible). The
        damping acts on the plain ``||qd||^2 = ||D y||^2`` (weights ``qd_max^2``), so the
        Hessian is ``(J_w D)^T (J_w D) + lambda D^2``.
        """
        d = problem.qd_max
        A = qp1.M
        M = problem.Jw * d
        return QPProblem.least_squares(M, problem.w, self.damping, qp1.lb, qp1.ub, A, A @ y1, d * d, bounds_of=qp1)

    def compiled_step(self) -> CompiledStep | None:
        """The fused step (:func:`hqp_abi_step`) with backend ``"activeset"``, else ``None`` (:meth:`compute`).

        Parameters: ``(regularization, damping, hard velocity limits)``.
        """
        if self.backend != self.FUSED_BACKEND:
            return None
        return CompiledStep(hqp_abi_step, (self.regularization, self.damping, float(self.velocity_limits == "hard")))

    def compute(self, problem: StepProblem) -> Step:
        """The step: fused (:meth:`compute_fused`) with backend ``"activeset"``, else :meth:`compute_generic`."""
        if self.backend == self.FUSED_BACKEND:
            return self.compute_fused(problem)
        return self.compute_generic(problem)

    def compute_fused(self, problem: StepProblem) -> Step:
        """Both levels in one compiled kernel (:func:`hqp_step`), the ``activeset`` solver.

        Equals :meth:`compute_generic` with backend ``"activeset"`` to rounding; see the module
        docstring for its smaller ``Step.info``.

        Raises:
            QPError: when level 1 is not solved, or level 2 fails hard (carrying the problem
                :meth:`build_level1` / :meth:`build_level2` builds).
        """
        n = problem.n
        state = self._state
        if state is None or state.shape[0] != STATE_HEADER + 2 * n:  # hqp_state_size(n)
            state = self._state = np.zeros(hqp_state_size(n))
        ws = self._step_memory(n, 1, hqp_abi_workspace_size(n))[1]
        qd = np.empty(n)
        held = np.empty(n, bool)
        vel = np.empty(n, bool)
        scale, code, s1, s2, it1, it2, nudged = hqp_step(
            *problem.kernel_inputs(),
            self.regularization,
            self.damping,
            self.velocity_limits == "hard",
            qd,
            held,
            vel,
            state,
            ws,
        )
        if code < 0:
            lo, hi = self.bounds(problem)
            qp1 = self.build_level1(problem, lo, hi)
            if code == STEP_LEVEL1_FAILED:
                raise QPError(self.backend, f"level 1: {STATUS_TEXT[s1]}", qp1, detail=qp_status(s1).value)
            qp2 = self.build_level2(problem, qp1, level1_solution(ws, n).copy())
            raise QPError(self.backend, f"level 2: {STATUS_TEXT[s2]}", qp2, detail=qp_status(s2).value)
        info: dict[str, Any] = {
            "level1": STATUS_TEXT[s1],
            "level2": STATUS_TEXT[s2],
            "fallback": STATUS_TEXT[s2] if code == STEP_FALLBACK else None,
            "level2_rescue": None,  # the fused step is the active-set solver already
            "level1_iterations": it1,
            "level2_iterations": it2,
            "velocity_active": vel,
            "nudged": nudged,
            "fused": True,
        }
        status = "ok" if code == STEP_OK else "level2_fallback"
        return Step(qd, held=held, scale=scale, status=status, info=info)

    def compute_generic(self, problem: StepProblem) -> Step:
        """The step through the generic QP layer: two :class:`~ckik_qp.qp.QPProblem` and the backend's ``solve``."""
        level1, level2 = self.levels
        lo, hi = self.bounds(problem)
        d = problem.qd_max
        qp1 = self.build_level1(problem, lo, hi)
        s1 = level1.solve(qp1)
        s1.raise_if_failed(qp1, "level 1")
        y1 = np.clip(s1.x, qp1.lb, qp1.ub)
        qp2 = self.build_level2(problem, qp1, y1)
        s2 = level2.solve(qp2)
        fallback: str | None = None
        rescue: str | None = None
        status = "ok"
        if s2.found:
            y = np.clip(s2.x, qp1.lb, qp1.ub)
        elif s2.kind is QPStatus.ERROR:
            raise QPError(s2.backend, f"level 2: {s2.status}", qp2, detail=s2.kind.value)
        else:
            fallback, status = s2.status, "level2_fallback"
            y, rescue = level2_from_feasible_start(qp2, y1)
        held, velocity_active = self._active(problem, qp1, y, level1.tolerance)
        qd = np.clip(y * d, lo, hi)
        scale = 1.0
        if self.velocity_limits == "scaled":
            scale = float(uniform_scale(qd, d))
            qd = qd * scale
        qd, nudged = keep_inside(problem.q, qd, problem.dt, problem.lower, problem.upper)
        info: dict[str, Any] = {
            "level1": s1.status,
            "level2": s2.status,
            "fallback": fallback,
            "level2_rescue": rescue,
            "level1_time_s": s1.solve_time_s,
            "level2_time_s": s2.solve_time_s,
            "level1_iterations": s1.iterations,
            "level2_iterations": s2.iterations,
            "velocity_active": velocity_active,
            "nudged": nudged,
        }
        return Step(qd, held=held, scale=scale, status=status, info=info)

    def _active(
        self, problem: StepProblem, qp1: QPProblem, y: FloatArray, tolerance: float
    ) -> tuple[BoolArray, BoolArray]:
        """Masks of active position bounds and active velocity bounds at ``y`` (within the backend tolerance)."""
        at_lo, at_hi = qp1.active_bounds(y, tolerance)
        if self.velocity_limits == "scaled":
            return at_lo | at_hi, np.zeros(problem.n, bool)
        pos_lo = (problem.lower - problem.q) / problem.dt >= -problem.qd_max
        pos_hi = (problem.upper - problem.q) / problem.dt <= problem.qd_max
        held = (at_lo & pos_lo) | (at_hi & pos_hi)
        return held, (at_lo & ~pos_lo) | (at_hi & ~pos_hi)
