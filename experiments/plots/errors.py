"""Position and orientation error over time (the paper's Fig. 5(b) / 6(b)).

Top: ``eps_p = ||p_target - p||`` in mm; middle: ``eps_R`` (angle of the rotation
error, eq. 4) in rad; both against simulated time ``k dt`` in s, one line per
strategy in its own colour and dash, the convergence thresholds dashed. The error
axes are logarithmic by default, over a range that always contains the thresholds
(:func:`~experiments.plots.style.log_range`: a value under the floor, such as an
exact 0, is drawn on the floor, whose tick then reads ``0`` or ``<10^k``); the time
axis is linear, or logarithmic above ``10 dt`` when a run converges before a tenth
of it (:func:`~experiments.plots.style.time_scale`), so that DRM's 0.19 s on Table
III #2 spans about half of a 10 s axis instead of a few pixels.

The *largest rise* of the position error is marked where it exceeds the position
threshold: with the running minimum :math:`m_k = \\min_{j \\le k} \\varepsilon_{p,j}`,

.. math::

    \\Delta = \\max_k (\\varepsilon_{p,k} - m_k), \\qquad
    k^\\ast = \\arg\\max_k (\\varepsilon_{p,k} - m_k), \\qquad
    k_0 = \\arg\\min_{j \\le k^\\ast} \\varepsilon_{p,j},

which is the run's ``divergence`` (:func:`ckik_qp.ik.results.largest_rise`); the span
``[k_0 dt, k^* dt]`` is shaded and an arrow goes from the minimum to the peak.
The bottom strip shows, per strategy, the updates in which the loop's guard
clamped any variable (grey, lower half of its row) and those in which the strategy
held one (yellow, upper half), in the colours of every other figure. The legend
sits below the strip, outside the data.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.lines import Line2D

from ckik_qp.exceptions import InvalidInput
from ckik_qp.ik.settings import LoopSettings
from ckik_qp.validation import BoolArray, FloatArray
from experiments.identity import THRESHOLD_COLOR
from experiments.plots.style import (
    Container,
    LogRange,
    activity_handles,
    activity_strip,
    apply_log_range,
    apply_time_scale,
    drawable,
    in_label_order,
    line_style,
    log_range,
    look,
    marker_style,
    new_figure,
    strategy_handle,
    time_label,
    time_scale,
)
from experiments.runner import RunRecord


class Rise(NamedTuple):
    """The largest rise of the position error above its running minimum.

    Attributes:
        amount: ``Delta`` in mm (0 when the error never rises).
        start_index: ``k_0``, where the running minimum was reached.
        peak_index: ``k^*``, where the rise is largest.
        start_time: ``k_0 dt`` in s.
        peak_time: ``k^* dt`` in s.
        start_error: ``eps_p`` at ``k_0``, mm.
        peak_error: ``eps_p`` at ``k^*``, mm.
    """

    amount: float
    start_index: int
    peak_index: int
    start_time: float
    peak_time: float
    start_error: float
    peak_error: float


def largest_rise_of(errors: FloatArray, dt: float) -> Rise:
    """Locate the largest rise of a position-error sequence (see the module docstring)."""
    e = np.asarray(errors, dtype=float)
    if e.size == 0:
        return Rise(0.0, 0, 0, 0.0, 0.0, float("nan"), float("nan"))
    rise = e - np.minimum.accumulate(e)
    peak = int(np.argmax(rise))
    start = int(np.argmin(e[: peak + 1]))
    return Rise(float(rise[peak]), start, peak, start * dt, peak * dt, float(e[start]), float(e[peak]))


@dataclass(frozen=True)
class ErrorSeries:
    """What the error plot shows for one run.

    Attributes:
        strategy: Strategy label.
        time: ``(k+1,)`` simulated time, s.
        position_error: ``(k+1,)`` ``eps_p``, mm.
        orientation_error: ``(k+1,)`` ``eps_R``, rad.
        rise: Largest rise of ``eps_p``.
        rise_marked: Whether the rise was drawn (it exceeds the position threshold).
        converged_time: Time at which both thresholds held, s (``None`` if not converged).
        clamped: ``(k,)`` update in which the guard clipped any variable.
        held: ``(k,)`` update in which the strategy held any variable.
    """

    strategy: str
    time: FloatArray
    position_error: FloatArray
    orientation_error: FloatArray
    rise: Rise
    rise_marked: bool
    converged_time: float | None
    clamped: BoolArray
    held: BoolArray


@dataclass(frozen=True)
class ErrorPlot:
    """The error figure and the data it shows.

    Attributes:
        figure: The figure (or sub-figure) drawn into.
        position_axes: Axes of ``eps_p``.
        orientation_axes: Axes of ``eps_R``.
        activity_axes: The strip of clamped / held updates.
        series: One entry per strategy.
        log: Whether the error axes are logarithmic.
        time_scale: ``"linear"`` or ``"log"`` (the time axis as drawn).
        ranges: The log ranges of the position and orientation axes (``None`` when linear).
    """

    figure: Container
    position_axes: Axes
    orientation_axes: Axes
    activity_axes: Axes
    series: tuple[ErrorSeries, ...]
    log: bool
    time_scale: str = "linear"
    ranges: tuple[LogRange, LogRange] | None = None


def error_series(record: RunRecord, settings: LoopSettings) -> ErrorSeries:
    """The plotted data of one run (needs a recorded trace)."""
    trace = record.result.trace
    if trace is None:
        raise InvalidInput(f"runs[{record.label}].trace", None, "a recorded trace (run with record_trace=True)")
    t = trace.time(settings.dt)
    rise = largest_rise_of(trace.position_error, settings.dt)
    return ErrorSeries(
        strategy=record.label,
        time=t,
        position_error=trace.position_error.copy(),
        orientation_error=trace.orientation_error.copy(),
        rise=rise,
        rise_marked=rise.amount > settings.position_tolerance,
        converged_time=float(t[-1]) if record.result.converged else None,
        clamped=np.asarray(trace.clamped.any(axis=1), dtype=bool),
        held=np.asarray(trace.held.any(axis=1), dtype=bool),
    )


def _legend_text(record: RunRecord, s: ErrorSeries) -> str:
    res = record.result
    if res.converged:
        outcome = f"converged at {s.converged_time:.3g} s"
    else:
        outcome = f"not converged ({res.failure.value if res.failure else res.status})"
    return drawable(f"{record.label}: {outcome}, largest rise {s.rise.amount:.3g} mm")


def _label(record: RunRecord) -> str:
    return record.label


def end_times(records: Sequence[RunRecord], dt: float) -> tuple[list[float], float]:
    """The converged runs' end times and the longest run's, s (for :func:`~experiments.plots.style.time_scale`)."""
    lengths = [(r, float(r.result.trace.q.shape[0] - 1) * dt) for r in records if r.result.trace is not None]
    return [t for r, t in lengths if r.result.converged], max((t for _, t in lengths), default=0.0)


def plot_errors(
    records: Sequence[RunRecord],
    settings: LoopSettings,
    *,
    log: bool = True,
    figure: Container | None = None,
    time_axis: str = "auto",
) -> ErrorPlot:
    """Draw ``eps_p`` and ``eps_R`` over time for every run, thresholds and rises marked.

    Args:
        records: Runs of one case (one per strategy), with traces.
        settings: The loop settings of the runs (``dt`` and thresholds).
        log: Logarithmic error axes (the default; ``False``: linear from 0).
        figure: Draw into this figure or sub-figure (default: a new figure).
        time_axis: ``auto``, ``linear`` or ``log`` (see :func:`~experiments.plots.style.time_scale`).
    """
    if not records:
        raise InvalidInput("runs", list(records), "at least one run")
    records = in_label_order(records, _label)
    n = len(records)
    fig = figure if figure is not None else new_figure(10.0, 6.8 + 0.3 * n)
    ax_p, ax_r, ax_a = fig.subplots(3, 1, sharex=True, height_ratios=[3, 3, 0.35 + 0.3 * n])
    series = [error_series(r, settings) for r in records]
    t_end = max(float(s.time[-1]) for s in series)
    scale = time_scale(time_axis, [s.converged_time for s in series if s.converged_time is not None], t_end)
    ranges: tuple[LogRange, LogRange] | None = None
    if log:
        ranges = (
            log_range([s.position_error for s in series], [settings.position_tolerance]),
            log_range([s.orientation_error for s in series], [settings.orientation_tolerance]),
        )
    for rec, s in zip(records, series, strict=True):
        style = line_style(rec.label)
        ep = ranges[0].clip(s.position_error) if ranges else s.position_error
        er = ranges[1].clip(s.orientation_error) if ranges else s.orientation_error
        ax_p.plot(s.time, ep, lw=1.3, label=_legend_text(rec, s), gid=f"position:{rec.label}", **style)
        ax_r.plot(s.time, er, lw=1.3, gid=f"orientation:{rec.label}", **style)
        if s.converged_time is not None:
            ax_p.plot([s.converged_time], [ep[-1]], ls="", **marker_style(rec.label, 7.0))
            ax_r.plot([s.converged_time], [er[-1]], ls="", **marker_style(rec.label, 7.0))
        if s.rise_marked:
            middle = math.sqrt(10 * settings.dt * t_end) if scale == "log" else 0.5 * t_end
            right = s.rise.peak_time > middle
            _mark_rise(ax_p, rec.label, s.rise, look(rec.label).color, log=log, right_half=right)
    ax_p.axhline(settings.position_tolerance, color=THRESHOLD_COLOR, ls="--", lw=1.0, gid="threshold:position")
    ax_r.axhline(settings.orientation_tolerance, color=THRESHOLD_COLOR, ls="--", lw=1.0, gid="threshold:orientation")
    ax_p.set_ylabel(r"$\varepsilon_p$ [mm]")
    ax_r.set_ylabel(r"$\varepsilon_R$ [rad]")
    for k, ax in enumerate((ax_p, ax_r)):
        ax.grid(alpha=0.3, which="major")
        if ranges is not None:
            apply_log_range(ax, ranges[k])
        else:
            ax.set_ylim(bottom=0.0)
    activity_strip(ax_a, [(s.strategy, s.clamped, s.held) for s in series], settings.dt)
    ax_a.set_title("limit activity (any variable)", fontsize="small", loc="left")
    apply_time_scale(ax_p, scale, settings.dt, t_end)
    ax_a.set_xlabel(time_label(scale, settings.dt))
    handles: list[Artist] = []
    for rec, s in zip(records, series, strict=True):
        h = strategy_handle(rec.label, marker=False)
        h.set_label(_legend_text(rec, s))
        handles.append(h)
    handles += [
        Line2D([], [], color="#555555", marker="o", ls="", label="its marker: converged here"),
        Line2D(
            [],
            [],
            color=THRESHOLD_COLOR,
            ls="--",
            lw=1.0,
            label=f"threshold ({settings.position_tolerance:g} mm / {settings.orientation_tolerance:g} rad)",
        ),
        *activity_handles(),
    ]
    fig.legend(handles=handles, loc="outside lower center", ncols=2, fontsize="small")
    return ErrorPlot(fig, ax_p, ax_r, ax_a, tuple(series), log, scale, ranges)


def _mark_rise(ax: Axes, label: str, r: Rise, color: str, *, log: bool, right_half: bool) -> None:
    """Shade ``[k_0 dt, k^* dt]``, draw the running minimum and a vertical arrow of the rise."""
    ax.axvspan(r.start_time, r.peak_time, color=color, alpha=0.10, lw=0)
    ax.plot([r.start_time, r.peak_time], [r.start_error, r.start_error], color=color, ls=":", lw=1.2)
    ax.plot([r.start_time], [r.start_error], "v", color=color, ms=6)
    ax.annotate(
        "",
        xy=(r.peak_time, r.peak_error),
        xytext=(r.peak_time, r.start_error),
        arrowprops={"arrowstyle": "<->", "color": color, "lw": 1.8, "shrinkA": 0, "shrinkB": 0},
    )
    middle = (
        float(np.sqrt(r.start_error * r.peak_error))
        if log and r.start_error > 0
        else 0.5 * (r.start_error + r.peak_error)
    )
    ax.annotate(
        drawable(f"{label} diverges:\n+{r.amount:.3g} mm"),
        xy=(r.peak_time, middle),
        xytext=(-12 if right_half else 8, 0),
        textcoords="offset points",
        ha="right" if right_half else "left",
        va="center",
        color=color,
        fontsize="small",
        fontweight="bold",
        bbox={"boxstyle": "round,pad=0.2", "fc": "white", "ec": "none", "alpha": 0.8},
    )
