"""A robot defined in YAML: load it with an IK problem and solve it with every strategy of the file.

``custom_robot.yaml`` next to this script is a case file: a three-segment robot
(``robot:``, the mapping :meth:`ckik_qp.Robot.from_mapping` reads), loop
settings, strategies, and one start configuration with a pose target. The
script prints the robot's variables and limits, solves the problem with
:func:`ckik_qp.solve` for each strategy, checks the final pose by forward
kinematics and writes the records as JSON.

Run::

    python examples/custom_robot_yaml.py [--config FILE.yaml] [--out DIR]

``--out`` defaults to ``./example-output``; the records go to ``DIR/custom_robot_yaml.json``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

import ckik_qp
from experiments.config.cases import load_case_file

HERE = Path(__file__).resolve().parent


def main(argv: list[str] | None = None) -> int:
    """Load the case file, describe its robot and solve its first case."""
    parser = argparse.ArgumentParser(description="A robot defined in YAML, and one IK problem for it.")
    parser.add_argument("--config", type=Path, default=HERE / "custom_robot.yaml", help="case file")
    parser.add_argument("--out", type=Path, default=Path("example-output"), help="output folder")
    args = parser.parse_args(argv)

    case_file = load_case_file(args.config)  # validated: a bad key or value names its key path
    robot, settings, case = case_file.robot, case_file.settings, case_file.cases[0]
    print(f"robot {robot.name!r}: {robot.n_segments} segments, {robot.n} variables")
    for i, name in enumerate(robot.names):
        unit = robot.units[i]
        print(f"  {name:<7} [{robot.lower[i]:g}, {robot.upper[i]:g}] {unit}, at most {robot.qd_max[i]:g} {unit}/s")

    records = []
    print(f"case {case.name!r}: target position {np.round(case.target.position, 3).tolist()} mm")
    for spec in case_file.strategies:
        result = ckik_qp.solve(robot, spec.build(settings), case.start, case.target, settings, record_trace=False)
        tip = ckik_qp.forward(robot, result.configuration).position  # FK of the final configuration
        miss = float(np.linalg.norm(tip - case.target.position))
        print(
            f"  {spec.label:<6} converged={result.converged!s:<5} iterations={result.iterations:>5} "
            f"eps_p={result.position_error:.3g} mm eps_R={result.orientation_error:.3g} rad "
            f"(FK check {miss:.3g} mm) failure={result.failure or '-'}"
        )
        records.append({"label": spec.label, **result.record()})

    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "custom_robot_yaml.json"
    path.write_text(json.dumps({"robot": robot.to_mapping(), "records": records}, indent=1))
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
