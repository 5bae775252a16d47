"""The QP layer: problems built separately from solving them, backends by name, the active-set solver.

:mod:`.problem` defines :class:`QPProblem`, :class:`QPBackend` and the backend
registry; :mod:`.backends` has one adapter module per backend; :mod:`.activeset`
is the project's own compiled bounded least-squares solver.
"""

from ckik_qp.qp.problem import (
    BACKENDS,
    DEFAULT_BACKEND,
    BackendInfo,
    QPBackend,
    QPProblem,
    QPSolution,
    QPStatus,
    RawResult,
    backend_class,
    check_backend,
    create_backend,
    installed_backends,
    semidefinite_backends,
    supported_backends,
)

__all__ = [
    "BACKENDS",
    "DEFAULT_BACKEND",
    "BackendInfo",
    "QPBackend",
    "QPProblem",
    "QPSolution",
    "QPStatus",
    "RawResult",
    "backend_class",
    "check_backend",
    "create_backend",
    "installed_backends",
    "semidefinite_backends",
    "supported_backends",
]
