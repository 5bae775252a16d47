"""Which trace entries a view keeps: its animation frames, and the points of its curves.

A run of Table III has up to 10 001 trace entries per strategy; drawing every
one would make a page of tens of megabytes. The view keeps:

* at most ``frames`` animation frames (:func:`frame_indices`): evenly spaced
  trace indices, plus the first entry, the last, and the last entry of every run
  (where a run that converged stops) while the budget allows;
* at most ``2 * buckets`` points per error curve (:func:`envelope_indices`): the
  smallest and the largest value of each of ``buckets`` equal runs of entries, so a
  spike or a dip of the error stays visible on the log axis;
* one column per bucket in the limit strip (:func:`bucket_edges`), each showing
  the strongest limit state within it.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from ckik_qp.exceptions import InvalidInput
from ckik_qp.validation import FloatArray

IntArray = NDArray[np.int64]

#: Default and largest number of animation frames (``ckik view --frames``).
DEFAULT_FRAMES = 200
MAX_FRAMES = 1000
#: Buckets of the error curves and of the limit strip.
CURVE_BUCKETS = 1000


def check_frames(frames: object) -> int:
    """``frames`` as an integer in ``[2, MAX_FRAMES]``.

    Raises:
        InvalidInput: Anything else (the message names ``--frames``).
    """
    if isinstance(frames, bool) or not isinstance(frames, int | np.integer) or not 2 <= int(frames) <= MAX_FRAMES:
        raise InvalidInput("--frames", frames, f"an integer from 2 to {MAX_FRAMES}")
    return int(frames)


def frame_indices(entries: Sequence[int], frames: int = DEFAULT_FRAMES) -> IntArray:
    """Trace indices of the animation frames, increasing, at most ``frames`` of them.

    Args:
        entries: Number of trace entries of every run (runs may end at different times).
        frames: Largest number of frames (at least 2).

    Returns:
        Every index when the longest run has at most ``frames`` entries; otherwise
        evenly spaced indices from 0 to the longest run's last, with the last entry of
        each run added while the total stays within ``frames``.
    """
    frames = check_frames(frames)
    if not entries or min(entries) < 1:
        raise InvalidInput("entries", list(entries), "a non-empty list of positive trace lengths")
    last = int(max(entries)) - 1
    if last + 1 <= frames:
        return np.arange(last + 1, dtype=np.int64)
    ends = {int(e) - 1 for e in entries}
    for uniform in range(frames, 1, -1):
        grid = {round(float(x)) for x in np.linspace(0.0, last, uniform)}
        chosen = grid | ends
        if len(chosen) <= frames:
            return np.array(sorted(chosen), dtype=np.int64)
    return np.array([0, last], dtype=np.int64)  # more runs than frames: the ends do not fit


def envelope_indices(values: FloatArray, buckets: int = CURVE_BUCKETS) -> IntArray:
    """Indices of the smallest and the largest entry of each of ``buckets`` runs of ``values``.

    Every index when ``values`` has at most ``2 * buckets`` entries. The first and
    last indices are always kept. Non-finite entries count as neither.
    """
    v = np.asarray(values, dtype=float)
    n = v.shape[0]
    if n <= 2 * buckets:
        return np.arange(n, dtype=np.int64)
    edges = bucket_edges(n, buckets)
    keep = {0, n - 1}
    finite = np.where(np.isfinite(v), v, np.nan)
    for a, b in itertools.pairwise(edges):
        chunk = finite[a:b]
        if np.isnan(chunk).all():
            keep.add(int(a))
            continue
        keep.add(int(a + np.nanargmin(chunk)))
        keep.add(int(a + np.nanargmax(chunk)))
    return np.array(sorted(keep), dtype=np.int64)


def bucket_edges(n: int, buckets: int = CURVE_BUCKETS) -> IntArray:
    """``min(n, buckets) + 1`` increasing edges splitting ``range(n)`` into nearly equal runs."""
    count = max(1, min(int(n), int(buckets)))
    return np.unique(np.round(np.linspace(0, n, count + 1)).astype(np.int64))
