"""Configuration-variable trajectories over time (the paper's Fig. 5(a) / 6(a)).

One panel per variable of ``[L0, phi, theta1, delta1, ...]`` (mm, rad) against
simulated time ``t_k = k dt`` (s), one line per strategy in its own colour and dash
(:func:`experiments.identity.strategy_style`), with the variable's position limits
(dashed, the region beyond them shaded) and the target configuration (dotted, with
a diamond at the right edge) when the case gives one; the unbounded angles ``phi``,
``delta_t`` are plotted unwrapped, as the loop integrates them, with the target at
every ``2 pi`` equivalent in view.

Under the panel of every bounded variable, a strip with one row per strategy
shows where its limits act, in the colours used by every figure:

* *clamped* (grey, lower half of the row): the loop's last guard had to clip the
  variable back into its limits (``trace.clamped``): it *sits clamped* at a limit,
  which is what CRMRC relies on and what makes it diverge;
* *held* (yellow, upper half): the strategy itself held the variable at its limit
  (``trace.held``), e.g. DRM dropping it from the Jacobian (eq. 9).

Two strategies at the same limit at the same time therefore stay apart (their
lines coincide there, their rows do not). Update ``k`` moves ``q_k`` to ``q_{k+1}``,
so its flags are drawn over ``[k dt, (k+1) dt]``. The time axis is linear, or
logarithmic above ``10 dt`` when a run ends before a tenth of it
(:func:`~experiments.plots.style.time_scale`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.lines import Line2D

from ckik_qp.exceptions import InvalidInput
from ckik_qp.ik.results import Trace
from ckik_qp.model.robot import Robot
from ckik_qp.validation import BoolArray, FloatArray
from experiments.identity import LIMIT_COLOR, TARGET_COLOR
from experiments.plots.style import (
    BEYOND_LIMIT_COLOR,
    Container,
    activity_handles,
    activity_strip,
    apply_time_scale,
    in_label_order,
    line_style,
    marker_style,
    new_figure,
    strategy_handle,
    time_label,
    time_scale,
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
        strips: The limit-activity strip under each variable's panel (``None``
            for an unbounded variable), in configuration order.
        time_scale: ``"linear"`` or ``"log"`` (the time axis as drawn).
    """

    figure: Container
    axes: tuple[Axes, ...]
    series: tuple[VariableSeries, ...]
    strips: tuple[Axes | None, ...] = ()
    time_scale: str = "linear"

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
    return trace_series(robot, record.label, trace, dt)


def trace_series(robot: Robot, label: str, trace: Trace, dt: float) -> list[VariableSeries]:
    """The per-variable series of one trace (a run's or a tracking study's).

    Args:
        robot: The manipulator.
        label: Strategy label.
        trace: The history.
        dt: Time step in s.
    """
    t = trace.time(dt)
    k1 = trace.q.shape[0]
    return [
        VariableSeries(
            strategy=label,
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
    """The target value, dotted, with a diamond at the right edge; for an unbounded angle every ``value + 2 pi k``."""
    values = [value]
    if wrap:
        lo, hi = ax.get_ylim()
        k = np.arange(math.floor((lo - value) / (2 * math.pi)), math.ceil((hi - value) / (2 * math.pi)) + 1)
        values = [float(v) for v in value + 2 * math.pi * k if lo <= v <= hi] or [value]
    lo, hi = ax.get_ylim()
    for v in values:
        ax.axhline(v, color=TARGET_COLOR, ls=":", lw=1.2, gid="target")
        if lo <= v <= hi:  # a marker outside the axes would count as a decoration of the layout
            ax.plot([1.0], [v], "D", color=TARGET_COLOR, ms=5, transform=ax.get_yaxis_transform(), clip_on=False)


def _limit_view(ax: Axes, lower: float, upper: float, values: Sequence[FloatArray], target: float | None) -> None:
    """Fit the y range to the data, the target and the limits, and shade the region beyond each limit."""
    data = np.concatenate([np.asarray(v, dtype=float).ravel() for v in values] or [np.zeros(0)])
    data = data[np.isfinite(data)]
    ends = [float(x) for x in (lower, upper, target) if x is not None and np.isfinite(x)]
    candidates = ([float(data.min()), float(data.max())] if data.size else []) + ends
    lo, hi = (min(candidates), max(candidates)) if candidates else (0.0, 1.0)
    pad = 0.07 * (hi - lo) if hi > lo else max(abs(hi), 1.0) * 0.05
    lo, hi = lo - pad, hi + pad
    ax.set_ylim(lo, hi)
    if np.isfinite(lower):
        ax.axhspan(lo, lower, color=BEYOND_LIMIT_COLOR, lw=0, zorder=0)
        ax.axhline(lower, color=LIMIT_COLOR, ls="--", lw=1.0)
    if np.isfinite(upper):
        ax.axhspan(upper, hi, color=BEYOND_LIMIT_COLOR, lw=0, zorder=0)
        ax.axhline(upper, color=LIMIT_COLOR, ls="--", lw=1.0)
    ax.set_ylim(lo, hi)


def variable_grid(n: int) -> tuple[int, int]:
    """Rows and columns of the panels of ``n`` configuration variables."""
    cols = max(1, math.ceil(n / 2)) if n >= 4 else n
    return math.ceil(n / cols), cols


def plot_trajectories(
    robot: Robot,
    records: Sequence[RunRecord],
    dt: float,
    *,
    target_configuration: FloatArray | None = None,
    figure: Container | None = None,
    time_axis: str = "auto",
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
        time_axis: ``auto``, ``linear`` or ``log``
            (:func:`~experiments.plots.style.time_scale`; ``auto`` looks at the
            converged runs' end times).

    Returns:
        The figure, its axes and the plotted data.
    """
    if not records:
        raise InvalidInput("runs", list(records), "at least one run")
    records = in_label_order(records, lambda r: r.label)
    traces = []
    for rec in records:
        if rec.result.trace is None:
            raise InvalidInput(f"runs[{rec.label}].trace", None, "a recorded trace (run with record_trace=True)")
        traces.append((rec.label, rec.result.trace))
    t_end = max(float(tr.q.shape[0] - 1) * dt for _, tr in traces)
    ends = [float(r.result.trace.q.shape[0] - 1) * dt for r in records if r.result.converged and r.result.trace]
    return plot_variable_traces(
        robot,
        traces,
        dt,
        target_configuration=target_configuration,
        figure=figure,
        time_axis=time_scale(time_axis, ends, t_end),
    )


def plot_variable_traces(
    robot: Robot,
    traces: Sequence[tuple[str, Trace]],
    dt: float,
    *,
    target_configuration: FloatArray | None = None,
    figure: Container | None = None,
    time_axis: str = "linear",
    legend: bool = True,
    markers: bool = False,
) -> TrajectoryPlot:
    """Draw every configuration variable of every ``(label, trace)`` over time, limits and strips included.

    Args:
        robot: The manipulator.
        traces: ``(strategy label, trace)`` per line.
        dt: Time step in s.
        target_configuration: Drawn dotted when given.
        figure: Draw into this figure or sub-figure (default: a new figure).
        time_axis: ``linear`` or ``log`` (``auto`` is resolved over the traces' ends).
        legend: Add the legend below the panels.
        markers: Mark every line with its strategy's marker at a few staggered
            points, so lines that coincide stay visible.
    """
    if not traces:
        raise InvalidInput("runs", list(traces), "at least one run")
    t_end = max(float(tr.q.shape[0] - 1) * dt for _, tr in traces)
    scale = time_scale(time_axis, [], t_end)  # "auto" without end times: linear
    rows, cols = variable_grid(robot.n)
    n = len(traces)
    fig = figure if figure is not None else new_figure(3.8 * cols, (2.5 + 0.17 * n) * rows + 0.9)
    strip_h = 0.12 + 0.085 * n
    grid = fig.add_gridspec(2 * rows, cols, height_ratios=[1.0, strip_h] * rows, hspace=0.05)
    axes: list[Axes] = []
    strips: list[Axes | None] = []
    first: Axes | None = None
    for i in range(robot.n):
        r, c = divmod(i, cols)
        ax = fig.add_subplot(grid[2 * r, c], sharex=first)
        first = first or ax
        axes.append(ax)
        strips.append(fig.add_subplot(grid[2 * r + 1, c], sharex=first) if robot.bounded[i] else None)
    series: list[VariableSeries] = []
    per_label = [(label, trace_series(robot, label, trace, dt)) for label, trace in traces]
    for k, (label, per_var) in enumerate(per_label):
        series += per_var
        for ax, s in zip(axes, per_var, strict=True):
            extra: dict[str, object] = {}
            if markers:
                step = max(1, s.values.size // 6)
                extra = {**marker_style(label, 5.0), "markevery": (k * step // max(n, 1), step)}
            ax.plot(s.time, s.values, lw=1.3, gid=line_gid(label, s.variable), **{**line_style(label), **extra})
    for i, ax in enumerate(axes):
        vals = [s.values for s in series if s.variable == robot.names[i]]
        target = float(target_configuration[i]) if target_configuration is not None else None
        _limit_view(ax, float(robot.lower[i]), float(robot.upper[i]), vals, target if robot.bounded[i] else None)
        if target is not None:
            _target_lines(ax, target, wrap=not robot.bounded[i])
        ax.set_ylabel(variable_label(robot, i))
        ax.grid(alpha=0.3)
        strip = strips[i]
        if strip is not None:
            activity_strip(
                strip,
                [(label, s.clamped[1:], s.held[1:]) for (label, per_var) in per_label for s in per_var[i : i + 1]],
                dt,
                fontsize="x-small",
            )
    apply_time_scale(axes[0], scale, dt, t_end)
    for i, ax in enumerate(axes):
        r, c = divmod(i, cols)
        bottom_of_column = all((j // cols) <= r for j in range(c, robot.n, cols))
        strip = strips[i]
        lowest: Axes = strip if strip is not None else ax
        for a in (ax, strip):
            if a is not None:
                a.tick_params(labelbottom=bottom_of_column and a is lowest)
        if bottom_of_column:
            lowest.set_xlabel(time_label(scale, dt), fontsize="small")
    if legend:
        handles: list[Artist] = [strategy_handle(label, marker=markers) for label, _ in traces]
        if target_configuration is not None:
            handles.append(Line2D([], [], color=TARGET_COLOR, ls=":", lw=1.2, marker="D", ms=5, label="target"))
        handles.append(Line2D([], [], color=LIMIT_COLOR, ls="--", lw=1.0, label="limit (beyond it shaded)"))
        handles += activity_handles()
        fig.legend(handles=handles, loc="outside lower center", ncols=min(len(handles), 5), fontsize="small")
    return TrajectoryPlot(fig, tuple(axes), tuple(series), tuple(strips), scale)
