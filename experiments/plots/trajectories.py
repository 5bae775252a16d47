"""Configuration-variable trajectories over time (the paper's Fig. 5(a) / 6(a)).

One panel per variable of ``[L0, phi, theta1, delta1, ...]`` (mm, rad) against
simulated time ``t_k = k dt`` (s), one line per strategy, with the variable's
position limits (dashed) and the target configuration (dotted) when the case
gives one; the unbounded angles ``phi``, ``delta_t`` are plotted unwrapped, as
the loop integrates them, with the target at every ``2 pi`` equivalent in view.
Two highlights show where the limits act:

* a dark halo where the loop's last guard had to clip the variable back into its
  limits (``trace.clamped``): the variable *sits clamped* at a limit, which is
  what CRMRC relies on and what makes it diverge;
* a yellow halo where the strategy itself held the variable at its limit
  (``trace.held``), e.g. DRM dropping it from the Jacobian (eq. 9).

Update ``k`` moves ``q_k`` to ``q_{k+1}``, so its flags are drawn on ``q_{k+1}``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from matplotlib.axes import Axes
from matplotlib.lines import Line2D

from ckik_qp.exceptions import InvalidInput
from ckik_qp.model.robot import Robot
from ckik_qp.validation import BoolArray, FloatArray
from experiments.plots.style import (
    CLAMPED_COLOR,
    HELD_COLOR,
    LIMIT_COLOR,
    TARGET_COLOR,
    Container,
    drawable,
    new_figure,
    strategy_colors,
    variable_label,
)
from experiments.runner import RunRecord


@dataclass(frozen=True)
class VariableSeries:
    """What one line of the trajectory plot shows.

    Attributes:
        strategy: Strategy label.
        variable: Variable name (``"L0"``, ``"theta1"``, ...).
        unit: ``"mm"`` or ``"rad"``.
        time: ``(k+1,)`` simulated time, s.
        values: ``(k+1,)`` the variable along the trace (mm or rad).
        clamped: ``(k+1,)`` entry was clipped into the limits by the loop's guard
            (entry 0, the start, is never flagged).
        held: ``(k+1,)`` entry was held at a limit by the strategy.
        lower: Lower position limit (``-inf`` if unbounded).
        upper: Upper position limit (``+inf`` if unbounded).
    """

    strategy: str
    variable: str
    unit: str
    time: FloatArray
    values: FloatArray
    clamped: BoolArray
    held: BoolArray
    lower: float
    upper: float


@dataclass(frozen=True)
class TrajectoryPlot:
    """The trajectory figure and the data it shows.

    Attributes:
        figure: The figure (or sub-figure) drawn into.
        axes: One axes per variable, in configuration order.
        series: One entry per (strategy, variable), strategies outer.
    """

    figure: Container
    axes: tuple[Axes, ...]
    series: tuple[VariableSeries, ...]

    def get(self, strategy: str, variable: str) -> VariableSeries:
        """The series of one strategy and variable."""
        for s in self.series:
            if s.strategy == strategy and s.variable == variable:
                return s
        raise InvalidInput("series", (strategy, variable), "a (strategy, variable) pair that was plotted")


def line_gid(strategy: str, variable: str) -> str:
    """The ``gid`` of the line of one strategy and variable (to find it in the figure)."""
    return f"trajectory:{strategy}:{variable}"


def _flags(mask: BoolArray, n_entries: int) -> BoolArray:
    out = np.zeros(n_entries, dtype=bool)
    out[1:] = mask
    return out


def trajectory_series(robot: Robot, record: RunRecord, dt: float) -> list[VariableSeries]:
    """The per-variable series of one run (needs a recorded trace).

    Args:
        robot: The manipulator the run used.
        record: The run, with ``result.trace``.
        dt: Time step in s.
    """
    trace = record.result.trace
    if trace is None:
        raise InvalidInput(f"runs[{record.label}].trace", None, "a recorded trace (run with record_trace=True)")
    t = trace.time(dt)
    k1 = trace.q.shape[0]
    return [
        VariableSeries(
            strategy=record.label,
            variable=robot.names[i],
            unit=robot.units[i],
            time=t,
            values=trace.q[:, i].copy(),
            clamped=_flags(trace.clamped[:, i], k1),
            held=_flags(trace.held[:, i], k1),
            lower=float(robot.lower[i]),
            upper=float(robot.upper[i]),
        )
        for i in range(robot.n)
    ]


def _target_lines(ax: Axes, value: float, *, wrap: bool) -> None:
    """The target value, dotted; for an unbounded angle also every ``value + 2 pi k`` in view."""
    values = [value]
    if wrap:
        lo, hi = ax.get_ylim()
        k = np.arange(math.floor((lo - value) / (2 * math.pi)), math.ceil((hi - value) / (2 * math.pi)) + 1)
        values = [float(v) for v in value + 2 * math.pi * k if lo <= v <= hi] or [value]
    for v in values:
        ax.axhline(v, color=TARGET_COLOR, ls=":", lw=1.0)


def _grid(n: int) -> tuple[int, int]:
    cols = max(1, math.ceil(n / 2)) if n >= 4 else n
    return math.ceil(n / cols), cols


def plot_trajectories(
    robot: Robot,
    records: Sequence[RunRecord],
    dt: float,
    *,
    target_configuration: FloatArray | None = None,
    figure: Container | None = None,
    colors: dict[str, str] | None = None,
) -> TrajectoryPlot:
    """Draw every configuration variable over time for every run.

    Args:
        robot: The manipulator of the runs.
        records: Runs of one case (one per strategy), with traces.
        dt: Time step in s (the x axis is ``k dt``).
        target_configuration: The target as a configuration (mm, rad), drawn as
            a dotted line, if the case gives one (for the unbounded angles
            ``phi``, ``delta_t`` at every ``2 pi`` equivalent in view: they
            reach the target modulo ``2 pi``).
        figure: Draw into this figure or sub-figure (default: a new figure).
        colors: Strategy label -> colour (default: :func:`strategy_colors`).

    Returns:
        The figure, its axes and the plotted data.
    """
    if not records:
        raise InvalidInput("runs", list(records), "at least one run")
    colors = colors or strategy_colors([r.label for r in records])
    rows, cols = _grid(robot.n)
    fig = figure if figure is not None else new_figure(3.6 * cols, 2.4 * rows + 0.6)
    grid = fig.subplots(rows, cols, sharex=True, squeeze=False)
    axes = [grid[i // cols][i % cols] for i in range(robot.n)]
    for ax in [a for row in grid for a in row][robot.n :]:
        ax.set_visible(False)
    series: list[VariableSeries] = []
    for rec in records:
        per_var = trajectory_series(robot, rec, dt)
        series += per_var
        color = colors[rec.label]
        for ax, s in zip(axes, per_var, strict=True):
            if s.clamped.any():
                ax.plot(s.time, np.where(s.clamped, s.values, np.nan), color=CLAMPED_COLOR, lw=5, alpha=0.3)
            if s.held.any():
                ax.plot(s.time, np.where(s.held, s.values, np.nan), color=HELD_COLOR, lw=5, alpha=0.7)
            ax.plot(s.time, s.values, color=color, lw=1.3, gid=line_gid(rec.label, s.variable))
    for i, ax in enumerate(axes):
        for lim in (robot.lower[i], robot.upper[i]):
            if np.isfinite(lim):
                ax.axhline(lim, color=LIMIT_COLOR, ls="--", lw=1.0)
        if target_configuration is not None:
            _target_lines(ax, float(target_configuration[i]), wrap=not robot.bounded[i])
        ax.set_ylabel(variable_label(robot, i))
        ax.grid(alpha=0.3)
        if i // cols == rows - 1 or i + cols >= robot.n:
            ax.set_xlabel("time [s]")
            ax.tick_params(labelbottom=True)
    handles = [Line2D([], [], color=colors[r.label], lw=1.5, label=drawable(r.label)) for r in records]
    handles += [
        Line2D([], [], color=LIMIT_COLOR, ls="--", lw=1.0, label="limit"),
        Line2D([], [], color=CLAMPED_COLOR, lw=5, alpha=0.3, label="clipped to a limit by the loop (clamped)"),
        Line2D([], [], color=HELD_COLOR, lw=5, alpha=0.7, label="held at a limit by the strategy"),
    ]
    if target_configuration is not None:
        handles.insert(len(records), Line2D([], [], color=TARGET_COLOR, ls=":", lw=1.0, label="target"))
    fig.legend(handles=handles, loc="outside lower center", ncols=min(len(handles), 4), fontsize="small")
    return TrajectoryPlot(fig, tuple(axes), tuple(series))
