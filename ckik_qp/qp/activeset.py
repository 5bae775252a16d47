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
:math:`\\min \\tfrac12 \\|A x - b\\|^2` over the box by the same method, ``rho = 0``;
N&W Sec. 16.5, "Initial working set") and reports :data:`INFEASIBLE` if its
residual exceeds :data:`FEASIBILITY_RCOND` times
:math:`\\max(1, |b|_\\infty, \\max_i \\sum_j |A_{ij} x_j|)`.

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

from ckik_qp.compiled.jit import jit, jit_inline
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
#: Phase 1 accepts a point whose equality residual is at most this times the equality scale.
FEASIBILITY_RCOND = 1e-10


@jit
def default_max_iterations(n: int, m: int) -> int:
    """The iteration cap used when none is given: ``5 (n + m) + 10``."""
    return 5 * (n + m) + 10


@jit
def workspace_size(n: int, m: int, k: int) -> int:
    """Float workspace entries :func:`bls_solve` needs (``n`` variables, ``m`` equalities, ``k`` rows of ``M``)."""
    return 9 * n + 2 * k + 2 * n * n + k * n + n * m + 5 * m


@jit
def any_start_workspace_size(n: int, m: int, k: int) -> int:
    """Float workspace entries :func:`bls_solve_any_start` needs."""
    return max(workspace_size(n, m, k), workspace_size(n, 0, m)) + 2 * n


@jit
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


@jit_inline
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


@jit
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
    o = 0
    g = ws[o : o + n]
    o += n
    d = ws[o : o + n]
    o += n
    fidx = ws[o : o + n]  # global indices of the free variables (stored as floats)
    o += n
    t = ws[o : o + k + n]
    o += k + n
    z = ws[o : o + n]
    o += n
    yv = ws[o : o + n]
    o += n
    scl = ws[o : o + n]
    o += n
    perm2 = ws[o : o + n]
    o += n
    rdiag2 = ws[o : o + n]
    o += n
    Q = ws[o : o + n * n].reshape(n, n)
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
    mu = ws[o : o + m]
    o += m
    ee = ws[o : o + m]
    o += m
    res = ws[o : o + k]

    # Start: clip, apply / check the warm working set.
    for i in range(n):
        if not lb[i] <= ub[i]:
            return INFEASIBLE, 0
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
    ascale = 0.0
    for a in range(m):
        s2 = 0.0
        for j in range(n):
            s2 += A[a, j] * A[a, j]
        ascale = max(ascale, math.sqrt(s2))
    rank_tol = RANK_RCOND * ascale
    for a in range(m):
        mult[a] = 0.0
    for i in range(n):
        mult[m + i] = 0.0

    it = 0
    released = -1  # the bound released by the last multiplier check
    exempt = -1  # a bound whose release was blocked by itself at once (until the iterate moves)
    while True:
        if it >= max_iter:
            return MAX_ITERATIONS, it
        it += 1
        nf = 0
        for i in range(n):
            if state[i] == 0.0:
                fidx[nf] = i
                nf += 1
        # 1. QR with column pivoting of A_F^T (nf x m).
        for j in range(nf):
            i = int(fidx[j])
            for a in range(m):
                AT[j, a] = A[a, i]
        p = _pivoted_householder_qr(AT, nf, m, rank_tol, perm, rdiag, beta, t, False)
        # Explicit Q = H_0 ... H_{p-1} (nf x nf).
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
        nz = nf - p
        # 2. The step d_F = Z z of the equality-constrained subproblem, as the least-squares problem
        #    min |C z - t|, C = [M_F Z; sqrt(rho w_F) Z], t = -[M x - r; sqrt(rho w_F) x_F].
        _gradient(M, r, rho, w, x, res, g)
        for i in range(n):
            d[i] = 0.0
        if nz > 0:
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
            cmax = 0.0
            for c in range(nz):
                s2 = 0.0
                for a in range(rows):
                    s2 += C[a, c] * C[a, c]
                cmax = max(cmax, s2)
            qr_tol = QR_RCOND * math.sqrt(cmax)
            # z holds the reflectors' scales here; it is written only after the back substitution.
            p2 = _pivoted_householder_qr(C, rows, nz, qr_tol, perm2, rdiag2, z, t, True)
            # R z' = (Q_C^T t)[:p2] (dependent columns of C get 0: a least-squares minimiser all the same).
            for c in range(p2 - 1, -1, -1):
                s2 = t[c]
                for c2 in range(c + 1, p2):
                    s2 -= C[c, c2] * yv[c2]
                yv[c] = s2 / rdiag2[c]
            for c in range(nz):
                z[c] = 0.0
            for c in range(p2):
                z[int(perm2[c])] = yv[c]
            for j in range(nf):
                s2 = 0.0
                for c in range(nz):
                    s2 += Q[j, p + c] * z[c]
                if not math.isfinite(s2):
                    return NON_FINITE, it
                d[int(fidx[j])] = s2
        # 3. Ratio test (components at the rounding level of the step do not block).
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
        if step > 0.0 and dmax > 0.0:
            exempt = -1
            for j in range(nf):
                i = int(fidx[j])
                x[i] = min(max(x[i] + step * d[i], lb[i]), ub[i])
        if block >= 0:
            x[block] = lb[block] if side < 0.0 else ub[block]
            state[block] = side
            if block == released and step == 0.0:  # degenerate: its release gives no feasible step
                exempt = block
            released = -1
            continue
        released = -1
        # 4. Multipliers at the face minimiser.
        _gradient(M, r, rho, w, x, res, g)
        for a in range(m):
            mu[a] = 0.0
        if p > 0:
            for c in range(p):
                s2 = 0.0
                for j in range(nf):
                    s2 -= Q[j, c] * g[int(fidx[j])]
                ee[c] = s2
            for c in range(p - 1, -1, -1):  # R nu' = -Y^T g_F, R upper triangular (rdiag, AT above the diagonal)
                s2 = ee[c]
                for c2 in range(c + 1, p):
                    s2 -= AT[c, c2] * ee[c2]
                ee[c] = s2 / rdiag[c]
            for c in range(p):
                mu[int(perm[c])] = ee[c]
        # Rounding scale of each reduced gradient entry.
        for i in range(n):
            scl[i] = rho * w[i] * abs(x[i])
        for a in range(k):
            s2 = abs(r[a])
            for j in range(n):
                s2 += abs(M[a, j] * x[j])
            for i in range(n):
                scl[i] += abs(M[a, i]) * s2
        worst = 0.0
        release = -1
        for i in range(n):
            s2 = g[i]
            s3 = scl[i]
            for a in range(m):
                s2 += A[a, i] * mu[a]
                s3 += abs(A[a, i] * mu[a])
            mult[m + i] = s2
            if state[i] != 0.0 and i != exempt:
                nu = s2 if state[i] < 0.0 else -s2
                if nu < -RELEASE_RCOND * s3 and nu < worst:
                    worst = nu
                    release = i
        for a in range(m):
            mult[a] = mu[a]
        if release < 0:
            return SOLVED, it
        state[release] = 0.0
        released = release


@jit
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


@jit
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

    Phase 1 minimises ``1/2 ||A x - b||^2`` over the box from the clipped ``x``
    (same method, ``rho = 0``, cold working set); if its residual exceeds
    :data:`FEASIBILITY_RCOND` times the equality scale the problem is reported
    :data:`INFEASIBLE` (``x`` is then the phase-1 point). Otherwise phase 2 is
    :func:`bls_solve` from that point with the warm ``state``. The iteration
    count is the sum of both phases. ``ws`` needs :func:`any_start_workspace_size`
    entries.
    """
    k, n = M.shape
    m = A.shape[0]
    if ws.shape[0] < any_start_workspace_size(n, m, k):
        return WORKSPACE_TOO_SMALL, 0
    if m == 0:
        return bls_solve(M, r, rho, w, A, b, lb, ub, x, state, mult, max_iter, ws[2 * n :])
    ones = ws[0:n]
    st1 = ws[n : 2 * n]
    for i in range(n):
        ones[i] = 1.0
        st1[i] = 0.0
    rest = ws[2 * n :]
    none = rest[0:0].reshape(0, n)
    st, it1 = bls_solve(A, b, 0.0, ones, none, rest[0:0], lb, ub, x, st1, mult[m:], max_iter, rest)
    if st != SOLVED:
        return st, it1
    resid, scale = equality_residual(A, b, x)
    if resid > FEASIBILITY_RCOND * scale:
        return INFEASIBLE, it1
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
