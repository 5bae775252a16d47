"""The two drivers of the IK loop and the set-up they share.

:func:`run_trials` runs ``B`` independent trials (one robot, one strategy
configuration, one set of loop settings; each trial its own start and targets)
to their ends and fills a :class:`~ckik_qp.ik.rules.Trials` (and, when asked, a
:class:`~ckik_qp.ik.rules.History`). It picks one of two drivers:

* **the compiled loop** (:data:`LOOP`) when the strategy declares a
  compiled step (:meth:`~ckik_qp.ik.strategy.Strategy.compiled_step`): one
  compiled call for the whole batch, which receives the step as a first-class
  function (a numba ``FunctionType`` argument, so the loop is compiled once and
  cached for every strategy) and calls it once per iteration;
* **the Python loop** (:func:`run_python`) otherwise: per iteration it builds
  the :class:`~ckik_qp.ik.strategy.StepProblem`, calls
  :meth:`~ckik_qp.ik.strategy.Strategy.compute` and checks the :class:`Step`.

Both apply the same compiled rules (:mod:`ckik_qp.ik.rules`), so the outcome of
a trial is the same, bit for bit, in a batch of one and in a batch of thousands,
and for a strategy's compiled step and its ``compute`` when both do the same
arithmetic (the conformance tests check every registered strategy).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any, cast

import numpy as np

from ckik_qp.compiled.jit import HAVE_NUMBA, is_cached, njit
from ckik_qp.compiled.precompile import Compilable
from ckik_qp.compiled.workspace import workspace
from ckik_qp.exceptions import InvalidInput, QPError
from ckik_qp.ik import rules
from ckik_qp.ik.compiled_step import STATUS, CompiledStep, step_signature
from ckik_qp.ik.rules import (
    Constants,
    History,
    Limits,
    Scratch,
    Trials,
    advance_trial,
    evaluate_trial,
    new_scratch,
)
from ckik_qp.ik.settings import LoopSettings, ThetaBoundary
from ckik_qp.ik.strategy import Step, StepProblem, Strategy
from ckik_qp.model.robot import Robot, one_segment
from ckik_qp.model.task import TwistMode
from ckik_qp.validation import BoolArray, FloatArray

_F64 = np.dtype(float)
_NO_HELD = np.zeros(0, bool)


def step_limits(robot: Robot, settings: LoopSettings) -> tuple[FloatArray, BoolArray]:
    """Lower limits the strategies see, and the mask of reflectable ``theta`` entries.

    With ``theta_boundary = "limit"`` these are the robot's limits and no entry is
    reflectable. With ``"reflect"``, every ``theta_t`` whose lower limit is 0 gets
    the lower limit ``-theta_t,max`` and is marked reflectable.
    """
    lower = robot.lower.copy()
    mask = np.zeros(robot.n, bool)
    if settings.theta_boundary is ThetaBoundary.REFLECT:
        for t in range(robot.n_segments):
            i = 2 + 2 * t
            if robot.lower[i] == 0.0:
                lower[i] = -robot.upper[i]
                mask[i] = True
    return lower, mask


def malformed_step(step: object, n: int) -> str | None:
    """Why ``step`` is not a usable :class:`~ckik_qp.ik.strategy.Step` for ``n`` variables, or ``None``.

    A strategy must return a ``Step`` whose ``qd`` is a real ``(n,)`` array and
    whose ``held`` is ``None`` or an ``(n,)`` array. The loop ends a run whose
    strategy returns anything else with ``non_finite`` and this text as the
    status (instead of failing deep inside the update).
    """
    if not isinstance(step, Step):
        return f"strategy returned {type(step).__name__}, not a Step"
    qd = step.qd
    if not isinstance(qd, np.ndarray) or qd.dtype.kind not in "fi":
        return f"strategy returned a velocity of type {type(qd).__name__}, not a real array"
    if qd.shape != (n,):
        return f"strategy returned a velocity of shape {qd.shape}, not ({n},)"
    held = step.held
    if held is not None and (not isinstance(held, np.ndarray) or held.shape != (n,)):
        return f"strategy returned a held mask of shape {np.shape(held)}, not ({n},)"
    return None


@dataclass(frozen=True)
class Setup:
    """The structures of one call of :func:`run_trials`."""

    constants: Constants
    limits: Limits
    trials: Trials
    history: History


def make_setup(
    robot: Robot,
    cfg: LoopSettings,
    starts: FloatArray,
    target_positions: FloatArray,
    target_rotations: FloatArray,
    state_entries: int,
    *,
    follow: bool,
    record: bool,
) -> Setup:
    """Allocate the run structures of ``B = len(starts)`` trials.

    Args:
        robot: The manipulator.
        cfg: Loop settings.
        starts: ``(B, n)`` validated start configurations.
        target_positions: ``(B, K, 3)`` target positions, mm.
        target_rotations: ``(B, K, 3, 3)`` target rotations.
        state_entries: Entries of each trial's step state.
        follow: Follow the ``K`` targets, one update each (``K - 1`` updates).
        record: Keep the per-iteration history.
    """
    B, n = starts.shape
    last = target_positions.shape[1] - 1 if follow else cfg.max_iterations
    lower, reflectable = step_limits(robot, cfg)
    constants = Constants(
        float(cfg.dt),
        float(cfg.v_lim),
        float(cfg.w_lim),
        float(cfg.position_tolerance),
        float(cfg.orientation_tolerance),
        float(cfg.stall_step),
        int(last),
        0 if follow else int(cfg.stall_iterations),
        cfg.twist is TwistMode.SATURATED,
        bool(follow),
        bool(reflectable.any()),
        bool(record),
    )
    limits = Limits(
        np.array(robot.lengths, dtype=float),
        np.array(robot.offsets, dtype=float),
        np.ascontiguousarray(lower, dtype=float),
        np.array(robot.upper, dtype=float),
        np.array(robot.qd_max, dtype=float),
        np.array(reflectable, dtype=bool),
    )
    trials = Trials(
        np.array(starts, dtype=float),
        np.ascontiguousarray(target_positions, dtype=float),
        np.ascontiguousarray(target_rotations, dtype=float),
        np.full(B, rules.RUNNING, np.int64),
        np.zeros(B, np.int64),
        np.zeros(B),
        np.zeros(B),
        np.full(B, np.inf),
        np.zeros(B),
        np.zeros(B, np.int64),
        np.zeros(B),
        np.zeros(B, np.int64),
        np.zeros(B, np.int64),
        np.zeros((B, state_entries)),
    )
    rows = last if record else 0
    history = History(
        np.zeros((B, rows + 1, n)),
        np.zeros((B, rows + 1)),
        np.zeros((B, rows + 1)),
        np.zeros((B, rows, n), bool),
        np.zeros((B, rows, n), bool),
        np.ones((B, rows)),
    )
    return Setup(constants, limits, trials, history)


# ----------------------------------------------------------------- the compiled loop
def _compiled_loop_py(
    step: Callable[..., float],
    params: FloatArray,
    c: Constants,
    lim: Limits,
    tr: Trials,
    hist: History,
    step_ws: FloatArray,
    model_ws: FloatArray,
) -> None:
    """Run every trial of ``tr`` whose outcome is still ``RUNNING`` to its end with the compiled ``step``."""
    B, n = tr.q.shape
    sc = new_scratch(n, model_ws)
    qd = np.empty(n)
    held = np.empty(n, np.bool_)
    v = sc.twist[0:3]
    w = sc.twist[3:6]
    for b in range(B):
        if tr.outcome[b] != rules.RUNNING:
            continue
        state = tr.step_state[b]
        code = evaluate_trial(c, lim, tr, hist, sc, b)
        while code == rules.RUNNING:
            scale = step(tr.q[b], sc.J, v, w, lim.lower, lim.upper, lim.qd_max, c.dt, params, state, step_ws, qd, held)
            if state[STATUS] < 0.0:  # the step failed: no update
                code = rules.STEP_FAILED
                break
            code = advance_trial(c, lim, tr, hist, sc, b, qd, held, True, scale)
        tr.outcome[b] = code


class LoopKernel:
    """The compiled loop: one machine-code loop for every strategy, compiled (or loaded) on first use.

    Its signature is explicit, with the step as a ``FunctionType`` argument, so
    one cached loop serves every strategy and every process. It is
    :class:`~ckik_qp.compiled.precompile.Compilable`, under the name
    ``ckik_qp.ik.engine:LOOP``.
    """

    name = "ckik_qp.ik.engine:LOOP"

    def __init__(self) -> None:
        self._function: Callable[..., None] | None = None

    @property
    def python(self) -> Callable[..., None]:
        """The Python function numba compiles (:func:`_compiled_loop_py`)."""
        return _compiled_loop_py

    @staticmethod
    def signature() -> Any:
        """The numba signature: the step, its parameters, the run structures and two workspaces."""
        import numba
        from numba import types

        # The types of the run structures do not depend on their sizes: a one-trial set-up gives them.
        s = make_setup(
            one_segment(),
            LoopSettings(),
            np.zeros((1, 4)),
            np.zeros((1, 1, 3)),
            np.zeros((1, 1, 3, 3)),
            1,
            follow=False,
            record=False,
        )
        return types.void(
            types.FunctionType(step_signature()),
            types.float64[::1],
            numba.typeof(s.constants),
            numba.typeof(s.limits),
            numba.typeof(s.trials),
            numba.typeof(s.history),
            types.float64[::1],
            types.float64[::1],
        )

    @property
    def function(self) -> Callable[..., None]:
        """The compiled loop (:func:`_compiled_loop_py` itself without numba)."""
        if self._function is None:
            self._function = njit(_compiled_loop_py, signature=self.signature()) if HAVE_NUMBA else _compiled_loop_py
        return self._function

    def is_cached(self) -> bool:
        """Whether the compiled-code cache holds the loop."""
        return self._function is not None or is_cached(_compiled_loop_py, self.signature())

    def compile(self) -> None:
        """Compile the loop now, or load it from the cache."""
        self.function  # noqa: B018 - the property compiles on first access


#: The compiled loop of this process.
LOOP = LoopKernel()


def kernels_of(strategies: Iterable[Strategy], *, lanes: bool = False) -> list[Compilable]:
    """The compiled code that runs of ``strategies`` use: the loop and each compiled step.

    A strategy without a compiled step runs in the Python loop and adds nothing.
    Hand the list to :func:`ckik_qp.compiled.precompile.precompile` to compile it
    all at once, in parallel, before the first run.

    Args:
        strategies: The strategies of the runs.
        lanes: Also the lanes engine and each step's lane kernel (:func:`lane_kernel_of`), for batches of at
            least :data:`LANES_MIN_TRIALS` trials (sweeps, benchmarks). They take
            about twice as long to compile as everything else together, so a
            command whose runs have one trial each leaves them out.
    """
    kernels: dict[str, Compilable] = {}
    for strategy in strategies:
        step = strategy.compiled_step()
        if step is not None:
            kernels.setdefault(LOOP.name, LOOP)
            kernels.setdefault(step.kernel.name, step.kernel)
            if lanes:
                from ckik_qp.ik.lanes import LANES

                kernels.setdefault(LANES.name, LANES)
                lane_kernel = lane_kernel_of(step)
                kernels.setdefault(lane_kernel.name, lane_kernel)
    return list(kernels.values())


def lane_kernel_of(step: CompiledStep) -> Any:
    """The lane kernel the lanes engine runs ``step`` with: its own, else
    :data:`~ckik_qp.ik.lanes.defer_all` (its scalar step, lane by lane)."""
    from ckik_qp.ik import lanes

    return step.lanes if step.lanes is not None else lanes.defer_all


def lanes_runner(setup: Setup, step: CompiledStep) -> Callable[[], list[str]]:
    """:func:`compiled_runner` for the lanes engine (:mod:`ckik_qp.ik.lanes`) and :func:`lane_kernel_of` ``step``."""
    from ckik_qp.ik import lanes

    kernel = step.kernel
    engine = lanes.LANES.function
    function = lane_kernel_of(step).function
    scalar = kernel.function
    params = step.parameter_array()
    S, I, H = lanes.lanes_arrays()
    step_ws = np.empty(kernel.workspace_entries(lanes.N))

    def run() -> list[str]:
        engine(function, scalar, params, setup.constants, setup.limits, setup.trials, S, I, H, step_ws)
        return [kernel.status_text(state) for state in setup.trials.step_state]

    return run


def uses_lanes(robot: Robot, step: CompiledStep | None, state_entries: int, *, follow: bool, record: bool) -> bool:
    """Whether a run of ``step`` can go to the lanes engine: the step is compiled and the engine
    supports the robot and the run (:func:`ckik_qp.ik.lanes.supports`)."""
    if step is None or not HAVE_NUMBA:
        return False
    from ckik_qp.ik import lanes

    return lanes.supports(robot.n_segments, state_entries, follow=follow, record=record)


def compiled_runner(setup: Setup, step: CompiledStep) -> Callable[[], list[str]]:
    """Compile (or load) the loop and ``step`` now; returns the call that runs every trial with them.

    The call returns each trial's status text. Loading compiled code is kept out
    of the call, so timing it times the run alone.
    """
    n = setup.trials.q.shape[1]
    kernel = step.kernel
    loop = LOOP.function
    function = kernel.function
    params = step.parameter_array()
    step_ws, model_ws = np.empty(kernel.workspace_entries(n)), workspace(n)

    def run() -> list[str]:
        loop(function, params, setup.constants, setup.limits, setup.trials, setup.history, step_ws, model_ws)
        return [kernel.status_text(state) for state in setup.trials.step_state]

    return run


# ----------------------------------------------------------------- the Python loop
def step_arrays(step: object, n: int) -> tuple[FloatArray, BoolArray] | str:
    """``(qd, held)`` of a strategy's step as :func:`~ckik_qp.ik.rules.advance_trial` takes them, or why
    it is malformed. ``held`` is a zero-length array when the step holds nothing; velocities of another
    real dtype are converted to float (exactly; the update would convert them entry by entry)."""
    if type(step) is Step:
        qd, held = step.qd, step.held
        if type(qd) is np.ndarray and qd.dtype is _F64 and qd.shape == (n,):
            if held is None:
                return qd, _NO_HELD
            if type(held) is np.ndarray and held.dtype == np.bool_ and held.shape == (n,):
                return qd, held
    bad = malformed_step(step, n)
    if bad is not None:
        return bad
    step = cast(Step, step)  # malformed_step checked it
    return (
        np.ascontiguousarray(step.qd, dtype=float),
        _NO_HELD if step.held is None else np.ascontiguousarray(step.held, dtype=bool),
    )


def _python_trial(robot: Robot, strategy: Strategy, setup: Setup, b: int, model_ws: FloatArray) -> str:
    """Run trial ``b`` with ``strategy.compute``; returns its status text.

    Every iteration gets arrays of its own (a strategy may keep references to its
    problem's). A :class:`~ckik_qp.exceptions.QPError` ends the trial with
    ``STEP_FAILED`` and the backend's status; a ``LinAlgError`` or
    ``FloatingPointError``, or a malformed :class:`Step`, with ``NON_FINITE``.
    Any other exception is a bug in the strategy and propagates.
    """
    c, lim, tr, hist = setup.constants, setup.limits, setup.trials, setup.history
    n = robot.n
    sc = new_scratch(n, model_ws)
    strategy.reset(robot)
    status = "ok"
    code = evaluate_trial(c, lim, tr, hist, sc, b)
    while code == rules.RUNNING:
        problem = StepProblem(
            tr.q[b].copy(), sc.J, sc.twist[:3], sc.twist[3:], lim.lower, lim.upper, lim.qd_max, c.dt, robot.prismatic
        )
        try:
            step = strategy.compute(problem)
        except QPError as e:
            code, status = rules.STEP_FAILED, e.record_status
            break
        except (np.linalg.LinAlgError, FloatingPointError) as e:
            code, status = rules.NON_FINITE, f"{type(e).__name__}: {e}"
            break
        arrays = step_arrays(step, n)
        if isinstance(arrays, str):
            code, status = rules.NON_FINITE, arrays
            break
        status = step.status
        qd, held = arrays
        sc = Scratch(np.empty((6, n)), np.empty(6), sc.q_new, sc.clipped, model_ws)  # fresh J and twist
        code = advance_trial(c, lim, tr, hist, sc, b, qd, held, held.shape[0] > 0, float(step.scale))
    tr.outcome[b] = code
    return status


def run_python(
    robot: Robot, make_strategy: Callable[[], Strategy], setup: Setup, *, isolate: bool = False
) -> tuple[list[str], list[str | None]]:
    """Run every trial with a fresh ``make_strategy()`` through ``compute``.

    Returns the status texts and, per trial, ``None`` or the exception that a
    strategy raised (``"Type: message"``, only with ``isolate``: the trial ends
    with outcome :data:`~ckik_qp.ik.rules.RAISED` and the others still run;
    without ``isolate`` the exception propagates).
    """
    model_ws = workspace(robot.n)
    status: list[str] = []
    errors: list[str | None] = []
    for b in range(setup.trials.q.shape[0]):
        try:
            status.append(_python_trial(robot, make_strategy(), setup, b, model_ws))
            errors.append(None)
        except Exception as e:
            if not isolate:
                raise
            setup.trials.outcome[b] = rules.RAISED
            text = str(e)
            status.append(f"{type(e).__name__}: {text}" if text else type(e).__name__)
            errors.append(status[-1])
    return status, errors


@dataclass(frozen=True)
class Outcome:
    """What :func:`run_trials` returns besides the filled structures."""

    setup: Setup
    status: list[str]
    errors: list[str | None]
    wall_time_s: float
    compiled: bool
    #: The driver that ran: ``"lanes"``, ``"loop"`` (the compiled loop) or ``"python"``.
    engine: str = "loop"


#: Values of ``run_trials(engine=...)``.
ENGINES = ("auto", "loop", "lanes")
#: Trials a run needs before ``engine="auto"`` takes the lanes engine. Either engine finishes a run of a
#: few trials in milliseconds, while compiling the lanes kernels into an empty cache takes tens of seconds.
LANES_MIN_TRIALS = 8


def run_trials(
    robot: Robot,
    make_strategy: Callable[[], Strategy],
    starts: FloatArray,
    target_positions: FloatArray,
    target_rotations: FloatArray,
    cfg: LoopSettings,
    *,
    follow: bool = False,
    record: bool = False,
    compiled: bool = True,
    first: Strategy | None = None,
    isolate: bool = False,
    engine: str = "auto",
) -> Outcome:
    """Run the trials ``(starts[b], targets[b])`` to their ends.

    Args:
        robot: The manipulator.
        make_strategy: Returns a fresh strategy (one per trial on the Python path).
        starts: ``(B, n)`` validated start configurations.
        target_positions: ``(B, K, 3)`` targets, mm (``K = 1`` unless ``follow``).
        target_rotations: ``(B, K, 3, 3)`` target rotations.
        cfg: Loop settings.
        follow: One update per target, never stopping at the thresholds.
        record: Keep the per-iteration history.
        compiled: Use the strategy's compiled step when it has one.
        first: A strategy already made (its compiled step decides the driver; it
            also runs the first trial on the Python path).
        isolate: On the Python path, a trial whose strategy raises ends with
            :data:`~ckik_qp.ik.rules.RAISED` and the others still run (else the
            exception propagates).
        engine: For a compiled step: ``"auto"`` (the lanes engine of :mod:`ckik_qp.ik.lanes`
            when the engine supports the run and there are at least :data:`LANES_MIN_TRIALS`
            trials, else the compiled loop), ``"loop"`` (always the compiled loop) or
            ``"lanes"`` (the lanes engine whenever it supports the run). A step without a
            lane kernel of its own runs there lane by lane (:func:`lane_kernel_of`). Both
            engines give the same bits; which one ran is :attr:`Outcome.engine`.

    Raises:
        InvalidInput: ``engine`` is not one of :data:`ENGINES`.
    """
    if engine not in ENGINES:
        raise InvalidInput("engine", engine, f"one of {', '.join(ENGINES)}")
    strategy = first if first is not None else make_strategy()
    step = strategy.compiled_step() if compiled else None
    entries = step.kernel.state_entries(robot.n) if step is not None else 1
    setup = make_setup(robot, cfg, starts, target_positions, target_rotations, entries, follow=follow, record=record)
    made = [strategy]

    def fresh() -> Strategy:
        return made.pop() if made else make_strategy()

    enough = engine == "lanes" or (engine == "auto" and starts.shape[0] >= LANES_MIN_TRIALS)
    lanes = enough and uses_lanes(robot, step, entries, follow=follow, record=record)
    run = None
    if step is not None:
        run = lanes_runner(setup, step) if lanes else compiled_runner(setup, step)
    t0 = time.perf_counter()
    if run is not None:
        status = run()
        errors: list[str | None] = [None] * len(status)
    else:
        status, errors = run_python(robot, fresh, setup, isolate=isolate)
    wall = time.perf_counter() - t0
    name = "python" if step is None else ("lanes" if lanes else "loop")
    return Outcome(setup, status, errors, wall, step is not None, name)
