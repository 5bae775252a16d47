"""Convergence tables of a sweep (``ckik table``), computed with pandas.

Per group of rows (default: every grid key, then the strategy, so the strategies
of one grid point are adjacent rows):

* ``trials``; ``converged`` and the convergence ``rate`` with its 95 % Wilson
  score interval ``[rate_low, rate_high]`` (:func:`wilson_interval`);
* ``iterations_median`` and ``iterations_p90`` of the **converged** trials (linear
  interpolation between order statistics, as ``pandas.Series.quantile``);
* ``position_error_median`` (mm) and ``orientation_error_median`` (rad): medians of
  the final errors of every trial that ran (not the ``error`` rows);
* ``diverged``: trials whose position error rose more than ``divergence_mm`` above
  its running minimum (the ``divergence`` column; default 1 mm);
* ``clamped``: trials in which the loop's guard had to clip at least once;
* one count per failure reason (``max_iterations``, ``stalled``, ``qp_failed``,
  ``non_finite``, ``error``);
* ``time_per_iteration_us_median``: median wall time per iteration, microseconds.

Markdown output adds a compact table with the strategies side by side as columns
(convergence rate and interval per grid point).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ckik_qp.exceptions import InvalidInput, UnknownName
from experiments.reports.tables import markdown_table
from experiments.sweeps.store import COLUMNS, FAILURES, Store, SweepInfo, grid_column

#: Two-sided 95 % standard normal quantile.
Z95 = 1.959963984540054
#: Default threshold of ``diverged``, mm.
DEFAULT_DIVERGENCE_MM = 1.0
FORMATS = ("md", "csv", "json")


def wilson_interval(successes: int, trials: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (Wilson 1927).

    .. math::

        \\frac{\\hat p + \\frac{z^2}{2n} \\pm z \\sqrt{\\frac{\\hat p (1 - \\hat p)}{n} + \\frac{z^2}{4 n^2}}}
             {1 + \\frac{z^2}{n}}, \\qquad \\hat p = k / n

    Unlike the normal (Wald) interval it stays within [0, 1] and is not empty at
    ``k = 0`` or ``k = n``.

    Args:
        successes: ``k``, 0 <= k <= n.
        trials: ``n`` >= 1 (``n = 0`` gives ``(nan, nan)``).
        z: Normal quantile (1.96 for 95 %).
    """
    n, k = int(trials), int(successes)
    if n == 0:
        return math.nan, math.nan
    if not 0 <= k <= n:
        raise InvalidInput("successes", k, f"an integer in [0, {n}]")
    p = k / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z / denom * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    low = 0.0 if k == 0 else max(0.0, centre - half)  # exact at the ends (centre == half there)
    high = 1.0 if k == n else min(1.0, centre + half)
    return low, high


def default_by(df: pd.DataFrame, sweeps: Sequence[SweepInfo]) -> list[str]:
    """``sweep`` (if several), every grid column, then ``strategy``."""
    keys = ["sweep"] if df["sweep"].nunique() > 1 else []
    for info in sweeps:
        for k in info.grid_keys:
            col = grid_column(k)
            if col not in keys:
                keys.append(col)
    return [*keys, "strategy"]


def _with_columns(df: pd.DataFrame, by: Sequence[str]) -> pd.DataFrame:
    """Add a column for every ``--by`` name that is a strategy parameter or setting but no column."""
    df = df.copy()
    for name in by:
        if name in df.columns:
            continue
        for source in ("parameters", "settings"):
            if any(name in d for d in df[source]):
                df[name] = [d.get(name) for d in df[source]]
                break
        else:
            params = sorted({k for d in df["parameters"] for k in d} | {k for d in df["settings"] for k in d})
            raise UnknownName("--by", name, sorted(set(df.columns) | set(params)), "columns, parameters, settings")
    for name in by:
        try:
            pd.unique(df[name])  # lists and mappings are unhashable
        except TypeError:
            raise InvalidInput("--by", name, "a column of single values (this one holds lists or mappings)") from None
    return df


def summarize(
    df: pd.DataFrame,
    by: Sequence[str] | None = None,
    divergence_mm: float = DEFAULT_DIVERGENCE_MM,
    sweeps: Sequence[SweepInfo] = (),
) -> pd.DataFrame:
    """One row per group with the statistics of the module docstring.

    Args:
        df: Rows as from :func:`experiments.sweeps.store.load_trials`.
        by: Grouping columns (a column, a strategy parameter or a setting);
            default :func:`default_by`.
        divergence_mm: Threshold of ``diverged``, mm (> 0).
        sweeps: Stored sweep descriptions (for the default grouping and the
            strategies' order).
    """
    if not (isinstance(divergence_mm, (int, float)) and math.isfinite(divergence_mm) and divergence_mm > 0):
        raise InvalidInput("--divergence", divergence_mm, "a distance in mm > 0")
    keys = list(by) if by else default_by(df, sweeps)
    if len(set(keys)) != len(keys):
        raise InvalidInput("--by", ",".join(keys), "column names without repeats")
    df = _with_columns(df, keys)
    order: dict[str, int] = {}
    for info in sweeps:
        for label in info.strategies:
            order.setdefault(label, len(order))
    out = []
    for values, g in df.groupby(keys, sort=False, dropna=False):
        vals = values if isinstance(values, tuple) else (values,)
        row: dict[str, Any] = {k: plain_value(v) for k, v in zip(keys, vals, strict=True)}
        n = len(g)
        k = int(g["converged"].sum())
        low, high = wilson_interval(k, n)
        conv = g.loc[g["converged"], "iterations"].astype(float)
        ran = g[g["failure"] != "error"]
        row.update(
            trials=n,
            converged=k,
            rate=k / n,
            rate_low=low,
            rate_high=high,
            iterations_median=float(conv.median()) if len(conv) else math.nan,
            iterations_p90=float(conv.quantile(0.9)) if len(conv) else math.nan,
            position_error_median=float(ran["position_error"].median()) if len(ran) else math.nan,
            orientation_error_median=float(ran["orientation_error"].median()) if len(ran) else math.nan,
            diverged=int((g["divergence"] > divergence_mm).sum()),
            clamped=int((g["limit_violations"] > 0).sum()),
        )
        for f in FAILURES:
            row[f] = int((g["failure"] == f).sum())
        tpi = ran.loc[ran["iterations"] > 0, "time_per_iteration_us"]
        row["time_per_iteration_us_median"] = float(tpi.median()) if len(tpi) else math.nan
        out.append(row)
    summary = pd.DataFrame(out)
    if summary.empty:
        return summary

    def sort_key(col: pd.Series) -> pd.Series:
        if col.name == "strategy":
            return col.map(lambda v: (order.get(v, len(order)), str(v)))
        return col.map(_value_key)

    return summary.sort_values(keys, key=sort_key, kind="stable").reset_index(drop=True)


def plain_value(v: Any) -> Any:
    """A grouping value as a plain Python value: numpy scalars unwrapped, NaN as ``None``."""
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, float) and math.isnan(v):
        return None
    return v


def _value_key(v: Any) -> tuple[int, Any]:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return (3, "")
    if isinstance(v, bool):
        return (1, str(v))
    if isinstance(v, (int, float, np.number)):
        return (0, float(v))
    return (2, str(v))


def group_cell(v: Any) -> Any:
    """A grouping value as written in Markdown: floats in ``%g`` form (``1e-06``, ``0.01``)."""
    if isinstance(v, float) and not math.isnan(v):
        return f"{v:g}"
    return v


def rate_cell(rate: float, low: float, high: float) -> str:
    """A rate and its interval as written in Markdown: ``"97.8 % [96.7, 98.5]"`` (percent, one decimal)."""
    return f"{100 * rate:.1f} % [{100 * low:.1f}, {100 * high:.1f}]"


def _num(v: Any, digits: int = 3) -> Any:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return None
    if isinstance(v, float) and v.is_integer() and abs(v) < 1e15:
        return int(v)
    return v


def render(summary: pd.DataFrame, fmt: str = "md", divergence_mm: float = DEFAULT_DIVERGENCE_MM) -> str:
    """The summary as Markdown (with a strategies-side-by-side table), CSV or JSON."""
    if fmt not in FORMATS:
        raise UnknownName("--format", fmt, list(FORMATS))
    if fmt == "csv":
        return str(summary.to_csv(index=False))
    if fmt == "json":
        return str(summary.to_json(orient="records", indent=2))
    if summary.empty:
        return "(no rows)"
    first_stat = list(summary.columns).index("trials")
    keys = list(summary.columns[:first_stat])
    header = [
        *keys,
        "trials",
        "converged [95 % CI]",
        "iters median",
        "iters p90",
        "eps_p median [mm]",
        "eps_R median [rad]",
        f"diverged > {divergence_mm:g} mm",
        "clamped",
        *FAILURES,
        "us/iter median",
    ]
    rows = []
    for r in summary.to_dict("records"):
        rows.append(
            [
                *[group_cell(r[k]) for k in keys],
                r["trials"],
                rate_cell(r["rate"], r["rate_low"], r["rate_high"]),
                _num(r["iterations_median"]),
                _num(r["iterations_p90"]),
                _num(r["position_error_median"]),
                _num(r["orientation_error_median"]),
                r["diverged"],
                r["clamped"],
                *[r[f] for f in FAILURES],
                _num(r["time_per_iteration_us_median"]),
            ]
        )
    align = ["l"] * len(keys) + ["r"] * (len(header) - len(keys))
    text = markdown_table(header, rows, align)
    if "strategy" in keys:
        text += "\n\n" + side_by_side(summary, keys)
    return text


def side_by_side(summary: pd.DataFrame, keys: Sequence[str]) -> str:
    """Markdown: one row per value of the non-strategy keys, one column per strategy (rate and 95 % CI)."""
    others = [k for k in keys if k != "strategy"]
    labels = list(dict.fromkeys(summary["strategy"]))
    groups: dict[tuple[Any, ...], dict[str, str]] = {}
    for r in summary.to_dict("records"):
        groups.setdefault(tuple(r[k] for k in others), {})[r["strategy"]] = rate_cell(
            r["rate"], r["rate_low"], r["rate_high"]
        )
    header = [*others, *labels] if others else ["", *labels]
    rows = [
        [*([group_cell(v) for v in g] if others else ["convergence"]), *[cells.get(s) for s in labels]]
        for g, cells in groups.items()
    ]
    align = ["l"] * max(len(others), 1) + ["r"] * len(labels)
    return "Convergence rate [95 % Wilson interval], strategies side by side:\n\n" + markdown_table(header, rows, align)


#: The stored columns :func:`summarize` reads (grid columns come from ``grid``); ``parameters`` and
#: ``settings`` are read too when ``--by`` names a strategy parameter or a setting.
SUMMARY_COLUMNS = (
    "sweep",
    "strategy",
    "grid",
    "converged",
    "iterations",
    "position_error",
    "orientation_error",
    "divergence",
    "limit_violations",
    "failure",
    "time_per_iteration_us",
)


def sweep_table(
    directory: str | Path,
    by: Sequence[str] | None = None,
    fmt: str = "md",
    divergence_mm: float = DEFAULT_DIVERGENCE_MM,
    sweep: str | None = None,
) -> str:
    """The table of ``ckik table DIR``."""
    with Store(directory, create=False) as store:
        sweeps = store.sweeps()
        if sweep is not None and sweep not in [s.name for s in sweeps]:
            raise UnknownName("--sweep", sweep, [s.name for s in sweeps], f"sweeps in {store.path}")
        names = set(by or ())
        columns: tuple[str, ...] = (*SUMMARY_COLUMNS, *sorted(names & set(COLUMNS)))
        if names - set(COLUMNS) - {grid_column(k) for s in sweeps for k in s.grid_keys}:
            columns = (*columns, "parameters", "settings")  # --by names a parameter or a setting
        df = store.frame(sweep, columns)
    if sweep is not None:
        sweeps = [s for s in sweeps if s.name == sweep]
    if df.empty:
        raise InvalidInput("DIR", str(directory), "a sweep folder with at least one stored row")
    return render(summarize(df, by, divergence_mm, sweeps), fmt, divergence_mm)
