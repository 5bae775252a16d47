"""Every figure of one case: the paper's Fig. 5 / Fig. 6 layout and its panels.

For a case run with every strategy of a case file, :func:`write_case_figures`
writes into a folder (``<slug>`` is the case name made file-safe and distinct, see
:func:`~experiments.plots.style.file_stems`):

* ``case-<slug>.<fmt>`` — the overview, laid out like the paper's Fig. 5 / 6:
  (a) configuration-variable trajectories, (b) position and orientation errors,
  (c) start, target and final poses, strategies side by side; its title names
  the case, its ``title:`` (for ``paper_table3.yaml`` the paper's figure it
  reproduces), the strategies and the settings. (a) and (b) share one time axis
  (:func:`~experiments.plots.style.time_scale`);
* ``case-<slug>-trajectories.<fmt>``, ``case-<slug>-errors.<fmt>``,
  ``case-<slug>-poses.<fmt>`` — the same panels as separate figures.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ckik_qp.exceptions import InvalidInput
from ckik_qp.ik.settings import LoopSettings
from ckik_qp.model.robot import Robot
from experiments.config.cases import Case
from experiments.plots.errors import ErrorPlot, end_times, plot_errors
from experiments.plots.manipulator import PANEL_HEIGHT, PosePlot, plot_poses, pose_grid
from experiments.plots.style import (
    Container,
    drawable,
    file_stems,
    in_label_order,
    labels_with_boundaries,
    new_figure,
    save,
    time_scale,
)
from experiments.plots.trajectories import TrajectoryPlot, plot_trajectories, variable_grid
from experiments.runner import RunRecord

#: The figure kinds :func:`write_case_figures` can write.
KINDS: tuple[str, ...] = ("overview", "trajectories", "errors", "poses")


@dataclass(frozen=True)
class CaseOverview:
    """The three panels of one overview figure."""

    figure: Container
    trajectories: TrajectoryPlot
    errors: ErrorPlot
    poses: PosePlot


def case_records(records: Sequence[RunRecord], case: str) -> list[RunRecord]:
    """The runs of one case, in strategy order."""
    out = [r for r in records if r.case == case]
    if not out:
        raise InvalidInput("case", case, "a case with at least one run")
    return out


def case_title(case: Case, settings: LoopSettings, records: Sequence[RunRecord]) -> str:
    """The overview's title: the case, what it reproduces, the strategies and the settings.

    A strategy that ran with another ``theta_boundary`` (its ``loop_defaults``) is marked with it.
    """
    head = f"case {case.name}" + (f": {case.title}" if case.title else "")
    headline = settings.theta_boundary.value
    own = {r.label: r.settings.theta_boundary.value for r in records if r.settings is not None}
    return drawable(
        f"{head}\n{labels_with_boundaries([r.label for r in records], headline, own)}; dt = {settings.dt:g} s, "
        f"damping {settings.damping:g}, thresholds "
        f"{settings.position_tolerance:g} mm / {settings.orientation_tolerance:g} rad, "
        f"theta_boundary = {headline}"
    )


def plot_case_overview(
    robot: Robot,
    settings: LoopSettings,
    case: Case,
    records: Sequence[RunRecord],
    *,
    log: bool = True,
    time_axis: str = "auto",
) -> CaseOverview:
    """The paper-style figure of one case: (a) trajectories, (b) errors, (c) poses.

    Args:
        robot: The manipulator.
        settings: The loop settings of the runs.
        case: The case (start, target, target configuration if given).
        records: The runs of this case, one per strategy, with traces.
        log: Logarithmic error axes (the default).
        time_axis: ``auto``, ``linear`` or ``log`` time axis of (a) and (b).
    """
    records = in_label_order(records, lambda r: r.label)
    n = len(records)
    pose_rows, _ = pose_grid(n)
    rows, _ = variable_grid(robot.n)
    heights = [(2.5 + 0.17 * n) * rows + 1.0, 6.4 + 0.3 * n, PANEL_HEIGHT * pose_rows + 0.8]
    fig = new_figure(12.0, sum(heights) + 0.6)
    subs: Any = fig.subfigures(3, 1, height_ratios=heights)
    top, middle, bottom = subs
    ends, t_end = end_times(records, settings.dt)
    scale = time_scale(time_axis, ends, t_end)
    traj = plot_trajectories(
        robot, records, settings.dt, target_configuration=case.target_configuration, figure=top, time_axis=scale
    )
    errs = plot_errors(records, settings, log=log, figure=middle, time_axis=scale)
    poses = plot_poses(
        robot,
        records,
        case.start,
        case.target,
        target_configuration=case.target_configuration,
        figure=bottom,
    )
    top.suptitle("(a) configuration variables", x=0.01, ha="left", fontweight="bold")
    middle.suptitle("(b) position and orientation errors", x=0.01, ha="left", fontweight="bold")
    bottom.suptitle("(c) start, target and final poses", x=0.01, ha="left", fontweight="bold")
    fig.suptitle(case_title(case, settings, records), fontsize="large")
    return CaseOverview(fig, traj, errs, poses)


def write_case_figures(
    robot: Robot,
    settings: LoopSettings,
    case: Case,
    records: Sequence[RunRecord],
    out: str | Path,
    *,
    fmt: str = "png",
    log: bool = True,
    kinds: Sequence[str] = KINDS,
    stem: str | None = None,
    time_axis: str = "auto",
) -> list[Path]:
    """Write the figures of one case (see the module docstring) and return their paths.

    Args:
        robot: The manipulator.
        settings: The loop settings of the runs.
        case: The case.
        records: Runs of this case (one per strategy), with traces.
        out: Output folder (created).
        fmt: ``png``, ``svg`` or ``pdf``.
        log: Logarithmic error axes (the default).
        kinds: Which of :data:`KINDS` to write.
        stem: File-name stem after ``case-`` (default: the case's own of
            :func:`~experiments.plots.style.file_stems`; a caller writing several
            cases passes the stems of all their names, so that no two collide).
    """
    for i, k in enumerate(kinds):
        if k not in KINDS:
            raise InvalidInput(f"kinds[{i}]", k, "one of " + ", ".join(KINDS))
    folder = Path(out)
    stem = f"case-{stem if stem is not None else file_stems([case.name])[0]}"
    ends, t_end = end_times(records, settings.dt)
    scale = time_scale(time_axis, ends, t_end)
    paths: list[Path] = []
    for kind in kinds:
        path = folder / (f"{stem}.{fmt}" if kind == "overview" else f"{stem}-{kind}.{fmt}")
        figure: Container
        if kind == "overview":
            figure = plot_case_overview(robot, settings, case, records, log=log, time_axis=scale).figure
        elif kind == "trajectories":
            figure = plot_trajectories(
                robot, records, settings.dt, target_configuration=case.target_configuration, time_axis=scale
            ).figure
        elif kind == "errors":
            figure = plot_errors(records, settings, log=log, time_axis=scale).figure
        else:
            figure = plot_poses(
                robot, records, case.start, case.target, target_configuration=case.target_configuration
            ).figure
        if kind != "overview":
            root = figure.get_figure(root=True)
            if root is not None:
                root.suptitle(case_title(case, settings, records), fontsize="medium")
        paths.append(save(figure, path, fmt))
    return paths
