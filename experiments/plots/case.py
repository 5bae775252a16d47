"""Every figure of one case: the paper's Fig. 5 / Fig. 6 layout and its panels.

For a case run with every strategy of a case file, :func:`write_case_figures`
writes into a folder (``<slug>`` is the case name made file-safe and distinct, see
:func:`~experiments.plots.style.file_stems`):

* ``case-<slug>.<fmt>`` — the overview, laid out like the paper's Fig. 5 / 6:
  (a) configuration-variable trajectories, (b) position and orientation errors,
  (c) start, target and final poses, strategies side by side;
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
from experiments.plots.errors import ErrorPlot, plot_errors
from experiments.plots.manipulator import PosePlot, plot_poses, pose_grid
from experiments.plots.style import Container, drawable, file_stems, new_figure, save, strategy_colors
from experiments.plots.trajectories import TrajectoryPlot, plot_trajectories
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


def plot_case_overview(
    robot: Robot, settings: LoopSettings, case: Case, records: Sequence[RunRecord], *, log: bool = False
) -> CaseOverview:
    """The paper-style figure of one case: (a) trajectories, (b) errors, (c) poses.

    Args:
        robot: The manipulator.
        settings: The loop settings of the runs.
        case: The case (start, target, target configuration if given).
        records: The runs of this case, one per strategy, with traces.
        log: Logarithmic error axes.
    """
    colors = strategy_colors([r.label for r in records])
    n = len(records)
    pose_rows, _ = pose_grid(n)
    heights = [5.6, 5.2 + 0.3 * n, 4.4 * pose_rows + 0.3]
    fig = new_figure(12.0, sum(heights) + 0.4)
    subs: Any = fig.subfigures(3, 1, height_ratios=heights)
    top, middle, bottom = subs
    traj = plot_trajectories(
        robot, records, settings.dt, target_configuration=case.target_configuration, figure=top, colors=colors
    )
    errs = plot_errors(records, settings, log=log, figure=middle, colors=colors)
    poses = plot_poses(
        robot,
        records,
        case.start,
        case.target,
        target_configuration=case.target_configuration,
        figure=bottom,
        colors=colors,
    )
    top.suptitle("(a) configuration variables", x=0.01, ha="left", fontweight="bold")
    middle.suptitle("(b) position and orientation errors", x=0.01, ha="left", fontweight="bold")
    bottom.suptitle("(c) start, target and final poses", x=0.01, ha="left", fontweight="bold")
    fig.suptitle(drawable(f"case {case.name}: {', '.join(r.label for r in records)}"), fontsize="x-large")
    return CaseOverview(fig, traj, errs, poses)


def write_case_figures(
    robot: Robot,
    settings: LoopSettings,
    case: Case,
    records: Sequence[RunRecord],
    out: str | Path,
    *,
    fmt: str = "png",
    log: bool = False,
    kinds: Sequence[str] = KINDS,
    stem: str | None = None,
) -> list[Path]:
    """Write the figures of one case (see the module docstring) and return their paths.

    Args:
        robot: The manipulator.
        settings: The loop settings of the runs.
        case: The case.
        records: Runs of this case (one per strategy), with traces.
        out: Output folder (created).
        fmt: ``png``, ``svg`` or ``pdf``.
        log: Logarithmic error axes.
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
    colors = strategy_colors([r.label for r in records])
    paths: list[Path] = []
    for kind in kinds:
        path = folder / (f"{stem}.{fmt}" if kind == "overview" else f"{stem}-{kind}.{fmt}")
        figure: Container
        if kind == "overview":
            figure = plot_case_overview(robot, settings, case, records, log=log).figure
        elif kind == "trajectories":
            figure = plot_trajectories(
                robot, records, settings.dt, target_configuration=case.target_configuration, colors=colors
            ).figure
        elif kind == "errors":
            figure = plot_errors(records, settings, log=log, colors=colors).figure
        else:
            figure = plot_poses(
                robot, records, case.start, case.target, target_configuration=case.target_configuration, colors=colors
            ).figure
        paths.append(save(figure, path, fmt))
    return paths
