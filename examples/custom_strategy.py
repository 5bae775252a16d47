"""A strategy written outside the package (the plugin in ``custom_strategy/``), compared with the built-ins.

Imports ``my_strategies.py`` from the ``custom_strategy`` folder next to this
script (the damped Jacobian transpose, ``name = "jt"``), registers it in
``solvers.REGISTRY`` so that ``solvers.create("jt")`` and
``solvers.available()`` know it in this process, and runs it next to every
built-in strategy with ``ckik_qp.solve_batch`` on random nearby start/target
pairs of the paper's robot (start uniform within the limits, target
configuration at most 3 mm / 0.1 rad away). It prints the convergence rate, the
median final errors and the cost per trial-iteration of each, and writes them as
CSV. Expect ``jt`` to reach the position but not the orientation threshold
(``custom_strategy/README.md`` explains why); its trials then run all 10 000
iterations.

Run::

    python examples/custom_strategy.py [--pairs N] [--seed S] [--out DIR]

``--out`` defaults to ``./example-output``; the table goes to ``DIR/custom_strategy.csv``.
The first run compiles the plugin's step (a few seconds); it is cached like the
package's kernels. Other processes (``ckik sweep`` workers) find the plugin through
``PYTHONPATH=examples/custom_strategy`` and the name ``my_strategies:DampedJacobianTranspose``.
"""

from __future__ import annotations

import argparse
import csv
import functools
import sys
from pathlib import Path

import numpy as np

import ckik_qp
import solvers

sys.path.insert(0, str(Path(__file__).resolve().parent / "custom_strategy"))
from my_strategies import DampedJacobianTranspose  # importable thanks to the line above


def main(argv: list[str] | None = None) -> int:
    """Register the plugin and compare it with the built-in strategies on one batch of pairs."""
    parser = argparse.ArgumentParser(description="A plugin strategy next to the built-in ones.")
    parser.add_argument("--pairs", type=int, default=100, help="start/target pairs (default 100)")
    parser.add_argument("--seed", type=int, default=0, help="random seed")
    parser.add_argument("--out", type=Path, default=Path("example-output"), help="output folder")
    args = parser.parse_args(argv)

    # register() lists "jt" in solvers.available() of this process. Without it, the name
    # "my_strategies:DampedJacobianTranspose" works too (in solvers.create and in YAML).
    if "jt" not in solvers.available():
        solvers.REGISTRY.register(DampedJacobianTranspose)
    print(f"strategies: {', '.join(solvers.available())}")

    robot, rng = ckik_qp.paper(), np.random.default_rng(args.seed)
    low, high = np.where(robot.bounded, robot.lower, -np.pi), np.where(robot.bounded, robot.upper, np.pi)
    starts = rng.uniform(low, high, size=(args.pairs, robot.n))
    spread = np.where(robot.prismatic, 3.0, 0.1)  # mm for L0, rad for the angles
    poses = ckik_qp.forward(robot, np.clip(starts + rng.uniform(-spread, spread, size=starts.shape), low, high))
    targets = [ckik_qp.Target(p, R) for p, R in zip(poses.position, poses.rotation, strict=True)]

    header = ["strategy", "converged", "rate_percent", "median_eps_p_mm", "median_eps_R_rad", "us_per_iter"]
    print(f"{'strategy':<9} {'converged':>15} {'median eps_p [mm]':>17} {'median eps_R [rad]':>18} {'us/iter':>8}")
    rows = []
    for name in solvers.available():
        batch = ckik_qp.solve_batch(robot, functools.partial(solvers.create, name), starts, targets)
        n_ok = int(batch.converged.sum())
        row = [name, n_ok, 100.0 * n_ok / args.pairs, float(np.median(batch.position_error))]
        row += [float(np.median(batch.orientation_error)), batch.time_per_trial_iteration_us]
        print(f"{name:<9} {n_ok:>6} ({row[2]:5.1f} %) {row[3]:>17.3g} {row[4]:>18.3g} {row[5]:>8.2f}")
        rows.append(row)

    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "custom_strategy.csv"
    with path.open("w", newline="") as f:
        csv.writer(f).writerows([header, *rows])
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
