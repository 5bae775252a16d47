"""Compiled SNS step: saturation in the null space with task scaling.

The scalar-loop twin of ``reference_step`` in ``tests/reference/sns.py`` (the numpy
reference; see that module and ``docs/strategies.md`` for the algorithm of
F. Flacco, A. De Luca, O. Khatib, IEEE T-RO 31(3), 2015). Same formulas, same
order of decisions: the safe box, the saturation order (the most critical joint
first), the task scaling factor, the ``per_task`` / ``inherited`` saturation
option, the damping of eq. (11) and the rank / reachability / violation
tolerances, which are defined here and re-exported by ``solvers.sns``.

What differs is only how the small dense pieces are computed:

* the SVD of a task Jacobian on the remaining motions, ``J_k Z_bar`` (``3 x r``),
  and of ``Z[sat]`` is a one-sided (Hestenes) Jacobi SVD in scalar loops
  (:func:`small_svd`) instead of LAPACK: it orthogonalises the ``min(3, r)``
  shorter vectors by plane rotations, which gives the same ``min(3, r)``
  singular values and singular vectors as LAPACK to rounding;
* the orthonormal bases of a complement (the null space ``P_1 = Z Z^T`` of the
  position task, ``Z_bar`` after removing the directions that move a saturated
  joint) come from Householder reflections (:func:`complement_inplace`) instead
  of the trailing rows of LAPACK's full ``V^T``. The basis differs by a rotation
  inside the same subspace, which changes no result: every quantity SNS uses is
  a projector or a product ``Z_bar (J_k Z_bar)^#`` that does not depend on the
  basis chosen.

Both compute the same numbers up to rounding (a few ulps times the condition of
``J_k Z_bar``), except where one of SNS's exact tests (inside the box, a feasible
scale) is decided by rounding noise, e.g. a joint on a zero-width side of its box
moved by ~1e-17; there each implementation follows its own rounding
(``docs/strategies.md``, "Compiled kernels"; ``tests/test_sns.py`` checks both
cases). With numba a step costs 5-10 microseconds; without it
(``CKIK_NO_NUMBA=1``) it runs as plain Python, with the same numbers.

Every kernel takes its scratch from a float workspace ``ws`` (no allocation):
:func:`sns_velocity` needs :func:`sns_workspace_size` entries, which
:func:`ckik_qp.compiled.workspace.workspace` provides.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ckik_qp.compiled.jit import jit_noalloc
from ckik_qp.validation import FloatArray

#: Singular values of a task Jacobian (projected or not) at or below this fraction
#: of ``|J_k|_F`` count as zero: for the rank test, the pseudoinverses with damping
#: 0 and the null-space bases (the cut-off of the project's Moore-Penrose branch).
RANK_RTOL = 1e-6
#: A saturated joint whose row of the current null-space basis has a norm at or
#: below this (dimensionless, the basis is orthonormal) cannot be moved by the task
#: without disturbing higher tasks; the pass then stops as in the rank test.
REACH_TOL = 1e-9
#: A joint counts as violating the box only beyond ``VIOLATION_RTOL * qd_max``
#: (rounding of the solve); smaller excesses are removed by the final clip.
VIOLATION_RTOL = 1e-12
#: Passes of :func:`safe_bounds` before a bound that still rounds outside is set to 0.
SAFE_BOUND_PASSES = 60
#: One-sided Jacobi: two vectors count as orthogonal when
#: ``|x . y| <= JACOBI_TOL |x| |y|`` (about 5 ulps).
JACOBI_TOL = 1e-15
#: One-sided Jacobi: a rotation of a row whose squared norm is at or below this fraction
#: of the other's (a norm below 1e-16 of it: rounding) does not by itself call for another
#: sweep; a row parallel to another to rounding only shrinks by ~eps per rotation.
JACOBI_NEGLIGIBLE = 1e-32
#: One-sided Jacobi: at most this many sweeps (it converges quadratically, in
#: about 5 sweeps for 3 vectors).
JACOBI_SWEEPS = 60


@jit_noalloc
def sns_workspace_size(n: int) -> int:
    """Float workspace entries :func:`sns_velocity` needs for ``n`` variables."""
    return 8 * n * n + 18 * n + 6


@jit_noalloc
def spacing(x: float) -> float:
    """``np.spacing(x)``: the distance from ``x`` to the next float away from 0."""
    if x >= 0.0:
        return float(np.nextafter(x, np.inf) - x)
    return float(np.nextafter(x, -np.inf) - x)


@jit_noalloc
def safe_bounds(
    q: FloatArray, lower: FloatArray, upper: FloatArray, qd_max: FloatArray, dt: float, lo: FloatArray, hi: FloatArray
) -> None:
    """The velocity box of ``StepProblem.step_bounds`` pulled inward against rounding.

    .. math:: \\max(-\\dot q_{max}, (q_{min} - q)/\\Delta t) \\le \\dot q
              \\le \\min(\\dot q_{max}, (q_{max} - q)/\\Delta t)

    then every bound with ``q + dt * bound`` outside the limits is moved inward
    by twice its excess plus one spacing (never past 0), as ``safe_step_bounds``
    of the numpy oracle (``tests/reference/sns.py``) does joint by joint. ``q`` must be within its limits.
    Writes ``lo`` and ``hi`` (mm/s, rad/s).
    """
    for i in range(q.shape[0]):
        low = max(-qd_max[i], (lower[i] - q[i]) / dt)
        high = min(qd_max[i], (upper[i] - q[i]) / dt)
        ok_hi = False
        for _ in range(SAFE_BOUND_PASSES):
            if not q[i] + dt * high > upper[i]:
                ok_hi = True
                break
            excess = q[i] + dt * high - upper[i]
            high = max(high - 2.0 * excess / dt - spacing(high), 0.0)
        if not ok_hi and q[i] + dt * high > upper[i]:
            high = 0.0
        ok_lo = False
        for _ in range(SAFE_BOUND_PASSES):
            if not q[i] + dt * low < lower[i]:
                ok_lo = True
                break
            excess = lower[i] - (q[i] + dt * low)
            low = min(low + 2.0 * excess / dt + spacing(-low), 0.0)
        if not ok_lo and q[i] + dt * low < lower[i]:
            low = 0.0
        lo[i] = low
        hi[i] = high


@jit_noalloc
def rotate_rows(X: FloatArray, k: int, L: int, V: FloatArray) -> None:
    """One-sided Jacobi: make rows ``0..k-1`` of ``X[:, :L]`` mutually orthogonal.

    Plane rotations of pairs of rows (Hestenes), sweeping until no pair is
    rotated. ``V[:k, :k]`` receives the accumulated orthogonal matrix, so that
    ``X_out = V^T X_in``.
    """
    for i in range(k):
        for j in range(k):
            V[i, j] = 0.0
        V[i, i] = 1.0
    for _ in range(JACOBI_SWEEPS):
        rotated = False
        for p in range(k - 1):
            for r in range(p + 1, k):
                alpha = 0.0
                beta = 0.0
                gamma = 0.0
                for col in range(L):
                    xp = X[p, col]
                    xr = X[r, col]
                    alpha += xp * xp
                    beta += xr * xr
                    gamma += xp * xr
                if abs(gamma) <= JACOBI_TOL * math.sqrt(alpha) * math.sqrt(beta):
                    continue  # orthogonal to working precision
                if min(alpha, beta) > JACOBI_NEGLIGIBLE * max(alpha, beta):
                    rotated = True  # (a rotation of a negligible row alone asks for no further sweep)
                # tan of the rotation angle: the smaller root of t^2 + 2 zeta t - 1 = 0.
                diff = beta - alpha
                if abs(diff) > 1e150 * abs(gamma):  # zeta^2 would overflow: t = 1/(2 zeta) to rounding
                    t = gamma / diff
                else:
                    zeta = diff / (2.0 * gamma)
                    t = 1.0 / (abs(zeta) + math.sqrt(1.0 + zeta * zeta))
                    if zeta < 0.0:
                        t = -t
                c = 1.0 / math.sqrt(1.0 + t * t)
                s = c * t
                for col in range(L):
                    xp = X[p, col]
                    xr = X[r, col]
                    X[p, col] = c * xp - s * xr
                    X[r, col] = s * xp + c * xr
                for col in range(k):
                    vp = V[col, p]
                    vr = V[col, r]
                    V[col, p] = c * vp - s * vr
                    V[col, r] = s * vp + c * vr
        if not rotated:
            break


@jit_noalloc
def small_svd(
    A: FloatArray,
    m: int,
    r: int,
    sig: FloatArray,
    U: FloatArray,
    Vr: FloatArray,
    X: FloatArray,
    V: FloatArray,
) -> int:
    """Thin SVD of ``A[:m, :r]`` by one-sided Jacobi; returns ``p = min(m, r)``.

    .. math:: A = \\sum_{k<p} U_{:,k}\\, \\sigma_k\\, V_{r,k,:}

    Writes the singular values ``sig[:p]`` (unordered, >= 0), the left singular
    vectors as the columns ``U[:m, :p]`` and the right singular vectors as the
    rows ``Vr[:p, :r]``; a zero singular value gets zero vectors on the side that
    is normalised. The ``p`` shorter vectors are orthogonalised (the rows of
    ``A`` when ``r >= m``, its columns otherwise), so exactly ``min(m, r)``
    singular values come out, as from LAPACK. ``X`` and ``V`` are scratch of at
    least ``p x max(m, r)`` and ``p x p``.
    """
    if r >= m:
        for i in range(m):
            for col in range(r):
                X[i, col] = A[i, col]
        rotate_rows(X, m, r, V)
        for k in range(m):
            s2 = 0.0
            for col in range(r):
                s2 += X[k, col] * X[k, col]
            s = math.sqrt(s2)
            sig[k] = s
            for col in range(r):
                Vr[k, col] = X[k, col] / s if s > 0.0 else 0.0
            for i in range(m):
                U[i, k] = V[i, k]
        return m
    for col in range(r):
        for i in range(m):
            X[col, i] = A[i, col]
    rotate_rows(X, r, m, V)
    for k in range(r):
        s2 = 0.0
        for i in range(m):
            s2 += X[k, i] * X[k, i]
        s = math.sqrt(s2)
        sig[k] = s
        for i in range(m):
            U[i, k] = X[k, i] / s if s > 0.0 else 0.0
        for col in range(r):
            Vr[k, col] = V[col, k]
    return r


@jit_noalloc
def complement_inplace(
    M: FloatArray, rows: int, L: int, vecs: FloatArray, cnt: int, W: FloatArray, u: FloatArray
) -> int:
    """Replace ``M[:rows, :L]`` by ``M Y``, ``Y`` an orthonormal basis of the complement of ``vecs``.

    ``vecs[:cnt, :L]`` holds ``cnt`` linearly independent rows (e.g. orthonormal
    singular vectors, or one row ``c``). With the Householder QR
    ``vecs^T = Q R``, ``Y = Q[:, cnt:]`` spans the vectors orthogonal to every
    row of ``vecs``; ``M Q`` is formed by applying the reflections from the right
    and its first ``cnt`` columns are dropped. Returns ``L - cnt``, the new
    column count. ``W`` (``L x cnt``) and ``u`` (``L``) are scratch.
    """
    for col in range(L):
        for k in range(cnt):
            W[col, k] = vecs[k, col]
    for k in range(cnt):
        nx2 = 0.0
        for col in range(k, L):
            nx2 += W[col, k] * W[col, k]
        nx = math.sqrt(nx2)
        if nx == 0.0:
            continue
        alpha = -nx if W[k, k] >= 0.0 else nx
        for col in range(k, L):
            u[col] = W[col, k]
        u[k] -= alpha
        beta = 0.0
        for col in range(k, L):
            beta += u[col] * u[col]
        if beta == 0.0:
            continue
        for j in range(k, cnt):
            d = 0.0
            for col in range(k, L):
                d += u[col] * W[col, j]
            f = 2.0 * d / beta
            for col in range(k, L):
                W[col, j] -= f * u[col]
        for i in range(rows):
            d = 0.0
            for col in range(k, L):
                d += M[i, col] * u[col]
            f = 2.0 * d / beta
            for col in range(k, L):
                M[i, col] -= f * u[col]
    for i in range(rows):
        for col in range(L - cnt):
            M[i, col] = M[i, col + cnt]
    return L - cnt


@jit_noalloc
def _select_free(Zbar: FloatArray, sat: FloatArray) -> int:
    """``Zbar = I[:, ~sat]`` (the first task's basis); returns its column count."""
    n = sat.shape[0]
    r = 0
    for i in range(n):
        for c in range(n):
            Zbar[i, c] = 0.0
    for i in range(n):
        if sat[i] == 0.0:
            Zbar[i, r] = 1.0
            r += 1
    return r


@jit_noalloc
def _task_solve(
    Zbar: FloatArray,
    r: int,
    p: int,
    U: FloatArray,
    Vr: FloatArray,
    gain: FloatArray,
    rhs: FloatArray,
    y: FloatArray,
    out: FloatArray,
) -> None:
    """``out = Zbar (J_k Zbar)^# rhs = Zbar V diag(gain) U^T rhs`` (``y`` is scratch, ``r``)."""
    n = Zbar.shape[0]
    for c in range(r):
        y[c] = 0.0
    for k in range(p):
        coef = 0.0
        for i in range(3):
            coef += U[i, k] * rhs[i]
        coef *= gain[k]
        for c in range(r):
            y[c] += Vr[k, c] * coef
    for i in range(n):
        s = 0.0
        for c in range(r):
            s += Zbar[i, c] * y[c]
        out[i] = s


@jit_noalloc
def _pass_scratch(ws: FloatArray, n: int) -> tuple[FloatArray, ...]:
    """Carve :func:`sns_pass`'s scratch arrays out of ``ws`` (views, no allocation).

    ``7 n^2 + 13 n + 6`` entries, in this order: the ``n``-vectors ``sat, qN, qt,
    a, b, qd, best_a, best_b, best_sat, smax, y, u, sig``, the 3-vectors ``rhs,
    gain`` and the ``n x n`` matrices ``Zbar, A, X, V, U, Vr, W``
    (:func:`sns_workspace_size` adds the ``n^2 + 5 n`` of :func:`sns_velocity`).

    Args:
        ws: Workspace of at least ``7 n^2 + 13 n + 6`` entries.
        n: Number of variables.

    Returns:
        The 22 arrays in the order above.
    """
    o = 0
    sat = ws[o : o + n]
    o += n
    qN = ws[o : o + n]
    o += n
    qt = ws[o : o + n]
    o += n
    a = ws[o : o + n]
    o += n
    b = ws[o : o + n]
    o += n
    qd = ws[o : o + n]
    o += n
    best_a = ws[o : o + n]
    o += n
    best_b = ws[o : o + n]
    o += n
    best_sat = ws[o : o + n]
    o += n
    smax = ws[o : o + n]
    o += n
    y = ws[o : o + n]
    o += n
    u = ws[o : o + n]
    o += n
    sig = ws[o : o + n]
    o += n
    rhs = ws[o : o + 3]
    o += 3
    gain = ws[o : o + 3]
    o += 3
    Zbar = ws[o : o + n * n].reshape(n, n)
    o += n * n
    A = ws[o : o + n * n].reshape(n, n)
    o += n * n
    X = ws[o : o + n * n].reshape(n, n)
    o += n * n
    V = ws[o : o + n * n].reshape(n, n)
    o += n * n
    U = ws[o : o + n * n].reshape(n, n)
    o += n * n
    Vr = ws[o : o + n * n].reshape(n, n)
    o += n * n
    W = ws[o : o + n * n].reshape(n, n)
    return sat, qN, qt, a, b, qd, best_a, best_b, best_sat, smax, y, u, sig, rhs, gain, Zbar, A, X, V, U, Vr, W


@jit_noalloc
def _rank_cutoff(J: FloatArray, r0: int, m: int) -> float:
    """The rank cut-off of the task: ``RANK_RTOL`` times the Frobenius norm of ``J_k``.

    .. math:: \\epsilon_k = \\mathrm{RANK\\_RTOL}\\, \\|J_k\\|_F,
              \\qquad J_k = J[r_0 : r_0 + m, :]

    Singular values of ``J_k Z_bar`` at or below it count as zero (rank test,
    undamped pseudoinverse, null-space basis).

    Args:
        J: ``(6, n)`` Jacobian.
        r0: First row of the task.
        m: Rows of the task (3).

    Returns:
        The cut-off ``epsilon_k``.
    """
    n = J.shape[1]
    nrm2 = 0.0
    for i in range(m):
        for c in range(n):
            nrm2 += J[r0 + i, c] * J[r0 + i, c]
    return RANK_RTOL * math.sqrt(nrm2)


@jit_noalloc
def _start_saturation(fixed: FloatArray, qd_prev: FloatArray, sat: FloatArray, qN: FloatArray, qt: FloatArray) -> bool:
    """Step 1: the initial saturated set ``S`` (``W_k = I`` but for the ``fixed`` joints).

    .. math:: S = \\{i : \\mathrm{fixed}_i\\},\\qquad
              \\dot q_{N,i} = \\dot q_{k-1,i}\\ (i \\in S),\\ 0\\ (i \\notin S),\\qquad
              \\tilde{\\dot q} = \\dot q_{k-1}

    Args:
        fixed: Joints kept at ``qd_prev`` from the start (1.0/0.0 flags).
        qd_prev: ``qd_{k-1}``, the velocity of the higher tasks.
        sat: Receives the flags of ``S``.
        qN: Receives the saturated velocities.
        qt: Receives ``q_tilde``.

    Returns:
        Whether ``S`` is non-empty.
    """
    any_sat = False
    for i in range(sat.shape[0]):
        sat[i] = fixed[i]
        qN[i] = qd_prev[i] if fixed[i] != 0.0 else 0.0
        qt[i] = qd_prev[i]
        if fixed[i] != 0.0:
            any_sat = True
    return any_sat


@jit_noalloc
def _copy_basis(Z: FloatArray, rz: int, Zbar: FloatArray) -> int:
    """``Zbar[:, :rz] = Z[:, :rz]``: ``P_bar = P_{k-1}`` when nothing is saturated.

    Returns:
        The column count ``rz`` of ``Zbar``.
    """
    for i in range(Zbar.shape[0]):
        for c in range(rz):
            Zbar[i, c] = Z[i, c]
    return rz


@jit_noalloc
def _exclude_saturated(
    Z: FloatArray,
    rz: int,
    sat: FloatArray,
    Zbar: FloatArray,
    A: FloatArray,
    sig: FloatArray,
    U: FloatArray,
    Vr: FloatArray,
    X: FloatArray,
    V: FloatArray,
    W: FloatArray,
    u: FloatArray,
) -> int:
    """Step 2, projection of a lower task whose saturated set starts non-empty.

    With ``P_{k-1} = Z Z^T`` and the SVD of the rows of the saturated joints,
    ``Z[S] = U_S \\Sigma_S V_S^T`` (``V_S``: the right singular vectors of the
    singular values above ``REACH_TOL``), the motions that leave the saturated
    joints alone are

    .. math:: \\bar P = P_{k-1} - ((I - W_k) P_{k-1})^{+} ((I - W_k) P_{k-1})
              = Z (I - V_S V_S^T) Z^T = \\bar Z \\bar Z^T,
              \\qquad \\bar Z = Z Y,

    ``Y`` an orthonormal basis of the complement of ``V_S`` (:func:`complement_inplace`).
    A direction with ``sigma <= REACH_TOL`` barely moves the saturated joints and
    stays in ``Z_bar``.

    Args:
        Z: ``(n, n)``; its first ``rz`` columns span ``range(P_{k-1})``.
        rz: Column count of ``Z``.
        sat: Flags of ``S`` (not empty).
        Zbar: Receives ``Z_bar`` in its first columns.
        A, sig, U, Vr, X, V, W, u: Scratch.

    Returns:
        The column count of ``Zbar``.
    """
    n = Zbar.shape[0]
    s_cnt = 0
    for i in range(n):
        if sat[i] != 0.0:
            for c in range(rz):
                A[s_cnt, c] = Z[i, c]
            s_cnt += 1
    p = small_svd(A, s_cnt, rz, sig, U, Vr, X, V)
    cnt = 0
    for k in range(p):
        if sig[k] > REACH_TOL:
            for c in range(rz):
                Vr[cnt, c] = Vr[k, c]
            cnt += 1
    _copy_basis(Z, rz, Zbar)
    return complement_inplace(Zbar, n, rz, Vr, cnt, W, u)


@jit_noalloc
def _svd_on_remaining(
    J: FloatArray,
    r0: int,
    m: int,
    Zbar: FloatArray,
    r: int,
    A: FloatArray,
    sig: FloatArray,
    U: FloatArray,
    Vr: FloatArray,
    X: FloatArray,
    V: FloatArray,
) -> int:
    """The task on the remaining motions: the thin SVD of ``J_k Z_bar`` (``m x r``).

    .. math:: A = J_k \\bar Z = \\sum_{k<p} U_{:,k}\\, \\sigma_k\\, V_{r,k,:},
              \\qquad p = \\min(m, r)

    Args:
        J: ``(6, n)`` Jacobian.
        r0: First row of the task.
        m: Rows of the task (3).
        Zbar: ``(n, n)``; its first ``r`` columns are ``Z_bar``.
        r: Column count of ``Zbar``.
        A: Receives ``J_k Z_bar`` in ``A[:m, :r]``.
        sig, U, Vr: Receive the SVD, as in :func:`small_svd`.
        X, V: Scratch.

    Returns:
        ``p``, the number of singular values.
    """
    n = Zbar.shape[0]
    for i in range(m):
        for c in range(r):
            s = 0.0
            for k in range(n):
                s += J[r0 + i, k] * Zbar[k, c]
            A[i, c] = s
    return small_svd(A, m, r, sig, U, Vr, X, V)


@jit_noalloc
def _numerical_rank(sig: FloatArray, p: int, cut: float) -> int:
    """``rank(J_k P_bar)``: the number of singular values ``sig[:p]`` above ``cut``.

    .. math:: \\operatorname{rank} = |\\{k < p : \\sigma_k > \\epsilon_k\\}|
    """
    rank = 0
    for k in range(p):
        if sig[k] > cut:
            rank += 1
    return rank


@jit_noalloc
def _task_null_basis(
    n: int,
    sig: FloatArray,
    p: int,
    cut: float,
    Vr: FloatArray,
    Znull: FloatArray,
    X: FloatArray,
    W: FloatArray,
    u: FloatArray,
) -> int:
    """``P_1 = I - J_k^+ J_k``: an orthonormal basis of the null space of the first task.

    From the first SVD (``Z_bar = I``, ``r = n``): with ``V_+`` the right singular
    vectors of the singular values above ``cut``, ``Znull = Y`` spans their
    complement (:func:`complement_inplace` applied to ``I``), so
    ``P_1 = Y Y^T = I - V_+ V_+^T``.

    Args:
        n: Number of variables.
        sig, p, Vr: The SVD of ``J_k`` (:func:`_svd_on_remaining` with ``Z_bar = I``).
        cut: The rank cut-off (:func:`_rank_cutoff`).
        Znull: ``(n, n)``; receives ``Y`` in its first ``rnull`` columns.
        X, W, u: Scratch.

    Returns:
        ``rnull``, the column count of ``Znull``.
    """
    cnt = 0
    for k in range(p):
        if sig[k] > cut:
            for c in range(n):
                X[cnt, c] = Vr[k, c]
            cnt += 1
    for i in range(n):
        for c in range(n):
            Znull[i, c] = 0.0
        Znull[i, i] = 1.0
    return complement_inplace(Znull, n, n, X, cnt, W, u)


@jit_noalloc
def _damped_gains(sig: FloatArray, p: int, cut: float, damping: float, gain: FloatArray) -> None:
    """The gains of the damped pseudoinverse of eq. (11) through the SVD.

    .. math:: A^{\\dagger} = A^T (A A^T + \\lambda I)^{-1}
              = V \\operatorname{diag}(g) U^T, \\qquad
              g_k = \\frac{\\sigma_k}{\\sigma_k^2 + \\lambda}

    With ``lambda = 0`` the singular values ``<= cut`` get ``g_k = 0`` (the
    Moore-Penrose inverse with a rank cut-off); with ``lambda > 0`` only exact
    zeros do.

    Args:
        sig: Singular values ``sig[:p]``.
        p: Their number.
        cut: The rank cut-off (:func:`_rank_cutoff`).
        damping: ``lambda``.
        gain: Receives ``g[:p]``.
    """
    for k in range(p):
        sk = sig[k]
        keep = sk > cut if damping == 0.0 else sk > 0.0
        gain[k] = sk / (sk * sk + damping) if keep else 0.0


@jit_noalloc
def _task_terms(
    J: FloatArray,
    r0: int,
    m: int,
    x: FloatArray,
    qt: FloatArray,
    Zbar: FloatArray,
    r: int,
    p: int,
    U: FloatArray,
    Vr: FloatArray,
    gain: FloatArray,
    rhs: FloatArray,
    y: FloatArray,
    a: FloatArray,
    b: FloatArray,
) -> None:
    """Step 2, the task solved with the remaining motions: ``qd(s) = s a + b``.

    Since ``(J_k \\bar P)^{\\dagger} = \\bar Z (J_k \\bar Z)^{\\dagger}`` for an
    orthonormal ``Z_bar``,

    .. math:: a = \\bar Z (J_k \\bar Z)^{\\dagger} x_k, \\qquad
              b = \\tilde{\\dot q} + \\bar Z (J_k \\bar Z)^{\\dagger} (-J_k \\tilde{\\dot q})

    (:func:`_task_solve` with the SVD and ``gain`` of :func:`_damped_gains`).

    Args:
        J: ``(6, n)`` Jacobian.
        r0: First row of the task.
        m: Rows of the task (3).
        x: ``(3,)`` task reference ``x_k``.
        qt: ``q_tilde``.
        Zbar: ``(n, n)``; its first ``r`` columns are ``Z_bar``.
        r: Column count of ``Zbar``.
        p, U, Vr, gain: The SVD of ``J_k Z_bar`` and its gains.
        rhs, y: Scratch.
        a: Receives ``a``.
        b: Receives ``b``.
    """
    _task_solve(Zbar, r, p, U, Vr, gain, x, y, a)
    n = Zbar.shape[0]
    for i in range(m):
        s = 0.0
        for k in range(n):
            s += J[r0 + i, k] * qt[k]
        rhs[i] = -s
    _task_solve(Zbar, r, p, U, Vr, gain, rhs, y, b)
    for i in range(n):
        b[i] = qt[i] + b[i]


@jit_noalloc
def _hold_saturated(sat: FloatArray, qN: FloatArray, a: FloatArray, b: FloatArray, qd: FloatArray) -> None:
    """Keep the saturated joints at their saturated velocities and form ``qd(1)``.

    .. math:: a_i = 0,\\ b_i = \\dot q_{N,i}\\ (i \\in S), \\qquad \\dot q = a + b

    (the rows of ``Z_bar`` on ``S`` vanish but for rounding and directions below
    ``REACH_TOL``; this removes their residue).

    Args:
        sat: Flags of ``S``.
        qN: Saturated velocities.
        a, b: The terms of ``qd(s) = s a + b`` (updated on ``S``).
        qd: Receives ``qd(1)``.
    """
    for i in range(sat.shape[0]):
        if sat[i] != 0.0:
            a[i] = 0.0
            b[i] = qN[i]
        qd[i] = a[i] + b[i]


@jit_noalloc
def _outside_box(v: float, lo: float, hi: float, tol: float) -> bool:
    """Whether one joint's velocity ``v`` leaves its box by more than ``tol``: ``v > hi + tol or v < lo - tol``."""
    return v > hi + tol or v < lo - tol


@jit_noalloc
def _violates_box(qd: FloatArray, sat: FloatArray, lo: FloatArray, hi: FloatArray, tol: FloatArray) -> bool:
    """Step 3, the box test: whether a free joint (``i`` not in ``S``) of ``qd`` is outside the box.

    .. math:: \\exists\\, i \\notin S:\\ \\dot q_i > \\dot q_{max,i} + \\tau_i
              \\ \\text{or}\\ \\dot q_i < \\dot q_{min,i} - \\tau_i

    Args:
        qd: ``qd(1)``.
        sat: Flags of ``S``.
        lo, hi: The safe box.
        tol: Per-joint violation tolerance ``tau``.

    Returns:
        Whether some free joint violates the box.
    """
    violating = False
    for i in range(sat.shape[0]):
        if sat[i] == 0.0 and _outside_box(qd[i], lo[i], hi[i], tol[i]):
            violating = True
    return violating


@jit_noalloc
def _scale_intervals(
    a: FloatArray, b: FloatArray, lo: FloatArray, hi: FloatArray, sat: FloatArray, smax: FloatArray
) -> tuple[float, float]:
    """Step 4, the T-RO paper's ``S_min`` / ``S_max``: the scales keeping each free joint in its box.

    For a free joint ``i`` the interval of ``s`` with ``lo_i <= s a_i + b_i <= hi_i`` is

    .. math:: [S_{min,i}, S_{max,i}] =
              \\begin{cases}
              [(lo_i - b_i)/a_i,\\ (hi_i - b_i)/a_i] & a_i > 0 \\\\
              [(hi_i - b_i)/a_i,\\ (lo_i - b_i)/a_i] & a_i < 0 \\\\
              (-\\infty, \\infty) & a_i = 0,\\ lo_i \\le b_i \\le hi_i \\\\
              (\\infty, -\\infty)\\ \\text{(empty)} & a_i = 0 \\text{ otherwise}
              \\end{cases}

    (``scale_interval`` of ``tests/reference/sns.py``).

    Args:
        a, b: The terms of ``qd(s) = s a + b``.
        lo, hi: The safe box.
        sat: Flags of ``S`` (those joints are skipped).
        smax: Receives ``S_max`` (``inf`` on ``S``).

    Returns:
        ``(max_i S_min,i, min_i S_max,i)`` over the free joints (``(-inf, inf)``
        if there is none).
    """
    lo_s = -np.inf
    hi_s = np.inf
    for i in range(sat.shape[0]):
        if sat[i] != 0.0:
            smax[i] = np.inf
            continue
        ai = a[i]
        bi = b[i]
        if ai != 0.0:
            s_lo = (lo[i] - bi) / ai
            s_hi = (hi[i] - bi) / ai
            if ai > 0.0:
                smin_i = s_lo
                smax_i = s_hi
            else:
                smin_i = s_hi
                smax_i = s_lo
        elif bi >= lo[i] and bi <= hi[i]:
            smin_i = -np.inf
            smax_i = np.inf
        else:
            smin_i = np.inf
            smax_i = -np.inf
        smax[i] = smax_i
        if smin_i > lo_s:
            lo_s = smin_i
        if smax_i < hi_s:
            hi_s = smax_i
    return lo_s, hi_s


@jit_noalloc
def _task_scaling_factor(lo_s: float, hi_s: float) -> tuple[bool, float]:
    """Step 4, the task scaling factor: the largest feasible ``s`` in ``[0, 1]``.

    .. math:: s^* = \\min(1, \\min_i S_{max,i})
              \\quad\\text{if}\\quad \\max_i S_{min,i} \\le \\min_i S_{max,i},\\
              \\min_i S_{max,i} \\ge 0,\\ \\max_i S_{min,i} \\le 1

    (``task_scaling_factor`` of ``tests/reference/sns.py``).

    Args:
        lo_s: ``max_i S_min,i`` (:func:`_scale_intervals`).
        hi_s: ``min_i S_max,i``.

    Returns:
        ``(True, s*)``, or ``(False, 0.0)`` when no scale is feasible.
    """
    if lo_s > hi_s or hi_s < 0.0 or lo_s > 1.0:
        return False, 0.0
    return True, min(hi_s, 1.0)


@jit_noalloc
def _store_best(
    a: FloatArray, b: FloatArray, sat: FloatArray, best_a: FloatArray, best_b: FloatArray, best_sat: FloatArray
) -> None:
    """Record the state of the best scaled solution so far: ``best_a, best_b, best_sat = a, b, S``."""
    for i in range(sat.shape[0]):
        best_a[i] = a[i]
        best_b[i] = b[i]
        best_sat[i] = sat[i]


@jit_noalloc
def _most_critical_joint(
    qd: FloatArray, lo: FloatArray, hi: FloatArray, tol: FloatArray, sat: FloatArray, smax: FloatArray
) -> tuple[int, float]:
    """Step 4, the joint to saturate: the violating one that leaves its box first as ``s`` grows.

    .. math:: j = \\operatorname{arg\\,min}_{i \\notin S,\\ \\dot q_i \\text{ outside the box}} S_{max,i},
              \\qquad \\dot q_{N,j} = \\begin{cases} \\dot q_{max,j} & \\dot q_j > \\dot q_{max,j} + \\tau_j \\\\
              \\dot q_{min,j} & \\text{otherwise} \\end{cases}

    (the first such joint on ties; the T-RO paper's argmin over all joints picks
    the same one whenever ``min S_max < 1``).

    Args:
        qd: ``qd(1)``, with at least one violating free joint (:func:`_violates_box`).
        lo, hi: The safe box.
        tol: Per-joint violation tolerance.
        sat: Flags of ``S``.
        smax: ``S_max`` (:func:`_scale_intervals`).

    Returns:
        ``(j, target)``: the joint and the bound it violates.
    """
    j = -1
    j_smax = 0.0
    for i in range(sat.shape[0]):
        violates = sat[i] == 0.0 and _outside_box(qd[i], lo[i], hi[i], tol[i])
        if violates and (j < 0 or smax[i] < j_smax):
            j = i
            j_smax = smax[i]
    target = hi[j] if qd[j] > hi[j] + tol[j] else lo[j]
    return j, target


@jit_noalloc
def _saturate_free_joint(
    j: int,
    target: float,
    sat: FloatArray,
    qN: FloatArray,
    qt: FloatArray,
    qd_prev: FloatArray,
    Zbar: FloatArray,
) -> int:
    """First task (``P_0 = I``): saturate joint ``j`` at ``target`` and drop it from the motions.

    .. math:: S \\leftarrow S \\cup \\{j\\},\\quad \\dot q_{N,j} = \\mathrm{target},\\quad
              \\bar Z = I_{:, \\notin S},\\quad
              \\tilde{\\dot q}_i = \\dot q_{N,i}\\ (i \\in S),\\ \\dot q_{k-1,i}\\ (i \\notin S)

    Args:
        j: The joint (:func:`_most_critical_joint`).
        target: Its saturated velocity.
        sat, qN: Flags of ``S`` and saturated velocities (updated).
        qt: Receives ``q_tilde``.
        qd_prev: ``qd_{k-1}``.
        Zbar: Receives ``Z_bar``.

    Returns:
        The new column count of ``Zbar``.
    """
    sat[j] = 1.0
    qN[j] = target
    r = _select_free(Zbar, sat)
    for i in range(sat.shape[0]):
        qt[i] = qN[i] if sat[i] != 0.0 else qd_prev[i]
    return r


@jit_noalloc
def _row_norm2(Zbar: FloatArray, j: int, r: int) -> float:
    """The reach test's ``|c|^2``, ``c = Zbar[j, :r]``: how much the remaining motions move joint ``j``.

    .. math:: |c|^2 = \\sum_{l < r} \\bar Z_{j,l}^2
    """
    norm2 = 0.0
    for c in range(r):
        norm2 += Zbar[j, c] * Zbar[j, c]
    return norm2


@jit_noalloc
def _saturate_in_null_space(
    j: int,
    target: float,
    norm2: float,
    sat: FloatArray,
    qN: FloatArray,
    qt: FloatArray,
    Zbar: FloatArray,
    r: int,
    X: FloatArray,
    W: FloatArray,
    u: FloatArray,
) -> int:
    """Lower task: saturate joint ``j`` at ``target`` with the motions of ``Z_bar`` only.

    With ``c = Zbar[j, :r]`` (``norm2 = |c|^2 > 0``), the minimum-norm move in
    ``range(Z_bar)`` that brings joint ``j`` to its bound and keeps the joints
    saturated before (and the higher tasks) unchanged, then the motions that no
    longer move joint ``j``:

    .. math:: S \\leftarrow S \\cup \\{j\\},\\quad \\dot q_{N,j} = \\mathrm{target},\\quad
              \\tilde{\\dot q} \\leftarrow \\tilde{\\dot q}
              + \\bar Z c\\, \\frac{\\mathrm{target} - \\tilde{\\dot q}_j}{|c|^2},\\quad
              \\bar Z \\leftarrow \\bar Z Y,\\ Y \\text{ an orthonormal basis of } c^{\\perp}

    Args:
        j: The joint (:func:`_most_critical_joint`).
        target: Its saturated velocity.
        norm2: ``|c|^2`` (:func:`_row_norm2`), above ``REACH_TOL^2``.
        sat, qN: Flags of ``S`` and saturated velocities (updated).
        qt: ``q_tilde`` (updated).
        Zbar: ``Z_bar`` (updated).
        r: Column count of ``Zbar``.
        X, W, u: Scratch.

    Returns:
        The new column count ``r - 1``.
    """
    n = Zbar.shape[0]
    sat[j] = 1.0
    qN[j] = target
    coef = (target - qt[j]) / norm2
    for i in range(n):
        zc = 0.0
        for c in range(r):
            zc += Zbar[i, c] * Zbar[j, c]
        qt[i] = qt[i] + zc * coef
    for c in range(r):
        X[0, c] = Zbar[j, c]
    return complement_inplace(Zbar, n, r, X, 1, W, u)


@jit_noalloc
def _write_pass(n: int, qd: FloatArray, sat: FloatArray, qd_out: FloatArray, sat_out: FloatArray) -> None:
    """The pass's result: ``qd_out[:n] = qd``, ``sat_out[:n] = sat``."""
    for i in range(n):
        qd_out[i] = qd[i]
        sat_out[i] = sat[i]


@jit_noalloc
def _write_scaled(
    n: int, s: float, a: FloatArray, b: FloatArray, sat: FloatArray, qd_out: FloatArray, sat_out: FloatArray
) -> None:
    """The best scaled solution as the pass's result: ``qd_out[:n] = s a + b``, ``sat_out[:n] = sat``."""
    for i in range(n):
        qd_out[i] = s * a[i] + b[i]
        sat_out[i] = sat[i]


@jit_noalloc
def sns_pass(
    J: FloatArray,
    r0: int,
    x: FloatArray,
    qd_prev: FloatArray,
    use_Z: bool,
    Z: FloatArray,
    rz: int,
    fixed: FloatArray,
    lo: FloatArray,
    hi: FloatArray,
    tol: FloatArray,
    damping: float,
    qd_out: FloatArray,
    sat_out: FloatArray,
    Znull: FloatArray,
    ws: FloatArray,
) -> tuple[float, int]:
    """One task's SNS iteration (``_sns_pass`` of ``tests/reference/sns.py``).

    The steps of the algorithm (module docstring of ``solvers.sns``), each a helper:

    1. the initial saturated set ``S`` (:func:`_start_saturation`) and, for it, the
       orthonormal basis ``Z_bar`` of ``range(P_bar)`` of step 2: ``I[:, ~S]`` for
       the first task (:func:`_select_free`), ``Z`` without the directions that
       move a saturated joint for a lower one (:func:`_exclude_saturated`,
       :func:`_copy_basis`);
    2. the task on the remaining motions, ``qd(s) = s a + b`` with
       ``a = Z_bar (J_k Z_bar)^dagger x_k`` and
       ``b = q_tilde + Z_bar (J_k Z_bar)^dagger (-J_k q_tilde)``
       (:func:`_svd_on_remaining`, :func:`_damped_gains`, :func:`_task_terms`,
       :func:`_hold_saturated`); on the first attempt of the first task also the
       basis of ``P_1`` (:func:`_task_null_basis`);
    3. if ``qd(1)`` is inside the box, done with scale 1 (:func:`_violates_box`);
    4. otherwise keep the largest feasible scale ``s*`` if it beats the best so far
       (:func:`_scale_intervals`, :func:`_task_scaling_factor`,
       :func:`_store_best`), saturate the most critical joint
       (:func:`_most_critical_joint`, then :func:`_saturate_free_joint` or
       :func:`_saturate_in_null_space`) and repeat from 2. The loop stops when
       ``rank(J_k P_bar) < m`` after a saturation (:func:`_numerical_rank`), or,
       for a lower task, when the joint to saturate cannot be moved in
       ``range(Z_bar)`` (``|Zbar[j]| <= REACH_TOL``, :func:`_row_norm2`); the
       result is then the best scaled solution ``s* a + b``, or ``qd_prev``
       with scale 0 (task not executed) if there is none.

    Args:
        J: ``(6, n)`` Jacobian; the task is rows ``r0:r0+3``.
        r0: First row of the task.
        x: ``(3,)`` task reference.
        qd_prev: Velocity of the higher tasks (inside the box).
        use_Z: ``False`` for the first task (``Z = I``), ``True`` for a lower
            task in the null space of the higher one.
        Z: ``(n, n)``; its first ``rz`` columns are the orthonormal basis of the
            higher task's null space (read only when ``use_Z``).
        rz: Column count of ``Z``.
        fixed: Joints kept at ``qd_prev`` from the start (1.0/0.0 flags).
        lo, hi: The safe box.
        tol: Per-joint violation tolerance.
        damping: ``lambda`` of eq. (11).
        qd_out: Receives the task's velocity.
        sat_out: Receives the joints the task saturated (1.0/0.0 flags).
        Znull: ``(n, n)``; receives (first task only) the orthonormal basis of
            the null space of ``J_k`` in its first columns.
        ws: Workspace.

    Returns:
        ``(scale, rnull)``: the task scaling factor (0: task not executed) and
        the column count of ``Znull`` (0 when ``use_Z``).
    """
    n = J.shape[1]
    m = 3
    sat, qN, qt, a, b, qd, best_a, best_b, best_sat, smax, y, u, sig, rhs, gain, Zbar, A, X, V, U, Vr, W = (
        _pass_scratch(ws, n)
    )
    cut = _rank_cutoff(J, r0, m)
    # Step 1: the saturated set, and Zbar, an orthonormal basis of range(P_bar) for it.
    any_sat = _start_saturation(fixed, qd_prev, sat, qN, qt)
    if not use_Z:
        r = _select_free(Zbar, sat)
    elif any_sat:
        r = _exclude_saturated(Z, rz, sat, Zbar, A, sig, U, Vr, X, V, W, u)
    else:
        r = _copy_basis(Z, rz, Zbar)
    have_best = False
    best_s = 0.0
    rnull = 0
    for attempt in range(n + 1):
        # Step 2: the task on the remaining motions, qd(s) = s a + b.
        p = _svd_on_remaining(J, r0, m, Zbar, r, A, sig, U, Vr, X, V)
        rank = _numerical_rank(sig, p, cut)
        if attempt == 0 and not use_Z:
            rnull = _task_null_basis(n, sig, p, cut, Vr, Znull, X, W, u)  # P_1 (Zbar = I here, r = n)
        if attempt > 0 and rank < m:
            break  # the remaining joints cannot realise the task: keep the best scaled solution
        _damped_gains(sig, p, cut, damping, gain)
        _task_terms(J, r0, m, x, qt, Zbar, r, p, U, Vr, gain, rhs, y, a, b)
        _hold_saturated(sat, qN, a, b, qd)
        # Step 3: inside the box, the task is executed in full.
        if not _violates_box(qd, sat, lo, hi, tol):
            _write_pass(n, qd, sat, qd_out, sat_out)
            return 1.0, rnull
        # Step 4: the task scaling factor of this state, then saturate the most critical joint.
        lo_s, hi_s = _scale_intervals(a, b, lo, hi, sat, smax)
        feasible, s_star = _task_scaling_factor(lo_s, hi_s)
        if feasible and (not have_best or s_star > best_s):
            have_best = True
            best_s = s_star
            _store_best(a, b, sat, best_a, best_b, best_sat)
        j, target = _most_critical_joint(qd, lo, hi, tol, sat, smax)
        if not use_Z:
            r = _saturate_free_joint(j, target, sat, qN, qt, qd_prev, Zbar)
        else:
            norm2 = _row_norm2(Zbar, j, r)
            if norm2 <= REACH_TOL * REACH_TOL:
                break  # the task cannot move joint j without disturbing higher tasks
            r = _saturate_in_null_space(j, target, norm2, sat, qN, qt, Zbar, r, X, W, u)
    if not have_best:
        _write_pass(n, qd_prev, fixed, qd_out, sat_out)
        return 0.0, rnull
    _write_scaled(n, best_s, best_a, best_b, best_sat, qd_out, sat_out)
    return best_s, rnull


@jit_noalloc
def sns_velocity(
    q: FloatArray,
    J: FloatArray,
    v: FloatArray,
    w: FloatArray,
    lower: FloatArray,
    upper: FloatArray,
    qd_max: FloatArray,
    dt: float,
    damping: float,
    inherited: bool,
    out: FloatArray,
    held: Any,
    report: FloatArray,
    ws: FloatArray,
) -> float:
    """SNS's joint velocity, position task over orientation task (``solvers.sns``).

    Writes the velocity (inside the safe box) into ``out`` and the held mask
    (joints SNS saturated whose final velocity is on a bound) into ``held``;
    returns the position task's scaling factor.

    Args:
        q, J, v, w, lower, upper, qd_max, dt: The step problem (mm, rad, s).
        damping: ``lambda`` of eq. (11).
        inherited: ``saturation: inherited`` (the orientation pass keeps the
            joints the position pass saturated); ``False``: ``per_task``.
        out: ``(n,)`` receives the joint velocity.
        held: ``(n,)`` boolean, receives the held mask.
        report: ``(3 + 2 n,)`` receives ``[s_position, s_orientation, clipped,
            saturated by the position pass (n flags), by the orientation pass
            (n flags)]``.
        ws: Workspace of at least :func:`sns_workspace_size` entries.

    Returns:
        The position scale; ``nan`` (with ``out`` all ``nan`` and ``report[0]``
        the index) if a variable of ``q`` is outside its limits or not finite.
    """
    n = q.shape[0]
    if ws.shape[0] < sns_workspace_size(n):
        raise ValueError("sns_velocity: workspace too small")
    for i in range(n):
        if not (math.isfinite(q[i]) and q[i] >= lower[i] and q[i] <= upper[i]):
            for k in range(n):
                out[k] = np.nan
                held[k] = False
            report[0] = i
            return np.nan
    lo = ws[0:n]
    hi = ws[n : 2 * n]
    tol = ws[2 * n : 3 * n]
    qd1 = ws[3 * n : 4 * n]
    zero = ws[4 * n : 5 * n]
    Zn = ws[5 * n : 5 * n + n * n].reshape(n, n)
    rest = ws[5 * n + n * n :]
    safe_bounds(q, lower, upper, qd_max, dt, lo, hi)
    for i in range(n):
        tol[i] = VIOLATION_RTOL * (qd_max[i] if math.isfinite(qd_max[i]) else 1.0)
        zero[i] = 0.0
    sat1 = report[3 : 3 + n]
    sat2 = report[3 + n : 3 + 2 * n]
    s1, rnull = sns_pass(J, 0, v, zero, False, Zn, 0, zero, lo, hi, tol, damping, qd1, sat1, Zn, rest)
    fixed = sat1 if inherited else zero
    s2, _ = sns_pass(J, 3, w, qd1, True, Zn, rnull, fixed, lo, hi, tol, damping, out, sat2, Zn, rest)
    clipped = 0.0
    for i in range(n):
        raw = out[i]
        c = min(max(raw, lo[i]), hi[i])
        d = abs(c - raw)
        if d > clipped:
            clipped = d
        out[i] = c
        held[i] = (sat1[i] != 0.0 or sat2[i] != 0.0) and (c == lo[i] or c == hi[i])
    report[0] = s1
    report[1] = s2
    report[2] = clipped
    return s1
