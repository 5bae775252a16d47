"""Compiled-code support: numba set-up, the source-keyed cache, workspaces."""

from ckik_qp.compiled.jit import HAVE_NUMBA, jit, jit_inline, jit_noalloc, njit
from ckik_qp.compiled.workspace import bool_workspace, workspace

__all__ = ["HAVE_NUMBA", "bool_workspace", "jit", "jit_inline", "jit_noalloc", "njit", "workspace"]
