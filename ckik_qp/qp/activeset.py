"""A dense primal active-set solver for bounded least squares with equalities.

The problem is the QP form of :mod:`ckik_qp.qp`,

.. math::

    \\min_x \\; f(x) = \\tfrac12 \\|M x - r\\|^2 + \\tfrac{\\rho}{2} \\sum_i w_i x_i^2
    \\quad \\text{s.t.} \\quad A x = b, \\quad l \\le x \\le u,

with ``M`` of ``k`` rows, ``A`` of ``m`` rows (0 to a few), ``n`` up to ~16
variables, ``rho >= 0``, ``w_i > 0`` and bounds that may be infinite. Its
Hessian and gradient are

.. math::

    H = M^T M + \\rho W, \\qquad g(x) = M^T (M x - r) + \\rho W x, \\qquad W = \\mathrm{diag}(w).

**Method** (primal active set, Nocedal & Wright, *Numerical Optimization*, 2nd
ed., Sec. 16.5, Algorithm 16.3; null-space method of Sec. 16.2). Every iterate
``x`` is feasible: inside the box exactly (fixed variables sit exactly on their
bound, free ones are clipped after each step) and on ``A x = b`` up to
rounding. The *working set* is the set of bounds held at equality; it is kept
as a state of ``-1`` (at ``l_i``), ``0`` (free) or ``+1`` (at ``u_i``) per
variable. One iteration, with ``F`` the free variables:

1. *Null space of the equalities on F.* A Householder QR with column pivoting of
   :math:`A_F^T` (``|F| x m``), :math:`A_F^T \\Pi = Q [R; 0]`, gives the rank
   ``p`` of :math:`A_F` (pivots :math:`|R_{jj}|` below :data:`RANK_RCOND` times
   the largest row norm of ``A`` count as zero: a rank-deficient :math:`A_F`
   keeps its ``p`` independent rows, the others are consequences of them at a
   feasible point, so the system stays consistent) and an orthonormal basis
   :math:`Z = Q_{:, p:}` of :math:`\\{d_F : A_F d_F = 0\\}`.
2. *Equality-constrained subproblem.* The step keeping the working set and the
   equalities is :math:`d_F = Z z`, with ``z`` minimising the objective along
   :math:`x + Z z`, i.e. the linear least-squares problem

   .. math::

       \\min_z \\Big\\| \\underbrace{\\begin{bmatrix} M_F Z \\\\ \\sqrt{\\rho W_F} \\, Z \\end{bmatrix}}_{C} z
       + \\begin{bmatrix} M x - r \\\\ \\sqrt{\\rho W_F} \\, x_F \\end{bmatrix} \\Big\\|,

   whose normal equations are :math:`(Z^T H_{FF} Z) z = -Z^T g_F(x)`. It is
   solved by a Householder QR of ``C`` with column pivoting (Golub & Van Loan,
   *Matrix Computations*, Sec. 5.4.1), not by a Cholesky factorisation of
   :math:`Z^T H_{FF} Z`, so the error grows with :math:`\\kappa(C)` and not
   :math:`\\kappa(C)^2` (the phase-1 problem below has :math:`C = A_F Z`, with
   :math:`\\kappa(A_F)` ~ 1e5 on the hierarchical QP's level 2). Pivots below
   :data:`QR_RCOND` times the largest column norm count as zero (a direction
   of zero curvature, e.g. ``rho = 0``): their components of ``z`` are 0, which
   is still a least-squares minimiser, so the step stays finite. The null-space
   method is used rather than the range-space (Schur-complement) one because
   the orientation level of the hierarchical QP has :math:`H` nearly singular
   *off* the null space of ``A`` (``rho`` ~ 1e-6): :math:`Z^T H Z` is well
   conditioned there while :math:`H^{-1}` is not (N&W Sec. 16.2 on the choice
   between the two).
3. *Ratio test.* The largest :math:`\\alpha \\le 1` with :math:`l \\le x + \\alpha d \\le u`;
   if a free variable blocks (:math:`\\alpha < 1`, ties to the lowest index),
   it is set exactly on its bound and joins the working set.
4. *Multipliers* after a full step (:math:`\\alpha = 1`, so ``x`` minimises on
   the current face): :math:`\\mu` from :math:`A_F^T \\mu = -g_F` through the same
   QR (:math:`R_{:p,:p} \\, (\\Pi^T \\mu)_{:p} = -Q_{:, :p}^T g_F`; dependent rows
   get 0), then the reduced gradient :math:`z_i = g_i + (A^T \\mu)_i`. KKT holds
   when :math:`z_i \\ge 0` at a lower bound and :math:`z_i \\le 0` at an upper one
   (up to :data:`RELEASE_RCOND` times the rounding scale of :math:`z_i`);
   otherwise the bound with the most negative signed multiplier is released
   and the iteration repeats (N&W Thm. 16.5: the next step then moves it
   inward).

Each iteration either adds a bound or, at a face minimiser, removes one with a
strict decrease to follow, so the method terminates in exact arithmetic; a cap
(:func:`default_max_iterations`) turns degenerate cycling into
:data:`MAX_ITERATIONS`. Exact active bounds and feasible iterates are what the
hierarchical QP needs: its level 2 has an exactly feasible start (the clipped
level-1 solution) and often a feasible set that is (about) a single point.

**Starts.** :func:`bls_solve` needs a feasible start. With ``m = 0`` any ``x``
is feasible once clipped, and the warm working set is applied by moving those
variables onto their bounds. With ``m > 0`` the equality must already hold
(to rounding); warm working-set entries are kept only where ``x`` is exactly on
that bound. :func:`bls_solve_any_start` first finds a feasible point (phase 1:
the sum of squared distances to the equalities' hyperplanes,
:math:`\\sum_a ((A_a x - b_a) / \\|A_a\\|_2)^2`, minimised over the box by the same
method, ``rho = 0``; N&W Sec. 16.5, "Initial working set") and reports
:data:`INFEASIBLE` if a distance exceeds :data:`FEASIBILITY_RCOND` times
:math:`\\max(1, \\|x\\|_\\infty)`.

Everything here is allocation-free: the kernels carve their scratch out of a
float workspace of :func:`workspace_size` (or :func:`any_start_workspace_size`)
entries; they run compiled with numba, as plain Python without it
(:func:`ckik_qp.compiled.jit.jit`). :func:`solve_bls` is the typed Python entry point.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ckik_qp.compiled.jit import jit_inline, jit_noalloc
from ckik_qp.exceptions import InvalidInput
from ckik_qp.validation import FloatArray

#: Status codes returned by the kernels (index into :data:`STATUS_TEXT`).
SOLVED = 0
MAX_ITERATIONS = 1
INFEASIBLE = 2
NON_FINITE = 3
WORKSPACE_TOO_SMALL = 4
#: Set by callers that check a solution afterwards (never returned by the solver itself).
INACCURATE = 5
STATUS_TEXT = ("optimal", "iteration limit", "infeasible", "non-finite step", "workspace too small", "inaccurate")

#: Pivots of the QR of ``A_F^T`` below this times the largest row norm of ``A`` count as zero (dependent rows).
RANK_RCOND = 1e-10
#: Pivots of the QR of the least-squares matrix ``C`` below this times its largest column norm count as zero (64 eps).
QR_RCOND = 64.0 * 2.220446049250313e-16
#: A bound is released only if its multiplier is below ``-RELEASE_RCOND`` times the rounding scale
#: ``sum_a |M_ai| (sum_j |M_aj x_j| + |r_a|) + rho w_i |x_i| + sum_a |A_ai mu_a|`` of its reduced gradient.
RELEASE_RCOND = 1e-13
#: Step components below this times the largest one are rounding noise and do not block in the ratio test.
STEP_RCOND = 1e-12
#: Phase 1 accepts a point whose distance to each equality's hyperplane, ``|A_a x - b_a| / |A_a|_2``, is at
#: most this times ``max(1, |x|_inf)``: each row is judged on its own scale, not on the largest row's.
FEASIBILITY_RCOND = 1e-10


@jit_noalloc
def default_max_iterations(n: int, m: int) -> int:
    """The iteration cap used when none is given: ``5 (n + m) + 10``."""
    return 5 * (n + m) + 10


@jit_noalloc
def workspace_size(n: int, m: int, k: int) -> int:
    """Float workspace entries :func:`bls_solve` needs (``n`` variables, ``m`` equalities, ``k`` rows of ``M``)."""
    return 9 * n + 2 * k + 2 * n * n + k * n + n * m + 5 * m


@jit_noalloc
def any_start_workspace_size(n: int, m: int, k: int) -> int:
    """Float workspace entries :func:`bls_solve_any_start` needs."""
    return max(workspace_size(n, m, k), workspace_size(n, 0, m) + m * n + m) + 2 * n


@jit_noalloc
def _gradient(
    M: FloatArray, r: FloatArray, rho: float, w: FloatArray, x: FloatArray, res: FloatArray, g: FloatArray
) -> None:
    """``g = M^T (M x - r) + rho w * x`` (``res`` receives ``M x - r``)."""
    k, n = M.shape
    for a in range(k):
        s = -r[a]
        for j in range(n):
            s += M[a, j] * x[j]
        res[a] = s
    for i in range(n):
        s = 0.0
        for a in range(k):
            s += M[a, i] * res[a]
        g[i] = s + rho * w[i] * x[i]


# The factorisations below are called, not inlined at numba's IR level: inlining
# them made bls_solve take 9.1 s to compile instead of 3.8 s, for no measurable
# gain in run time (``ckik bench --section control``, HQP loop 7.9-8.4 against
# 8.1-9.0 us/iter with them inlined).
@jit_noalloc
def _pivoted_householder_qr(
    X: FloatArray,
    rows: int,
    cols: int,
    tol: float,
    perm: FloatArray,
    rdiag: FloatArray,
    beta: FloatArray,
    t: FloatArray,
    apply_to_t: bool,
) -> int:
    """Householder QR with column pivoting of ``X[:rows, :cols]`` in place; returns the rank ``p``.

    Column ``c < p`` holds ``R``'s strict upper part above the diagonal and the
    Householder vector ``v_c`` from row ``c`` down (``H_c = I - beta_c v_c v_c^T``);
    ``rdiag[c]`` is ``R[c, c]`` and ``perm`` the column order (stored as floats).
    The factorisation stops at the first pivot column whose remaining norm is not
    above ``tol``. With ``apply_to_t`` each reflector is also applied to ``t``
    (``rows`` entries) as it is made, leaving ``Q^T t``.
    """
    for c in range(cols):
        perm[c] = c
    p = 0
    for c in range(min(rows, cols)):
        best = -1.0
        bc = c
        for a in range(c, cols):
            s2 = 0.0
            for j in range(c, rows):
                s2 += X[j, a] * X[j, a]
            if s2 > best:
                best = s2
                bc = a
        nrm = math.sqrt(best)
        if not nrm > tol:
            break
        if bc != c:
            for j in range(rows):
                tmp = X[j, c]
                X[j, c] = X[j, bc]
                X[j, bc] = tmp
            tmp = perm[c]
            perm[c] = perm[bc]
            perm[bc] = tmp
        x0 = X[c, c]
        alpha = -nrm if x0 > 0.0 else nrm
        rdiag[c] = alpha
        X[c, c] = x0 - alpha
        beta[c] = 1.0 / (alpha * (alpha - x0))
        for a in range(c + 1, cols):
            s2 = 0.0
            for j in range(c, rows):
                s2 += X[j, c] * X[j, a]
            s2 *= beta[c]
            for j in range(c, rows):
                X[j, a] -= s2 * X[j, c]
        if apply_to_t:
            s2 = 0.0
            for j in range(c, rows):
                s2 += X[j, c] * t[j]
            s2 *= beta[c]
            for j in range(c, rows):
                t[j] -= s2 * X[j, c]
        p = c + 1
    return p


# --------------------------------------------------------------------------- the steps of bls_solve
@jit_inline
def _workspace_views(ws: FloatArray, n: int, m: int, k: int) -> tuple[FloatArray, ...]:
    """Carve the scratch arrays of :func:`bls_solve` out of ``ws`` (:func:`workspace_size` entries).

    Args:
        ws: The float workspace, at least :func:`workspace_size` ``(n, m, k)`` entries.
        n: Variables.
        m: Equalities.
        k: Rows of ``M``.

    Returns:
        Views, in workspace order: ``g, d, fidx, t, z, yv, scl`` (``n`` entries each, ``t`` has ``k + n``),
        ``perm2, rdiag2`` (``n``), ``Q`` (``n x n``), ``C`` (``(k + n) x n``), ``AT`` (``n x m``),
        ``rdiag, beta, perm, mu, ee`` (``m`` each) and ``res`` (``k``).
    """
    o = 0
    g = ws[o : o + n]  # the gradient g(x)
    o += n
    d = ws[o : o + n]  # the step
    o += n
    fidx = ws[o : o + n]  # global indices of the free variables (stored as floats)
    o += n
    t = ws[o : o + k + n]  # right-hand side of the least-squares subproblem
    o += k + n
    z = ws[o : o + n]  # its solution (and its reflectors' scales during the QR)
    o += n
    yv = ws[o : o + n]  # its solution in pivoted order
    o += n
    scl = ws[o : o + n]  # rounding scales of the reduced gradient
    o += n
    perm2 = ws[o : o + n]
    o += n
    rdiag2 = ws[o : o + n]
    o += n
    Q = ws[o : o + n * n].reshape(n, n)  # the orthogonal factor of A_F^T: Q = [Y, Z]
    o += n * n
    C = ws[o : o + (k + n) * n].reshape(k + n, n)  # the least-squares matrix, Householder vectors and R
    o += (k + n) * n
    AT = ws[o : o + n * m].reshape(n, m)  # A_F^T, Householder vectors below the diagonal, R above
    o += n * m
    rdiag = ws[o : o + m]
    o += m
    beta = ws[o : o + m]
    o += m
    perm = ws[o : o + m]
    o += m
    mu = ws[o : o + m]  # the equality multipliers
    o += m
    ee = ws[o : o + m]
    o += m
    res = ws[o : o + k]  # the residual M x - r
    return g, d, fidx, t, z, yv, scl, perm2, rdiag2, Q, C, AT, rdiag, beta, perm, mu, ee, res


@jit_inline
def _prepare_start(lb: FloatArray, ub: FloatArray, x: FloatArray, state: FloatArray, n: int, m: int) -> bool:
    """Make the start feasible for the box and the warm working set consistent with it.

    Per variable ``i``, in order: a non-finite :math:`x_i` becomes 0, then
    :math:`x_i \\leftarrow \\min(\\max(x_i, l_i), u_i)`. A working-set entry on an
    infinite bound is dropped. Without equalities (``m = 0``) a variable in the
    working set is moved onto its bound (any point of the box is feasible); with
    equalities the entry is kept only if :math:`x_i` is already exactly on that
    bound (moving it would break :math:`A x = b`). ``state`` ends as exactly
    ``-1.0``, ``0.0`` or ``1.0``.

    Args:
        lb: ``(n,)`` lower bounds.
        ub: ``(n,)`` upper bounds.
        x: ``(n,)`` the start, made feasible in place.
        state: ``(n,)`` the warm working set, made consistent in place.
        n: Variables.
        m: Equalities.

    Returns:
        ``False`` at the first variable with an empty box (:math:`l_i \\le u_i`
        fails, NaN included; the variables before it are already processed),
        else ``True``.
    """
    for i in range(n):
        if not lb[i] <= ub[i]:
            return False
        s = state[i]
        if (s < 0.0 and not lb[i] > -math.inf) or (s > 0.0 and not ub[i] < math.inf):
            s = 0.0  # no such bound
        xi = x[i]
        if not math.isfinite(xi):
            xi = 0.0
        xi = min(max(xi, lb[i]), ub[i])
        if m == 0:
            if s < 0.0:
                xi = lb[i]
            elif s > 0.0:
                xi = ub[i]
        elif (s < 0.0 and xi != lb[i]) or (s > 0.0 and xi != ub[i]):
            s = 0.0
        x[i] = xi
        state[i] = -1.0 if s < 0.0 else (1.0 if s > 0.0 else 0.0)
    return True


@jit_inline
def _largest_row_norm(A: FloatArray, n: int) -> float:
    """The scale of the equalities, :math:`\\max_a \\|A_{a,:}\\|_2` (0 without equalities).

    Args:
        A: ``(m, n)`` equality matrix.
        n: Its columns used.
    """
    ascale = 0.0
    for a in range(A.shape[0]):
        s2 = 0.0
        for j in range(n):
            s2 += A[a, j] * A[a, j]
        ascale = max(ascale, math.sqrt(s2))
    return ascale


@jit_inline
def _free_set(state: FloatArray, n: int, fidx: FloatArray) -> int:
    """The free set :math:`F = \\{i : \\mathrm{state}_i = 0\\}`, in increasing order.

    Args:
        state: ``(n,)`` working set.
        n: Variables.
        fidx: Receives the indices of ``F`` (as floats) in its first ``|F|`` entries.

    Returns:
        ``nf = |F|``.
    """
    nf = 0
    for i in range(n):
        if state[i] == 0.0:
            fidx[nf] = i
            nf += 1
    return nf


@jit_noalloc
def _null_space_of_equalities(
    A: FloatArray,
    fidx: FloatArray,
    nf: int,
    rank_tol: float,
    AT: FloatArray,
    Q: FloatArray,
    perm: FloatArray,
    rdiag: FloatArray,
    beta: FloatArray,
    t: FloatArray,
) -> int:
    """Step 1: the rank of :math:`A_F` and an orthonormal basis of its null space.

    The pivoted Householder QR :math:`A_F^T \\Pi = Q \\begin{bmatrix} R \\\\ 0 \\end{bmatrix}`
    (``nf x m``, :func:`_pivoted_householder_qr`) stops at the first pivot with
    remaining column norm :math:`\\le` ``rank_tol``, which gives the rank ``p``.
    The explicit :math:`Q = H_0 H_1 \\cdots H_{p-1}` (``nf x nf``, accumulated from
    the right, :math:`H_c = I - \\beta_c v_c v_c^T`) splits into
    :math:`Y = Q_{:, :p}`, a basis of the range of :math:`A_F^T`, and
    :math:`Z = Q_{:, p:}`, with :math:`A_F Z = 0` and :math:`Z^T Z = I`.

    Args:
        A: ``(m, n)`` equality matrix.
        fidx: Indices of the free variables (first ``nf`` entries).
        nf: ``|F|``.
        rank_tol: Pivot threshold, :data:`RANK_RCOND` times the largest row norm of ``A``.
        AT: ``(n, m)`` receives :math:`A_F^T`, then its factorisation (``R`` above the
            diagonal, the Householder vectors from the diagonal down).
        Q: ``(n, n)`` receives ``Q`` in its leading ``nf x nf`` block.
        perm: ``(m,)`` receives the column order :math:`\\Pi` (as floats).
        rdiag: ``(m,)`` receives :math:`R_{cc}`.
        beta: ``(m,)`` receives the reflectors' scales :math:`\\beta_c`.
        t: Unused scratch of the QR (not applied to).

    Returns:
        The rank ``p`` of :math:`A_F`; ``Z`` has ``nf - p`` columns.
    """
    m = A.shape[0]
    for j in range(nf):
        i = int(fidx[j])
        for a in range(m):
            AT[j, a] = A[a, i]
    p = _pivoted_householder_qr(AT, nf, m, rank_tol, perm, rdiag, beta, t, False)
    for j in range(nf):
        for c in range(nf):
            Q[j, c] = 0.0
        Q[j, j] = 1.0
    for c in range(p - 1, -1, -1):
        for col in range(nf):
            s2 = 0.0
            for j in range(c, nf):
                s2 += AT[j, c] * Q[j, col]
            s2 *= beta[c]
            for j in range(c, nf):
                Q[j, col] -= s2 * AT[j, c]
    return p


@jit_noalloc
def _least_squares_system(
    M: FloatArray,
    res: FloatArray,
    rho: float,
    w: FloatArray,
    x: FloatArray,
    fidx: FloatArray,
    nf: int,
    Q: FloatArray,
    p: int,
    nz: int,
    C: FloatArray,
    t: FloatArray,
) -> int:
    """Step 2a: the least-squares form :math:`\\min_z \\|C z - t\\|` of the subproblem on the face.

    .. math::

        C = \\begin{bmatrix} M_F Z \\\\ \\sqrt{\\rho W_F} \\, Z \\end{bmatrix}, \\qquad
        t = -\\begin{bmatrix} M x - r \\\\ \\sqrt{\\rho W_F} \\, x_F \\end{bmatrix},

    so that :math:`C^T C = Z^T H_{FF} Z` and :math:`C^T t = -Z^T g_F(x)`; the
    lower block is left out when :math:`\\rho = 0`.

    Args:
        M: ``(k, n)`` task matrix.
        res: ``(k,)`` the residual :math:`M x - r`.
        rho: Tikhonov weight.
        w: ``(n,)`` weights.
        x: ``(n,)`` the iterate.
        fidx: Indices of the free variables (first ``nf`` entries).
        nf: ``|F|``.
        Q: ``Q`` of :func:`_null_space_of_equalities`; ``Z`` is its columns ``p .. p + nz - 1``.
        p: Rank of :math:`A_F`.
        nz: Columns of ``Z`` (``nf - p > 0``).
        C: Receives ``C`` in its leading ``rows x nz`` block.
        t: Receives ``t`` in its first ``rows`` entries.

    Returns:
        ``rows``: ``k + nf`` if :math:`\\rho \\ne 0`, else ``k``.
    """
    k = M.shape[0]
    rows = k + (nf if rho != 0.0 else 0)
    for a in range(k):
        for c in range(nz):
            s2 = 0.0
            for j in range(nf):
                s2 += M[a, int(fidx[j])] * Q[j, p + c]
            C[a, c] = s2
        t[a] = -res[a]
    if rho != 0.0:
        for j in range(nf):
            sw = math.sqrt(rho * w[int(fidx[j])])
            for c in range(nz):
                C[k + j, c] = sw * Q[j, p + c]
            t[k + j] = -sw * x[int(fidx[j])]
    return rows


@jit_noalloc
def _least_squares_solve(
    C: FloatArray,
    t: FloatArray,
    rows: int,
    nz: int,
    perm2: FloatArray,
    rdiag2: FloatArray,
    z: FloatArray,
    yv: FloatArray,
) -> None:
    """Step 2b: a minimiser ``z`` of :math:`\\|C z - t\\|` by pivoted Householder QR.

    With :math:`C \\Pi = Q_C \\begin{bmatrix} R & S \\\\ 0 & 0 \\end{bmatrix}`, ``R``
    of rank :math:`p_2` (pivots :math:`\\le` :data:`QR_RCOND` :math:`\\max_c \\|C_{:,c}\\|_2`
    count as zero), ``z`` solves :math:`R y = (Q_C^T t)_{:p_2}` by back
    substitution, with :math:`z = \\Pi [y; 0]`: the components of dependent
    columns (directions of zero curvature) are 0, still a least-squares minimiser.

    Args:
        C: ``(rows, nz)`` leading block, overwritten by its factorisation.
        t: ``rows`` entries, overwritten by :math:`Q_C^T t`.
        rows: Rows of ``C``.
        nz: Columns of ``C``.
        perm2: Receives :math:`\\Pi` (as floats).
        rdiag2: Receives :math:`R_{cc}`.
        z: Receives ``z`` (``nz`` entries; holds the reflectors' scales until the back substitution is done).
        yv: Receives ``y``.
    """
    cmax = 0.0
    for c in range(nz):
        s2 = 0.0
        for a in range(rows):
            s2 += C[a, c] * C[a, c]
        cmax = max(cmax, s2)
    qr_tol = QR_RCOND * math.sqrt(cmax)
    p2 = _pivoted_householder_qr(C, rows, nz, qr_tol, perm2, rdiag2, z, t, True)
    for c in range(p2 - 1, -1, -1):
        s2 = t[c]
        for c2 in range(c + 1, p2):
            s2 -= C[c, c2] * yv[c2]
        yv[c] = s2 / rdiag2[c]
    for c in range(nz):
        z[c] = 0.0
    for c in range(p2):
        z[int(perm2[c])] = yv[c]


@jit_inline
def _null_space_step(Q: FloatArray, p: int, nz: int, z: FloatArray, fidx: FloatArray, nf: int, d: FloatArray) -> bool:
    """Step 2c: the step on the free variables, :math:`d_F = Z z`.

    Args:
        Q: ``Q`` of :func:`_null_space_of_equalities` (``Z = Q[:nf, p:p + nz]``).
        p: Rank of :math:`A_F`.
        nz: Columns of ``Z``.
        z: ``(nz,)`` the subproblem's solution.
        fidx: Indices of the free variables (first ``nf`` entries).
        nf: ``|F|``.
        d: ``(n,)`` receives :math:`d_F` (the fixed entries are left as they are).

    Returns:
        ``False`` at the first non-finite component (the entries before it are written), else ``True``.
    """
    for j in range(nf):
        s2 = 0.0
        for c in range(nz):
            s2 += Q[j, p + c] * z[c]
        if not math.isfinite(s2):
            return False
        d[int(fidx[j])] = s2
    return True


@jit_inline
def _ratio_test(
    fidx: FloatArray, nf: int, d: FloatArray, x: FloatArray, lb: FloatArray, ub: FloatArray
) -> tuple[float, int, float, float]:
    """Step 3: the longest feasible step :math:`\\alpha \\le 1` along ``d`` and the bound that blocks it.

    .. math::

        \\alpha = \\min\\Big(1, \\min_{i \\in F, \\, d_i < 0, \\, l_i > -\\infty} \\frac{l_i - x_i}{d_i},
        \\min_{i \\in F, \\, d_i > 0, \\, u_i < \\infty} \\frac{u_i - x_i}{d_i}\\Big),

    over the components with :math:`|d_i| >` :data:`STEP_RCOND` :math:`\\max_{j \\in F} |d_j|`
    only (smaller ones are rounding noise of the step). Ties go to the lowest index.

    Args:
        fidx: Indices of the free variables (first ``nf`` entries).
        nf: ``|F|``.
        d: ``(n,)`` the step.
        x: ``(n,)`` the iterate.
        lb: ``(n,)`` lower bounds.
        ub: ``(n,)`` upper bounds.

    Returns:
        ``(alpha, block, side, dmax)``: the step length, the blocking variable
        (``-1`` if none, then :math:`\\alpha = 1`), its bound (``-1.0`` lower,
        ``1.0`` upper, ``0.0`` none) and :math:`\\max_{j \\in F} |d_j|`.
    """
    step = 1.0
    block = -1
    side = 0.0
    dmax = 0.0
    for j in range(nf):
        dmax = max(dmax, abs(d[int(fidx[j])]))
    dtol = STEP_RCOND * dmax
    for j in range(nf):
        i = int(fidx[j])
        di = d[i]
        if abs(di) <= dtol:
            continue
        if di < 0.0 and lb[i] > -math.inf:
            a2 = (lb[i] - x[i]) / di
            if a2 < step:
                step = a2
                block = i
                side = -1.0
        elif di > 0.0 and ub[i] < math.inf:
            a2 = (ub[i] - x[i]) / di
            if a2 < step:
                step = a2
                block = i
                side = 1.0
    return step, block, side, dmax


@jit_inline
def _take_step(
    fidx: FloatArray, nf: int, step: float, d: FloatArray, x: FloatArray, lb: FloatArray, ub: FloatArray
) -> None:
    """Step 3, the move: :math:`x_F \\leftarrow \\min(\\max(x_F + \\alpha d_F, l_F), u_F)`.

    The clip only removes rounding: :math:`\\alpha` is feasible.

    Args:
        fidx: Indices of the free variables (first ``nf`` entries).
        nf: ``|F|``.
        step: :math:`\\alpha`.
        d: ``(n,)`` the step.
        x: ``(n,)`` the iterate, moved in place.
        lb: ``(n,)`` lower bounds.
        ub: ``(n,)`` upper bounds.
    """
    for j in range(nf):
        i = int(fidx[j])
        x[i] = min(max(x[i] + step * d[i], lb[i]), ub[i])


@jit_inline
def _add_bound(i: int, side: float, x: FloatArray, state: FloatArray, lb: FloatArray, ub: FloatArray) -> None:
    """Step 3, the blocking bound joins the working set: :math:`x_i` is set exactly on it, ``state[i] = side``.

    Args:
        i: The blocking variable.
        side: ``-1.0`` for its lower, ``1.0`` for its upper bound.
        x: ``(n,)`` the iterate.
        state: ``(n,)`` the working set.
        lb: ``(n,)`` lower bounds.
        ub: ``(n,)`` upper bounds.
    """
    x[i] = lb[i] if side < 0.0 else ub[i]
    state[i] = side


@jit_noalloc
def _equality_multipliers(
    Q: FloatArray,
    AT: FloatArray,
    rdiag: FloatArray,
    perm: FloatArray,
    g: FloatArray,
    fidx: FloatArray,
    nf: int,
    p: int,
    ee: FloatArray,
    mu: FloatArray,
) -> None:
    """Step 4a: the equality multipliers :math:`\\mu` at a face minimiser, from :math:`A_F^T \\mu = -g_F`.

    Through the QR of :func:`_null_space_of_equalities`: with :math:`Y = Q_{:, :p}`,

    .. math::

        R_{:p, :p} \\, (\\Pi^T \\mu)_{:p} = -Y^T g_F, \\qquad (\\Pi^T \\mu)_{p:} = 0,

    solved by back substitution (``R`` is ``rdiag`` on the diagonal and ``AT``
    above it); the multipliers of dependent rows are 0.

    Args:
        Q: ``Q`` of :func:`_null_space_of_equalities`.
        AT: The factorisation of :math:`A_F^T`.
        rdiag: :math:`R_{cc}`.
        perm: The column order :math:`\\Pi`.
        g: ``(n,)`` the gradient at the iterate.
        fidx: Indices of the free variables (first ``nf`` entries).
        nf: ``|F|``.
        p: Rank of :math:`A_F`.
        ee: ``(m,)`` scratch.
        mu: ``(m,)`` receives :math:`\\mu`.
    """
    for a in range(mu.shape[0]):
        mu[a] = 0.0
    if p > 0:
        for c in range(p):
            s2 = 0.0
            for j in range(nf):
                s2 -= Q[j, c] * g[int(fidx[j])]
            ee[c] = s2
        for c in range(p - 1, -1, -1):
            s2 = ee[c]
            for c2 in range(c + 1, p):
                s2 -= AT[c, c2] * ee[c2]
            ee[c] = s2 / rdiag[c]
        for c in range(p):
            mu[int(perm[c])] = ee[c]


@jit_inline
def _rounding_scale(M: FloatArray, r: FloatArray, rho: float, w: FloatArray, x: FloatArray, scl: FloatArray) -> None:
    """Step 4b: the rounding scale of the gradient, entry by entry.

    .. math::

        s_i = \\rho w_i |x_i| + \\sum_a |M_{ai}| \\Big(|r_a| + \\sum_j |M_{aj} x_j|\\Big),

    the size of the terms whose rounding errors :math:`g_i` carries.

    Args:
        M: ``(k, n)`` task matrix.
        r: ``(k,)`` target.
        rho: Tikhonov weight.
        w: ``(n,)`` weights.
        x: ``(n,)`` the iterate.
        scl: ``(n,)`` receives ``s``.
    """
    k, n = M.shape
    for i in range(n):
        scl[i] = rho * w[i] * abs(x[i])
    for a in range(k):
        s2 = abs(r[a])
        for j in range(n):
            s2 += abs(M[a, j] * x[j])
        for i in range(n):
            scl[i] += abs(M[a, i]) * s2


@jit_inline
def _reduced_gradient(g: FloatArray, A: FloatArray, mu: FloatArray, n: int, mult: FloatArray) -> None:
    """Step 4c: the certificate: ``mult = [mu, z]`` with the reduced gradient :math:`z = g + A^T \\mu`.

    :math:`z_F` vanishes (to rounding) at a face minimiser; :math:`z_i` on the
    working set is the multiplier of bound ``i``.

    Args:
        g: ``(n,)`` the gradient at the iterate.
        A: ``(m, n)`` equality matrix.
        mu: ``(m,)`` equality multipliers.
        n: Variables.
        mult: ``(m + n,)`` receives :math:`z` in its entries ``m ..`` and then :math:`\\mu` in its first ``m``.
    """
    m = A.shape[0]
    for i in range(n):
        s2 = g[i]
        for a in range(m):
            s2 += A[a, i] * mu[a]
        mult[m + i] = s2
    for a in range(m):
        mult[a] = mu[a]


@jit_inline
def _bound_to_release(
    state: FloatArray, A: FloatArray, mu: FloatArray, z: FloatArray, scl: FloatArray, exempt: int, n: int
) -> int:
    """Step 4d: the KKT test, and the bound to leave the working set if it fails.

    The signed multiplier of a bound in the working set is :math:`\\nu_i = z_i`
    at a lower and :math:`\\nu_i = -z_i` at an upper bound; KKT asks
    :math:`\\nu_i \\ge 0`. Bound ``i`` violates it when

    .. math::

        \\nu_i < -\\mathrm{RELEASE\\_RCOND} \\Big(s_i + \\sum_a |A_{ai} \\mu_a|\\Big),

    the right-hand side being the rounding scale of :math:`z_i`; of those the
    one with the most negative :math:`\\nu_i` is released (ties to the lowest
    index; N&W Thm. 16.5: the next step then moves it inward). Bound ``exempt``
    is not a candidate.

    Args:
        state: ``(n,)`` working set.
        A: ``(m, n)`` equality matrix.
        mu: ``(m,)`` equality multipliers.
        z: ``(n,)`` the reduced gradient.
        scl: ``(n,)`` the rounding scale of the gradient (:func:`_rounding_scale`).
        exempt: A variable not to release (``-1`` for none).
        n: Variables.

    Returns:
        The variable to release, or ``-1`` if KKT holds: the iterate is optimal.
    """
    m = A.shape[0]
    worst = 0.0
    release = -1
    for i in range(n):
        if state[i] != 0.0 and i != exempt:
            s3 = scl[i]
            for a in range(m):
                s3 += abs(A[a, i] * mu[a])
            nu = z[i] if state[i] < 0.0 else -z[i]
            if nu < -RELEASE_RCOND * s3 and nu < worst:
                worst = nu
                release = i
    return release


@jit_noalloc
def bls_solve(
    M: FloatArray,
    r: FloatArray,
    rho: float,
    w: FloatArray,
    A: FloatArray,
    b: FloatArray,
    lb: FloatArray,
    ub: FloatArray,
    x: FloatArray,
    state: FloatArray,
    mult: FloatArray,
    max_iter: int,
    ws: FloatArray,
) -> tuple[int, int]:
    """Solve the bounded least-squares problem from a feasible start (see the module docstring).

    One iteration (the numbered steps of the module docstring): the free set
    (:func:`_free_set`); 1. the null space ``Z`` of :math:`A_F`
    (:func:`_null_space_of_equalities`); 2. the step ``d`` of the
    equality-constrained subproblem (:func:`_least_squares_system`,
    :func:`_least_squares_solve`, :func:`_null_space_step`); 3. the ratio
    test (:func:`_ratio_test`), the move (:func:`_take_step`) and, if a bound
    blocks, adding it to the working set (:func:`_add_bound`); else 4. the
    multipliers (:func:`_equality_multipliers`, :func:`_reduced_gradient`) and
    the KKT test (:func:`_bound_to_release`): solved, or one bound released.

    A released bound that blocks the very next step at once (:math:`\\alpha = 0`:
    a degenerate vertex) is *exempt* from release until the iterate moves, so
    the method does not cycle between releasing and re-adding it.

    Args:
        M: ``(k, n)`` task matrix.
        r: ``(k,)`` task target.
        rho: Tikhonov weight ``>= 0``.
        w: ``(n,)`` positive weights.
        A: ``(m, n)`` equality matrix (``m`` may be 0).
        b: ``(m,)`` right-hand side.
        lb: ``(n,)`` lower bounds (``-inf`` allowed).
        ub: ``(n,)`` upper bounds (``+inf`` allowed).
        x: ``(n,)`` start on entry (clipped into the box here; with ``m > 0`` it
            must satisfy ``A x = b``), the solution on exit.
        state: ``(n,)`` working set on entry (warm start; ``-1`` at ``lb``, ``0``
            free, ``+1`` at ``ub``), the final one on exit.
        mult: ``(m + n,)`` receives ``mu`` and the reduced gradient
            ``z = g + A^T mu`` at the last multiplier check (valid when solved).
        max_iter: Iteration cap (one subproblem solve each).
        ws: Float workspace of at least :func:`workspace_size` entries.

    Returns:
        ``(status, iterations)``, status one of :data:`SOLVED`,
        :data:`MAX_ITERATIONS`, :data:`INFEASIBLE` (an empty box),
        :data:`NON_FINITE`, :data:`WORKSPACE_TOO_SMALL`.
    """
    k, n = M.shape
    m = A.shape[0]
    if ws.shape[0] < workspace_size(n, m, k) or mult.shape[0] < m + n:
        return WORKSPACE_TOO_SMALL, 0
    g, d, fidx, t, z, yv, scl, perm2, rdiag2, Q, C, AT, rdiag, beta, perm, mu, ee, res = _workspace_views(ws, n, m, k)
    if not _prepare_start(lb, ub, x, state, n, m):
        return INFEASIBLE, 0
    rank_tol = RANK_RCOND * _largest_row_norm(A, n)
    for i in range(m + n):
        mult[i] = 0.0

    it = 0
    released = -1  # the bound released by the last multiplier check
    exempt = -1  # a bound whose release was blocked by itself at once (until the iterate moves)
    while True:
        if it >= max_iter:
            return MAX_ITERATIONS, it
        it += 1
        nf = _free_set(state, n, fidx)
        # 1. Z, the null space of A_F, from the QR with column pivoting of A_F^T (nf x m).
        p = _null_space_of_equalities(A, fidx, nf, rank_tol, AT, Q, perm, rdiag, beta, t)
        # 2. The step of the equality-constrained subproblem: d = 0 on the working set, d_F = Z z with
        #    z = argmin |C z - t|, i.e. (Z^T H_FF Z) z = -Z^T g_F (d = 0 if Z is empty: the face is a point).
        _gradient(M, r, rho, w, x, res, g)
        for i in range(n):
            d[i] = 0.0
        nz = nf - p
        if nz > 0:
            rows = _least_squares_system(M, res, rho, w, x, fidx, nf, Q, p, nz, C, t)
            _least_squares_solve(C, t, rows, nz, perm2, rdiag2, z, yv)
            if not _null_space_step(Q, p, nz, z, fidx, nf, d):
                return NON_FINITE, it
        # 3. Ratio test, the (clipped) move, and the blocking bound joins the working set.
        step, block, side, dmax = _ratio_test(fidx, nf, d, x, lb, ub)
        if step > 0.0 and dmax > 0.0:
            exempt = -1
            _take_step(fidx, nf, step, d, x, lb, ub)
        if block >= 0:
            _add_bound(block, side, x, state, lb, ub)
            if block == released and step == 0.0:  # degenerate: its release gives no feasible step
                exempt = block
            released = -1
            continue
        released = -1
        # 4. A face minimiser: multipliers, the KKT test, and release the most violating bound.
        _gradient(M, r, rho, w, x, res, g)
        _equality_multipliers(Q, AT, rdiag, perm, g, fidx, nf, p, ee, mu)
        _rounding_scale(M, r, rho, w, x, scl)
        _reduced_gradient(g, A, mu, n, mult)
        release = _bound_to_release(state, A, mu, mult[m:], scl, exempt, n)
        if release < 0:
            return SOLVED, it
        state[release] = 0.0
        released = release


@jit_noalloc
def equality_residual(A: FloatArray, b: FloatArray, x: FloatArray) -> tuple[float, float]:
    """``(|A x - b|_inf, max(1, |b|_inf, max_i sum_j |A_ij x_j|))`` (the check of :mod:`ckik_qp.qp`)."""
    m, n = A.shape
    worst = 0.0
    scale = 1.0
    for a in range(m):
        s = -b[a]
        sa = 0.0
        for j in range(n):
            s += A[a, j] * x[j]
            sa += abs(A[a, j] * x[j])
        worst = max(worst, abs(s))
        scale = max(scale, abs(b[a]), sa)
    return worst, scale


@jit_noalloc
def _row_norm(A: FloatArray, a: int) -> float:
    """``|A_a|_2``, the Euclidean norm of row ``a``."""
    s = 0.0
    for j in range(A.shape[1]):
        s += A[a, j] * A[a, j]
    return math.sqrt(s)


@jit_noalloc
def _equilibrate(A: FloatArray, b: FloatArray, As: FloatArray, bs: FloatArray) -> None:
    """``As_a = A_a / 2^e_a``, ``bs_a = b_a / 2^e_a`` with ``2^e_a`` the power of two of ``|A_a|_2``.

    Dividing by a power of two is exact, so every row keeps its bits and only its
    magnitude changes: the rows of ``As`` have norms in ``[1/2, 1)`` (a zero row is copied).
    """
    m, n = A.shape
    for a in range(m):
        norm = _row_norm(A, a)
        d = math.ldexp(1.0, math.frexp(norm)[1]) if norm > 0.0 else 1.0
        for j in range(n):
            As[a, j] = A[a, j] / d
        bs[a] = b[a] / d


@jit_noalloc
def _rows_feasible(A: FloatArray, b: FloatArray, x: FloatArray) -> bool:
    """Whether ``x`` is within :data:`FEASIBILITY_RCOND` ``max(1, |x|_inf)`` of every hyperplane ``A_a x = b_a``.

    The distance to row ``a``'s hyperplane is ``|A_a x - b_a| / |A_a|_2``; a zero row needs ``b_a = 0``.
    """
    m, n = A.shape
    xscale = 1.0
    for j in range(n):
        xscale = max(xscale, abs(x[j]))
    for a in range(m):
        s = -b[a]
        for j in range(n):
            s += A[a, j] * x[j]
        norm = _row_norm(A, a)
        if not abs(s) <= FEASIBILITY_RCOND * xscale * (norm if norm > 0.0 else 1.0):
            return False
    return True


@jit_noalloc
def _phase1(
    A: FloatArray,
    b: FloatArray,
    lb: FloatArray,
    ub: FloatArray,
    x: FloatArray,
    mult: FloatArray,
    max_iter: int,
    ws: FloatArray,
    n: int,
) -> tuple[int, int]:
    """Phase 1 of :func:`bls_solve_any_start`: a point of the box on :math:`A x = b`, if there is one.

    :func:`bls_solve` on the row-equilibrated problem

    .. math::

        \\min_x \\tfrac12 \\sum_a \\Big(\\frac{A_a x - b_a}{2^{e_a}}\\Big)^2
        \\quad \\text{s.t.} \\quad l \\le x \\le u, \\qquad
        2^{e_a - 1} \\le \\|A_a\\|_2 < 2^{e_a}

    (``rho = 0``, ``w = 1``, no equalities, a cold working set) from the clipped
    ``x``. Each term is, within a factor of 4, the squared distance of ``x`` to the
    hyperplane of row ``a``, so rows of very different norms weigh alike: on the
    plain :math:`\\|A x - b\\|^2`, a row a million times smaller than another has
    a gradient below the release threshold the large row sets, and phase 1
    stopped short of it. Scaling by powers of two (:func:`_equilibrate`) is exact,
    so each row keeps its bits. The point is feasible if every distance
    :math:`|A_a x - b_a| / \\|A_a\\|_2` is at most :data:`FEASIBILITY_RCOND`
    :math:`\\max(1, \\|x\\|_\\infty)`.

    Args:
        A: ``(m, n)`` equality matrix.
        b: ``(m,)`` right-hand side.
        lb: ``(n,)`` lower bounds.
        ub: ``(n,)`` upper bounds.
        x: ``(n,)`` start on entry, the phase-1 point on exit.
        mult: ``(n,)`` receives phase 1's reduced gradient.
        max_iter: Iteration cap.
        ws: Float workspace of ``2 n + m n + m +`` :func:`workspace_size` ``(n, 0, m)`` entries.
        n: Variables.

    Returns:
        ``(status, iterations)``: :data:`SOLVED` for a feasible point,
        :data:`INFEASIBLE` if a distance is too large, else :func:`bls_solve`'s status.
    """
    m = A.shape[0]
    ones = ws[0:n]
    st1 = ws[n : 2 * n]
    for i in range(n):
        ones[i] = 1.0
        st1[i] = 0.0
    As = ws[2 * n : 2 * n + m * n].reshape(m, n)
    bs = ws[2 * n + m * n : 2 * n + m * n + m]
    _equilibrate(A, b, As, bs)
    rest = ws[2 * n + m * n + m :]
    none = rest[0:0].reshape(0, n)
    st, it1 = bls_solve(As, bs, 0.0, ones, none, rest[0:0], lb, ub, x, st1, mult, max_iter, rest)
    if st != SOLVED:
        return st, it1
    if not _rows_feasible(A, b, x):
        return INFEASIBLE, it1
    return SOLVED, it1


@jit_noalloc
def bls_solve_any_start(
    M: FloatArray,
    r: FloatArray,
    rho: float,
    w: FloatArray,
    A: FloatArray,
    b: FloatArray,
    lb: FloatArray,
    ub: FloatArray,
    x: FloatArray,
    state: FloatArray,
    mult: FloatArray,
    max_iter: int,
    ws: FloatArray,
) -> tuple[int, int]:
    """:func:`bls_solve` from any start: with equalities, phase 1 finds a feasible point first.

    Phase 1 (:func:`_phase1`) minimises the squared distances to the equalities' hyperplanes over
    the box from the clipped ``x`` (same method, ``rho = 0``, cold working set); if a distance exceeds
    :data:`FEASIBILITY_RCOND` ``max(1, |x|_inf)`` the problem is reported
    :data:`INFEASIBLE` (``x`` is then the phase-1 point). Otherwise phase 2 is
    :func:`bls_solve` from that point with the warm ``state``. The iteration
    count is the sum of both phases. ``ws`` needs :func:`any_start_workspace_size`
    entries.
    """
    k, n = M.shape
    m = A.shape[0]
    if ws.shape[0] < any_start_workspace_size(n, m, k):
        return WORKSPACE_TOO_SMALL, 0
    rest = ws[2 * n :]
    if m == 0:
        return bls_solve(M, r, rho, w, A, b, lb, ub, x, state, mult, max_iter, rest)
    st, it1 = _phase1(A, b, lb, ub, x, mult[m:], max_iter, ws, n)
    if st != SOLVED:
        return st, it1
    st, it2 = bls_solve(M, r, rho, w, A, b, lb, ub, x, state, mult, max(max_iter - it1, 1), rest)
    return st, it1 + it2


# --------------------------------------------------------------------------- Python entry point
@dataclass(frozen=True)
class BLSResult:
    """Result of :func:`solve_bls`.

    Attributes:
        x: ``(n,)`` solution (the last iterate when not solved).
        status: Kernel status code (:data:`SOLVED`, ...).
        text: Its text (:data:`STATUS_TEXT`).
        iterations: Subproblem solves (both phases).
        working_set: ``(n,)`` ``-1`` at the lower bound, ``0`` free, ``+1`` at the upper bound.
        mu: ``(m,)`` equality multipliers (``g + A^T mu`` vanishes on the free variables).
        reduced_gradient: ``(n,)`` ``z = g(x) + A^T mu``: ``>= 0`` at lower, ``<= 0`` at upper bounds.
    """

    x: FloatArray
    status: int
    text: str
    iterations: int
    working_set: FloatArray
    mu: FloatArray
    reduced_gradient: FloatArray

    @property
    def solved(self) -> bool:
        """Whether the status is :data:`SOLVED`."""
        return self.status == SOLVED


def _vector(name: str, value: ArrayLike, n: int) -> FloatArray:
    arr = np.ascontiguousarray(value, dtype=float)
    if arr.shape != (n,):
        raise InvalidInput(name, getattr(value, "shape", value), f"an array of shape ({n},)")
    return arr


def solve_bls(
    M: ArrayLike,
    r: ArrayLike,
    rho: float,
    lb: ArrayLike,
    ub: ArrayLike,
    A: ArrayLike | None = None,
    b: ArrayLike | None = None,
    w: ArrayLike | None = None,
    *,
    x0: ArrayLike | None = None,
    working_set: ArrayLike | None = None,
    feasible_start: bool = False,
    max_iterations: int | None = None,
) -> BLSResult:
    """Solve ``min 1/2 ||M x - r||^2 + rho/2 sum w_i x_i^2`` s.t. ``A x = b``, ``lb <= x <= ub``.

    Args:
        M: ``(k, n)`` task matrix.
        r: ``(k,)`` target.
        rho: ``>= 0``.
        lb: ``(n,)`` lower bounds.
        ub: ``(n,)`` upper bounds.
        A: ``(m, n)`` equality matrix or ``None``.
        b: ``(m,)`` right-hand side (with ``A``).
        w: ``(n,)`` positive weights (all 1 when ``None``).
        x0: Start (default 0); clipped into the box.
        working_set: Warm working set (``-1/0/+1`` per variable; default all free).
        feasible_start: ``x0`` already satisfies ``A x0 = b``: skip phase 1.
        max_iterations: Cap (default :func:`default_max_iterations`).

    Raises:
        InvalidInput: for arrays of the wrong shape or a negative ``rho``.
    """
    Mm = np.ascontiguousarray(M, dtype=float)
    if Mm.ndim != 2:
        raise InvalidInput("M", getattr(M, "shape", M), "a 2-d array (k, n)")
    k, n = Mm.shape
    rv = _vector("r", r, k)
    if not rho >= 0.0:
        raise InvalidInput("rho", rho, "a real number >= 0")
    lbv, ubv = _vector("lb", lb, n), _vector("ub", ub, n)
    if A is None:
        Am, bv = np.empty((0, n)), np.empty(0)
    else:
        Am = np.ascontiguousarray(A, dtype=float).reshape(-1, n) if np.size(A) else np.empty((0, n))
        bv = _vector("b", b if b is not None else np.zeros(0), Am.shape[0])
    m = Am.shape[0]
    wv = np.ones(n) if w is None else _vector("w", w, n)
    x = np.zeros(n) if x0 is None else _vector("x0", x0, n).copy()
    state = np.zeros(n) if working_set is None else _vector("working_set", working_set, n).copy()
    mult = np.zeros(m + n)
    cap = default_max_iterations(n, m) if max_iterations is None else int(max_iterations)
    if feasible_start:
        ws = np.empty(workspace_size(n, m, k))
        status, its = bls_solve(Mm, rv, float(rho), wv, Am, bv, lbv, ubv, x, state, mult, cap, ws)
    else:
        ws = np.empty(any_start_workspace_size(n, m, k))
        status, its = bls_solve_any_start(Mm, rv, float(rho), wv, Am, bv, lbv, ubv, x, state, mult, cap, ws)
    return BLSResult(x, int(status), STATUS_TEXT[status], int(its), state, mult[:m].copy(), mult[m:].copy())


__all__ = [
    "INACCURATE",
    "INFEASIBLE",
    "MAX_ITERATIONS",
    "NON_FINITE",
    "SOLVED",
    "STATUS_TEXT",
    "WORKSPACE_TOO_SMALL",
    "BLSResult",
    "any_start_workspace_size",
    "bls_solve",
    "bls_solve_any_start",
    "default_max_iterations",
    "equality_residual",
    "solve_bls",
    "workspace_size",
]
