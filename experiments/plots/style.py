"""Shared look and helpers of every ckik-qp figure.

Figures are built on :class:`matplotlib.figure.Figure` with an explicit Agg canvas
(:class:`~matplotlib.backends.backend_agg.FigureCanvasAgg`), never through
``matplotlib.pyplot``: nothing here selects a global backend or keeps a figure
registry alive, so plotting works headless and leaves other code's matplotlib
state alone. :meth:`Figure.savefig` picks the PNG, SVG or PDF writer from the
format.

Every strategy label is drawn with the colour, marker and dash of
:func:`experiments.identity.strategy_style`, whatever its position in a list, so a
strategy looks the same in every figure (and in ``ckik view``).
"""

from __future__ import annotations

import functools
import hashlib
import io
import math
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure, SubFigure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from matplotlib.ticker import FuncFormatter, LogFormatterSciNotation
from PIL import Image

from ckik_qp import validation as val
from ckik_qp.exceptions import InvalidInput
from ckik_qp.model.robot import Robot
from ckik_qp.validation import BoolArray, FloatArray
from experiments.identity import (
    CLAMPED_COLOR,
    HELD_COLOR,
    LIMIT_COLOR,
    StrategyStyle,
    ordered,
    strategy_style,
)

T = TypeVar("T")

#: Output formats of every plotting command.
FORMATS: tuple[str, ...] = ("png", "svg", "pdf")
#: Raster resolution of PNG output, dots per inch.
DPI = 100
#: Colours of a palette PNG (see :func:`save`).
PNG_COLORS = 256

#: A figure or a sub-figure of a larger figure: every plot can draw into either.
Container = Figure | SubFigure

#: The region beyond a position limit (shaded in trajectory panels). The marks shared with the
#: interactive view (clamped and held updates, limits, thresholds, start, target) are those of
#: :mod:`experiments.identity`, drawn opaque in every figure.
BEYOND_LIMIT_COLOR = "#E4E4E4"

_GREEK = {"phi": r"\varphi", "theta": r"\theta", "delta": r"\delta"}


def new_figure(width: float, height: float) -> Figure:
    """A constrained-layout figure of ``width`` x ``height`` inches on an Agg canvas."""
    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def root_figure(container: Container) -> Figure:
    """The top-level :class:`Figure` of a figure or sub-figure."""
    fig = container.get_figure(root=True)
    if not isinstance(fig, Figure):  # pragma: no cover - a SubFigure always has a root
        raise TypeError("container has no root figure")
    return fig


def check_format(fmt: Any, field: str = "--format") -> str:
    """``fmt`` if it is one of :data:`FORMATS` (raises :class:`~ckik_qp.exceptions.UnknownName` otherwise)."""
    return val.choice(field, fmt, FORMATS)


def save(figure: Container, path: str | Path, fmt: str = "png", *, dpi: int = DPI, palette: bool = True) -> Path:
    """Write the figure to ``path`` (parents created) in ``fmt`` and return the path.

    Args:
        figure: The figure, or any sub-figure of it (the whole figure is written).
        path: Output file.
        fmt: ``png``, ``svg`` or ``pdf``.
        dpi: Resolution of PNG output.
        palette: Write PNG as an 8-bit palette image (:data:`PNG_COLORS` colours,
            Pillow's median cut, no dithering): line figures have few colours, and
            this makes the files about three times smaller with no visible change.

    The date is left out of SVG/PDF metadata so that the same data gives the same file.
    """
    fmt = check_format(fmt)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig = root_figure(figure)
    if fmt == "png" and palette:
        buffer = io.BytesIO()
        fig.savefig(buffer, format="png", dpi=dpi, metadata={"Software": None})
        buffer.seek(0)
        with Image.open(buffer) as image:
            rgb = image.convert("RGB")
        quantized = rgb.quantize(colors=PNG_COLORS, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
        quantized.save(out, format="PNG", optimize=True)
        return out
    metadata: dict[str, Any] = {"Software": None} if fmt == "png" else {"Date": None}
    fig.savefig(out, format=fmt, dpi=dpi, metadata=metadata)
    return out


def in_label_order(items: Sequence[T], label: Callable[[T], str]) -> list[T]:
    """``items`` sorted by their labels in :func:`experiments.identity.ordered` order (stable for equal labels).

    Every figure draws its strategies in this order, so the panels, legends and
    drawing order do not depend on the order of the records or of the store's rows.
    """
    rank = {name: i for i, name in enumerate(ordered([label(x) for x in items]))}
    return sorted(items, key=lambda x: rank[label(x)])


def labels_with_boundaries(labels: Sequence[str], headline: str, boundaries: Mapping[str, str] | None) -> str:
    """``crmrc, drm, radial (theta_boundary = reflect)``: the labels, each whose ``theta_boundary``
    (``boundaries``, label -> value) is not the title's ``headline`` one marked with its own
    (a strategy's ``loop_defaults``)."""
    own = boundaries or {}
    return ", ".join(
        label + (f" (theta_boundary = {own[label]})" if own.get(label, headline) != headline else "")
        for label in labels
    )


def look(label: str) -> StrategyStyle:
    """The look of a strategy label in every figure (:func:`experiments.identity.strategy_style`)."""
    return strategy_style(label)


def line_style(label: str) -> dict[str, Any]:
    """``Axes.plot`` keywords of a label's line: its colour and dash."""
    s = strategy_style(label)
    return {"color": s.color, "ls": s.mpl_dash}


def is_variant(label: str) -> bool:
    """Whether ``label`` is drawn as a variant (a dash other than solid: hollow markers, hatched bars)."""
    return strategy_style(label).dash != "solid"


def marker_style(label: str, size: float = 6.0) -> dict[str, Any]:
    """``Axes.plot`` keywords of a label's marker: filled for a strategy, hollow for a variant."""
    s = strategy_style(label)
    face = "none" if is_variant(label) else s.color
    return {"marker": s.mpl_marker, "color": s.color, "mfc": face, "mec": s.color, "ms": size}


def strategy_handle(label: str, *, line: bool = True, marker: bool = True, lw: float = 1.5) -> Line2D:
    """A legend entry that looks like the label's lines and markers in every figure."""
    kw: dict[str, Any] = {"color": strategy_style(label).color, "lw": lw if line else 0.0, "label": drawable(label)}
    if line:
        kw["ls"] = strategy_style(label).mpl_dash
    else:
        kw["ls"] = ""
    if marker:
        kw.update(marker_style(label))
    return Line2D([], [], **kw)


# --------------------------------------------------------------------------- log axes with a floor
@dataclass(frozen=True)
class LogRange:
    """The range of a logarithmic error axis and its floor.

    Attributes:
        low: Lower end of the axis (a power of ten): the *floor*. Values below it,
            exact zeros included, are drawn on it.
        high: Upper end of the axis.
        below: How many drawn values lie below the floor.
        zeros: How many of those are exact zeros.
        floor_label: Tick label of the floor: ``"0"`` when every value below it is
            an exact zero, else ``"<1e-08"`` (written in mathtext).
    """

    low: float
    high: float
    below: int
    zeros: int
    floor_label: str

    def clip(self, values: FloatArray) -> FloatArray:
        """``values`` with everything below the floor drawn on it (NaN kept)."""
        v = np.asarray(values, dtype=float)
        return np.where(v < self.low, self.low, v) if self.below else v


def log_range(arrays: Sequence[FloatArray], thresholds: Sequence[float], *, decades_below: int = 6) -> LogRange:
    """A log axis range that shows every threshold and the data, down to a floor.

    The floor is the power of ten at or below the smallest positive value and a
    third of the smallest threshold, but no more than ``decades_below`` decades
    under that threshold (a round-off error of 1e-15 mm and an exact 0 both sit on
    a floor of 1e-8 mm, which is labelled as such). The top is the power of ten
    above the largest value and three times the largest threshold.

    Args:
        arrays: The values to draw (non-finite ones are ignored).
        thresholds: Threshold lines that must be inside the range.
        decades_below: Lowest floor, in decades under the smallest threshold.
    """
    flat = np.concatenate([np.asarray(a, dtype=float).ravel() for a in arrays] or [np.zeros(0)])
    flat = flat[np.isfinite(flat)]
    thr = [float(t) for t in thresholds if np.isfinite(t) and t > 0] or [1.0]
    positive = flat[flat > 0]
    smallest = min(float(positive.min()) if positive.size else thr[0], min(thr) / 3)
    low = 10.0 ** math.floor(math.log10(max(smallest, min(thr) * 10.0**-decades_below)))
    largest = max(float(positive.max()) if positive.size else 0.0, 3 * max(thr))
    high = 10.0 ** math.ceil(math.log10(largest * 1.05))
    below = int(np.sum(flat < low))
    zeros = int(np.sum(flat == 0))
    label = "0" if below == zeros else rf"$<10^{{{round(math.log10(low))}}}$"
    return LogRange(low, high, below, zeros, label)


def apply_log_range(ax: Axes, r: LogRange, axis: str = "y") -> None:
    """Make ``axis`` of ``ax`` logarithmic over ``r``, and label the floor when something is drawn on it.

    The floor keeps a little room below it, so points on it are not cut in half,
    and its tick reads ``0`` (or ``<10^k``) instead of a power of ten.
    """
    set_scale, set_lim = (ax.set_yscale, ax.set_ylim) if axis == "y" else (ax.set_xscale, ax.set_xlim)
    set_scale("log")
    set_lim(r.low / 10**0.25 if r.below else r.low, r.high)
    if not r.below:
        return
    target = ax.yaxis if axis == "y" else ax.xaxis
    base = LogFormatterSciNotation()
    base.set_axis(target)
    floor_label = r.floor_label

    def fmt(value: float, pos: int | None = None) -> str:
        if np.isclose(value, r.low, rtol=1e-9, atol=0.0):
            return floor_label
        return str(base(value, pos))

    target.set_major_formatter(FuncFormatter(fmt))
    line = ax.axhline if axis == "y" else ax.axvline
    line(r.low, color=LIMIT_COLOR, lw=0.6, ls=(0, (1, 2)), zorder=0.5)


# --------------------------------------------------------------------------- time axes
#: Time scales of the figures over time: ``auto`` picks ``log`` when a run ends early (see :func:`time_scale`).
TIME_SCALES: tuple[str, ...] = ("auto", "linear", "log")
#: ``auto`` draws time logarithmically when a run ends before this share of the time axis.
EARLY_END = 0.1


def time_scale(scale: str, end_times: Sequence[float], t_end: float) -> str:
    """``linear`` or ``log``: ``scale`` itself, or for ``auto`` ``log`` when a run ends early.

    A run that converges at 0.19 s on a 10 s axis would be a few pixels wide on a
    linear axis; on the logarithmic one it spans about half of it.
    """
    scale = val.choice("time scale", scale, TIME_SCALES)
    if scale != "auto":
        return scale
    early = [t for t in end_times if t < EARLY_END * t_end]
    return "log" if early and t_end > 0 else "linear"


def apply_time_scale(ax: Axes, scale: str, dt: float, t_end: float) -> None:
    """Set ``ax``'s x axis for time ``[0, t_end]``: linear, or symmetric-log (linear up to ``10 dt``)."""
    if scale == "log":
        ax.set_xscale("symlog", linthresh=10 * dt, linscale=0.3)
        ax.set_xlim(0.0, t_end * 1.15)
    else:
        ax.set_xlim(-0.02 * t_end, t_end * 1.02)


def time_label(scale: str, dt: float) -> str:
    """The x label of a time axis."""
    if scale == "log":
        return f"time [s] (linear up to {10 * dt:g} s, logarithmic above)"
    return "time [s]"


def activity_strip(
    ax: Axes, rows: Sequence[tuple[str, BoolArray, BoolArray]], dt: float, *, offset: int = 0, fontsize: str = "small"
) -> None:
    """One row per label: updates with a held variable (upper half) and a clamped one (lower half).

    Args:
        ax: The axes of the strip.
        rows: ``(label, clamped, held)`` per row, top first; masks over updates (update
            ``k`` spans ``[k dt, (k+1) dt]``).
        dt: Time step, s.
        offset: Index of the first update in the masks (trajectory flags start at entry 1).
        fontsize: Of the row labels.
    """
    n = len(rows)
    for row, (_, clamped, held) in enumerate(rows):
        y = n - 1 - row
        for mask, y0, color in ((held, y, HELD_COLOR), (clamped, y - 0.4, CLAMPED_COLOR)):
            spans = [((a + offset) * dt, length * dt) for a, length in runs(mask)]
            if spans:
                ax.broken_barh(spans, (y0, 0.4), facecolors=color, edgecolors=color, lw=0.4)
    ax.set_yticks(range(n), [drawable(label) for label, _, _ in reversed(rows)], fontsize=fontsize)
    ax.set_ylim(-0.6, n - 0.4)
    ax.tick_params(axis="y", length=0)
    ax.grid(axis="x", alpha=0.3)


def activity_handles() -> list[Patch]:
    """Legend entries of :func:`activity_strip` (the same in every figure)."""
    return [
        Patch(color=CLAMPED_COLOR, label="clamped: the loop clipped a variable to its limit"),
        Patch(color=HELD_COLOR, label="held: the strategy held a variable at its limit"),
    ]


def variable_symbol(name: str) -> str:
    """Mathtext symbol of a configuration variable: ``L0 -> $L_0$``, ``theta1 -> $\\theta_1$``."""
    m = re.fullmatch(r"([A-Za-z]+?)(\d*)", name)
    if m is None:  # pragma: no cover - names come from Robot.names
        return name
    base, index = m.groups()
    sym = _GREEK.get(base, base)
    return f"${sym}_{{{index}}}$" if index else f"${sym}$"


def variable_label(robot: Robot, i: int) -> str:
    """Axis label of variable ``i`` with its unit, e.g. ``$L_0$ [mm]``."""
    return f"{variable_symbol(robot.names[i])} [{robot.units[i]}]"


def runs(mask: BoolArray) -> list[tuple[int, int]]:
    """``(start, length)`` of every run of consecutive ``True`` entries of a 1-D mask."""
    m = np.asarray(mask, dtype=bool).ravel()
    if m.size == 0:
        return []
    padded = np.concatenate([[False], m, [False]]).astype(np.int8)
    edges = np.flatnonzero(np.diff(padded))
    starts, stops = edges[0::2], edges[1::2]
    return [(int(a), int(b - a)) for a, b in zip(starts, stops, strict=True)]


def slug(name: str) -> str:
    """A file-name-safe form of a case or strategy name (``"#1" -> "1"``, ``"a b" -> "a-b"``).

    Different names can share a slug (``"a/b"`` and ``"a-b"``); name files with
    :func:`file_stems`, which tells them apart.
    """
    s = re.sub(r"[^A-Za-z0-9._-]+", "-", name).strip("-.")
    return s or "case"


def file_stems(names: Sequence[str]) -> list[str]:
    """One distinct, file-name-safe stem per distinct name, stable for a given set of names.

    A name's stem is its :func:`slug`, unless two different names share that
    slug or the slug kept none of the name's letters (a name of only non-ASCII
    characters): then it is the slug followed by the first 8 hex digits of the
    name's SHA-256, so that ``"a/b"`` and ``"a-b"`` (or two names in another
    script) never write the same file.

    Raises:
        InvalidInput: Two different names still map to one stem (a constructed collision).
    """
    slugs = {n: slug(n) for n in names}
    shared = {s for s in slugs.values() if sum(1 for v in slugs.values() if v == s) > 1}
    stems: dict[str, str] = {}
    for name, s in slugs.items():
        lost = not re.search(r"[A-Za-z0-9]", s) or (s == "case" and name != "case")
        if s in shared or lost:
            s = f"{s}-{hashlib.sha256(name.encode()).hexdigest()[:8]}"
        stems[name] = s
    by_stem: dict[str, str] = {}
    for name, stem in stems.items():
        if stem in by_stem:
            raise InvalidInput("case names", [by_stem[stem], name], "names that map to different file names")
        by_stem[stem] = name
    return [stems[n] for n in names]


def drawable(text: str) -> str:
    """``text`` with each character that matplotlib's font cannot draw written as ``\\uXXXX``.

    matplotlib would otherwise draw an empty box and warn once per character.
    """
    glyphs = _font_glyphs() | {ord("\n")}
    if all(ord(c) in glyphs for c in text):
        return text
    return "".join(c if ord(c) in glyphs else f"\\u{ord(c):04x}" for c in text)


@functools.cache
def _font_glyphs() -> frozenset[int]:
    """Code points of the default sans-serif font (DejaVu Sans with matplotlib's defaults)."""
    from matplotlib import font_manager
    from matplotlib.ft2font import FT2Font

    return frozenset(FT2Font(font_manager.findfont("sans")).get_charmap())
