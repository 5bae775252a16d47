"""Position and orientation error over time (the paper's Fig. 5(b) / 6(b)).

Top: ``eps_p = ||p_target - p||`` in mm; middle: ``eps_R`` (angle of the rotation
error, eq. 4) in rad; both against simulated time ``k dt`` in s, one line per
strategy, the convergence thresholds dashed, linear or logarithmic y axis.

The *largest rise* of the position error is marked where it exceeds the position
threshold: with the running minimum :math:`m_k = \\min_{j \\le k} \\varepsilon_{p,j}`,

.. math::

    \\Delta = \\max_k (\\varepsilon_{p,k} - m_k), \\qquad
    k^\\ast = \\arg\\max_k (\\varepsilon_{p,k} - m_k), \\qquad
    k_0 = \\arg\\min_{j \\le k^\\ast} \\varepsilon_{p,j},

which is the run's ``divergence`` (:func:`ckik_qp.ik.results.largest_rise`); the span
``[k_0 dt, k^* dt]`` is shaded and an arrow goes from the minimum to the peak.
The bottom strip shows, per strategy, the updates in which the loop's guard
clamped any variable (dark) and those in which the strategy held one (yellow).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from matplotlib.axes import Axes
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from ckik_qp.exceptions import InvalidInput
from ckik_qp.ik.settings import LoopSettings
from ckik_qp.validation import BoolArray, FloatArray
from experiments.plots.style import CLAMPED_COLOR, HELD_COLOR, LIMIT_COLOR, Container, new_figure, runs, strategy_colors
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
    """

    figure: Container
    position_axes: Axes
    orientation_axes: Axes
    activity_axes: Axes
    series: tuple[ErrorSeries, ...]
    log: bool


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
    return f"{record.label}: {outcome}, largest rise {s.rise.amount:.3g} mm"


def plot_errors(
    records: Sequence[RunRecord],
    settings: LoopSettings,
    *,
    log: bool = False,
    figure: Container | None = None,
    colors: dict[str, str] | None = None,
) -> ErrorPlot:
    """Draw ``eps_p`` and ``eps_R`` over time for every run, thresholds and rises marked.

    Args:
        records: Runs of one case (one per strategy), with traces.
        settings: The loop settings of the runs (``dt`` and thresholds).
        log: Logarithmic error axes.
        figure: Draw into this figure or sub-figure (default: a new figure).
        colors: Strategy label -> colour (default: :func:`strategy_colors`).
    """
    if not records:
        raise InvalidInput("runs", list(records), "at least one run")
    colors = colors or strategy_colors([r.label for r in records])
    fig = figure if figure is not None else new_figure(9.0, 6.5)
    ax_p, ax_r, ax_a = fig.subplots(3, 1, sharex=True, height_ratios=[3, 3, 0.35 + 0.3 * len(records)])
    series = [error_series(r, settings) for r in records]
    t_end = max(float(s.time[-1]) for s in series)
    for rec, s in zip(records, series, strict=True):
        c = colors[rec.label]
        ax_p.plot(s.time, s.position_error, color=c, lw=1.3, label=_legend_text(rec, s), gid=f"position:{rec.label}")
        ax_r.plot(s.time, s.orientation_error, color=c, lw=1.3, gid=f"orientation:{rec.label}")
        if s.converged_time is not None:
            ax_p.plot([s.converged_time], [s.position_error[-1]], "o", color=c, ms=5)
            ax_r.plot([s.converged_time], [s.orientation_error[-1]], "o", color=c, ms=5)
        if s.rise_marked:
            _mark_rise(ax_p, rec.label, s.rise, c, right_half=s.rise.peak_time > 0.5 * t_end)
    ax_p.axhline(settings.position_tolerance, color=LIMIT_COLOR, ls="--", lw=1.0)
    ax_r.axhline(settings.orientation_tolerance, color=LIMIT_COLOR, ls="--", lw=1.0)
    ax_p.set_ylabel(r"$\varepsilon_p$ [mm]")
    ax_r.set_ylabel(r"$\varepsilon_R$ [rad]")
    for ax in (ax_p, ax_r):
        ax.grid(alpha=0.3, which="both" if log else "major")
        if log:
            ax.set_yscale("log")
        else:
            ax.set_ylim(bottom=0.0)
    handles, _ = ax_p.get_legend_handles_labels()
    handles += [
        Line2D([], [], color=LIMIT_COLOR, ls="--", lw=1.0, label="threshold"),
        Patch(color=CLAMPED_COLOR, alpha=0.8, label="update clamped by the loop"),
        Patch(color=HELD_COLOR, label="variable held by the strategy"),
    ]
    ax_p.legend(handles=handles, fontsize="small", loc="best")
    _activity(ax_a, records, series, settings.dt)
    ax_a.set_xlabel("time [s]")
    return ErrorPlot(fig, ax_p, ax_r, ax_a, tuple(series), log)


def _mark_rise(ax: Axes, label: str, r: Rise, color: str, *, right_half: bool) -> None:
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
    ax.annotate(
        f"{label} diverges:\n+{r.amount:.3g} mm",
        xy=(r.peak_time, 0.5 * (r.start_error + r.peak_error)),
        xytext=(-6 if right_half else 6, 0),
        textcoords="offset points",
        ha="right" if right_half else "left",
        va="center",
        color=color,
        fontsize="small",
        fontweight="bold",
    )


def _activity(ax: Axes, records: Sequence[RunRecord], series: Sequence[ErrorSeries], dt: float) -> None:
    """One row per strategy: clamped updates (dark, lower half) and held ones (yellow, upper half)."""
    n = len(series)
    for row, s in enumerate(series):
        y = n - 1 - row
        clamped = [(a * dt, length * dt) for a, length in runs(s.clamped)]
        held = [(a * dt, length * dt) for a, length in runs(s.held)]
        if clamped:
            ax.broken_barh(clamped, (y - 0.4, 0.4), facecolors=CLAMPED_COLOR, alpha=0.8)
        if held:
            ax.broken_barh(held, (y, 0.4), facecolors=HELD_COLOR)
    ax.set_yticks(range(n), [r.label for r in reversed(records)], fontsize="small")
    ax.set_ylim(-0.6, n - 0.4)
    ax.tick_params(axis="y", length=0)
    ax.set_title("limit activity", fontsize="small", loc="left")
