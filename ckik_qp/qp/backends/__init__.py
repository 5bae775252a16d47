"""QP backend adapters, one module per backend.

Each module defines one :class:`~ckik_qp.qp.QPBackend` subclass; they are listed
(and imported lazily, so that a missing library only matters when it is asked
for) in :data:`ckik_qp.qp.BACKENDS`. Choose one by name with
:func:`ckik_qp.qp.create_backend`.
"""
