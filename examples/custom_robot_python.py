"""A robot built in Python from ``Segment`` objects, solved with every strategy, ``theta = 0`` as limit or not.

Builds a two-segment :class:`ckik_qp.Robot` (its own lengths, limits and
per-variable velocity limits), makes a reachable target as the forward
kinematics of a configuration, and runs :func:`ckik_qp.solve` from a start whose
first segment is straight (``theta1 = 0``, on its lower limit). Each strategy
runs twice: with the paper's hard limit at ``theta = 0`` (``theta_boundary:
limit``) and with ``theta = 0`` as a chart boundary the bend may pass through
(``reflect``). The records are written as JSON.

Run::

    python examples/custom_robot_python.py [--out DIR]

``--out`` defaults to ``./example-output``; the records go to ``DIR/custom_robot_python.json``.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import ckik_qp
import solvers
from ckik_qp import LoopSettings, Robot, Segment, Target, ThetaBoundary


def main(argv: list[str] | None = None) -> int:
    """Build the robot, solve one problem with every strategy and both ``theta_boundary`` modes."""
    parser = argparse.ArgumentParser(description="A robot built in Python, and one IK problem for it.")
    parser.add_argument("--out", type=Path, default=Path("example-output"), help="output folder")
    args = parser.parse_args(argv)

    robot = Robot(  # lengths in mm, angles in rad
        segments=(Segment(80.0, theta_limits=(0.0, 2 * math.pi / 3)), Segment(50.0, theta_limits=(0.0, math.pi / 2))),
        stems=(15.0,),  # rigid stem between the two segments
        gripper=25.0,
        feed_limits=(10.0, 120.0),  # L0
        velocity_limits=(80.0, 2.0, 1.5, 2.0, 1.5, 2.0),  # mm/s for L0, rad/s for the angles
        name="two_segment_custom",
    )
    print(f"robot {robot.name!r}: variables {', '.join(robot.names)}")
    start = [40.0, 0.0, 0.0, 0.0, 0.7, 0.5]  # theta1 = 0: the first segment is straight
    target = Target.from_configuration(robot, [70.0, 1.2, 0.8, -2.5, 1.2, 2.0])
    print(f"start tip {ckik_qp.forward(robot, start).position.round(2)} mm, target {target.position.round(2)} mm")

    records = []
    print(f"{'theta=0':<8} {'strategy':<8} {'converged':<9} {'iterations':>10} {'eps_p [mm]':>10} reflections")
    for boundary in ThetaBoundary:  # "limit" (the paper), then "reflect"
        settings = LoopSettings(theta_boundary=boundary)
        for name in solvers.available():
            r = ckik_qp.solve(robot, solvers.create(name), start, target, settings, record_trace=False)
            print(
                f"{boundary.value:<8} {name:<8} {'yes' if r.converged else 'no':<9} {r.iterations:>10} "
                f"{r.position_error:>10.3g} {r.reflections:>11}"
            )
            records.append({"theta_boundary": boundary.value, **r.record()})

    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "custom_robot_python.json"
    path.write_text(json.dumps({"robot": robot.to_mapping(), "records": records}, indent=1))
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
