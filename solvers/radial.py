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

**Drift guard.** The radial row sees only the first-order change of the distance. Moving the tip by
:math:`d` across :math:`\\hat u` raises :math:`\\varepsilon_p` by :math:`|d|^2 / (2 \\varepsilon_p)`, which
near the target (a fraction of a millimetre, where the saturated twist still commands ``v_lim`` and hides
:math:`\\varepsilon_p`) can exceed the commanded fall: on three-segment design pairs level 2 moved the tip
sideways at hundreds of mm/s with ``L0`` and ``theta_1`` at limits, and the distance rose 1-2 mm. The same
sideways step turns :math:`\\hat u` by :math:`|d| / \\varepsilon_p`, so the rise is :math:`|d|\\,|\\Delta\\hat u| / 2`,
from the previous step's :math:`d` and :math:`\\hat u` (per-trial state). While that exceeds
``drift_ratio`` times :math:`\\|v\\| \\Delta t`, level 1 is the whole position task (:func:`_drifting`); the
escapes' choice between a feed sweep and a push still follows ``near_speed`` alone. ``drift_ratio = 0.1``
was set equal to ``ratio`` and not tuned; on the design sets (uniform seeds 5-6, near-limit seed 2, straight
seed 3, three-segment seeds 4-6) it removed every rise above 1 mm (3 of 2200 three-segment runs) and lost no
pair.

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

**Stall detection and escape** (per-trial state, its slots listed in :func:`radial_state_size`; the step
uses only what it sees).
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
a chart boundary; the step then sees ``-theta_max`` as the lower bending limit), and
says so in :attr:`RadialQP.loop_defaults`: the loop runs it so wherever the caller
leaves ``theta_boundary`` unset (``settings=None``, or a configuration whose
``settings:`` lacks the key). A ``theta_boundary: limit`` the caller sets is kept.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, ClassVar

from ckik_qp import validation as val
from ckik_qp.compiled.jit import jit_noalloc
from ckik_qp.ik.compiled_step import STATUS, CompiledStep, step_kernel
from ckik_qp.ik.strategy import Strategy
from ckik_qp.linalg.kernels import cholesky_factor, cholesky_solve, uniform_scale_kernel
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

#: Entries of the per-trial state's header; the three blocks of ``n`` entries follow it (:func:`radial_state_size`).
STATE_HEADER = 12
# Slots of the header, ``state[_S_...]`` (counts are whole numbers stored as floats):
#: The step code of the last step (``STEP_OK``, ``STEP_FALLBACK``, ``STEP_LEVEL1_FAILED``, ``STEP_LEVEL2_FAILED``).
_S_STEP_CODE = STATUS
#: Consecutive stalled steps so far (count); an escape starts when it reaches ``stall_after``.
_S_STALL_COUNT = 1
#: Steps left in the escape under way (count; 0: no escape).
_S_ESCAPE_LEFT = 2
#: Escapes started in the run (count): the exponent ``k`` of ``grow`` in the next escape's length.
_S_ESCAPES = 3
#: The :mod:`ckik_qp.qp.activeset` status of the level that failed or fell back (0 when the step is ``STEP_OK``).
_S_SOLVER_STATUS = 4
#: Direction of the feed sweep under way, ``+1`` or ``-1`` (0: no sweep).
_S_SWEEP_DIR = 5
#: Value of the swept variable at which the sweep ends, in its own units (mm for the feed ``L0``).
_S_SWEEP_END = 6
#: Feed sweeps started in the run (count): odd before a sweep away from the middle of the range.
_S_SWEEPS = 7
#: First of three slots: the previous step's direction to the target, ``u = v / |v|`` (:func:`_remember_motion`).
_S_LAST_U = 8
#: The squared length of the previous step's predicted tip displacement across ``u``, mm^2 (0: none).
_S_LAST_ACROSS2 = 11
# Blocks of ``n`` entries after the header, block ``b`` at ``state[STATE_HEADER + b n : STATE_HEADER + (b + 1) n]``:
#: The escape directions ``s_i`` in {-1, 0, +1} (nonzero: variable ``i`` is in ``E``, or a candidate between escapes).
_B_ESCAPE = 0
#: Level 1's warm-start working set (:func:`ckik_qp.qp.activeset.bls_solve`).
_B_WORKING_SET_1 = 1
#: Level 2's warm-start working set.
_B_WORKING_SET_2 = 2
#: Number of blocks of ``n`` entries.
_STATE_BLOCKS = 3
# Entries of the step's ``params`` (:meth:`RadialQP.compiled_step`, in this order; flags as 0/1):
_P_DAMPING = 0  #: ``lambda``, level 2's weight on ``||qd||^2``
_P_RHO = 1  #: ``rho``, level 1's weight on ``||y||^2``
_P_BETA = 2  #: ``beta``, level 2's weight of the position task, (rad/s)^2 per (mm/s)^2
_P_HARD = 3  #: 1: velocity limits as bounds; 0: eq. (12) scaling
_P_STALL_AFTER = 4  #: stalled steps that start an escape
_P_ESCAPE_STEPS = 5  #: length of the first escape, steps
_P_PUSH = 6  #: ``c``, normalised inward speed of an escaping variable
_P_WEIGHT = 7  #: ``mu``, level 2's weight of the escape terms
_P_RATIO = 8  #: achieved fraction of ``v`` or ``w`` below which a step stalls
_P_ZONE = 9  #: fraction of the range within which a variable is at a limit
_P_GROW = 10  #: growth factor of successive escapes' lengths
_P_NEAR_SPEED = 11  #: linear speed below which level 1 is the whole position task, mm/s
_P_ESCAPE_FRACTION = 12  #: fraction of the range inside at which an escaping variable is released
_P_SWEEP_VARIABLE = 13  #: index of the swept variable (-1: no sweep)
_P_SWEEP_FRACTION = 14  #: fraction of its range one sweep moves it
_P_DRIFT_RATIO = 15  #: predicted second-order rise over commanded first-order fall above which level 1 is whole
#: Step codes in ``state[_S_STEP_CODE]``.
STEP_OK = 0
STEP_FALLBACK = 1  #: level 2 not solved: the step is the level-1 solution
STEP_LEVEL1_FAILED = -1
STEP_LEVEL2_FAILED = -2
#: Bound activity tolerance in the normalised velocity.
ACTIVE_TOLERANCE = 1e-9
#: Largest exponent of ``grow`` in an escape's length.
MAX_GROWTH = 20


@jit_noalloc
def radial_state_size(n: int) -> int:
    """Entries of the per-trial state for ``n`` variables: ``STATE_HEADER + 3 n`` floats, zero before a trial.

    The header (counts are whole numbers stored as floats):

    * ``state[0]``, ``_S_STEP_CODE``: the last step's code, ``STEP_*`` (negative: the step is NaN); the
      ABI's status entry.
    * ``state[1]``, ``_S_STALL_COUNT``: consecutive stalled steps (count).
    * ``state[2]``, ``_S_ESCAPE_LEFT``: steps left in the escape under way (count; 0: none).
    * ``state[3]``, ``_S_ESCAPES``: escapes started in the run (count; the exponent ``k`` of ``grow``).
    * ``state[4]``, ``_S_SOLVER_STATUS``: the :mod:`ckik_qp.qp.activeset` status of the level that failed
      or fell back (0 after ``STEP_OK``).
    * ``state[5]``, ``_S_SWEEP_DIR``: direction of the feed sweep under way, +1 or -1 (0: none).
    * ``state[6]``, ``_S_SWEEP_END``: value of the swept variable at which the sweep ends, in its units
      (mm for the feed ``L0``).
    * ``state[7]``, ``_S_SWEEPS``: feed sweeps started in the run (count).
    * ``state[8:11]``, ``_S_LAST_U``: the previous step's ``u = v / |v|``, dimensionless.
    * ``state[11]``, ``_S_LAST_ACROSS2``: the squared length of the previous step's tip displacement
      across ``u``, ``|(I - u u^T) J_v qd dt|^2``, mm^2 (first order; 0 before the first step or after
      ``v = 0``). The header stays small so that the state of the paper robot (30 entries) fits the lanes
      engine's rows.

    Then three blocks of ``n``, block ``b`` at ``state[STATE_HEADER + b n : STATE_HEADER + (b + 1) n]``:

    * ``_B_ESCAPE`` (0): the escape directions ``s_i`` in {-1, 0, +1}, dimensionless (nonzero: ``i`` in
      ``E`` during an escape, a candidate between escapes).
    * ``_B_WORKING_SET_1`` (1): level 1's working set (warm start of :func:`ckik_qp.qp.activeset.bls_solve`).
    * ``_B_WORKING_SET_2`` (2): level 2's working set.
    """
    return STATE_HEADER + _STATE_BLOCKS * n


@jit_noalloc
def radial_workspace_size(n: int) -> int:
    """Float workspace of :func:`radial_step` for ``n`` variables."""
    k2 = 6 + n
    return 8 * n + 3 * n + k2 * n + k2 + 3 + (n + 3) + _fast_workspace_size(n) + workspace_size(n, 3, k2)


@jit_noalloc
def _fast_workspace_size(n: int) -> int:
    """Workspace of the fast paths :func:`one_row_box_ls` and :func:`interior_eq_ls`."""
    return 2 * n * n + 10 * n + 12


@jit_noalloc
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


@jit_noalloc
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
    if not cholesky_factor(H, n, 0.0, L):
        return False
    cholesky_solve(L, n, g, tmp, y0)
    for c in range(m):
        for i in range(n):
            col[i] = A[c, i]
        cholesky_solve(L, n, col, tmp, Y[c * n : c * n + n])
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
    if not cholesky_factor(S, m, 0.0, L):
        return False
    cholesky_solve(L, m, rhs, tmp, col)
    for i in range(n):
        t = y0[i]
        for c in range(m):
            t -= Y[c * n + i] * col[c]
        if not (math.isfinite(t) and lb[i] <= t <= ub[i]):
            return False
        y[i] = t
    return True


@jit_noalloc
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


@jit_noalloc
def _failed_step(state: FloatArray, code: int, detail: int, out: FloatArray, held: Any) -> None:
    """A failed step: ``out`` all NaN, no variable held, ``state`` holding ``code`` and the solver ``detail``."""
    state[_S_STEP_CODE] = code
    state[_S_SOLVER_STATUS] = detail
    for i in range(out.shape[0]):
        out[i] = math.nan
        held[i] = False


@jit_noalloc
def _escape_progress(
    q: FloatArray,
    lower: FloatArray,
    upper: FloatArray,
    escape_fraction: float,
    sweep: int,
    state: FloatArray,
    esc: FloatArray,
) -> bool:
    """Release the escaping variables that are far enough inside; returns whether an escape goes on.

    An escape is under way while ``state[_S_ESCAPE_LEFT] > 0``. A pushed variable ``i`` (``s_i = esc[i] != 0``)
    leaves ``E`` once it is ``escape_fraction`` of its range inside the limit it left,
    ``q_i - q_{i,min} >= f (q_{i,max} - q_{i,min})`` for ``s_i = +1`` (``q_{i,max} - q_i >= ...`` for ``-1``);
    the swept variable (``i == sweep`` with a sweep under way) once it reaches the end value,
    ``(q_i - q_end) d >= 0`` with ``d = state[_S_SWEEP_DIR]``, which also ends the sweep. With ``E`` empty the
    escape ends (no steps left, no sweep).

    Args:
        q: Configuration (the variables' units: mm, rad).
        lower: Lower position limits, as ``q``.
        upper: Upper position limits, as ``q``.
        escape_fraction: ``f``, fraction of the range.
        sweep: Index ``j`` of the swept variable (``sweep_variable``).
        state: The per-trial state (:func:`radial_state_size`), updated.
        esc: The escape directions ``s`` (the ``_B_ESCAPE`` block of ``state``), updated.
    """
    if not (state[_S_ESCAPE_LEFT] > 0.0):
        return False
    left = 0
    for i in range(q.shape[0]):
        if i == sweep and state[_S_SWEEP_DIR] != 0.0:  # the sweep ends at its end value
            if (q[i] - state[_S_SWEEP_END]) * state[_S_SWEEP_DIR] >= 0.0:
                esc[i] = 0.0
                state[_S_SWEEP_DIR] = 0.0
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
        state[_S_ESCAPE_LEFT] = 0.0
        state[_S_SWEEP_DIR] = 0.0
        return False
    return True


@jit_noalloc
def _step_box(
    q: FloatArray,
    lower: FloatArray,
    upper: FloatArray,
    qd_max: FloatArray,
    dt: float,
    hard: bool,
    lb: FloatArray,
    ub: FloatArray,
    ones: FloatArray,
    d2: FloatArray,
) -> None:
    """The box of the normalised velocity ``y = D^-1 qd`` (``D = diag(qd_max)``) and both levels' weights.

    ``lb_i = (q_{i,min} - q_i) / (dt qd_max_i)``, ``ub_i = (q_{i,max} - q_i) / (dt qd_max_i)``, each
    first clipped to ``[-qd_max_i, qd_max_i]`` as a velocity when ``hard`` (then ``|y_i| <= 1`` too):
    the next configuration ``q + dt D y`` stays within the limits. ``ones`` (level 1's weights, on
    ``||y||^2``) and ``d2_i = qd_max_i^2`` (level 2's damping acts on ``||D y||^2``) are filled too.

    Args:
        q: Configuration (mm, rad).
        lower: Lower position limits, as ``q``.
        upper: Upper position limits, as ``q``.
        qd_max: Velocity limits (mm/s, rad/s).
        dt: Time step, s.
        hard: Velocity limits as bounds (``velocity_limits="hard"``).
        lb: Out: lower bounds of ``y`` (dimensionless).
        ub: Out: upper bounds of ``y``.
        ones: Out: all 1.
        d2: Out: ``qd_max^2``.
    """
    for i in range(q.shape[0]):
        lo = (lower[i] - q[i]) / dt
        hi = (upper[i] - q[i]) / dt
        if hard:
            lo = max(-qd_max[i], lo)
            hi = min(qd_max[i], hi)
        lb[i] = lo / qd_max[i]
        ub[i] = hi / qd_max[i]
        ones[i] = 1.0
        d2[i] = qd_max[i] * qd_max[i]


@jit_noalloc
def _level1(
    J: FloatArray,
    v: FloatArray,
    qd_max: FloatArray,
    near_speed: float,
    rho: float,
    lb: FloatArray,
    ub: FloatArray,
    ones: FloatArray,
    M1: FloatArray,
    r1: FloatArray,
    y1: FloatArray,
    st1: FloatArray,
    mult: FloatArray,
    fast: FloatArray,
    rest: FloatArray,
    whole: bool,
) -> tuple[int, int]:
    """Level 1, the distance: its row(s) ``A = M1`` and ``y_1 = argmin_{lb <= y <= ub} |A y - r1|^2 + rho |y|^2``.

    Far from the target (``|v| >= near_speed`` and ``|v| > 0``) one row, the radial one:
    ``A = u^T J_v D`` with ``u = v / |v|`` and ``r1 = |v|`` (mm/s), solved in closed form by
    :func:`one_row_box_ls`. Near it (``|v| < near_speed``, or ``v = 0``) the whole position task, three rows:
    ``A = J_v D``, ``r1 = v``; so too when ``whole`` (:func:`_drifting`).
    When the closed form does not apply (``rho = 0``) or there are three rows, the
    active-set solver runs from ``y = 0``, warm-started with level 1's working set ``st1``.

    Args:
        J: The ``6 x n`` Jacobian, linear rows (mm per unit of ``q``) over angular rows (rad per unit).
        v: Commanded linear velocity, mm/s.
        qd_max: Velocity limits (mm/s, rad/s), ``D = diag(qd_max)``.
        near_speed: Linear speed below which level 1 is the whole position task, mm/s.
        rho: Level 1's weight on ``||y||^2``.
        lb: Lower bounds of ``y`` (:func:`_step_box`).
        ub: Upper bounds of ``y``.
        ones: All 1 (the weights of ``rho ||y||^2``).
        M1: Out: ``3 n`` floats, the rows ``A`` row-major in the first ``k1 n``.
        r1: Out: 3 floats, the right-hand side in the first ``k1``.
        y1: Out: ``y_1``.
        st1: Level 1's working set, updated by the active-set solver.
        mult: Multiplier scratch of the active-set solver (``n + 3``).
        fast: Scratch of the closed form (:func:`_fast_workspace_size`).
        rest: Workspace of the active-set solver.
        whole: Level 1 is the whole position task whatever ``|v|`` (the sideways drift of :func:`_drifting`).

    Returns:
        ``(k1, status)``: the number of rows (1 or 3) and the solver status (``SOLVED`` on success).
    """
    n = qd_max.shape[0]
    nv = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    k1 = 1 if nv >= near_speed and nv > 0.0 and not whole else 3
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
    if k1 == 1 and one_row_box_ls(M1[0:n], r1[0], rho, lb, ub, y1, fast):
        return k1, SOLVED
    for i in range(n):
        y1[i] = 0.0
    A1 = M1[0 : k1 * n].reshape(k1, n)
    empty = M1[0:0].reshape(0, n)
    cap1 = default_max_iterations(n, 0)
    s1, _ = bls_solve(A1, r1[0:k1], rho, ones, empty, r1[0:0], lb, ub, y1, st1, mult, cap1, rest)
    return k1, s1


@jit_noalloc
def _level2_rows(
    J: FloatArray,
    v: FloatArray,
    w: FloatArray,
    qd_max: FloatArray,
    beta: float,
    radial_row: bool,
    escaping: bool,
    weight: float,
    push: float,
    esc: FloatArray,
    M2: FloatArray,
    r2: FloatArray,
) -> int:
    """Level 2's least-squares rows ``|M2 y - r2|^2``; returns their number ``k2``.

    In order: the orientation, ``J_w D y ~ w`` (3 rows, rad/s); with the radial row at level 1 and
    ``beta > 0`` the whole position task weighed by ``beta``, ``sqrt(beta) J_v D y ~ sqrt(beta) v`` (3 rows,
    mm/s); while escaping, one row ``sqrt(mu) y_j ~ sqrt(mu) c s_j`` for each ``j`` in ``E`` (``mu``: ``weight``,
    ``c``: ``push``, ``s_j = esc[j]``).

    Args:
        J: The ``6 x n`` Jacobian (:func:`_level1`).
        v: Commanded linear velocity, mm/s.
        w: Commanded angular velocity, rad/s.
        qd_max: Velocity limits, ``D = diag(qd_max)``.
        beta: ``position_weight``, (rad/s)^2 per (mm/s)^2.
        radial_row: Level 1 is the radial row (``k1 = 1``).
        escaping: An escape is under way.
        weight: ``mu``, the escape terms' weight.
        push: ``c``, the normalised inward speed.
        esc: The escape directions ``s``.
        M2: Out: ``(6 + n) n`` floats, the rows row-major in the first ``k2 n``.
        r2: Out: ``6 + n`` floats, the right-hand side in the first ``k2``.
    """
    n = qd_max.shape[0]
    with_position = radial_row and beta > 0.0
    for a in range(3):
        for i in range(n):
            M2[a * n + i] = J[3 + a, i] * qd_max[i]
        r2[a] = w[a]
    row = 3
    if with_position:
        sb = math.sqrt(beta)
        for a in range(3):
            for i in range(n):
                M2[(row + a) * n + i] = sb * J[a, i] * qd_max[i]
            r2[row + a] = sb * v[a]
        row += 3
    if escaping:
        sw = math.sqrt(weight)
        for j in range(n):
            if esc[j] != 0.0:
                for i in range(n):
                    M2[row * n + i] = 0.0
                M2[row * n + j] = sw
                r2[row] = sw * push * esc[j]
                row += 1
    return row


@jit_noalloc
def _level2(
    M2: FloatArray,
    r2: FloatArray,
    lam: float,
    d2: FloatArray,
    A1: FloatArray,
    lb: FloatArray,
    ub: FloatArray,
    escaping: bool,
    y1: FloatArray,
    lb2: FloatArray,
    ub2: FloatArray,
    b1: FloatArray,
    y2: FloatArray,
    st2: FloatArray,
    mult: FloatArray,
    fast: FloatArray,
    rest: FloatArray,
) -> int:
    """Level 2 within level 1's optimal set; returns the solver status (``SOLVED``: ``y2`` finite, in the box).

    First ``y_1`` is clipped into ``[lb, ub]``; while escaping it is scaled by ``1 / max_i |y_{1,i}|`` when
    that exceeds 1 (and clipped again) and level 2's box is ``[max(lb, -1), min(ub, 1)]`` (within the
    velocity limits, so that eq. (12) does not slow the escape down), else it is ``[lb, ub]``. Then, with
    ``b_1 = A_1 y_1``,

    ``y_2 = argmin_{lb2 <= y <= ub2, A_1 y = b_1} |M2 y - r2|^2 + lam sum_i d2_i y_i^2``:

    the unbounded optimum (:func:`interior_eq_ls`, Cholesky) if it lies in the box, else the active-set
    solver from ``y_1``, warm-started with ``st2``. A solved ``y_2`` with a non-finite entry is
    ``NON_FINITE``; a solved one is clipped into the box (rounding).

    Args:
        M2: Level 2's rows, ``k2 x n`` (:func:`_level2_rows`).
        r2: Their right-hand side, ``k2``.
        lam: ``damping``, the weight on ``||D y||^2``.
        d2: ``qd_max^2``.
        A1: Level 1's rows, ``k1 x n``.
        lb: Lower bounds of ``y``.
        ub: Upper bounds of ``y``.
        escaping: An escape is under way.
        y1: Level 1's solution, clipped (and scaled) in place.
        lb2: Out: level 2's lower bounds.
        ub2: Out: level 2's upper bounds.
        b1: Out: 3 floats, ``A_1 y_1`` in the first ``k1``.
        y2: Out: ``y_2``.
        st2: Level 2's working set, reset by the fast path, updated by the active-set solver.
        mult: Multiplier scratch of the active-set solver.
        fast: Scratch of :func:`interior_eq_ls`.
        rest: Workspace of the active-set solver.
    """
    k1, n = A1.shape
    top = 0.0
    for i in range(n):
        y1[i] = min(max(y1[i], lb[i]), ub[i])
        top = max(top, abs(y1[i]))
        lb2[i] = lb[i]
        ub2[i] = ub[i]
    if escaping:
        if top > 1.0:
            for i in range(n):
                y1[i] = min(max(y1[i] / top, lb[i]), ub[i])
        for i in range(n):
            lb2[i] = max(lb[i], -1.0)
            ub2[i] = min(ub[i], 1.0)
    for i in range(n):
        y2[i] = y1[i]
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
    if s2 == SOLVED:
        for i in range(n):
            if not math.isfinite(y2[i]):
                s2 = NON_FINITE
    if s2 == SOLVED:
        for i in range(n):
            y2[i] = min(max(y2[i], lb2[i]), ub2[i])
    return s2


@jit_noalloc
def _scaled_velocity(
    q: FloatArray,
    y: FloatArray,
    qd_max: FloatArray,
    hard: bool,
    dt: float,
    lower: FloatArray,
    upper: FloatArray,
    out: FloatArray,
) -> float:
    """``qd = D y`` into ``out``, scaled by eq. (12) unless ``hard``, then kept inside the limits; returns the scale.

    Eq. (12): ``qd <- s qd`` with ``s = min(1, min_i qd_max_i / |qd_i|)`` (:func:`uniform_scale_kernel`), so
    every ``|qd_i| <= qd_max_i`` and the direction is kept; ``s = 1`` with hard velocity limits (``y`` then
    already within them). :func:`solvers.hqp._keep_inside` then corrects the rounding so that
    ``q + dt qd`` is within ``[lower, upper]``.

    Args:
        q: Configuration (mm, rad).
        y: The normalised velocity.
        qd_max: Velocity limits (mm/s, rad/s).
        hard: Velocity limits as bounds (no scaling).
        dt: Time step, s.
        lower: Lower position limits.
        upper: Upper position limits.
        out: Out: ``qd`` (mm/s, rad/s).
    """
    for i in range(y.shape[0]):
        out[i] = y[i] * qd_max[i]
    scale = 1.0
    if not hard:
        scale = uniform_scale_kernel(out, qd_max)
        for i in range(y.shape[0]):
            out[i] *= scale
    _keep_inside(q, out, dt, lower, upper)
    return scale


@jit_noalloc
def _stall_update(
    q: FloatArray,
    J: FloatArray,
    v: FloatArray,
    w: FloatArray,
    lower: FloatArray,
    upper: FloatArray,
    qd_max: FloatArray,
    dt: float,
    y: FloatArray,
    lb: FloatArray,
    ub: FloatArray,
    qd: FloatArray,
    escaping: bool,
    near: bool,
    params: FloatArray,
    state: FloatArray,
    esc: FloatArray,
    held: Any,
) -> None:
    """The held variables, the stall count and, after ``stall_after`` stalled steps, the start of an escape.

    Variable ``i`` is *held* when ``y_i`` is on a bound (within ``ACTIVE_TOLERANCE``) and ``q_i`` within
    ``zone (q_{i,max} - q_{i,min})`` of that position limit; ``s_i = +1`` at the lower limit, ``-1`` at the
    upper one. Between escapes ``s`` (``esc``) records the candidates of the next escape. While an escape has
    steps left nothing else changes; on the step it ends the stall count restarts at 0. Otherwise a step
    *stalls* when some variable is held and ``min(v^T J_v qd / |v|^2, w^T J_w qd / |w|^2) < ratio``
    (:func:`_achieved`; any other step resets the count to 0). After ``stall_after``
    consecutive stalled steps an escape of ``max(1, floor(escape_steps grow^min(k, MAX_GROWTH)))`` steps
    starts (``k``: escapes so far), of the candidates ``s``, or the feed sweep (:func:`_start_sweep`) when
    level 1 is the whole position task (``near``) and ``0 <= sweep_variable < n``, ``sweep_fraction > 0``.

    Args:
        q: Configuration (mm, rad).
        J: The ``6 x n`` Jacobian.
        v: Commanded linear velocity, mm/s.
        w: Commanded angular velocity, rad/s.
        lower: Lower position limits.
        upper: Upper position limits.
        qd_max: Velocity limits (mm/s, rad/s).
        dt: Time step, s.
        y: The step's normalised velocity (level 2's or, on fallback, level 1's).
        lb: Lower bounds of ``y``.
        ub: Upper bounds of ``y``.
        qd: The step, ``qd`` (mm/s, rad/s).
        escaping: An escape was under way at this step.
        near: Level 1 was the whole position task because ``|v| < near_speed`` (not because of drift).
        params: The step's parameters (:func:`radial_velocity`).
        state: The per-trial state, updated.
        esc: The escape directions ``s``, updated between escapes.
        held: Out: the held variables.
    """
    n = q.shape[0]
    stall_after = params[_P_STALL_AFTER]
    escape_steps = params[_P_ESCAPE_STEPS]
    push = params[_P_PUSH]
    ratio = params[_P_RATIO]
    zone = params[_P_ZONE]
    grow = params[_P_GROW]
    sweep = int(params[_P_SWEEP_VARIABLE])
    sweep_fraction = params[_P_SWEEP_FRACTION]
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
    if not (state[_S_ESCAPE_LEFT] <= 0.0):  # an escape goes on
        return
    state[_S_ESCAPE_LEFT] = 0.0
    if escaping:
        state[_S_STALL_COUNT] = 0.0
    elif any_held and min(_achieved(J, 0, v, qd), _achieved(J, 3, w, qd)) < ratio:
        state[_S_STALL_COUNT] += 1.0
        if state[_S_STALL_COUNT] >= stall_after:
            state[_S_STALL_COUNT] = 0.0
            growth = min(state[_S_ESCAPES], float(MAX_GROWTH))
            state[_S_ESCAPE_LEFT] = max(1.0, math.floor(escape_steps * grow**growth))
            state[_S_ESCAPES] += 1.0
            if near and 0 <= sweep < n and sweep_fraction > 0.0:
                _start_sweep(q, lower, upper, qd_max, dt, push, sweep, sweep_fraction, state, esc)
    else:
        state[_S_STALL_COUNT] = 0.0


@jit_noalloc
def _start_sweep(
    q: FloatArray,
    lower: FloatArray,
    upper: FloatArray,
    qd_max: FloatArray,
    dt: float,
    push: float,
    j: int,
    fraction: float,
    state: FloatArray,
    esc: FloatArray,
) -> None:
    """Turn the escape just started into a feed sweep of variable ``j`` alone, if it can move.

    Direction ``d = +1`` if ``q_j`` is below the middle of its range, else ``-1``, reversed on every other
    sweep of the run (``state[_S_SWEEPS]`` odd); end value ``q_end = clip(q_j + d f (q_{j,max} - q_{j,min}),
    q_{j,min}, q_{j,max})``. If ``(q_end - q_j) d > 0``: ``E = {j}`` with ``s_j = d``, the sweep recorded
    (direction, end value, one more sweep) and the escape at least ``ceil(2 |q_end - q_j| / (c qd_max_j
    dt))`` steps long, twice the time the push needs. Nothing changes for an infinite or empty range.

    Args:
        q: Configuration (mm, rad).
        lower: Lower position limits.
        upper: Upper position limits.
        qd_max: Velocity limits (mm/s, rad/s).
        dt: Time step, s.
        push: ``c``, the normalised speed of the push.
        j: The swept variable (``sweep_variable``), ``0 <= j < n``.
        fraction: ``f``, ``sweep_fraction`` of the range.
        state: The per-trial state, updated.
        esc: The escape directions ``s``, updated.
    """
    span = upper[j] - lower[j]
    if not (math.isfinite(span) and span > 0.0):
        return
    # toward the middle of the range first, then alternately away from and toward it
    d = 1.0 if q[j] < 0.5 * (lower[j] + upper[j]) else -1.0
    if state[_S_SWEEPS] % 2.0 == 1.0:
        d = -d
    end = min(max(q[j] + d * fraction * span, lower[j]), upper[j])
    if (end - q[j]) * d > 0.0:  # the sweep alone: no held variable pushed
        for i in range(q.shape[0]):
            esc[i] = 0.0
        esc[j] = d
        state[_S_SWEEP_DIR] = d
        state[_S_SWEEP_END] = end
        state[_S_SWEEPS] += 1.0
        need = 2.0 * abs(end - q[j]) / (push * qd_max[j] * dt)
        state[_S_ESCAPE_LEFT] = max(state[_S_ESCAPE_LEFT], math.ceil(need))


@jit_noalloc
def _drifting(v: FloatArray, dt: float, ratio: float, state: FloatArray) -> bool:
    """Whether the previous step's sideways motion raises the distance more than ``ratio`` of the commanded fall.

    Moving the tip by ``d`` across the direction ``u`` to the target raises the distance
    :math:`\\varepsilon_p` by :math:`|d|^2 / (2 \\varepsilon_p)` to second order, which the radial row of
    level 1 does not see; and it turns ``u`` by :math:`|\\Delta u| = |d| / \\varepsilon_p`. So, with the
    previous step's ``d`` and ``u`` (:func:`_remember_motion`), the second-order rise per step is
    :math:`|d|\\,|\\Delta u| / 2`, observable although the saturated twist hides :math:`\\varepsilon_p`; the step
    is drifting when that exceeds ``ratio`` times the commanded fall :math:`|v| \\Delta t`.

    Args:
        v: Commanded linear velocity, mm/s.
        dt: Time step, s.
        ratio: ``drift_ratio``.
        state: The per-trial state (:func:`radial_state_size`).
    """
    nv = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    if nv == 0.0:
        return False
    turn = 0.0
    for a in range(3):
        turn += (v[a] / nv - state[_S_LAST_U + a]) ** 2
    return 0.5 * math.sqrt(state[_S_LAST_ACROSS2] * turn) > ratio * nv * dt


@jit_noalloc
def _remember_motion(J: FloatArray, v: FloatArray, qd: FloatArray, dt: float, state: FloatArray) -> None:
    """Keep ``u = v / |v|`` and the squared length of the tip displacement across it,
    :math:`|(I - u u^T) J_v \\dot q \\Delta t|^2`, mm^2 (0 when ``v = 0``)."""
    nv = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    if nv == 0.0:
        state[_S_LAST_ACROSS2] = 0.0
        return
    n = qd.shape[0]
    d0 = 0.0
    d1 = 0.0
    d2 = 0.0
    for i in range(n):
        d0 += J[0, i] * qd[i] * dt
        d1 += J[1, i] * qd[i] * dt
        d2 += J[2, i] * qd[i] * dt
    u0 = v[0] / nv
    u1 = v[1] / nv
    u2 = v[2] / nv
    along = d0 * u0 + d1 * u1 + d2 * u2
    across = 0.0
    across += (d0 - along * u0) ** 2
    across += (d1 - along * u1) ** 2
    across += (d2 - along * u2) ** 2
    state[_S_LAST_U] = u0
    state[_S_LAST_U + 1] = u1
    state[_S_LAST_U + 2] = u2
    state[_S_LAST_ACROSS2] = across


@jit_noalloc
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

    In order: the escape's progress (:func:`_escape_progress`), the box (:func:`_step_box`), level 1
    (:func:`_level1`), level 2's rows and solution (:func:`_level2_rows`, :func:`_level2`; on a level-2
    failure other than a too small workspace the step is level 1's, ``STEP_FALLBACK``), the velocity
    (:func:`_scaled_velocity`) and the stall test (:func:`_stall_update`).

    ``params = (damping, rho, beta, hard, stall_after, escape_steps, push, weight, ratio, zone, grow, near_speed,
    escape_fraction, sweep_variable, sweep_fraction, drift_ratio)`` (:meth:`RadialQP.compiled_step`).
    ``state`` is the ABI state of :func:`radial_state_size` entries; on a failed level the step is NaN and
    ``state[_S_STEP_CODE]`` negative.
    """
    n = q.shape[0]
    lam = params[_P_DAMPING]
    rho = params[_P_RHO]
    beta = params[_P_BETA]
    hard = params[_P_HARD] != 0.0
    push = params[_P_PUSH]
    weight = params[_P_WEIGHT]
    near_speed = params[_P_NEAR_SPEED]
    escape_fraction = params[_P_ESCAPE_FRACTION]
    sweep = int(params[_P_SWEEP_VARIABLE])
    if ws.shape[0] < radial_workspace_size(n):
        _failed_step(state, STEP_LEVEL1_FAILED, WORKSPACE_TOO_SMALL, out, held)
        return 1.0
    esc = state[STATE_HEADER + _B_ESCAPE * n : STATE_HEADER + (_B_ESCAPE + 1) * n]
    st1 = state[STATE_HEADER + _B_WORKING_SET_1 * n : STATE_HEADER + (_B_WORKING_SET_1 + 1) * n]
    st2 = state[STATE_HEADER + _B_WORKING_SET_2 * n : STATE_HEADER + (_B_WORKING_SET_2 + 1) * n]
    # the workspace (radial_workspace_size)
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
    r1 = ws[o : o + 3]
    o += 3
    mult = ws[o : o + n + 3]
    o += n + 3
    M2 = ws[o : o + (6 + n) * n]
    o += (6 + n) * n
    r2 = ws[o : o + 6 + n]
    o += 6 + n
    b1 = ws[o : o + 3]
    o += 3
    fast = ws[o : o + _fast_workspace_size(n)]
    o += _fast_workspace_size(n)
    rest = ws[o:]
    escaping = _escape_progress(q, lower, upper, escape_fraction, sweep, state, esc)
    _step_box(q, lower, upper, qd_max, dt, hard, lb, ub, ones, d2)
    whole = params[_P_DRIFT_RATIO] > 0.0 and _drifting(v, dt, params[_P_DRIFT_RATIO], state)
    k1, s1 = _level1(J, v, qd_max, near_speed, rho, lb, ub, ones, M1, r1, y1, st1, mult, fast, rest, whole)
    if s1 != SOLVED:
        st1[:] = 0.0
        st2[:] = 0.0
        _failed_step(state, STEP_LEVEL1_FAILED, s1, out, held)
        return 1.0
    A1 = M1[0 : k1 * n].reshape(k1, n)
    k2 = _level2_rows(J, v, w, qd_max, beta, k1 == 1, escaping, weight, push, esc, M2, r2)
    if escaping:
        state[_S_ESCAPE_LEFT] -= 1.0
    M2k = M2[0 : k2 * n].reshape(k2, n)
    s2 = _level2(M2k, r2[0:k2], lam, d2, A1, lb, ub, escaping, y1, lb2, ub2, b1, y2, st2, mult, fast, rest)
    code = STEP_OK
    y = y2
    if s2 == WORKSPACE_TOO_SMALL:
        _failed_step(state, STEP_LEVEL2_FAILED, s2, out, held)
        return 1.0
    if s2 != SOLVED:  # iteration limit or non-finite: the level-1 solution
        code = STEP_FALLBACK
        y = y1
        st2[:] = 0.0
    scale = _scaled_velocity(q, y, qd_max, hard, dt, lower, upper, out)
    nv = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    near = not (nv >= near_speed and nv > 0.0)  # the target is near (not merely drifting)
    _stall_update(q, J, v, w, lower, upper, qd_max, dt, y, lb, ub, out, escaping, near, params, state, esc, held)
    _remember_motion(J, v, out, dt, state)
    state[_S_STEP_CODE] = code
    state[_S_SOLVER_STATUS] = 0.0 if code == STEP_OK else s2
    return scale


def step_status(state: FloatArray) -> str:
    """Status text of a trial's last step from its state: ``"ok"``, ``"level2_fallback"`` or the failed level."""
    code = int(state[_S_STEP_CODE])
    if code == STEP_OK:
        return "ok"
    if code == STEP_FALLBACK:
        return "level2_fallback"
    level = 1 if code == STEP_LEVEL1_FAILED else 2
    return f"radial: level {level}: {STATUS_TEXT[int(state[_S_SOLVER_STATUS])]}"


def _state_entries(n: int) -> int:
    return int(radial_state_size(n))


def _workspace_entries(n: int) -> int:
    return int(radial_workspace_size(n))


@step_kernel(state_size=_state_entries, workspace_size=_workspace_entries, status_text=step_status, allocates=False)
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
        drift_ratio: Level 1 is the whole position task while the previous step's sideways motion raises the
            distance, to second order, by more than this fraction of the commanded fall (:func:`_drifting`),
            ``>= 0`` (0: no guard).
    """

    name = "radial"
    summary = "radial-priority QP: distance, then orientation; escapes from stalls at limits (reflect)"
    #: ``theta = 0`` is a chart boundary for it (module docstring), unless the caller sets ``theta_boundary``.
    loop_defaults: ClassVar[Mapping[str, Any]] = {"theta_boundary": "reflect"}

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
        drift_ratio: float = 0.1,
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
        self.drift_ratio = val.real("drift_ratio", drift_ratio, minimum=0.0)

    def compiled_step(self) -> CompiledStep:
        """``(damping, rho, beta, hard, stall_after, escape_steps, push, weight, ratio, zone, grow, near_speed,
        escape_fraction, sweep_variable, sweep_fraction, drift_ratio)``, flags as 0/1."""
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
                self.drift_ratio,
            ),
        )
