"""Helpers compiled for their compiled callers only: no machine code of their own until Python asks.

numba compiles every ``@jit`` function it meets in a kernel as a complete
function of its own: it optimises the helper's LLVM module and generates its
machine code, then links the helper's IR into the caller, optimises the caller's
module (with the helper inside) and generates machine code again. A kernel five
helper layers deep therefore optimises and generates its leaves five times, and
most of those copies are never run: only the kernel is called from Python. For
the SNS step this was 7 of its 15 s of compilation.

:func:`compile_for_callers` is the hook the :mod:`ckik_qp.compiled.jit`
decorators give a dispatcher. While a compiled caller is being typed
(:func:`typing_a_caller`), the helper it calls is compiled with numba's
``no_compile``, ``no_cpython_wrapper`` and ``no_cfunc_wrapper`` flags (those numba's
own ``compile_subroutine`` gives its internal helpers): typed and lowered to LLVM
IR, which the caller links and optimises once, but with no Python wrapper, no
module optimisation and no machine code of its own (:class:`CalleeLibrary`). Its
entry point is a :class:`CalleeEntry`: when Python calls the helper itself, it is
compiled again then, as numba compiles any function Python calls; when a caller
asks for its address, its module is optimised and compiled then. A helper
compiled this way is not written to the cache on its own; its code is in the
cache entry of every kernel that calls it.

The floating-point results do not change: without fast-math flags LLVM's
optimisations keep IEEE semantics, so when a helper's module is optimised (once
in the caller, or twice) decides speed, never the bits. ``tests/test_callee.py``
checks this on a rounding-sensitive chain of helpers, and ``tests/test_python_path.py``
on the real kernels against plain Python.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from typing import Any

from numba.core import codegen
from numba.core.compiler_lock import global_compiler_lock

_callers_being_typed = 0


@contextlib.contextmanager
def typing_a_caller() -> Iterator[None]:
    """Mark the dispatchers compiled inside as callees of a compiled caller."""
    global _callers_being_typed
    _callers_being_typed += 1
    try:
        yield
    finally:
        _callers_being_typed -= 1


@contextlib.contextmanager
def _not_typing_a_caller() -> Iterator[None]:
    """Compile the dispatchers inside as numba would, even while a caller is being typed."""
    global _callers_being_typed
    saved, _callers_being_typed = _callers_being_typed, 0
    try:
        yield
    finally:
        _callers_being_typed = saved


class CalleeLibrary(codegen.JITCodeLibrary):
    """A numba code library that links its dependencies but makes machine code only on demand.

    :meth:`finalize` (what linking it into a caller requires) only links the
    libraries it depends on, so that its module holds everything a caller needs;
    :meth:`materialize` does the rest of numba's finalisation (module
    optimisation and machine code), the first time anything asks for an address
    or for the object code.
    """

    _materialized = False

    def finalize(self) -> None:
        """Link the dependencies into this library's module; no optimisation, no machine code."""
        self._raise_if_finalized()
        seen: set[Any] = set()
        for library in self._linking_libraries:
            if library not in seen:
                seen.add(library)
                self._reload_init.update(library._reload_init)
                self._final_module.link_in(library._get_module_for_linking(), preserve=True)
        self._finalized = True

    def materialize(self) -> None:
        """Optimise the module and generate its machine code, as numba's own finalisation does."""
        with global_compiler_lock:
            if self._materialized:
                return
            if not self._finalized:
                self.finalize()
            self._materialized = True
            self._optimize_final_module()
            self._final_module.verify()
            self._finalize_final_module()

    def get_pointer_to_function(self, name: str) -> int:
        """The address of ``name``, after :meth:`materialize`."""
        self.materialize()
        return int(super().get_pointer_to_function(name))

    def _get_compiled_object(self) -> bytes:
        self.materialize()
        return bytes(super()._get_compiled_object())


class CalleeEntry:
    """The entry point of a helper compiled for its callers: finishes it when Python calls it.

    It stands in numba's overload table where a compiled function would be, and
    is the key under which callers find the helper's code. The first call (from
    Python) compiles the helper as numba compiles any function (with its Python
    wrapper), which replaces this entry in the dispatcher's table (so later calls
    go straight to machine code), and calls it.
    """

    def __init__(self, dispatcher: Any, args: tuple[Any, ...]) -> None:
        self._dispatcher = dispatcher
        self._args = args

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        return self.compiled()(*args, **kwargs)

    def compiled(self) -> Any:
        """numba's compiled function of the helper (made on the first request).

        The callee version has no Python wrapper, so the helper is compiled again,
        as numba compiles any function Python calls (or loaded from the cache, if
        an earlier process did that); its entry then replaces this one.
        """
        with global_compiler_lock:
            cres = self._dispatcher.overloads[self._args]
            if cres.entry_point is not self:
                return cres.entry_point
            del self._dispatcher.overloads[self._args]
            with _not_typing_a_caller():
                self._dispatcher.compile(self._args)
            return self._dispatcher.overloads[self._args].entry_point


def _add_overload(dispatcher: Any, cres: Any) -> None:
    """numba's ``Dispatcher.add_overload``, reached past this module's override."""
    type(dispatcher).add_overload(dispatcher, cres)


def compile_for_callers(dispatcher: Any) -> Any:
    """Give ``dispatcher`` the callee compilation described in the module docstring; returns it.

    Three instance-level hooks, each a no-op outside :func:`typing_a_caller`:

    * its compiler's flags get ``no_compile`` (numba then lowers the function but
      makes no executable of it);
    * ``add_overload`` registers such a result under a :class:`CalleeEntry`,
      with a :class:`CalleeLibrary`, and not in the table Python calls use;
    * the cache does not save it (it has no object code of its own).
    """
    compiler = dispatcher._compiler
    customize = compiler._customize_flags

    def customize_flags(flags: Any) -> Any:
        flags = customize(flags)
        if _callers_being_typed:  # what numba's own compile_subroutine sets for internal helpers
            flags.no_compile = True
            flags.no_cpython_wrapper = True
            flags.no_cfunc_wrapper = True
        return flags

    def add_overload(cres: Any) -> None:
        if cres.entry_point is not None or cres.objectmode:
            _add_overload(dispatcher, cres)
            return
        args = tuple(cres.signature.args)
        cres.library.__class__ = CalleeLibrary
        entry = CalleeEntry(dispatcher, args)
        cres = cres._replace(entry_point=entry)
        cres.target_context.insert_user_function(entry, cres.fndesc, [cres.library])
        dispatcher.overloads[args] = cres

    cache = dispatcher._cache
    save = cache.save_overload

    def save_overload(sig: Any, cres: Any) -> None:
        if cres.entry_point is not None and not isinstance(cres.entry_point, CalleeEntry):
            save(sig, cres)

    compiler._customize_flags = customize_flags
    dispatcher.add_overload = add_overload
    cache.save_overload = save_overload
    return dispatcher
