"""Single-configuration kernels of the model, compiled with numba when available.

The array functions of :mod:`ckik_qp.model.kinematics`, :mod:`ckik_qp.model.rotations`
and :mod:`ckik_qp.model.task` are the readable reference and handle batches; numpy's
per-call overhead makes them cost ~1 ms per iteration on 3-vectors. The functions
here compute the same quantities for one configuration with scalar loops: with
numba they run in about a microsecond; without it (``CKIK_NO_NUMBA=1`` or numba
not installed) they run as plain Python, slower but correct. Tests check both
against the reference.

The robot enters as two arrays: ``lengths[t] = L_t`` and ``offsets[t]``, the
straight length after segment ``t`` (the rigid stem, or the gripper after the
last segment), all in mm. Scratch memory is carved from a workspace
(:mod:`ckik_qp.compiled.workspace`).
"""

from __future__ import annotations

import math

import numpy as np

from ckik_qp.compiled.jit import jit, jit_noalloc
from ckik_qp.validation import FloatArray

_SERIES_BELOW = 0.5


@jit_noalloc
def arc_scalar(t: float) -> tuple[float, float, float, float, float, float, float]:
    """``fs, fc, dfs, dfc, sin, cos, 1-cos`` of :func:`ckik_qp.model.arc.arc_functions` for one ``t``."""
    s = math.sin(t)
    c = math.cos(t)
    h = math.sin(0.5 * t)
    omc = 2.0 * h * h
    if abs(t) >= _SERIES_BELOW:
        fs = s / t
        fc = omc / t
        return fs, fc, (c - fs) / t, (s - fc) / t, s, c, omc
    t2 = t * t
    # Series to t^16 (see ckik_qp.model.arc); coefficients (-1)^k/(2k+1)! and (-1)^k/(2k+2)!.
    fs = 0.0
    fc = 0.0
    dfs = 0.0
    dfc = 0.0
    fact_odd = 1.0  # (2k+1)!
    fact_even = 2.0  # (2k+2)!
    p = 1.0  # t2^k
    p_prev = 0.0  # t2^(k-1)
    sign = 1.0
    for k in range(9):
        a = sign / fact_odd
        b = sign / fact_even
        fs += a * p
        fc += b * p
        dfc += (2 * k + 1) * b * p
        dfs += 2 * k * a * p_prev
        p_prev = p
        p *= t2
        sign = -sign
        fact_odd *= (2 * k + 2) * (2 * k + 3)
        fact_even *= (2 * k + 3) * (2 * k + 4)
    return fs, t * fc, t * dfs, dfc, s, c, omc


@jit_noalloc
def fk_jacobian(
    q: FloatArray,
    lengths: FloatArray,
    offsets: FloatArray,
    p_out: FloatArray,
    R_out: FloatArray,
    J_out: FloatArray,
    ws: FloatArray,
) -> None:
    """FK (eq. 18) and world Jacobian (eq. 19) of one configuration, written in place.

    Args:
        q: ``(n,)`` configuration, mm and rad.
        lengths: ``(N,)`` segment lengths, mm.
        offsets: ``(N,)`` straight length after each segment, mm.
        p_out: ``(3,)`` receives the tip position, mm.
        R_out: ``(3, 3)`` receives the tip rotation.
        J_out: ``(6, n)`` receives the Jacobian, linear rows first.
        ws: Workspace (:func:`~ckik_qp.compiled.workspace.workspace`).
    """
    R = ws[0:9]
    fk_jacobian_flat(q, lengths, offsets, p_out, R, J_out, ws[9:])
    for i in range(3):
        for j in range(3):
            R_out[i, j] = R[3 * i + j]


@jit_noalloc
def _dot3(a0: float, a1: float, a2: float, b0: float, b1: float, b2: float) -> float:
    """``a0 b0 + a1 b1 + a2 b2``, summed left to right."""
    return a0 * b0 + a1 * b1 + a2 * b2


@jit_noalloc
def fk_jacobian_flat(
    q: FloatArray,
    lengths: FloatArray,
    offsets: FloatArray,
    p_out: FloatArray,
    R_out: FloatArray,
    J_out: FloatArray,
    ws: FloatArray,
) -> None:
    """:func:`fk_jacobian` with the rotation as a flat row-major ``(9,)`` array.

    The hot-path form: the running rotation ``R`` (rows ``a``, ``b``, ``c``) and
    position are scalars, so they stay in registers (stores into ``J_out`` might
    alias a workspace and would force reloads), and no workspace view is
    reshaped (a numba ``reshape`` costs ~0.1 us). Only the segment end points
    are kept in ``ws``.
    """
    n_seg = lengths.shape[0]
    cphi = math.cos(q[1])
    sphi = math.sin(q[1])
    pend = ws[0 : 3 * n_seg]
    a0, a1, a2 = cphi, -sphi, 0.0
    b0, b1, b2 = sphi, cphi, 0.0
    c0, c1, c2 = 0.0, 0.0, 1.0
    p0, p1, p2 = 0.0, 0.0, q[0]
    for i in range(6):
        J_out[i, 0] = 0.0
        J_out[i, 1] = 0.0
    J_out[2, 0] = 1.0
    J_out[5, 1] = 1.0
    for t in range(n_seg):
        th = q[2 + 2 * t]
        de = q[3 + 2 * t]
        L = lengths[t]
        fs, fc, dfs, dfc, s, c, omc = arc_scalar(th)
        cd = math.cos(de)
        sd = math.sin(de)
        pl0 = L * cd * fc
        pl1 = -L * sd * fc
        pl2 = L * fs
        # Local columns: dp/dtheta (u), dp/ddelta (v), w_theta (x), w_delta (y).
        u0, u1, u2 = L * cd * dfc, -L * sd * dfc, L * dfs
        v0, v1, v2 = -L * sd * fc, -L * cd * fc, 0.0
        x0, x1, x2 = sd, cd, 0.0
        y0, y1, y2 = cd * s, -sd * s, -omc
        # Local rotation Rl (rows l, m, k).
        l0, l1, l2 = 1.0 - omc * cd * cd, omc * sd * cd, s * cd
        m0, m1, m2 = omc * sd * cd, 1.0 - omc * sd * sd, -s * sd
        k0, k1, k2 = -s * cd, s * sd, c
        p0 += _dot3(a0, a1, a2, pl0, pl1, pl2)
        p1 += _dot3(b0, b1, b2, pl0, pl1, pl2)
        p2 += _dot3(c0, c1, c2, pl0, pl1, pl2)
        pend[3 * t] = p0
        pend[3 * t + 1] = p1
        pend[3 * t + 2] = p2
        ct = 2 + 2 * t
        cd_ = 3 + 2 * t
        J_out[0, ct] = _dot3(a0, a1, a2, u0, u1, u2)
        J_out[0, cd_] = _dot3(a0, a1, a2, v0, v1, v2)
        J_out[3, ct] = _dot3(a0, a1, a2, x0, x1, x2)
        J_out[3, cd_] = _dot3(a0, a1, a2, y0, y1, y2)
        J_out[1, ct] = _dot3(b0, b1, b2, u0, u1, u2)
        J_out[1, cd_] = _dot3(b0, b1, b2, v0, v1, v2)
        J_out[4, ct] = _dot3(b0, b1, b2, x0, x1, x2)
        J_out[4, cd_] = _dot3(b0, b1, b2, y0, y1, y2)
        J_out[2, ct] = _dot3(c0, c1, c2, u0, u1, u2)
        J_out[2, cd_] = _dot3(c0, c1, c2, v0, v1, v2)
        J_out[5, ct] = _dot3(c0, c1, c2, x0, x1, x2)
        J_out[5, cd_] = _dot3(c0, c1, c2, y0, y1, y2)
        # R <- R Rl
        a0, a1, a2 = _dot3(a0, a1, a2, l0, m0, k0), _dot3(a0, a1, a2, l1, m1, k1), _dot3(a0, a1, a2, l2, m2, k2)
        b0, b1, b2 = _dot3(b0, b1, b2, l0, m0, k0), _dot3(b0, b1, b2, l1, m1, k1), _dot3(b0, b1, b2, l2, m2, k2)
        c0, c1, c2 = _dot3(c0, c1, c2, l0, m0, k0), _dot3(c0, c1, c2, l1, m1, k1), _dot3(c0, c1, c2, l2, m2, k2)
        off = offsets[t]
        p0 += off * a2
        p1 += off * b2
        p2 += off * c2
    # Lever arms: v += w x (p_g - point); phi's axis passes through the origin.
    J_out[0, 1] = -p1
    J_out[1, 1] = p0
    J_out[2, 1] = 0.0
    for t in range(n_seg):
        e0 = p0 - pend[3 * t]
        e1 = p1 - pend[3 * t + 1]
        e2 = p2 - pend[3 * t + 2]
        for j in range(2):
            col = 2 + 2 * t + j
            w0 = J_out[3, col]
            w1 = J_out[4, col]
            w2 = J_out[5, col]
            J_out[0, col] += w1 * e2 - w2 * e1
            J_out[1, col] += w2 * e0 - w0 * e2
            J_out[2, col] += w0 * e1 - w1 * e0
    p_out[0] = p0
    p_out[1] = p1
    p_out[2] = p2
    R_out[0], R_out[1], R_out[2] = a0, a1, a2
    R_out[3], R_out[4], R_out[5] = b0, b1, b2
    R_out[6], R_out[7], R_out[8] = c0, c1, c2


@jit
def log_so3_scalar(R: FloatArray, r_out: FloatArray) -> float:
    """Rotation vector of ``R`` into ``r_out``; returns the angle (same branches as
    :func:`ckik_qp.model.rotations.log_so3`)."""
    E = np.empty(9)
    for i in range(3):
        for j in range(3):
            E[3 * i + j] = R[i, j]
    return log_so3_flat(E, r_out)


@jit_noalloc
def log_so3_flat(R: FloatArray, r_out: FloatArray) -> float:
    """:func:`log_so3_scalar` of a flat row-major ``(9,)`` rotation (``R[3 i + j]``)."""
    v0 = 0.5 * (R[7] - R[5])
    v1 = 0.5 * (R[2] - R[6])
    v2 = 0.5 * (R[3] - R[1])
    s = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
    c = 0.5 * (R[0] + R[4] + R[8] - 1.0)
    angle = math.atan2(s, c)
    if c < -0.99:
        best = 0
        dmax = -1.0
        for j in range(3):
            d = 0.5 * (R[4 * j] + R[4 * j]) - c
            if d > dmax:
                dmax = d
                best = j
        n0 = 0.5 * (R[best] + R[3 * best]) - (c if best == 0 else 0.0)
        n1 = 0.5 * (R[3 + best] + R[3 * best + 1]) - (c if best == 1 else 0.0)
        n2 = 0.5 * (R[6 + best] + R[3 * best + 2]) - (c if best == 2 else 0.0)
        nn = math.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
        if nn > 0.0:
            n0 /= nn
            n1 /= nn
            n2 /= nn
        sign = 1.0 if n0 * v0 + n1 * v1 + n2 * v2 >= 0.0 else -1.0
        r_out[0] = sign * angle * n0
        r_out[1] = sign * angle * n1
        r_out[2] = sign * angle * n2
        return angle
    ratio = 1.0 + s * s / 6.0 if s < 1e-12 else angle / s
    r_out[0] = v0 * ratio
    r_out[1] = v1 * ratio
    r_out[2] = v2 * ratio
    return math.sqrt(r_out[0] * r_out[0] + r_out[1] * r_out[1] + r_out[2] * r_out[2])


@jit_noalloc
def error_and_twist(
    p: FloatArray,
    R: FloatArray,
    p_t: FloatArray,
    R_t: FloatArray,
    dt: float,
    v_lim: float,
    w_lim: float,
    saturated: bool,
    err_out: FloatArray,
    twist_out: FloatArray,
    ws: FloatArray,
) -> tuple[float, float]:
    """Pose error (eq. 4) and commanded twist (eq. 5, see :mod:`ckik_qp.model.task`).

    Writes ``[p_t - p, log(R_t R^T)]`` to ``err_out`` and ``[v, w]`` to
    ``twist_out``; returns ``(eps_p, eps_R)``.
    """
    Rf = ws[0:9]
    for i in range(3):
        for j in range(3):
            Rf[3 * i + j] = R[i, j]
    return error_and_twist_flat(p, Rf, p_t, R_t, dt, v_lim, w_lim, saturated, err_out, twist_out, ws[9:])


@jit_noalloc
def error_and_twist_flat(
    p: FloatArray,
    R: FloatArray,
    p_t: FloatArray,
    R_t: FloatArray,
    dt: float,
    v_lim: float,
    w_lim: float,
    saturated: bool,
    err_out: FloatArray,
    twist_out: FloatArray,
    ws: FloatArray,
) -> tuple[float, float]:
    """:func:`error_and_twist` with the current rotation ``R`` flat row-major ``(9,)``."""
    E = ws[0:9]
    r = ws[9:12]
    for i in range(3):
        err_out[i] = p_t[i] - p[i]
        for j in range(3):
            E[3 * i + j] = R_t[i, 0] * R[3 * j] + R_t[i, 1] * R[3 * j + 1] + R_t[i, 2] * R[3 * j + 2]
    eps_r = log_so3_flat(E, r)
    eps_p = math.sqrt(err_out[0] * err_out[0] + err_out[1] * err_out[1] + err_out[2] * err_out[2])
    gp = 0.0
    if eps_p > 0.0:
        gp = v_lim / eps_p
        if saturated and gp > 1.0 / dt:
            gp = 1.0 / dt
    gr = 0.0
    if eps_r > 0.0:
        gr = w_lim / eps_r
        if saturated and gr > 1.0 / dt:
            gr = 1.0 / dt
    for i in range(3):
        err_out[3 + i] = r[i]
        twist_out[i] = gp * err_out[i]
        twist_out[3 + i] = gr * r[i]
    return eps_p, eps_r


@jit_noalloc
def evaluate(
    q: FloatArray,
    lengths: FloatArray,
    offsets: FloatArray,
    p_t: FloatArray,
    R_t: FloatArray,
    dt: float,
    v_lim: float,
    w_lim: float,
    saturated: bool,
    J_out: FloatArray,
    twist_out: FloatArray,
    ws: FloatArray,
) -> tuple[float, float, bool]:
    """One iteration's model work: FK, Jacobian, pose error and commanded twist.

    Returns ``(eps_p, eps_R, finite)``; ``finite`` is false if the Jacobian, the
    errors or the twist hold a NaN or an infinity.
    """
    p = ws[0:3]
    R = ws[3:12]
    err = ws[12:18]
    fk_jacobian_flat(q, lengths, offsets, p, R, J_out, ws[18:])
    ep, er = error_and_twist_flat(p, R, p_t, R_t, dt, v_lim, w_lim, saturated, err, twist_out, ws[18:])
    finite = math.isfinite(ep) and math.isfinite(er)
    for i in range(J_out.shape[0]):
        for j in range(J_out.shape[1]):
            if not math.isfinite(J_out[i, j]):
                finite = False
    for i in range(6):
        if not math.isfinite(twist_out[i]):
            finite = False
    return ep, er, finite
