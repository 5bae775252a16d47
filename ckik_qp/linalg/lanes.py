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

import numpy as np

from ckik_qp.compiled.jit import jit_inline, njit
from ckik_qp.compiled.lanes import CAP, ix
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


#: Rows of the lanes array of :func:`prioritized6_lanes`: ``J`` (``6 i + c``), ``v``, ``w``, the free
#: flags (1.0 free, 0.0 fixed), ``qd`` and the failure flag.
P_J0 = 0
P_V0 = 36
P_W0 = 39
P_F0 = 42
P_OUT0 = 48
P_FAIL = 54
P_ROWS = 55


def _prioritized6_lanes(nact: int, T: FloatArray, damping: float) -> None:
    """Eq. (10) of :func:`~ckik_qp.linalg.kernels.prioritized_masked` on lanes, for ``n = 6`` (vectorised).

    ``T`` is a lanes array with the rows ``P_*`` above. The skipped columns and entries of
    the scalar kernel are selects here (never a product added as 0, which could turn a
    ``-0`` sum into ``+0``). Row :data:`P_FAIL` receives 1.0 where one of the Cholesky
    factorisations failed (the scalar kernel would have taken its ``eigh`` branch): that
    lane's ``qd`` is meaningless.

    The body is written out term by term, in the order of the scalar kernel, with literal
    row numbers: no loop inside the loop over the lanes (LLVM does not unroll the 6 x 6
    nests, and the lane loop must be the innermost to vectorise) and no inlined helper with
    array indexing (numba retypes its caller at every inlined call: minutes for a body this
    size). It is compiled on its own, with ``error_model="numpy"``.
    """
    for l in range(nact):
        f0 = T[np.uint64(42 * CAP + l)] != 0.0
        f1 = T[np.uint64(43 * CAP + l)] != 0.0
        f2 = T[np.uint64(44 * CAP + l)] != 0.0
        f3 = T[np.uint64(45 * CAP + l)] != 0.0
        f4 = T[np.uint64(46 * CAP + l)] != 0.0
        f5 = T[np.uint64(47 * CAP + l)] != 0.0
        # Jv_F Jv_F^T + lambda I (A[3 i + k] += J[i, c] J[k, c] over the free columns, lower triangle).
        a00 = 0.0
        a10 = 0.0
        a11 = 0.0
        a20 = 0.0
        a21 = 0.0
        a22 = 0.0
        x0 = T[np.uint64(0 * CAP + l)]
        x1 = T[np.uint64(6 * CAP + l)]
        x2 = T[np.uint64(12 * CAP + l)]
        a00 = a00 + x0 * x0 if f0 else a00
        a10 = a10 + x1 * x0 if f0 else a10
        a11 = a11 + x1 * x1 if f0 else a11
        a20 = a20 + x2 * x0 if f0 else a20
        a21 = a21 + x2 * x1 if f0 else a21
        a22 = a22 + x2 * x2 if f0 else a22
        x0 = T[np.uint64(1 * CAP + l)]
        x1 = T[np.uint64(7 * CAP + l)]
        x2 = T[np.uint64(13 * CAP + l)]
        a00 = a00 + x0 * x0 if f1 else a00
        a10 = a10 + x1 * x0 if f1 else a10
        a11 = a11 + x1 * x1 if f1 else a11
        a20 = a20 + x2 * x0 if f1 else a20
        a21 = a21 + x2 * x1 if f1 else a21
        a22 = a22 + x2 * x2 if f1 else a22
        x0 = T[np.uint64(2 * CAP + l)]
        x1 = T[np.uint64(8 * CAP + l)]
        x2 = T[np.uint64(14 * CAP + l)]
        a00 = a00 + x0 * x0 if f2 else a00
        a10 = a10 + x1 * x0 if f2 else a10
        a11 = a11 + x1 * x1 if f2 else a11
        a20 = a20 + x2 * x0 if f2 else a20
        a21 = a21 + x2 * x1 if f2 else a21
        a22 = a22 + x2 * x2 if f2 else a22
        x0 = T[np.uint64(3 * CAP + l)]
        x1 = T[np.uint64(9 * CAP + l)]
        x2 = T[np.uint64(15 * CAP + l)]
        a00 = a00 + x0 * x0 if f3 else a00
        a10 = a10 + x1 * x0 if f3 else a10
        a11 = a11 + x1 * x1 if f3 else a11
        a20 = a20 + x2 * x0 if f3 else a20
        a21 = a21 + x2 * x1 if f3 else a21
        a22 = a22 + x2 * x2 if f3 else a22
        x0 = T[np.uint64(4 * CAP + l)]
        x1 = T[np.uint64(10 * CAP + l)]
        x2 = T[np.uint64(16 * CAP + l)]
        a00 = a00 + x0 * x0 if f4 else a00
        a10 = a10 + x1 * x0 if f4 else a10
        a11 = a11 + x1 * x1 if f4 else a11
        a20 = a20 + x2 * x0 if f4 else a20
        a21 = a21 + x2 * x1 if f4 else a21
        a22 = a22 + x2 * x2 if f4 else a22
        x0 = T[np.uint64(5 * CAP + l)]
        x1 = T[np.uint64(11 * CAP + l)]
        x2 = T[np.uint64(17 * CAP + l)]
        a00 = a00 + x0 * x0 if f5 else a00
        a10 = a10 + x1 * x0 if f5 else a10
        a11 = a11 + x1 * x1 if f5 else a11
        a20 = a20 + x2 * x0 if f5 else a20
        a21 = a21 + x2 * x1 if f5 else a21
        a22 = a22 + x2 * x2 if f5 else a22
        a00 += damping
        a11 += damping
        a22 += damping
        ok, l00, l10, l11, l20, l21, l22 = _chol3(a00, a10, a11, a20, a21, a22, 0.0)
        # Ainv column by column (spd_inverse): iRC = Ainv[R, C].
        i00, i10, i20 = _chol3_solve(l00, l10, l11, l20, l21, l22, 1.0, 0.0, 0.0)
        i01, i11, i21 = _chol3_solve(l00, l10, l11, l20, l21, l22, 0.0, 1.0, 0.0)
        i02, i12, i22 = _chol3_solve(l00, l10, l11, l20, l21, l22, 0.0, 0.0, 1.0)
        vv0 = T[np.uint64(36 * CAP + l)]
        vv1 = T[np.uint64(37 * CAP + l)]
        vv2 = T[np.uint64(38 * CAP + l)]
        # Jv^dagger (pCK = Jv_pinv[3 C + K], 0 on a fixed column) and q1 = Jv^dagger v.
        x0 = T[np.uint64(0 * CAP + l)]
        x1 = T[np.uint64(6 * CAP + l)]
        x2 = T[np.uint64(12 * CAP + l)]
        s = 0.0
        s += x0 * i00
        s += x1 * i10
        s += x2 * i20
        p00 = s if f0 else 0.0
        s = 0.0
        s += x0 * i01
        s += x1 * i11
        s += x2 * i21
        p01 = s if f0 else 0.0
        s = 0.0
        s += x0 * i02
        s += x1 * i12
        s += x2 * i22
        p02 = s if f0 else 0.0
        q10 = p00 * vv0 + p01 * vv1 + p02 * vv2
        x0 = T[np.uint64(1 * CAP + l)]
        x1 = T[np.uint64(7 * CAP + l)]
        x2 = T[np.uint64(13 * CAP + l)]
        s = 0.0
        s += x0 * i00
        s += x1 * i10
        s += x2 * i20
        p10 = s if f1 else 0.0
        s = 0.0
        s += x0 * i01
        s += x1 * i11
        s += x2 * i21
        p11 = s if f1 else 0.0
        s = 0.0
        s += x0 * i02
        s += x1 * i12
        s += x2 * i22
        p12 = s if f1 else 0.0
        q11 = p10 * vv0 + p11 * vv1 + p12 * vv2
        x0 = T[np.uint64(2 * CAP + l)]
        x1 = T[np.uint64(8 * CAP + l)]
        x2 = T[np.uint64(14 * CAP + l)]
        s = 0.0
        s += x0 * i00
        s += x1 * i10
        s += x2 * i20
        p20 = s if f2 else 0.0
        s = 0.0
        s += x0 * i01
        s += x1 * i11
        s += x2 * i21
        p21 = s if f2 else 0.0
        s = 0.0
        s += x0 * i02
        s += x1 * i12
        s += x2 * i22
        p22 = s if f2 else 0.0
        q12 = p20 * vv0 + p21 * vv1 + p22 * vv2
        x0 = T[np.uint64(3 * CAP + l)]
        x1 = T[np.uint64(9 * CAP + l)]
        x2 = T[np.uint64(15 * CAP + l)]
        s = 0.0
        s += x0 * i00
        s += x1 * i10
        s += x2 * i20
        p30 = s if f3 else 0.0
        s = 0.0
        s += x0 * i01
        s += x1 * i11
        s += x2 * i21
        p31 = s if f3 else 0.0
        s = 0.0
        s += x0 * i02
        s += x1 * i12
        s += x2 * i22
        p32 = s if f3 else 0.0
        q13 = p30 * vv0 + p31 * vv1 + p32 * vv2
        x0 = T[np.uint64(4 * CAP + l)]
        x1 = T[np.uint64(10 * CAP + l)]
        x2 = T[np.uint64(16 * CAP + l)]
        s = 0.0
        s += x0 * i00
        s += x1 * i10
        s += x2 * i20
        p40 = s if f4 else 0.0
        s = 0.0
        s += x0 * i01
        s += x1 * i11
        s += x2 * i21
        p41 = s if f4 else 0.0
        s = 0.0
        s += x0 * i02
        s += x1 * i12
        s += x2 * i22
        p42 = s if f4 else 0.0
        q14 = p40 * vv0 + p41 * vv1 + p42 * vv2
        x0 = T[np.uint64(5 * CAP + l)]
        x1 = T[np.uint64(11 * CAP + l)]
        x2 = T[np.uint64(17 * CAP + l)]
        s = 0.0
        s += x0 * i00
        s += x1 * i10
        s += x2 * i20
        p50 = s if f5 else 0.0
        s = 0.0
        s += x0 * i01
        s += x1 * i11
        s += x2 * i21
        p51 = s if f5 else 0.0
        s = 0.0
        s += x0 * i02
        s += x1 * i12
        s += x2 * i22
        p52 = s if f5 else 0.0
        q15 = p50 * vv0 + p51 * vv1 + p52 * vv2
        # res = w - Jw q1 (every column); ref = |Jw_F|_F^2.
        s = T[np.uint64(39 * CAP + l)]
        s -= T[np.uint64(18 * CAP + l)] * q10
        s -= T[np.uint64(19 * CAP + l)] * q11
        s -= T[np.uint64(20 * CAP + l)] * q12
        s -= T[np.uint64(21 * CAP + l)] * q13
        s -= T[np.uint64(22 * CAP + l)] * q14
        s -= T[np.uint64(23 * CAP + l)] * q15
        res0 = s
        s = T[np.uint64(40 * CAP + l)]
        s -= T[np.uint64(24 * CAP + l)] * q10
        s -= T[np.uint64(25 * CAP + l)] * q11
        s -= T[np.uint64(26 * CAP + l)] * q12
        s -= T[np.uint64(27 * CAP + l)] * q13
        s -= T[np.uint64(28 * CAP + l)] * q14
        s -= T[np.uint64(29 * CAP + l)] * q15
        res1 = s
        s = T[np.uint64(41 * CAP + l)]
        s -= T[np.uint64(30 * CAP + l)] * q10
        s -= T[np.uint64(31 * CAP + l)] * q11
        s -= T[np.uint64(32 * CAP + l)] * q12
        s -= T[np.uint64(33 * CAP + l)] * q13
        s -= T[np.uint64(34 * CAP + l)] * q14
        s -= T[np.uint64(35 * CAP + l)] * q15
        res2 = s
        ref = 0.0
        x = T[np.uint64(18 * CAP + l)]
        ref = ref + x * x if f0 else ref
        x = T[np.uint64(24 * CAP + l)]
        ref = ref + x * x if f0 else ref
        x = T[np.uint64(30 * CAP + l)]
        ref = ref + x * x if f0 else ref
        x = T[np.uint64(19 * CAP + l)]
        ref = ref + x * x if f1 else ref
        x = T[np.uint64(25 * CAP + l)]
        ref = ref + x * x if f1 else ref
        x = T[np.uint64(31 * CAP + l)]
        ref = ref + x * x if f1 else ref
        x = T[np.uint64(20 * CAP + l)]
        ref = ref + x * x if f2 else ref
        x = T[np.uint64(26 * CAP + l)]
        ref = ref + x * x if f2 else ref
        x = T[np.uint64(32 * CAP + l)]
        ref = ref + x * x if f2 else ref
        x = T[np.uint64(21 * CAP + l)]
        ref = ref + x * x if f3 else ref
        x = T[np.uint64(27 * CAP + l)]
        ref = ref + x * x if f3 else ref
        x = T[np.uint64(33 * CAP + l)]
        ref = ref + x * x if f3 else ref
        x = T[np.uint64(22 * CAP + l)]
        ref = ref + x * x if f4 else ref
        x = T[np.uint64(28 * CAP + l)]
        ref = ref + x * x if f4 else ref
        x = T[np.uint64(34 * CAP + l)]
        ref = ref + x * x if f4 else ref
        x = T[np.uint64(23 * CAP + l)]
        ref = ref + x * x if f5 else ref
        x = T[np.uint64(29 * CAP + l)]
        ref = ref + x * x if f5 else ref
        x = T[np.uint64(35 * CAP + l)]
        ref = ref + x * x if f5 else ref
        # M = Jw P on the free columns (mRC, 0 on a fixed column): Jw[:, c] - sum_{j free} Jw[:, j] P[j].
        x0 = T[np.uint64(0 * CAP + l)]
        x1 = T[np.uint64(6 * CAP + l)]
        x2 = T[np.uint64(12 * CAP + l)]
        s0 = T[np.uint64(18 * CAP + l)]
        s1 = T[np.uint64(24 * CAP + l)]
        s2 = T[np.uint64(30 * CAP + l)]
        p = p00 * x0 + p01 * x1 + p02 * x2
        s0 = s0 - T[np.uint64(18 * CAP + l)] * p if f0 else s0
        s1 = s1 - T[np.uint64(24 * CAP + l)] * p if f0 else s1
        s2 = s2 - T[np.uint64(30 * CAP + l)] * p if f0 else s2
        p = p10 * x0 + p11 * x1 + p12 * x2
        s0 = s0 - T[np.uint64(19 * CAP + l)] * p if f1 else s0
        s1 = s1 - T[np.uint64(25 * CAP + l)] * p if f1 else s1
        s2 = s2 - T[np.uint64(31 * CAP + l)] * p if f1 else s2
        p = p20 * x0 + p21 * x1 + p22 * x2
        s0 = s0 - T[np.uint64(20 * CAP + l)] * p if f2 else s0
        s1 = s1 - T[np.uint64(26 * CAP + l)] * p if f2 else s1
        s2 = s2 - T[np.uint64(32 * CAP + l)] * p if f2 else s2
        p = p30 * x0 + p31 * x1 + p32 * x2
        s0 = s0 - T[np.uint64(21 * CAP + l)] * p if f3 else s0
        s1 = s1 - T[np.uint64(27 * CAP + l)] * p if f3 else s1
        s2 = s2 - T[np.uint64(33 * CAP + l)] * p if f3 else s2
        p = p40 * x0 + p41 * x1 + p42 * x2
        s0 = s0 - T[np.uint64(22 * CAP + l)] * p if f4 else s0
        s1 = s1 - T[np.uint64(28 * CAP + l)] * p if f4 else s1
        s2 = s2 - T[np.uint64(34 * CAP + l)] * p if f4 else s2
        p = p50 * x0 + p51 * x1 + p52 * x2
        s0 = s0 - T[np.uint64(23 * CAP + l)] * p if f5 else s0
        s1 = s1 - T[np.uint64(29 * CAP + l)] * p if f5 else s1
        s2 = s2 - T[np.uint64(35 * CAP + l)] * p if f5 else s2
        m00 = s0 if f0 else 0.0
        m10 = s1 if f0 else 0.0
        m20 = s2 if f0 else 0.0
        x0 = T[np.uint64(1 * CAP + l)]
        x1 = T[np.uint64(7 * CAP + l)]
        x2 = T[np.uint64(13 * CAP + l)]
        s0 = T[np.uint64(19 * CAP + l)]
        s1 = T[np.uint64(25 * CAP + l)]
        s2 = T[np.uint64(31 * CAP + l)]
        p = p00 * x0 + p01 * x1 + p02 * x2
        s0 = s0 - T[np.uint64(18 * CAP + l)] * p if f0 else s0
        s1 = s1 - T[np.uint64(24 * CAP + l)] * p if f0 else s1
        s2 = s2 - T[np.uint64(30 * CAP + l)] * p if f0 else s2
        p = p10 * x0 + p11 * x1 + p12 * x2
        s0 = s0 - T[np.uint64(19 * CAP + l)] * p if f1 else s0
        s1 = s1 - T[np.uint64(25 * CAP + l)] * p if f1 else s1
        s2 = s2 - T[np.uint64(31 * CAP + l)] * p if f1 else s2
        p = p20 * x0 + p21 * x1 + p22 * x2
        s0 = s0 - T[np.uint64(20 * CAP + l)] * p if f2 else s0
        s1 = s1 - T[np.uint64(26 * CAP + l)] * p if f2 else s1
        s2 = s2 - T[np.uint64(32 * CAP + l)] * p if f2 else s2
        p = p30 * x0 + p31 * x1 + p32 * x2
        s0 = s0 - T[np.uint64(21 * CAP + l)] * p if f3 else s0
        s1 = s1 - T[np.uint64(27 * CAP + l)] * p if f3 else s1
        s2 = s2 - T[np.uint64(33 * CAP + l)] * p if f3 else s2
        p = p40 * x0 + p41 * x1 + p42 * x2
        s0 = s0 - T[np.uint64(22 * CAP + l)] * p if f4 else s0
        s1 = s1 - T[np.uint64(28 * CAP + l)] * p if f4 else s1
        s2 = s2 - T[np.uint64(34 * CAP + l)] * p if f4 else s2
        p = p50 * x0 + p51 * x1 + p52 * x2
        s0 = s0 - T[np.uint64(23 * CAP + l)] * p if f5 else s0
        s1 = s1 - T[np.uint64(29 * CAP + l)] * p if f5 else s1
        s2 = s2 - T[np.uint64(35 * CAP + l)] * p if f5 else s2
        m01 = s0 if f1 else 0.0
        m11 = s1 if f1 else 0.0
        m21 = s2 if f1 else 0.0
        x0 = T[np.uint64(2 * CAP + l)]
        x1 = T[np.uint64(8 * CAP + l)]
        x2 = T[np.uint64(14 * CAP + l)]
        s0 = T[np.uint64(20 * CAP + l)]
        s1 = T[np.uint64(26 * CAP + l)]
        s2 = T[np.uint64(32 * CAP + l)]
        p = p00 * x0 + p01 * x1 + p02 * x2
        s0 = s0 - T[np.uint64(18 * CAP + l)] * p if f0 else s0
        s1 = s1 - T[np.uint64(24 * CAP + l)] * p if f0 else s1
        s2 = s2 - T[np.uint64(30 * CAP + l)] * p if f0 else s2
        p = p10 * x0 + p11 * x1 + p12 * x2
        s0 = s0 - T[np.uint64(19 * CAP + l)] * p if f1 else s0
        s1 = s1 - T[np.uint64(25 * CAP + l)] * p if f1 else s1
        s2 = s2 - T[np.uint64(31 * CAP + l)] * p if f1 else s2
        p = p20 * x0 + p21 * x1 + p22 * x2
        s0 = s0 - T[np.uint64(20 * CAP + l)] * p if f2 else s0
        s1 = s1 - T[np.uint64(26 * CAP + l)] * p if f2 else s1
        s2 = s2 - T[np.uint64(32 * CAP + l)] * p if f2 else s2
        p = p30 * x0 + p31 * x1 + p32 * x2
        s0 = s0 - T[np.uint64(21 * CAP + l)] * p if f3 else s0
        s1 = s1 - T[np.uint64(27 * CAP + l)] * p if f3 else s1
        s2 = s2 - T[np.uint64(33 * CAP + l)] * p if f3 else s2
        p = p40 * x0 + p41 * x1 + p42 * x2
        s0 = s0 - T[np.uint64(22 * CAP + l)] * p if f4 else s0
        s1 = s1 - T[np.uint64(28 * CAP + l)] * p if f4 else s1
        s2 = s2 - T[np.uint64(34 * CAP + l)] * p if f4 else s2
        p = p50 * x0 + p51 * x1 + p52 * x2
        s0 = s0 - T[np.uint64(23 * CAP + l)] * p if f5 else s0
        s1 = s1 - T[np.uint64(29 * CAP + l)] * p if f5 else s1
        s2 = s2 - T[np.uint64(35 * CAP + l)] * p if f5 else s2
        m02 = s0 if f2 else 0.0
        m12 = s1 if f2 else 0.0
        m22 = s2 if f2 else 0.0
        x0 = T[np.uint64(3 * CAP + l)]
        x1 = T[np.uint64(9 * CAP + l)]
        x2 = T[np.uint64(15 * CAP + l)]
        s0 = T[np.uint64(21 * CAP + l)]
        s1 = T[np.uint64(27 * CAP + l)]
        s2 = T[np.uint64(33 * CAP + l)]
        p = p00 * x0 + p01 * x1 + p02 * x2
        s0 = s0 - T[np.uint64(18 * CAP + l)] * p if f0 else s0
        s1 = s1 - T[np.uint64(24 * CAP + l)] * p if f0 else s1
        s2 = s2 - T[np.uint64(30 * CAP + l)] * p if f0 else s2
        p = p10 * x0 + p11 * x1 + p12 * x2
        s0 = s0 - T[np.uint64(19 * CAP + l)] * p if f1 else s0
        s1 = s1 - T[np.uint64(25 * CAP + l)] * p if f1 else s1
        s2 = s2 - T[np.uint64(31 * CAP + l)] * p if f1 else s2
        p = p20 * x0 + p21 * x1 + p22 * x2
        s0 = s0 - T[np.uint64(20 * CAP + l)] * p if f2 else s0
        s1 = s1 - T[np.uint64(26 * CAP + l)] * p if f2 else s1
        s2 = s2 - T[np.uint64(32 * CAP + l)] * p if f2 else s2
        p = p30 * x0 + p31 * x1 + p32 * x2
        s0 = s0 - T[np.uint64(21 * CAP + l)] * p if f3 else s0
        s1 = s1 - T[np.uint64(27 * CAP + l)] * p if f3 else s1
        s2 = s2 - T[np.uint64(33 * CAP + l)] * p if f3 else s2
        p = p40 * x0 + p41 * x1 + p42 * x2
        s0 = s0 - T[np.uint64(22 * CAP + l)] * p if f4 else s0
        s1 = s1 - T[np.uint64(28 * CAP + l)] * p if f4 else s1
        s2 = s2 - T[np.uint64(34 * CAP + l)] * p if f4 else s2
        p = p50 * x0 + p51 * x1 + p52 * x2
        s0 = s0 - T[np.uint64(23 * CAP + l)] * p if f5 else s0
        s1 = s1 - T[np.uint64(29 * CAP + l)] * p if f5 else s1
        s2 = s2 - T[np.uint64(35 * CAP + l)] * p if f5 else s2
        m03 = s0 if f3 else 0.0
        m13 = s1 if f3 else 0.0
        m23 = s2 if f3 else 0.0
        x0 = T[np.uint64(4 * CAP + l)]
        x1 = T[np.uint64(10 * CAP + l)]
        x2 = T[np.uint64(16 * CAP + l)]
        s0 = T[np.uint64(22 * CAP + l)]
        s1 = T[np.uint64(28 * CAP + l)]
        s2 = T[np.uint64(34 * CAP + l)]
        p = p00 * x0 + p01 * x1 + p02 * x2
        s0 = s0 - T[np.uint64(18 * CAP + l)] * p if f0 else s0
        s1 = s1 - T[np.uint64(24 * CAP + l)] * p if f0 else s1
        s2 = s2 - T[np.uint64(30 * CAP + l)] * p if f0 else s2
        p = p10 * x0 + p11 * x1 + p12 * x2
        s0 = s0 - T[np.uint64(19 * CAP + l)] * p if f1 else s0
        s1 = s1 - T[np.uint64(25 * CAP + l)] * p if f1 else s1
        s2 = s2 - T[np.uint64(31 * CAP + l)] * p if f1 else s2
        p = p20 * x0 + p21 * x1 + p22 * x2
        s0 = s0 - T[np.uint64(20 * CAP + l)] * p if f2 else s0
        s1 = s1 - T[np.uint64(26 * CAP + l)] * p if f2 else s1
        s2 = s2 - T[np.uint64(32 * CAP + l)] * p if f2 else s2
        p = p30 * x0 + p31 * x1 + p32 * x2
        s0 = s0 - T[np.uint64(21 * CAP + l)] * p if f3 else s0
        s1 = s1 - T[np.uint64(27 * CAP + l)] * p if f3 else s1
        s2 = s2 - T[np.uint64(33 * CAP + l)] * p if f3 else s2
        p = p40 * x0 + p41 * x1 + p42 * x2
        s0 = s0 - T[np.uint64(22 * CAP + l)] * p if f4 else s0
        s1 = s1 - T[np.uint64(28 * CAP + l)] * p if f4 else s1
        s2 = s2 - T[np.uint64(34 * CAP + l)] * p if f4 else s2
        p = p50 * x0 + p51 * x1 + p52 * x2
        s0 = s0 - T[np.uint64(23 * CAP + l)] * p if f5 else s0
        s1 = s1 - T[np.uint64(29 * CAP + l)] * p if f5 else s1
        s2 = s2 - T[np.uint64(35 * CAP + l)] * p if f5 else s2
        m04 = s0 if f4 else 0.0
        m14 = s1 if f4 else 0.0
        m24 = s2 if f4 else 0.0
        x0 = T[np.uint64(5 * CAP + l)]
        x1 = T[np.uint64(11 * CAP + l)]
        x2 = T[np.uint64(17 * CAP + l)]
        s0 = T[np.uint64(23 * CAP + l)]
        s1 = T[np.uint64(29 * CAP + l)]
        s2 = T[np.uint64(35 * CAP + l)]
        p = p00 * x0 + p01 * x1 + p02 * x2
        s0 = s0 - T[np.uint64(18 * CAP + l)] * p if f0 else s0
        s1 = s1 - T[np.uint64(24 * CAP + l)] * p if f0 else s1
        s2 = s2 - T[np.uint64(30 * CAP + l)] * p if f0 else s2
        p = p10 * x0 + p11 * x1 + p12 * x2
        s0 = s0 - T[np.uint64(19 * CAP + l)] * p if f1 else s0
        s1 = s1 - T[np.uint64(25 * CAP + l)] * p if f1 else s1
        s2 = s2 - T[np.uint64(31 * CAP + l)] * p if f1 else s2
        p = p20 * x0 + p21 * x1 + p22 * x2
        s0 = s0 - T[np.uint64(20 * CAP + l)] * p if f2 else s0
        s1 = s1 - T[np.uint64(26 * CAP + l)] * p if f2 else s1
        s2 = s2 - T[np.uint64(32 * CAP + l)] * p if f2 else s2
        p = p30 * x0 + p31 * x1 + p32 * x2
        s0 = s0 - T[np.uint64(21 * CAP + l)] * p if f3 else s0
        s1 = s1 - T[np.uint64(27 * CAP + l)] * p if f3 else s1
        s2 = s2 - T[np.uint64(33 * CAP + l)] * p if f3 else s2
        p = p40 * x0 + p41 * x1 + p42 * x2
        s0 = s0 - T[np.uint64(22 * CAP + l)] * p if f4 else s0
        s1 = s1 - T[np.uint64(28 * CAP + l)] * p if f4 else s1
        s2 = s2 - T[np.uint64(34 * CAP + l)] * p if f4 else s2
        p = p50 * x0 + p51 * x1 + p52 * x2
        s0 = s0 - T[np.uint64(23 * CAP + l)] * p if f5 else s0
        s1 = s1 - T[np.uint64(29 * CAP + l)] * p if f5 else s1
        s2 = s2 - T[np.uint64(35 * CAP + l)] * p if f5 else s2
        m05 = s0 if f5 else 0.0
        m15 = s1 if f5 else 0.0
        m25 = s2 if f5 else 0.0
        # damped_solve_flat(M, n, free, res, damping, q2, ref): rows i with M[i, c] = 0 add nothing.
        b00 = 0.0
        b10 = 0.0
        b11 = 0.0
        b20 = 0.0
        b21 = 0.0
        b22 = 0.0
        u0 = f0 and m00 != 0.0
        u1 = f0 and m10 != 0.0
        u2 = f0 and m20 != 0.0
        b00 = b00 + m00 * m00 if u0 else b00
        b10 = b10 + m10 * m00 if u1 else b10
        b11 = b11 + m10 * m10 if u1 else b11
        b20 = b20 + m20 * m00 if u2 else b20
        b21 = b21 + m20 * m10 if u2 else b21
        b22 = b22 + m20 * m20 if u2 else b22
        u0 = f1 and m01 != 0.0
        u1 = f1 and m11 != 0.0
        u2 = f1 and m21 != 0.0
        b00 = b00 + m01 * m01 if u0 else b00
        b10 = b10 + m11 * m01 if u1 else b10
        b11 = b11 + m11 * m11 if u1 else b11
        b20 = b20 + m21 * m01 if u2 else b20
        b21 = b21 + m21 * m11 if u2 else b21
        b22 = b22 + m21 * m21 if u2 else b22
        u0 = f2 and m02 != 0.0
        u1 = f2 and m12 != 0.0
        u2 = f2 and m22 != 0.0
        b00 = b00 + m02 * m02 if u0 else b00
        b10 = b10 + m12 * m02 if u1 else b10
        b11 = b11 + m12 * m12 if u1 else b11
        b20 = b20 + m22 * m02 if u2 else b20
        b21 = b21 + m22 * m12 if u2 else b21
        b22 = b22 + m22 * m22 if u2 else b22
        u0 = f3 and m03 != 0.0
        u1 = f3 and m13 != 0.0
        u2 = f3 and m23 != 0.0
        b00 = b00 + m03 * m03 if u0 else b00
        b10 = b10 + m13 * m03 if u1 else b10
        b11 = b11 + m13 * m13 if u1 else b11
        b20 = b20 + m23 * m03 if u2 else b20
        b21 = b21 + m23 * m13 if u2 else b21
        b22 = b22 + m23 * m23 if u2 else b22
        u0 = f4 and m04 != 0.0
        u1 = f4 and m14 != 0.0
        u2 = f4 and m24 != 0.0
        b00 = b00 + m04 * m04 if u0 else b00
        b10 = b10 + m14 * m04 if u1 else b10
        b11 = b11 + m14 * m14 if u1 else b11
        b20 = b20 + m24 * m04 if u2 else b20
        b21 = b21 + m24 * m14 if u2 else b21
        b22 = b22 + m24 * m24 if u2 else b22
        u0 = f5 and m05 != 0.0
        u1 = f5 and m15 != 0.0
        u2 = f5 and m25 != 0.0
        b00 = b00 + m05 * m05 if u0 else b00
        b10 = b10 + m15 * m05 if u1 else b10
        b11 = b11 + m15 * m15 if u1 else b11
        b20 = b20 + m25 * m05 if u2 else b20
        b21 = b21 + m25 * m15 if u2 else b21
        b22 = b22 + m25 * m25 if u2 else b22
        b00 += damping
        b11 += damping
        b22 += damping
        ok2, n00, n10, n11, n20, n21, n22 = _chol3(b00, b10, b11, b20, b21, b22, ref)
        y0, y1, y2 = _chol3_solve(n00, n10, n11, n20, n21, n22, res0, res1, res2)
        s = 0.0
        s += m00 * y0
        s += m10 * y1
        s += m20 * y2
        T[np.uint64(48 * CAP + l)] = q10 + (s if f0 else 0.0)
        s = 0.0
        s += m01 * y0
        s += m11 * y1
        s += m21 * y2
        T[np.uint64(49 * CAP + l)] = q11 + (s if f1 else 0.0)
        s = 0.0
        s += m02 * y0
        s += m12 * y1
        s += m22 * y2
        T[np.uint64(50 * CAP + l)] = q12 + (s if f2 else 0.0)
        s = 0.0
        s += m03 * y0
        s += m13 * y1
        s += m23 * y2
        T[np.uint64(51 * CAP + l)] = q13 + (s if f3 else 0.0)
        s = 0.0
        s += m04 * y0
        s += m14 * y1
        s += m24 * y2
        T[np.uint64(52 * CAP + l)] = q14 + (s if f4 else 0.0)
        s = 0.0
        s += m05 * y0
        s += m15 * y1
        s += m25 * y2
        T[np.uint64(53 * CAP + l)] = q15 + (s if f5 else 0.0)
        T[np.uint64(54 * CAP + l)] = 0.0 if (ok and ok2) else 1.0


#: :func:`_prioritized6_lanes`, compiled (called by the lane kernels; not inlined).
prioritized6_lanes = njit(_prioritized6_lanes, error_model="numpy")
