"""Tracking-study figure of one path (``ckik track --plot``).

For one path of a tracking file, run by every strategy with one IK iteration per
control period, the figure has three parts:

* **(a) tip path**: the desired tip positions (the path, black dashed) and the
  achieved ones (FK of every period's configuration, each strategy in its colour
  and dash, with its marker at a few staggered points so that coinciding paths
  stay visible), in 3-D and projected onto the world plane in which the paths
  spread most;
* **(b) errors**: the position error ``eps_p(t_k)`` (mm) and the orientation error
  ``eps_R(t_k)`` (rad) over the control periods, on logarithmic axes by default
  (:func:`~experiments.plots.style.log_range`: an exact 0, such as the error of the
  first period, is drawn on the floor, whose tick reads ``0``), and the strip of
  periods in which a variable was clamped by the loop's guard (grey) or held by
  the strategy (yellow);
* **(c) configuration variables** over time with their limits, as in the case
  figures (:func:`~experiments.plots.trajectories.plot_variable_traces`).

The title names the path and the settings that change the outcome, ``theta_boundary``
first. :func:`figure_name` is the file name ``ckik track --plot DIR`` writes.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, cast

import numpy as np
from matplotlib.axes import Axes
from matplotlib.lines import Line2D
from mpl_toolkits.mplot3d import Axes3D  # type: ignore[import-untyped]

from ckik_qp.ik.settings import LoopSettings
from ckik_qp.ik.tracking import TrackingResult
from ckik_qp.model.kinematics import forward
from ckik_qp.model.paths import Trajectory
from ckik_qp.model.robot import Robot
from ckik_qp.validation import FloatArray
from experiments.identity import TARGET_COLOR
from experiments.plots.manipulator import ZOOM, label_axes
from experiments.plots.style import (
    Container,
    LogRange,
    activity_handles,
    activity_strip,
    apply_log_range,
    drawable,
    in_label_order,
    labels_with_boundaries,
    line_style,
    log_range,
    marker_style,
    new_figure,
    time_label,
)
from experiments.plots.trajectories import TrajectoryPlot, plot_variable_traces, variable_grid

_AXES = ("x", "y", "z")


@dataclass(frozen=True)
class TrackingSeries:
    """What the figure draws for one strategy.

    Attributes:
        label: Strategy label.
        time: ``(k+1,)`` s, ``t_k = k dt``.
        position_error: ``(k+1,)`` mm.
        orientation_error: ``(k+1,)`` rad.
        tip: ``(k+1, 3)`` achieved tip positions (FK of the trace), mm.
    """

    label: str
    time: FloatArray
    position_error: FloatArray
    orientation_error: FloatArray
    tip: FloatArray


@dataclass(frozen=True)
class TrackingPlot:
    """The figure and its data.

    Attributes:
        figure: The figure.
        series: One entry per strategy, in the order given.
        desired: ``(K, 3)`` the path's tip positions, mm.
        path_axes: The 3-D tip-path panel.
        projection_axes: The projected tip-path panel.
        projection: The two world axes of the projection (indices into x, y, z).
        position_axes: Axes of ``eps_p``.
        orientation_axes: Axes of ``eps_R``.
        activity_axes: The strip of held / clamped periods.
        trajectories: The configuration-variable panels.
        ranges: Log ranges of the position and orientation axes (``None`` when linear).
        title: The figure's title.
    """

    figure: Container
    series: tuple[TrackingSeries, ...]
    desired: FloatArray
    path_axes: Axes3D
    projection_axes: Axes
    projection: tuple[int, int]
    position_axes: Axes
    orientation_axes: Axes
    activity_axes: Axes
    trajectories: TrajectoryPlot
    ranges: tuple[LogRange, LogRange] | None
    title: str


def figure_name(stem: str, fmt: str) -> str:
    """The file ``ckik track --plot DIR`` writes for a path whose file stem is ``stem``: ``track-<stem>.<fmt>``."""
    return f"track-{stem}.{fmt}"


def tracking_title(
    path: str, settings: LoopSettings, labels: Sequence[str], boundaries: Mapping[str, str] | None = None
) -> str:
    """``tracking 'circle': theta_boundary = limit, dt = 0.001 s, damping 1e-06; crmrc, drm``.

    A label whose own ``theta_boundary`` (``boundaries``) differs is marked with it.
    """
    headline = settings.theta_boundary.value
    return drawable(
        f"tracking {path!r}: theta_boundary = {headline}, dt = {settings.dt:g} s, "
        f"damping {settings.damping:g}, one IK iteration per period\n"
        + labels_with_boundaries(labels, headline, boundaries)
    )


def projection_plane(desired: FloatArray, achieved: FloatArray) -> tuple[int, int]:
    """The two world axes of the projection: those along which the desired path spreads most.

    The third is projected out: a circle is seen in its plane. Where the desired
    path does not decide (a line spreads along one axis, a roll in place along
    none), the spread of the achieved paths does.
    """
    d = np.ptp(np.asarray(desired, dtype=float).reshape(-1, 3), axis=0)
    a = np.ptp(np.asarray(achieved, dtype=float).reshape(-1, 3), axis=0)
    weight = d + 1e-6 * a
    keep = sorted(int(i) for i in np.argsort(weight, kind="stable")[1:])
    return keep[0], keep[1]


def plot_tracking(
    robot: Robot,
    path: str,
    trajectory: Trajectory,
    results: Sequence[tuple[str, TrackingResult]],
    settings: LoopSettings,
    *,
    log: bool = True,
    boundaries: Mapping[str, str] | None = None,
) -> TrackingPlot:
    """Tip path, errors and configuration variables of every strategy on one path.

    Args:
        robot: The manipulator.
        path: Path name (title).
        trajectory: The path's target poses (the desired tip positions).
        results: ``(label, result)`` per strategy.
        settings: The loop settings of the runs (``dt``, ``theta_boundary``, damping).
        log: Logarithmic error axes (the default; ``False``: linear from 0).
        boundaries: Label -> the ``theta_boundary`` it ran with, where a strategy's own
            ``loop_defaults`` made it differ from ``settings`` (for the title).
    """
    dt = settings.dt
    results = in_label_order(results, lambda r: r[0])
    labels = [label for label, _ in results]
    n = len(results)
    rows, _ = variable_grid(robot.n)
    heights = [5.4, 5.6 + 0.25 * n, (2.5 + 0.17 * n) * rows + 1.2]
    fig = new_figure(13.0, sum(heights) + 0.8)
    top, middle, bottom = cast(Any, fig.subfigures(3, 1, height_ratios=heights))
    series = []
    for label, res in results:
        tr = res.trace
        t = tr.time(dt)
        tip = np.asarray(forward(robot, tr.q).position, dtype=float).reshape(-1, 3)
        series.append(TrackingSeries(label, t, tr.position_error, tr.orientation_error, tip))
    desired = np.asarray(trajectory.positions, dtype=float)

    # (a) tip path
    ax3 = cast(Axes3D, top.add_subplot(1, 2, 1, projection="3d"))
    ax2 = top.add_subplot(1, 2, 2)
    plane = projection_plane(desired, np.concatenate([s.tip for s in series]))
    ax3.plot(*desired.T, color=TARGET_COLOR, ls="--", lw=1.4, gid="tip:desired", zorder=5)
    ax2.plot(*desired[:, list(plane)].T, color=TARGET_COLOR, ls="--", lw=1.4, gid="projection:desired", zorder=5)
    ax3.scatter(*desired[0], color=TARGET_COLOR, marker="o", s=25, depthshade=False)
    ax2.plot(*desired[0, list(plane)], "o", color=TARGET_COLOR, ms=5)
    for k, s in enumerate(series):
        step = max(1, s.tip.shape[0] // 8)
        every = (k * step // max(n, 1), step)
        kw = {**line_style(s.label), **marker_style(s.label, 6.0), "markevery": every, "lw": 1.4}
        ax3.plot(*s.tip.T, gid=f"tip:{s.label}", **kw)
        ax2.plot(s.tip[:, plane[0]], s.tip[:, plane[1]], gid=f"projection:{s.label}", **kw)
    label_axes(ax3)
    _cube_limits(ax3, np.concatenate([desired, *[s.tip for s in series]]))
    ax3.set_box_aspect((1.0, 1.0, 1.0), zoom=ZOOM)
    ax3.set_title("tip path in 3-D", fontsize="medium")
    ax2.set_aspect("equal", adjustable="datalim")
    ax2.set_xlabel(f"{_AXES[plane[0]]} [mm]")
    ax2.set_ylabel(f"{_AXES[plane[1]]} [mm]")
    ax2.grid(alpha=0.3)
    dropped = ({0, 1, 2} - set(plane)).pop()
    ax2.set_title(f"tip path projected onto the {_AXES[plane[0]]}-{_AXES[plane[1]]} plane", fontsize="medium")
    handles: list[Any] = [Line2D([], [], color=TARGET_COLOR, ls="--", lw=1.6, marker="o", ms=4, label="desired")]
    handles += [Line2D([], [], lw=1.4, label=drawable(f"achieved ({s.label})"), **_look(s.label)) for s in series]
    top.legend(handles=handles, loc="outside right center", fontsize="small")
    top.suptitle(
        f"(a) tip path: desired against achieved ({_AXES[dropped]} projected out on the right)",
        x=0.01,
        ha="left",
        fontweight="bold",
    )

    # (b) errors
    ax_p, ax_r, ax_a = middle.subplots(3, 1, sharex=True, height_ratios=[3, 3, 0.35 + 0.3 * n])
    ranges: tuple[LogRange, LogRange] | None = None
    if log:
        ranges = (
            log_range([s.position_error for s in series], [settings.position_tolerance]),
            log_range([s.orientation_error for s in series], [settings.orientation_tolerance]),
        )
    for k, s in enumerate(series):
        ep = ranges[0].clip(s.position_error) if ranges else s.position_error
        er = ranges[1].clip(s.orientation_error) if ranges else s.orientation_error
        step = max(1, ep.size // 8)
        kw = {**line_style(s.label), **marker_style(s.label, 5.0), "markevery": (k * step // max(n, 1), step)}
        ax_p.plot(s.time, ep, lw=1.3, gid=f"position:{s.label}", **kw)
        ax_r.plot(s.time, er, lw=1.3, gid=f"orientation:{s.label}", **kw)
    ax_p.set_ylabel(r"$\varepsilon_p$ [mm]")
    ax_r.set_ylabel(r"$\varepsilon_R$ [rad]")
    for k, ax in enumerate((ax_p, ax_r)):
        ax.grid(alpha=0.3)
        if ranges is not None:
            apply_log_range(ax, ranges[k])
        else:
            ax.set_ylim(bottom=0.0)
    rows_a = [
        (label, np.asarray(res.trace.clamped.any(axis=1), bool), np.asarray(res.trace.held.any(axis=1), bool))
        for label, res in results
    ]
    activity_strip(ax_a, rows_a, dt)
    ax_a.set_title("limit contacts (any variable)", fontsize="small", loc="left")
    t_end = max(float(s.time[-1]) for s in series)
    ax_a.set_xlim(-0.02 * t_end, 1.02 * t_end)
    ax_a.set_xlabel(time_label("linear", dt))
    err_handles: list[Any] = [
        Line2D(
            [],
            [],
            lw=1.3,
            label=drawable(
                f"{label}: max {res.max_position_error:.3g} mm, RMS {res.rms_position_error:.3g} mm, "
                f"max {res.max_orientation_error:.3g} rad"
            ),
            **{**line_style(label), **marker_style(label, 5.0)},
        )
        for label, res in results
    ]
    err_handles += activity_handles()
    middle.legend(handles=err_handles, loc="outside lower center", ncols=2, fontsize="small")
    middle.suptitle("(b) position and orientation errors", x=0.01, ha="left", fontweight="bold")

    # (c) configuration variables
    traj = plot_variable_traces(robot, [(label, res.trace) for label, res in results], dt, figure=bottom, markers=True)
    bottom.suptitle("(c) configuration variables", x=0.01, ha="left", fontweight="bold")
    title = tracking_title(path, settings, labels, boundaries)
    fig.suptitle(title, fontsize="large")
    return TrackingPlot(fig, tuple(series), desired, ax3, ax2, plane, ax_p, ax_r, ax_a, traj, ranges, title)


def _look(label: str, size: float = 6.0) -> dict[str, Any]:
    """Line and marker keywords of a label."""
    return {**line_style(label), **marker_style(label, size)}


def _cube_limits(ax: Axes3D, points: FloatArray) -> None:
    """Equal axis ranges around the points, mm (a path of a few mm is not stretched to a cube of 1 mm)."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    centre, half = (lo + hi) / 2, max(float(np.max(hi - lo)) / 2 * 1.1, 1.0)
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
