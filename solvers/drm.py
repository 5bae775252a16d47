"""The dimension-reduced method (DRM) of the paper, Sec. II.B and Fig. 3.

The paper is "Dimension Reduced Instantaneous Inverse Kinematics for
Configuration Variable Limits of Continuum Manipulators" (2019, IEEE). One
iteration:

1. start with every variable free;
2. solve for the free variables' velocity with the reduced Jacobian (eq. 9):
   the damped pseudoinverse of eq. (11) while at least as many variables are
   free as there are task dimensions, the position-over-orientation prioritized
   solution of eq. (10) (damped as eq. 11) when fewer are (the paper applies
   eq. 10 "when the number of the remaining configuration variables is less than
   the dimension of the desired task vector"; ``priority="always"`` uses it in
   every iteration);
3. scale by eq. (12);
4. drop every free variable whose update (eq. 13) would leave its limits and
   repeat from 2 until none would. Dropped variables keep their value; a variable
   at its limit whose step points inward stays free.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ckik_qp import validation as val
from ckik_qp.compiled.jit import jit_inline, jit_noalloc
from ckik_qp.compiled.lanes import CAP, ix
from ckik_qp.compiled.workspace import workspace_size
from ckik_qp.ik import lanes as ln
from ckik_qp.ik.compiled_step import CompiledStep, step_kernel
from ckik_qp.ik.strategy import Strategy
from ckik_qp.linalg.kernels import damped_solve_masked, prioritized_masked, uniform_scale_kernel
from ckik_qp.linalg.lanes import P_F0, P_FAIL, P_J0, P_OUT0, P_ROWS, P_V0, P_W0, damped6_lanes, prioritized6_lanes
from ckik_qp.validation import FloatArray

PRIORITY_MODES = ("reduced", "always")


@jit_noalloc
def drm_velocity(
    q: FloatArray,
    J: FloatArray,
    v: FloatArray,
    w: FloatArray,
    lower: FloatArray,
    upper: FloatArray,
    qd_max: FloatArray,
    dt: float,
    damping: float,
    scaling: bool,
    always: bool,
    out: FloatArray,
    free: Any,
    ws: FloatArray,
) -> float:
    """DRM's joint velocity (Sec. II.B, Fig. 3); ``free`` receives the free mask.

    Returns the scale of eq. (12). The limit test is ``q + dt qd`` computed exactly
    as :func:`ckik_qp.ik.strategy.integrate` does.
    """
    n = q.shape[0]
    m = 6  # rows of J (a literal: the solves below then unroll, as in crmrc_velocity)
    for i in range(n):
        free[i] = True
    twist = ws[0:6]
    for i in range(3):
        twist[i] = v[i]
        twist[3 + i] = w[i]
    rest = ws[6:]
    s = 1.0
    while True:
        k = 0
        for i in range(n):
            if free[i]:
                k += 1
        if k == 0:
            for i in range(n):
                out[i] = 0.0
            return 1.0
        if always or k < m:
            prioritized_masked(J, free, v, w, damping, out, rest)
        else:
            damped_solve_masked(J, 0, m, free, twist, damping, out, 0.0, rest)
        s = 1.0
        if scaling:
            s = uniform_scale_kernel(out, qd_max)
            for i in range(n):
                out[i] *= s
        dropped = False
        for i in range(n):
            if free[i]:
                qn = q[i] + dt * out[i]
                if qn > upper[i] or qn < lower[i]:
                    free[i] = False
                    dropped = True
        if not dropped:
            return s


@step_kernel(workspace_size=workspace_size, allocates=False)
def drm_step(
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
    """The compiled step (ABI of :mod:`ckik_qp.ik.compiled_step`); ``params = (damping, scaling, always)``.

    ``held`` receives the dropped variables (the complement of the free mask).
    """
    s = drm_velocity(q, J, v, w, lower, upper, qd_max, dt, params[0], params[1] != 0.0, params[2] != 0.0, qd, held, ws)
    for i in range(held.shape[0]):
        held[i] = not held[i]
    return s


#: Workspace of the scalar step a lane falls back to.
_LANE_WS = workspace_size(ln.N)
#: Rows of the array of the lanes in DRM's later passes: those of eq. (10) on lanes, then ``q``.
_TJ0 = P_J0
_TV0 = P_V0
_TW0 = P_W0
_TF0 = P_F0
_TOUT0 = P_OUT0
_TFAIL = P_FAIL
_TQ0 = P_ROWS
_TROWS = _TQ0 + ln.N


@jit_inline
def _later_passes(
    S: FloatArray,
    H: Any,
    T: FloatArray,
    lane: Any,
    m: int,
    lower: FloatArray,
    upper: FloatArray,
    qd_max: FloatArray,
    dt: float,
    damping: float,
    scaling: bool,
    redo: int,
) -> None:
    """DRM's passes after the first for the ``m`` lanes gathered into ``T`` (lane ``j`` is ``S``'s lane ``lane[j]``).

    Each pass is :func:`drm_velocity`'s loop body: no free variable left gives 0 (scale 1);
    else eq. (10) (:func:`~ckik_qp.linalg.lanes.prioritized6_lanes`, vectorised, as fewer than six
    variables are free), eq. (12), and the limit test, lane by lane. A lane whose pass drops
    nothing is written back to ``S`` and leaves ``T`` (swap-remove); a lane whose factorisation
    failed is marked in row ``redo`` of ``S`` (it runs :func:`drm_velocity` itself afterwards).
    Inlined into :func:`drm_lanes`, so compiled with its ``error_model="numpy"``: a division by
    zero in a lane whose factorisation failed gives a NaN that is never used, not an exception.
    """
    o = np.empty(ln.N)
    while m > 0:
        j = 0
        while j < m:  # no free variable left: qd = 0, scale 1
            k = 0
            for c in range(ln.N):
                if T[ix(_TF0 + c, j)] != 0.0:
                    k += 1
            if k > 0:
                j += 1
                continue
            l = lane[j]
            for c in range(ln.N):
                S[ix(ln.QD0 + c, l)] = 0.0
                H[c * CAP + l] = True
            S[ix(ln.SCALE, l)] = 1.0
            m -= 1
            _move(T, lane, m, j)
        if m == 0:
            return
        prioritized6_lanes(m, T, damping)
        j = 0
        while j < m:
            l = lane[j]
            done = T[ix(_TFAIL, j)] != 0.0
            if done:
                S[ix(redo, l)] = 1.0
            else:
                for c in range(ln.N):
                    o[c] = T[ix(_TOUT0 + c, j)]
                sc = 1.0
                if scaling:
                    sc = uniform_scale_kernel(o, qd_max)
                    for c in range(ln.N):
                        o[c] *= sc
                dropped = False
                for c in range(ln.N):
                    if T[ix(_TF0 + c, j)] != 0.0:
                        qn = T[ix(_TQ0 + c, j)] + dt * o[c]
                        if qn > upper[c] or qn < lower[c]:
                            T[ix(_TF0 + c, j)] = 0.0
                            dropped = True
                if not dropped:
                    done = True
                    for c in range(ln.N):
                        S[ix(ln.QD0 + c, l)] = o[c]
                        H[c * CAP + l] = T[ix(_TF0 + c, j)] == 0.0
                    S[ix(ln.SCALE, l)] = sc
            if done:
                m -= 1
                _move(T, lane, m, j)
            else:
                j += 1


@jit_inline
def _move(T: FloatArray, lane: Any, src: int, dst: int) -> None:
    """Move lane ``src`` of ``T`` into lane ``dst``."""
    if src != dst:
        for r in range(_TROWS):
            T[ix(r, dst)] = T[ix(r, src)]
        lane[dst] = lane[src]


@ln.lane_kernel
def drm_lanes(
    nact: int,
    S: FloatArray,
    H: Any,
    lower: FloatArray,
    upper: FloatArray,
    qd_max: FloatArray,
    dt: float,
    params: FloatArray,
) -> None:
    """:func:`drm_step` on lanes (the lanes ABI of :mod:`ckik_qp.ik.lanes`), the same bits.

    DRM's first pass (every variable free: with ``n = 6`` the plain eq. 11, then eq. 12)
    runs vectorised for every lane (:func:`~ckik_qp.linalg.lanes.damped6_lanes`), with
    the limit test of its update as a select. The lanes where that pass drops a
    variable (about one iteration in seven on uniform pairs) are gathered into a second
    lanes array and run the later passes there (:func:`_later_passes`: eq. 10 vectorised,
    the variable-freezing test lane by lane). A lane whose factorisation fails in any pass,
    and every lane with ``priority="always"``, runs :func:`drm_velocity` itself, from the start.
    """
    damping = params[0]
    scaling = params[1] != 0.0
    always = params[2] != 0.0
    redo = ln.WS0
    for i in range(ln.N):
        for l in range(nact):
            H[i * CAP + l] = False
    if always:
        for l in range(nact):
            S[ix(redo, l)] = 1.0
    else:
        damped6_lanes(nact, S, ln.J0, ln.TW0, ln.QD0, ln.SCALE, redo, damping, qd_max, scaling)
        T = np.empty(_TROWS * CAP)
        lane = np.empty(CAP, np.int64)
        m = 0
        for l in range(nact):
            if S[ix(redo, l)] != 0.0:
                continue
            dropped = False
            for i in range(ln.N):
                qn = S[ix(ln.Q0 + i, l)] + dt * S[ix(ln.QD0 + i, l)]
                out = qn > upper[i] or qn < lower[i]
                T[ix(_TF0 + i, m)] = 0.0 if out else 1.0
                dropped = dropped or out
            if dropped:
                for r in range(6 * ln.N):
                    T[ix(_TJ0 + r, m)] = S[ix(ln.J0 + r, l)]
                for r in range(3):
                    T[ix(_TV0 + r, m)] = S[ix(ln.TW0 + r, l)]
                    T[ix(_TW0 + r, m)] = S[ix(ln.TW0 + 3 + r, l)]
                for r in range(ln.N):
                    T[ix(_TQ0 + r, m)] = S[ix(ln.Q0 + r, l)]
                lane[m] = l
                m += 1
        _later_passes(S, H, T, lane, m, lower, upper, qd_max, dt, damping, scaling, redo)
    q = np.empty(ln.N)
    J = np.empty((6, ln.N))
    v = np.empty(3)
    w = np.empty(3)
    out = np.empty(ln.N)
    free = np.empty(ln.N, np.bool_)
    ws = np.empty(_LANE_WS)
    for l in range(nact):
        if S[ix(redo, l)] != 0.0:
            for c in range(ln.N):
                q[c] = S[ix(ln.Q0 + c, l)]
            for i in range(6):
                for c in range(ln.N):
                    J[i, c] = S[ix(ln.J0 + ln.N * i + c, l)]
            for i in range(3):
                v[i] = S[ix(ln.TW0 + i, l)]
                w[i] = S[ix(ln.TW0 + 3 + i, l)]
            S[ix(ln.SCALE, l)] = drm_velocity(
                q, J, v, w, lower, upper, qd_max, dt, damping, scaling, always, out, free, ws
            )
            for c in range(ln.N):
                S[ix(ln.QD0 + c, l)] = out[c]
                H[c * CAP + l] = not free[c]


class DRM(Strategy):
    """Dimension reduction with scaling (the paper's method).

    Args:
        damping: ``lambda`` of eq. (11), >= 0.
        scaling: Apply the uniform scaling of eq. (12) (default ``True``).
        priority: ``"reduced"`` (default): eq. (10) only when fewer variables are
            free than the 6 task dimensions, plain eq. (11) otherwise;
            ``"always"``: eq. (10) in every iteration.
    """

    name = "drm"
    summary = "dimension reduction: drop variables that would pass a limit (paper)"

    def __init__(self, *, damping: float = 1e-6, scaling: bool = True, priority: str = "reduced") -> None:
        super().__init__(damping=damping)
        self.scaling = val.flag("scaling", scaling)
        self.priority = val.choice("priority", priority, PRIORITY_MODES)

    def compiled_step(self) -> CompiledStep:
        return CompiledStep(drm_step, (self.damping, float(self.scaling), float(self.priority == "always")), drm_lanes)
