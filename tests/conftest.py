"""Session set-up: compile every registered strategy's kernels at once, in parallel, before the tests run.

With an empty compiled-code cache each test would otherwise compile the kernels
it touches, one after another, in this one process.
:func:`ckik_qp.compiled.precompile.precompile` compiles those the cache lacks in
parallel processes (and does nothing when the cache is warm), so the first
tests load them in milliseconds. It runs only for sessions of more than a few
tests: a single test compiles just what it needs.
"""

from __future__ import annotations

import pytest

#: Sessions with more tests than this precompile every strategy.
PRECOMPILE_ABOVE = 20


def pytest_collection_finish(session: pytest.Session) -> None:
    if len(session.items) <= PRECOMPILE_ABOVE:
        return
    import solvers
    from ckik_qp.compiled.precompile import precompile
    from ckik_qp.ik.engine import kernels_of

    precompile(kernels_of((solvers.REGISTRY.create(n) for n in solvers.available()), lanes=True))
