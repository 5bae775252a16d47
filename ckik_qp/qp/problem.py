"""The QP layer: a problem type, backend choice by name, tolerances, failures.

Every QP of the project is a *bounded least-squares problem with equalities*,

.. math::

    \\min_x \\; \\tfrac12 \\|M x - r\\|^2 + \\tfrac{\\rho}{2} \\sum_i w_i x_i^2
    \\quad \\text{s.t.} \\quad A x = b, \\quad l \\le x \\le u,

which :class:`QPProblem` stores both in that form (``M``, ``r``, ``rho``, ``w``,
for modelling layers such as cvxpy) and in the standard form of qpsolvers
(``P = M^T M + rho diag(w)``, ``q = -M^T r``; the objective differs from the one
above by a constant only). Building a problem (:meth:`QPProblem.least_squares`) is
separate from solving it (:meth:`QPBackend.solve`), so tests can inspect what a
strategy *would* solve without any solver.

Backends are chosen by name (:func:`create_backend`); each lives in one module
of :mod:`ckik_qp.qp.backends`, keeps its solver object between calls (set up
once per problem structure, updated and warm-started afterwards where the
library allows it) and documents its settings and its *bound tolerance*: the
largest violation of a bound or an equality, relative to
:meth:`QPProblem.bound_scale` / :meth:`QPProblem.equality_scale`, that a solution
it reports as solved may have. :meth:`QPBackend.solve` checks every solution
against that tolerance and never returns a result that silently lacks one: a
failure is a :class:`QPSolution` with ``found == False`` and the backend's own
status, which callers turn into :class:`~ckik_qp.exceptions.QPError` (see
:meth:`QPSolution.raise_if_failed`).
"""

from __future__ import annotations

import importlib
import importlib.util
import time
from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any, ClassVar, NamedTuple

import numpy as np

from ckik_qp.exceptions import QPError, UnknownName
from ckik_qp.validation import BoolArray, FloatArray


@dataclass(slots=True, eq=False)
class QPProblem:
    """A bounded least-squares QP with equality constraints (see the module docstring).

    Treat it as read-only (it is not frozen only because a frozen dataclass is
    slower to construct, and two are built per HQP iteration).

    Attributes:
        M: ``(k, n)`` task matrix.
        r: ``(k,)`` task target.
        rho: Tikhonov weight ``rho >= 0``.
        A: ``(m, n)`` equality matrix (``m`` may be 0).
        b: ``(m,)`` equality right-hand side.
        lb: ``(n,)`` lower bounds (``-inf`` where none).
        ub: ``(n,)`` upper bounds (``+inf`` where none).
        P: ``(n, n)`` Hessian ``M^T M + rho diag(w)`` (symmetric, positive semidefinite).
        q: ``(n,)`` linear term ``-M^T r``.
        w: ``(n,)`` positive per-variable weights of the Tikhonov term (all 1 when ``None``).
        structure: What a backend's solver object depends on (computed): sizes
            ``(n, m, rows of M)`` and which bounds are finite.
        scale: ``max(1, largest finite |bound|)`` (computed), the scale bound
            tolerances are relative to.
    """

    M: FloatArray
    r: FloatArray
    rho: float
    A: FloatArray
    b: FloatArray
    lb: FloatArray
    ub: FloatArray
    P: FloatArray
    q: FloatArray
    w: FloatArray | None = None
    structure: tuple[int, int, int, bytes, bytes] = field(default=(0, 0, 0, b"", b""), repr=False)
    scale: float = field(default=0.0, repr=False)

    def __post_init__(self) -> None:
        if self.scale > 0.0:  # bound data handed over by least_squares(..., bounds_of=...)
            return
        lo_ok, hi_ok = np.isfinite(self.lb), np.isfinite(self.ub)
        self.structure = (self.P.shape[0], self.A.shape[0], self.M.shape[0], lo_ok.tobytes(), hi_ok.tobytes())
        both = np.abs(np.concatenate((self.lb, self.ub)))
        finite = both[np.isfinite(both)]
        self.scale = max(1.0, float(finite.max())) if finite.size else 1.0

    @classmethod
    def least_squares(
        cls,
        M: FloatArray,
        r: FloatArray,
        rho: float,
        lb: FloatArray,
        ub: FloatArray,
        A: FloatArray | None = None,
        b: FloatArray | None = None,
        w: FloatArray | None = None,
        bounds_of: QPProblem | None = None,
    ) -> QPProblem:
        """Build ``min 1/2 ||M x - r||^2 + rho/2 sum w_i x_i^2`` s.t. ``A x = b``, ``lb <= x <= ub``.

        .. math:: P = M^T M + \\rho \\, \\mathrm{diag}(w), \\qquad q = -M^T r

        ``bounds_of``: a problem with these very ``lb``, ``ub`` arrays, whose bound
        data (finite masks, scale) are reused instead of recomputed.
        """
        n = M.shape[1]
        P = M.T @ M
        P.flat[:: n + 1] += rho if w is None else rho * w
        if A is None:
            A, b = np.empty((0, n)), np.empty(0)
        elif b is None:
            raise ValueError("b is required with A")  # programming error, not user input
        if bounds_of is not None and bounds_of.lb is lb and bounds_of.ub is ub:
            _, _, _, lo_ok, hi_ok = bounds_of.structure
            structure = (n, A.shape[0], M.shape[0], lo_ok, hi_ok)
            return cls(M, r, float(rho), A, b, lb, ub, P, -(M.T @ r), w, structure, bounds_of.scale)
        return cls(M, r, float(rho), A, b, lb, ub, P, -(M.T @ r), w)

    @property
    def n(self) -> int:
        """Number of variables."""
        return int(self.P.shape[0])

    @property
    def m(self) -> int:
        """Number of equality constraints."""
        return int(self.A.shape[0])

    def objective(self, x: FloatArray) -> float:
        """``1/2 ||M x - r||^2 + rho/2 sum w_i x_i^2``."""
        e = self.M @ x - self.r
        reg = float(x @ x) if self.w is None else float(self.w @ (x * x))
        return 0.5 * float(e @ e) + 0.5 * self.rho * reg

    def bound_scale(self) -> float:
        """``max(1, largest finite |bound|)``: the scale bound tolerances are relative to."""
        return self.scale

    def equality_scale(self, x: FloatArray) -> float:
        """``max(1, |b|_inf, max_i sum_j |A_ij x_j|)``: the scale of the equality residual."""
        if self.A.shape[0] == 0:
            return 1.0
        return max(1.0, float(np.abs(self.b).max()), float((np.abs(self.A) @ np.abs(x)).max()))

    def bound_violation(self, x: FloatArray) -> float:
        """Largest violation of a bound by ``x`` (0 when inside)."""
        return max(0.0, float((self.lb - x).max()), float((x - self.ub).max()))

    def equality_residual(self, x: FloatArray) -> float:
        """``|A x - b|_inf`` (0 without equalities)."""
        return float(np.abs(self.A @ x - self.b).max()) if self.A.shape[0] else 0.0

    def active_bounds(self, x: FloatArray, tolerance: float) -> tuple[BoolArray, BoolArray]:
        """Masks of the lower and upper bounds that ``x`` meets within ``tolerance * bound_scale()``."""
        tol = tolerance * self.scale
        return x <= self.lb + tol, x >= self.ub - tol


class QPStatus(StrEnum):
    """Backend-independent outcome of a solve (the backend's own text is in :attr:`QPSolution.status`)."""

    SOLVED = "solved"  #: optimal within the backend's documented tolerance
    INFEASIBLE = "infeasible"  #: the backend reports the constraints infeasible
    MAX_ITERATIONS = "max_iterations"  #: iteration/time limit, or "solved inaccurate"
    INACCURATE = "inaccurate"  #: reported solved, but the check against the tolerance failed
    ERROR = "error"  #: the backend raised, reported non-convexity or another hard failure


class RawResult(NamedTuple):
    """What a backend adapter hands back to :meth:`QPBackend.solve` before the checks."""

    x: FloatArray
    kind: QPStatus
    status: str
    iterations: int = 0


@dataclass(slots=True)
class QPSolution:
    """Result of :meth:`QPBackend.solve` (treat it as read-only).

    Attributes:
        x: ``(n,)`` the backend's solution (its last iterate, or NaN if it gave
            none, when ``found`` is false).
        found: Whether ``x`` solves the problem within the backend's tolerance.
        kind: Backend-independent outcome.
        status: The backend's own status text (with the failed check, if any).
        backend: Backend name.
        iterations: Backend iterations (0 where the backend does not say).
        solve_time_s: Wall time of the update and solve, s.
        bound_violation: Largest bound violation of ``x``.
        equality_residual: ``|A x - b|_inf``.
    """

    x: FloatArray
    found: bool
    kind: QPStatus
    status: str
    backend: str
    iterations: int
    solve_time_s: float
    bound_violation: float
    equality_residual: float

    def raise_if_failed(self, problem: QPProblem, what: str = "") -> None:
        """Raise :class:`~ckik_qp.exceptions.QPError` (carrying ``problem``) unless ``found``."""
        if not self.found:
            status = f"{what}: {self.status}" if what else self.status
            raise QPError(self.backend, status, problem, detail=self.kind.value)


class QPBackend(ABC):
    """Base class of backend adapters (one module each in :mod:`ckik_qp.qp.backends`).

    A backend instance owns one solver object. The first :meth:`solve` (and any
    call whose :attr:`QPProblem.structure` differs from the previous one) sets
    it up; later calls update its data and warm-start it where the library
    allows. Use one instance per sequence of similar problems (e.g. one per
    level of a hierarchy).

    Settings: :attr:`default_settings`, overridden by :attr:`equality_settings`
    for problems with equality constraints. A solve whose result fails the
    tolerance check (``INACCURATE``) -- or, for a problem with bounds only, hits
    the iteration limit or stops short of its tolerances -- is repeated once,
    warm-started, with :attr:`retry_settings` on top, if the backend defines any
    (tighter tolerances for first-order methods, the library defaults for
    interior-point ones; the tolerance check applies to the retry as well). Problems with
    equalities are not retried after an iteration limit: in the hierarchical QP
    its usual cause is a degenerate feasible set (a single point), where more
    iterations are wasted and the caller falls back instead.

    Subclasses set :attr:`name`, :attr:`tolerance`, the settings and
    :attr:`reuses_solver`, and implement :meth:`_solve`.

    Args:
        **settings: Overrides of :attr:`default_settings` (the library's option names).
    """

    #: Backend name, as given to :func:`create_backend`.
    name: ClassVar[str] = ""
    #: Documented tolerance: bound violation <= tolerance * bound_scale and
    #: equality residual <= tolerance * equality_scale for a solution reported solved.
    tolerance: ClassVar[float] = 1e-9
    #: The library settings used (documented per backend).
    default_settings: ClassVar[Mapping[str, Any]] = {}
    #: Overrides for problems with equality constraints.
    equality_settings: ClassVar[Mapping[str, Any]] = {}
    #: Overrides for the one retry after a failed check (empty: no retry).
    retry_settings: ClassVar[Mapping[str, Any]] = {}
    #: Whether a library exception (``ERROR``) is retried too (for wrappers that raise on numerical trouble).
    retry_on_error: ClassVar[bool] = False
    #: Whether the solver object is kept and updated between calls (else rebuilt).
    reuses_solver: ClassVar[bool] = False
    #: Whether the solver needs a positive definite Hessian (then a problem with ``rho = 0`` and a
    #: rank-deficient ``M`` fails); the others accept a positive semi-definite one.
    needs_definite_hessian: ClassVar[bool] = False

    def __init__(self, **settings: Any) -> None:
        self.settings: dict[str, Any] = {**self.default_settings, **settings}
        self._structure: tuple[int, int, int, bytes, bytes] | None = None

    def reset(self) -> None:
        """Forget the solver object (the next solve sets up a new one)."""
        self._structure = None

    def settings_for(self, problem: QPProblem) -> dict[str, Any]:
        """The library settings used for ``problem`` (before any retry)."""
        return {**self.settings, **self.equality_settings} if problem.m else dict(self.settings)

    @abstractmethod
    def _solve(self, problem: QPProblem, setup: bool, settings: Mapping[str, Any]) -> RawResult:
        """Solve ``problem`` with ``settings``; ``setup`` is true when the solver object must be (re)built."""

    def solve(self, problem: QPProblem) -> QPSolution:
        """Solve ``problem`` and check the result against :attr:`tolerance` (retrying once, see above).

        Never raises for a backend failure: library exceptions become
        ``QPStatus.ERROR`` with the exception text as status.
        """
        settings = self.settings_for(problem)
        sol = self._attempt(problem, settings)
        retry_on: set[QPStatus] = {QPStatus.INACCURATE} if problem.m else {QPStatus.INACCURATE, QPStatus.MAX_ITERATIONS}
        if self.retry_on_error:
            retry_on.add(QPStatus.ERROR)
        if sol.found or not self.retry_settings or sol.kind not in retry_on:
            return sol
        again = self._attempt(problem, {**settings, **self.retry_settings})
        return QPSolution(
            again.x, again.found, again.kind, f"{again.status} (retry after: {sol.status})", self.name,
            sol.iterations + again.iterations, sol.solve_time_s + again.solve_time_s,
            again.bound_violation, again.equality_residual,
        )  # fmt: skip

    def _attempt(self, problem: QPProblem, settings: Mapping[str, Any]) -> QPSolution:
        structure = problem.structure
        setup = structure != self._structure
        t0 = time.perf_counter()
        try:
            raw = self._solve(problem, setup, settings)
        except Exception as e:  # any library failure becomes a reported status
            self._structure = None
            nan = np.full(problem.n, np.nan)
            status = f"{type(e).__name__}: {e}"
            return QPSolution(
                nan, False, QPStatus.ERROR, status, self.name, 0, time.perf_counter() - t0, np.nan, np.nan
            )
        elapsed = time.perf_counter() - t0
        self._structure = structure
        return self._checked(problem, raw, elapsed)

    def _checked(self, problem: QPProblem, raw: RawResult, elapsed: float) -> QPSolution:
        if not isinstance(raw, RawResult) or not isinstance(raw.kind, QPStatus):  # a broken adapter
            return QPSolution(
                np.full(problem.n, np.nan), False, QPStatus.ERROR,
                f"adapter returned {_short(raw)}, not a RawResult with a QPStatus", self.name, 0, elapsed,
                np.nan, np.nan,
            )  # fmt: skip
        try:
            x = raw.x if isinstance(raw.x, np.ndarray) and raw.x.dtype == np.float64 else np.asarray(raw.x, dtype=float)
        except (TypeError, ValueError):
            x = np.empty(0)
        if x.shape != (problem.n,):
            return QPSolution(
                np.full(problem.n, np.nan), False, QPStatus.ERROR, f"{raw.status} (no solution vector)",
                self.name, raw.iterations, elapsed, np.nan, np.nan,
            )  # fmt: skip
        if not np.isfinite(x).all():
            kind: QPStatus = QPStatus.ERROR if raw.kind is QPStatus.SOLVED else raw.kind
            status = f"{raw.status} (non-finite solution)" if raw.kind is QPStatus.SOLVED else raw.status
            return QPSolution(x, False, kind, status, self.name, raw.iterations, elapsed, np.nan, np.nan)
        violation = problem.bound_violation(x)
        residual = problem.equality_residual(x)
        kind = raw.kind
        status = raw.status
        if kind is QPStatus.SOLVED:
            b_tol = self.tolerance * problem.scale
            if violation > b_tol:
                kind, status = QPStatus.INACCURATE, f"{raw.status} (bound violated by {violation:.3g} > {b_tol:.3g})"
            elif residual > self.tolerance:  # the scale is >= 1: only then is it worth computing
                e_tol = self.tolerance * problem.equality_scale(x)
                if residual > e_tol:
                    kind = QPStatus.INACCURATE
                    status = f"{raw.status} (equality residual {residual:.3g} > {e_tol:.3g})"
        return QPSolution(
            x, kind is QPStatus.SOLVED, kind, status, self.name, raw.iterations, elapsed, violation, residual
        )


def _short(value: Any, limit: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


@dataclass(frozen=True)
class BackendInfo:
    """A supported backend: how to load it and what it needs.

    Attributes:
        name: Backend name.
        load: Returns the backend class (imports the adapter module lazily).
        requires: Import names that must be installed.
        install: Shell command that installs what is missing.
        summary: One line for help texts and docs.
    """

    name: str
    load: Callable[[], type[QPBackend]]
    requires: tuple[str, ...]
    install: str
    summary: str

    def installed(self) -> bool:
        """Whether every required module can be imported."""
        return all(importlib.util.find_spec(m) is not None for m in self.requires)


def _loader(module: str, cls: str) -> Callable[[], type[QPBackend]]:
    def load() -> type[QPBackend]:
        klass: type[QPBackend] = getattr(importlib.import_module(f"ckik_qp.qp.backends.{module}"), cls)
        return klass

    return load


#: The supported backends (in the order of listings and of ``ckik bench``).
BACKENDS: dict[str, BackendInfo] = {
    "daqp": BackendInfo(
        "daqp", _loader("daqp", "DAQPBackend"), ("daqp",), "pip install 'ckik-qp[backends]'",
        "DAQP dual active-set solver, daqp.Model kept and warm-started",
    ),
    "activeset": BackendInfo(
        "activeset", _loader("activeset", "ActiveSetBackend"), ("numpy",), "pip install numba  # optional, for speed",
        "the project's dense primal active set (ckik_qp.qp.activeset), numba-compiled, warm-started working set",
    ),
    "proxqp": BackendInfo(
        "proxqp", _loader("proxqp", "ProxQPBackend"), ("proxsuite",), "pip install proxsuite",
        "ProxSuite ProxQP dense solver with native box constraints, kept and warm-started",
    ),
    "osqp": BackendInfo(
        "osqp", _loader("osqp", "OSQPBackend"), ("osqp", "scipy"), "pip install osqp",
        "OSQP (ADMM) with update(), warm start, tight eps and polishing",
    ),
    "quadprog": BackendInfo(
        "quadprog",
        _loader("quadprog", "QuadprogBackend"),
        ("qpsolvers", "quadprog"),
        "pip install 'ckik-qp[backends]'",
        "Goldfarb-Idnani active set through qpsolvers (rebuilt per call)",
    ),
    "clarabel": BackendInfo(
        "clarabel", _loader("clarabel", "ClarabelBackend"), ("qpsolvers", "clarabel", "scipy"),
        "pip install 'ckik-qp[backends]'", "Clarabel interior point through qpsolvers (rebuilt per call)",
    ),
    "cvxpy": BackendInfo(
        "cvxpy", _loader("cvxpy", "CvxpyBackend"), ("cvxpy", "clarabel"), "pip install cvxpy clarabel",
        "reference: the least-squares form written in cvxpy with Parameters, compiled once, Clarabel",
    ),
}  # fmt: skip

#: Backend used when none is named: the project's own primal active set (exact bounds, warm-started working
#: sets, 1-2 subproblem solves per level on Table III, no level-2 fallback there); with it the HQP step runs
#: fused in one compiled kernel, ~10x faster per iteration than DAQP through the generic layer (docs/hqp.md).
DEFAULT_BACKEND = "activeset"


def supported_backends() -> list[str]:
    """Every backend name ckik-qp has an adapter for."""
    return list(BACKENDS)


def installed_backends() -> list[str]:
    """The supported backends whose libraries are installed."""
    return [name for name, info in BACKENDS.items() if info.installed()]


def semidefinite_backends() -> list[str]:
    """The installed backends that accept a positive semi-definite Hessian.

    Those without :attr:`QPBackend.needs_definite_hessian`.
    """
    return [name for name in installed_backends() if not backend_class(name).needs_definite_hessian]


def check_backend(name: Any, field: str = "backend") -> str:
    """Return ``name`` if it is a supported, installed backend.

    Raises:
        UnknownName: listing the installed backends and how to install a
            missing supported one.
    """
    installed = installed_backends()
    if isinstance(name, str) and name in installed:
        return name
    missing = [n for n in BACKENDS if n not in installed]
    if isinstance(name, str) and name in BACKENDS:
        hint = f"{name!r} is supported but not installed: {BACKENDS[name].install}"
    elif missing:
        hint = "installed backends; also supported once installed: " + ", ".join(
            f"{n} ({BACKENDS[n].install})" for n in missing
        )
    else:
        hint = "installed backends"
    raise UnknownName(field, name, installed, hint)


def backend_class(name: Any, field: str = "backend") -> type[QPBackend]:
    """The adapter class of an installed backend (imports it)."""
    return BACKENDS[check_backend(name, field)].load()


def create_backend(name: Any, field: str = "backend", **settings: Any) -> QPBackend:
    """A new backend instance (its own solver object) with optional setting overrides."""
    return backend_class(name, field)(**settings)
