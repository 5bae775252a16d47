"""``ckik fk Q1 ... Qn [--robot NAME] [--json]``: gripper-tip pose of a configuration."""

from __future__ import annotations

import argparse

from experiments.commands.common import print_json, robot_argument


def _number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text.strip()!r}") from None


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "fk",
        help="forward kinematics of one configuration",
        description="Print the gripper-tip position (mm) and rotation in the world frame.",
    )
    p.add_argument(
        "q",
        nargs="+",
        type=_number,
        metavar="Q",
        help="configuration values in order L0 (mm), phi, theta1, delta1, ... (rad)",
    )
    p.add_argument("--robot", default="paper", help="preset name or robot YAML file (default: paper)")
    p.add_argument("--json", action="store_true", help='print {"position": [...], "rotation": [[...]...]}')
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from ckik_qp.exceptions import InvalidInput
    from ckik_qp.model.kinematics import forward

    robot = robot_argument(args.robot)
    if len(args.q) != robot.n:
        raise InvalidInput("Q", args.q, f"{robot.n} values for robot {robot.name!r}: {' '.join(robot.names)}")
    q = robot.check_configuration(args.q, "Q", within_limits=False)
    pose = forward(robot, q)
    if args.json:
        print_json({"position": pose.position.tolist(), "rotation": pose.rotation.tolist()})
        return 0
    with np.printoptions(precision=6, suppress=True):
        print(f"position [mm]: {pose.position}")
        print(f"rotation:\n{pose.rotation}")
    return 0
