"""numba set-up: the ``jit`` decorators every kernel uses, with the source-keyed cache.

With numba installed (and ``CKIK_NO_NUMBA`` unset) the decorators compile lazily,
on first call, and cache the machine code in the folder
:func:`ckik_qp.compiled.cache.cache_dir` gives the defining module. Without numba
they return the function unchanged: every kernel then runs as plain Python,
slower but with the same results.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any, TypeVar, cast

from ckik_qp.compiled.cache import cache_dir

F = TypeVar("F", bound=Callable[..., Any])

try:  # pragma: no cover - exercised by whichever environment runs the tests
    if os.environ.get("CKIK_NO_NUMBA"):
        raise ImportError("disabled by CKIK_NO_NUMBA")
    import numba

    from ckik_qp.compiled.callee import compile_for_callers, typing_a_caller

    _numba_config: Any = numba.config

    def njit(
        fn: F, *, inline: bool = False, signature: Any = None, error_model: str = "python", allocates: bool = True
    ) -> F:
        """``numba.njit`` of ``fn`` cached in its module's source-keyed folder.

        Args:
            fn: The Python function.
            inline: Inline it (at numba's IR level) into its compiled callers.
            signature: An explicit numba signature (then it compiles now, or loads
                from the cache), or ``None`` to compile on first call.
            error_model: numba's error model: ``"python"`` (a float division by zero
                raises) or ``"numpy"`` (it gives the IEEE result, with no branch, so
                loops with divisions can be vectorised; the bits of every division
                that does not divide by zero are the same).
            allocates: ``False`` compiles it without numba's runtime (NRT): it then
                counts no references to the arrays it is given or views
                (:func:`jit_noalloc`), and numba refuses it at compile time if it
                makes an array.
        """
        folder = cache_dir(fn.__module__)
        options: dict[str, Any] = {"cache": folder is not None, "fastmath": False, "error_model": error_model}
        options["inline"] = "always" if inline else "never"
        options["_nrt"] = allocates  # explicit: numba's callees inherit the caller's setting when it is not
        decorate = numba.njit(signature, **options) if signature is not None else numba.njit(**options)
        if folder is None:
            return cast(F, _unliteral_calls(decorate(fn)))
        previous = _numba_config.CACHE_DIR
        _numba_config.CACHE_DIR = folder  # read when the dispatcher picks its cache locator
        try:
            return cast(F, _unliteral_calls(decorate(fn)))
        finally:
            _numba_config.CACHE_DIR = previous

    def _unliteral_calls(dispatcher: Any) -> Any:
        """Make compiled callers of ``dispatcher`` type their constant arguments by value type.

        numba specialises a callee on ``Literal`` argument types (``Literal[int](0)``),
        so one helper called with different constants compiles once per constant:
        machine code that is the same computation, compiled again.
        """
        resolve = dispatcher.get_call_template

        def get_call_template(args: Any, kws: Any) -> Any:
            unliteral = numba.core.types.unliteral
            with typing_a_caller():
                return resolve(tuple(unliteral(a) for a in args), {k: unliteral(v) for k, v in kws.items()})

        dispatcher.get_call_template = get_call_template
        return compile_for_callers(dispatcher)

    def is_cached(fn: Callable[..., Any], signature: Any) -> bool:
        """Whether the cache holds machine code of ``fn`` for ``signature`` that this process can load.

        It loads and discards the entry (tens of milliseconds), the same lookup
        numba makes before it compiles.
        """
        folder = cache_dir(fn.__module__)
        if folder is None:
            return False
        previous = _numba_config.CACHE_DIR
        _numba_config.CACHE_DIR = folder
        try:
            probe: Any = numba.njit(cache=True, fastmath=False)(fn)
        finally:
            _numba_config.CACHE_DIR = previous
        return probe._cache.load_overload(signature, probe.targetctx) is not None

    def function_addresses(fn: Callable[..., Any], signature: Any) -> tuple[int, int]:
        """The machine-code entry points of the compiled ``fn`` for ``signature``: ``(C wrapper, numba ABI)``.

        Compiles ``fn`` for ``signature`` (or loads it from the cache) if needed.
        The addresses stay valid while ``fn`` (the dispatcher) lives; hand them
        only to the intrinsic :func:`function_at` made for the same signature.
        """
        from numba.experimental.function_type import _get_jit_address, _get_wrapper_address

        return int(_get_wrapper_address(fn, signature)), int(_get_jit_address(fn, signature))

    def function_at(signature: Any) -> Any:
        """An intrinsic ``(c_address, jit_address) -> function`` for compiled code.

        It rebuilds, inside compiled code, the first-class function value (numba
        ``FunctionType(signature)``) that numba would make when unboxing a
        dispatcher passed from Python, from the two addresses
        :func:`function_addresses` gives. Passing a dispatcher from Python costs
        tens of microseconds per call (numba looks its addresses up every time);
        two integers cost nothing. The addresses must come from
        :func:`function_addresses` with the same ``signature``: any other value
        is undefined behaviour.
        """
        from numba.core import cgutils, types
        from numba.extending import intrinsic

        ftype = types.FunctionType(signature)

        def at(typingctx: Any, c_address: Any, jit_address: Any) -> Any:
            def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
                value = cgutils.create_struct_proxy(ftype)(context, builder)
                value.c_addr = builder.inttoptr(args[0], cgutils.voidptr_t)
                value.py_addr = cgutils.get_null_value(cgutils.voidptr_t)
                value.jit_addr = builder.inttoptr(args[1], cgutils.voidptr_t)
                return value._getvalue()

            return ftype(types.int64, types.int64), codegen

        return intrinsic(at)

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover

    def function_addresses(fn: Callable[..., Any], signature: Any) -> tuple[int, int]:
        """Without numba there is no machine code."""
        raise RuntimeError("function_addresses needs numba")

    def function_at(signature: Any) -> Any:
        """Without numba there is no machine code."""
        raise RuntimeError("function_at needs numba")

    def njit(
        fn: F, *, inline: bool = False, signature: Any = None, error_model: str = "python", allocates: bool = True
    ) -> F:
        """Without numba: ``fn`` itself."""
        return fn

    def is_cached(fn: Callable[..., Any], signature: Any) -> bool:
        """Without numba nothing is compiled, so there is nothing to wait for: ``True``."""
        return True

    HAVE_NUMBA = False


def jit(fn: F) -> F:
    """Compile ``fn`` with numba on first call, cached by its module's sources (:func:`njit`)."""
    return njit(fn)


def jit_noalloc(fn: F) -> F:
    """:func:`jit` without numba's runtime (NRT), for helpers of hot loops that make no array.

    numba counts references to every array a function holds: each argument, each
    view (``ws[o : o + n]``, ``reshape``), with an atomic increment and decrement
    per call. The active-set solver is called twice per HQP step with a dozen
    array arguments; without that counting HQP's compiled loop took 23 % less time
    per trial-iteration in ``ckik bench`` (8.28 to 6.40 us) and 54 % less on trials
    of up to 10 000 iterations (8.68 to 3.99 us). A function
    compiled with ``jit_noalloc`` does none: every array it touches is borrowed
    from its caller, which outlives the call. It may call allocating helpers
    (compiled with :func:`jit`) that free what they make before they return, but
    must not keep an array one of them returns (nothing would free it;
    ``tests/test_noalloc.py`` checks every compiled strategy leaves no allocation
    alive). One that makes an array is refused by numba when it compiles, with
    "Only accept returning of array passed into the function as argument". The
    floating-point operations are the same, so the bits are.
    """
    return njit(fn, allocates=False)


def jit_inline(fn: F) -> F:
    """:func:`jit`, inlined into its compiled callers: small helpers of hot loops."""
    return njit(fn, inline=True)
