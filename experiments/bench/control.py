"""Benchmark of the one-call control step: :class:`ckik_qp.Controller` against the compiled loop.

For each strategy, both follow the same iterations of Table III case #1 (the
controller visits the loop's configurations bit for bit): the loop's time per
iteration, :meth:`~ckik_qp.ik.control.Controller.step`'s time per call from
Python, and their difference, the cost of stepping from Python. Each figure is
the fastest of many short interleaved repeats (loop, controller, loop, ...):
on a shared machine the fastest repeat is the one least disturbed by other
work, and interleaving exposes both to the same disturbances. Figures depend on
the machine; nothing asserts them.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

import solvers
from ckik_qp import Controller, LoopSettings, Target, paper, solve, step
from experiments.bench.loop import TABLE3


@dataclass(frozen=True)
class ControlRow:
    """Per-iteration cost of one strategy in the loop and through the controller.

    Attributes:
        strategy: The strategy name.
        iterations: Iterations timed per repeat.
        loop_us: The compiled loop, microseconds per iteration.
        controller_us: :meth:`Controller.step` from Python, microseconds per call.
        overhead_us: ``controller_us - loop_us``.
        one_shot_us: :func:`ckik_qp.step` (a new controller every call), microseconds per call.
    """

    strategy: str
    iterations: int
    loop_us: float
    controller_us: float
    overhead_us: float
    one_shot_us: float


def control_row(name: str, iterations: int = 500, repeats: int = 21) -> ControlRow:
    """Time ``iterations`` iterations of ``name`` on Table III #1 in the loop and through a controller."""
    robot = paper()
    start = np.array(TABLE3[0][0])
    target = Target.from_configuration(robot, TABLE3[0][1])
    # Thresholds no step meets: both run exactly `iterations` iterations.
    settings = LoopSettings(
        max_iterations=iterations, position_tolerance=1e-300, orientation_tolerance=1e-300, stall_iterations=0
    )
    controller = Controller(robot, name, settings)
    loop_times, control_times = [], []
    for _ in range(repeats):
        res = solve(robot, solvers.create(name), start, target, settings, record_trace=False)
        loop_times.append(res.wall_time_s / max(res.iterations, 1) * 1e6)
        controller.reset()
        q = start
        t0 = time.perf_counter()
        for _ in range(res.iterations):
            q = controller.step(q, target).q
        control_times.append((time.perf_counter() - t0) / max(res.iterations, 1) * 1e6)
    shots = max(iterations // 20, 10)
    t0 = time.perf_counter()
    for _ in range(shots):
        step(robot, name, start, target, settings)
    one_shot = (time.perf_counter() - t0) / shots * 1e6
    loop_us, control_us = min(loop_times), min(control_times)
    return ControlRow(name, iterations, loop_us, control_us, control_us - loop_us, one_shot)


def control_table(rows: list[ControlRow]) -> str:
    """Markdown table of :func:`control_row` results."""
    lines = [
        "| strategy | loop, us/iter | Controller.step, us/call | difference, us | ckik_qp.step, us/call |",
        "|---|---:|---:|---:|---:|",
    ]
    for r in rows:
        lines.append(
            f"| {r.strategy} | {r.loop_us:.2f} | {r.controller_us:.2f} | {r.overhead_us:+.2f} | {r.one_shot_us:.0f} |"
        )
    return "\n".join(lines)
