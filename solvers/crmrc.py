"""Clamped resolved motion rate control (CRMRC), the conventional baseline.

The baseline of "Dimension Reduced Instantaneous Inverse Kinematics for
Configuration Variable Limits of Continuum Manipulators" (2019, IEEE; the
paper), whose equation numbers are used here: the damped pseudoinverse solution
of eq. (3) with eq. (11),

.. math:: \\dot q = J^T (J J^T + \\lambda I)^{-1} [v; \\omega],

optionally scaled down by eq. (12); the loop then clamps any variable that the
update pushed past its limit (the "simply bounded at the limit" handling the
paper's Sec. II.B analyses with eq. 8).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ckik_qp import validation as val
from ckik_qp.compiled.jit import jit_noalloc
from ckik_qp.compiled.lanes import CAP, ix
from ckik_qp.compiled.workspace import workspace_size
from ckik_qp.ik import lanes as ln
from ckik_qp.ik.compiled_step import CompiledStep, step_kernel
from ckik_qp.ik.strategy import Strategy
from ckik_qp.linalg.kernels import damped_solve_masked, uniform_scale_kernel
from ckik_qp.linalg.lanes import damped6_lanes
from ckik_qp.validation import FloatArray


@jit_noalloc
def crmrc_velocity(
    J: FloatArray,
    v: FloatArray,
    w: FloatArray,
    damping: float,
    qd_max: FloatArray,
    scaling: bool,
    out: FloatArray,
    ws: FloatArray,
    free: Any,
) -> float:
    """CRMRC's joint velocity (eq. 11, then eq. 12 when ``scaling``); returns the scale.

    ``free`` is a boolean workspace of ``n`` entries (set to all-true here).
    """
    n = J.shape[1]
    free[:] = True
    twist = ws[0:6]
    for i in range(3):
        twist[i] = v[i]
        twist[3 + i] = w[i]
    damped_solve_masked(J, 0, 6, free, twist, damping, out, 0.0, ws[6:])
    s = 1.0
    if scaling:
        s = uniform_scale_kernel(out, qd_max)
        for i in range(n):
            out[i] *= s
    return s


@step_kernel(workspace_size=workspace_size, allocates=False)
def crmrc_step(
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
    """The compiled step (ABI of :mod:`ckik_qp.ik.compiled_step`); ``params = (damping, scaling)``.

    Holds nothing: the loop's guard clamps afterwards.
    """
    s = crmrc_velocity(J, v, w, params[0], qd_max, params[1] != 0.0, qd, ws, held)
    held[:] = False
    return s


#: Workspace of the scalar step a lane falls back to.
_LANE_WS = workspace_size(ln.N)


@ln.lane_kernel
def crmrc_lanes(
    nact: int,
    S: FloatArray,
    H: Any,
    lower: FloatArray,
    upper: FloatArray,
    qd_max: FloatArray,
    dt: float,
    params: FloatArray,
) -> None:
    """:func:`crmrc_step` on lanes (the lanes ABI of :mod:`ckik_qp.ik.lanes`), the same bits.

    The solve runs vectorised (:func:`~ckik_qp.linalg.lanes.damped6_lanes`); a lane whose
    Cholesky factorisation failed runs :func:`crmrc_velocity` itself (the ``eigh`` branch).
    """
    damping = params[0]
    scaling = params[1] != 0.0
    fail = ln.WS0
    damped6_lanes(nact, S, ln.J0, ln.TW0, ln.QD0, ln.SCALE, fail, damping, qd_max, scaling)
    for i in range(ln.N):
        for l in range(nact):
            H[i * CAP + l] = False
    J = np.empty((6, ln.N))
    v = np.empty(3)
    w = np.empty(3)
    out = np.empty(ln.N)
    free = np.empty(ln.N, np.bool_)
    ws = np.empty(_LANE_WS)
    for l in range(nact):
        if S[ix(fail, l)] != 0.0:
            for i in range(6):
                for c in range(ln.N):
                    J[i, c] = S[ix(ln.J0 + ln.N * i + c, l)]
            for i in range(3):
                v[i] = S[ix(ln.TW0 + i, l)]
                w[i] = S[ix(ln.TW0 + 3 + i, l)]
            S[ix(ln.SCALE, l)] = crmrc_velocity(J, v, w, damping, qd_max, scaling, out, ws, free)
            for c in range(ln.N):
                S[ix(ln.QD0 + c, l)] = out[c]


class CRMRC(Strategy):
    """Damped pseudoinverse RMRC; limits handled only by the loop's clamp.

    Args:
        damping: ``lambda`` of eq. (11), >= 0 (0 gives the Moore-Penrose solution).
        scaling: Apply the uniform scaling of eq. (12) so that no velocity limit
            is exceeded (default ``True``, as in DRM, so that the two differ only
            in how they treat position limits).
    """

    name = "crmrc"
    summary = "damped pseudoinverse, clamped at the limits after the update"

    def __init__(self, *, damping: float = 1e-6, scaling: bool = True) -> None:
        super().__init__(damping=damping)
        self.scaling = val.flag("scaling", scaling)

    def compiled_step(self) -> CompiledStep:
        return CompiledStep(crmrc_step, (self.damping, float(self.scaling)), crmrc_lanes)
