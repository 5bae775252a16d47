"""The 3-D scenes of a view: one per strategy, side by side, all with the same axes.

Each scene shows, for its strategy:

* the start configuration (grey) and its tip, fixed;
* the target: its position (black diamond) and its axes (dashed red, green and
  blue for the gripper's x, y and z), with the target configuration dashed in
  black when the case gave one; for a tracking path, the whole path (dotted) and
  the target pose of the current period, which moves with the frames;
* the strategy's backbone at the current frame (its colour from
  :func:`experiments.identity.strategy_style`) with its gripper axes (solid);
* a halo on every part shaped by a variable that is not free
  (:mod:`experiments.view.limits`): ``L0`` lights the base stem, ``theta_t`` the
  arc of segment ``t``, grey at a limit, yellow held by the strategy, dark
  clamped by the loop's guard;
* as its title, the run's outcome and, at the current frame, its errors and the
  variables at a limit.

Why one scene per strategy, not one shared scene: strategies that converge end
on the same configuration and would hide each other, and a limit halo belongs to
one backbone. Every scene has the same cubic axis ranges (mm), so positions
compare across scenes as in the paper's pose panels.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ckik_qp.validation import FloatArray
from experiments.identity import START_COLOR, TARGET_COLOR, strategy_style
from experiments.view.animation import with_update
from experiments.view.arrays import typed, xyz
from experiments.view.geometry import TRIAD_FRACTION, backbone_parts, cube, highlighted, polyline, tip_frame, triad
from experiments.view.limits import STATE_COLORS, LimitStates
from experiments.view.source import ViewRun, ViewSource

#: Colours of the x, y and z axes of a frame.
AXIS_COLORS: tuple[str, str, str] = ("#D62728", "#2CA02C", "#1F77B4")


def discrete_scale(colors: tuple[str, ...]) -> list[list[Any]]:
    """A plotly colour scale giving ``colors[k]`` to the value ``k`` (with ``cmin = -0.5``, ``cmax = len - 0.5``)."""
    n = len(colors)
    scale: list[list[Any]] = []
    for k, c in enumerate(colors):
        scale += [[k / n, c], [(k + 1) / n, c]]
    return scale


STATE_SCALE = discrete_scale(STATE_COLORS)
AXIS_SCALE = discrete_scale(AXIS_COLORS)


@dataclass
class Animated:
    """A trace that the frames update.

    Attributes:
        trace: Its definition (style; the data of frame 0 are merged in by the page).
        updates: Its data at every frame.
    """

    trace: dict[str, Any]
    updates: list[dict[str, Any]] = field(default_factory=list)


@dataclass
class SceneSet:
    """Everything the scenes add to a view.

    Attributes:
        layout: ``scene``, ``scene2``, ... layout entries.
        static: Traces that never change.
        animated: Traces updated by every frame.
        titles: Per frame, the title text of every scene.
        ranges: ``(3, 2)`` common axis ranges, mm.
    """

    layout: dict[str, Any]
    static: list[dict[str, Any]]
    animated: list[Animated]
    titles: list[list[str]]
    ranges: FloatArray


def _line(points: FloatArray, scene: str, **style: Any) -> dict[str, Any]:
    return {"type": "scatter3d", "mode": "lines", "scene": scene, **xyz(points), **style}


def _colored_line(points: FloatArray, values: FloatArray) -> dict[str, Any]:
    """Frame data of a line coloured point by point (``values`` indexes a discrete scale)."""
    data = xyz(points)
    data["line"] = {"color": typed(values if values.size else np.full(1, np.nan))}
    return data


def build_scenes(
    source: ViewSource,
    runs_limits: list[LimitStates],
    indices: NDArray[np.int64],
    domains: Sequence[tuple[tuple[float, float], tuple[float, float]]],
) -> SceneSet:
    """The scenes of ``source`` at the frames ``indices`` (trace entries).

    Args:
        source: What is viewed.
        runs_limits: Limit states of every run, in ``source.runs`` order.
        indices: Trace index of every frame.
        domains: ``(x, y)`` paper domain of every scene (:class:`~experiments.view.grid.Grid`).
    """
    robot = source.robot
    start_parts = backbone_parts(robot, source.start)
    start_line = polyline(start_parts)
    start_tip, _ = tip_frame(robot, source.start)
    lines: list[list[FloatArray]] = []  # per run, per frame: the backbone
    halos: list[list[tuple[FloatArray, FloatArray]]] = []
    tips: list[list[tuple[FloatArray, FloatArray]]] = []
    for run, limits in zip(source.runs, runs_limits, strict=True):
        run_lines, run_halos, run_tips = [], [], []
        for i in indices:
            e = min(int(i), run.entries - 1)
            q = run.trace.q[e]
            parts = backbone_parts(robot, q)
            run_lines.append(polyline(parts))
            run_halos.append(highlighted(robot, parts, limits.variables, limits.states[e]))
            run_tips.append(tip_frame(robot, q))
        lines.append(run_lines)
        halos.append(run_halos)
        tips.append(run_tips)
    target_line = None
    if source.target_configuration is not None:
        target_line = polyline(backbone_parts(robot, source.target_configuration))
    everything = [start_line, source.target_positions, *(p for run_lines in lines for p in run_lines)]
    if target_line is not None:
        everything.append(target_line)
    ranges = cube(everything)
    axis = TRIAD_FRACTION * float(ranges[0, 1] - ranges[0, 0])

    layout: dict[str, Any] = {}
    static: list[dict[str, Any]] = []
    animated: list[Animated] = []
    moving_target = source.target_positions.shape[0] > 1
    for k, run in enumerate(source.runs):
        scene = "scene" if k == 0 else f"scene{k + 1}"
        first = k == 0
        layout[scene] = _scene_layout(ranges, domains[k])
        static.append(
            _line(
                start_line,
                scene,
                name="start",
                legendgroup="start",
                showlegend=first,
                line={"color": START_COLOR, "width": 4},
                hovertemplate="start<br>%{x:.1f}, %{y:.1f}, %{z:.1f} mm<extra></extra>",
            )
        )
        static.append(
            {
                "type": "scatter3d",
                "mode": "markers",
                "scene": scene,
                **xyz(start_tip[None, :]),
                "name": "start",
                "legendgroup": "start",
                "showlegend": False,
                "marker": {"color": START_COLOR, "size": 4, "symbol": "circle"},
                "hovertemplate": "start tip<br>%{x:.1f}, %{y:.1f}, %{z:.1f} mm<extra></extra>",
            }
        )
        if target_line is not None:
            static.append(
                _line(
                    target_line,
                    scene,
                    name="target configuration",
                    legendgroup="target",
                    showlegend=False,
                    line={"color": TARGET_COLOR, "width": 3, "dash": "dash"},
                    hoverinfo="skip",
                )
            )
        if moving_target:
            static.append(
                _line(
                    source.target_positions,
                    scene,
                    name="target path",
                    legendgroup="target",
                    showlegend=first,
                    line={"color": TARGET_COLOR, "width": 2, "dash": "dot"},
                    hoverinfo="skip",
                )
            )
        target_marker: dict[str, Any] = {
            "type": "scatter3d",
            "mode": "markers",
            "scene": scene,
            "name": "target",
            "legendgroup": "target",
            "showlegend": first,
            "marker": {"color": TARGET_COLOR, "size": 6, "symbol": "diamond"},
            "hovertemplate": "target<br>%{x:.1f}, %{y:.1f}, %{z:.1f} mm<extra></extra>",
        }
        target_axes: dict[str, Any] = {
            "type": "scatter3d",
            "mode": "lines",
            "scene": scene,
            "name": "target axes",
            "legendgroup": "target",
            "showlegend": False,
            "line": {"width": 5, "dash": "dash", "colorscale": AXIS_SCALE, "cmin": -0.5, "cmax": 2.5},
            "hoverinfo": "skip",
        }
        if moving_target:
            marker = Animated(target_marker)
            axes = Animated(target_axes)
            for i in indices:
                p, R = source.target_at(int(i))
                marker.updates.append(xyz(p[None, :]))
                axes.updates.append(_colored_line(*triad(p, R, axis)))
            animated += [marker, axes]
        else:
            p, R = source.target_at(0)
            static.append(with_update(target_marker, xyz(p[None, :])))
            static.append(with_update(target_axes, _colored_line(*triad(p, R, axis))))
        style = strategy_style(run.label)
        halo = Animated(
            {
                "type": "scatter3d",
                "mode": "lines",
                "scene": scene,
                "name": f"{run.label}: variables at a limit",
                "legendgroup": run.label,
                "showlegend": False,
                "opacity": 0.55,
                "line": {"width": 18, "colorscale": STATE_SCALE, "cmin": -0.5, "cmax": len(STATE_COLORS) - 0.5},
                "hoverinfo": "skip",
            },
            [_colored_line(*h) for h in halos[k]],
        )
        body = Animated(
            {
                "type": "scatter3d",
                "mode": "lines",
                "scene": scene,
                "name": run.label,
                "legendgroup": run.label,
                "showlegend": False,
                "line": {"color": style.color, "width": 7},
                "hovertemplate": f"{run.label}<br>%{{x:.1f}}, %{{y:.1f}}, %{{z:.1f}} mm<extra></extra>",
            },
            [xyz(p) for p in lines[k]],
        )
        tip_axes = Animated(
            {
                "type": "scatter3d",
                "mode": "lines",
                "scene": scene,
                "name": f"{run.label}: gripper axes",
                "legendgroup": run.label,
                "showlegend": False,
                "line": {"width": 4, "colorscale": AXIS_SCALE, "cmin": -0.5, "cmax": 2.5},
                "hoverinfo": "skip",
            },
            [_colored_line(*triad(p, R, axis)) for p, R in tips[k]],
        )
        animated += [halo, body, tip_axes]
    titles = [
        [_title(source, run, limits, int(i)) for run, limits in zip(source.runs, runs_limits, strict=True)]
        for i in indices
    ]
    return SceneSet(layout, static, animated, titles, ranges)


def _scene_layout(ranges: FloatArray, domain: tuple[tuple[float, float], tuple[float, float]]) -> dict[str, Any]:
    axes = {}
    for name, (lo, hi) in zip("xyz", ranges, strict=True):
        axes[f"{name}axis"] = {
            "range": [round(float(lo), 3), round(float(hi), 3)],
            "title": {"text": f"{name} [mm]"},
            "autorange": False,
        }
    return {
        **axes,
        "domain": {"x": list(domain[0]), "y": list(domain[1])},
        "aspectmode": "cube",
        "camera": {"eye": {"x": 1.25, "y": -1.25, "z": 0.7}, "center": {"x": 0, "y": 0, "z": -0.05}},
    }


def _title(source: ViewSource, run: ViewRun, limits: LimitStates, index: int) -> str:
    e = min(index, run.entries - 1)
    ep = float(run.trace.position_error[e])
    er = float(run.trace.orientation_error[e])
    style = strategy_style(run.label)
    now = f"ε<sub>p</sub> {ep:.3g} mm, ε<sub>R</sub> {er:.3g} rad"
    if index > run.entries - 1:
        now += f" (ended at {(run.entries - 1) * source.dt:.3f} s)"
    at_limit = limits.describe(e) or "no variable at a limit"
    return f'<b><span style="color:{style.color}">{run.label}</span></b>: {run.outcome}<br>{now}<br>{at_limit}'
