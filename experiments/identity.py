"""One colour, one marker and one dash per strategy label, for every figure and every view.

A reader compares figures side by side, so a strategy must look the same in
all of them: ``drm`` is blue with square markers in Fig. 5, in a sweep overview,
in a tracking plot and in ``ckik view``. :func:`strategy_style` gives that look
from the label alone, never from the label's position in a list or in the
store, so regenerating a figure gives the same picture.

* The package's strategies have fixed looks (:data:`KNOWN`), colour-blind safe
  (Okabe and Ito's palette).
* A label ``name-variant`` (for example ``hqp-scaled``, or ``hqp[backend=osqp]``)
  keeps its base strategy's colour and marker, with a dash pattern chosen from
  the label, so variants read as members of their family.
* Any other label (a plugin) gets a colour, marker and dash chosen from a hash
  of the label (stable across runs, machines and Python versions).

The marks that are not a strategy's (the start, the target, limits,
thresholds, and the updates in which a variable was held or clipped) also have
one colour each here, for the same reason.

This module imports nothing beyond the standard library, so matplotlib figures
and plotly views share it.
"""

from __future__ import annotations

import hashlib
import re
from dataclasses import dataclass


@dataclass(frozen=True)
class StrategyStyle:
    """How one strategy label is drawn.

    Attributes:
        color: ``#RRGGBB``.
        marker: A marker name both matplotlib and plotly know:
            ``circle``, ``square``, ``diamond``, ``triangle-up``, ``triangle-down``,
            ``x``, ``cross``, ``star``.
        dash: ``solid``, ``dash``, ``dot`` or ``dashdot``.
    """

    color: str
    marker: str
    dash: str

    @property
    def mpl_marker(self) -> str:
        """The marker as a matplotlib marker code."""
        return MPL_MARKERS[self.marker]

    @property
    def mpl_dash(self) -> str:
        """The dash as a matplotlib line style."""
        return MPL_DASHES[self.dash]


#: The looks of the package's strategies.
KNOWN: dict[str, StrategyStyle] = {
    "crmrc": StrategyStyle("#D55E00", "circle", "solid"),  # vermillion
    "drm": StrategyStyle("#0072B2", "square", "solid"),  # blue
    "hqp": StrategyStyle("#009E73", "triangle-up", "solid"),  # bluish green
    "sns": StrategyStyle("#CC79A7", "diamond", "solid"),  # reddish purple
    "wln": StrategyStyle("#000000", "triangle-down", "solid"),  # black
    "radial": StrategyStyle("#E69F00", "star", "solid"),  # orange
}
#: Colours of labels not in :data:`KNOWN` (the rest of the palette, then darker tones).
EXTRA_COLORS: tuple[str, ...] = ("#56B4E9", "#8C564B", "#7F7F7F", "#BCBD22", "#17BECF", "#9467BD")
MARKERS: tuple[str, ...] = ("circle", "square", "diamond", "triangle-up", "triangle-down", "x", "cross", "star")
DASHES: tuple[str, ...] = ("solid", "dash", "dot", "dashdot")
#: matplotlib codes of :data:`MARKERS` and :data:`DASHES`.
MPL_MARKERS = {
    "circle": "o",
    "square": "s",
    "diamond": "D",
    "triangle-up": "^",
    "triangle-down": "v",
    "x": "x",
    "cross": "P",
    "star": "*",
}
MPL_DASHES = {"solid": "-", "dash": "--", "dot": ":", "dashdot": "-."}

#: Updates in which the loop's guard had to clip a variable into its limits (``trace.clamped``).
CLAMPED_COLOR = "#6E6E6E"
#: Updates in which a strategy held a variable at a limit (``trace.held``).
HELD_COLOR = "#E6C700"
#: Limit lines.
LIMIT_COLOR = "#777777"
#: Thresholds (convergence tolerances) on error axes.
THRESHOLD_COLOR = "#444444"
#: The start configuration in manipulator drawings.
START_COLOR = "#9A9A9A"
#: The target configuration or pose.
TARGET_COLOR = "#000000"

_BASE = re.compile(r"^([A-Za-z0-9_]+)")


def _digest(label: str) -> int:
    """A hash of ``label`` that is the same in every process (``hash()`` is salted per process)."""
    return int.from_bytes(hashlib.sha256(label.encode()).digest()[:8], "big")


def strategy_style(label: str) -> StrategyStyle:
    """The look of ``label``: fixed for the package's strategies, stable for any other.

    Args:
        label: A strategy name or a result label (``"drm"``, ``"hqp-scaled"``, ``"my_module:Mine"``).
    """
    if label in KNOWN:
        return KNOWN[label]
    h = _digest(label)
    m = _BASE.match(label)
    base = KNOWN.get(m.group(1)) if m else None
    if base is not None:  # a variant of a known strategy: its family's colour and marker, its own dash
        return StrategyStyle(base.color, base.marker, DASHES[1 + h % (len(DASHES) - 1)])
    return StrategyStyle(
        EXTRA_COLORS[h % len(EXTRA_COLORS)],
        MARKERS[(h // len(EXTRA_COLORS)) % len(MARKERS)],
        DASHES[(h // (len(EXTRA_COLORS) * len(MARKERS))) % len(DASHES)],
    )


def ordered(labels: list[str]) -> list[str]:
    """``labels`` without duplicates, in an order that does not depend on where they came from.

    The package's strategies first, in :data:`KNOWN`'s order (each followed by
    its variants, alphabetically), then every other label alphabetically.
    """
    unique = set(labels)
    known = list(KNOWN)

    def key(label: str) -> tuple[int, str]:
        m = _BASE.match(label)
        base = m.group(1) if m else ""
        return (known.index(base) if base in known else len(known), label)

    return sorted(unique, key=key)
