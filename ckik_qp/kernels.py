"""Single-configuration kernels of the hot loop, compiled with numba when available.

The array functions of :mod:`ckik_qp.kinematics`, :mod:`ckik_qp.rotations` and
:mod:`ckik_qp.task` are the readable reference and handle batches; numpy's
per-call overhead makes them cost ~1 ms per iteration on 3-vectors. The functions
here compute the same quantities for one configuration with scalar loops: with
numba they run in about a microsecond; without it (``CKIK_NO_NUMBA=1`` or numba
not installed) they run as plain Python, slower but correct. Tests check both
against the reference.

The robot enters as two arrays: ``lengths[t] = L_t`` and ``offsets[t]``, the
straight length after segment ``t`` (the rigid stem, or the gripper after the
last segment), all in mm.

Kernels take a float workspace ``ws`` (from :func:`workspace`) and carve their
scratch arrays out of it as views, so the hot loop does not allocate (a numba
allocation costs about 50 ns, and one iteration needs dozens of small arrays).
A kernel passes the part of ``ws`` it does not use on to the kernels it calls.
"""

from __future__ import annotations

import hashlib
import math
import os
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar, cast

import numpy as np

from .validation import FloatArray

F = TypeVar("F", bound=Callable[..., Any])


def _cache_dir() -> str | None:
    """Where numba caches the compiled kernels, keyed by the sources of this package.

    numba's own cache checks only the file that defines a function, so editing
    a kernel another kernel calls (say ``activeset.py``, called from
    ``hqp_step.py``) would silently keep the stale machine code. The cache
    directory is therefore named by a hash of every ``ckik_qp/*.py``: any change
    to the package starts a fresh cache. It lives in the package's
    ``__pycache__`` if that is writable, else under ``~/.cache/ckik-qp``; ``None``
    (no caching) if neither is; caches of earlier sources there are removed.
    ``NUMBA_CACHE_DIR`` set by the user wins.
    """
    if os.environ.get("NUMBA_CACHE_DIR"):
        return os.environ["NUMBA_CACHE_DIR"]
    here = Path(__file__).resolve().parent
    digest = hashlib.sha256()
    for path in sorted(here.glob("*.py")):
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    name = f"numba-{digest.hexdigest()[:16]}"
    for base in (here / "__pycache__", Path.home() / ".cache" / "ckik-qp"):
        target = base / name
        try:
            target.mkdir(parents=True, exist_ok=True)
            probe = target / ".write-test"
            probe.write_bytes(b"")
            probe.unlink()
        except OSError:
            continue
        for stale in base.glob("numba-*"):  # caches of earlier sources: never valid again
            if stale != target:
                shutil.rmtree(stale, ignore_errors=True)
        return str(target)
    return None


try:  # pragma: no cover - exercised by whichever environment runs the tests
    if os.environ.get("CKIK_NO_NUMBA"):
        raise ImportError("disabled by CKIK_NO_NUMBA")
    import numba

    _CACHE_DIR = _cache_dir()
    _numba_config: Any = numba.config

    def _njit(fn: F, inline: bool) -> F:
        if _CACHE_DIR is None:
            return cast(F, numba.njit(cache=False, fastmath=False, inline="always" if inline else "never")(fn))
        previous = _numba_config.CACHE_DIR
        _numba_config.CACHE_DIR = _CACHE_DIR  # read when the dispatcher picks its cache locator
        try:
            return cast(F, numba.njit(cache=True, fastmath=False, inline="always" if inline else "never")(fn))
        finally:
            _numba_config.CACHE_DIR = previous

    def jit(fn: F) -> F:
        """``numba.njit`` with the package's source-keyed cache (see :func:`_cache_dir`)."""
        return _njit(fn, False)

    def jit_inline(fn: F) -> F:
        """:func:`jit`, inlined (at numba's IR level) into its compiled callers: small helpers of hot loops."""
        return _njit(fn, True)

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover

    def jit(fn: F) -> F:
        return fn

    jit_inline = jit
    HAVE_NUMBA = False

_SERIES_BELOW = 0.5


@jit
def workspace(n: int) -> FloatArray:
    """A float workspace large enough for every kernel here, for ``n`` variables.

    Also for the compiled SNS and WLN steps (:mod:`ckik_qp.kernels_sns` needs
    ``8 n^2 + 18 n + 6`` entries plus its report).
    """
    return np.empty(256 + 24 * n + 8 * n * n)


@jit
def bool_workspace(n: int) -> np.ndarray:
    """A boolean workspace of ``n`` entries (masks)."""
    return np.empty(n, np.bool_)


@jit
def arc_scalar(t: float) -> tuple[float, float, float, float, float, float, float]:
    """``fs, fc, dfs, dfc, sin, cos, 1-cos`` of :func:`ckik_qp.arc.arc_functions` for one ``t``."""
    s = math.sin(t)
    c = math.cos(t)
    h = math.sin(0.5 * t)
    omc = 2.0 * h * h
    if abs(t) >= _SERIES_BELOW:
        fs = s / t
        fc = omc / t
        return fs, fc, (c - fs) / t, (s - fc) / t, s, c, omc
    t2 = t * t
    # Series to t^16 (see ckik_qp.arc); coefficients (-1)^k/(2k+1)! and (-1)^k/(2k+2)!.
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


@jit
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
        ws: Workspace (:func:`workspace`).
    """
    R = ws[0:9]
    fk_jacobian_flat(q, lengths, offsets, p_out, R, J_out, ws[9:])
    for i in range(3):
        for j in range(3):
            R_out[i, j] = R[3 * i + j]


@jit
def _dot3(a0: float, a1: float, a2: float, b0: float, b1: float, b2: float) -> float:
    """``a0 b0 + a1 b1 + a2 b2``, summed left to right."""
    return a0 * b0 + a1 * b1 + a2 * b2


@jit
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
    :func:`ckik_qp.rotations.log_so3`)."""
    E = np.empty(9)
    for i in range(3):
        for j in range(3):
            E[3 * i + j] = R[i, j]
    return log_so3_flat(E, r_out)


@jit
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
    return math.sqrt(r_out[0] ** 2 + r_out[1] ** 2 + r_out[2] ** 2)


@jit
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
    """Pose error (eq. 4) and commanded twist (eq. 5, see :mod:`ckik_qp.task`).

    Writes ``[p_t - p, log(R_t R^T)]`` to ``err_out`` and ``[v, w]`` to
    ``twist_out``; returns ``(eps_p, eps_R)``.
    """
    Rf = ws[0:9]
    for i in range(3):
        for j in range(3):
            Rf[3 * i + j] = R[i, j]
    return error_and_twist_flat(p, Rf, p_t, R_t, dt, v_lim, w_lim, saturated, err_out, twist_out, ws[9:])


@jit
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
    eps_p = math.sqrt(err_out[0] ** 2 + err_out[1] ** 2 + err_out[2] ** 2)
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


# --------------------------------------------------------------------------- solves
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


@jit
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


@jit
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


@jit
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


@jit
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


@jit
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


@jit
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


@jit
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


@jit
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
    as :func:`ckik_qp.strategy.integrate` does.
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


@jit
def guard_update(
    q: FloatArray, qd: FloatArray, dt: float, lower: FloatArray, upper: FloatArray, q_out: FloatArray, clipped: Any
) -> tuple[float, float, bool]:
    """The loop's update and last guard: ``q_out = clip(q + dt qd)``.

    Writes which variables were clipped into ``clipped``; returns the largest
    clipped distance (0 if none), the largest change ``|q_out - q|`` and whether
    ``qd`` was finite (if not, ``q_out`` is meaningless).
    """
    worst = 0.0
    moved = 0.0
    for i in range(qd.shape[0]):
        if not math.isfinite(qd[i]):
            return 0.0, 0.0, False
    for i in range(q.shape[0]):
        qn = q[i] + dt * qd[i]
        c = qn
        if c > upper[i]:
            c = upper[i]
        elif c < lower[i]:
            c = lower[i]
        clipped[i] = c != qn
        if clipped[i] and abs(qn - c) > worst:
            worst = abs(qn - c)
        d = abs(c - q[i])
        if d > moved:
            moved = d
        q_out[i] = c
    return worst, moved, True


@jit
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


@jit
def reflect_thetas(q: FloatArray, reflectable: Any) -> int:
    """Map every negative reflectable ``theta_t`` to ``(-theta_t, delta_t + pi)`` in place.

    ``reflectable`` is a boolean mask over configuration indices marking the
    ``theta`` entries (each followed by its ``delta``). ``delta`` is wrapped into
    ``(-pi, pi]``. Returns how many were reflected.
    """
    count = 0
    for i in range(q.shape[0]):
        if reflectable[i] and q[i] < 0.0:
            q[i] = -q[i]
            d = q[i + 1] + math.pi
            if d > math.pi:
                d -= 2.0 * math.pi
            q[i + 1] = d
            count += 1
    return count
