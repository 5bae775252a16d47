"""Benchmarks of the IK loop: per-iteration latency, batched throughput, scaling.

Figures are medians of repeated measurements on the machine that runs them; no
test asserts them. The *baseline* is a straightforward numpy implementation of
one iteration (FK + Jacobian + pose error + twist + step) written here, inside the
benchmark, independently of the project's kernels: it is what a careful first
implementation looks like, and the ratio says what the fast paths buy.
"""

from __future__ import annotations

import math
import statistics
import time
import tracemalloc
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

import solvers
from ckik_qp import LoopSettings, Robot, Segment, Target, paper, solve
from ckik_qp.ik.batch import solve_batch
from ckik_qp.validation import FloatArray

TABLE3 = (
    ([62.7827, 0.4484, 1.4036, 1.9846, 2.0943, -1.0885], [74.0130, 0.0147, 1.0412, 1.4377, 2.0389, 1.7679]),
    ([29.0030, -1.0068, 1.3054, -1.3332, 2.0943, -1.5215], [41.8520, -1.0461, 1.5276, -1.3863, 2.0940, -1.5534]),
)


@dataclass(frozen=True)
class LatencyRow:
    """Per-iteration latency of one strategy on one path."""

    strategy: str
    path: str  # "ckik" (the project's loop) or "baseline" (numpy written in this module)
    us_per_iteration: float
    iterations: int


@dataclass(frozen=True)
class BatchRow:
    """Per-trial-iteration time of the batched engine."""

    strategy: str
    robot: str
    segments: int
    batch: int
    us_per_trial_iteration: float
    trial_iterations: int
    compiled: bool
    #: Peak memory Python's allocators (numpy's included) held during one more call, MiB (``tracemalloc``).
    peak_mb: float
    #: The driver that ran (:attr:`ckik_qp.ik.batch.BatchResult.engine`): ``"loop"`` (the compiled loop),
    #: ``"lanes"`` (trials in SIMD lanes) or ``"python"``.
    engine: str = "loop"

    @property
    def label(self) -> str:
        """The row's name in tables and figures: the strategy, ``-lanes`` appended for the lanes engine."""
        return f"{self.strategy}-lanes" if self.engine == "lanes" else self.strategy


# ----------------------------------------------------------------- the baseline
def _rz(a: float) -> FloatArray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _skew(p: FloatArray) -> FloatArray:
    return np.array([[0.0, -p[2], p[1]], [p[2], 0.0, -p[0]], [-p[1], p[0], 0.0]])


def baseline_fk_jacobian(robot: Robot, q: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """FK and world Jacobian with plain numpy (eqs. 14-19), one segment at a time."""
    R = _rz(q[1])
    p = np.array([0.0, 0.0, q[0]])
    cols_w: list[FloatArray] = [np.zeros(3), np.array([0.0, 0.0, 1.0])]
    cols_v: list[FloatArray] = [np.array([0.0, 0.0, 1.0]), np.zeros(3)]
    points: list[FloatArray] = [np.zeros(3), np.zeros(3)]
    for t, seg in enumerate(robot.segments):
        th, de, L = q[2 + 2 * t], q[3 + 2 * t], seg.length
        th_ = th if abs(th) > 1e-9 else 1e-9  # the naive guard a first implementation uses
        cd, sd, c, s = math.cos(de), math.sin(de), math.cos(th_), math.sin(th_)
        pl = L / th_ * np.array([cd * (1 - c), sd * (c - 1), s])
        dpt = L * np.array(
            [cd * ((c - 1) / th_**2 + s / th_), sd * ((1 - c) / th_**2 - s / th_), -s / th_**2 + c / th_]
        )
        dpd = L * np.array([sd * (c - 1) / th_, cd * (c - 1) / th_, 0.0])
        wt = np.array([sd, cd, 0.0])
        wd = np.array([cd * s, -sd * s, c - 1])
        n = wt
        K = _skew(n)
        Rl = np.eye(3) + s * K + (1 - c) * K @ K
        p_end = p + R @ pl
        cols_w += [R @ wt, R @ wd]
        cols_v += [R @ dpt, R @ dpd]
        points += [p_end, p_end]
        R = R @ Rl
        off = robot.stems[t] if t < len(robot.stems) else robot.gripper
        p = p_end + off * R[:, 2]
    J = np.zeros((6, robot.n))
    for i in range(robot.n):
        J[:3, i] = cols_v[i] + np.cross(cols_w[i], p - points[i])
        J[3:, i] = cols_w[i]
    return p, R, J


def baseline_twist(p: FloatArray, R: FloatArray, target: Target, s: LoopSettings) -> tuple[FloatArray, float, float]:
    """Pose error (eq. 4) and the saturated twist (eq. 5), plain numpy."""
    dp = target.position - p
    E = target.rotation @ R.T
    angle = math.acos(max(-1.0, min(1.0, (np.trace(E) - 1) / 2)))
    axis = np.array([E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]])
    nrm = np.linalg.norm(axis)
    axis = axis / nrm if nrm > 0 else np.zeros(3)
    ep = float(np.linalg.norm(dp))
    v = dp / ep * min(s.v_lim, ep / s.dt) if ep > 0 else np.zeros(3)
    w = axis * min(s.w_lim, angle / s.dt)
    return np.concatenate([v, w]), ep, angle


def _dls(J: FloatArray, x: FloatArray, lam: float) -> FloatArray:
    return np.asarray(J.T @ np.linalg.solve(J @ J.T + lam * np.eye(J.shape[0]), x))


def baseline_crmrc(robot: Robot, q: FloatArray, J: FloatArray, x: FloatArray, s: LoopSettings) -> FloatArray:
    qd = _dls(J, x, s.damping)
    scale = min(1.0, float(np.min(robot.qd_max / np.maximum(np.abs(qd), 1e-300))))
    return np.clip(q + s.dt * scale * qd, robot.lower, robot.upper)


def baseline_drm(robot: Robot, q: FloatArray, J: FloatArray, x: FloatArray, s: LoopSettings) -> FloatArray:
    free = np.ones(robot.n, bool)
    while True:
        qd = np.zeros(robot.n)
        if not free.any():
            return q
        Jr = J[:, free]
        if free.sum() < 6:
            Jv, Jw = Jr[:3], Jr[3:]
            Jv_p = Jv.T @ np.linalg.inv(Jv @ Jv.T + s.damping * np.eye(3))
            q1 = Jv_p @ x[:3]
            M = Jw @ (np.eye(Jr.shape[1]) - Jv_p @ Jv)
            qd[free] = q1 + _dls(M, x[3:] - Jw @ q1, s.damping)
        else:
            qd[free] = _dls(Jr, x, s.damping)
        qd *= min(1.0, float(np.min(robot.qd_max / np.maximum(np.abs(qd), 1e-300))))
        nxt = q + s.dt * qd
        out = free & ((nxt > robot.upper) | (nxt < robot.lower))
        if not out.any():
            return nxt
        free &= ~out


def baseline_hqp(robot: Robot, q: FloatArray, J: FloatArray, x: FloatArray, s: LoopSettings) -> FloatArray:
    """Two levels through ``qpsolvers.solve_qp`` (daqp), no solver reuse."""
    import qpsolvers

    lo = np.maximum(-robot.qd_max, (robot.lower - q) / s.dt)
    hi = np.minimum(robot.qd_max, (robot.upper - q) / s.dt)
    Jv, Jw = J[:3], J[3:]
    n = robot.n
    q1 = qpsolvers.solve_qp(Jv.T @ Jv + 1e-9 * np.eye(n), -Jv.T @ x[:3], lb=lo, ub=hi, solver="daqp")
    if q1 is None:
        return q
    q1 = np.clip(q1, lo, hi)
    q2 = qpsolvers.solve_qp(
        Jw.T @ Jw + s.damping * np.eye(n), -Jw.T @ x[3:], A=Jv, b=Jv @ q1, lb=lo, ub=hi, solver="daqp"
    )
    qd = q1 if q2 is None else np.clip(q2, lo, hi)
    return np.clip(q + s.dt * qd, robot.lower, robot.upper)


BASELINES: dict[str, Callable[[Robot, FloatArray, FloatArray, FloatArray, LoopSettings], FloatArray]] = {
    "crmrc": baseline_crmrc,
    "drm": baseline_drm,
    "hqp": baseline_hqp,
}


def baseline_latency(name: str, iterations: int = 2000, repeats: int = 3) -> LatencyRow:
    """Median per-iteration time of the baseline loop on Table III #1."""
    robot, s = paper(), LoopSettings()
    target = Target.from_configuration(robot, TABLE3[0][1])
    step = BASELINES[name]
    times = []
    for _ in range(repeats):
        q = np.array(TABLE3[0][0])
        t0 = time.perf_counter()
        for _ in range(iterations):
            p, R, J = baseline_fk_jacobian(robot, q)
            x, ep, er = baseline_twist(p, R, target, s)
            if ep < s.position_tolerance and er < s.orientation_tolerance:
                break
            q = step(robot, q, J, x, s)
        times.append((time.perf_counter() - t0) / iterations * 1e6)
    return LatencyRow(name, "baseline", statistics.median(times), iterations)


def ckik_latency(spec: str | dict[str, object], repeats: int = 3) -> LatencyRow:
    """Median per-iteration time of the project's loop over both Table III cases."""
    robot = paper()
    per_run = []
    total = 0
    build = {k: v for k, v in spec.items() if k != "label"} if isinstance(spec, dict) else spec
    s = solvers.create(build).loop_settings()  # the strategy's own loop (its loop_defaults)
    for _ in range(repeats):
        wall, its = 0.0, 0
        for start, goal in TABLE3:
            res = solve(robot, solvers.create(build), start, Target.from_configuration(robot, goal), s)
            wall += res.wall_time_s
            its += res.iterations
        per_run.append(wall / max(its, 1) * 1e6)
        total = its
    label = spec if isinstance(spec, str) else str(spec.get("label") or spec.get("name"))
    return LatencyRow(label, "ckik", statistics.median(per_run), total)


# ----------------------------------------------------------------- batched
def chain_robot(segments: int) -> Robot:
    """An N-segment robot for scaling studies (50 mm segments, 20 mm stems)."""
    return Robot(
        segments=tuple(Segment(50.0, (0.0, 2 * math.pi / 3)) for _ in range(segments)),
        stems=(20.0,) * (segments - 1),
        gripper=20.0,
        feed_limits=(0.0, 150.0),
        name=f"chain{segments}",
    )


def random_pairs(robot: Robot, count: int, seed: int) -> tuple[FloatArray, list[Target]]:
    """Uniform start/target pairs within the limits (angles in [-pi, pi])."""
    rng = np.random.default_rng(seed)
    lo = np.where(np.isfinite(robot.lower), robot.lower, -math.pi)
    hi = np.where(np.isfinite(robot.upper), robot.upper, math.pi)
    starts = rng.uniform(lo, hi, (count, robot.n))
    goals = rng.uniform(lo, hi, (count, robot.n))
    return starts, [Target.from_configuration(robot, g) for g in goals]


def batch_throughput(
    spec: str | dict[str, object],
    robot: Robot,
    batch: int,
    max_iterations: int = 1000,
    repeats: int = 3,
    seed: int = 0,
    engine: str = "auto",
    pairs: tuple[FloatArray, list[Target]] | None = None,
) -> BatchRow:
    """Median per-trial-iteration time of :func:`ckik_qp.ik.batch.solve_batch` (``engine`` as there).

    ``pairs``: the ``batch`` start/target pairs of :func:`random_pairs` for ``robot``, made once by
    a caller that times several strategies on them (at batch 100 000 making them takes about 30 s
    of Python, far more than the timed runs); ``None`` makes them here from ``seed``.
    """
    starts, targets = random_pairs(robot, batch, seed) if pairs is None else pairs
    build = {k: v for k, v in spec.items() if k != "label"} if isinstance(spec, dict) else spec
    s = solvers.create(build).loop_settings({"max_iterations": max_iterations})
    solve_batch(robot, lambda: solvers.create(build), starts[:2], targets[:2], s, engine=engine)  # compile/load
    runs = [
        solve_batch(robot, lambda: solvers.create(build), starts, targets, s, engine=engine)
        for _ in range(max(repeats, 1))
    ]
    per = [r.time_per_trial_iteration_us for r in runs]
    res = runs[-1]
    del runs
    label = spec if isinstance(spec, str) else str(spec.get("label") or spec.get("name"))
    tracemalloc.start()
    try:  # an untimed call: tracing allocations slows the Python driver, not the compiled loop
        solve_batch(robot, lambda: solvers.create(build), starts, targets, s, engine=engine)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    return BatchRow(
        label,
        robot.name,
        robot.n_segments,
        batch,
        statistics.median(per),
        int(res.iterations.sum()),
        res.compiled,
        peak / 2**20,
        res.engine,
    )


# ----------------------------------------------------------------- tables
@dataclass(frozen=True)
class ReproduceRow:
    """Compute time of ``ckik reproduce`` (the loop only, imports and JIT loading excluded)."""

    strategies: int
    runs: int
    iterations: int
    compute_s: float


def latency_rows(strategies: list[str], baseline_iterations: int = 2000, repeats: int = 3) -> list[LatencyRow]:
    """Project loop and, where written, the numpy baseline, per strategy."""
    rows: list[LatencyRow] = []
    for name in strategies:
        solve(
            paper(),
            solvers.create(name),
            TABLE3[1][0],
            Target.from_configuration(paper(), TABLE3[1][1]),
            solvers.create(name).loop_settings({"max_iterations": 5}),
        )  # load compiled code outside the timing
        rows.append(ckik_latency(name, repeats=repeats))
        if name in BASELINES:
            its = baseline_iterations if name != "hqp" else max(baseline_iterations // 5, 50)
            rows.append(baseline_latency(name, its, repeats=repeats))
    return rows


def latency_table(rows: list[LatencyRow]) -> str:
    """Per-iteration latency with the ratio baseline / project."""
    from experiments.reports.tables import markdown_table

    ours = {r.strategy: r.us_per_iteration for r in rows if r.path == "ckik"}
    base = {r.strategy: r.us_per_iteration for r in rows if r.path == "baseline"}
    body = []
    for name, us in ours.items():
        b = base.get(name)
        body.append([name, f"{us:.1f}", f"{b:.0f}" if b else "-", f"{b / us:.0f}x" if b else "-"])
    return markdown_table(
        ["strategy", "ckik us/iter", "numpy baseline us/iter", "speed-up"], body, ["l", "r", "r", "r"]
    )


def batch_rows(strategies: list[str], sizes: list[int], max_iterations: int = 1000, rounds: int = 3) -> list[BatchRow]:
    """Batched per-trial-iteration time for each strategy and batch size (paper robot), for both engines.

    Each strategy runs in the compiled loop and in the lanes engine (when it supports the
    robot; a step without a lane kernel runs there lane by lane): ``rounds`` interleaved
    rounds (loop, lanes, loop, lanes, ...; one repeat each at batch 1000 and above, three
    below), and each row holds the median of its engine's rounds, so that a change of the
    machine's load hits both alike.
    """
    rows = []
    robot = paper()
    pairs = {b: random_pairs(robot, b, 0) for b in sizes}
    for name in strategies:
        for b in sizes:
            per: dict[str, list[BatchRow]] = {"loop": [], "lanes": []}
            for _ in range(max(rounds, 1)):
                for engine in per:
                    per[engine].append(
                        batch_throughput(
                            name,
                            robot,
                            b,
                            max_iterations=max_iterations,
                            repeats=1 if b >= 1000 else 3,
                            engine=engine,
                            pairs=pairs[b],
                        )
                    )
            for engine, runs in per.items():
                if engine == "lanes" and runs[0].engine != "lanes":
                    continue  # the lanes engine does not support the run: the loop ran again
                times = [r.us_per_trial_iteration for r in runs]
                rows.append(replace(runs[0], us_per_trial_iteration=statistics.median(times)))
    return rows


def scaling_rows(strategies: list[str], segments: list[int], batch: int, max_iterations: int = 500) -> list[BatchRow]:
    """Batched per-trial-iteration time versus the number of segments (the compiled loop: the lanes
    engine supports one segment count only, :data:`ckik_qp.ik.lanes.SEGMENTS`)."""
    robots = {k: chain_robot(k) for k in segments}
    pairs = {k: random_pairs(robots[k], batch, 0) for k in segments}
    return [
        batch_throughput(
            name, robots[k], batch, max_iterations=max_iterations, repeats=1, engine="loop", pairs=pairs[k]
        )
        for name in strategies
        for k in segments
    ]


def pivot_table(rows: list[BatchRow], column: str) -> str:
    """Strategies as rows, ``batch`` or ``segments`` as columns, us per trial-iteration in the cells."""
    from experiments.reports.tables import markdown_table

    keys = sorted({getattr(r, column) for r in rows})
    names = list(dict.fromkeys(r.label for r in rows))
    cell = {(r.label, getattr(r, column)): r for r in rows}
    body = []
    for name in names:
        line = [name]
        for k in keys:
            r = cell.get((name, k))
            line.append("-" if r is None else f"{r.us_per_trial_iteration:.2f}" + ("" if r.compiled else " (py)"))
        body.append(line)
    label = "batch" if column == "batch" else "segments"
    return markdown_table(["strategy"] + [f"{label} {k}" for k in keys], body, ["l"] + ["r"] * len(keys))


def memory_table(rows: list[BatchRow]) -> str:
    """Strategies as rows, batch sizes as columns, peak memory of ``solve_batch`` (MiB) in the cells."""
    from experiments.reports.tables import markdown_table

    keys = sorted({r.batch for r in rows})
    names = list(dict.fromkeys(r.label for r in rows))
    cell = {(r.label, r.batch): r for r in rows}
    body = [[n] + [f"{cell[n, k].peak_mb:.3g}" if (n, k) in cell else "-" for k in keys] for n in names]
    return markdown_table(["strategy"] + [f"batch {k}" for k in keys], body, ["l"] + ["r"] * len(keys))


def reproduce_compute() -> ReproduceRow:
    """Loop time of ``ckik reproduce``: Table III x every registered strategy."""
    from experiments.config.cases import load_case_file
    from experiments.runner import config_path, run_case_file, with_strategies

    cf = with_strategies(load_case_file(config_path("paper_table3.yaml")), solvers.available())
    run_case_file(with_strategies(cf, solvers.available()), record_trace=False)  # warm: load compiled code
    records = run_case_file(cf, record_trace=False)
    return ReproduceRow(
        len(cf.strategies),
        len(records),
        sum(r.result.iterations for r in records),
        sum(r.result.wall_time_s for r in records),
    )
