"""Numbers for plotly's JSON: typed arrays, written as base64.

plotly.js (2.28 and later) reads an array given as ``{"dtype": "f4", "bdata":
<base64 of the little-endian bytes>}`` as a typed array, in a trace and in an
animation frame. Coordinates in mm and errors stored as 32-bit floats take 5.3
characters each in the page, against 8 to 20 for decimal text, and NaN (a gap
in a line) needs no special case.
"""

from __future__ import annotations

import base64
from typing import Any

import numpy as np
from numpy.typing import ArrayLike


def typed(values: ArrayLike, dtype: str = "f4") -> dict[str, Any]:
    """``values`` (flattened) as a plotly typed-array spec of ``dtype`` (``"f4"``, ``"f8"``, ``"i1"``, ...)."""
    arr = np.ascontiguousarray(np.asarray(values).reshape(-1), dtype=np.dtype(dtype).newbyteorder("<"))
    return {"dtype": dtype, "bdata": base64.b64encode(arr.tobytes()).decode("ascii")}


def typed_2d(values: ArrayLike, dtype: str = "f4") -> dict[str, Any]:
    """A 2-D array (a heatmap's ``z``) as a typed-array spec with its ``shape``."""
    arr = np.asarray(values)
    spec = typed(arr, dtype)
    spec["shape"] = f"{arr.shape[0]}, {arr.shape[1]}"
    return spec


def decode(spec: dict[str, Any]) -> np.ndarray[Any, Any]:
    """The array of a spec written by :func:`typed` or :func:`typed_2d` (for tests and readers)."""
    arr = np.frombuffer(base64.b64decode(spec["bdata"]), dtype=np.dtype(spec["dtype"]).newbyteorder("<"))
    if "shape" in spec:
        arr = arr.reshape(tuple(int(s) for s in str(spec["shape"]).split(",")))
    return arr


def xyz(points: ArrayLike) -> dict[str, Any]:
    """``x``, ``y`` and ``z`` of ``(m, 3)`` points as typed arrays (a single NaN point when empty)."""
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    if p.shape[0] == 0:
        p = np.full((1, 3), np.nan)
    return {"x": typed(p[:, 0]), "y": typed(p[:, 1]), "z": typed(p[:, 2])}
