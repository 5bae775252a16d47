"""A whole view: the figure of :mod:`.scenes`, :mod:`.panels` and :mod:`.animation`, and its HTML page.

:func:`build_view` assembles the plotly figure (as plotly's JSON: plain dicts,
arrays as base64 typed arrays, :mod:`.arrays`); :func:`write_view` writes it as
one self-contained HTML file: plotly.js is inlined, nothing is loaded from the
network, and the page works offline from a ``file://`` address.
"""

from __future__ import annotations

import html
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ckik_qp.exceptions import InvalidInput
from experiments.view.animation import buttons, frames, slider, with_update
from experiments.view.grid import grid
from experiments.view.limits import LimitStates, limit_states
from experiments.view.panels import build_panels
from experiments.view.sampling import DEFAULT_FRAMES, frame_indices
from experiments.view.scenes import build_scenes
from experiments.view.source import ViewSource

#: ``id`` of the figure's ``div`` in the page.
DIV_ID = "ckik-view"
#: plotly's configuration of the page (no plotly logo, no link to an online editor).
CONFIG: dict[str, Any] = {"displaylogo": False, "responsive": True, "scrollZoom": False}


@dataclass(frozen=True)
class View:
    """A built view.

    Attributes:
        source: What it shows.
        figure: The plotly figure (``data``, ``layout``, ``frames``) as plotly's JSON.
        indices: Trace index of every frame.
        times: Time of every frame, s.
        limits: Limit states of every run.
        animated: Indices (in ``figure["data"]``) of the traces the frames update.
    """

    source: ViewSource
    figure: dict[str, Any]
    indices: NDArray[np.int64]
    times: NDArray[np.float64]
    limits: tuple[LimitStates, ...]
    animated: tuple[int, ...]

    @property
    def title(self) -> str:
        """The page's title."""
        s = self.source
        what = "case" if s.kind == "case" else "path"
        return f"ckik view: {Path(s.file).name}, {what} {s.name}"


def build_view(source: ViewSource, frames_max: int = DEFAULT_FRAMES) -> View:
    """The figure of ``source`` with at most ``frames_max`` animation frames."""
    indices = frame_indices([run.entries for run in source.runs], frames_max)
    times = indices.astype(float) * source.dt
    limits = [limit_states(source.robot, run.trace) for run in source.runs]
    g = grid(len(source.runs), sum(len(lim.variables) for lim in limits))
    scenes = build_scenes(source, limits, indices, g.scenes)
    panels = build_panels(source, limits, indices, g)

    data: list[dict[str, Any]] = list(scenes.static) + list(panels.static)
    animated = scenes.animated + panels.animated
    first = len(data)
    data += [with_update(a.trace, a.updates[0]) for a in animated]
    traces = list(range(first, len(data)))
    titles = [[_scene_title(text, dom) for text, dom in zip(row, g.scenes, strict=True)] for row in scenes.titles]
    kind = "iterations" if source.kind == "case" else "control periods"
    longest = max(run.entries for run in source.runs)
    n = len(source.runs)
    header = (
        f"<b>{html.escape(Path(source.file).name)}</b>, {'case' if source.kind == 'case' else 'path'} "
        f"<b>{html.escape(source.name)}</b>: {n} {'strategy' if n == 1 else 'strategies'}, {len(indices)} frames of "
        f"{longest - 1} {kind} (dt = {source.dt * 1e3:g} ms)"
    )
    layout: dict[str, Any] = {
        "title": {"text": header, "x": 0.01, "xanchor": "left", "y": 1 - 20 / g.height, "yanchor": "top"},
        "height": g.height,
        "margin": {"l": 110, "r": 30, "t": 40, "b": 40},
        "paper_bgcolor": "#FFFFFF",
        "plot_bgcolor": "#FFFFFF",
        "legend": {"orientation": "h", "x": 0.0, "y": 1 - 60 / g.height, "yanchor": "top", "xanchor": "left"},
        "hovermode": "closest",
        **scenes.layout,
        **panels.layout,
        "annotations": titles[0] + panels.annotations,
        "shapes": panels.cursors[0],
        "sliders": [slider(times, g.controls_y)],
        "updatemenus": [buttons(g.controls_y)],
    }
    updates = [[a.updates[j] for a in animated] for j in range(len(indices))]
    figure = {"data": data, "layout": layout, "frames": frames(updates, traces, titles, panels.cursors)}
    return View(source, figure, indices, times, tuple(limits), tuple(traces))


def _scene_title(text: str, domain: tuple[tuple[float, float], tuple[float, float]]) -> dict[str, Any]:
    (x0, x1), (_, y1) = domain
    return {
        "text": text,
        "xref": "paper",
        "yref": "paper",
        "x": (x0 + x1) / 2,
        "y": y1,
        "xanchor": "center",
        "yanchor": "bottom",
        "showarrow": False,
        "align": "center",
        "font": {"size": 12},
    }


def view_html(view: View) -> str:
    """The self-contained HTML page of ``view`` (plotly.js inlined)."""
    import plotly.io as pio

    page = pio.to_html(
        view.figure,
        config=CONFIG,
        auto_play=False,
        include_plotlyjs=True,
        include_mathjax=False,
        full_html=True,
        validate=False,
        div_id=DIV_ID,
    )
    return page.replace("<head>", f"<head><title>{html.escape(view.title)}</title>", 1)


def write_view(view: View, out: str | Path, *, force: bool = False) -> int:
    """Write the page of ``view`` to ``out`` (parent folders created); returns its size in bytes.

    The file is written next to ``out`` and renamed into place, so a failed write
    leaves no partial page.

    Raises:
        InvalidInput: ``out`` exists and ``force`` is false, or is a folder, or cannot be written.
    """
    path = Path(out)
    if path.is_dir():
        raise InvalidInput("--out", str(out), "a file path for the HTML page, not a folder")
    if path.exists() and not force:
        raise InvalidInput("--out", str(out), "a file that does not exist yet (or --force to overwrite it)")
    text = view_html(view).encode("utf-8")
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")  # created with the usual permissions (umask)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with tmp.open("wb") as f:
            f.write(text)
        os.replace(tmp, path)
    except OSError as e:
        tmp.unlink(missing_ok=True)
        raise InvalidInput("--out", str(out), f"a writable file path ({type(e).__name__}: {e.strerror or e})") from None
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return len(text)
