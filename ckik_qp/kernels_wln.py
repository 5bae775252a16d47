"""Compiled WLN step: weighted least-norm joint-limit avoidance (Chan and Dubey 1995).

The scalar-loop twin of ``solvers.wln.reference_step`` (the readable numpy
reference; see that module and ``docs/strategies.md``). Same formulas in the same
order for Chan and Dubey's criterion and weights (including the cases at or a
hair from a limit), the same holding loop for variables at a limit, eq. (11) on
the column-scaled Jacobian and eq. (12). The only difference is the solve of eq.
(11): here :func:`ckik_qp.kernels.damped_solve_masked` (Cholesky of
``J D^2 J^T + lambda I``, or the ``eigh`` pseudo-inverse when it is singular),
there numpy's LU solve (SVD pseudo-inverse when ``damping = 0``), so the two
agree to rounding; with every weight 1 this kernel is CRMRC's kernel bit for bit.

The previous step's ``|dH/dq|`` is per-run state, kept in a float vector of
:func:`wln_state_size` entries: ``state[0]`` is 1 once a step has been taken
(0 at the start of a run: no history), ``state[1:]`` the magnitudes.
"""

from __future__ import annotations

import math
from typing import Any

from .kernels import damped_solve_flat, jit, uniform_scale_kernel
from .validation import FloatArray


@jit
def wln_state_size(n: int) -> int:
    """State entries of a WLN run for ``n`` variables (a flag and ``|dH/dq|``)."""
    return n + 1


@jit
def limit_gradient(q: FloatArray, lower: FloatArray, upper: FloatArray, grad: FloatArray) -> float:
    """Chan and Dubey's ``H(q)`` (returned) and ``dH/dq`` (into ``grad``).

    .. math::

        H = \\sum_i \\frac{(q_{i,max} - q_{i,min})^2}{4 (q_{i,max} - q_i)(q_i - q_{i,min})},\\quad
        \\frac{\\partial H}{\\partial q_i} =
            \\frac{(q_{i,max} - q_{i,min})^2 (2 q_i - q_{i,max} - q_{i,min})}
                 {4 (q_{i,max} - q_i)^2 (q_i - q_{i,min})^2}

    over the variables with two finite limits (0 for the others); ``+inf`` at or
    above an upper limit, ``-inf`` at or below a lower one, ``+-inf`` where the
    product of the distances underflows (``joint_limit_cost`` of ``solvers.wln``).
    """
    value = 0.0
    for i in range(q.shape[0]):
        grad[i] = 0.0
        lo = lower[i]
        hi = upper[i]
        if not (math.isfinite(lo) and math.isfinite(hi)):
            continue
        qi = q[i]
        d_hi = hi - qi
        d_lo = qi - lo
        if d_hi <= 0.0:
            grad[i] = math.inf
            value = math.inf
            continue
        if d_lo <= 0.0:
            grad[i] = -math.inf
            value = math.inf
            continue
        span2 = (hi - lo) * (hi - lo)
        side = 2.0 * qi - hi - lo
        prod = d_hi * d_lo
        if prod == 0.0 or prod * prod == 0.0:  # underflow: H, dH/dq beyond the floats
            value = value + span2 / (4.0 * prod) if prod > 0.0 else math.inf
            grad[i] = math.copysign(math.inf, side)
            continue
        value += span2 / (4.0 * prod)
        grad[i] = span2 * side / (4.0 * prod * prod)
    return value


@jit
def wln_velocity(
    q: FloatArray,
    J: FloatArray,
    v: FloatArray,
    w: FloatArray,
    lower: FloatArray,
    upper: FloatArray,
    qd_max: FloatArray,
    damping: float,
    scaling: bool,
    state: FloatArray,
    out: FloatArray,
    held: Any,
    report: FloatArray,
    ws: FloatArray,
) -> float:
    """WLN's joint velocity; updates the per-run ``state``; returns the scale of eq. (12).

    .. math:: \\dot q = D (J D)^{\\dagger} [v; \\omega], \\qquad D = W^{-1/2}

    with ``w_i = 1 + |dH/dq_i|`` if ``|dH/dq_i|`` did not decrease since the
    previous step (or there is none) and 1 otherwise; a variable at a limit gets
    ``D_i = 1`` and is held (``D_i = 0``) once the solution would push it out,
    repeating the solve until no further variable has to be held.

    Args:
        q, J, v, w, lower, upper, qd_max: The step problem (mm, rad, s).
        damping: ``lambda`` of eq. (11).
        scaling: Apply eq. (12).
        state: ``(n + 1,)`` per-run state (:func:`wln_state_size`), zero at the
            start of a run.
        out: ``(n,)`` receives the joint velocity.
        held: ``(n,)`` boolean, receives the variables held at a limit.
        report: ``(1 + 2 n,)`` receives ``[H(q), weights used (inf: held),
            increasing (1.0/0.0: bounded, not at a limit, weighted branch)]``.
        ws: Workspace (:func:`ckik_qp.kernels.workspace`).
    """
    n = q.shape[0]
    grad = ws[0:n]
    D = ws[n : 2 * n]
    ones = ws[2 * n : 3 * n]
    y = ws[3 * n : 4 * n]
    side = ws[4 * n : 5 * n]  # sign of dH/dq where at a limit, 0 elsewhere
    JD = ws[5 * n : 11 * n]  # J D, flat row-major (6, n)
    twist = ws[11 * n : 11 * n + 6]
    rest = ws[11 * n + 6 :]
    value = limit_gradient(q, lower, upper, grad)
    have_prev = state[0] != 0.0
    for i in range(n):
        g = grad[i]
        mag = abs(g)
        bounded = math.isfinite(lower[i]) and math.isfinite(upper[i])
        at_limit = bounded and not math.isfinite(g)
        if have_prev:
            prev = state[1 + i]
            # Coming off a limit (previous |dH/dq| infinite) is a decrease.
            increasing = math.isinf(mag) if math.isinf(prev) else mag >= prev
        else:
            increasing = True
        increasing = increasing and bounded
        wi = 1.0 + mag if increasing else 1.0
        side[i] = 0.0
        if at_limit:
            wi = math.inf
            side[i] = 1.0 if g > 0.0 else -1.0
        D[i] = 1.0 if at_limit else 1.0 / math.sqrt(wi)
        report[1 + i] = wi
        report[1 + n + i] = 1.0 if increasing and not at_limit else 0.0
        held[i] = False
        ones[i] = 1.0
    for i in range(3):
        twist[i] = v[i]
        twist[3 + i] = w[i]
    while True:
        for r in range(6):
            for c in range(n):
                JD[n * r + c] = J[r, c] * D[c]
        damped_solve_flat(JD, n, ones, twist, damping, y, 0.0, rest)
        for i in range(n):
            out[i] = D[i] * y[i]
        outward = False
        for i in range(n):
            if side[i] != 0.0 and not held[i] and side[i] * out[i] > 0.0:
                held[i] = True
                D[i] = 0.0
                outward = True
        if not outward:
            break
    for i in range(n):
        if held[i]:
            out[i] = 0.0
    s = uniform_scale_kernel(out, qd_max) if scaling else 1.0
    state[0] = 1.0
    for i in range(n):
        state[1 + i] = abs(grad[i])
        out[i] *= s
        if side[i] != 0.0:
            report[1 + i] = math.inf if held[i] else 1.0
    report[0] = value
    return s
