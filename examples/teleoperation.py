"""A 1 kHz teleoperation loop: follow a recorded operator path with ``ckik_qp.Controller``.

What it shows:

* reading a recorded path (``data/teleop_recording.csv``: 100 Hz samples of an
  operator's tip pose, ``t, x, y, z, rx, ry, rz`` in s, mm and axis-angle rad)
  and resampling it at the 1 ms control period (``ckik_qp.model.paths.from_samples``);
* a control loop that, every period, takes the configuration the robot is at and
  the operator's pose, and asks a :class:`ckik_qp.Controller` for the next
  configuration: one IK iteration per period, the strategy's warm state kept
  between calls;
* what the loop must know: the tracking error, the limit contacts, and the time
  each call took against the 1000 us budget of a 1 kHz loop;
* that the steps are those of the batch tracker ``ckik_qp.track`` bit for bit.

Run::

    python examples/teleoperation.py [--strategy hqp] [--seconds 3]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

import ckik_qp
import solvers
from ckik_qp.model.paths import from_samples
from ckik_qp.model.rotations import exp_so3

RECORDING = Path(__file__).resolve().parent / "data" / "teleop_recording.csv"
START = [62.7827, 0.4484, 1.4036, 1.9846, 2.0943, -1.0885]  # Table III #1: theta2 at its limit
DT = 1e-3  # s, the control period


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--strategy", default="drm", help="strategy name or module:Class (default drm)")
    parser.add_argument("--seconds", type=float, default=3.0, help="how much of the recording to follow")
    args = parser.parse_args()

    robot = ckik_qp.paper()
    rows = np.loadtxt(RECORDING, delimiter=",", comments="#", skiprows=2)
    rows = rows[rows[:, 0] <= args.seconds]
    path = from_samples(rows[:, 0], rows[:, 1:4], rows[:, 4:7], DT)  # the operator's pose every 1 ms
    controller = ckik_qp.Controller(robot, args.strategy, ckik_qp.LoopSettings(dt=DT))

    q = robot.check_configuration(START)
    call_us, errors, contacts, configurations = [], [], 0, [q]
    for k in range(len(path.times) - 1):  # period k: from the configuration at t_k towards the pose sampled at t_k
        target = ckik_qp.Target(path.positions[k], path.rotations[k])  # as it arrives from the master device
        t0 = time.perf_counter()
        result = controller.step(q, target)
        call_us.append((time.perf_counter() - t0) * 1e6)
        if not result.ok:
            print(f"period {k}: step failed ({result.failure}, {result.status}); holding still")
            continue
        q = result.q  # sent to the robot's joint controllers
        configurations.append(q)
        errors.append(result.position_error)
        contacts += bool(result.clipped.any() or (result.held is not None and result.held.any()))

    us = np.array(call_us)
    print(f"{args.strategy}: {len(us)} periods of {DT * 1e3:g} ms along {RECORDING.name}")
    print(f"  tip error: max {max(errors):.3f} mm, rms {np.sqrt(np.mean(np.square(errors))):.3f} mm")
    print(f"  periods at a limit: {contacts}")
    print(
        f"  Controller.step: median {np.median(us):.1f} us, 99th percentile {np.percentile(us, 99):.1f} us, "
        f"max {us.max():.0f} us of the {DT * 1e6:.0f} us budget"
    )

    tracked = ckik_qp.track(robot, solvers.create(args.strategy), START, path, ckik_qp.LoopSettings(dt=DT))
    same = np.array_equal(np.array(configurations), tracked.trace.q)
    print(f"  same configurations as ckik_qp.track: {same}")
    if not same:
        raise SystemExit("the controller left the tracker's trajectory")
    assert np.allclose(exp_so3(rows[0, 4:7]), path.rotations[0])  # the recording's orientation is the path's


if __name__ == "__main__":
    main()
