"""The batched API: ``ckik_qp.solve_batch`` over many random start/target pairs, per strategy.

Draws ``--pairs`` start configurations uniformly within the limits of the
paper's robot (``phi`` and ``delta`` uniform on the circle) and, for each, a
target configuration: the start plus a uniform offset of at most 3 mm on
``L0`` and 0.1 rad on every angle, clipped into the limits (so some targets lie
on a limit). The target poses are the forward kinematics of those
configurations, so every one is reachable. Each strategy then runs the whole
batch in one compiled call; the script prints its convergence rate, the median
iterations of the converged trials, the failure reasons and the wall time per
trial-iteration, and writes the same table as CSV.

``--uniform`` draws the target configuration independently of the start
instead. Those pairs take about 3000 iterations each (rather than about 100), so
use a few hundred pairs, not 10 000.

Run::

    python examples/batched_pairs.py [--pairs N] [--strategy NAME]... [--uniform] [--seed S] [--out DIR]

``--out`` defaults to ``./example-output``; the table goes to ``DIR/batched_pairs.csv``.
With the defaults (10 000 pairs, the paper's crmrc and drm) the script took 18 s on
the 2-core development machine once compiled, 14 s of it in ``solve_batch``; a
``--strategy hqp`` or ``--strategy sns`` costs about three times as much per iteration.
"""

from __future__ import annotations

import argparse
import collections
import csv
import functools
from pathlib import Path

import numpy as np

import ckik_qp
import solvers

SPREAD_MM, SPREAD_RAD = 3.0, 0.1  # largest offset of a target configuration from its start


def main(argv: list[str] | None = None) -> int:
    """Draw the pairs, run every strategy on the whole batch and print the outcomes."""
    parser = argparse.ArgumentParser(description="ckik_qp.solve_batch over random start/target pairs.")
    parser.add_argument("--pairs", type=int, default=10_000, help="number of start/target pairs (default 10000)")
    parser.add_argument("--strategy", action="append", help="strategy name (repeatable; default crmrc, drm)")
    parser.add_argument("--uniform", action="store_true", help="targets independent of the starts (costly)")
    parser.add_argument("--seed", type=int, default=0, help="random seed")
    parser.add_argument("--out", type=Path, default=Path("example-output"), help="output folder")
    args = parser.parse_args(argv)

    robot, rng = ckik_qp.paper(), np.random.default_rng(args.seed)
    low = np.where(robot.bounded, robot.lower, -np.pi)  # unbounded angles: uniform on the circle
    high = np.where(robot.bounded, robot.upper, np.pi)
    starts = rng.uniform(low, high, size=(args.pairs, robot.n))
    if args.uniform:
        goals = rng.uniform(low, high, size=starts.shape)
    else:
        spread = np.where(robot.prismatic, SPREAD_MM, SPREAD_RAD)
        goals = np.clip(starts + rng.uniform(-spread, spread, size=starts.shape), low, high)
    poses = ckik_qp.forward(robot, goals)  # FK of the whole (B, n) batch at once
    targets = [ckik_qp.Target(p, R) for p, R in zip(poses.position, poses.rotation, strict=True)]

    rows = []
    print(f"{args.pairs} pairs, {'uniform' if args.uniform else 'nearby'} targets, paper robot, Sec. IV settings")
    print(f"{'strategy':<9} {'converged':>15} {'median iters':>12} {'wall [s]':>8} {'us/trial-iter':>13}  failures")
    for name in args.strategy or ["crmrc", "drm"]:
        # make_strategy returns a fresh strategy; compiled strategies run the whole batch in one call
        batch = ckik_qp.solve_batch(robot, functools.partial(solvers.create, name), starts, targets)
        n_ok = int(batch.converged.sum())
        median = float(np.median(batch.iterations[batch.converged])) if n_ok else float("nan")
        failures = collections.Counter(str(f) for f in batch.failure if f is not None)
        reasons = ", ".join(f"{k} {v}" for k, v in sorted(failures.items())) or "-"
        rate = 100.0 * n_ok / args.pairs
        print(
            f"{name:<9} {n_ok:>6} ({rate:5.1f} %) {median:>12.0f} {batch.wall_time_s:>8.2f} "
            f"{batch.time_per_trial_iteration_us:>13.2f}  {reasons}"
        )
        rows.append([name, args.pairs, n_ok, rate, median, batch.wall_time_s, batch.time_per_trial_iteration_us])

    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "batched_pairs.csv"
    with path.open("w", newline="") as f:
        header = ["strategy", "pairs", "converged", "rate_percent", "median_iterations", "wall_s", "us_per_iter"]
        csv.writer(f).writerows([header, *rows])
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
