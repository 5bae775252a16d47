"""Target trajectories for tracking studies: lines, circles, timed pose files.

A :class:`Trajectory` is the target pose sampled at every control period
``t_k = k dt``. Orientation is held at the start orientation, or turned at a
constant rate by a total world-frame rotation ``rotate`` (axis times angle,
rad) spread over the duration.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ckik_qp import validation as val
from ckik_qp.exceptions import InvalidInput
from ckik_qp.ik.settings import MAX_ITERATIONS_LIMIT
from ckik_qp.model.rotations import exp_so3, log_so3
from ckik_qp.validation import FloatArray


@dataclass(frozen=True)
class Trajectory:
    """Target poses at every control period.

    Attributes:
        times: ``(K,)`` s, ``t_k = k dt``.
        positions: ``(K, 3)`` mm, world frame.
        rotations: ``(K, 3, 3)`` rotation matrices.
    """

    times: FloatArray
    positions: FloatArray
    rotations: FloatArray

    def __post_init__(self) -> None:
        expected = "times (K,), positions (K, 3), rotations (K, 3, 3) of finite numbers with K >= 2"
        arrays = []
        for name in ("times", "positions", "rotations"):
            try:
                arrays.append(np.asarray(getattr(self, name), dtype=float))
            except (TypeError, ValueError):
                raise InvalidInput(f"trajectory.{name}", getattr(self, name), expected) from None
        times, positions, rotations = arrays
        K = times.shape[0] if times.ndim == 1 else 0
        if K < 2 or positions.shape != (K, 3) or rotations.shape != (K, 3, 3):
            raise InvalidInput("trajectory", (times.shape, positions.shape, rotations.shape), expected)
        if not (np.isfinite(times).all() and np.isfinite(positions).all() and np.isfinite(rotations).all()):
            raise InvalidInput("trajectory", "a non-finite value", expected)
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "positions", positions)
        object.__setattr__(self, "rotations", rotations)

    @property
    def duration(self) -> float:
        """Last sample time, s."""
        return float(self.times[-1])

    @property
    def speeds(self) -> FloatArray:
        """Linear speed of the target between samples, mm/s (``K - 1`` values)."""
        return np.asarray(np.linalg.norm(np.diff(self.positions, axis=0), axis=1) / np.diff(self.times))


def _samples(duration: float, dt: float) -> FloatArray:
    """Sample times ``k dt`` covering ``[0, duration]`` (at least two, at most ``MAX_ITERATIONS_LIMIT + 1``)."""
    step = val.real("dt", dt, minimum=0.0, strict=True)
    periods = duration / step + 1e-9
    if not periods <= MAX_ITERATIONS_LIMIT:  # also catches inf and NaN
        raise InvalidInput(
            "path.duration",
            f"{duration:g} s at dt = {step:g} s",
            f"at most {MAX_ITERATIONS_LIMIT} control periods (a shorter path, a higher speed or a longer dt)",
        )
    K = math.floor(periods) + 1
    return np.arange(max(K, 2), dtype=float) * step


def _rows(field: str, value: ArrayLike) -> FloatArray:
    """``value`` as a float array (its shape is checked by the caller)."""
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInput(field, value, "a (K, 3) array of numbers, one row per sample") from None


def _rotation(field: str, R: ArrayLike) -> FloatArray:
    """``R`` as a finite 3 x 3 rotation matrix (orthonormal, determinant +1)."""
    M = val.matrix(field, R, (3, 3))
    if not np.allclose(M @ M.T, np.eye(3), atol=1e-6) or np.linalg.det(M) < 0:
        raise InvalidInput(field, M.tolist(), "an orthonormal 3x3 matrix with determinant +1")
    return M


def _orientations(R0: FloatArray, rotate: FloatArray, s: FloatArray) -> FloatArray:
    """``exp(s_k rotate) R0`` for fractions ``s_k`` in [0, 1]."""
    return np.asarray(exp_so3(s[:, None] * rotate[None, :]) @ R0)


def line(
    p0: ArrayLike, R0: ArrayLike, end: ArrayLike, speed: float, dt: float, rotate: ArrayLike = (0.0, 0.0, 0.0)
) -> Trajectory:
    """Straight line from ``p0`` to ``end`` (mm) at ``speed`` (mm/s), sampled every ``dt`` (s)."""
    a = val.vector("path.start", p0, 3)
    b = val.vector("path.to", end, 3)
    v = val.real("path.speed", speed, minimum=0.0, strict=True)
    R = _rotation("path.start_rotation", R0)
    with np.errstate(over="ignore"):  # a point ~1e308 away: an infinite length, refused below
        length = float(np.linalg.norm(b - a))
    if length == 0.0:
        raise InvalidInput("path.to", b.tolist(), "a point different from the start position")
    if not math.isfinite(length):
        raise InvalidInput("path.to", b.tolist(), "a point at a finite distance from the start position")
    t = _samples(length / v, dt)
    s = np.minimum(t * v / length, 1.0)
    return Trajectory(t, a + s[:, None] * (b - a), _orientations(R, val.vector("path.rotate", rotate, 3), s))


def circle(
    p0: ArrayLike,
    R0: ArrayLike,
    radius: float,
    normal: ArrayLike,
    speed: float,
    dt: float,
    turns: float = 1.0,
    center: ArrayLike | None = None,
    rotate: ArrayLike = (0.0, 0.0, 0.0),
) -> Trajectory:
    """A circle through the start position ``p0`` at ``speed`` (mm/s).

    Args:
        p0: Start position, mm (on the circle).
        R0: Start orientation.
        radius: mm (> 0); ignored if ``center`` is given (the radius is then
            the distance from ``center`` to ``p0`` in the circle's plane).
        normal: Axis of the circle's plane (right-handed sense of travel).
        speed: mm/s.
        dt: Sample period, s.
        turns: Number of turns (> 0).
        center: Centre, mm; default: ``p0 + radius e`` with ``e`` the unit vector
            of the plane closest to the world ``-x`` (or ``-y``) direction.
        rotate: Total rotation applied over the path (axis times angle, rad).
    """
    p = val.vector("path.start", p0, 3)
    nrm = val.vector("path.normal", normal, 3)
    if np.linalg.norm(nrm) == 0.0:
        raise InvalidInput("path.normal", nrm.tolist(), "a non-zero vector")
    nrm = nrm / np.linalg.norm(nrm)
    v = val.real("path.speed", speed, minimum=0.0, strict=True)
    n_turns = val.real("path.turns", turns, minimum=0.0, strict=True)
    if center is None:
        r = val.real("path.radius", radius, minimum=0.0, strict=True)
        guess = np.array([-1.0, 0.0, 0.0]) if abs(nrm[0]) < 0.9 else np.array([0.0, -1.0, 0.0])
        e = guess - nrm * (guess @ nrm)
        e /= np.linalg.norm(e)
        c = p + r * e
    else:
        c = val.vector("path.center", center, 3)
        d = p - c
        d = d - nrm * (d @ nrm)
        r = float(np.linalg.norm(d))
        if r == 0.0:
            raise InvalidInput("path.center", c.tolist(), "a centre away from the start position")
    R = _rotation("path.start_rotation", R0)
    t = _samples(2 * math.pi * r * n_turns / v, dt)
    u = (p - c) - nrm * ((p - c) @ nrm)
    u /= np.linalg.norm(u)
    w = np.cross(nrm, u)
    phi = np.minimum(t * v / r, 2 * math.pi * n_turns)
    off = (p - c) - r * u  # component of p - c along the normal (0 when p is in the plane)
    pos = c + off + r * (np.cos(phi)[:, None] * u + np.sin(phi)[:, None] * w)
    s = phi / (2 * math.pi * n_turns)
    return Trajectory(t, pos, _orientations(R, val.vector("path.rotate", rotate, 3), s))


def from_samples(times: Sequence[float], positions: ArrayLike, axis_angles: ArrayLike, dt: float) -> Trajectory:
    """Resample timed poses (s, mm, axis-angle rad) every ``dt``.

    Positions are interpolated linearly, rotations along the geodesic between
    consecutive samples; times must increase strictly and start at 0.
    """
    t = val.vector("path.t", times)
    P, A = _rows("path.positions", positions), _rows("path.axis_angles", axis_angles)
    if t.shape[0] < 2 or P.shape != (t.shape[0], 3) or A.shape != (t.shape[0], 3):
        raise InvalidInput("path.file", (t.shape, P.shape, A.shape), "at least 2 rows of t, x, y, z, rx, ry, rz")
    if not np.all(np.isfinite(P)) or not np.all(np.isfinite(A)):
        raise InvalidInput("path.file", "non-finite value", "finite numbers in every row")
    if t[0] != 0.0 or np.any(np.diff(t) <= 0):
        raise InvalidInput("path.t", t.tolist()[:6], "strictly increasing times starting at 0")
    R = exp_so3(A)
    ts = _samples(float(t[-1]), dt)
    idx = np.clip(np.searchsorted(t, ts, side="right") - 1, 0, t.shape[0] - 2)
    f = np.clip((ts - t[idx]) / (t[idx + 1] - t[idx]), 0.0, 1.0)
    pos = P[idx] + f[:, None] * (P[idx + 1] - P[idx])
    rel = log_so3(R[idx + 1] @ np.swapaxes(R[idx], -1, -2))
    rot = exp_so3(f[:, None] * rel) @ R[idx]
    return Trajectory(ts, pos, np.asarray(rot))
