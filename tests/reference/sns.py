"""Numpy reference of SNS (Flacco, De Luca, Khatib 2015), the oracle of ``solvers.sns``'s compiled kernel.

Written with LAPACK (numpy's SVD) where the kernel uses a Jacobi SVD and
Householder complements; the two agree to rounding (``tests/test_sns.py``).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ckik_qp.ik.strategy import Step, StepProblem, integrate
from ckik_qp.validation import BoolArray, FloatArray
from solvers.sns import RANK_RTOL, REACH_TOL, VIOLATION_RTOL, SNSInfo, TaskScales, _outside_limits


class _Pass(NamedTuple):
    """Result of one task's SNS pass."""

    qd: FloatArray
    scale: float
    saturated: BoolArray
    #: Orthonormal basis of the null space of ``J_k Z`` (``P_k``), from the first SVD.
    null_basis: FloatArray


def safe_step_bounds(problem: StepProblem) -> tuple[FloatArray, FloatArray]:
    """The box of :meth:`StepProblem.step_bounds`, tightened against rounding.

    ``qd_max = (q_max - q)/dt`` can give ``q + dt qd_max`` one ulp above ``q_max``
    in floating point. Every such bound is pulled inward (never past 0) until
    :func:`~ckik_qp.ik.strategy.integrate` of it stays within the limits, so any
    velocity inside the returned box keeps the configuration inside its limits
    exactly.

    Returns:
        ``(lo, hi)`` in mm/s and rad/s, with ``lo <= 0 <= hi``.

    Raises:
        InvalidInput: ``problem.q`` is outside its limits (then ``0`` is not in
            the box and SNS's "task not executed" fallback would be infeasible).
    """
    q, lower, upper = problem.q, problem.lower, problem.upper
    bad = (q < lower) | (q > upper) | ~np.isfinite(q)
    if bad.any():
        raise _outside_limits(problem, int(np.flatnonzero(bad)[0]))
    lo, hi = problem.step_bounds()
    lo, hi = np.array(lo, dtype=float), np.array(hi, dtype=float)
    dt = problem.dt
    for _ in range(60):
        over = integrate(q, hi, dt) > upper
        under = integrate(q, lo, dt) < lower
        if not (over.any() or under.any()):
            break
        with np.errstate(invalid="ignore"):
            excess_hi = integrate(q, hi, dt) - upper
            excess_lo = lower - integrate(q, lo, dt)
        hi[over] = np.maximum(hi[over] - 2.0 * excess_hi[over] / dt - np.spacing(hi[over]), 0.0)
        lo[under] = np.minimum(lo[under] + 2.0 * excess_lo[under] / dt + np.spacing(-lo[under]), 0.0)
    else:  # pragma: no cover - the loop above converges in one or two passes
        hi[integrate(q, hi, dt) > upper] = 0.0
        lo[integrate(q, lo, dt) < lower] = 0.0
    return lo, hi


def scale_interval(a: FloatArray, b: FloatArray, lo: FloatArray, hi: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Per-joint interval of ``s`` for which ``lo <= s a + b <= hi``.

    The T-RO paper's ``S_min``/``S_max`` (its task-scaling-factor procedure). A joint
    with ``a_i = 0`` gives ``(-inf, inf)`` if ``b_i`` is inside its bounds and the
    empty ``(inf, -inf)`` otherwise (the paper divides by ``a_i`` and leaves this
    case open).

    Returns:
        ``(smin, smax)`` arrays of the same shape as ``a``.
    """
    moving = a != 0.0
    safe = np.where(moving, a, 1.0)
    s_lo = (lo - b) / safe
    s_hi = (hi - b) / safe
    smin = np.where(a > 0, s_lo, s_hi)
    smax = np.where(a > 0, s_hi, s_lo)
    inside = (b >= lo) & (b <= hi)
    smin = np.where(moving, smin, np.where(inside, -np.inf, np.inf))
    smax = np.where(moving, smax, np.where(inside, np.inf, -np.inf))
    return smin, smax


def task_scaling_factor(smin: FloatArray, smax: FloatArray) -> float | None:
    """Largest ``s`` in ``[0, 1]`` inside every interval, or ``None`` if there is none.

    .. math:: s^* = \\min(1, \\min_i S_{max,i})
              \\quad\\text{if}\\quad \\max_i S_{min,i} \\le \\min_i S_{max,i},\\
              \\min_i S_{max,i} \\ge 0,\\ \\max_i S_{min,i} \\le 1
    """
    lo_s = float(np.max(smin)) if smin.size else -np.inf
    hi_s = float(np.min(smax)) if smax.size else np.inf
    if lo_s > hi_s or hi_s < 0.0 or lo_s > 1.0:
        return None
    return min(hi_s, 1.0)


class _TaskInverse(NamedTuple):
    """SVD pieces of ``A = J_k Z_bar`` for the damped solve, the rank and the null space."""

    U: FloatArray
    gain: FloatArray  # sigma / (sigma^2 + lambda), 0 below the cut-off
    Vt: FloatArray  # square: its rows past ``rank`` span the null space of A
    rank: int

    def solve(self, rhs: FloatArray) -> FloatArray:
        return np.asarray(self.Vt[: self.gain.shape[0]].T @ (self.gain * (self.U.T @ rhs)))


def _task_inverse(A: FloatArray, damping: float, cut: float) -> _TaskInverse:
    """Damped pseudoinverse of eq. (11) through the SVD.

    ``A^T (A A^T + lambda I)^{-1} = V diag(sigma / (sigma^2 + lambda)) U^T``. With
    ``lambda = 0`` singular values ``<= cut`` are dropped (the Moore-Penrose inverse
    with a rank cut-off); with ``lambda > 0`` none is (eq. 11 as it stands). ``rank``
    counts the singular values above ``cut`` in both cases.
    """
    m, r = A.shape
    if r == 0:
        return _TaskInverse(np.zeros((m, 0)), np.zeros(0), np.zeros((0, 0)), 0)
    U, sig, Vt = np.linalg.svd(A, full_matrices=True)
    U = U[:, : sig.shape[0]]
    rank = int((sig > cut).sum())
    keep = sig > (cut if damping == 0.0 else 0.0)
    gain = np.where(keep, sig / np.where(keep, sig * sig + damping, 1.0), 0.0)
    return _TaskInverse(U, gain, Vt, rank)


def _row_null_basis(c: FloatArray) -> FloatArray:
    """Orthonormal basis (``r x (r - 1)``) of the vectors orthogonal to ``c``."""
    _, _, Vt = np.linalg.svd(c[None, :], full_matrices=True)
    return np.asarray(Vt[1:].T)


def _sns_pass(
    J: FloatArray,
    x: FloatArray,
    qd_prev: FloatArray,
    Z: FloatArray | None,
    fixed: BoolArray,
    lo: FloatArray,
    hi: FloatArray,
    tol: FloatArray,
    damping: float,
) -> _Pass:
    """One task's SNS iteration (see the module docstring).

    Args:
        J: ``(m, n)`` task Jacobian.
        x: ``(m,)`` task reference.
        qd_prev: Velocity of the higher tasks (inside the box).
        Z: Orthonormal basis of the higher tasks' null space, ``None`` for ``I``.
        fixed: Joints kept at ``qd_prev`` from the start (``"inherited"`` mode).
        lo, hi: The (safe) box.
        tol: Per-joint violation tolerance.
        damping: ``lambda`` of eq. (11).
    """
    n = qd_prev.shape[0]
    m = J.shape[0]
    cut = RANK_RTOL * float(np.linalg.norm(J))
    sat = fixed.copy()
    qN = np.where(sat, qd_prev, 0.0)
    # Zbar: orthonormal basis of range(P_bar); q_tilde as in step 2.
    if Z is None:
        Zbar = np.eye(n)[:, ~sat]
    elif sat.any():
        _, sig, Vt = np.linalg.svd(Z[sat], full_matrices=True)
        Zbar = np.asarray(Z @ Vt[int((sig > REACH_TOL).sum()) :].T)
    else:
        Zbar = Z
    q_tilde = qd_prev.copy()
    best: tuple[float, FloatArray, FloatArray, BoolArray] | None = None
    # P_k: the null space of J_k in range(Z), whatever saturates below.
    if Z is None and not sat.any():
        first = _task_inverse(J, damping, cut)
        null_basis = np.asarray(first.Vt[first.rank :].T)
    else:
        Zk = np.eye(n) if Z is None else Z
        first = _task_inverse(J @ Zk, damping, cut)
        null_basis = np.asarray(Zk @ first.Vt[first.rank :].T) if Zk.shape[1] else Zk
        if sat.any():
            first = _task_inverse(J @ Zbar, damping, cut)
    for attempt in range(n + 1):
        inv = first if attempt == 0 else _task_inverse(J @ Zbar, damping, cut)
        if attempt > 0 and inv.rank < m:
            break  # the remaining joints cannot realise the task: keep the best scaled solution
        a = Zbar @ inv.solve(x)
        b = q_tilde + Zbar @ inv.solve(-(J @ q_tilde))
        a[sat] = 0.0
        b[sat] = qN[sat]
        qd = a + b
        free = ~sat
        over = free & (qd > hi + tol)
        under = free & (qd < lo - tol)
        violating = over | under
        if not violating.any():
            return _Pass(qd, 1.0, sat, null_basis)
        smin, smax = scale_interval(a[free], b[free], lo[free], hi[free])
        s = task_scaling_factor(smin, smax)
        if s is not None and (best is None or s > best[0]):
            best = (s, a, b, sat.copy())
        # The most critical joint: among the violating ones, the first to leave
        # its bounds as s grows (smallest S_max); the T-RO paper's argmin over all
        # joints picks the same joint whenever min S_max < 1.
        smax_all = np.full(n, np.inf)
        smax_all[free] = smax
        j = int(np.flatnonzero(violating)[np.argmin(smax_all[violating])])
        target = hi[j] if over[j] else lo[j]
        if Z is None:
            sat[j] = True
            qN[j] = target
            Zbar = np.eye(n)[:, ~sat]
            q_tilde = np.where(sat, qN, qd_prev)
        else:
            c = Zbar[j]
            norm2 = float(c @ c)
            if norm2 <= REACH_TOL**2:
                break  # the task cannot move joint j without disturbing higher tasks
            sat[j] = True
            qN[j] = target
            # Minimum-norm move in range(Zbar) that brings joint j to its bound and
            # keeps the joints saturated before (and the higher tasks) unchanged.
            q_tilde = q_tilde + Zbar @ c * ((target - q_tilde[j]) / norm2)
            Zbar = np.asarray(Zbar @ _row_null_basis(c))
    if best is None:
        return _Pass(qd_prev.copy(), 0.0, fixed.copy(), null_basis)
    s, a, b, sat_best = best
    return _Pass(s * a + b, s, sat_best, null_basis)


def reference_step(problem: StepProblem, damping: float, saturation: str = "per_task") -> Step:
    """One SNS step in numpy: the readable reference of the compiled kernel.

    :meth:`SNS.compute` runs :func:`solvers.sns.sns_velocity`, which
    computes the same formulas in scalar loops (a Jacobi SVD and Householder
    complements instead of LAPACK); the two agree to rounding, except in states
    where one of the algorithm's decisions hinges on rounding noise (a joint on a
    zero-width side of its box moved by ~1e-17; ``docs/strategies.md``,
    ``tests/test_sns.py``).

    Args:
        problem: The step problem.
        damping: ``lambda`` of eq. (11), >= 0.
        saturation: One of :data:`SATURATION_MODES`.

    Returns:
        The step, with ``info["sns"]`` an :class:`SNSInfo`.

    Raises:
        InvalidInput: ``problem.q`` is outside its limits.
    """
    lo, hi = safe_step_bounds(problem)
    n = problem.n
    tol = VIOLATION_RTOL * np.where(np.isfinite(problem.qd_max), problem.qd_max, 1.0)
    J = problem.jacobian
    inherited = saturation == "inherited"
    first = _sns_pass(J[:3], problem.v, np.zeros(n), None, np.zeros(n, bool), lo, hi, tol, damping)
    fixed = first.saturated if inherited else np.zeros(n, bool)
    second = _sns_pass(J[3:], problem.w, first.qd, first.null_basis, fixed, lo, hi, tol, damping)
    qd = np.clip(second.qd, lo, hi)
    clipped = float(np.max(np.abs(qd - second.qd))) if n else 0.0
    on_bound = (qd == lo) | (qd == hi)
    held = (first.saturated | second.saturated) & on_bound
    scales = TaskScales(first.scale, second.scale)
    info = SNSInfo(scales, first.saturated, second.saturated, clipped)
    return Step(qd, held=held, scale=first.scale, info={"sns": info})
