"""The time controls of a view: one plotly frame per kept trace entry, a slider and play/pause buttons.

Frame ``j`` is named ``str(j)`` and holds only what moves: the data of every
animated trace (backbones, halos, gripper axes, a moving target, the markers on
the error curves), the scene titles and the cursor shapes. The slider has one
step per frame, labelled with the frame's time in s; *play* runs the frames from
the current one, *pause* stops. Scenes are WebGL and cannot be interpolated, so
every frame redraws (``redraw: true``) without a transition.
"""

from __future__ import annotations

from typing import Any

import numpy as np

#: Time each frame is shown while playing, ms.
PLAY_FRAME_MS = 80

_IMMEDIATE = {"mode": "immediate", "frame": {"duration": 0, "redraw": True}, "transition": {"duration": 0}}


def with_update(trace: dict[str, Any], update: dict[str, Any]) -> dict[str, Any]:
    """``trace`` with a frame's ``update`` applied, nested ``line`` and ``marker`` entries merged, as plotly does."""
    out = {**trace, **update}
    for key in ("line", "marker"):
        if key in trace and key in update:
            out[key] = {**trace[key], **update[key]}
    return out


def frame_name(j: int) -> str:
    """Name of frame ``j``."""
    return str(j)


def frames(
    updates: list[list[dict[str, Any]]],
    traces: list[int],
    titles: list[list[dict[str, Any]]],
    cursors: list[list[dict[str, Any]]],
) -> list[dict[str, Any]]:
    """The frames: per frame, the updates of ``traces`` (in that order), the title annotations and the cursors."""
    return [
        {
            "name": frame_name(j),
            "data": data,
            "traces": traces,
            "layout": {"annotations": titles[j], "shapes": cursors[j]},
        }
        for j, data in enumerate(updates)
    ]


def slider(times: np.ndarray[Any, Any], y: float) -> dict[str, Any]:
    """A slider with one step per frame at paper height ``y``, labelled by time (s)."""
    steps = [
        {"method": "animate", "label": f"{t:.3f}", "args": [[frame_name(j)], _IMMEDIATE]} for j, t in enumerate(times)
    ]
    return {
        "active": 0,
        "steps": steps,
        "x": 0.12,
        "len": 0.88,
        "y": y,
        "yanchor": "top",
        "pad": {"t": 30, "b": 10},
        "currentvalue": {"prefix": "t = ", "suffix": " s", "visible": True, "xanchor": "left"},
        "transition": {"duration": 0},
    }


def buttons(y: float) -> dict[str, Any]:
    """Play and pause buttons at paper height ``y``, left of the slider."""
    play = {
        "label": "▶ play",
        "method": "animate",
        "args": [
            None,
            {
                "mode": "immediate",
                "fromcurrent": True,
                "frame": {"duration": PLAY_FRAME_MS, "redraw": True},
                "transition": {"duration": 0},
            },
        ],
    }
    pause = {
        "label": "❚❚ pause",
        "method": "animate",
        "args": [
            [None],
            {"mode": "immediate", "frame": {"duration": 0, "redraw": False}, "transition": {"duration": 0}},
        ],
    }
    return {
        "type": "buttons",
        "direction": "left",
        "showactive": False,
        "x": 0.0,
        "xanchor": "left",
        "y": y,
        "yanchor": "top",
        "pad": {"t": 60, "r": 10},
        "buttons": [play, pause],
    }
