"""Figures of ``ckik bench --figure DIR``: how the batched engine's cost grows.

* ``bench-batch.png`` (section ``batch``): time per trial-iteration against the
  batch size, and the peak memory of :func:`ckik_qp.ik.batch.solve_batch` against
  the batch size, both on log axes, one line per strategy;
* ``bench-scaling.png`` (section ``scaling``): time per trial-iteration against the
  number of segments of :func:`experiments.bench.loop.chain_robot`.

Each strategy has the look of :func:`experiments.identity.strategy_style`.
"""

from __future__ import annotations

import textwrap
from collections.abc import Sequence
from pathlib import Path

from experiments.bench.loop import BatchRow
from experiments.identity import ordered
from experiments.plots.style import drawable, line_style, marker_style, new_figure, save


def _lines(rows: Sequence[BatchRow], x: str, y: str) -> dict[str, tuple[list[float], list[float]]]:
    """Per strategy, the ``(x, y)`` points of ``rows`` sorted by ``x``."""
    out: dict[str, tuple[list[float], list[float]]] = {}
    for label in ordered(sorted({r.label for r in rows})):
        pts = sorted((float(getattr(r, x)), float(getattr(r, y))) for r in rows if r.label == label)
        out[label] = ([p[0] for p in pts], [p[1] for p in pts])
    return out


def batch_figure(rows: Sequence[BatchRow], path: str | Path, title: str) -> Path:
    """Time per trial-iteration and peak memory against the batch size (see the module docstring)."""
    fig = new_figure(10.0, 4.2)
    time_ax, memory_ax = fig.subplots(1, 2)
    for label, (xs, ys) in _lines(rows, "batch", "us_per_trial_iteration").items():
        time_ax.plot(xs, ys, label=drawable(label), **{**line_style(label), **marker_style(label)})
    for label, (xs, ys) in _lines(rows, "batch", "peak_mb").items():
        memory_ax.plot(xs, ys, label=drawable(label), **{**line_style(label), **marker_style(label)})
    time_ax.set(xscale="log", xlabel="batch size (trials)", ylabel="us per trial-iteration", ylim=(0, None))
    memory_ax.set(xscale="log", yscale="log", xlabel="batch size (trials)", ylabel="peak memory of solve_batch, MiB")
    time_ax.set_title("time per trial-iteration")
    memory_ax.set_title("memory")
    for ax in (time_ax, memory_ax):
        ax.grid(True, which="both", alpha=0.3)
    time_ax.legend(frameon=False)
    fig.suptitle(_wrapped(title), fontsize="medium")
    return save(fig, path)


def scaling_figure(rows: Sequence[BatchRow], path: str | Path, title: str) -> Path:
    """Time per trial-iteration against the number of segments (see the module docstring)."""
    fig = new_figure(8.0, 4.2)
    ax = fig.subplots()
    for label, (xs, ys) in _lines(rows, "segments", "us_per_trial_iteration").items():
        ax.plot(xs, ys, label=drawable(label), **{**line_style(label), **marker_style(label)})
    ax.set(xlabel="segments (2 + 2 x segments variables)", ylabel="us per trial-iteration", ylim=(0, None))
    ax.set_xticks(sorted({r.segments for r in rows}))
    ax.grid(True, alpha=0.3)
    ax.legend(frameon=False)
    fig.suptitle(_wrapped(title), fontsize="medium")
    return save(fig, path)


def _wrapped(title: str) -> str:
    """``title`` on lines of at most 100 characters (a section heading can be longer than the figure)."""
    return textwrap.fill(title, 100)
