"""Eqs. (11) and (12) on lanes: one damped 6 x 6 solve per trial, trials side by side in SIMD lanes.

The lanes engine (:mod:`ckik_qp.ik.lanes`) keeps the state of up to
:data:`~ckik_qp.compiled.lanes.CAP` trials in one flat array, row ``r`` of lane
``l`` at ``S[r * CAP + l]`` (:func:`~ckik_qp.compiled.lanes.ix`). The kernel here
is one loop over the lanes whose body is the whole solve in registers; every row
offset is a compile-time constant once it is inlined into its caller, so LLVM
proves the lanes independent and vectorises the loop (no alias checks).

The bits are those of :func:`ckik_qp.linalg.kernels.damped_solve_masked` with
every column free, followed by :func:`~ckik_qp.linalg.kernels.uniform_scale_kernel`:
the same operations in the same order, with branches turned into selects. Two
differences of form only: the normal matrix is built without the ``a != 0``
skip (adding a product ``+-0`` to a sum that is never ``-0`` leaves it
unchanged, and the loop calls no step on a non-finite Jacobian), and a lane whose
Cholesky factorisation fails (a pivot not above the cut-off) is flagged instead
of falling back to ``eigh``: its caller runs the scalar kernel for that lane.
"""

from __future__ import annotations

import math

from ckik_qp.compiled.jit import jit_inline
from ckik_qp.compiled.lanes import ix
from ckik_qp.linalg.kernels import PINV_RCOND
from ckik_qp.validation import FloatArray

#: Task rows and variables of the lanes solve.
M6 = 6


@jit_inline
def damped6_lanes(
    nact: int,
    S: FloatArray,
    j0: int,
    x0: int,
    out0: int,
    scale_row: int,
    fail_row: int,
    damping: float,
    qd_max: FloatArray,
    scaling: bool,
) -> None:
    """Eq. (11) on all six columns of a ``(6, 6)`` Jacobian per lane, then eq. (12) when ``scaling``.

    Args:
        nact: Lanes to compute (``0 .. nact - 1``).
        S: The lanes array.
        j0: First row of the Jacobian (row ``j0 + 6 i + c`` holds ``J[i, c]``).
        x0: First of the six rows of the right-hand side ``[v; w]``.
        out0: First of the six rows that receive ``qd`` (scaled).
        scale_row: Row that receives the scale of eq. (12) (1 without scaling).
        fail_row: Row that receives 1.0 where the Cholesky factorisation failed
            (``qd`` of that lane is then meaningless), else 0.0.
        damping: ``lambda`` of eq. (11).
        qd_max: ``(6,)`` velocity limits.
        scaling: Apply eq. (12).
    """
    qm0 = qd_max[0]
    qm1 = qd_max[1]
    qm2 = qd_max[2]
    qm3 = qd_max[3]
    qm4 = qd_max[4]
    qm5 = qd_max[5]
    for l in range(nact):
        # A = J J^T + lambda I, lower triangle, each entry summed over the columns in order.
        a00 = 0.0
        a10 = 0.0
        a11 = 0.0
        a20 = 0.0
        a21 = 0.0
        a22 = 0.0
        a30 = 0.0
        a31 = 0.0
        a32 = 0.0
        a33 = 0.0
        a40 = 0.0
        a41 = 0.0
        a42 = 0.0
        a43 = 0.0
        a44 = 0.0
        a50 = 0.0
        a51 = 0.0
        a52 = 0.0
        a53 = 0.0
        a54 = 0.0
        a55 = 0.0
        for c in range(M6):
            k0 = S[ix(j0 + c, l)]
            k1 = S[ix(j0 + 6 + c, l)]
            k2 = S[ix(j0 + 12 + c, l)]
            k3 = S[ix(j0 + 18 + c, l)]
            k4 = S[ix(j0 + 24 + c, l)]
            k5 = S[ix(j0 + 30 + c, l)]
            a00 += k0 * k0
            a10 += k1 * k0
            a11 += k1 * k1
            a20 += k2 * k0
            a21 += k2 * k1
            a22 += k2 * k2
            a30 += k3 * k0
            a31 += k3 * k1
            a32 += k3 * k2
            a33 += k3 * k3
            a40 += k4 * k0
            a41 += k4 * k1
            a42 += k4 * k2
            a43 += k4 * k3
            a44 += k4 * k4
            a50 += k5 * k0
            a51 += k5 * k1
            a52 += k5 * k2
            a53 += k5 * k3
            a54 += k5 * k4
            a55 += k5 * k5
        a00 += damping
        a11 += damping
        a22 += damping
        a33 += damping
        a44 += damping
        a55 += damping
        # Cholesky (ckik_qp.linalg.kernels._cholesky with ref = 0).
        sc = 0.0
        sc = max(sc, a00)
        sc = max(sc, a11)
        sc = max(sc, a22)
        sc = max(sc, a33)
        sc = max(sc, a44)
        sc = max(sc, a55)
        tiny = PINV_RCOND * sc
        d = a00
        ok = d > tiny
        l00 = math.sqrt(d)
        l10 = a10 / l00
        l20 = a20 / l00
        l30 = a30 / l00
        l40 = a40 / l00
        l50 = a50 / l00
        d = a11
        d -= l10 * l10
        ok = ok and d > tiny
        l11 = math.sqrt(d)
        s = a21
        s -= l20 * l10
        l21 = s / l11
        s = a31
        s -= l30 * l10
        l31 = s / l11
        s = a41
        s -= l40 * l10
        l41 = s / l11
        s = a51
        s -= l50 * l10
        l51 = s / l11
        d = a22
        d -= l20 * l20
        d -= l21 * l21
        ok = ok and d > tiny
        l22 = math.sqrt(d)
        s = a32
        s -= l30 * l20
        s -= l31 * l21
        l32 = s / l22
        s = a42
        s -= l40 * l20
        s -= l41 * l21
        l42 = s / l22
        s = a52
        s -= l50 * l20
        s -= l51 * l21
        l52 = s / l22
        d = a33
        d -= l30 * l30
        d -= l31 * l31
        d -= l32 * l32
        ok = ok and d > tiny
        l33 = math.sqrt(d)
        s = a43
        s -= l40 * l30
        s -= l41 * l31
        s -= l42 * l32
        l43 = s / l33
        s = a53
        s -= l50 * l30
        s -= l51 * l31
        s -= l52 * l32
        l53 = s / l33
        d = a44
        d -= l40 * l40
        d -= l41 * l41
        d -= l42 * l42
        d -= l43 * l43
        ok = ok and d > tiny
        l44 = math.sqrt(d)
        s = a54
        s -= l50 * l40
        s -= l51 * l41
        s -= l52 * l42
        s -= l53 * l43
        l54 = s / l44
        d = a55
        d -= l50 * l50
        d -= l51 * l51
        d -= l52 * l52
        d -= l53 * l53
        d -= l54 * l54
        ok = ok and d > tiny
        l55 = math.sqrt(d)
        # Forward substitution L y = x.
        s = S[ix(x0, l)]
        y0 = s / l00
        s = S[ix(x0 + 1, l)]
        s -= l10 * y0
        y1 = s / l11
        s = S[ix(x0 + 2, l)]
        s -= l20 * y0
        s -= l21 * y1
        y2 = s / l22
        s = S[ix(x0 + 3, l)]
        s -= l30 * y0
        s -= l31 * y1
        s -= l32 * y2
        y3 = s / l33
        s = S[ix(x0 + 4, l)]
        s -= l40 * y0
        s -= l41 * y1
        s -= l42 * y2
        s -= l43 * y3
        y4 = s / l44
        s = S[ix(x0 + 5, l)]
        s -= l50 * y0
        s -= l51 * y1
        s -= l52 * y2
        s -= l53 * y3
        s -= l54 * y4
        y5 = s / l55
        # Back substitution L^T z = y.
        z5 = y5 / l55
        s = y4
        s -= l54 * z5
        z4 = s / l44
        s = y3
        s -= l43 * z4
        s -= l53 * z5
        z3 = s / l33
        s = y2
        s -= l32 * z3
        s -= l42 * z4
        s -= l52 * z5
        z2 = s / l22
        s = y1
        s -= l21 * z2
        s -= l31 * z3
        s -= l41 * z4
        s -= l51 * z5
        z1 = s / l11
        s = y0
        s -= l10 * z1
        s -= l20 * z2
        s -= l30 * z3
        s -= l40 * z4
        s -= l50 * z5
        z0 = s / l00
        # qd = J^T z, then eq. (12).
        sc = 1.0
        for c in range(M6):
            s = 0.0
            s += S[ix(j0 + c, l)] * z0
            s += S[ix(j0 + 6 + c, l)] * z1
            s += S[ix(j0 + 12 + c, l)] * z2
            s += S[ix(j0 + 18 + c, l)] * z3
            s += S[ix(j0 + 24 + c, l)] * z4
            s += S[ix(j0 + 30 + c, l)] * z5
            S[ix(out0 + c, l)] = s
        if scaling:
            sc = _scale_one(sc, S[ix(out0, l)], qm0)
            sc = _scale_one(sc, S[ix(out0 + 1, l)], qm1)
            sc = _scale_one(sc, S[ix(out0 + 2, l)], qm2)
            sc = _scale_one(sc, S[ix(out0 + 3, l)], qm3)
            sc = _scale_one(sc, S[ix(out0 + 4, l)], qm4)
            sc = _scale_one(sc, S[ix(out0 + 5, l)], qm5)
            for c in range(M6):
                S[ix(out0 + c, l)] *= sc
        S[ix(scale_row, l)] = sc
        S[ix(fail_row, l)] = 0.0 if ok else 1.0


@jit_inline
def _scale_one(s: float, qd: float, qd_max: float) -> float:
    """One entry of eq. (12)'s running minimum, as a select (:func:`~ckik_qp.linalg.kernels.uniform_scale_kernel`)."""
    a = abs(qd)
    r = qd_max / a
    return r if (a > 0.0 and r < s) else s


@jit_inline
def _chol3(a00: float, a10: float, a11: float, a20: float, a21: float, a22: float, ref: float) -> tuple:
    """:func:`~ckik_qp.linalg.kernels._cholesky` of a 3 x 3 matrix (lower triangle): ``(ok, l00, .., l22)``."""
    sc = ref
    sc = max(sc, a00)
    sc = max(sc, a11)
    sc = max(sc, a22)
    tiny = PINV_RCOND * sc
    d = a00
    ok = d > tiny
    l00 = math.sqrt(d)
    l10 = a10 / l00
    l20 = a20 / l00
    d = a11
    d -= l10 * l10
    ok = ok and d > tiny
    l11 = math.sqrt(d)
    s = a21
    s -= l20 * l10
    l21 = s / l11
    d = a22
    d -= l20 * l20
    d -= l21 * l21
    ok = ok and d > tiny
    l22 = math.sqrt(d)
    return ok, l00, l10, l11, l20, l21, l22


@jit_inline
def _chol3_solve(
    l00: float, l10: float, l11: float, l20: float, l21: float, l22: float, b0: float, b1: float, b2: float
) -> tuple[float, float, float]:
    """:func:`~ckik_qp.linalg.kernels._cholesky_solve` for ``m = 3``."""
    s = b0
    y0 = s / l00
    s = b1
    s -= l10 * y0
    y1 = s / l11
    s = b2
    s -= l20 * y0
    s -= l21 * y1
    y2 = s / l22
    s = y2
    o2 = s / l22
    s = y1
    s -= l21 * o2
    o1 = s / l11
    s = y0
    s -= l10 * o1
    s -= l20 * o2
    o0 = s / l00
    return o0, o1, o2


@jit_inline
def prioritized6_lanes(
    nact: int, T: FloatArray, j0: int, v0: int, w0: int, f0: int, m0: int, out0: int, fail_row: int, damping: float
) -> None:
    """Eq. (10) of :func:`~ckik_qp.linalg.kernels.prioritized_masked` on lanes, for ``n = 6`` (vectorised).

    Row ``f0 + c`` holds 1.0 where column ``c`` is free, else 0.0; ``j0``, ``v0`` (``v``),
    ``w0`` (``w``) and ``out0`` as in :func:`damped6_lanes`; rows ``m0 .. m0 + 17`` are
    scratch (``Jw P``). The skipped columns and entries of the scalar kernel are selects
    here (never a product added as 0, which could turn a ``-0`` sum into ``+0``).
    ``fail_row`` receives 1.0 where one of the Cholesky factorisations failed (the scalar
    kernel would have taken its ``eigh`` branch): that lane's ``qd`` is meaningless.
    """
    for l in range(nact):
        # Jv_F Jv_F^T + lambda I (A[3 i + k] += J[i, c] J[k, c] over the free columns).
        a00 = 0.0
        a10 = 0.0
        a11 = 0.0
        a20 = 0.0
        a21 = 0.0
        a22 = 0.0
        for c in range(M6):
            f = T[ix(f0 + c, l)] != 0.0
            k0 = T[ix(j0 + c, l)]
            k1 = T[ix(j0 + 6 + c, l)]
            k2 = T[ix(j0 + 12 + c, l)]
            a00 = a00 + k0 * k0 if f else a00
            a10 = a10 + k1 * k0 if f else a10
            a11 = a11 + k1 * k1 if f else a11
            a20 = a20 + k2 * k0 if f else a20
            a21 = a21 + k2 * k1 if f else a21
            a22 = a22 + k2 * k2 if f else a22
        a00 += damping
        a11 += damping
        a22 += damping
        ok, l00, l10, l11, l20, l21, l22 = _chol3(a00, a10, a11, a20, a21, a22, 0.0)
        # Ainv column by column (spd_inverse): i00 = Ainv[0, 0], ...
        i00, i10, i20 = _chol3_solve(l00, l10, l11, l20, l21, l22, 1.0, 0.0, 0.0)
        i01, i11, i21 = _chol3_solve(l00, l10, l11, l20, l21, l22, 0.0, 1.0, 0.0)
        i02, i12, i22 = _chol3_solve(l00, l10, l11, l20, l21, l22, 0.0, 0.0, 1.0)
        vv0 = T[ix(v0, l)]
        vv1 = T[ix(v0 + 1, l)]
        vv2 = T[ix(v0 + 2, l)]
        # Jv^dagger column by column (Jv_pinv[3c + k]) and q1 = Jv^dagger v, in registers.
        p00, p01, p02, q10 = _pinv_col(T, j0, f0, 0, l, i00, i10, i20, i01, i11, i21, i02, i12, i22, vv0, vv1, vv2)
        p10, p11, p12, q11 = _pinv_col(T, j0, f0, 1, l, i00, i10, i20, i01, i11, i21, i02, i12, i22, vv0, vv1, vv2)
        p20, p21, p22, q12 = _pinv_col(T, j0, f0, 2, l, i00, i10, i20, i01, i11, i21, i02, i12, i22, vv0, vv1, vv2)
        p30, p31, p32, q13 = _pinv_col(T, j0, f0, 3, l, i00, i10, i20, i01, i11, i21, i02, i12, i22, vv0, vv1, vv2)
        p40, p41, p42, q14 = _pinv_col(T, j0, f0, 4, l, i00, i10, i20, i01, i11, i21, i02, i12, i22, vv0, vv1, vv2)
        p50, p51, p52, q15 = _pinv_col(T, j0, f0, 5, l, i00, i10, i20, i01, i11, i21, i02, i12, i22, vv0, vv1, vv2)
        pa = (p00, p10, p20, p30, p40, p50)
        pb = (p01, p11, p21, p31, p41, p51)
        pc = (p02, p12, p22, p32, p42, p52)
        q1 = (q10, q11, q12, q13, q14, q15)
        # res = w - Jw q1 (every column), ref = |Jw_F|_F^2.
        res0 = _residual(T, j0, w0, 0, l, q1)
        res1 = _residual(T, j0, w0, 1, l, q1)
        res2 = _residual(T, j0, w0, 2, l, q1)
        ref = 0.0
        for c in range(M6):
            f = T[ix(f0 + c, l)] != 0.0
            for r in range(3):
                x = T[ix(j0 + 6 * (3 + r) + c, l)]
                ref = ref + x * x if f else ref
        # M = Jw P on the free columns (0 on the others), rows m0 + 6 r + c.
        for c in range(M6):
            fc = T[ix(f0 + c, l)] != 0.0
            jc0 = T[ix(j0 + c, l)]
            jc1 = T[ix(j0 + 6 + c, l)]
            jc2 = T[ix(j0 + 12 + c, l)]
            s0 = T[ix(j0 + 18 + c, l)]
            s1 = T[ix(j0 + 24 + c, l)]
            s2 = T[ix(j0 + 30 + c, l)]
            for j in range(M6):
                fj = T[ix(f0 + j, l)] != 0.0
                pj = pa[j] * jc0 + pb[j] * jc1 + pc[j] * jc2
                s0 = s0 - T[ix(j0 + 18 + j, l)] * pj if fj else s0
                s1 = s1 - T[ix(j0 + 24 + j, l)] * pj if fj else s1
                s2 = s2 - T[ix(j0 + 30 + j, l)] * pj if fj else s2
            T[ix(m0 + c, l)] = s0 if fc else 0.0
            T[ix(m0 + 6 + c, l)] = s1 if fc else 0.0
            T[ix(m0 + 12 + c, l)] = s2 if fc else 0.0
        # damped_solve_flat(M, n, free, res, damping, q2, ref).
        b00 = 0.0
        b10 = 0.0
        b11 = 0.0
        b20 = 0.0
        b21 = 0.0
        b22 = 0.0
        for c in range(M6):
            fc = T[ix(f0 + c, l)] != 0.0
            x0 = T[ix(m0 + c, l)]
            x1 = T[ix(m0 + 6 + c, l)]
            x2 = T[ix(m0 + 12 + c, l)]
            u0 = fc and x0 != 0.0
            u1 = fc and x1 != 0.0
            u2 = fc and x2 != 0.0
            b00 = b00 + x0 * x0 if u0 else b00
            b10 = b10 + x1 * x0 if u1 else b10
            b11 = b11 + x1 * x1 if u1 else b11
            b20 = b20 + x2 * x0 if u2 else b20
            b21 = b21 + x2 * x1 if u2 else b21
            b22 = b22 + x2 * x2 if u2 else b22
        b00 += damping
        b11 += damping
        b22 += damping
        ok2, n00, n10, n11, n20, n21, n22 = _chol3(b00, b10, b11, b20, b21, b22, ref)
        y0, y1, y2 = _chol3_solve(n00, n10, n11, n20, n21, n22, res0, res1, res2)
        for c in range(M6):
            fc = T[ix(f0 + c, l)] != 0.0
            s = 0.0
            s += T[ix(m0 + c, l)] * y0
            s += T[ix(m0 + 6 + c, l)] * y1
            s += T[ix(m0 + 12 + c, l)] * y2
            q2 = s if fc else 0.0
            T[ix(out0 + c, l)] = q1[c] + q2
        T[ix(fail_row, l)] = 0.0 if (ok and ok2) else 1.0


@jit_inline
def _residual(T: FloatArray, j0: int, w0: int, r: int, l: int, q1: tuple) -> float:
    """``w[r] - sum_c Jw[r, c] q1[c]``, every column, in order."""
    s = T[ix(w0 + r, l)]
    for c in range(M6):
        s -= T[ix(j0 + 6 * (3 + r) + c, l)] * q1[c]
    return s


@jit_inline
def _pinv_col(
    T: FloatArray,
    j0: int,
    f0: int,
    c: int,
    l: int,
    i00: float,
    i10: float,
    i20: float,
    i01: float,
    i11: float,
    i21: float,
    i02: float,
    i12: float,
    i22: float,
    v0: float,
    v1: float,
    v2: float,
) -> tuple[float, float, float, float]:
    """Column ``c`` of ``Jv^dagger`` (``Jv_pinv[3c + k]``, 0 for a fixed column) and ``q1[c]``."""
    f = T[ix(f0 + c, l)] != 0.0
    k0 = T[ix(j0 + c, l)]
    k1 = T[ix(j0 + 6 + c, l)]
    k2 = T[ix(j0 + 12 + c, l)]
    s = 0.0
    s += k0 * i00
    s += k1 * i10
    s += k2 * i20
    p0 = s if f else 0.0
    s = 0.0
    s += k0 * i01
    s += k1 * i11
    s += k2 * i21
    p1 = s if f else 0.0
    s = 0.0
    s += k0 * i02
    s += k1 * i12
    s += k2 * i22
    p2 = s if f else 0.0
    return p0, p1, p2, p0 * v0 + p1 * v1 + p2 * v2
