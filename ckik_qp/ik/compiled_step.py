"""The compiled-step ABI: the one signature every strategy's compiled step has.

A strategy with a fast path declares, in its own module, a *step kernel*: a
function with the signature below decorated with :func:`step_kernel`, which also
names the sizes of its per-trial state and workspace and how to decode its
status. :meth:`~ckik_qp.ik.strategy.Strategy.compiled_step` then returns a
:class:`CompiledStep`: the kernel and the strategy's parameter vector. The
compiled loop (:mod:`ckik_qp.ik.engine`) receives the kernel as a first-class
function argument and calls it once per iteration; the core never names a
strategy.

The signature (all arrays float64 unless said otherwise, C-contiguous and writable)::

    step(q, J, v, w, lower, upper, qd_max, dt, params, state, ws, qd, held) -> scale

===========  =============  ======================================================
argument     shape          meaning
===========  =============  ======================================================
``q``        ``(n,)``       current configuration, mm and rad (read only)
``J``        ``(6, n)``     world Jacobian at the tip, linear rows first (read only)
``v``        ``(3,)``       commanded linear velocity, mm/s (read only)
``w``        ``(3,)``       commanded angular velocity, rad/s (read only)
``lower``    ``(n,)``       lower position limits the strategy must respect
``upper``    ``(n,)``       upper position limits
``qd_max``   ``(n,)``       velocity limits, mm/s and rad/s
``dt``       scalar         time step, s
``params``   ``(p,)``       the strategy's parameters (:attr:`CompiledStep.params`)
``state``    ``(s,)``       the trial's state, zero before its first iteration and
                            kept between its iterations (warm starts); entry
                            :data:`STATUS` is the step's status code
``ws``       ``(w,)``       scratch workspace (contents undefined on entry)
``qd``       ``(n,)``       receives the joint velocity to integrate over ``dt``
``held``     ``(n,)`` bool  receives the variables held at a limit
returns      float          the uniform scale of eq. (12) that was applied (1 if none)
===========  =============  ======================================================

**Status.** ``state[STATUS]`` is :data:`STEP_OK` (0) after a normal step, a
positive code for a step that is usable but worth reporting (e.g. a QP
fallback), and a negative code when the step failed: the loop then ends the trial
with ``qp_failed`` and applies no update. :attr:`StepKernel.status_text` turns a
trial's final state into the status text of its record; a state whose status
entry is :data:`STEP_OK` reads ``"ok"`` (so a caller may skip the decoder for
it, as :class:`ckik_qp.Controller` does). A stateless step needs
no state of its own (``state_size`` 0); the loop always provides the status entry.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ckik_qp.compiled.jit import HAVE_NUMBA, function_addresses, function_at, is_cached, njit
from ckik_qp.exceptions import InvalidInput
from ckik_qp.validation import FloatArray

#: Index of the status code in every trial's state.
STATUS = 0
#: Status code of a normal step.
STEP_OK = 0
#: Fewest entries of a trial's state: the status entry, which is entry 0 of the strategy's own state when it
#: keeps one, and the whole state of a stateless step.
MIN_STATE_SIZE = 1


def step_signature() -> Any:
    """The numba signature of a compiled step (see the module docstring)."""
    from numba import types

    v1 = types.float64[::1]
    return types.float64(
        v1, types.float64[:, ::1], v1, v1, v1, v1, v1, types.float64, v1, v1, v1, v1, types.boolean[::1]
    )


def ok_status(state: FloatArray) -> str:
    """The status decoder of steps that never fail: ``"ok"``."""
    return "ok"


def no_entries(n: int) -> int:
    """A size of 0 entries for any ``n`` (the default state size)."""
    return 0


@dataclass(frozen=True, eq=False)
class StepKernel:
    """A strategy's compiled step and what the loop must know to run it.

    Build it with :func:`step_kernel`. Compilation is lazy: the first call of
    :attr:`function` (or the first run of the loop with this kernel) compiles it,
    or loads it from the cache.

    Attributes:
        python: The Python function with the ABI signature.
        state_size: ``n -> entries`` of the per-trial state (the status entry included).
        workspace_size: ``n -> entries`` of the float workspace.
        status_text: ``state -> text``: the status of a trial from its final state.
        allocates: ``False``: compiled without numba's runtime, counting no references
            (:func:`ckik_qp.compiled.jit.jit_noalloc`); the step then must make no array.
    """

    python: Callable[..., float]
    state_size: Callable[[int], int] = no_entries
    workspace_size: Callable[[int], int] = no_entries
    status_text: Callable[[FloatArray], str] = ok_status
    allocates: bool = True
    _compiled: list[Any] = field(default_factory=list, repr=False)

    @property
    def name(self) -> str:
        """``module:function`` of the Python function."""
        return f"{self.python.__module__}:{self.python.__qualname__}"

    @property
    def function(self) -> Callable[..., float]:
        """The compiled step (the Python function itself without numba)."""
        if not self._compiled:
            fn = njit(self.python, signature=step_signature(), allocates=self.allocates) if HAVE_NUMBA else self.python
            self._compiled.append(fn)
        return self._compiled[0]

    def is_cached(self) -> bool:
        """Whether the compiled-code cache holds this step (then :attr:`function` compiles nothing)."""
        return bool(self._compiled) or is_cached(self.python, step_signature())

    def compile(self) -> None:
        """Compile the step now, or load it from the cache (:func:`ckik_qp.compiled.precompile.precompile`)."""
        self.function  # noqa: B018 - the property compiles on first access

    def addresses(self) -> tuple[int, int]:
        """The machine-code addresses of the compiled step, for :data:`step_at` in compiled callers.

        Compiles the step (or loads it from the cache) if needed. Without numba
        there is no machine code and this raises ``RuntimeError``.
        """
        if not HAVE_NUMBA:
            raise RuntimeError("compiled-step addresses need numba")
        return function_addresses(self.function, step_signature())

    def state_entries(self, n: int) -> int:
        """Entries of one trial's state for ``n`` variables (at least :data:`MIN_STATE_SIZE`)."""
        return max(int(self.state_size(n)), MIN_STATE_SIZE)

    def workspace_entries(self, n: int) -> int:
        """Entries of the float workspace for ``n`` variables (at least 1)."""
        return max(int(self.workspace_size(n)), 1)


#: In compiled code, ``step_at(c_address, jit_address)`` is the compiled step whose
#: :meth:`StepKernel.addresses` these are, callable with the ABI's arguments (``None``
#: without numba). A compiled caller that receives the step as two integers instead of as a
#: function object is called from Python in a microsecond instead of tens.
step_at: Any = function_at(step_signature()) if HAVE_NUMBA else None


def step_kernel(
    *,
    state_size: Callable[[int], int] = no_entries,
    workspace_size: Callable[[int], int] = no_entries,
    status_text: Callable[[FloatArray], str] = ok_status,
    allocates: bool = True,
) -> Callable[[Callable[..., float]], StepKernel]:
    """Decorator: declare a function with the ABI signature as a strategy's compiled step.

    Args:
        state_size: Entries of the per-trial state for ``n`` variables.
        workspace_size: Entries of the float workspace for ``n`` variables.
        status_text: Decodes a trial's final state into its status text.
        allocates: ``False`` when the step (not its helpers) makes no array: it is then
            compiled without numba's runtime and counts no references to its arguments
            and their views (:func:`ckik_qp.compiled.jit.jit_noalloc`), which is faster.

    Example::

        @step_kernel(workspace_size=lambda n: 6 * n)
        def my_step(q, J, v, w, lower, upper, qd_max, dt, params, state, ws, qd, held):
            ...
            return 1.0
    """

    def wrap(fn: Callable[..., float]) -> StepKernel:
        return StepKernel(fn, state_size, workspace_size, status_text, allocates)

    return wrap


@dataclass(frozen=True)
class CompiledStep:
    """A strategy instance's compiled step: the kernel and its parameter vector.

    Attributes:
        kernel: The step kernel.
        params: The parameters in the order the kernel reads them (floats; flags as 0/1).
        lanes: Optionally the same step as a lane kernel (:class:`ckik_qp.ik.lanes.LaneKernel`, the
            same bits with trials side by side in SIMD lanes). Batches the lanes engine supports run
            in it either way (:func:`ckik_qp.ik.engine.run_trials`); without a lane kernel the engine
            runs ``kernel`` lane by lane, with the FK, Jacobian, twist and update vectorised.
    """

    kernel: StepKernel
    params: tuple[float, ...]
    lanes: Any = None

    def __post_init__(self) -> None:
        if not isinstance(self.kernel, StepKernel):
            raise InvalidInput("CompiledStep.kernel", self.kernel, "a StepKernel (use @step_kernel)")
        try:
            params = tuple(float(p) for p in self.params)
        except (TypeError, ValueError):
            raise InvalidInput("CompiledStep.params", self.params, "a sequence of numbers") from None
        object.__setattr__(self, "params", params)

    def parameter_array(self) -> FloatArray:
        """``params`` as a float array (at least one entry, as numba wants a real array)."""
        return np.array(self.params if self.params else (0.0,), dtype=float)
