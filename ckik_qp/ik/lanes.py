"""The lanes engine: trials side by side in SIMD lanes (structure of arrays), same bits as the compiled loop.

The compiled loop of :mod:`ckik_qp.ik.engine` runs trials one after another with
scalar code. This engine keeps up to :data:`~ckik_qp.compiled.lanes.CAP`
running trials in one flat array ``S`` (row ``r`` of lane ``l`` at
``S[r * CAP + l]``, :mod:`ckik_qp.compiled.lanes`) and runs them in lockstep:

1. fill the free lanes with trials that have not started;
2. evaluate every lane: FK, Jacobian, error and twist as loops over the lanes
   (the transcendental functions lane by lane through the scalar kernels of
   :mod:`ckik_qp.model.kernels`, everything else vectorised), then the stop tests;
3. write every finished lane back into :class:`~ckik_qp.ik.rules.Trials` and
   move the last lane into its place (swap-remove), so the running lanes stay
   a prefix ``0 .. nact - 1``;
4. the strategy's *lane kernel* (:class:`LaneKernel`) computes every lane's
   velocity in one call, or defers lanes to the strategy's scalar step, which
   the engine then runs lane by lane (:func:`_deferred_steps`); lanes whose step
   failed or is not finite end;
5. the guarded update, the reflections and the tallies, vectorised; back to 1.

Each trial meets the operations of :func:`~ckik_qp.ik.rules.evaluate_trial` and
:func:`~ckik_qp.ik.rules.advance_trial` in the same order (no fast-math, no
reassociation; branches become selects, the rare branches call the scalar
kernels), so its outcome, iterations, configuration, errors, divergence and
tallies are those of the compiled loop, bit for bit (``tests/test_lanes.py``).

The rows are laid out for robots of :data:`SEGMENTS` segments (``n = N``), so
that every row number is a compile-time constant; a run that the engine does not
support (:func:`supports`) goes to the compiled loop. The lanes ABI of a
strategy's kernel::

    lanes_step(nact, S, H, lower, upper, qd_max, dt, params) -> None

reads rows :data:`Q0` (``q``), :data:`J0` (``J[i, c]`` at ``J0 + N i + c``) and
:data:`TW0` (``[v; w]``) of lanes ``0 .. nact - 1``, writes rows :data:`QD0`
(``qd``), :data:`SCALE` and the status row :data:`STATE0` (as the scalar ABI's
``state[STATUS]``), and ``H[i * CAP + l]`` (``held``); rows :data:`WS0` ..
``WS0 + WS_ROWS - 1`` are its scratch. Instead of computing a lane, it may set
the lane's row :data:`DEFER` to 1 (the engine zeroes it before the call): the
engine then runs the strategy's step of the compiled-step ABI
(:mod:`ckik_qp.ik.compiled_step`) for that lane, on the lane's ``q``, ``J``,
``[v; w]`` and state rows (the trial's state, :data:`STATE_ROWS` of them at
most), which is the loop's call on the same inputs, so the same bits.

A strategy whose step has no lane kernel runs with :data:`defer_all`, which
defers every lane: its own computation (active sets, branches) runs as scalar
code, lane after lane, while the FK, Jacobian, twist, stop tests and update of
every lane run vectorised around it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

from ckik_qp.compiled.jit import HAVE_NUMBA, is_cached, jit_inline, njit
from ckik_qp.compiled.lanes import CAP, ix
from ckik_qp.ik import rules
from ckik_qp.ik.rules import Constants, Limits, Trials
from ckik_qp.model.kernels import arc_scalar, log_so3_flat
from ckik_qp.validation import FloatArray

#: Segments of the robots the layout is for, and their variables.
SEGMENTS = 2
N = 2 + 2 * SEGMENTS
#: Rows of the lanes array (float64).
Q0 = 0
J0 = Q0 + N
TW0 = J0 + 6 * N
QD0 = TW0 + 6
SCALE = QD0 + N
STATE0 = SCALE + 1
#: Rows of a lane's step state: room for the state of every shipped strategy's step on a robot of
#: :data:`SEGMENTS` segments (the largest, ``radial``'s, has 26 entries); a step whose state is
#: larger runs in the compiled loop (:func:`supports`).
STATE_ROWS = 32
TP0 = STATE0 + STATE_ROWS
TR0 = TP0 + 3
PE = TR0 + 9
OE = PE + 1
BEST = OE + 1
DIV = BEST + 1
MAXLV = DIV + 1
TRIG0 = MAXLV + 1  # cos phi, sin phi, then per segment fs, fc, dfs, dfc, sin, cos, 1 - cos, cos delta, sin delta
PEND0 = TRIG0 + 2 + 9 * SEGMENTS
ERR0 = PEND0 + 3 * SEGMENTS
EM0 = ERR0 + 3
V0 = EM0 + 9
SN = V0 + 3
CS = SN + 1
ANG = CS + 1
RV0 = ANG + 1
ER = RV0 + 3
FIN = ER + 1
WORST = FIN + 1
MOVED = WORST + 1
REFL = MOVED + 1
DEFER = REFL + 1  # 1: the engine runs the strategy's scalar step for this lane (:func:`_deferred_steps`)
WS0 = DEFER + 1
#: Scratch rows of a lane kernel.
WS_ROWS = 16
ROWS = WS0 + WS_ROWS
#: Rows of the integer lanes array.
I_IDX = 0
I_UPD = 1
I_LV = 2
I_REFL = 3
I_STILL = 4
I_CODE = 5
I_FRESH = 6
IROWS = 7

_RARE_COS = -0.99  # log_so3_flat's branch for angles near pi


def lanes_signature() -> Any:
    """The numba signature of a lane kernel (see the module docstring)."""
    from numba import types

    v1 = types.float64[::1]
    return types.void(types.int64, v1, types.boolean[::1], v1, v1, v1, types.float64, v1)


@dataclass(frozen=True, eq=False)
class LaneKernel:
    """A strategy's lane kernel (the lanes ABI of :mod:`ckik_qp.ik.lanes`), compiled lazily.

    Attributes:
        python: The Python function with the lanes ABI.
    """

    python: Callable[..., None]
    _compiled: list[Any] = field(default_factory=list, repr=False)

    @property
    def name(self) -> str:
        """``module:function`` of the Python function."""
        return f"{self.python.__module__}:{self.python.__qualname__}"

    @property
    def function(self) -> Callable[..., None]:
        """The compiled kernel (the Python function itself without numba)."""
        if not self._compiled:
            fn = njit(self.python, signature=lanes_signature(), error_model="numpy") if HAVE_NUMBA else self.python
            self._compiled.append(fn)
        return self._compiled[0]

    def is_cached(self) -> bool:
        """Whether the compiled-code cache holds the kernel."""
        return bool(self._compiled) or is_cached(self.python, lanes_signature())

    def compile(self) -> None:
        """Compile the kernel now, or load it from the cache."""
        self.function  # noqa: B018 - the property compiles on first access


def lane_kernel(fn: Callable[..., None]) -> LaneKernel:
    """Decorator: declare a function with the lanes ABI as a strategy's lane kernel."""
    return LaneKernel(fn)


@lane_kernel
def defer_all(
    nact: int,
    S: FloatArray,
    H: Any,
    lower: FloatArray,
    upper: FloatArray,
    qd_max: FloatArray,
    dt: float,
    params: FloatArray,
) -> None:
    """The lane kernel of a step that has none of its own: every lane to the scalar step (row :data:`DEFER`)."""
    for l in range(nact):
        S[ix(DEFER, l)] = 1.0


def supports(n_segments: int, state_entries: int, *, follow: bool, record: bool) -> bool:
    """Whether the lanes engine runs such a run (else the compiled loop does)."""
    return n_segments == SEGMENTS and state_entries <= STATE_ROWS and not follow and not record


# ----------------------------------------------------------------- lane bookkeeping
@jit_inline
def _load(tr: Trials, b: int, S: FloatArray, I: Any, l: int) -> None:
    """Put trial ``b`` into lane ``l``."""
    for i in range(N):
        S[ix(Q0 + i, l)] = tr.q[b, i]
    for i in range(3):
        S[ix(TP0 + i, l)] = tr.target_position[b, 0, i]
        for j in range(3):
            S[ix(TR0 + 3 * i + j, l)] = tr.target_rotation[b, 0, i, j]
    for i in range(tr.step_state.shape[1]):
        S[ix(STATE0 + i, l)] = tr.step_state[b, i]
    S[ix(PE, l)] = tr.position_error[b]
    S[ix(OE, l)] = tr.orientation_error[b]
    S[ix(BEST, l)] = tr.best_position_error[b]
    S[ix(DIV, l)] = tr.divergence[b]
    S[ix(MAXLV, l)] = tr.max_limit_violation[b]
    I[ix(I_IDX, l)] = b
    I[ix(I_UPD, l)] = tr.updates[b]
    I[ix(I_LV, l)] = tr.limit_violations[b]
    I[ix(I_REFL, l)] = tr.reflections[b]
    I[ix(I_STILL, l)] = tr.still[b]
    I[ix(I_CODE, l)] = rules.RUNNING
    I[ix(I_FRESH, l)] = 1


@jit_inline
def _store(tr: Trials, S: FloatArray, I: Any, l: int) -> None:
    """Write lane ``l``'s trial back, with its outcome."""
    b = I[ix(I_IDX, l)]
    for i in range(N):
        tr.q[b, i] = S[ix(Q0 + i, l)]
    for i in range(tr.step_state.shape[1]):
        tr.step_state[b, i] = S[ix(STATE0 + i, l)]
    tr.position_error[b] = S[ix(PE, l)]
    tr.orientation_error[b] = S[ix(OE, l)]
    tr.best_position_error[b] = S[ix(BEST, l)]
    tr.divergence[b] = S[ix(DIV, l)]
    tr.max_limit_violation[b] = S[ix(MAXLV, l)]
    tr.updates[b] = I[ix(I_UPD, l)]
    tr.limit_violations[b] = I[ix(I_LV, l)]
    tr.reflections[b] = I[ix(I_REFL, l)]
    tr.still[b] = I[ix(I_STILL, l)]
    tr.outcome[b] = I[ix(I_CODE, l)]


@jit_inline
def _compact(tr: Trials, S: FloatArray, I: Any, H: Any, nact: int) -> int:
    """Write back every lane whose code is not ``RUNNING``; swap-remove it. Returns the lanes left."""
    l = 0
    while l < nact:
        if I[ix(I_CODE, l)] == rules.RUNNING:
            l += 1
            continue
        _store(tr, S, I, l)
        nact -= 1
        if l != nact:
            for r in range(ROWS):
                S[ix(r, l)] = S[ix(r, nact)]
            for r in range(IROWS):
                I[ix(r, l)] = I[ix(r, nact)]
            for r in range(N):
                H[ix(r, l)] = H[ix(r, nact)]
    return nact


# ----------------------------------------------------------------- evaluation
@jit_inline
def _trig(nact: int, S: FloatArray) -> None:
    """Transcendental functions of every lane, lane by lane with the scalar kernels (libm's bits)."""
    for l in range(nact):
        phi = S[ix(Q0 + 1, l)]
        S[ix(TRIG0, l)] = math.cos(phi)
        S[ix(TRIG0 + 1, l)] = math.sin(phi)
        for t in range(SEGMENTS):
            fs, fc, dfs, dfc, s, c, omc = arc_scalar(S[ix(Q0 + 2 + 2 * t, l)])
            de = S[ix(Q0 + 3 + 2 * t, l)]
            r = TRIG0 + 2 + 9 * t
            S[ix(r, l)] = fs
            S[ix(r + 1, l)] = fc
            S[ix(r + 2, l)] = dfs
            S[ix(r + 3, l)] = dfc
            S[ix(r + 4, l)] = s
            S[ix(r + 5, l)] = c
            S[ix(r + 6, l)] = omc
            S[ix(r + 7, l)] = math.cos(de)
            S[ix(r + 8, l)] = math.sin(de)


@jit_inline
def _fk_error(nact: int, S: FloatArray, L0: float, L1: float, O0: float, O1: float) -> None:
    """FK, Jacobian and the first half of the pose error of every lane (vectorised).

    The operations of :func:`ckik_qp.model.kernels.fk_jacobian_flat` and of
    :func:`~ckik_qp.model.kernels.error_and_twist_flat` up to ``atan2``.
    """
    for l in range(nact):
        cphi = S[ix(TRIG0, l)]
        sphi = S[ix(TRIG0 + 1, l)]
        a0, a1, a2 = cphi, -sphi, 0.0
        b0, b1, b2 = sphi, cphi, 0.0
        c0, c1, c2 = 0.0, 0.0, 1.0
        p0, p1, p2 = 0.0, 0.0, S[ix(Q0, l)]
        for i in range(6):
            S[ix(J0 + N * i, l)] = 0.0
        S[ix(J0 + 2 * N, l)] = 1.0
        S[ix(J0 + 3 * N + 1, l)] = 0.0
        S[ix(J0 + 4 * N + 1, l)] = 0.0
        S[ix(J0 + 5 * N + 1, l)] = 1.0
        for t in range(SEGMENTS):
            L = L0 if t == 0 else L1
            r = TRIG0 + 2 + 9 * t
            fs = S[ix(r, l)]
            fc = S[ix(r + 1, l)]
            dfs = S[ix(r + 2, l)]
            dfc = S[ix(r + 3, l)]
            s = S[ix(r + 4, l)]
            c = S[ix(r + 5, l)]
            omc = S[ix(r + 6, l)]
            cd = S[ix(r + 7, l)]
            sd = S[ix(r + 8, l)]
            pl0 = L * cd * fc
            pl1 = -L * sd * fc
            pl2 = L * fs
            u0, u1, u2 = L * cd * dfc, -L * sd * dfc, L * dfs
            v0, v1, v2 = -L * sd * fc, -L * cd * fc, 0.0
            x0, x1, x2 = sd, cd, 0.0
            y0, y1, y2 = cd * s, -sd * s, -omc
            l0, l1, l2 = 1.0 - omc * cd * cd, omc * sd * cd, s * cd
            m0, m1, m2 = omc * sd * cd, 1.0 - omc * sd * sd, -s * sd
            k0, k1, k2 = -s * cd, s * sd, c
            p0 += a0 * pl0 + a1 * pl1 + a2 * pl2
            p1 += b0 * pl0 + b1 * pl1 + b2 * pl2
            p2 += c0 * pl0 + c1 * pl1 + c2 * pl2
            S[ix(PEND0 + 3 * t, l)] = p0
            S[ix(PEND0 + 3 * t + 1, l)] = p1
            S[ix(PEND0 + 3 * t + 2, l)] = p2
            ct = 2 + 2 * t
            S[ix(J0 + ct, l)] = a0 * u0 + a1 * u1 + a2 * u2
            S[ix(J0 + ct + 1, l)] = a0 * v0 + a1 * v1 + a2 * v2
            S[ix(J0 + 3 * N + ct, l)] = a0 * x0 + a1 * x1 + a2 * x2
            S[ix(J0 + 3 * N + ct + 1, l)] = a0 * y0 + a1 * y1 + a2 * y2
            S[ix(J0 + N + ct, l)] = b0 * u0 + b1 * u1 + b2 * u2
            S[ix(J0 + N + ct + 1, l)] = b0 * v0 + b1 * v1 + b2 * v2
            S[ix(J0 + 4 * N + ct, l)] = b0 * x0 + b1 * x1 + b2 * x2
            S[ix(J0 + 4 * N + ct + 1, l)] = b0 * y0 + b1 * y1 + b2 * y2
            S[ix(J0 + 2 * N + ct, l)] = c0 * u0 + c1 * u1 + c2 * u2
            S[ix(J0 + 2 * N + ct + 1, l)] = c0 * v0 + c1 * v1 + c2 * v2
            S[ix(J0 + 5 * N + ct, l)] = c0 * x0 + c1 * x1 + c2 * x2
            S[ix(J0 + 5 * N + ct + 1, l)] = c0 * y0 + c1 * y1 + c2 * y2
            a0, a1, a2 = (
                a0 * l0 + a1 * m0 + a2 * k0,
                a0 * l1 + a1 * m1 + a2 * k1,
                a0 * l2 + a1 * m2 + a2 * k2,
            )
            b0, b1, b2 = (
                b0 * l0 + b1 * m0 + b2 * k0,
                b0 * l1 + b1 * m1 + b2 * k1,
                b0 * l2 + b1 * m2 + b2 * k2,
            )
            c0, c1, c2 = (
                c0 * l0 + c1 * m0 + c2 * k0,
                c0 * l1 + c1 * m1 + c2 * k1,
                c0 * l2 + c1 * m2 + c2 * k2,
            )
            off = O0 if t == 0 else O1
            p0 += off * a2
            p1 += off * b2
            p2 += off * c2
        S[ix(J0, l)] = 0.0
        S[ix(J0 + 1, l)] = -p1
        S[ix(J0 + N, l)] = 0.0
        S[ix(J0 + N + 1, l)] = p0
        S[ix(J0 + 2 * N + 1, l)] = 0.0
        for t in range(SEGMENTS):
            e0 = p0 - S[ix(PEND0 + 3 * t, l)]
            e1 = p1 - S[ix(PEND0 + 3 * t + 1, l)]
            e2 = p2 - S[ix(PEND0 + 3 * t + 2, l)]
            for j in range(2):
                col = 2 + 2 * t + j
                w0 = S[ix(J0 + 3 * N + col, l)]
                w1 = S[ix(J0 + 4 * N + col, l)]
                w2 = S[ix(J0 + 5 * N + col, l)]
                S[ix(J0 + col, l)] += w1 * e2 - w2 * e1
                S[ix(J0 + N + col, l)] += w2 * e0 - w0 * e2
                S[ix(J0 + 2 * N + col, l)] += w0 * e1 - w1 * e0
        # Pose error (error_and_twist_flat, log_so3_flat up to atan2): E = R_t R^T.
        S[ix(ERR0, l)] = S[ix(TP0, l)] - p0
        S[ix(ERR0 + 1, l)] = S[ix(TP0 + 1, l)] - p1
        S[ix(ERR0 + 2, l)] = S[ix(TP0 + 2, l)] - p2
        for i in range(3):
            t0 = S[ix(TR0 + 3 * i, l)]
            t1 = S[ix(TR0 + 3 * i + 1, l)]
            t2 = S[ix(TR0 + 3 * i + 2, l)]
            S[ix(EM0 + 3 * i, l)] = t0 * a0 + t1 * a1 + t2 * a2
            S[ix(EM0 + 3 * i + 1, l)] = t0 * b0 + t1 * b1 + t2 * b2
            S[ix(EM0 + 3 * i + 2, l)] = t0 * c0 + t1 * c1 + t2 * c2
        E0 = S[ix(EM0, l)]
        E1 = S[ix(EM0 + 1, l)]
        E2 = S[ix(EM0 + 2, l)]
        E3 = S[ix(EM0 + 3, l)]
        E4 = S[ix(EM0 + 4, l)]
        E5 = S[ix(EM0 + 5, l)]
        E6 = S[ix(EM0 + 6, l)]
        E7 = S[ix(EM0 + 7, l)]
        E8 = S[ix(EM0 + 8, l)]
        w0 = 0.5 * (E7 - E5)
        w1 = 0.5 * (E2 - E6)
        w2 = 0.5 * (E3 - E1)
        S[ix(V0, l)] = w0
        S[ix(V0 + 1, l)] = w1
        S[ix(V0 + 2, l)] = w2
        S[ix(SN, l)] = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
        S[ix(CS, l)] = 0.5 * (E0 + E4 + E8 - 1.0)


@jit_inline
def _angles(nact: int, S: FloatArray, E: FloatArray, r: FloatArray) -> None:
    """``atan2`` lane by lane; the rotation vector of lanes near pi by :func:`log_so3_flat` itself."""
    for l in range(nact):
        S[ix(ANG, l)] = math.atan2(S[ix(SN, l)], S[ix(CS, l)])
    for l in range(nact):
        if S[ix(CS, l)] < _RARE_COS:
            for i in range(9):
                E[i] = S[ix(EM0 + i, l)]
            S[ix(ER, l)] = log_so3_flat(E, r)
            for i in range(3):
                S[ix(RV0 + i, l)] = r[i]


@jit_inline
def _twist(nact: int, S: FloatArray, dt: float, v_lim: float, w_lim: float, saturated: bool) -> None:
    """Second half of the pose error, the twist (eq. 5), the finiteness test and the divergence (vectorised)."""
    inv_dt = 1.0 / dt
    for l in range(nact):
        s = S[ix(SN, l)]
        angle = S[ix(ANG, l)]
        ratio = 1.0 + s * s / 6.0 if s < 1e-12 else angle / s
        r0 = S[ix(V0, l)] * ratio
        r1 = S[ix(V0 + 1, l)] * ratio
        r2 = S[ix(V0 + 2, l)] * ratio
        er = math.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
        if S[ix(CS, l)] < _RARE_COS:
            r0 = S[ix(RV0, l)]
            r1 = S[ix(RV0 + 1, l)]
            r2 = S[ix(RV0 + 2, l)]
            er = S[ix(ER, l)]
        e0 = S[ix(ERR0, l)]
        e1 = S[ix(ERR0 + 1, l)]
        e2 = S[ix(ERR0 + 2, l)]
        ep = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
        gp = v_lim / ep
        if saturated and gp > inv_dt:
            gp = inv_dt
        if not ep > 0.0:
            gp = 0.0
        gr = w_lim / er
        if saturated and gr > inv_dt:
            gr = inv_dt
        if not er > 0.0:
            gr = 0.0
        t0 = gp * e0
        t1 = gp * e1
        t2 = gp * e2
        t3 = gr * r0
        t4 = gr * r1
        t5 = gr * r2
        S[ix(TW0, l)] = t0
        S[ix(TW0 + 1, l)] = t1
        S[ix(TW0 + 2, l)] = t2
        S[ix(TW0 + 3, l)] = t3
        S[ix(TW0 + 4, l)] = t4
        S[ix(TW0 + 5, l)] = t5
        # x * 0 is 0 for a finite x and NaN otherwise: one sum tests them all, without branches.
        z = ep * 0.0 + er * 0.0
        for i in range(6 * N):
            z += S[ix(J0 + i, l)] * 0.0
        z += t0 * 0.0 + t1 * 0.0 + t2 * 0.0 + t3 * 0.0 + t4 * 0.0 + t5 * 0.0
        S[ix(FIN, l)] = 1.0 if z == 0.0 else 0.0
        S[ix(PE, l)] = ep
        S[ix(OE, l)] = er
        best = S[ix(BEST, l)]
        div = S[ix(DIV, l)]
        rise = ep - best
        if ep < best:
            S[ix(BEST, l)] = ep
        elif rise > div:
            S[ix(DIV, l)] = rise


@jit_inline
def _codes(nact: int, c: Constants, S: FloatArray, I: Any) -> None:
    """The stop tests of :func:`~ckik_qp.ik.rules.evaluate_trial` and the stall test of
    :func:`~ckik_qp.ik.rules.advance_trial` (not for a lane's first evaluation)."""
    for l in range(nact):
        code = rules.RUNNING
        if S[ix(PE, l)] < c.position_tolerance and S[ix(OE, l)] < c.orientation_tolerance:
            code = rules.CONVERGED
        elif S[ix(FIN, l)] == 0.0:
            code = rules.NON_FINITE
        elif I[ix(I_UPD, l)] >= c.last_update:
            code = rules.LAST
        if I[ix(I_FRESH, l)] == 0 and c.stall_after > 0 and I[ix(I_STILL, l)] >= c.stall_after:
            code = rules.STALLED
        I[ix(I_CODE, l)] = code


# ----------------------------------------------------------------- the step
class ScalarCall(NamedTuple):
    """The arrays of the compiled-step ABI a deferred lane is copied into (:func:`_deferred_steps`).

    Attributes:
        q: ``(N,)`` configuration.
        J: ``(6, N)`` Jacobian.
        v: ``(3,)`` commanded linear velocity.
        w: ``(3,)`` commanded angular velocity.
        state: The trial's state (its entries).
        qd: ``(N,)`` the step's velocity.
        held: ``(N,)`` the step's held variables.
    """

    q: FloatArray
    J: FloatArray
    v: FloatArray
    w: FloatArray
    state: FloatArray
    qd: FloatArray
    held: Any


@jit_inline
def _scalar_call(entries: int) -> ScalarCall:
    """Fresh :class:`ScalarCall` arrays for a step state of ``entries`` entries (once per run)."""
    return ScalarCall(
        np.empty(N), np.empty((6, N)), np.empty(3), np.empty(3), np.empty(entries), np.empty(N), np.empty(N, np.bool_)
    )


@jit_inline
def _clear_deferrals(nact: int, S: FloatArray) -> None:
    """Row :data:`DEFER` of every lane to 0, before the lane kernel runs."""
    for l in range(nact):
        S[ix(DEFER, l)] = 0.0


@jit_inline
def _deferred_steps(
    nact: int,
    scalar: Callable[..., float],
    S: FloatArray,
    H: Any,
    lim: Limits,
    dt: float,
    params: FloatArray,
    a: ScalarCall,
    ws: FloatArray,
) -> None:
    """The scalar step of every lane whose row :data:`DEFER` is set, as the compiled loop calls it.

    The lane's ``q``, ``J``, ``[v; w]`` and state are copied into ``a``, the step
    runs, and ``qd``, ``held``, the scale and the state go back into the lane.
    """
    q, J, v, w, state, qd, held = a
    for l in range(nact):
        if S[ix(DEFER, l)] == 0.0:
            continue
        for i in range(N):
            q[i] = S[ix(Q0 + i, l)]
        for i in range(6):
            for c in range(N):
                J[i, c] = S[ix(J0 + N * i + c, l)]
        for i in range(3):
            v[i] = S[ix(TW0 + i, l)]
            w[i] = S[ix(TW0 + 3 + i, l)]
        for i in range(state.shape[0]):
            state[i] = S[ix(STATE0 + i, l)]
        S[ix(SCALE, l)] = scalar(q, J, v, w, lim.lower, lim.upper, lim.qd_max, dt, params, state, ws, qd, held)
        for i in range(state.shape[0]):
            S[ix(STATE0 + i, l)] = state[i]
        for i in range(N):
            S[ix(QD0 + i, l)] = qd[i]
            H[ix(i, l)] = held[i]


# ----------------------------------------------------------------- the update
@jit_inline
def _check_steps(nact: int, S: FloatArray, I: Any) -> None:
    """End lanes whose step failed (status < 0) or gave a non-finite velocity (no update)."""
    for l in range(nact):
        code = rules.RUNNING
        if S[ix(STATE0, l)] < 0.0:
            code = rules.STEP_FAILED
        else:
            for i in range(N):
                if not math.isfinite(S[ix(QD0 + i, l)]):
                    code = rules.NON_FINITE
        I[ix(I_CODE, l)] = code


@jit_inline
def _guard(nact: int, S: FloatArray, dt: float, lim: Limits, reflect: bool) -> None:
    """:func:`~ckik_qp.ik.rules.guard_update` and :func:`~ckik_qp.ik.rules.reflect_thetas` (vectorised)."""
    lo = (lim.lower[0], lim.lower[1], lim.lower[2], lim.lower[3], lim.lower[4], lim.lower[5])
    up = (lim.upper[0], lim.upper[1], lim.upper[2], lim.upper[3], lim.upper[4], lim.upper[5])
    rf = (
        lim.reflectable[0],
        lim.reflectable[1],
        lim.reflectable[2],
        lim.reflectable[3],
        lim.reflectable[4],
        lim.reflectable[5],
    )
    for l in range(nact):
        worst = 0.0
        moved = 0.0
        for i in range(N):
            q = S[ix(Q0 + i, l)]
            qn = q + dt * S[ix(QD0 + i, l)]
            cl = qn
            if cl > up[i]:
                cl = up[i]
            elif cl < lo[i]:
                cl = lo[i]
            clip = abs(qn - cl)
            if cl != qn and clip > worst:
                worst = clip
            d = abs(cl - q)
            if d > moved:
                moved = d
            S[ix(Q0 + i, l)] = cl
        count = 0.0
        if reflect:
            for i in range(N - 1):
                q = S[ix(Q0 + i, l)]
                if rf[i] and q < 0.0:
                    S[ix(Q0 + i, l)] = -q
                    dd = S[ix(Q0 + i + 1, l)] + math.pi
                    if dd > math.pi:
                        dd -= 2.0 * math.pi
                    S[ix(Q0 + i + 1, l)] = dd
                    count += 1.0
        S[ix(WORST, l)] = worst
        S[ix(MOVED, l)] = moved
        S[ix(REFL, l)] = count
        if worst > S[ix(MAXLV, l)]:
            S[ix(MAXLV, l)] = worst


@jit_inline
def _tallies(nact: int, c: Constants, S: FloatArray, I: Any) -> None:
    """The integer tallies of an update: violations, reflections, updates, the stall count."""
    for l in range(nact):
        if S[ix(WORST, l)] > 0.0:
            I[ix(I_LV, l)] += 1
        I[ix(I_REFL, l)] += int(S[ix(REFL, l)])
        I[ix(I_UPD, l)] += 1
        if S[ix(MOVED, l)] <= c.stall_step:
            I[ix(I_STILL, l)] += 1
        else:
            I[ix(I_STILL, l)] = 0
        I[ix(I_FRESH, l)] = 0


# ----------------------------------------------------------------- the engine
def _lanes_loop_py(
    step: Callable[..., None],
    scalar: Callable[..., float],
    params: FloatArray,
    c: Constants,
    lim: Limits,
    tr: Trials,
    S: FloatArray,
    I: Any,
    H: Any,
    step_ws: FloatArray,
) -> None:
    """Run every trial of ``tr`` whose outcome is still ``RUNNING`` to its end, in lanes.

    ``step`` is the lane kernel, ``scalar`` the same strategy's step of the
    compiled-step ABI (for the lanes ``step`` defers) and ``step_ws`` its workspace.
    """
    B = tr.q.shape[0]
    call = _scalar_call(tr.step_state.shape[1])
    L0 = lim.lengths[0]
    L1 = lim.lengths[1]
    O0 = lim.offsets[0]
    O1 = lim.offsets[1]
    E = np.empty(9)
    r = np.empty(3)
    nact = 0
    nxt = 0
    while True:
        while nact < CAP and nxt < B:
            if tr.outcome[nxt] == rules.RUNNING:
                _load(tr, nxt, S, I, nact)
                nact += 1
            nxt += 1
        if nact == 0:
            break
        _trig(nact, S)
        _fk_error(nact, S, L0, L1, O0, O1)
        _angles(nact, S, E, r)
        _twist(nact, S, c.dt, c.v_lim, c.w_lim, c.saturated)
        _codes(nact, c, S, I)
        nact = _compact(tr, S, I, H, nact)
        if nact == 0:
            continue
        _clear_deferrals(nact, S)
        step(nact, S, H, lim.lower, lim.upper, lim.qd_max, c.dt, params)
        _deferred_steps(nact, scalar, S, H, lim, c.dt, params, call, step_ws)
        _check_steps(nact, S, I)
        nact = _compact(tr, S, I, H, nact)
        _guard(nact, S, c.dt, lim, c.reflect)
        _tallies(nact, c, S, I)


class LanesLoop:
    """The compiled lanes engine: one machine-code loop for every lane kernel, compiled (or loaded) on first use.

    :class:`~ckik_qp.compiled.precompile.Compilable` under the name ``ckik_qp.ik.lanes:LANES``.
    """

    name = "ckik_qp.ik.lanes:LANES"

    def __init__(self) -> None:
        self._function: Callable[..., None] | None = None

    @property
    def python(self) -> Callable[..., None]:
        """The Python function numba compiles (:func:`_lanes_loop_py`)."""
        return _lanes_loop_py

    @staticmethod
    def signature() -> Any:
        """The numba signature: the lane kernel and the scalar step, their parameters, the run structures,
        the lanes arrays and the scalar step's workspace."""
        from numba import types

        from ckik_qp.ik.compiled_step import step_signature
        from ckik_qp.ik.engine import LoopKernel

        loop = LoopKernel.signature()
        c, lim, tr = loop.args[2], loop.args[3], loop.args[4]
        return types.void(
            types.FunctionType(lanes_signature()),
            types.FunctionType(step_signature()),
            types.float64[::1],
            c,
            lim,
            tr,
            types.float64[::1],
            types.int64[::1],
            types.boolean[::1],
            types.float64[::1],
        )

    @property
    def function(self) -> Callable[..., None]:
        """The compiled engine (:func:`_lanes_loop_py` itself without numba)."""
        if self._function is None:
            self._function = (
                njit(_lanes_loop_py, signature=self.signature(), error_model="numpy") if HAVE_NUMBA else _lanes_loop_py
            )
        return self._function

    def is_cached(self) -> bool:
        """Whether the compiled-code cache holds the engine."""
        return self._function is not None or is_cached(_lanes_loop_py, self.signature())

    def compile(self) -> None:
        """Compile the engine now, or load it from the cache."""
        self.function  # noqa: B018 - the property compiles on first access


#: The lanes engine of this process.
LANES = LanesLoop()


def lanes_arrays() -> tuple[FloatArray, np.ndarray, np.ndarray]:
    """Fresh lanes arrays: floats, integers, held flags."""
    return np.zeros(ROWS * CAP), np.zeros(IROWS * CAP, np.int64), np.zeros(N * CAP, np.bool_)
