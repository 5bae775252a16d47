"""Figures of a sweep (``ckik plot-sweep``), from the rows of :func:`experiments.sweeps.store.load_trials`.

Rows are grouped by strategy label and, optionally, by one more column ``by``
(a grid column such as ``damping``, any other column, or a strategy parameter or
loop setting looked up in ``parameters`` / ``settings``):

* **convergence rate** per strategy (and per value of ``by``): ``k / n`` with the
  95 % Wilson score interval (:func:`experiments.reports.sweep.wilson_interval`)
  as error bars;
* **iterations to converge**: the empirical CDF over *all* trials of a group,
  :math:`F(x) = \\#\\{\\text{converged with} \\le x \\text{ iterations}\\} / n`, so
  each curve ends at the group's convergence rate (x axis linear up to 10
  iterations and logarithmic above, up to ``max_iterations``);
* **final errors**: final ``eps_p`` (mm) against final ``eps_R`` (rad), log-log,
  converged trials as dots and the others as crosses, thresholds dashed (trials
  that raised an error have no final error and are left out);
* **outcomes**: share of trials per outcome (converged or the failure reason) per
  group, as stacked bars.

With several sweeps in one folder the strategy labels are prefixed by the sweep
name (``sweep:label``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.lines import Line2D

from ckik_qp.exceptions import InvalidInput, UnknownName
from ckik_qp.validation import BoolArray, FloatArray
from experiments.plots.style import LIMIT_COLOR, Container, new_figure, save, strategy_colors
from experiments.reports.sweep import wilson_interval
from experiments.sweeps.store import FAILURES, SweepInfo, grid_column

#: Outcomes of a trial, in drawing order.
OUTCOMES: tuple[str, ...] = ("converged", *FAILURES)
#: Colours of the outcomes.
OUTCOME_COLORS: dict[str, str] = {
    "converged": "#3C8D2F",
    "max_iterations": "#B8B8B8",
    "stalled": "#6E6E6E",
    "qp_failed": "#8E44AD",
    "non_finite": "#C0392B",
    "error": "#000000",
}
_DARK_OUTCOMES = frozenset({"converged", "stalled", "qp_failed", "non_finite", "error"})
#: The figure kinds :func:`write_sweep_figures` can write.
SWEEP_KINDS: tuple[str, ...] = ("overview", "convergence", "iterations", "errors", "outcomes")
#: Smallest error drawn on the log axes (an exact zero is drawn here), mm or rad.
ERROR_FLOOR = 1e-12


@dataclass(frozen=True)
class SweepFrame:
    """Sweep rows ready for plotting.

    Attributes:
        rows: The rows, with the columns ``label`` (strategy label, prefixed by the
            sweep name when there are several) and ``value`` (the ``by`` value, or
            ``None``).
        by: The grouping column, or ``None``.
        strategies: Labels in run order.
        values: Distinct ``by`` values in ascending order (``(None,)`` without ``by``).
        position_tolerances: Distinct position thresholds of the rows, mm.
        orientation_tolerances: Distinct orientation thresholds of the rows, rad.
    """

    rows: pd.DataFrame
    by: str | None
    strategies: tuple[str, ...]
    values: tuple[Any, ...]
    position_tolerances: tuple[float, ...]
    orientation_tolerances: tuple[float, ...]

    def groups(self) -> list[tuple[str, Any, pd.DataFrame]]:
        """``(label, value, rows)`` of every non-empty group, values outer, strategies inner."""
        out = []
        for value in self.values:
            at = self.rows[_equal(self.rows["value"], value)]
            for label in self.strategies:
                g = at[at["label"] == label]
                if len(g):
                    out.append((label, value, g))
        return out

    def group_name(self, label: str, value: Any) -> str:
        """``label`` or ``label, by = value``."""
        return label if self.by is None else f"{label}, {self.by} = {format_value(value)}"


def _equal(col: pd.Series, value: Any) -> pd.Series:
    if value is None:
        return col.isna()
    return col.map(lambda v: v == value if not _missing(v) else False).astype(bool)


def _missing(v: Any) -> bool:
    return v is None or (isinstance(v, float) and math.isnan(v))


def format_value(v: Any) -> str:
    """Compact text of a grid value (``1e-06``, ``osqp``, ``-`` for a value that does not apply)."""
    if _missing(v):
        return "-"
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)


def _sort_key(v: Any) -> tuple[int, Any]:
    if _missing(v):
        return (3, "")
    if isinstance(v, bool):
        return (1, str(v))
    if isinstance(v, (int, float, np.number)):
        return (0, float(v))
    return (2, str(v))


def sweep_frame(df: pd.DataFrame, by: str | None = None, sweeps: Sequence[SweepInfo] = ()) -> SweepFrame:
    """Prepare the rows of :func:`~experiments.sweeps.store.load_trials` for plotting.

    Args:
        df: The rows.
        by: Grouping column (a column, a strategy parameter or a loop setting);
            ``None`` groups by strategy only.
        sweeps: The stored sweep descriptions (for the strategies' run order).

    Raises:
        InvalidInput: No rows. UnknownName: ``by`` is neither a column nor a
            parameter or setting.
    """
    if df.empty:
        raise InvalidInput("DIR", "(no rows)", "a sweep folder with at least one stored row")
    rows = df.copy()
    several = rows["sweep"].nunique() > 1
    rows["label"] = [
        f"{s}:{label}" if several else label for s, label in zip(rows["sweep"], rows["strategy"], strict=True)
    ]
    if by is None:
        rows["value"] = None
    elif by in rows.columns:
        rows["value"] = rows[by]
    else:
        for source in ("parameters", "settings"):
            if any(isinstance(d, dict) and by in d for d in rows[source]):
                rows["value"] = [d.get(by) if isinstance(d, dict) else None for d in rows[source]]
                break
        else:
            names = {k for src in ("parameters", "settings") for d in rows[src] if isinstance(d, dict) for k in d}
            raise UnknownName("--by", by, sorted(set(df.columns) | names), "columns, parameters, settings")
    if any(isinstance(v, (list, dict)) for v in rows["value"]):
        raise InvalidInput("--by", by, "a column of single values (this one holds lists or mappings)")
    order: list[str] = []
    for info in sweeps:
        for label in info.strategies:
            name = f"{info.name}:{label}" if several else label
            if name not in order:
                order.append(name)
    for label in rows["label"]:
        if label not in order:
            order.append(label)
    present = set(rows["label"])
    values: list[Any] = []
    for v in rows["value"]:
        v = v.item() if isinstance(v, np.generic) else v
        if not any(_same(v, w) for w in values):
            values.append(v)
    values.sort(key=_sort_key)
    tol_p = sorted({float(s["position_tolerance"]) for s in rows["settings"] if isinstance(s, dict)})
    tol_r = sorted({float(s["orientation_tolerance"]) for s in rows["settings"] if isinstance(s, dict)})
    return SweepFrame(
        rows=rows,
        by=by,
        strategies=tuple(s for s in order if s in present),
        values=tuple(None if _missing(v) else v for v in values),
        position_tolerances=tuple(tol_p),
        orientation_tolerances=tuple(tol_r),
    )


def _same(a: Any, b: Any) -> bool:
    return (_missing(a) and _missing(b)) or (not _missing(a) and not _missing(b) and a == b)


def default_by(sweeps: Sequence[SweepInfo]) -> str | None:
    """The first grid column of the stored sweeps (``None`` without a grid)."""
    for info in sweeps:
        for key in info.grid_keys:
            return grid_column(key)
    return None


# --------------------------------------------------------------------------- convergence rate
@dataclass(frozen=True)
class GroupRate:
    """Convergence of one group: ``converged`` of ``trials``, rate and 95 % Wilson interval."""

    strategy: str
    value: Any
    trials: int
    converged: int
    rate: float
    low: float
    high: float


@dataclass(frozen=True)
class ConvergencePlot:
    """The convergence-rate figure and its bars."""

    figure: Container
    axes: Axes
    rates: tuple[GroupRate, ...]


def convergence_rates(sf: SweepFrame) -> list[GroupRate]:
    """Rate and 95 % Wilson interval of every group."""
    out = []
    for label, value, g in sf.groups():
        n, k = len(g), int(g["converged"].astype(bool).sum())
        low, high = wilson_interval(k, n)
        out.append(GroupRate(label, value, n, k, k / n, low, high))
    return out


def plot_convergence(
    sf: SweepFrame, *, figure: Container | None = None, colors: dict[str, str] | None = None
) -> ConvergencePlot:
    """Grouped bars of the convergence rate (%) with 95 % Wilson intervals."""
    colors = colors or strategy_colors(list(sf.strategies))
    fig = figure if figure is not None else new_figure(max(6.0, 1.2 + 0.9 * len(sf.values) * len(sf.strategies)), 4.2)
    ax = fig.subplots()
    rates = convergence_rates(sf)
    width = 0.8 / len(sf.strategies)
    upright = len(rates) > 6  # side by side, the count labels of narrow bars would overlap
    for r in rates:
        x = sf.values.index(r.value) + (sf.strategies.index(r.strategy) - (len(sf.strategies) - 1) / 2) * width
        err = [[100 * (r.rate - r.low)], [100 * (r.high - r.rate)]]
        ax.bar(x, 100 * r.rate, width * 0.92, color=colors[r.strategy], yerr=err, capsize=3, ecolor="#333333")
        ax.text(
            x,
            100 * r.high + 1.5,
            f"{r.converged}/{r.trials}",
            ha="center",
            va="bottom",
            fontsize="x-small",
            rotation=90 if upright else 0,
        )
    ax.set_xticks(range(len(sf.values)), [format_value(v) for v in sf.values] if sf.by else [""])
    if sf.by:
        ax.set_xlabel(sf.by)
    ax.set_ylabel("converged [%] (95 % Wilson interval)")
    ax.set_ylim(0, 122 if upright else 108)
    ax.set_yticks(range(0, 101, 20))
    ax.grid(axis="y", alpha=0.3)
    ax.legend(
        handles=_strategy_handles(sf, colors, "s"),
        fontsize="small",
        loc="lower left",
        bbox_to_anchor=(0, 1.0),
        ncols=min(len(sf.strategies), 4),  # wider than the axes, the legend would squeeze them
        frameon=False,
    )
    legend_rows = -(-len(sf.strategies) // 4)
    ax.set_title("convergence rate", fontsize="medium", loc="left", pad=8 + 14 * legend_rows)
    return ConvergencePlot(fig, ax, tuple(rates))


def _strategy_handles(sf: SweepFrame, colors: dict[str, str], marker: str) -> list[Line2D]:
    return [Line2D([], [], color=colors[s], marker=marker, ls="", ms=8, label=s) for s in sf.strategies]


# --------------------------------------------------------------------------- iterations CDF
@dataclass(frozen=True)
class IterationCDF:
    """Empirical CDF of iterations to converge of one group.

    Attributes:
        strategy: Label.
        value: ``by`` value.
        trials: ``n``, every trial of the group.
        iterations: Sorted iterations of the converged trials.
        fraction: ``(i + 1) / n`` at ``iterations[i]``.
    """

    strategy: str
    value: Any
    trials: int
    iterations: FloatArray
    fraction: FloatArray


@dataclass(frozen=True)
class CDFPlot:
    """The iterations figure: one panel per ``by`` value."""

    figure: Container
    axes: tuple[Axes, ...]
    cdfs: tuple[IterationCDF, ...]


def iteration_cdfs(sf: SweepFrame) -> list[IterationCDF]:
    """The CDF of every group (see the module docstring)."""
    out = []
    for label, value, g in sf.groups():
        its = np.sort(g.loc[g["converged"].astype(bool), "iterations"].to_numpy(dtype=float))
        out.append(IterationCDF(label, value, len(g), its, np.arange(1, its.size + 1) / len(g)))
    return out


def plot_iteration_cdf(
    sf: SweepFrame, *, figure: Container | None = None, colors: dict[str, str] | None = None
) -> CDFPlot:
    """Fraction of trials converged within ``x`` iterations, per strategy (one panel per ``by`` value)."""
    colors = colors or strategy_colors(list(sf.strategies))
    n = len(sf.values)
    cols = min(n, 4)
    rows = -(-n // cols)
    fig = figure if figure is not None else new_figure(max(6.0, 3.4 * cols), 3.2 * rows + 0.6)
    grid = fig.subplots(rows, cols, sharex=True, sharey=True, squeeze=False)
    flat = [a for row in grid for a in row]
    for ax in flat[n:]:
        ax.set_visible(False)
    cdfs = iteration_cdfs(sf)
    for c in cdfs:
        ax = flat[sf.values.index(c.value)]
        x = np.concatenate([[0.0], c.iterations])
        y = np.concatenate([[0.0], c.fraction])
        if c.iterations.size:
            x = np.append(x, _max_iterations(sf))
            y = np.append(y, y[-1])
        # earlier strategies drawn wider, so that identical curves stay visible
        lw = 1.4 + 1.6 * (len(sf.strategies) - 1 - sf.strategies.index(c.strategy)) / max(len(sf.strategies) - 1, 1)
        ax.step(x, 100 * y, where="post", color=colors[c.strategy], lw=lw, gid=f"cdf:{c.strategy}:{c.value}")
    for i, ax in enumerate(flat[:n]):
        ax.grid(alpha=0.3)
        ax.set_ylim(0, 102)
        ax.set_xscale("symlog", linthresh=10.0, linscale=0.5)
        ax.set_xlim(0, _max_iterations(sf))
        if sf.by:
            ax.set_title(f"{sf.by} = {format_value(sf.values[i])}", fontsize="small")
        if i % cols == 0:
            ax.set_ylabel("converged within x [% of trials]")
    fig.supxlabel("x: iterations to converge (linear below 10, logarithmic above)", fontsize="small")
    handles = [Line2D([], [], color=colors[s], lw=2, label=s) for s in sf.strategies]
    flat[0].legend(handles=handles, loc="upper left", fontsize="x-small")
    fig.suptitle("iterations to converge (CDF over all trials)", fontsize="medium", x=0.02, ha="left")
    return CDFPlot(fig, tuple(flat[:n]), tuple(cdfs))


def _max_iterations(sf: SweepFrame) -> float:
    its = [int(s["max_iterations"]) for s in sf.rows["settings"] if isinstance(s, dict)]
    return float(max(its)) if its else float(sf.rows["iterations"].max())


# --------------------------------------------------------------------------- final errors
@dataclass(frozen=True)
class ErrorPoints:
    """Final errors of one strategy's trials (all ``by`` values pooled; ``error`` rows left out)."""

    strategy: str
    position_error: FloatArray
    orientation_error: FloatArray
    converged: BoolArray


@dataclass(frozen=True)
class ScatterPlot:
    """The final-error scatter and its points."""

    figure: Container
    axes: Axes
    points: tuple[ErrorPoints, ...]


def error_points(sf: SweepFrame) -> list[ErrorPoints]:
    """Final errors per strategy, rows without a final error dropped."""
    out = []
    for label in sf.strategies:
        g = sf.rows[sf.rows["label"] == label]
        ep = g["position_error"].to_numpy(dtype=float)
        er = g["orientation_error"].to_numpy(dtype=float)
        ok = np.isfinite(ep) & np.isfinite(er)
        out.append(ErrorPoints(label, ep[ok], er[ok], g["converged"].to_numpy(dtype=bool)[ok]))
    return out


def plot_final_errors(
    sf: SweepFrame, *, figure: Container | None = None, colors: dict[str, str] | None = None
) -> ScatterPlot:
    """Final ``eps_p`` (mm) against final ``eps_R`` (rad), log-log, thresholds dashed."""
    colors = colors or strategy_colors(list(sf.strategies))
    fig = figure if figure is not None else new_figure(6.4, 5.0)
    ax = fig.subplots()
    points = error_points(sf)
    for i, p in enumerate(points):
        c = colors[p.strategy]
        grow = 1.0 + 1.5 * (len(points) - 1 - i) / max(len(points) - 1, 1)  # earlier strategies larger
        ep, er = np.maximum(p.position_error, ERROR_FLOOR), np.maximum(p.orientation_error, ERROR_FLOOR)
        ok, bad = p.converged, ~p.converged
        ax.scatter(ep[ok], er[ok], s=12 * grow, color=c, alpha=0.75, lw=0, gid=f"ok:{p.strategy}")
        ax.scatter(ep[bad], er[bad], s=20 * grow, color=c, marker="x", lw=1.2, gid=f"fail:{p.strategy}")
    for t in sf.position_tolerances:
        ax.axvline(t, color=LIMIT_COLOR, ls="--", lw=1.0)
    for t in sf.orientation_tolerances:
        ax.axhline(t, color=LIMIT_COLOR, ls="--", lw=1.0)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(r"final $\varepsilon_p$ [mm]")
    ax.set_ylabel(r"final $\varepsilon_R$ [rad]")
    ax.grid(alpha=0.3, which="major")
    handles = _strategy_handles(sf, colors, "o")
    handles += [
        Line2D([], [], color="#555555", marker="o", ls="", label="converged"),
        Line2D([], [], color="#555555", marker="x", ls="", label="not converged"),
        Line2D([], [], color=LIMIT_COLOR, ls="--", label="threshold"),
    ]
    ax.legend(handles=handles, fontsize="small", loc="best")
    ax.set_title("final errors", fontsize="medium", loc="left")
    return ScatterPlot(fig, ax, tuple(points))


# --------------------------------------------------------------------------- outcomes
@dataclass(frozen=True)
class OutcomeCounts:
    """How the trials of one group ended: outcome -> count (every outcome of :data:`OUTCOMES`)."""

    strategy: str
    value: Any
    trials: int
    counts: dict[str, int]


@dataclass(frozen=True)
class OutcomePlot:
    """The outcome bars and their counts."""

    figure: Container
    axes: Axes
    counts: tuple[OutcomeCounts, ...]


def outcome_counts(sf: SweepFrame) -> list[OutcomeCounts]:
    """Converged and failure-reason counts of every group."""
    out = []
    for label, value, g in sf.groups():
        conv = g["converged"].astype(bool)
        counts = {"converged": int(conv.sum())}
        for f in FAILURES:
            counts[f] = int(((g["failure"] == f) & ~conv).sum())
        out.append(OutcomeCounts(label, value, len(g), counts))
    return out


def plot_outcomes(sf: SweepFrame, *, figure: Container | None = None) -> OutcomePlot:
    """Stacked horizontal bars: share of each outcome (%) per group."""
    counts = outcome_counts(sf)
    fig = figure if figure is not None else new_figure(7.5, 1.4 + 0.32 * len(counts))
    ax = fig.subplots()
    used = [o for o in OUTCOMES if any(c.counts[o] for c in counts)]
    y = np.arange(len(counts))[::-1]
    left = np.zeros(len(counts))
    for o in used:
        share = np.array([100 * c.counts[o] / c.trials for c in counts])
        ax.barh(y, share, left=left, color=OUTCOME_COLORS[o], label=o, height=0.75, gid=f"outcome:{o}")
        for yi, li, si, c in zip(y, left, share, counts, strict=True):
            if si >= 8:
                ink = "w" if o in _DARK_OUTCOMES else "k"
                ax.text(li + si / 2, yi, str(c.counts[o]), ha="center", va="center", fontsize="x-small", color=ink)
        left += share
    ax.set_yticks(y, [sf.group_name(c.strategy, c.value) for c in counts], fontsize="small")
    ax.set_xlim(0, 100)
    ax.set_xlabel("share of trials [%]")
    ax.legend(fontsize="small", loc="lower left", bbox_to_anchor=(0, 1.0), ncols=len(used), frameon=False)
    ax.set_title("outcome (converged or failure reason)", fontsize="medium", loc="left", pad=22)
    return OutcomePlot(fig, ax, tuple(counts))


# --------------------------------------------------------------------------- all of it
@dataclass(frozen=True)
class SweepOverview:
    """The four sweep panels in one figure."""

    figure: Container
    convergence: ConvergencePlot
    iterations: CDFPlot
    errors: ScatterPlot
    outcomes: OutcomePlot


def plot_sweep_overview(sf: SweepFrame, *, title: str = "") -> SweepOverview:
    """Convergence (top left), iterations CDF (top right), final errors, outcomes (bottom)."""
    colors = strategy_colors(list(sf.strategies))
    n_groups = len(sf.values) * len(sf.strategies)
    fig = new_figure(13.0, 10.0 + 0.25 * max(0, n_groups - 6))
    subs: Any = fig.subfigures(2, 2, width_ratios=[1, 1.15])
    conv = plot_convergence(sf, figure=subs[0, 0], colors=colors)
    cdf = plot_iteration_cdf(sf, figure=subs[0, 1], colors=colors)
    errs = plot_final_errors(sf, figure=subs[1, 0], colors=colors)
    outs = plot_outcomes(sf, figure=subs[1, 1])
    if title:
        fig.suptitle(title, fontsize="large")
    return SweepOverview(fig, conv, cdf, errs, outs)


def write_sweep_figures(
    sf: SweepFrame,
    out: str | Path,
    *,
    fmt: str = "png",
    kinds: Sequence[str] = SWEEP_KINDS,
    title: str = "",
) -> list[Path]:
    """Write ``sweep.<fmt>`` (overview) and ``sweep-<kind>.<fmt>`` into ``out``; return the paths."""
    for i, k in enumerate(kinds):
        if k not in SWEEP_KINDS:
            raise UnknownName(f"kinds[{i}]", k, list(SWEEP_KINDS))
    folder = Path(out)
    colors = strategy_colors(list(sf.strategies))
    paths = []
    for kind in kinds:
        figure: Container
        if kind == "overview":
            figure = plot_sweep_overview(sf, title=title).figure
        elif kind == "convergence":
            figure = plot_convergence(sf, colors=colors).figure
        elif kind == "iterations":
            figure = plot_iteration_cdf(sf, colors=colors).figure
        elif kind == "errors":
            figure = plot_final_errors(sf, colors=colors).figure
        else:
            figure = plot_outcomes(sf).figure
        name = f"sweep.{fmt}" if kind == "overview" else f"sweep-{kind}.{fmt}"
        paths.append(save(figure, folder / name, fmt))
    return paths
