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
