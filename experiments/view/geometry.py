"""The 3-D geometry a view draws, as point arrays (no plotting here).

Every point comes from the model: :func:`ckik_qp.model.kinematics.backbone` gives
the base stem, each bent segment sampled along its arc, the rigid stems and the
gripper; :func:`ckik_qp.model.kinematics.frames` gives the gripper-tip frame.
Polylines made of several pieces separate them with a row of NaN, which plotly
draws as a gap.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np

from ckik_qp.model.kinematics import backbone, frames
from ckik_qp.model.robot import Robot
from ckik_qp.validation import FloatArray
from experiments.view.limits import FREE

#: Points along each bent segment's arc.
ARC_SAMPLES = 16
#: Length of the drawn gripper and target axes, as a fraction of the scene's width.
TRIAD_FRACTION = 0.12
_GAP = np.full((1, 3), np.nan)


def backbone_parts(robot: Robot, q: FloatArray) -> list[FloatArray]:
    """The backbone of ``q`` as parts ``[stem0, arc1, stem1, ..., gripper]`` (mm)."""
    return backbone(robot, q, samples=ARC_SAMPLES)


def polyline(parts: Sequence[FloatArray]) -> FloatArray:
    """Consecutive parts joined into one polyline, the shared end points kept once."""
    out = [parts[0]]
    for p in parts[1:]:
        out.append(p[1:] if np.allclose(p[0], out[-1][-1]) else p)
    return np.concatenate(out)


def part_of_variable(robot: Robot, variable: int) -> int | None:
    """Index of the backbone part a bounded variable shapes: ``L0`` the base stem, ``theta_t`` arc ``t``."""
    if variable == 0:
        return 0
    if variable >= 2 and variable % 2 == 0 and (variable - 2) // 2 < robot.n_segments:
        return 1 + (variable - 2)
    return None


def highlighted(
    robot: Robot, parts: Sequence[FloatArray], variables: Sequence[int], states: Sequence[int]
) -> tuple[FloatArray, FloatArray]:
    """The parts shaped by variables that are not free, with their states.

    Returns:
        ``(points, values)``: the parts separated by NaN rows, ``(m, 3)`` mm, and the
        state code of every point (NaN on the gaps), ``(m,)``. Empty arrays when every
        variable is free.
    """
    pts: list[FloatArray] = []
    vals: list[FloatArray] = []
    for v, s in zip(variables, states, strict=True):
        part = part_of_variable(robot, int(v))
        if s == FREE or part is None:
            continue
        if pts:
            pts.append(_GAP)
            vals.append(np.array([np.nan]))
        pts.append(parts[part])
        vals.append(np.full(parts[part].shape[0], float(s)))
    if not pts:
        return np.empty((0, 3)), np.empty(0)
    return np.concatenate(pts), np.concatenate(vals)


def triad(position: FloatArray, rotation: FloatArray, length: float) -> tuple[FloatArray, FloatArray]:
    """The three axes of a frame as segments from ``position``: ``(points (8, 3), axis index 0/1/2 per point)``."""
    pts: list[FloatArray] = []
    vals: list[float] = []
    for axis in range(3):
        if axis:
            pts.append(_GAP)
            vals.append(np.nan)
        pts.append(np.stack([position, position + length * rotation[:, axis]]))
        vals += [float(axis), float(axis)]
    return np.concatenate(pts), np.array(vals)


def tip_frame(robot: Robot, q: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Gripper-tip position (mm) and rotation of ``q`` (eq. 18)."""
    tip = frames(robot, q).tip
    return tip[:3, 3], tip[:3, :3]


def cube(points: Iterable[FloatArray], margin: float = 0.08) -> FloatArray:
    """``(3, 2)`` axis ranges of equal width (mm) holding every finite point, with a margin."""
    stacked = np.concatenate([np.asarray(p, dtype=float).reshape(-1, 3) for p in points])
    stacked = stacked[np.isfinite(stacked).all(axis=1)]
    lo, hi = stacked.min(axis=0), stacked.max(axis=0)
    centre = (lo + hi) / 2.0
    half = max(float((hi - lo).max()) / 2.0, 1.0) * (1.0 + margin)
    return np.stack([centre - half, centre + half], axis=1)
