"""Where numba caches compiled code: one folder per kernel module, keyed by every source it can depend on.

numba's own cache checks only the file that defines a function, so editing a
kernel that another kernel calls (say the active-set solver, called from the HQP
step in ``solvers/hqp.py``) would silently reuse stale machine code. Every module
that defines kernels therefore gets a cache folder named by a hash of its *source
closure*: its own file and, transitively, every module it imports from the
packages ``ckik_qp`` and ``solvers`` and from its own top-level package (a
plugin's; :func:`source_closure`). Editing any of those starts a fresh folder for that module only, so
editing one strategy recompiles that strategy and nothing else, while editing a
core kernel recompiles every module that imports it.

The folders live under ``NUMBA_CACHE_DIR`` when the user sets it, else in the
``__pycache__`` of ``ckik_qp`` when that is writable, else under
``~/.cache/ckik-qp``; with none writable nothing is cached. Folders of earlier
sources of the same module are removed when a new one is made.
"""

from __future__ import annotations

import ast
import hashlib
import importlib.util
import os
import shutil
import sys
from functools import cache
from pathlib import Path

#: Top-level packages whose modules always count as sources of a kernel module.
PROJECT_PACKAGES = ("ckik_qp", "solvers")


def _module_file(name: str) -> Path | None:
    """The source file of module ``name`` (``None`` if it has none or cannot be found)."""
    module = sys.modules.get(name)
    path = getattr(module, "__file__", None) if module is not None else None
    if path is None:
        try:
            spec = importlib.util.find_spec(name)
        except (ImportError, ValueError):
            return None
        path = spec.origin if spec is not None else None
    if path is None or not str(path).endswith(".py"):
        return None
    return Path(path).resolve()


def _is_module(name: str) -> bool:
    """Whether ``name`` is an importable module (as opposed to a name defined in its parent)."""
    if name in sys.modules:
        return True
    parent = name.rpartition(".")[0]
    module = sys.modules.get(parent)
    if module is not None and not hasattr(module, "__path__"):
        return False  # a plain module has no submodules
    try:
        return importlib.util.find_spec(name) is not None
    except (ImportError, ValueError):
        return False


def imported_modules(name: str, path: Path) -> set[str]:
    """Names of the modules that the source of module ``name`` (at ``path``) imports."""
    tree = ast.parse(path.read_bytes(), filename=str(path))
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                prefix = ".".join(base + ([node.module] if node.module else []))
            else:
                prefix = node.module or ""
            if not prefix:
                continue
            submodules = [f"{prefix}.{a.name}" for a in node.names if _is_module(f"{prefix}.{a.name}")]
            found.update(submodules)
            if len(submodules) < len(node.names):  # names defined (or re-exported) by `prefix` itself
                found.add(prefix)
    return found


def source_closure(name: str) -> list[Path]:
    """Source files module ``name`` can depend on: itself and, transitively, its imports within
    :data:`PROJECT_PACKAGES` and its own top-level package.

    ``from pkg import sub`` with ``sub`` a module follows ``sub`` only; importing a
    name that ``pkg`` itself defines or re-exports follows ``pkg/__init__.py`` and
    everything it imports. A parent package a module merely lives in is not
    followed: compiled code can only use what its module imports.
    """
    roots = {*PROJECT_PACKAGES, name.partition(".")[0]}
    seen: dict[str, Path] = {}
    todo = [name]
    while todo:
        mod = todo.pop()
        if mod in seen or mod.partition(".")[0] not in roots:
            continue
        path = _module_file(mod)
        if path is None:
            continue
        seen[mod] = path
        todo.extend(imported_modules(mod, path))
    return sorted(set(seen.values()))


@cache
def source_key(name: str) -> str:
    """Hash of the source closure of module ``name`` (16 hex digits)."""
    digest = hashlib.sha256()
    for path in source_closure(name):
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def cache_bases() -> list[Path]:
    """Candidate parent folders of the cache folders, in order of preference."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return [Path(os.environ["NUMBA_CACHE_DIR"])]
    here = Path(__file__).resolve().parent.parent
    return [here / "__pycache__" / "numba", Path.home() / ".cache" / "ckik-qp"]


@cache
def cache_dir(name: str) -> str | None:
    """The numba cache folder of the kernels defined in module ``name`` (``None``: do not cache)."""
    if _module_file(name) is None:  # e.g. __main__ of an interactive session
        return None
    folder = f"{name}-{source_key(name)}"
    for base in cache_bases():
        target = base / folder
        try:
            target.mkdir(parents=True, exist_ok=True)
            probe = target / ".write-test"
            probe.write_bytes(b"")
            probe.unlink()
        except OSError:
            continue
        for stale in base.glob(f"{name}-*"):  # caches of earlier sources of this module
            if stale != target and stale.name.rpartition("-")[0] == name:
                shutil.rmtree(stale, ignore_errors=True)
        return str(target)
    return None
