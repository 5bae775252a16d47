"""The rules of an IK run, written once: evaluation, stopping, update, guard, stall, bookkeeping.

Both drivers of :mod:`ckik_qp.ik.engine` (the compiled loop that calls a
strategy's compiled step, and the Python loop that calls
:meth:`~ckik_qp.ik.strategy.Strategy.compute`) run a trial as::

    outcome = evaluate_trial(...)            # FK, Jacobian, error (eq. 4), twist (eq. 5), stop tests
    while outcome == RUNNING:
        qd, held, scale = <the strategy's step>
        outcome = advance_trial(...)         # update (eq. 6/13), guard, tallies, evaluate again

and never decide anything else, so every rule below holds for every strategy and
both engines. The run's data travel in named structures (:class:`Constants`,
:class:`Limits`, :class:`Trials`, :class:`History`, :class:`Scratch`): numba
passes named tuples of arrays to compiled code as they are.

Outcome codes (:data:`RUNNING` while a trial runs; :func:`ckik_qp.ik.results.failure_of`
maps them to :class:`~ckik_qp.ik.results.Failure`):

=====================  ====  ================================================================
code                   int   when
=====================  ====  ================================================================
:data:`CONVERGED`      0     both thresholds hold (never when following a path)
:data:`LAST`           1     ``updates == last_update``: ``max_iterations``, or the path's end
:data:`STALLED`        2     ``stall_after`` consecutive updates moved no variable by more than ``stall_step``
:data:`STEP_FAILED`    3     the strategy's step failed (a QP failure); no update
:data:`NON_FINITE`     4     non-finite Jacobian, error, twist or velocity (no update), or a malformed step
:data:`RAISED`         5     the strategy's ``compute`` raised (a bug in it; batches only, see ``isolate``)
=====================  ====  ================================================================
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from ckik_qp.compiled.jit import jit, jit_inline, jit_noalloc
from ckik_qp.model.kernels import evaluate
from ckik_qp.validation import BoolArray, FloatArray

RUNNING = -1
CONVERGED = 0
LAST = 1
STALLED = 2
STEP_FAILED = 3
NON_FINITE = 4
RAISED = 5


class Constants(NamedTuple):
    """The settings of a run, as compiled code reads them (:class:`~ckik_qp.ik.settings.LoopSettings`).

    Attributes:
        dt: Time step, s.
        v_lim: Largest commanded linear speed, mm/s.
        w_lim: Largest commanded angular speed, rad/s.
        position_tolerance: Threshold on ``eps_p``, mm.
        orientation_tolerance: Threshold on ``eps_R``, rad.
        stall_step: Largest per-update change (mm or rad) that counts as no motion.
        last_update: Updates after which a trial ends with :data:`LAST`.
        stall_after: Consecutive motionless updates that end a trial (0: never).
        saturated: Twist mode ``"saturated"`` (else ``"constant"``, eq. 5 literally).
        follow: Follow a path: target ``k`` at update ``k``, no convergence stop.
        reflect: Reflect negative ``theta`` at the chart boundary.
        record: Keep each trial's per-iteration :class:`History`.
    """

    dt: float
    v_lim: float
    w_lim: float
    position_tolerance: float
    orientation_tolerance: float
    stall_step: float
    last_update: int
    stall_after: int
    saturated: bool
    follow: bool
    reflect: bool
    record: bool


class Limits(NamedTuple):
    """The robot as compiled code reads it.

    Attributes:
        lengths: ``(N,)`` segment lengths, mm.
        offsets: ``(N,)`` straight length after each segment, mm.
        lower: ``(n,)`` lower limits the strategy sees (``-theta_max`` for reflected ``theta``).
        upper: ``(n,)`` upper limits.
        qd_max: ``(n,)`` velocity limits, mm/s and rad/s.
        reflectable: ``(n,)`` the ``theta`` entries reflected at 0 (each followed by its ``delta``).
    """

    lengths: FloatArray
    offsets: FloatArray
    lower: FloatArray
    upper: FloatArray
    qd_max: FloatArray
    reflectable: BoolArray


class Trials(NamedTuple):
    """Per-trial state and outcome of ``B`` trials (leading axis: the trial).

    Attributes:
        q: ``(B, n)`` configurations, updated in place (the final ones at the end).
        target_position: ``(B, K, 3)`` target positions, mm (``K = 1`` for a fixed target).
        target_rotation: ``(B, K, 3, 3)`` target rotations.
        outcome: ``(B,)`` outcome codes, :data:`RUNNING` until a trial ends.
        updates: ``(B,)`` updates applied.
        position_error: ``(B,)`` latest ``eps_p``, mm.
        orientation_error: ``(B,)`` latest ``eps_R``, rad.
        best_position_error: ``(B,)`` running minimum of ``eps_p`` (``inf`` at the start).
        divergence: ``(B,)`` largest rise of ``eps_p`` above its running minimum, mm.
        limit_violations: ``(B,)`` updates in which the guard clipped.
        max_limit_violation: ``(B,)`` largest clipped distance, mm or rad.
        reflections: ``(B,)`` chart-boundary reflections.
        still: ``(B,)`` consecutive motionless updates.
        step_state: ``(B, S)`` each trial's compiled-step state (zeros at the start).
    """

    q: FloatArray
    target_position: FloatArray
    target_rotation: FloatArray
    outcome: Any
    updates: Any
    position_error: FloatArray
    orientation_error: FloatArray
    best_position_error: FloatArray
    divergence: FloatArray
    limit_violations: Any
    max_limit_violation: FloatArray
    reflections: Any
    still: Any
    step_state: FloatArray


class History(NamedTuple):
    """Per-iteration history of each trial (``R = last_update`` rows when recorded, else none).

    Attributes:
        q: ``(B, R + 1, n)`` configurations.
        position_error: ``(B, R + 1)`` ``eps_p``, mm.
        orientation_error: ``(B, R + 1)`` ``eps_R``, rad.
        held: ``(B, R, n)`` variables the strategy held in each update.
        clamped: ``(B, R, n)`` variables the guard clipped in each update.
        scale: ``(B, R)`` scale of eq. (12) of each update.
    """

    q: FloatArray
    position_error: FloatArray
    orientation_error: FloatArray
    held: BoolArray
    clamped: BoolArray
    scale: FloatArray


class Scratch(NamedTuple):
    """Arrays one iteration writes: the Jacobian and twist the step reads, the guard's output.

    Attributes:
        J: ``(6, n)`` Jacobian at the current configuration.
        twist: ``(6,)`` commanded ``[v; w]``.
        q_new: ``(n,)`` the guarded update.
        clipped: ``(n,)`` the variables the guard clipped.
        ws: Workspace of the model kernels.
    """

    J: FloatArray
    twist: FloatArray
    q_new: FloatArray
    clipped: BoolArray
    ws: FloatArray


@jit_noalloc
def guard_update(
    q: FloatArray, qd: FloatArray, dt: float, lower: FloatArray, upper: FloatArray, q_out: FloatArray, clipped: Any
) -> tuple[float, float, bool]:
    """The update of eqs. (6)/(13) and the last guard: ``q_out = clip(q + dt qd)``.

    Writes which variables were clipped into ``clipped``; returns the largest
    clipped distance (0 if none), the largest change ``|q_out - q|`` and whether
    ``qd`` was finite (if not, ``q_out`` is meaningless).
    """
    worst = 0.0
    moved = 0.0
    for i in range(qd.shape[0]):
        if not math.isfinite(qd[i]):
            return 0.0, 0.0, False
    for i in range(q.shape[0]):
        qn = q[i] + dt * qd[i]
        c = qn
        if c > upper[i]:
            c = upper[i]
        elif c < lower[i]:
            c = lower[i]
        clipped[i] = c != qn
        if clipped[i] and abs(qn - c) > worst:
            worst = abs(qn - c)
        d = abs(c - q[i])
        if d > moved:
            moved = d
        q_out[i] = c
    return worst, moved, True


@jit_noalloc
def reflect_thetas(q: FloatArray, reflectable: Any) -> int:
    """Map every negative reflectable ``theta_t`` to ``(-theta_t, delta_t + pi)`` in place.

    ``reflectable`` marks the ``theta`` entries (each followed by its ``delta``);
    ``delta`` is wrapped into ``(-pi, pi]``. Returns how many were reflected.
    """
    count = 0
    for i in range(q.shape[0]):
        if reflectable[i] and q[i] < 0.0:
            q[i] = -q[i]
            d = q[i + 1] + math.pi
            if d > math.pi:
                d -= 2.0 * math.pi
            q[i + 1] = d
            count += 1
    return count


@jit_inline
def track_divergence(tr: Trials, b: int, e_p: float) -> None:
    """Update trial ``b``'s running minimum of ``eps_p`` and its largest rise above it.

    A NaN never becomes the minimum and never counts as a rise; an infinite error
    after a finite one is an infinite rise.
    """
    if e_p < tr.best_position_error[b]:
        tr.best_position_error[b] = e_p
    elif e_p - tr.best_position_error[b] > tr.divergence[b]:
        tr.divergence[b] = e_p - tr.best_position_error[b]


@jit_inline
def evaluate_trial(c: Constants, lim: Limits, tr: Trials, hist: History, sc: Scratch, b: int) -> int:
    """Trial ``b``'s model work at its configuration, and the stopping tests.

    FK, Jacobian, pose error (eq. 4) and twist (eq. 5) into ``sc.J`` and
    ``sc.twist``; the errors, the divergence and (when recorded) the history
    entry of update ``k = tr.updates[b]``. Returns :data:`CONVERGED` (both
    thresholds, not when following), :data:`NON_FINITE`, :data:`LAST`
    (``k >= last_update``) or :data:`RUNNING`, tested in that order.
    """
    k = tr.updates[b]
    t = k if c.follow else 0
    q = tr.q[b]
    e_p, e_r, finite = evaluate(
        q,
        lim.lengths,
        lim.offsets,
        tr.target_position[b, t],
        tr.target_rotation[b, t],
        c.dt,
        c.v_lim,
        c.w_lim,
        c.saturated,
        sc.J,
        sc.twist,
        sc.ws,
    )
    tr.position_error[b] = e_p
    tr.orientation_error[b] = e_r
    track_divergence(tr, b, e_p)
    if c.record:
        hist.position_error[b, k] = e_p
        hist.orientation_error[b, k] = e_r
        for i in range(q.shape[0]):
            hist.q[b, k, i] = q[i]
    if e_p < c.position_tolerance and e_r < c.orientation_tolerance and not c.follow:
        return CONVERGED
    if not finite:
        return NON_FINITE
    if k >= c.last_update:
        return LAST
    return RUNNING


@jit_inline
def advance_trial(
    c: Constants,
    lim: Limits,
    tr: Trials,
    hist: History,
    sc: Scratch,
    b: int,
    qd: FloatArray,
    held: Any,
    has_held: bool,
    scale: float,
) -> int:
    """Apply the strategy's velocity ``qd`` to trial ``b`` and evaluate the new configuration.

    The guarded update (:func:`guard_update`; a non-finite ``qd`` ends the trial
    with :data:`NON_FINITE` and no update), the limit-violation tally, the
    ``theta`` reflections, the history entry of this update (``held`` only when
    ``has_held``), the stall count, then :func:`evaluate_trial`. Returns
    :data:`STALLED` once ``stall_after`` consecutive updates moved nothing
    (after that evaluation), else the code of :func:`evaluate_trial`.
    """
    n = qd.shape[0]
    k = tr.updates[b]
    q = tr.q[b]
    clip, moved, finite = guard_update(q, qd, c.dt, lim.lower, lim.upper, sc.q_new, sc.clipped)
    if not finite:
        return NON_FINITE
    if clip > 0.0:
        tr.limit_violations[b] += 1
        if clip > tr.max_limit_violation[b]:
            tr.max_limit_violation[b] = clip
    if c.reflect:
        tr.reflections[b] += reflect_thetas(sc.q_new, lim.reflectable)
    if c.record:
        for i in range(n):
            hist.clamped[b, k, i] = sc.clipped[i]
            if has_held:
                hist.held[b, k, i] = held[i]
        hist.scale[b, k] = scale
    for i in range(n):
        q[i] = sc.q_new[i]
    tr.updates[b] = k + 1
    if moved <= c.stall_step:
        tr.still[b] += 1
    else:
        tr.still[b] = 0
    code = evaluate_trial(c, lim, tr, hist, sc, b)
    if c.stall_after > 0 and tr.still[b] >= c.stall_after:
        return STALLED
    return code


@jit
def new_scratch(n: int, model_workspace: FloatArray) -> Scratch:
    """Fresh :class:`Scratch` for ``n`` variables around a model workspace."""
    return Scratch(np.empty((6, n)), np.empty(6), np.empty(n), np.empty(n, np.bool_), model_workspace)
