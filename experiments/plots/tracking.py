"""Tracking-study figure: error over time per strategy, and limit contacts.

For one path of a tracking file: the position error ``eps_p(t_k)`` (mm) and the
orientation error ``eps_R(t_k)`` (rad) of every strategy over the control
periods, and a strip per strategy marking the periods in which a variable was
held at a limit by the strategy (yellow) or clipped by the loop's guard (dark).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ckik_qp.ik.tracking import TrackingResult
from ckik_qp.validation import FloatArray
from experiments.plots.style import CLAMPED_COLOR, HELD_COLOR, Container, drawable, new_figure, runs, strategy_colors


@dataclass(frozen=True)
class TrackingSeries:
    """What the figure draws for one strategy (for tests and reuse)."""

    label: str
    time: FloatArray  # s
    position_error: FloatArray  # mm
    orientation_error: FloatArray  # rad


@dataclass(frozen=True)
class TrackingPlot:
    """The figure and its data."""

    figure: Container
    series: tuple[TrackingSeries, ...]


def plot_tracking(
    path: str, results: Sequence[tuple[str, TrackingResult]], dt: float, *, log: bool = False
) -> TrackingPlot:
    """Errors over time of every strategy on one path.

    Args:
        path: Path name (title).
        results: ``(label, result)`` per strategy.
        dt: Control period, s.
        log: Logarithmic error axes.
    """
    fig = new_figure(10.0, 6.5)
    axes = fig.subplots(3, 1, sharex=True, height_ratios=[3, 3, 1])
    colors = strategy_colors([label for label, _ in results])
    series = []
    for label, res in results:
        t = np.arange(res.trace.position_error.shape[0], dtype=float) * dt
        s = TrackingSeries(label, t, res.trace.position_error, res.trace.orientation_error)
        series.append(s)
        c = colors[label]
        axes[0].plot(
            t,
            s.position_error,
            color=c,
            lw=1.3,
            label=f"{label}: max {res.max_position_error:.3g} mm, RMS {res.rms_position_error:.3g} mm",
        )
        axes[1].plot(t, s.orientation_error, color=c, lw=1.3, label=f"{label}: max {res.max_orientation_error:.3g} rad")
    axes[0].set_ylabel(r"$\varepsilon_p$ [mm]")
    axes[1].set_ylabel(r"$\varepsilon_R$ [rad]")
    for ax in axes[:2]:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper left")
        if log:
            ax.set_yscale("symlog", linthresh=1e-4)
    ax = axes[2]
    for row, (_, res) in enumerate(results):
        held = np.asarray(res.trace.held.any(axis=1), dtype=bool)
        clamped = np.asarray(res.trace.clamped.any(axis=1), dtype=bool)
        for mask, color in ((held, HELD_COLOR), (clamped, CLAMPED_COLOR)):
            spans = [(a * dt, n * dt) for a, n in runs(mask)]
            if spans:
                ax.broken_barh(spans, (row - 0.35, 0.7), color=color)
    ax.set_yticks(range(len(results)), [label for label, _ in results], fontsize=8)
    ax.set_ylim(-0.6, len(results) - 0.4)
    ax.invert_yaxis()
    ax.set_xlabel("time [s]")
    ax.set_title("limit contacts: held by the strategy (yellow), clipped by the loop (dark)", fontsize=8, loc="left")
    fig.suptitle(drawable(f"tracking: {path}"))
    return TrackingPlot(fig, tuple(series))
