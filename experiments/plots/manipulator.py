"""3-D drawings of the manipulator (the paper's Fig. 5(c) / 6(c)).

Every point drawn comes from the model: :func:`ckik_qp.model.kinematics.backbone` gives
the base stem, each bent segment sampled along its arc (eq. 14 at fractions of
the segment), the rigid stems and the gripper; :func:`ckik_qp.model.kinematics.frames`
gives the gripper-tip frame ``{g}`` (eq. 18), used for the jaws and the tip
marker. Nothing here re-derives the kinematics, so the drawn tip *is* FK's tip.

:func:`plot_poses` draws one panel per strategy, side by side: the start
configuration (grey), the target (black, dashed, or a frame triad when the target
is a pose), and the strategy's final configuration (its colour), all panels with
the same cubic limits in mm.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal, cast

import numpy as np
from matplotlib.lines import Line2D
from matplotlib.ticker import MaxNLocator
from mpl_toolkits.mplot3d import Axes3D  # type: ignore[import-untyped]

from ckik_qp.exceptions import InvalidInput
from ckik_qp.model.kinematics import backbone, frames
from ckik_qp.model.robot import Robot
from ckik_qp.model.task import Target
from ckik_qp.validation import FloatArray
from experiments.identity import START_COLOR, TARGET_COLOR
from experiments.plots.style import Container, drawable, in_label_order, look, new_figure
from experiments.runner import RunRecord

Role = Literal["start", "target", "final"]
_PART_WIDTH = {"stem": 2.0, "segment": 3.5, "gripper": 2.5}


@dataclass(frozen=True)
class ManipulatorDrawing:
    """One drawn configuration.

    Attributes:
        panel: Label of the panel it is in (the strategy label).
        role: ``"start"``, ``"target"`` or ``"final"``.
        configuration: The configuration drawn (mm, rad).
        parts: Backbone polylines ``[stem0, arc1, stem1, ..., gripper]``, each ``(k, 3)`` mm.
        kinds: ``"stem"``, ``"segment"`` or ``"gripper"`` for every part.
        tip: Gripper-tip position, mm (the last point of the gripper part).
        tip_rotation: Gripper-tip rotation matrix (world frame).
        gids: ``gid`` of the line of every part (to find it in the figure).
    """

    panel: str
    role: Role
    configuration: FloatArray
    parts: tuple[FloatArray, ...]
    kinds: tuple[str, ...]
    tip: FloatArray
    tip_rotation: FloatArray
    gids: tuple[str, ...]


@dataclass(frozen=True)
class PosePlot:
    """The pose figure and what it draws.

    Attributes:
        figure: The figure (or sub-figure) drawn into.
        axes: One 3-D axes per strategy.
        drawings: Every drawn configuration (start, target if known, final per panel).
        limits: ``(3, 2)`` common axis ranges (x, y, z) of equal width, mm.
    """

    figure: Container
    axes: tuple[Axes3D, ...]
    drawings: tuple[ManipulatorDrawing, ...]
    limits: FloatArray


def part_kinds(robot: Robot) -> tuple[str, ...]:
    """Kind of every part of :func:`~ckik_qp.model.kinematics.backbone`: stem, then segment + stem/gripper."""
    kinds = ["stem"]
    for t in range(robot.n_segments):
        kinds += ["segment", "stem" if t + 1 < robot.n_segments else "gripper"]
    return tuple(kinds)


def draw_manipulator(
    ax: Axes3D,
    robot: Robot,
    q: FloatArray,
    *,
    color: str,
    role: Role = "final",
    panel: str = "",
    linestyle: str = "-",
    alpha: float = 1.0,
    samples: int = 32,
) -> ManipulatorDrawing:
    """Draw one configuration into a 3-D axes.

    Args:
        ax: The 3-D axes.
        robot: The manipulator.
        q: Configuration (mm, rad).
        color: Line colour.
        role: What the configuration is (used in ``gid`` s and the result).
        panel: Panel label (used in ``gid`` s and the result).
        linestyle: Matplotlib line style.
        alpha: Opacity.
        samples: Points along each bent segment.

    Returns:
        The drawn geometry (from the model) and the ``gid`` of every line.
    """
    qa = robot.check_configuration(q, "configuration", within_limits=False)
    parts = backbone(robot, qa, samples=samples)
    kinds = part_kinds(robot)
    tip_frame = frames(robot, qa).tip
    tip, R = tip_frame[:3, 3].copy(), tip_frame[:3, :3].copy()
    gids = []
    for i, (pts, kind) in enumerate(zip(parts, kinds, strict=True)):
        gid = f"manipulator:{panel}:{role}:{i}"
        ax.plot(
            pts[:, 0],
            pts[:, 1],
            pts[:, 2],
            color=color,
            lw=_PART_WIDTH[kind],
            ls=linestyle,
            alpha=alpha,
            solid_capstyle="round",
            gid=gid,
        )
        gids.append(gid)
    ends = np.array([p[-1] for p in parts[:-1]])  # joints between parts
    ax.scatter(ends[:, 0], ends[:, 1], ends[:, 2], color=color, s=8, alpha=alpha, depthshade=False)
    if robot.gripper > 0:
        _jaws(ax, tip, R, robot.gripper, color, linestyle, alpha)
    ax.scatter([tip[0]], [tip[1]], [tip[2]], color=color, s=18, marker="o", alpha=alpha, depthshade=False)
    return ManipulatorDrawing(panel, role, qa, tuple(parts), kinds, tip, R, tuple(gids))


def _jaws(ax: Axes3D, tip: FloatArray, R: FloatArray, length: float, color: str, ls: str, alpha: float) -> None:
    """Two fingers along the gripper axis ``z_g``, spread along ``x_g``, ending in the tip plane."""
    x, z = R[:, 0], R[:, 2]
    a, b = 0.22 * length, 0.4 * length
    palm = tip - b * z
    pts = np.array([tip + a * x, palm + a * x, palm - a * x, tip - a * x])
    ax.plot(pts[:, 0], pts[:, 1], pts[:, 2], color=color, lw=1.5, ls=ls, alpha=alpha)


def _triad(ax: Axes3D, target: Target, size: float) -> None:
    """The target pose as a frame: x red, y green, z blue."""
    p = target.position
    for k, c in enumerate(("#C00000", "#008000", "#0000C0")):
        e = p + size * target.rotation[:, k]
        ax.plot([p[0], e[0]], [p[1], e[1]], [p[2], e[2]], color=c, lw=1.5)
    ax.scatter([p[0]], [p[1]], [p[2]], color=TARGET_COLOR, marker="*", s=60, depthshade=False)


def _cube(points: FloatArray, margin: float = 0.08) -> FloatArray:
    """``(3, 2)`` axis ranges of equal width around the points' bounding box, mm."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    centre, half = (lo + hi) / 2, max(float(np.max(hi - lo)) / 2 * (1 + margin), 1.0)
    return np.stack([centre - half, centre + half], axis=1)


#: Most 3-D panels side by side in one row.
MAX_COLUMNS = 3
#: Size of one 3-D panel, inches (a panel of a 12-inch overview is as wide as its share of it).
PANEL_WIDTH = 5.0
PANEL_HEIGHT = 5.2
#: Scale of the 3-D box inside its axes: below 1 leaves room for the tick and axis labels
#: (matplotlib's layout does not measure them, and at 1 the z label is cut off at the right).
ZOOM = 0.82


def label_axes(ax: Axes3D) -> None:
    """Axis labels in mm and readable ticks of a 3-D panel."""
    ax.set_xlabel("x [mm]", labelpad=2)
    ax.set_ylabel("y [mm]", labelpad=2)
    ax.set_zlabel("z [mm]", labelpad=2)
    ax.tick_params(labelsize="small", pad=0)
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_major_locator(MaxNLocator(5))


def pose_grid(n: int) -> tuple[int, int]:
    """Rows and columns of the panels of ``n`` strategies (at most :data:`MAX_COLUMNS` per row)."""
    cols = min(max(n, 1), MAX_COLUMNS)
    return -(-n // cols), cols


def plot_poses(
    robot: Robot,
    records: Sequence[RunRecord],
    start: FloatArray,
    target: Target,
    *,
    target_configuration: FloatArray | None = None,
    figure: Container | None = None,
    elevation: float = 22.0,
    azimuth: float = -58.0,
) -> PosePlot:
    """Start, target and final configuration of every run, one 3-D panel per strategy.

    Args:
        robot: The manipulator.
        records: Runs of one case (one per strategy).
        start: The start configuration (mm, rad).
        target: The target pose (drawn as a frame triad).
        target_configuration: The target as a configuration, drawn dashed, if known.
        figure: Draw into this figure or sub-figure (default: a new figure).
        elevation: View elevation, degrees.
        azimuth: View azimuth, degrees.
    """
    if not records:
        raise InvalidInput("runs", list(records), "at least one run")
    records = in_label_order(records, lambda r: r.label)
    n = len(records)
    rows, cols = pose_grid(n)
    fig = figure if figure is not None else new_figure(PANEL_WIDTH * cols, PANEL_HEIGHT * rows + 0.5)
    axes: list[Axes3D] = []
    drawings: list[ManipulatorDrawing] = []
    for i, rec in enumerate(records):
        ax = cast(Axes3D, fig.add_subplot(rows, cols, i + 1, projection="3d"))
        axes.append(ax)
        label = rec.label
        drawings.append(draw_manipulator(ax, robot, start, color=START_COLOR, role="start", panel=label, alpha=0.9))
        if target_configuration is not None:
            drawings.append(
                draw_manipulator(
                    ax, robot, target_configuration, color=TARGET_COLOR, role="target", panel=label, linestyle="--"
                )
            )
        drawings.append(
            draw_manipulator(ax, robot, rec.result.configuration, color=look(label).color, role="final", panel=label)
        )
        res = rec.result
        err = f"$\\varepsilon_p$ = {res.position_error:.3g} mm, $\\varepsilon_R$ = {res.orientation_error:.3g} rad"
        head = "converged pose" if res.converged else "pose reached"
        ax.set_title(drawable(f"{label}: {head} after {res.iterations} iterations\n{err}"), fontsize="medium")
        ax.view_init(elev=elevation, azim=azimuth)
        label_axes(ax)
    pts = np.concatenate([np.concatenate(d.parts) for d in drawings] + [target.position[None, :], np.zeros((1, 3))])
    limits = _cube(pts)
    size = 0.08 * float(limits[0, 1] - limits[0, 0])
    for ax in axes:
        _triad(ax, target, size)
        ax.set_xlim(*limits[0])
        ax.set_ylim(*limits[1])
        ax.set_zlim(*limits[2])
        ax.set_box_aspect((1.0, 1.0, 1.0), zoom=ZOOM)
    handles = [
        Line2D([], [], color=START_COLOR, lw=2.5, label="start"),
        Line2D([], [], color=TARGET_COLOR, lw=2.5, ls="--", label="target"),
    ]
    handles += [
        Line2D([], [], color=look(r.label).color, lw=2.5, label=drawable(f"final ({r.label})")) for r in records
    ]
    fig.legend(handles=handles, loc="outside lower center", ncols=min(len(handles), 6), fontsize="small")
    return PosePlot(fig, tuple(axes), tuple(drawings), limits)
