"""Where every part of a view sits on the page.

From the top: a title band, one 3-D scene per strategy in rows of at most
:data:`SCENE_COLUMNS`, the animation controls, then three panels the width of the
page sharing one time axis: the position error, the orientation error and the
limit strip. Sizes are in pixels and turned into plotly's paper fractions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: Scenes per row.
SCENE_COLUMNS = 3
#: Heights in pixels.
TITLE_PX = 120
SCENE_PX = 430
CONTROLS_PX = 110
ERROR_PX = 230
STRIP_ROW_PX = 16
STRIP_MIN_PX = 120
GAP_PX = 60
BOTTOM_PX = 60


@dataclass(frozen=True)
class Grid:
    """Domains (paper fractions, ``(low, high)``) of the scenes and panels, and the page height.

    Attributes:
        height: Page height, px.
        scenes: ``(x, y)`` domain of every scene, in strategy order.
        controls_y: Paper ``y`` of the top of the slider and buttons.
        position: ``y`` domain of the position-error panel.
        orientation: ``y`` domain of the orientation-error panel.
        strip: ``y`` domain of the limit strip.
    """

    height: int
    scenes: tuple[tuple[tuple[float, float], tuple[float, float]], ...]
    controls_y: float
    position: tuple[float, float]
    orientation: tuple[float, float]
    strip: tuple[float, float]


def grid(strategies: int, strip_rows: int) -> Grid:
    """The grid of a view of ``strategies`` scenes and a limit strip of ``strip_rows`` rows."""
    cols = min(max(strategies, 1), SCENE_COLUMNS)
    rows = math.ceil(max(strategies, 1) / cols)
    strip_px = max(STRIP_MIN_PX, STRIP_ROW_PX * strip_rows)
    height = TITLE_PX + rows * SCENE_PX + CONTROLS_PX + 2 * (ERROR_PX + GAP_PX) + strip_px + BOTTOM_PX

    def band(top_px: float, size_px: float) -> tuple[float, float]:
        """Paper ``y`` domain of a band ``size_px`` high whose top is ``top_px`` below the page's top."""
        return (round(1.0 - (top_px + size_px) / height, 6), round(1.0 - top_px / height, 6))

    scenes = []
    for i in range(strategies):
        r, c = divmod(i, cols)
        x = (round(c / cols + 0.01, 6), round((c + 1) / cols - 0.01, 6))
        scenes.append((x, band(TITLE_PX + r * SCENE_PX + 50, SCENE_PX - 60)))
    top = TITLE_PX + rows * SCENE_PX
    controls_y = round(1.0 - top / height, 6)
    top += CONTROLS_PX
    position = band(top, ERROR_PX)
    top += ERROR_PX + GAP_PX
    orientation = band(top, ERROR_PX)
    top += ERROR_PX + GAP_PX
    strip = band(top, strip_px)
    return Grid(height, tuple(scenes), controls_y, position, orientation, strip)
