"""Workspaces: the scratch memory compiled kernels carve their arrays from.

A numba allocation costs about 50 ns and one iteration needs dozens of small
arrays, so kernels take a float workspace ``ws`` and carve their scratch arrays
out of it as views; a kernel passes the part of ``ws`` it does not use on to the
kernels it calls.
"""

from __future__ import annotations

import numpy as np

from ckik_qp.compiled.jit import jit
from ckik_qp.validation import FloatArray


def workspace_size(n: int) -> int:
    """Entries of :func:`workspace` for ``n`` variables: enough for every kernel of the project."""
    return 256 + 24 * n + 8 * n * n


@jit
def workspace(n: int) -> FloatArray:
    """A float workspace large enough for every kernel here, for ``n`` variables.

    Also for the compiled SNS and WLN steps (:mod:`solvers.sns` needs
    ``8 n^2 + 18 n + 6`` entries plus its report).
    """
    return np.empty(256 + 24 * n + 8 * n * n)  # workspace_size(n)


@jit
def bool_workspace(n: int) -> np.ndarray:
    """A boolean workspace of ``n`` entries (masks)."""
    return np.empty(n, np.bool_)
