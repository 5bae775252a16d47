"""Compiled dense linear algebra shared by the strategies' steps.

Eq. (11)'s damped pseudoinverse solve on a subset of columns, eq. (10)'s
prioritised solution, eq. (12)'s uniform scale, and the small symmetric solves
they rest on. Matrices built in workspaces are flat row-major (``A[m i + k]``).
Independent numpy forms are the test oracles (``tests/reference/linalg.py``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ckik_qp.compiled.jit import jit, jit_inline, jit_noalloc
from ckik_qp.validation import FloatArray

#: Eigenvalues of ``J J^T`` below this fraction of the largest count as zero when
#: the damping is 0 (the Moore-Penrose branch); it corresponds to singular values
#: of ``J`` below ``1e-6 sigma_max``, just above the rounding noise of ``J J^T``.
PINV_RCOND = 1e-12


@jit_inline
def _cholesky(A: FloatArray, m: int, ref: float, L: FloatArray) -> bool:
    """Lower Cholesky factor ``L[m i + k]`` of the flat ``m x m`` ``A``, if ``A`` is numerically positive definite.

    Returns False (``L`` partly written) at the first pivot not above
    :data:`PINV_RCOND` times ``max(largest diagonal entry, ref)``.
    """
    scale = ref
    for j in range(m):
        scale = max(scale, A[m * j + j])
    tiny = PINV_RCOND * scale  # a pivot below this means A is numerically singular
    for j in range(m):
        d = A[m * j + j]
        for k in range(j):
            d -= L[m * j + k] * L[m * j + k]
        if not d > tiny:
            return False
        L[m * j + j] = math.sqrt(d)
        for i in range(j + 1, m):
            s = A[m * i + j]
            for k in range(j):
                s -= L[m * i + k] * L[m * j + k]
            L[m * i + j] = s / L[m * j + j]
    return True


@jit_inline
def _cholesky_solve(L: FloatArray, m: int, b: FloatArray, y: FloatArray, out: FloatArray) -> None:
    """``out = (L L^T)^{-1} b`` by forward then back substitution (``y``: ``m`` entries of scratch)."""
    for i in range(m):
        s = b[i]
        for k in range(i):
            s -= L[m * i + k] * y[k]
        y[i] = s / L[m * i + i]
    for i in range(m - 1, -1, -1):
        s = y[i]
        for k in range(i + 1, m):
            s -= L[m * k + i] * out[k]
        out[i] = s / L[m * i + i]


#: :func:`_cholesky` and :func:`_cholesky_solve` as called helpers, for callers that use them several
#: times: numba types an inlined helper again at every call site (``interior_eq_ls`` of the radial
#: strategy calls them five times). The same functions, so the same bits (without numba, the same objects).
cholesky_factor = jit_noalloc(getattr(_cholesky, "py_func", _cholesky))
cholesky_solve = jit_noalloc(getattr(_cholesky_solve, "py_func", _cholesky_solve))


@jit_noalloc
def spd_solve(A: FloatArray, b: FloatArray, out: FloatArray, ref: float, ws: FloatArray) -> None:
    """Solve ``A x = b`` for a symmetric positive semi-definite ``A`` (m x m, ``m = len(b)``).

    ``A`` is flat row-major (``A[m i + j]``, at least ``m^2`` entries). Cholesky
    when ``A`` is numerically positive definite (every pivot above
    :data:`PINV_RCOND` times ``max(largest diagonal entry, ref)``); otherwise the
    pseudo-inverse through ``eigh``, eigenvalues below ``PINV_RCOND * max(w_max,
    ref)`` counting as zero (so ``J^T (J J^T)^+ x`` is the Moore-Penrose solution
    ``J^+ x`` when the damping is 0). ``ref`` is a scale the caller knows ``A``
    should be measured against (e.g. that of the unprojected Jacobian in eq. 10,
    where ``J_w P`` can be pure rounding noise).
    """
    m = b.shape[0]
    L = ws[0 : m * m]
    if _cholesky(A, m, ref, L):
        _cholesky_solve(L, m, b, ws[m * m : m * m + m], out)
        return
    _pinv_solve(A, b, out, ref)


@jit
def _pinv_solve(A: FloatArray, b: FloatArray, out: FloatArray, ref: float) -> None:
    """The pseudo-inverse branch of :func:`spd_solve` (``eigh`` makes its arrays, and frees them)."""
    m = b.shape[0]
    w, V = np.linalg.eigh(A[0 : m * m].reshape(m, m))
    cut = PINV_RCOND * max(w[m - 1], ref)
    for i in range(m):
        out[i] = 0.0
    for k in range(m):
        if w[k] > cut and w[k] > 0.0:
            c = 0.0
            for i in range(m):
                c += V[i, k] * b[i]
            c /= w[k]
            for i in range(m):
                out[i] += c * V[i, k]


@jit_noalloc
def spd_inverse(A: FloatArray, m: int, out: FloatArray, ws: FloatArray) -> None:
    """``out[m i + k]``: :func:`spd_solve` of the flat ``A`` for each unit vector ``e_k`` (``ref = 0``).

    One factorization for all ``m`` columns; each column is computed by exactly
    the operations :func:`spd_solve` would use, so the bits are the same.
    """
    L = ws[0 : m * m]
    y = ws[m * m : m * m + m]
    col = ws[m * m + m : m * m + 2 * m]
    e = ws[m * m + 2 * m : m * m + 3 * m]
    ok = _cholesky(A, m, 0.0, L)
    for c in range(m):
        e[:] = 0.0
        e[c] = 1.0
        if ok:
            _cholesky_solve(L, m, e, y, col)
        else:
            spd_solve(A, e, col, 0.0, ws[m * m + 3 * m :])
        for i in range(m):
            out[m * i + c] = col[i]


@jit_noalloc
def damped_solve_masked(
    J: FloatArray,
    r0: int,
    r1: int,
    free: Any,
    x: FloatArray,
    damping: float,
    out: FloatArray,
    ref: float,
    ws: FloatArray,
) -> None:
    """Eq. (11) on rows ``r0:r1`` of ``J`` and the ``free`` columns.

    .. math:: \\dot q_F = J_F^T (J_F J_F^T + \\lambda I)^{-1} x, \\qquad \\dot q_{\\bar F} = 0

    ``ref`` is passed to :func:`spd_solve` (scale of the rank cut-off when the
    damping is 0). :func:`damped_solve_flat` is the same computation for a
    flat matrix (scratch carved from a workspace).
    """
    m = r1 - r0
    n = J.shape[1]
    A = ws[0 : m * m]
    y = ws[m * m : m * m + m]
    A[:] = 0.0
    for c in range(n):
        if free[c]:
            for i in range(m):
                a = J[r0 + i, c]
                if a != 0.0:
                    for k in range(m):
                        A[m * i + k] += a * J[r0 + k, c]
    for i in range(m):
        A[m * i + i] += damping
    spd_solve(A, x[0:m], y, ref, ws[m * m + m :])
    for c in range(n):
        s = 0.0
        if free[c]:
            for i in range(m):
                s += J[r0 + i, c] * y[i]
        out[c] = s


@jit_noalloc
def damped_solve_flat(
    J: FloatArray,
    n: int,
    free: Any,
    x: FloatArray,
    damping: float,
    out: FloatArray,
    ref: float,
    ws: FloatArray,
) -> None:
    """:func:`damped_solve_masked` of a flat row-major ``(m, n)`` matrix ``J[n i + c]``, ``m = len(x)``.

    The same operations in the same order (so the same bits); for matrices
    built in a workspace, where a 2-D view would need a ``reshape``.
    """
    m = x.shape[0]
    A = ws[0 : m * m]
    y = ws[m * m : m * m + m]
    A[:] = 0.0
    for c in range(n):
        if free[c]:
            for i in range(m):
                a = J[n * i + c]
                if a != 0.0:
                    for k in range(m):
                        A[m * i + k] += a * J[n * k + c]
    for i in range(m):
        A[m * i + i] += damping
    spd_solve(A, x, y, ref, ws[m * m + m :])
    for c in range(n):
        s = 0.0
        if free[c]:
            for i in range(m):
                s += J[n * i + c] * y[i]
        out[c] = s


@jit_noalloc
def prioritized_masked(
    J: FloatArray, free: Any, v: FloatArray, w: FloatArray, damping: float, out: FloatArray, ws: FloatArray
) -> None:
    """Eq. (10) with damped pseudoinverses on the ``free`` columns (others 0).

    .. math::

        \\dot q = J_v^\\dagger v + [J_\\omega P]^\\dagger (\\omega - J_\\omega J_v^\\dagger v),
        \\quad P = I - J_v^\\dagger J_v
    """
    n = J.shape[1]
    A = ws[0:9]  # the scratch matrices are flat row-major: A[3 i + k], Jv_pinv[3 c + k], M[n r + c]
    Ainv = ws[9:18]
    res = ws[24:27]
    Jv_pinv = ws[27 : 27 + 3 * n]
    q1 = ws[27 + 3 * n : 27 + 4 * n]
    q2 = ws[27 + 4 * n : 27 + 5 * n]
    M = ws[27 + 5 * n : 27 + 8 * n]  # Jw P, (3, n)
    P = ws[27 + 8 * n : 27 + 9 * n]  # one column of Jv_pinv Jv
    rest = ws[27 + 9 * n :]
    # Jv^dagger = Jv^T (Jv Jv^T + lambda I)^-1, column by column of the 3x3 inverse.
    A[:] = 0.0
    for c in range(n):
        if free[c]:
            for i in range(3):
                for k in range(3):
                    A[3 * i + k] += J[i, c] * J[k, c]
    for i in range(3):
        A[4 * i] += damping
    spd_inverse(A, 3, Ainv, rest)
    Jv_pinv[:] = 0.0
    for c in range(n):
        if free[c]:
            for k in range(3):
                s = 0.0
                for i in range(3):
                    s += J[i, c] * Ainv[3 * i + k]
                Jv_pinv[3 * c + k] = s
    for c in range(n):
        q1[c] = Jv_pinv[3 * c] * v[0] + Jv_pinv[3 * c + 1] * v[1] + Jv_pinv[3 * c + 2] * v[2]
    # M = Jw P with P = I - Jv_pinv Jv (free columns only; fixed columns of M stay 0).
    M[:] = 0.0
    for c in range(n):
        if free[c]:
            for j in range(n):  # column c of Jv_pinv Jv
                if free[j]:
                    P[j] = Jv_pinv[3 * j] * J[0, c] + Jv_pinv[3 * j + 1] * J[1, c] + Jv_pinv[3 * j + 2] * J[2, c]
            for r in range(3):
                s = J[3 + r, c]
                for j in range(n):
                    if free[j]:
                        s -= J[3 + r, j] * P[j]
                M[n * r + c] = s
    for r in range(3):
        s = w[r]
        for c in range(n):
            s -= J[3 + r, c] * q1[c]
        res[r] = s
    # The rank cut-off of [Jw P]^+ is measured against Jw itself (|Jw_F|_F^2):
    # where P annihilates Jw, Jw P is rounding noise and must count as zero.
    ref = 0.0
    for c in range(n):
        if free[c]:
            for r in range(3):
                ref += J[3 + r, c] * J[3 + r, c]
    damped_solve_flat(M, n, free, res, damping, q2, ref, rest)
    for c in range(n):
        out[c] = q1[c] + q2[c]


@jit_noalloc
def uniform_scale_kernel(qd: FloatArray, qd_max: FloatArray) -> float:
    """Eq. (12): ``min(qd_max_i / |qd_i|, 1)``."""
    s = 1.0
    for i in range(qd.shape[0]):
        a = abs(qd[i])
        if a > 0.0:
            r = qd_max[i] / a
            if r < s:
                s = r
    return s
