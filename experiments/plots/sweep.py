"""Figures of a sweep (``ckik plot-sweep``), from the rows of :func:`experiments.sweeps.store.load_trials`.

Rows are grouped by strategy label and, optionally, by one more column ``by``
(a grid column such as ``damping``, any other column, or a strategy parameter or
loop setting looked up in ``parameters`` / ``settings``):

* **convergence rate** per strategy (and per value of ``by``): ``k / n`` as a
  marker with the 95 % Wilson score interval
  (:func:`experiments.reports.sweep.wilson_interval`) as error bars, on a rate
  axis fitted to the intervals (it starts at 0 only when some interval does), so
  that the 96-99 % differences that matter are visible;
* **iterations to converge**: the empirical CDF over *all* trials of a group,
  :math:`F(x) = \\#\\{\\text{converged with} \\le x \\text{ iterations}\\} / n`, so
  each curve ends at the group's convergence rate (x axis linear up to 10
  iterations and logarithmic above, up to ``max_iterations``);
* **final errors**: final ``eps_p`` (mm) against final ``eps_R`` (rad), log-log,
  one panel per value of ``by``, thresholds dashed (a converged trial is one in
  the lower left quadrant; not converged ones are drawn larger). Errors under the
  floor of :func:`~experiments.plots.style.log_range` (an exact 0, a round-off
  error of 1e-15) are drawn on it, its tick reads ``0`` (or ``<10^k``) and each
  panel says how many trials sit there. Trials that raised an error have no final
  error and are left out;
* **outcomes**: share of trials per outcome (converged or the failure reason) per
  group, as stacked bars, the groups of each ``by`` value together under a heading.

Every strategy label has the colour and marker of
:func:`experiments.identity.strategy_style` (a variant such as ``hqp-scaled``:
its family's colour, a hollow marker and a dash), and the strategies are in the
order of :func:`experiments.identity.ordered`, never in the store's row order,
so the same rows always give the same picture. With several sweeps in one folder
the strategy labels are prefixed by the sweep name (``sweep:label``) and drawn as
variants of their strategy.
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
from experiments.identity import THRESHOLD_COLOR, StrategyStyle, ordered, strategy_style
from experiments.plots.style import Container, LogRange, apply_log_range, drawable, log_range, new_figure, save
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


@dataclass(frozen=True)
class SweepFrame:
    """Sweep rows ready for plotting.

    Attributes:
        rows: The rows, with the columns ``label`` (strategy label, prefixed by the
            sweep name when there are several) and ``value`` (the ``by`` value, or
            ``None``).
        by: The grouping column, or ``None``.
        strategies: Labels in the order of :func:`experiments.identity.ordered`
            (independent of the rows' order and of the order the sweeps ran them).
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

    def look(self, label: str) -> StrategyStyle:
        """How ``label`` is drawn: its strategy's look; ``sweep:label`` as a variant of it."""
        sweep, sep, strategy = label.partition(":")
        if sep and sweep in set(self.rows["sweep"]) and self.rows["sweep"].nunique() > 1:
            return strategy_style(f"{strategy}-{sweep}")
        return strategy_style(label)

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
    order = _label_order(list(rows["label"]), several)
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


def _label_order(labels: list[str], several: bool) -> list[str]:
    """Labels in :func:`~experiments.identity.ordered` order; ``sweep:label`` by strategy, then sweep."""
    if not several:
        return ordered(labels)
    pairs = {label: label.partition(":") for label in labels}
    rank = {s: i for i, s in enumerate(ordered([p[2] for p in pairs.values()]))}
    return sorted(set(labels), key=lambda label: (rank[pairs[label][2]], pairs[label][0]))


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


def rate_floor(rates: Sequence[GroupRate]) -> float:
    """Lower end of the rate axis, %: 5 % steps under the lowest interval (0 when an interval reaches 2 %)."""
    low = min((100 * r.low for r in rates), default=0.0)
    return max(0.0, 5.0 * math.floor((low - 2.0) / 5.0))


def _marker_kwargs(st: StrategyStyle, size: float) -> dict[str, Any]:
    return {
        "marker": st.mpl_marker,
        "color": st.color,
        "mec": st.color,
        "mfc": "none" if st.dash != "solid" else st.color,
        "ms": size,
    }


def _handles(sf: SweepFrame, *, line: bool = False, marker: bool = True) -> list[Line2D]:
    out = []
    for label in sf.strategies:
        st = sf.look(label)
        kw: dict[str, Any] = _marker_kwargs(st, 7.0) if marker else {"color": st.color}
        out.append(Line2D([], [], ls=st.mpl_dash if line else "", lw=2.0, label=drawable(label), **kw))
    return out


def plot_convergence(sf: SweepFrame, *, figure: Container | None = None) -> ConvergencePlot:
    """Convergence rate (%) with 95 % Wilson intervals per group, on an axis fitted to the intervals.

    Each group is a marker (the strategy's) at ``k / n`` with its interval as an
    error bar and ``k/n`` written above the plot; the groups of one ``by`` value
    stand together, separated from the next by a line.
    """
    fig = figure if figure is not None else new_figure(max(6.0, 1.2 + 0.7 * len(sf.values) * len(sf.strategies)), 4.6)
    ax = fig.subplots()
    rates = convergence_rates(sf)
    width = 0.8 / len(sf.strategies)
    lo = rate_floor(rates)
    span = 100.0 - lo
    for r in rates:
        x = sf.values.index(r.value) + (sf.strategies.index(r.strategy) - (len(sf.strategies) - 1) / 2) * width
        err = [[100 * (r.rate - r.low)], [100 * (r.high - r.rate)]]
        st = sf.look(r.strategy)
        bars = ax.errorbar(
            [x], [100 * r.rate], yerr=err, ls="", capsize=3, elinewidth=1.4, capthick=1.4, **_marker_kwargs(st, 7.0)
        )
        bars[0].set_gid(f"rate:{r.strategy}:{format_value(r.value)}")
        ax.text(
            x,
            100 + 0.03 * span,
            f"{r.converged}/{r.trials}",
            ha="center",
            va="bottom",
            fontsize="x-small",
            rotation=90,
        )
    for i in range(1, len(sf.values)):
        ax.axvline(i - 0.5, color="#BBBBBB", lw=1.0)
    ax.axhline(100.0, color="#BBBBBB", lw=0.8, ls=":")
    ax.set_xticks(range(len(sf.values)), [format_value(v) for v in sf.values] if sf.by else [""])
    ax.set_xlim(-0.5, len(sf.values) - 0.5)
    if sf.by:
        ax.set_xlabel(sf.by)
    ax.set_ylim(lo, 100 + 0.2 * span)
    ticks = [t for t in ax.get_yticks() if lo <= t <= 100]
    ax.set_yticks(ticks)
    ax.set_ylabel("converged [%], 95 % Wilson interval" + (f" (axis from {lo:g} %)" if lo > 0 else ""))
    ax.grid(axis="y", alpha=0.3)
    ax.legend(
        handles=_handles(sf),
        fontsize="small",
        loc="lower left",
        bbox_to_anchor=(0, 1.0),
        ncols=min(len(sf.strategies), 4),  # wider than the axes, the legend would squeeze them
        frameon=False,
    )
    legend_rows = -(-len(sf.strategies) // 4)
    ax.set_title("convergence rate", fontsize="medium", loc="left", pad=8 + 14 * legend_rows)
    return ConvergencePlot(fig, ax, tuple(rates))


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


def _panels(fig: Container, n: int, rows: int, cols: int) -> list[Axes]:
    """``n`` panels on a ``rows`` x ``cols`` grid sharing both axes, row by row (the unused ones hidden)."""
    grid = fig.subplots(rows, cols, sharex=True, sharey=True, squeeze=False)
    flat = [a for row in grid for a in row]
    for ax in flat[n:]:
        ax.set_visible(False)
    return flat


def plot_iteration_cdf(sf: SweepFrame, *, figure: Container | None = None) -> CDFPlot:
    """Fraction of trials converged within ``x`` iterations, per strategy (one panel per ``by`` value)."""
    n = len(sf.values)
    cols = min(n, 4)
    rows = -(-n // cols)
    fig = figure if figure is not None else new_figure(max(6.0, 3.4 * cols), 3.2 * rows + 0.6)
    flat = _panels(fig, n, rows, cols)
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
        st = sf.look(c.strategy)
        ax.step(x, 100 * y, where="post", color=st.color, ls=st.mpl_dash, lw=lw, gid=f"cdf:{c.strategy}:{c.value}")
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
    flat[0].legend(handles=_handles(sf, line=True, marker=False), loc="upper left", fontsize="x-small")
    fig.suptitle("iterations to converge (CDF over all trials)", fontsize="medium", x=0.02, ha="left")
    return CDFPlot(fig, tuple(flat[:n]), tuple(cdfs))


def _max_iterations(sf: SweepFrame) -> float:
    its = [int(s["max_iterations"]) for s in sf.rows["settings"] if isinstance(s, dict)]
    return float(max(its)) if its else float(sf.rows["iterations"].max())


# --------------------------------------------------------------------------- final errors
@dataclass(frozen=True)
class ErrorPoints:
    """Final errors of one group's trials (``error`` rows left out).

    Attributes:
        strategy: Label.
        value: ``by`` value.
        position_error: Final ``eps_p`` of every trial with a final error, mm.
        orientation_error: Final ``eps_R``, rad.
        converged: Whether each trial converged.
    """

    strategy: str
    value: Any
    position_error: FloatArray
    orientation_error: FloatArray
    converged: BoolArray


@dataclass(frozen=True)
class ScatterPlot:
    """The final-error scatter: one panel per ``by`` value, its points and axis ranges.

    Attributes:
        figure: The figure drawn into.
        axes: One axes per value of ``by`` (in :attr:`SweepFrame.values` order).
        points: One entry per group.
        position_range: The ``eps_p`` axis and its floor.
        orientation_range: The ``eps_R`` axis and its floor.
    """

    figure: Container
    axes: tuple[Axes, ...]
    points: tuple[ErrorPoints, ...]
    position_range: LogRange
    orientation_range: LogRange


def error_points(sf: SweepFrame) -> list[ErrorPoints]:
    """Final errors per group, rows without a final error dropped."""
    out = []
    for label, value, g in sf.groups():
        ep = g["position_error"].to_numpy(dtype=float)
        er = g["orientation_error"].to_numpy(dtype=float)
        ok = np.isfinite(ep) & np.isfinite(er)
        out.append(ErrorPoints(label, value, ep[ok], er[ok], g["converged"].to_numpy(dtype=bool)[ok]))
    return out


def plot_final_errors(sf: SweepFrame, *, figure: Container | None = None) -> ScatterPlot:
    """Final ``eps_p`` (mm) against final ``eps_R`` (rad), log-log, one panel per ``by`` value."""
    n = len(sf.values)
    cols = min(n, 2)
    rows = -(-n // cols)
    fig = figure if figure is not None else new_figure(max(6.4, 4.2 * cols), 4.2 * rows + 1.4)
    flat = _panels(fig, n, rows, cols)
    points = error_points(sf)
    rp = log_range([p.position_error for p in points], sf.position_tolerances or (0.01,))
    rr = log_range([p.orientation_error for p in points], sf.orientation_tolerances or (0.01,))
    for p in points:
        ax = flat[sf.values.index(p.value)]
        st = sf.look(p.strategy)
        i = sf.strategies.index(p.strategy)
        grow = 1.0 + 1.0 * (len(sf.strategies) - 1 - i) / max(len(sf.strategies) - 1, 1)  # earlier ones larger
        ep, er = rp.clip(p.position_error), rr.clip(p.orientation_error)
        face = "none" if st.dash != "solid" else st.color
        for mask, size, alpha, kind in ((p.converged, 10, 0.9, "ok"), (~p.converged, 30, 0.9, "fail")):
            ax.scatter(
                ep[mask],
                er[mask],
                s=size * grow,
                marker=st.mpl_marker,
                facecolors=face,
                edgecolors=st.color,
                linewidths=0.8,
                alpha=alpha,
                gid=f"{kind}:{p.strategy}:{format_value(p.value)}",
            )
    for i, ax in enumerate(flat[:n]):
        for t in sf.position_tolerances:
            ax.axvline(t, color=THRESHOLD_COLOR, ls="--", lw=1.0)
        for t in sf.orientation_tolerances:
            ax.axhline(t, color=THRESHOLD_COLOR, ls="--", lw=1.0)
        apply_log_range(ax, rp, "x")
        apply_log_range(ax, rr, "y")
        ax.grid(alpha=0.3, which="major")
        here = [p for p in points if _same(p.value, sf.values[i])]
        zp = sum(int(np.sum(p.position_error < rp.low)) for p in here)
        zr = sum(int(np.sum(p.orientation_error < rr.low)) for p in here)
        total = sum(p.position_error.size for p in here)
        head = f"{sf.by} = {format_value(sf.values[i])}: " if sf.by else ""
        floor = (
            f"\non the floor: {zp} with {_floor_text(rp, 'p')}, {zr} with {_floor_text(rr, 'R')}"
            if rp.below or rr.below
            else ", no error under the axes' floor"
        )
        ax.set_title(f"{head}{total} trials{floor}", fontsize="x-small")
        if i % cols == 0:
            ax.set_ylabel(r"final $\varepsilon_R$ [rad]")
        if i // cols == rows - 1 or i + cols >= n:
            ax.set_xlabel(r"final $\varepsilon_p$ [mm]")
    handles = _handles(sf)
    handles += [
        Line2D([], [], color="#555555", marker="o", ls="", ms=3.5, label="converged (lower left quadrant)"),
        Line2D([], [], color="#555555", marker="o", ls="", ms=6.5, label="not converged"),
        Line2D([], [], color=THRESHOLD_COLOR, ls="--", label="threshold"),
    ]
    fig.legend(handles=handles, fontsize="x-small", loc="outside lower center", ncols=4)
    fig.suptitle(
        "final errors (values under the floor, exact zeros included, are drawn on it)",
        fontsize="medium",
        x=0.02,
        ha="left",
    )
    return ScatterPlot(fig, tuple(flat[:n]), tuple(points), rp, rr)


def _floor_text(r: LogRange, index: str) -> str:
    """``eps_p = 0`` or ``eps_p < 1e-08`` (mathtext): what the floor of an axis holds."""
    name = rf"$\varepsilon_{index}$"
    return f"{name} = 0" if r.floor_label == "0" else f"{name} < {r.low:.0e}"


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
    """Stacked horizontal bars: share of each outcome (%) per group, groups of a ``by`` value together."""
    counts = outcome_counts(sf)
    headed = sf.by is not None and len(sf.values) > 1
    fig = figure if figure is not None else new_figure(7.5, 1.4 + 0.32 * (len(counts) + 1.2 * len(sf.values)))
    ax = fig.subplots()
    used = [o for o in OUTCOMES if any(c.counts[o] for c in counts)]
    ys: list[float] = []
    heads: list[tuple[float, str]] = []
    y = 0.0
    for value in sf.values:
        if headed:
            heads.append((y, f"{sf.by} = {format_value(value)}"))
            y -= 1.0
        for c in counts:
            if _same(c.value, value):
                ys.append(y)
                y -= 1.0
        y -= 0.4
    yy = np.array(ys)
    left = np.zeros(len(counts))
    for o in used:
        share = np.array([100 * c.counts[o] / c.trials for c in counts])
        ax.barh(yy, share, left=left, color=OUTCOME_COLORS[o], label=o, height=0.75, gid=f"outcome:{o}")
        for yi, li, si, c in zip(yy, left, share, counts, strict=True):
            if si >= 8:
                ink = "w" if o in _DARK_OUTCOMES else "k"
                ax.text(li + si / 2, yi, str(c.counts[o]), ha="center", va="center", fontsize="x-small", color=ink)
        left += share
    for yh, text in heads:
        ax.text(0.5, yh, text, ha="left", va="center", fontsize="small", fontweight="bold")
    labels = [drawable(c.strategy if headed else sf.group_name(c.strategy, c.value)) for c in counts]
    ax.set_yticks(yy, labels, fontsize="small")
    for tick, c in zip(ax.get_yticklabels(), counts, strict=True):
        tick.set_color(sf.look(c.strategy).color)
    ax.set_ylim(min(ys) - 0.6, 0.6)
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


def sweep_title(sweeps: Sequence[SweepInfo], rows: int) -> str:
    """A title that says what was swept: the sweeps, their grids' values, sampler, trials, seed and rows.

    For example ``sweep 'strategies_uniform': 7 strategies x theta_boundary in {limit, reflect} x 1000
    uniform pairs (seed 20261215) = 14000 rows``.
    """
    parts = []
    for info in sweeps:
        c = info.config
        factors = [f"{len(info.strategies)} strategies"]
        for axis in c.get("grid", []):
            values = ", ".join(format_value(v) for v in axis.get("values", []))
            factors.append(f"{grid_column(str(axis.get('key', '')))} in {{{values}}}")
        sampler = c.get("sampler") or {}
        kind = sampler.get("kind", "") if isinstance(sampler, dict) else ""
        factors.append(f"{c.get('trials', '?')} {kind} pairs".replace("  ", " ") + f" (seed {c.get('seed', '?')})")
        parts.append(f"sweep {info.name!r}: " + " x ".join(factors))
    return drawable("; ".join(parts) + f" = {rows} rows")


def plot_sweep_overview(sf: SweepFrame, *, title: str = "") -> SweepOverview:
    """Convergence (top left), iterations CDF (top right), final errors, outcomes (bottom)."""
    n_groups = len(sf.values) * len(sf.strategies)
    fig = new_figure(14.0, 11.0 + 0.25 * max(0, n_groups - 6))
    subs: Any = fig.subfigures(2, 2, width_ratios=[1, 1.1], height_ratios=[1, 1.1])
    conv = plot_convergence(sf, figure=subs[0, 0])
    cdf = plot_iteration_cdf(sf, figure=subs[0, 1])
    errs = plot_final_errors(sf, figure=subs[1, 0])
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
    paths = []
    for kind in kinds:
        figure: Container
        if kind == "overview":
            figure = plot_sweep_overview(sf, title=title).figure
        elif kind == "convergence":
            figure = plot_convergence(sf).figure
        elif kind == "iterations":
            figure = plot_iteration_cdf(sf).figure
        elif kind == "errors":
            figure = plot_final_errors(sf).figure
        else:
            figure = plot_outcomes(sf).figure
        if kind != "overview" and title:
            root = figure.get_figure(root=True)
            if root is not None:
                root.suptitle(title, fontsize="medium")
        name = f"sweep.{fmt}" if kind == "overview" else f"sweep-{kind}.{fmt}"
        paths.append(save(figure, folder / name, fmt))
    return paths
