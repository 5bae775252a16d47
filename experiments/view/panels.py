"""The panels under the scenes: errors over time and the limit strip, with a cursor at the current frame.

* **Position error** ``eps_p`` (mm) and **orientation error** ``eps_R`` (rad) of
  every strategy against time ``k dt`` (s), on log axes, each curve in the
  strategy's colour and dash (:func:`experiments.identity.strategy_style`); the
  convergence thresholds of a case are dashed grey. A marker in the strategy's
  shape sits on each curve at the current frame. Each curve keeps the smallest
  and largest value of every one of :data:`~experiments.view.sampling.CURVE_BUCKETS`
  runs of entries (:func:`~experiments.view.sampling.envelope_indices`).
* **Limit strip**: one row per strategy and bounded variable, one column per
  bucket of entries, coloured by the strongest limit state in it
  (:mod:`experiments.view.limits`): grey at a limit, yellow held by the
  strategy, dark clamped by the loop's guard; blank after a run has ended.
* A dotted vertical **cursor** in all three panels marks the current frame's time.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from experiments.identity import THRESHOLD_COLOR, strategy_style
from experiments.view.arrays import typed, typed_2d
from experiments.view.grid import Grid
from experiments.view.limits import STATE_COLORS, STATE_NAMES, LimitStates
from experiments.view.sampling import CURVE_BUCKETS, bucket_edges, envelope_indices
from experiments.view.scenes import STATE_SCALE, Animated
from experiments.view.source import ViewSource

CURSOR_COLOR = "#444444"
#: The three panels: (x axis, y axis) names.
AXES: tuple[tuple[str, str], ...] = (("x", "y"), ("x2", "y2"), ("x3", "y3"))


@dataclass
class PanelSet:
    """Everything the panels add to a view.

    Attributes:
        layout: Axis entries of the layout.
        static: Curves, thresholds and the strip.
        animated: The markers at the current frame.
        cursors: Per frame, the cursor shapes of the three panels.
        annotations: Fixed annotations (the strip's key).
        strip_rows: Row labels of the strip, top to bottom.
    """

    layout: dict[str, Any]
    static: list[dict[str, Any]]
    animated: list[Animated]
    cursors: list[list[dict[str, Any]]]
    annotations: list[dict[str, Any]]
    strip_rows: list[str]


def strip_labels(source: ViewSource, limits: list[LimitStates]) -> list[str]:
    """Row labels of the limit strip: ``"<strategy> <variable>"``, strategies in order."""
    return [f"{run.label} {name}" for run, lim in zip(source.runs, limits, strict=True) for name in lim.names]


def build_panels(source: ViewSource, limits: list[LimitStates], indices: NDArray[np.int64], g: Grid) -> PanelSet:
    """The panels of ``source`` with a cursor at every frame ``indices`` (trace entries)."""
    dt = source.dt
    longest = max(run.entries for run in source.runs)
    t_end = (longest - 1) * dt
    x_range = [0.0, max(t_end, dt)]
    static: list[dict[str, Any]] = []
    animated: list[Animated] = []
    panels = (("position_error", "mm"), ("orientation_error", "rad"))
    for p, (attr, unit) in enumerate(panels):
        xa, ya = AXES[p]
        for run in source.runs:
            style = strategy_style(run.label)
            values = np.asarray(getattr(run.trace, attr), dtype=float)
            keep = envelope_indices(values)
            t = keep.astype(float) * dt
            static.append(
                {
                    "type": "scatter",
                    "mode": "lines",
                    "xaxis": xa,
                    "yaxis": ya,
                    "x": typed(t),
                    "y": typed(values[keep]),
                    "name": run.label,
                    "legendgroup": run.label,
                    "showlegend": p == 0,
                    "line": {"color": style.color, "dash": style.dash, "width": 1.8},
                    "hovertemplate": f"{run.label}<br>t = %{{x:.4f}} s<br>%{{y:.4g}} {unit}<extra></extra>",
                }
            )
            marker = Animated(
                {
                    "type": "scatter",
                    "mode": "markers",
                    "xaxis": xa,
                    "yaxis": ya,
                    "name": run.label,
                    "legendgroup": run.label,
                    "showlegend": False,
                    "marker": {"color": style.color, "symbol": style.marker, "size": 10, "line": {"width": 1}},
                    "hovertemplate": f"{run.label}<br>t = %{{x:.4f}} s<br>%{{y:.4g}} {unit}<extra></extra>",
                }
            )
            for i in indices:
                e = min(int(i), run.entries - 1)
                marker.updates.append({"x": typed([e * dt]), "y": typed([values[e]])})
            animated.append(marker)
        if source.thresholds is not None:
            static.append(
                {
                    "type": "scatter",
                    "mode": "lines",
                    "xaxis": xa,
                    "yaxis": ya,
                    "x": x_range,
                    "y": [source.thresholds[p]] * 2,
                    "name": "threshold",
                    "legendgroup": "threshold",
                    "showlegend": p == 0,
                    "line": {"color": THRESHOLD_COLOR, "dash": "dash", "width": 1.2},
                    "hoverinfo": "skip",
                }
            )
    rows = strip_labels(source, limits)
    edges = bucket_edges(longest, CURVE_BUCKETS)
    z = np.full((len(rows), edges.shape[0] - 1), np.nan)
    r = 0
    for run, lim in zip(source.runs, limits, strict=True):
        starts = edges[:-1][edges[:-1] < run.entries]  # buckets the run reaches; the last may be cut short
        nv = len(lim.variables)
        if nv:
            z[r : r + nv, : starts.shape[0]] = np.maximum.reduceat(lim.states, starts, axis=0).T
        r += nv
    centres = (edges[:-1] + edges[1:] - 1) / 2.0 * dt
    static.append(
        {
            "type": "heatmap",
            "xaxis": "x3",
            "yaxis": "y3",
            "x": typed(centres),
            "y": rows,
            "z": typed_2d(z),
            "colorscale": STATE_SCALE,
            "zmin": -0.5,
            "zmax": len(STATE_COLORS) - 0.5,
            "showscale": False,
            "name": "limit states",
            "hovertemplate": "%{y}<br>t = %{x:.4f} s<br>state %{z} (0 free, 1 at a limit, 2 held, 3 clamped)"
            "<extra></extra>",
        }
    )
    cursors = [
        [
            {
                "type": "line",
                "xref": xa,
                "yref": f"{ya} domain",
                "x0": float(i) * dt,
                "x1": float(i) * dt,
                "y0": 0,
                "y1": 1,
                "line": {"color": CURSOR_COLOR, "width": 1.5, "dash": "dot"},
            }
            for xa, ya in AXES
        ]
        for i in indices
    ]
    layout = _axes(g, x_range, source, rows)
    key = "   ".join(
        f'<span style="color:{color}">■</span> {name}'
        for color, name in zip(STATE_COLORS[1:], STATE_NAMES[1:], strict=True)
    )
    annotations = [
        {
            "text": f"limit strip (and halos in the scenes): {key}",
            "xref": "paper",
            "yref": "paper",
            "x": 0.0,
            "y": g.strip[1],
            "xanchor": "left",
            "yanchor": "bottom",
            "showarrow": False,
            "font": {"size": 12},
        }
    ]
    return PanelSet(layout, static, animated, cursors, annotations, rows)


def _axes(g: Grid, x_range: list[float], source: ViewSource, rows: list[str]) -> dict[str, Any]:
    step = "control period" if source.kind == "track" else "iteration"
    time_axis = {"range": x_range, "autorange": False, "showgrid": True, "zeroline": False}
    return {
        "xaxis": {**time_axis, "anchor": "y", "domain": [0.0, 1.0]},
        "yaxis": {
            "type": "log",
            "domain": list(g.position),
            "anchor": "x",
            "title": {"text": "position error ε<sub>p</sub> [mm]"},
            "exponentformat": "power",
        },
        "xaxis2": {**time_axis, "anchor": "y2", "domain": [0.0, 1.0], "matches": "x"},
        "yaxis2": {
            "type": "log",
            "domain": list(g.orientation),
            "anchor": "x2",
            "title": {"text": "orientation error ε<sub>R</sub> [rad]"},
            "exponentformat": "power",
        },
        "xaxis3": {
            **time_axis,
            "anchor": "y3",
            "domain": [0.0, 1.0],
            "matches": "x",
            "title": {"text": f"time [s] ({source.dt * 1e3:g} ms per {step})"},
        },
        "yaxis3": {
            "domain": list(g.strip),
            "anchor": "x3",
            "autorange": "reversed",
            "type": "category",
            "tickfont": {"size": 10},
            "categoryorder": "array",
            "categoryarray": rows,
        },
    }
