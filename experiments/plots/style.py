"""Shared look and helpers of every ckik-qp figure.

Figures are built on :class:`matplotlib.figure.Figure` with an explicit Agg canvas
(:class:`~matplotlib.backends.backend_agg.FigureCanvasAgg`), never through
``matplotlib.pyplot``: nothing here selects a global backend or keeps a figure
registry alive, so plotting works headless and leaves other code's matplotlib
state alone. :meth:`Figure.savefig` picks the PNG, SVG or PDF writer from the
format.
"""

from __future__ import annotations

import functools
import hashlib
import io
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure, SubFigure
from PIL import Image

from ckik_qp import validation as val
from ckik_qp.exceptions import InvalidInput
from ckik_qp.model.robot import Robot
from ckik_qp.validation import BoolArray

#: Output formats of every plotting command.
FORMATS: tuple[str, ...] = ("png", "svg", "pdf")
#: Raster resolution of PNG output, dots per inch.
DPI = 100
#: Colours of a palette PNG (see :func:`save`).
PNG_COLORS = 256

#: A figure or a sub-figure of a larger figure: every plot can draw into either.
Container = Figure | SubFigure

#: Colour-blind-safe strategy colours (Okabe & Ito), assigned in case-file order (the orange and
#: yellow last: they are close to :data:`HELD_COLOR`).
PALETTE: tuple[str, ...] = ("#D55E00", "#0072B2", "#009E73", "#CC79A7", "#56B4E9", "#000000", "#E69F00", "#F0E442")
#: Highlight of entries the loop's guard had to clip into the limits (``trace.clamped``).
CLAMPED_COLOR = "#222222"
#: Highlight of variables a strategy held at a limit (``trace.held``).
HELD_COLOR = "#E6C700"
#: Limit lines.
LIMIT_COLOR = "#777777"
#: Start configuration in manipulator drawings.
START_COLOR = "#9A9A9A"
#: Target configuration / pose in manipulator drawings and trajectories.
TARGET_COLOR = "#000000"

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


def strategy_colors(labels: Sequence[str]) -> dict[str, str]:
    """A colour for every strategy label, in order (the palette repeats past 8)."""
    return {label: PALETTE[i % len(PALETTE)] for i, label in enumerate(labels)}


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
    glyphs = _font_glyphs()
    if all(ord(c) in glyphs for c in text):
        return text
    return "".join(c if ord(c) in glyphs else f"\\u{ord(c):04x}" for c in text)


@functools.cache
def _font_glyphs() -> frozenset[int]:
    """Code points of the default sans-serif font (DejaVu Sans with matplotlib's defaults)."""
    from matplotlib import font_manager
    from matplotlib.ft2font import FT2Font

    return frozenset(FT2Font(font_manager.findfont("sans")).get_charmap())
