"""Optional extras of the ``ckik-qp`` distribution, and the one check every feature that needs one makes.

The core install (``pip install ckik-qp``) holds what the default path needs:
the model, the strategies, the loop, ``ckik run``/``reproduce``/``sweep``/``table``
with the local process pool, and the QP backends ``activeset``, ``osqp``,
``proxqp`` and ``cvxpy``. Each extra adds one feature:

* ``dask`` (``dask[distributed]``): ``ckik sweep --scheduler``, sweeps on Dask clusters;
* ``backends`` (``daqp``, ``quadprog``, ``clarabel``): the QP backends of the same names;
* ``plots`` (``matplotlib``, ``pillow``): figures (``ckik plot``, ``ckik plot-sweep``,
  ``ckik reproduce --figures``, ``ckik track --plot``);
* ``parquet`` (``pyarrow``): ``ckik export --format parquet``;
* ``docs`` (``mkdocs``, ``mkdocs-material``, ``mkdocstrings[python]``): building the
  documentation site (``mkdocs build --strict``); nothing at run time;
* ``view`` (``plotly``): interactive HTML views of runs (``ckik view``);
* ``dev``: every extra above, plus pytest, hypothesis, ruff, mypy and selenium (the test suite and CI's checks;
  selenium drives the browser test of ``ckik view``).

``quadprog`` is GPL-2.0-or-later; ckik-qp is MIT and never imports it unless the
``quadprog`` backend is asked for.
"""

from __future__ import annotations

import importlib
from types import ModuleType

from ckik_qp.exceptions import MissingExtra

#: Importable packages of each extra.
EXTRAS: dict[str, tuple[str, ...]] = {
    "dask": ("dask", "distributed"),
    "backends": ("daqp", "quadprog", "clarabel"),
    "plots": ("matplotlib", "PIL"),
    "parquet": ("pyarrow",),
    "docs": ("mkdocs", "material", "mkdocstrings"),
    "view": ("plotly",),
}


def require(package: str, extra: str, feature: str) -> ModuleType:
    """Import ``package``, or raise :class:`MissingExtra` naming the extra that installs it.

    Args:
        package: The importable name, e.g. ``"distributed"``.
        extra: Its extra (a key of :data:`EXTRAS` holding ``package``).
        feature: What needs it, for the message (plural), e.g. ``"Dask sweeps"``.

    Raises:
        MissingExtra: ``package`` cannot be imported.
        ValueError: ``extra`` does not list ``package`` (a programming error).
    """
    if package not in EXTRAS.get(extra, ()):
        raise ValueError(f"the extra {extra!r} does not install {package!r}")
    try:
        return importlib.import_module(package)
    except ImportError:
        raise MissingExtra(feature, package, extra) from None
