"""Radial-priority QP with stall escapes: distance first, then orientation; escapes from limit traps.

Designed from the failure taxonomy of ``docs/results.md`` on design pairs only
(seeds 1-4 and uniform seeds 5-8, ``experiments/configs/radial_design/``): almost
every failure of every strategy ends with a variable at a limit. With ``theta_boundary: reflect`` three kinds remain:

* *orientation trapped on the position manifold*: the position has converged, a
  bend sits at its upper limit, and with it held the other variables cannot turn
  the tip further (every failure of every strategy on the near-limit design pairs,
  about half of them on uniform pairs);
* *position stuck at a corner*: two bounded variables (``L0`` and ``theta_2``, or
  both bends) at limits and the position error flat, a local minimum of the
  distance over the box;
* *strict 3-D position priority spends every degree of freedom on the straight
  line*: hierarchical QPs lose pairs that WLN and DRM converge on, with the
  orientation starved while the position level saturates.

**The box.** Each iteration solves two bounded least-squares problems in the
normalised velocity :math:`y = D^{-1} \\dot q`, :math:`D = \\mathrm{diag}(\\dot q_{max})`,
over the box that keeps the next configuration within the limits,
:math:`l = (q_{min} - q) / (\\Delta t\\, \\dot q_{max}) \\le y \\le u = (q_{max} - q) / (\\Delta t\\, \\dot q_{max})`
(with ``velocity_limits="hard"`` also :math:`|y_i| \\le 1`). By default the
velocity limits are met by the uniform scaling of eq. (12) afterwards, which does
not starve the orientation as hard per-joint bounds do (Sweep 4).

**Level 1, the distance.** To first order only the component of the commanded
``v`` along :math:`\\hat u = v / \\|v\\|` changes the position error
:math:`\\varepsilon_p`, so level 1 keeps that one row:

.. math:: y_1 = \\arg\\min_{l \\le y \\le u}\\ (\\hat u^T J_v D y - \\|v\\|)^2 + \\rho \\|y\\|^2 .

It is solved in closed form (:func:`one_row_box_ls`). Near the target, when
:math:`\\|v\\| <` ``near_speed`` (with the saturated twist of eq. 5,
:math:`\\|v\\| = \\varepsilon_p / \\Delta t` below ``v_lim``, so 50 mm/s is
:math:`\\varepsilon_p < 0.05` mm at 1 ms), level 1 is the whole position task
:math:`\\|J_v D y - v\\|^2` instead, as in HQP: sideways motion changes
:math:`\\varepsilon_p` by :math:`\\delta^2 / (2 \\varepsilon_p)` per step, which is
negligible far from the target and not near it. :math:`\\varepsilon_p` falls at the
commanded rate whenever a feasible motion can make it fall, and level 2 has five
degrees of freedom instead of three on the paper robot.

**Level 2, orientation and the rest of the position.** Within the level-1 optimal
set, :math:`A y = A y_1` with :math:`A` the level-1 row(s),

.. math::

    y = \\arg\\min_{l \\le y \\le u,\\ A y = A y_1}\\ \\|J_\\omega D y - \\omega\\|^2
        + \\beta \\|J_v D y - v\\|^2 + \\mu \\sum_{i \\in E} (y_i - c\\, s_i)^2
        + \\lambda \\|D y\\|^2,

``beta`` (``position_weight``, on the radial level only) weighing the sideways
position error in (mm/s)^2 against the orientation error in (rad/s)^2. The
default 1e-4 puts 1 rad/s on a par with 100 mm/s, about ``w_lim`` against
``v_lim``; 1e-5 .. 2.5e-4 gave the same rate on the design pairs, 1e-3 and above
the rate of strict position priority (97.8 %), and 0 diverges. The escape set
``E`` is empty in normal operation. The unbounded, equality-constrained optimum is
tried first (:func:`interior_eq_ls`); only when it leaves the box does the
active-set solver (:func:`ckik_qp.qp.activeset.bls_solve`, warm-started) run.
Then :math:`\\dot q = D y`, eq. (12) with ``velocity_limits="scaled"``, and the
rounding correction of :func:`solvers.hqp._keep_inside`: the loop's clamp never acts.

**Stall detection and escape** (per-trial state; the step uses only what it sees).
A step *stalls* when some bounded variable is on its bound within ``zone`` of its
range of a position limit and the step achieves less than ``ratio`` of the
commanded linear or angular velocity,
:math:`\\min(v^T J_v \\dot q / \\|v\\|^2,\\ \\omega^T J_\\omega \\dot q / \\|\\omega\\|^2) <` ``ratio``
(a part commanded 0 counts as achieved). After ``stall_after`` consecutive stalled
steps, the variables then at a limit form ``E``, each pushed toward the inside of
its range (:math:`s_i = \\pm 1`) at the normalised speed ``c = push`` with the
weight ``mu = escape_weight`` (which dominates the orientation term), with level 2
inside the velocity limits (level 1's solution scaled into them first) so that
eq. (12) does not slow the push down. A variable leaves ``E`` once it is
``escape_fraction`` of its range inside; the escape ends when ``E`` is empty or
after ``escape_steps * grow^k`` steps (``k``: escapes so far in the run). Level 1
is solved before the escape terms, so an escape never gives up distance the
unescaped step would have gained. On the design pairs the escapes lift the
near-limit rate from 99.5 to 100 % and the uniform one from 98.0 to 98.8 %.

**Feed sweep** (orientation stalls with the position converged). When a stall starts an escape while
level 1 is the whole position task (:math:`\\|v\\| <` ``near_speed``), the trap is a constrained local
minimum of the orientation error on the position manifold: a bend at its limit and the other variables
unable to turn the tip further. Pushing the held bend in does not leave its basin (the flow returns); the
converging configurations differ mainly in the feed. The escape then pushes only variable ``j =``
``sweep_variable`` (the feed :math:`L_0`, index 0), :math:`E = \\{j\\}`, toward the middle of its range on
the first sweep of a run and alternately away from and toward it on later ones, until it has moved
``sweep_fraction`` of its range (end value :math:`q_j \\pm f (q_{j,max} - q_{j,min})`, clipped into the box)
or the escape's time runs out, at least twice the time the push needs. Level 1 holds the whole position, so
the tip does not move: the sweep walks along the position manifold (:math:`J_v \\dot q = J_v \\dot q_1`), the
orientation term and the held bend free to follow. On the uniform design pairs of seeds 5-8 (4000) it
turns 2 orientation-starved failures into convergence (30 -> 28 failures) and costs nothing elsewhere.

Tried on the design pairs and not kept (no net gain): a distance budget for position escapes (level 1's
radial row set to a rise of 1 mm/s while a first-order estimate of :math:`\\varepsilon_p` above its running
minimum stays under 0.4 mm, with longer escapes going 30 % in): it fixes 4 position local minima and
breaks 4 other pairs, 27-28 failures, divergence up to 0.67 mm; the barriers of the position local
minima (``L0`` at 150 and ``theta_2`` at its limit) are 2-12 mm on a profile over ``L0``, beyond the
1 mm rule. Recentring every bounded variable on an orientation stall: blocked by the held bend.

**theta = 0.** The strategy is meant for ``theta_boundary: reflect`` (``theta = 0``
a chart boundary; the step then sees ``-theta_max`` as the lower bending limit).
That is a loop setting, which a strategy cannot choose without a change to the
core: set it in the configuration (``settings: {theta_boundary: reflect}``);
:attr:`RadialQP.theta_boundary` records it.
"""

from __future__ import annotations

import math
from typing import Any

from ckik_qp import validation as val
from ckik_qp.compiled.jit import jit
from ckik_qp.ik.compiled_step import CompiledStep, step_kernel
from ckik_qp.ik.strategy import Strategy
from ckik_qp.linalg.kernels import _cholesky, _cholesky_solve, uniform_scale_kernel
from ckik_qp.qp.activeset import (
    NON_FINITE,
    SOLVED,
    STATUS_TEXT,
    WORKSPACE_TOO_SMALL,
    bls_solve,
    default_max_iterations,
    workspace_size,
)
from ckik_qp.validation import FloatArray
from solvers.hqp import _keep_inside

VELOCITY_MODES = ("scaled", "hard")

#: Header of the per-trial state: status, stalled-step count, escape steps left, escapes made, level-1 status,
#: sweep direction (0: no sweep), sweep end value, sweeps made.
STATE_HEADER = 8
#: Step codes in ``state[0]``.
STEP_OK = 0
STEP_FALLBACK = 1  #: level 2 not solved: the step is the level-1 solution
STEP_LEVEL1_FAILED = -1
STEP_LEVEL2_FAILED = -2
#: Bound activity tolerance in the normalised velocity.
ACTIVE_TOLERANCE = 1e-9
#: Largest exponent of ``grow`` in an escape's length.
MAX_GROWTH = 20


@jit
def radial_state_size(n: int) -> int:
    """Per-trial state: the header, the escape directions and the two levels' working sets (``3 n``)."""
    return STATE_HEADER + 3 * n


@jit
def radial_workspace_size(n: int) -> int:
    """Float workspace of :func:`radial_step` for ``n`` variables."""
    k2 = 6 + n
    return 8 * n + 3 * n + k2 * n + k2 + 3 + (n + 3) + _fast_workspace_size(n) + workspace_size(n, 3, k2)


@jit
def _fast_workspace_size(n: int) -> int:
    """Workspace of the fast paths :func:`one_row_box_ls` and :func:`interior_eq_ls`."""
    return 2 * n * n + 10 * n + 12


@jit
def one_row_box_ls(
    a: FloatArray, r: float, rho: float, lb: FloatArray, ub: FloatArray, y: FloatArray, done: FloatArray
) -> bool:
    """Level 1 in closed form: ``y = argmin (a^T y - r)^2 + rho |y|^2`` over ``lb <= y <= ub`` (``lb <= 0 <= ub``).

    With ``s = a^T y - r`` the optimality conditions give ``y_i(s) = clip(-a_i s / rho, lb_i, ub_i)``, and
    ``s`` is the root of the strictly decreasing, piecewise linear
    ``g(s) = sum_i a_i y_i(s) - r - s``. For ``r >= 0`` the root is ``<= 0``; walking ``s`` down from 0,
    variable ``i`` reaches its bound at ``t_i = -rho b_i / a_i`` (``b_i = ub_i`` if ``a_i > 0``, else
    ``lb_i``), so the breakpoints are visited in decreasing order and on each piece
    ``s = (sum_sat a_i b_i - r) / (1 + sum_free a_i^2 / rho)``. Returns ``False`` (nothing computed) if
    ``rho <= 0`` or ``r < 0``: the caller then uses the general solver. ``done`` is ``n`` floats of scratch.
    """
    n = a.shape[0]
    if not (rho > 0.0) or r < 0.0:
        return False
    s2 = 0.0
    for i in range(n):
        s2 += a[i] * a[i]
        done[i] = 0.0
    csat = 0.0
    s = 0.0
    while True:
        s = (csat - r) / (1.0 + s2 / rho)
        # the next breakpoint among the free variables
        best = -math.inf
        bi = -1
        for i in range(n):
            if done[i] != 0.0 or a[i] == 0.0:
                continue
            b = ub[i] if a[i] > 0.0 else lb[i]
            if not math.isfinite(b):
                continue
            t = -rho * b / a[i]
            if t > best:
                best = t
                bi = i
        if bi < 0 or s >= best:
            break
        done[bi] = 1.0
        b = ub[bi] if a[bi] > 0.0 else lb[bi]
        csat += a[bi] * b
        s2 -= a[bi] * a[bi]
        if s2 < 0.0:
            s2 = 0.0
    for i in range(n):
        y[i] = min(max(-a[i] * s / rho, lb[i]), ub[i])
    return True


@jit
def interior_eq_ls(
    M: FloatArray,
    r: FloatArray,
    lam: float,
    d2: FloatArray,
    A: FloatArray,
    b: FloatArray,
    lb: FloatArray,
    ub: FloatArray,
    y: FloatArray,
    ws: FloatArray,
) -> bool:
    """Level 2 without bounds, accepted if it lies inside the box: then it is the bounded optimum too.

    ``min |M y - r|^2 + lam sum_i d2_i y_i^2`` s.t. ``A y = b`` (``A``: 1 to 3 rows) by the range-space
    method: ``H = M^T M + lam D2`` (Cholesky), ``y0 = H^-1 M^T r``, ``Y = H^-1 A^T``,
    ``(A Y) nu = A y0 - b`` and ``y = y0 - Y nu``. Returns ``False`` when ``H`` or ``A Y`` is not
    numerically positive definite, or the solution leaves ``[lb, ub]`` (``y`` then undefined).
    """
    k, n = M.shape
    m = A.shape[0]
    o = 0
    H = ws[o : o + n * n]
    o += n * n
    L = ws[o : o + n * n]
    o += n * n
    g = ws[o : o + n]
    o += n
    tmp = ws[o : o + n]
    o += n
    y0 = ws[o : o + n]
    o += n
    Y = ws[o : o + 3 * n]
    o += 3 * n
    col = ws[o : o + n]
    o += n
    S = ws[o : o + 9]
    o += 9
    rhs = ws[o : o + 3]
    o += 3
    for i in range(n):
        for j in range(i, n):
            h = 0.0
            for a in range(k):
                h += M[a, i] * M[a, j]
            H[n * i + j] = h
            H[n * j + i] = h
        H[n * i + i] += lam * d2[i]
        gi = 0.0
        for a in range(k):
            gi += M[a, i] * r[a]
        g[i] = gi
    if not _cholesky(H, n, 0.0, L):
        return False
    _cholesky_solve(L, n, g, tmp, y0)
    for c in range(m):
        for i in range(n):
            col[i] = A[c, i]
        _cholesky_solve(L, n, col, tmp, Y[c * n : c * n + n])
    for c in range(m):
        for e in range(m):
            t = 0.0
            for i in range(n):
                t += A[c, i] * Y[e * n + i]
            S[m * c + e] = t
        t = -b[c]
        for i in range(n):
            t += A[c, i] * y0[i]
        rhs[c] = t
    if not _cholesky(S, m, 0.0, L):
        return False
    _cholesky_solve(L, m, rhs, tmp, col)
    for i in range(n):
        t = y0[i]
        for c in range(m):
            t -= Y[c * n + i] * col[c]
        if not (math.isfinite(t) and lb[i] <= t <= ub[i]):
            return False
        y[i] = t
    return True


@jit
def _achieved(J: Any, r0: int, c: FloatArray, qd: FloatArray) -> float:
    """``c^T (J[r0:r0+3] qd) / |c|^2``: the fraction of the commanded ``c`` the step achieves (1 if ``c = 0``)."""
    c2 = 0.0
    dot = 0.0
    for a in range(3):
        s = 0.0
        for i in range(qd.shape[0]):
            s += J[r0 + a, i] * qd[i]
        dot += c[a] * s
        c2 += c[a] * c[a]
    if c2 == 0.0:
        return 1.0
    return dot / c2


@jit
def radial_velocity(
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
    out: FloatArray,
    held: Any,
) -> float:
    """One RPQ step (module docstring); returns the scale of eq. (12) applied (1 with hard velocity limits).

    ``params = (damping, rho, beta, hard, stall_after, escape_steps, push, weight, ratio, zone, grow, near_speed,
    escape_fraction, sweep_variable, sweep_fraction)`` (:meth:`RadialQP.compiled_step`).
    ``state`` is the ABI state of :func:`radial_state_size` entries; on a failed level the step is NaN and
    ``state[0]`` negative.
    """
    n = q.shape[0]
    lam = params[0]
    rho = params[1]
    beta = params[2]
    hard = params[3] != 0.0
    stall_after = params[4]
    escape_steps = params[5]
    push = params[6]
    weight = params[7]
    ratio = params[8]
    zone = params[9]
    grow = params[10]
    near_speed = params[11]
    escape_fraction = params[12]
    sweep = int(params[13])
    sweep_fraction = params[14]
    if ws.shape[0] < radial_workspace_size(n):
        state[0] = STEP_LEVEL1_FAILED
        state[4] = WORKSPACE_TOO_SMALL
        for i in range(n):
            out[i] = math.nan
            held[i] = False
        return 1.0
    esc = state[STATE_HEADER : STATE_HEADER + n]
    st1 = state[STATE_HEADER + n : STATE_HEADER + 2 * n]
    st2 = state[STATE_HEADER + 2 * n : STATE_HEADER + 3 * n]
    o = 0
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
    lb2 = ws[o : o + n]
    o += n
    ub2 = ws[o : o + n]
    o += n
    M1 = ws[o : o + 3 * n]
    o += 3 * n
    escaping = state[2] > 0.0
    if escaping:  # a variable past the middle of its range is recentred: stop pushing it
        left = 0
        for i in range(n):
            if i == sweep and state[5] != 0.0:  # the sweep ends at its end value
                if (q[i] - state[6]) * state[5] >= 0.0:
                    esc[i] = 0.0
                    state[5] = 0.0
                else:
                    left += 1
            elif esc[i] != 0.0:
                span = upper[i] - lower[i]
                gone = (q[i] - lower[i]) if esc[i] > 0.0 else (upper[i] - q[i])
                if gone >= escape_fraction * span:
                    esc[i] = 0.0
                else:
                    left += 1
        if left == 0:
            state[2] = 0.0
            state[5] = 0.0
            escaping = False
    # ----------------------------------------------------------------- the box and the level-1 row(s)
    for i in range(n):
        lo = (lower[i] - q[i]) / dt
        hi = (upper[i] - q[i]) / dt
        if hard:
            lo = max(-qd_max[i], lo)
            hi = min(qd_max[i], hi)
        lb[i] = lo / qd_max[i]
        ub[i] = hi / qd_max[i]
        ones[i] = 1.0
        d2[i] = qd_max[i] * qd_max[i]
    nv = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    k1 = 1 if nv >= near_speed and nv > 0.0 else 3
    r1 = ws[o : o + 3]
    o += 3
    if k1 == 1:
        for i in range(n):
            s = 0.0
            for a in range(3):
                s += v[a] * J[a, i]
            M1[i] = s / nv * qd_max[i]
        r1[0] = nv
    else:
        for a in range(3):
            for i in range(n):
                M1[a * n + i] = J[a, i] * qd_max[i]
            r1[a] = v[a]
    A1 = M1[0 : k1 * n].reshape(k1, n)
    mult = ws[o : o + n + 3]
    o += n + 3
    # level 2 rows: orientation (3), the whole position task (3, when k1 = 1), escapes (n at most)
    k2 = 3
    if k1 == 1 and beta > 0.0:
        k2 += 3
    if escaping:
        for i in range(n):
            if esc[i] != 0.0:
                k2 += 1
    M2 = ws[o : o + k2 * n].reshape(k2, n)
    o += (6 + n) * n
    r2 = ws[o : o + k2]
    o += 6 + n
    b1 = ws[o : o + 3]
    o += 3
    fast = ws[o : o + _fast_workspace_size(n)]
    o += _fast_workspace_size(n)
    rest = ws[o:]
    # ----------------------------------------------------------------- level 1
    s1 = SOLVED
    if not (k1 == 1 and one_row_box_ls(M1[0:n], r1[0], rho, lb, ub, y1, fast)):
        for i in range(n):
            y1[i] = 0.0
        empty = M1[0:0].reshape(0, n)
        cap1 = default_max_iterations(n, 0)
        s1, _ = bls_solve(A1, r1[0:k1], rho, ones, empty, r1[0:0], lb, ub, y1, st1, mult, cap1, rest)
    if s1 != SOLVED:
        st1[:] = 0.0
        st2[:] = 0.0
        state[0] = STEP_LEVEL1_FAILED
        state[4] = s1
        for i in range(n):
            out[i] = math.nan
            held[i] = False
        return 1.0
    top = 0.0
    for i in range(n):
        y1[i] = min(max(y1[i], lb[i]), ub[i])
        top = max(top, abs(y1[i]))
        lb2[i] = lb[i]
        ub2[i] = ub[i]
    if escaping:  # level 2 within the velocity limits, so that eq. (12) does not slow the escape down
        if top > 1.0:
            for i in range(n):
                y1[i] = min(max(y1[i] / top, lb[i]), ub[i])
        for i in range(n):
            lb2[i] = max(lb[i], -1.0)
            ub2[i] = min(ub[i], 1.0)
    for i in range(n):
        y2[i] = y1[i]
    # ----------------------------------------------------------------- level 2
    for a in range(3):
        for i in range(n):
            M2[a, i] = J[3 + a, i] * qd_max[i]
        r2[a] = w[a]
    row = 3
    if k1 == 1 and beta > 0.0:
        sb = math.sqrt(beta)
        for a in range(3):
            for i in range(n):
                M2[row + a, i] = sb * J[a, i] * qd_max[i]
            r2[row + a] = sb * v[a]
        row += 3
    if escaping:
        sw = math.sqrt(weight)
        for j in range(n):
            if esc[j] != 0.0:
                for i in range(n):
                    M2[row, i] = 0.0
                M2[row, j] = sw
                r2[row] = sw * push * esc[j]
                row += 1
        state[2] -= 1.0
    for a in range(k1):
        s = 0.0
        for i in range(n):
            s += A1[a, i] * y1[i]
        b1[a] = s
    if interior_eq_ls(M2, r2, lam, d2, A1, b1[0:k1], lb2, ub2, y2, fast):
        s2 = SOLVED
        st2[:] = 0.0
    else:
        for i in range(n):
            y2[i] = y1[i]
        s2, _ = bls_solve(M2, r2, lam, d2, A1, b1[0:k1], lb2, ub2, y2, st2, mult, default_max_iterations(n, k1), rest)
    code = STEP_OK
    y = y2
    if s2 == SOLVED:
        for i in range(n):
            if not math.isfinite(y2[i]):
                s2 = NON_FINITE
    if s2 == SOLVED:
        for i in range(n):
            y2[i] = min(max(y2[i], lb2[i]), ub2[i])
    elif s2 == WORKSPACE_TOO_SMALL:
        state[0] = STEP_LEVEL2_FAILED
        state[4] = s2
        for i in range(n):
            out[i] = math.nan
            held[i] = False
        return 1.0
    else:  # iteration limit or non-finite: the level-1 solution
        code = STEP_FALLBACK
        y = y1
        st2[:] = 0.0
    # ----------------------------------------------------------------- velocity, eq. (12), rounding
    for i in range(n):
        out[i] = y[i] * qd_max[i]
    scale = 1.0
    if not hard:
        scale = uniform_scale_kernel(out, qd_max)
        for i in range(n):
            out[i] *= scale
    _keep_inside(q, out, dt, lower, upper)
    # ----------------------------------------------------------------- held variables and the stall test
    any_held = False
    for i in range(n):
        span = upper[i] - lower[i]
        held[i] = False
        esc_dir = 0.0
        if math.isfinite(span):
            if y[i] <= lb[i] + ACTIVE_TOLERANCE and q[i] - lower[i] <= zone * span:
                held[i] = True
                esc_dir = 1.0
            elif y[i] >= ub[i] - ACTIVE_TOLERANCE and upper[i] - q[i] <= zone * span:
                held[i] = True
                esc_dir = -1.0
        if held[i]:
            any_held = True
        if not escaping:
            esc[i] = esc_dir  # the candidates of the next escape
    if state[2] <= 0.0:
        state[2] = 0.0
        if escaping:
            state[1] = 0.0
        elif any_held and min(_achieved(J, 0, v, out), _achieved(J, 3, w, out)) < ratio:
            state[1] += 1.0
            if state[1] >= stall_after:
                state[1] = 0.0
                growth = min(state[3], float(MAX_GROWTH))
                state[2] = max(1.0, math.floor(escape_steps * grow**growth))
                state[3] += 1.0
                if k1 == 3 and 0 <= sweep < n and sweep_fraction > 0.0:
                    span = upper[sweep] - lower[sweep]
                    if math.isfinite(span) and span > 0.0:
                        # toward the middle of the range first, then alternately away from and toward it
                        d = 1.0 if q[sweep] < 0.5 * (lower[sweep] + upper[sweep]) else -1.0
                        if state[7] % 2.0 == 1.0:
                            d = -d
                        end = min(max(q[sweep] + d * sweep_fraction * span, lower[sweep]), upper[sweep])
                        if (end - q[sweep]) * d > 0.0:  # the sweep alone: no held variable pushed
                            for i in range(n):
                                esc[i] = 0.0
                            esc[sweep] = d
                            state[5] = d
                            state[6] = end
                            state[7] += 1.0
                            need = 2.0 * abs(end - q[sweep]) / (push * qd_max[sweep] * dt)
                            state[2] = max(state[2], math.ceil(need))
        else:
            state[1] = 0.0
    state[0] = code
    state[4] = 0.0 if code == STEP_OK else s2
    return scale


def step_status(state: FloatArray) -> str:
    """Status text of a trial's last step from its state: ``"ok"``, ``"level2_fallback"`` or the failed level."""
    code = int(state[0])
    if code == STEP_OK:
        return "ok"
    if code == STEP_FALLBACK:
        return "level2_fallback"
    level = 1 if code == STEP_LEVEL1_FAILED else 2
    return f"radial: level {level}: {STATUS_TEXT[int(state[4])]}"


def _state_entries(n: int) -> int:
    return int(radial_state_size(n))


def _workspace_entries(n: int) -> int:
    return int(radial_workspace_size(n))


@step_kernel(state_size=_state_entries, workspace_size=_workspace_entries, status_text=step_status)
def radial_step(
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
    """The compiled step (ABI of :mod:`ckik_qp.ik.compiled_step`); ``params`` as :func:`radial_velocity`."""
    return radial_velocity(q, J, v, w, lower, upper, qd_max, dt, params, state, ws, qd, held)


class RadialQP(Strategy):
    """Distance over orientation, eq. (12) scaling, escapes from stalls at limits (module docstring).

    Args:
        damping: ``lambda >= 0``, level-2 weight on ``||qd||^2`` (eq. 11's damping).
        regularization: ``rho >= 0``, level-1 weight on ``||qd / qd_max||^2`` (1 .. 100 gave the same
            rates on the design pairs; 0 uses the active-set solver for level 1).
        position_weight: ``beta >= 0``, level-2 weight of the position task, (mm/s)^2, against the
            orientation, (rad/s)^2, while level 1 is the radial row.
        velocity_limits: ``"scaled"`` (default; eq. 12 after the QPs) or ``"hard"`` (bounds of both QPs).
        stall_after: Consecutive stalled steps that start an escape (integer >= 1).
        escape_steps: Length of the first escape in steps (integer >= 1).
        push: Normalised inward speed ``c`` of an escaping variable, in ``(0, 1]``.
        escape_weight: ``mu > 0``, the level-2 weight of the escape terms.
        ratio: A step stalls when it achieves less than this fraction of ``v`` or ``w``, in ``(0, 1]``.
        zone: A variable counts as at a limit within this fraction of its range, in ``(0, 1]``.
        grow: Each further escape of a run may last ``grow`` times longer, ``>= 1``.
        near_speed: Below this commanded linear speed (mm/s) level 1 is the whole position task, ``>= 0``.
        escape_fraction: An escaping variable is released this fraction of its range inside, in ``(0, 0.5]``.
        sweep_variable: The variable swept along the position manifold on an orientation stall with the
            position converged (integer >= -1; 0, the feed ``L0``, by default; -1: no sweep).
        sweep_fraction: How far one sweep moves it, as a fraction of its range, in ``[0, 1]`` (0: no sweep).
    """

    name = "radial"
    summary = "radial-priority QP: distance, then orientation; escapes from stalls at limits (reflect)"
    #: The loop setting the strategy is designed for (the configuration must set it).
    theta_boundary = "reflect"

    def __init__(
        self,
        *,
        damping: float = 1e-6,
        regularization: float = 1e-2,
        position_weight: float = 1e-4,
        velocity_limits: str = "scaled",
        stall_after: int = 100,
        escape_steps: int = 200,
        push: float = 0.5,
        escape_weight: float = 1e4,
        ratio: float = 0.1,
        zone: float = 1e-3,
        grow: float = 2.0,
        near_speed: float = 50.0,
        escape_fraction: float = 0.05,
        sweep_variable: int = 0,
        sweep_fraction: float = 0.2,
    ) -> None:
        super().__init__(damping=damping)
        self.regularization = val.real("regularization", regularization, minimum=0.0)
        self.position_weight = val.real("position_weight", position_weight, minimum=0.0)
        self.velocity_limits = val.choice("velocity_limits", velocity_limits, VELOCITY_MODES)
        self.stall_after = val.integer("stall_after", stall_after, minimum=1)
        self.escape_steps = val.integer("escape_steps", escape_steps, minimum=1)
        self.push = val.real("push", push, minimum=0.0, strict=True, maximum=1.0)
        self.escape_weight = val.real("escape_weight", escape_weight, minimum=0.0, strict=True)
        self.ratio = val.real("ratio", ratio, minimum=0.0, strict=True, maximum=1.0)
        self.zone = val.real("zone", zone, minimum=0.0, strict=True, maximum=1.0)
        self.grow = val.real("grow", grow, minimum=1.0)
        self.near_speed = val.real("near_speed", near_speed, minimum=0.0)
        self.escape_fraction = val.real("escape_fraction", escape_fraction, minimum=0.0, strict=True, maximum=0.5)
        self.sweep_variable = val.integer("sweep_variable", sweep_variable, minimum=-1)
        self.sweep_fraction = val.real("sweep_fraction", sweep_fraction, minimum=0.0, maximum=1.0)

    def compiled_step(self) -> CompiledStep:
        """``(damping, rho, beta, hard, stall_after, escape_steps, push, weight, ratio, zone, grow, near_speed,
        escape_fraction, sweep_variable, sweep_fraction)``, flags as 0/1."""
        return CompiledStep(
            radial_step,
            (
                self.damping,
                self.regularization,
                self.position_weight,
                float(self.velocity_limits == "hard"),
                float(self.stall_after),
                float(self.escape_steps),
                self.push,
                self.escape_weight,
                self.ratio,
                self.zone,
                self.grow,
                self.near_speed,
                self.escape_fraction,
                float(self.sweep_variable),
                self.sweep_fraction,
            ),
        )
