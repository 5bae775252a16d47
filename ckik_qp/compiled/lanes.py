"""The lanes layout: the state of up to :data:`CAP` trials side by side in one flat array.

Row ``r`` of lane ``l`` is ``S[r * CAP + l]``. With ``CAP`` a compile-time
constant and the index unsigned (so numba adds no wrap-around test), two rows
whose numbers are constants lie a constant distance apart: LLVM then proves a
loop over the lanes free of dependences between lanes and vectorises it without
alias checks. The lanes engine (:mod:`ckik_qp.ik.lanes`) and the lane kernels
of the strategies index their arrays through :func:`ix`.
"""

from __future__ import annotations

import numpy as np

from ckik_qp.compiled.jit import jit_inline

#: Lanes of one lanes array (a multiple of the widest SIMD register, in doubles).
CAP = 128


@jit_inline
def ix(r: int, l: int) -> np.uint64:
    """Index of row ``r``, lane ``l`` in a lanes array (unsigned: no wrap-around test)."""
    return np.uint64(r * CAP + l)
