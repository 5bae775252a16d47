"""Bad input through the Python API, and injected numerical faults in every loop.

Two tables drive most of this file:

* :data:`BAD_PYTHON`: one entry per bad argument of a constructor or entry point
  (``Robot``, ``Segment``, ``Robot.from_mapping``, ``LoopSettings``, ``Target``,
  every strategy, the QP backends, ``ckik_qp.model.paths``, ``solve``, ``solve_batch``,
  ``track``); each must raise :class:`~ckik_qp.exceptions.InvalidInput` (or
  :class:`~ckik_qp.exceptions.UnknownName`) whose message names the field, the
  bad value and what was expected. Any other exception is a crash and fails.
* :data:`FAULTS`: one entry per fault a strategy can produce (NaN or infinite
  velocity, a ``QPError``, a wrong shape, a list, ``None``, a bad ``held`` mask,
  ``LinAlgError``, ``FloatingPointError``); each is injected into the
  single-trial loop, the batched engine's Python path and the tracking loop,
  and must end the run with the documented failure and status, never raise.

Faults in the compiled path of the batched engine (numba kernels) are injected
in a subprocess with ``CKIK_NO_NUMBA=1``, where the same kernels run as Python
and can be patched; real overflow (a robot 1e308 mm long) exercises the compiled
kernels themselves. The sweep engine's batched path records a raising trial as
``failure = "error"`` and runs the rest.

Count: ``python -m pytest tests/test_reliability.py -q`` (one test per entry).
"""

from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import solvers
from ckik_qp import (
    Failure,
    InvalidInput,
    LoopSettings,
    QPError,
    Robot,
    Segment,
    Step,
    StepProblem,
    Strategy,
    Target,
    UnknownName,
    forward,
    paper,
    solve,
)
from ckik_qp.ik import engine as ik_engine
from ckik_qp.ik.batch import solve_batch
from ckik_qp.ik.tracking import track
from ckik_qp.model import paths
from ckik_qp.qp import QPBackend, QPProblem, QPStatus, RawResult, create_backend
from ckik_qp.qp import problem as qp_module
from experiments.config.sweep import parse_sweep
from experiments.config.yamlio import parse_yaml
from experiments.sweeps import engine as engine_module
from experiments.sweeps.runner import run_sweep
from experiments.sweeps.store import TIMING_COLUMNS, load_trials

from .problems import ROBOTS

ROOT = Path(__file__).resolve().parents[1]
R = paper()
I3 = np.eye(3)
Q0 = np.array([50.0, 0.0, 0.5, 0.0, 0.5, 0.0])
TARGET = Target.from_configuration(R, [55.0, 0.1, 0.6, 0.1, 0.6, 0.1])
SHORT = LoopSettings(max_iterations=20)
POSE = forward(R, Q0)


def _line(dt: float = 1e-3) -> paths.Trajectory:
    return paths.line(POSE.position, POSE.rotation, POSE.position + np.array([0.0, 0.0, 5.0]), 20.0, dt)


# ============================================================== bad input, Python API
Thunk = Callable[[], Any]
BAD_PYTHON: list[tuple[str, Thunk, str]] = [
    # Segment
    ("segment-length-text", lambda: Segment("40"), r"^length: got '40', expected a real number > 0$"),
    ("segment-length-negative", lambda: Segment(-40), r"^length: got -40, expected a real number > 0$"),
    ("segment-length-zero", lambda: Segment(0), r"^length: got 0, expected a real number > 0$"),
    ("segment-length-nan", lambda: Segment(math.nan), r"^length: got nan, expected a finite real number > 0$"),
    ("segment-length-inf", lambda: Segment(math.inf), r"^length: got inf, expected a finite real number > 0$"),
    (
        "segment-limits-inverted",
        lambda: Segment(40, (1.0, 0.0)),
        r"^theta_limits: got \[1\.0, 0\.0\], expected \[low, high\] with low < high \(inverted or empty limits\)$",
    ),
    (
        "segment-limits-empty",
        lambda: Segment(40, (0.5, 0.5)),
        r"^theta_limits: got \[0\.5, 0\.5\], expected \[low, high\] with low < high",
    ),
    ("segment-limits-text", lambda: Segment(40, "ab"), r"^theta_limits: got 'ab', expected a list of 2 real numbers$"),
    ("segment-limits-none", lambda: Segment(40, None), r"^theta_limits: got None, expected a list of 2 real numbers$"),
    (
        "segment-limits-three",
        lambda: Segment(40, (0, 1, 2)),
        r"^theta_limits: got \(0, 1, 2\), expected a list of 2 real numbers \(got length 3\)$",
    ),
    (
        "segment-limits-inf",
        lambda: Segment(40, (0, math.inf)),
        r"^theta_limits\[1\]: got inf, expected a finite real number$",
    ),
    # Robot
    ("robot-no-segments", lambda: Robot(()), r"^segments: got \(\), expected a non-empty list of segments$"),
    ("robot-not-a-segment", lambda: Robot((40.0,)), r"^segments\[0\]: got 40\.0, expected a Segment$"),
    (
        "robot-stems-count",
        lambda: Robot((Segment(40), Segment(60)), stems=()),
        r"^stems: got \(\), expected a list of 1 real numbers \(got length 0\)$",
    ),
    (
        "robot-stems-none",
        lambda: Robot((Segment(40),), stems=None),
        r"^stems: got None, expected a list of 0 real numbers$",
    ),
    (
        "robot-stems-negative",
        lambda: Robot((Segment(40), Segment(60)), stems=(-1,)),
        r"^stems\[0\]: got -1\.0, expected a real number >= 0$",
    ),
    (
        "robot-stems-text",
        lambda: Robot((Segment(40), Segment(60)), stems="a"),
        r"^stems: got 'a', expected a list of 1 real numbers$",
    ),
    (
        "robot-gripper-negative",
        lambda: Robot((Segment(40),), gripper=-1),
        r"^gripper: got -1, expected a real number >= 0$",
    ),
    (
        "robot-gripper-nan",
        lambda: Robot((Segment(40),), gripper=math.nan),
        r"^gripper: got nan, expected a finite real number >= 0$",
    ),
    (
        "robot-feed-inverted",
        lambda: Robot((Segment(40),), feed_limits=(150, 0)),
        r"^feed_limits: got \[150\.0, 0\.0\], expected \[low, high\] with low < high",
    ),
    (
        "robot-feed-none",
        lambda: Robot((Segment(40),), feed_limits=None),
        r"^feed_limits: got None, expected a list of 2 real numbers$",
    ),
    (
        "robot-feed-inf",
        lambda: Robot((Segment(40),), feed_limits=(0, math.inf)),
        r"^feed_limits\[1\]: got inf, expected a finite real number$",
    ),
    (
        "robot-velocity-count",
        lambda: Robot((Segment(40),), velocity_limits=(1, 1)),
        r"^velocity_limits: got \(1, 1\), expected a list of 4 real numbers \(got length 2\)$",
    ),
    (
        "robot-velocity-negative",
        lambda: Robot((Segment(40),), velocity_limits=(1, 1, -1, 1)),
        r"^velocity_limits\[2\] \(theta1\): got -1\.0, expected a real number > 0$",
    ),
    (
        "robot-velocity-nan",
        lambda: Robot((Segment(40),), velocity_limits=(1, 1, math.nan, 1)),
        r"^velocity_limits\[2\]: got nan, expected a finite real number$",
    ),
    (
        "robot-prismatic-zero",
        lambda: Robot((Segment(40),), prismatic_velocity=0),
        r"^prismatic_velocity: got 0, expected a real number > 0$",
    ),
    ("robot-name", lambda: Robot((Segment(40),), name=5), r"^name: got 5, expected a string$"),
    # Robot.from_mapping (YAML robot descriptions)
    (
        "mapping-number",
        lambda: Robot.from_mapping(5),
        r"^robot: got 5, expected a preset name or a mapping describing the robot$",
    ),
    ("mapping-list", lambda: Robot.from_mapping([1]), r"^robot: got \[1\], expected a preset name or a mapping"),
    ("mapping-none", lambda: Robot.from_mapping(None), r"^robot: got None, expected a preset name or a mapping"),
    (
        "mapping-preset",
        lambda: Robot.from_mapping("papr"),
        r"^robot: got 'papr', expected one of 'one_segment', 'paper', 'three_segment' \(robot presets\)$",
    ),
    (
        "mapping-preset-type",
        lambda: Robot.from_mapping({"preset": 3}),
        r"^robot\.preset: got 3, expected one of 'one_segment'",
    ),
    (
        "mapping-unknown-key",
        lambda: Robot.from_mapping({"preset": "paper", "grip": 1}),
        r"^robot\.grip: got 'grip', expected one of .*'gripper'.* \(unknown key\)$",
    ),
    (
        "mapping-segment-key",
        lambda: Robot.from_mapping({"segments": [{"length": 1, "lenght": 2}]}),
        r"^robot\.segments\[0\]\.lenght: got 'lenght', expected one of 'length', 'theta_limits' \(unknown key\)$",
    ),
    (
        "mapping-segment-length-missing",
        lambda: Robot.from_mapping({"segments": [{"theta_limits": [0, 1]}]}),
        r"^robot\.segments\[0\]\.length: got None, expected a length in mm > 0$",
    ),
    (
        "mapping-segment-not-mapping",
        lambda: Robot.from_mapping({"segments": [5]}),
        r"^robot\.segments\[0\]: got 5, expected a mapping with 'length' and 'theta_limits'$",
    ),
    (
        "mapping-segments-empty",
        lambda: Robot.from_mapping({"segments": []}),
        r"^robot\.segments: got \[\], expected a non-empty list of segments$",
    ),
    (
        "mapping-limits-number",
        lambda: Robot.from_mapping({"segments": [{"length": 1, "theta_limits": 5}]}),
        r"^robot\.segments\[0\]\.theta_limits: got 5, expected \[low, high\] in rad$",
    ),
    (
        "mapping-limits-mapping",
        lambda: Robot.from_mapping({"segments": [{"length": 1, "theta_limits": {"a": 1}}]}),
        r"^robot\.segments\[0\]\.theta_limits: got .*expected a list of 2 real numbers",
    ),
    (
        "mapping-stems-text",
        lambda: Robot.from_mapping({"segments": [{"length": 1}, {"length": 1}], "stems": "a"}),
        r"^robot\.stems: got 'a', expected a list of 1 lengths in mm$",
    ),
    (
        "mapping-gripper-list",
        lambda: Robot.from_mapping({"segments": [{"length": 1}], "gripper": [1]}),
        r"^robot\.gripper: got \[1\], expected a real number >= 0$",
    ),
    (
        "mapping-velocity-mapping",
        lambda: Robot.from_mapping({"segments": [{"length": 1}], "velocity_limits": {"a": 1}}),
        r"^robot\.velocity_limits: got \{'a': 1\}, expected a list of 4 real numbers$",
    ),
    (
        "mapping-name",
        lambda: Robot.from_mapping({"preset": "paper", "name": 3}),
        r"^robot\.name: got 3, expected a string$",
    ),
    # LoopSettings
    ("settings-dt-zero", lambda: LoopSettings(dt=0), r"^settings\.dt: got 0, expected a real number > 0$"),
    ("settings-dt-text", lambda: LoopSettings(dt="1e-3"), r"^settings\.dt: got '1e-3', expected a real number > 0$"),
    (
        "settings-dt-nan",
        lambda: LoopSettings(dt=math.nan),
        r"^settings\.dt: got nan, expected a finite real number > 0$",
    ),
    (
        "settings-vlim-inf",
        lambda: LoopSettings(v_lim=math.inf),
        r"^settings\.v_lim: got inf, expected a finite real number > 0$",
    ),
    (
        "settings-tolerance-zero",
        lambda: LoopSettings(position_tolerance=0),
        r"^settings\.position_tolerance: got 0, expected a real number > 0$",
    ),
    (
        "settings-iterations-float",
        lambda: LoopSettings(max_iterations=1.5),
        r"^settings\.max_iterations: got 1\.5, expected an integer >= 0$",
    ),
    (
        "settings-iterations-bool",
        lambda: LoopSettings(max_iterations=True),
        r"^settings\.max_iterations: got True, expected an integer",
    ),
    (
        "settings-iterations-huge",
        lambda: LoopSettings(max_iterations=10**15),
        r"^settings\.max_iterations: got 1000000000000000, expected an integer <= 10000000$",
    ),
    (
        "settings-iterations-negative",
        lambda: LoopSettings(max_iterations=-1),
        r"^settings\.max_iterations: got -1, expected an integer >= 0",
    ),
    (
        "settings-damping-negative",
        lambda: LoopSettings(damping=-1e-6),
        r"^settings\.damping: got -1e-06, expected a real number >= 0$",
    ),
    (
        "settings-twist",
        lambda: LoopSettings(twist="linear"),
        r"^settings\.twist: got 'linear', expected one of 'saturated', 'constant'$",
    ),
    (
        "settings-twist-type",
        lambda: LoopSettings(twist=[1]),
        r"^settings\.twist: got \[1\], expected one of 'saturated', 'constant'$",
    ),
    (
        "settings-boundary",
        lambda: LoopSettings(theta_boundary={}),
        r"^settings\.theta_boundary: got \{\}, expected one of 'limit', 'reflect'$",
    ),
    (
        "settings-stall-negative",
        lambda: LoopSettings(stall_iterations=-1),
        r"^settings\.stall_iterations: got -1, expected an integer >= 0$",
    ),
    # Target
    (
        "target-position-short",
        lambda: Target([1, 2], I3),
        r"^target\.position: got \[1, 2\], expected a list of 3 real numbers \(got length 2\)$",
    ),
    (
        "target-position-text",
        lambda: Target("abc", I3),
        r"^target\.position: got 'abc', expected a list of 3 real numbers$",
    ),
    (
        "target-position-none",
        lambda: Target(None, I3),
        r"^target\.position: got None, expected a list of 3 real numbers$",
    ),
    (
        "target-position-nan",
        lambda: Target([0, math.nan, 0], I3),
        r"^target\.position\[1\]: got nan, expected a finite real number$",
    ),
    (
        "target-rotation-scaled",
        lambda: Target([1, 2, 3], 2 * I3),
        r"^target\.rotation: got \[\[2\.0, .*expected an orthonormal 3x3 matrix with determinant \+1$",
    ),
    (
        "target-rotation-reflection",
        lambda: Target([1, 2, 3], -I3),
        r"^target\.rotation: got .*expected an orthonormal 3x3 matrix with determinant \+1$",
    ),
    (
        "target-rotation-nan",
        lambda: Target([1, 2, 3], I3 * math.nan),
        r"^target\.rotation: got .*expected a 3x3 matrix of real numbers with finite entries$",
    ),
    (
        "target-rotation-ragged",
        lambda: Target([1, 2, 3], [[1, 0], [0, 1, 0], [0, 0, 1]]),
        r"^target\.rotation: got \[\[1, 0\], .*expected a 3x3 matrix of real numbers$",
    ),
    (
        "target-rotation-shape",
        lambda: Target([1, 2, 3], np.eye(4)),
        r"^target\.rotation: got .*expected a 3x3 matrix of real numbers \(got shape \(4, 4\)\)$",
    ),
    (
        "target-axis-angle-short",
        lambda: Target.from_axis_angle([1, 2, 3], [1, 2]),
        r"^target\.axis_angle: got \[1, 2\], expected a list of 3 real numbers \(got length 2\)$",
    ),
    (
        "target-axis-angle-position",
        lambda: Target.from_axis_angle("x", [0, 0, 0]),
        r"^target\.position: got 'x', expected a list of 3 real numbers$",
    ),
    (
        "target-axis-angle-ragged",
        lambda: Target.from_axis_angle([[1], [2, 3]], [0, 0, 0]),
        r"^target\.position: got \[\[1\], \[2, 3\]\], expected a list of 3 real numbers$",
    ),
    (
        "target-configuration-short",
        lambda: Target.from_configuration(R, [1, 2]),
        r"^target\.configuration: got \[1, 2\], expected a list of 6 real numbers \(got length 2\)$",
    ),
    (
        "target-configuration-inf",
        lambda: Target.from_configuration(R, [math.inf, 0, 0, 0, 0, 0]),
        r"^target\.configuration\[0\]: got inf, expected a finite real number$",
    ),
    (
        "target-configuration-overflow",
        lambda: Target.from_configuration(Robot((Segment(1e308),), gripper=1e308), [0, 0, 0, 0]),
        r"^target\.position\[2\]: got inf, expected a finite real number$",
    ),
    # strategies, by registry and by constructor
    (
        "strategy-unknown",
        lambda: solvers.create("drn"),
        r"^strategy: got 'drn', expected one of 'crmrc', 'drm', 'hqp', 'sns', 'wln'.* "
        r"\(registered strategies, 'module:Class' or an entry point\)$",
    ),
    (
        "strategy-number",
        lambda: solvers.create(5),
        r"^strategy: got 5, expected a strategy name or a mapping \{name: \.\.\., <parameter>: \.\.\.\}$",
    ),
    (
        "strategy-no-name",
        lambda: solvers.create({"damping": 1}),
        r"^strategy\.name: got None, expected the name of a registered strategy: crmrc, drm",
    ),
    (
        "strategy-unknown-parameter",
        lambda: solvers.create({"name": "drm", "dampin": 1}),
        r"^strategy\.dampin: got 'dampin', expected one of 'damping', 'scaling', 'priority' \(parameters of 'drm'\)$",
    ),
    (
        "strategy-parameter-value",
        lambda: solvers.create({"name": "drm", "damping": -1}),
        r"^strategy\.damping: got -1, expected a real number >= 0$",
    ),
    (
        "crmrc-damping-text",
        lambda: solvers.CRMRC(damping="1e-6"),
        r"^damping: got '1e-6', expected a real number >= 0$",
    ),
    ("crmrc-scaling-int", lambda: solvers.CRMRC(scaling=1), r"^scaling: got 1, expected true or false$"),
    (
        "drm-damping-nan",
        lambda: solvers.DRM(damping=math.nan),
        r"^damping: got nan, expected a finite real number >= 0$",
    ),
    (
        "drm-priority",
        lambda: solvers.DRM(priority="sometimes"),
        r"^priority: got 'sometimes', expected one of 'reduced', 'always'$",
    ),
    ("hqp-damping-negative", lambda: solvers.HQP(damping=-1), r"^damping: got -1, expected a real number >= 0$"),
    (
        "hqp-backend-unknown",
        lambda: solvers.HQP(backend="gurobi"),
        r"^backend: got 'gurobi', expected one of 'daqp', .*\(installed backends",
    ),
    ("hqp-backend-type", lambda: solvers.HQP(backend=5), r"^backend: got 5, expected one of 'daqp'"),
    (
        "hqp-regularization-negative",
        lambda: solvers.HQP(regularization=-1e-3),
        r"^regularization: got -0\.001, expected a real number >= 0$",
    ),
    (
        "hqp-quadprog-exact-priority",
        lambda: solvers.HQP(backend="quadprog", regularization=0),
        r"^regularization: got 0, expected a regularization > 0 with backend 'quadprog': it needs a definite "
        r"Hessian, so pass regularization > 0, e\.g\. regularization=1e-2; regularization 0 \(the default: "
        r"exact priority\) works with: .*activeset",
    ),
    (
        "hqp-velocity-mode",
        lambda: solvers.HQP(velocity_limits="soft"),
        r"^velocity_limits: got 'soft', expected one of 'hard', 'scaled'$",
    ),
    (
        "hqp-quadprog-damping-zero",
        lambda: solvers.HQP(backend="quadprog", damping=0),
        r"^damping: got 0, expected a damping > 0 with backend 'quadprog'",
    ),
    (
        "sns-damping-inf",
        lambda: solvers.SNS(damping=math.inf),
        r"^damping: got inf, expected a finite real number >= 0$",
    ),
    (
        "sns-saturation",
        lambda: solvers.SNS(saturation="all"),
        r"^saturation: got 'all', expected one of 'per_task', 'inherited'$",
    ),
    ("wln-damping-negative", lambda: solvers.WLN(damping=-1), r"^damping: got -1, expected a real number >= 0$"),
    ("wln-scaling-text", lambda: solvers.WLN(scaling="yes"), r"^scaling: got 'yes', expected true or false$"),
    # QP backends
    (
        "backend-unknown",
        lambda: create_backend("gurobi"),
        r"^backend: got 'gurobi', expected one of 'daqp', .*\(installed backends",
    ),
    ("backend-none", lambda: create_backend(None), r"^backend: got None, expected one of 'daqp'"),
    # paths
    (
        "line-speed-zero",
        lambda: paths.line(POSE.position, I3, [1, 0, 0], 0, 1e-3),
        r"^path\.speed: got 0, expected a real number > 0$",
    ),
    (
        "line-speed-tiny",
        lambda: paths.line([0, 0, 0], I3, [100, 0, 0], 1e-9, 1e-3),
        r"^path\.duration: got '1e\+11 s at dt = 0\.001 s', expected at most 10000000 control periods",
    ),
    ("line-dt-zero", lambda: paths.line([0, 0, 0], I3, [1, 0, 0], 1, 0), r"^dt: got 0, expected a real number > 0$"),
    (
        "line-dt-negative",
        lambda: paths.line([0, 0, 0], I3, [1, 0, 0], 1, -1e-3),
        r"^dt: got -0\.001, expected a real number > 0$",
    ),
    (
        "line-dt-nan",
        lambda: paths.line([0, 0, 0], I3, [1, 0, 0], 1, math.nan),
        r"^dt: got nan, expected a finite real number > 0$",
    ),
    (
        "line-dt-text",
        lambda: paths.line([0, 0, 0], I3, [1, 0, 0], 1, "1ms"),
        r"^dt: got '1ms', expected a real number > 0$",
    ),
    (
        "line-same-point",
        lambda: paths.line([0, 0, 0], I3, [0, 0, 0], 1, 1e-3),
        r"^path\.to: got \[0\.0, 0\.0, 0\.0\], expected a point different from the start position$",
    ),
    (
        "line-too-far",
        lambda: paths.line([0, 0, 0], I3, [1e308, 1e308, 0], 1, 1e-3),
        r"^path\.to: got .*expected a point at a finite distance from the start position$",
    ),
    (
        "line-rotation",
        lambda: paths.line([0, 0, 0], 2 * I3, [1, 0, 0], 1, 1e-3),
        r"^path\.start_rotation: got .*expected an orthonormal 3x3 matrix with determinant \+1$",
    ),
    (
        "line-rotate-short",
        lambda: paths.line([0, 0, 0], I3, [1, 0, 0], 1, 1e-3, [1, 2]),
        r"^path\.rotate: got \[1, 2\], expected a list of 3 real numbers \(got length 2\)$",
    ),
    (
        "circle-normal-zero",
        lambda: paths.circle([0, 0, 0], I3, 1, [0, 0, 0], 1, 1e-3),
        r"^path\.normal: got \[0\.0, 0\.0, 0\.0\], expected a non-zero vector$",
    ),
    (
        "circle-center-at-start",
        lambda: paths.circle([0, 0, 0], I3, 1, [0, 0, 1], 1, 1e-3, 1, [0, 0, 5]),
        r"^path\.center: got \[0\.0, 0\.0, 5\.0\], expected a centre away from the start position$",
    ),
    (
        "circle-radius-huge",
        lambda: paths.circle([0, 0, 0], I3, 1e308, [0, 0, 1], 1, 1e-3),
        r"^path\.duration: got 'inf s at dt = 0\.001 s', expected at most 10000000",
    ),
    (
        "circle-turns-huge",
        lambda: paths.circle([0, 0, 0], I3, 1, [0, 0, 1], 1, 1e-3, 1e300),
        r"^path\.duration: got .*expected at most 10000000 control periods",
    ),
    (
        "circle-turns-zero",
        lambda: paths.circle([0, 0, 0], I3, 1, [0, 0, 1], 1, 1e-3, 0),
        r"^path\.turns: got 0, expected a real number > 0$",
    ),
    (
        "circle-dt-zero",
        lambda: paths.circle([0, 0, 0], I3, 1, [0, 0, 1], 1, 0),
        r"^dt: got 0, expected a real number > 0$",
    ),
    (
        "samples-ragged",
        lambda: paths.from_samples([0, 1], [[1, 2], [3]], np.zeros((2, 3)), 1e-3),
        r"^path\.positions: got \[\[1, 2\], \[3\]\], expected a \(K, 3\) array of numbers",
    ),
    (
        "samples-text",
        lambda: paths.from_samples([0, 1], np.zeros((2, 3)), "ab", 1e-3),
        r"^path\.axis_angles: got 'ab', expected a \(K, 3\) array of numbers",
    ),
    (
        "samples-times-scalar",
        lambda: paths.from_samples(5, np.zeros((1, 3)), np.zeros((1, 3)), 1e-3),
        r"^path\.t: got 5, expected a list of real numbers$",
    ),
    (
        "samples-times-decreasing",
        lambda: paths.from_samples([0, 1, 0.5], np.zeros((3, 3)), np.zeros((3, 3)), 1e-3),
        r"^path\.t: got \[0\.0, 1\.0, 0\.5\], expected strictly increasing times starting at 0$",
    ),
    (
        "samples-times-nan",
        lambda: paths.from_samples([0, math.nan], np.zeros((2, 3)), np.zeros((2, 3)), 1e-3),
        r"^path\.t\[1\]: got nan, expected a finite real number$",
    ),
    (
        "samples-position-inf",
        lambda: paths.from_samples([0, 1], [[0, 0, 0], [0, 0, math.inf]], np.zeros((2, 3)), 1e-3),
        r"^path\.file: got 'non-finite value', expected finite numbers in every row$",
    ),
    (
        "samples-too-long",
        lambda: paths.from_samples([0, 1e12], np.zeros((2, 3)), np.zeros((2, 3)), 1e-3),
        r"^path\.duration: got '1e\+12 s at dt = 0\.001 s', expected at most 10000000",
    ),
    (
        "samples-one-row",
        lambda: paths.from_samples([0], np.zeros((1, 3)), np.zeros((1, 3)), 1e-3),
        r"^path\.file: got .*expected at least 2 rows of t, x, y, z, rx, ry, rz$",
    ),
    (
        "trajectory-nan",
        lambda: paths.Trajectory([0, 1], [[0, 0, 0], [0, 0, math.nan]], [I3, I3]),
        r"^trajectory: got 'a non-finite value', expected times \(K,\)",
    ),
    (
        "trajectory-shapes",
        lambda: paths.Trajectory([0, 1], [[0, 0, 0]], [I3, I3]),
        r"^trajectory: got \(\(2,\), \(1, 3\), \(2, 3, 3\)\), expected times \(K,\), positions \(K, 3\)",
    ),
    (
        "trajectory-text",
        lambda: paths.Trajectory("ab", [[0, 0, 0]], [I3]),
        r"^trajectory\.times: got 'ab', expected times \(K,\)",
    ),
    # solve
    (
        "solve-start-short",
        lambda: solve(R, solvers.DRM(), [1, 2], TARGET),
        r"^start: got \[1, 2\], expected a list of 6 real numbers \(got length 2\)$",
    ),
    (
        "solve-start-outside",
        lambda: solve(R, solvers.DRM(), [200, 0, 0, 0, 0, 0], TARGET),
        r"^start\[0\] \(L0\): got 200\.0, expected a value within the limits \[0, 150\]$",
    ),
    (
        "solve-start-below",
        lambda: solve(R, solvers.DRM(), [50, 0, -1e-9, 0, 0, 0], TARGET),
        r"^start\[2\] \(theta1\): got -1e-09, expected a value within the limits \[0, 1\.5708\]$",
    ),
    (
        "solve-start-nan",
        lambda: solve(R, solvers.DRM(), [math.nan, 0, 0, 0, 0, 0], TARGET),
        r"^start\[0\]: got nan, expected a finite real number$",
    ),
    (
        "solve-start-text",
        lambda: solve(R, solvers.DRM(), "abc", TARGET),
        r"^start: got 'abc', expected a list of 6 real numbers$",
    ),
    (
        "solve-start-none",
        lambda: solve(R, solvers.DRM(), None, TARGET),
        r"^start: got None, expected a list of 6 real numbers$",
    ),
    ("solve-target-none", lambda: solve(R, solvers.DRM(), Q0, None), r"^target: got None, expected a ckik_qp\.Target$"),
    (
        "solve-settings-dict",
        lambda: solve(R, solvers.DRM(), Q0, TARGET, {"dt": 1}),
        r"^settings: got \{'dt': 1\}, expected LoopSettings$",
    ),
    (
        "solve-strategy-name",
        lambda: solve(R, "drm", Q0, TARGET),
        r"^strategy: got 'drm', expected a ckik_qp\.Strategy \(e\.g\. solvers\.create\('drm'\)\)$",
    ),
    (
        "solve-robot-name",
        lambda: solve("paper", solvers.DRM(), Q0, TARGET),
        r"^robot: got 'paper', expected a ckik_qp\.Robot$",
    ),
    # solve_batch
    (
        "batch-starts-1d",
        lambda: solve_batch(R, solvers.DRM, Q0, [TARGET]),
        r"^starts: got \(6,\), expected an array of shape \(B, 6\)$",
    ),
    (
        "batch-starts-ragged",
        lambda: solve_batch(R, solvers.DRM, [Q0, [1]], [TARGET] * 2),
        r"^starts: got \[array.*expected an array of shape \(B, 6\)$",
    ),
    (
        "batch-starts-text",
        lambda: solve_batch(R, solvers.DRM, "abc", [TARGET]),
        r"^starts: got 'abc', expected an array of shape \(B, 6\)$",
    ),
    (
        "batch-starts-nan",
        lambda: solve_batch(R, solvers.DRM, [[math.nan] * 6], [TARGET]),
        r"^starts\[0\]\[0\]: got nan, expected a finite real number$",
    ),
    (
        "batch-starts-outside",
        lambda: solve_batch(R, solvers.DRM, [Q0, [200, 0, 0, 0, 0, 0]], [TARGET] * 2),
        r"^starts\[1\]\[0\] \(L0\): got 200\.0, expected a value within the limits \[0, 150\]$",
    ),
    (
        "batch-targets-count",
        lambda: solve_batch(R, solvers.DRM, [Q0, Q0], [TARGET]),
        r"^targets: got '1 targets', expected one target per start \(2\)$",
    ),
    (
        "batch-targets-type",
        lambda: solve_batch(R, solvers.DRM, [Q0], [5]),
        r"^targets\[0\]: got 5, expected a ckik_qp\.Target$",
    ),
    (
        "batch-targets-none",
        lambda: solve_batch(R, solvers.DRM, [Q0], None),
        r"^targets: got None, expected a list of 1 ckik_qp\.Target, one per start$",
    ),
    (
        "batch-factory",
        lambda: solve_batch(R, 5, [Q0], [TARGET]),
        r"^make_strategy: got 5, expected a function returning a fresh Strategy",
    ),
    (
        "batch-factory-result",
        lambda: solve_batch(R, lambda: "drm", [Q0], [TARGET]),
        r"^make_strategy\(\): got 'drm', expected a ckik_qp\.Strategy$",
    ),
    (
        "batch-settings",
        lambda: solve_batch(R, solvers.DRM, [Q0], [TARGET], 5),
        r"^settings: got 5, expected LoopSettings$",
    ),
    # track
    (
        "track-start-short",
        lambda: track(R, solvers.DRM(), [1], _line()),
        r"^start: got \[1\], expected a list of 6 real numbers \(got length 1\)$",
    ),
    (
        "track-start-outside",
        lambda: track(R, solvers.DRM(), [50, 0, 2, 0, 0, 0], _line()),
        r"^start\[2\] \(theta1\): got 2\.0, expected a value within the limits",
    ),
    (
        "track-trajectory-none",
        lambda: track(R, solvers.DRM(), Q0, None),
        r"^trajectory: got None, expected a ckik_qp\.model\.paths\.Trajectory",
    ),
    (
        "track-dt-mismatch",
        lambda: track(R, solvers.DRM(), Q0, _line(2e-3)),
        r"^trajectory: got 'sampled every 0\.002 s', expected samples every settings\.dt = 0\.001 s$",
    ),
    ("track-strategy-none", lambda: track(R, None, Q0, _line()), r"^strategy: got None, expected a ckik_qp\.Strategy"),
]


@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")  # target-configuration-overflow
@pytest.mark.parametrize(("make", "message"), [(t, m) for _, t, m in BAD_PYTHON], ids=[n for n, _, _ in BAD_PYTHON])
def test_bad_python_input_raises_a_project_exception_naming_it(make, message):
    with pytest.raises(InvalidInput, match=message):
        make()


def test_unknown_names_are_key_errors_too():
    """``UnknownName`` is both an ``InvalidInput`` and a ``KeyError`` (``except KeyError`` keeps working)."""
    with pytest.raises(KeyError, match=r"^strategy: got 'drn'"):
        solvers.create("drn")
    with pytest.raises(UnknownName):
        create_backend("gurobi")


def test_a_missing_optional_backend_says_how_to_install_it(monkeypatch):
    """With proxsuite absent, asking for ``proxqp`` names the pip command, and other errors list it too."""
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "proxsuite" else real(name, *a))
    assert "proxqp" not in qp_module.installed_backends()
    missing = r"\('proxqp' is supported but not installed: pip install proxsuite\)$"
    with pytest.raises(UnknownName, match=r"^backend: got 'proxqp', expected one of 'daqp', .*" + missing):
        solvers.HQP(backend="proxqp")
    with pytest.raises(UnknownName, match=r"also supported once installed: proxqp \(pip install proxsuite\)\)$"):
        create_backend("gurobi")


# ============================================================ injected faults, every loop
class Faulty(Strategy):
    """DRM for ``after`` iterations, then the fault ``mode`` (a test strategy)."""

    name = "faulty"
    summary = "DRM, then an injected fault"

    def __init__(self, *, damping: float = 1e-6, mode: str = "nan", after: int = 3) -> None:
        super().__init__(damping=damping)
        self.mode = mode
        self.after = after
        self.calls = 0
        self.inner = solvers.DRM(damping=damping)

    def reset(self, robot: Robot) -> None:
        self.calls = 0

    def compute(self, problem: StepProblem) -> Any:
        self.calls += 1
        if self.calls <= self.after:
            return self.inner.compute(problem)
        n, m = problem.n, self.mode
        if m == "nan":
            return Step(np.full(n, np.nan))
        if m == "inf":
            return Step(np.full(n, -np.inf))
        if m == "one-nan":
            qd = self.inner.compute(problem).qd.copy()
            qd[2] = np.nan
            return Step(qd)
        if m == "qp-error":
            raise QPError("fake", "primal infeasible", None)
        if m == "linalg":
            raise np.linalg.LinAlgError("singular matrix")
        if m == "floating-point":
            raise FloatingPointError("overflow encountered")
        if m == "long":
            return Step(np.zeros(n + 1))
        if m == "2d":
            return Step(np.zeros((n, 1)))
        if m == "list":
            return Step([0.0] * n)
        if m == "text":
            return Step(np.array(["0"] * n))
        if m == "none":
            return None
        if m == "tuple":
            return (np.zeros(n), None)
        if m == "held":
            return Step(np.zeros(n), held=np.zeros(2, bool))
        if m == "raise":
            raise RuntimeError("bug in the strategy")
        raise AssertionError(m)


#: (mode, failure, status pattern) of every injected fault that must end the run cleanly.
FAULTS: list[tuple[str, Failure, str]] = [
    ("nan", Failure.NON_FINITE, r"^ok$"),
    ("inf", Failure.NON_FINITE, r"^ok$"),
    ("one-nan", Failure.NON_FINITE, r"^ok$"),
    ("qp-error", Failure.QP_FAILED, r"^fake: primal infeasible$"),
    ("linalg", Failure.NON_FINITE, r"^LinAlgError: singular matrix$"),
    ("floating-point", Failure.NON_FINITE, r"^FloatingPointError: overflow encountered$"),
    ("long", Failure.NON_FINITE, r"^strategy returned a velocity of shape \(7,\), not \(6,\)$"),
    ("2d", Failure.NON_FINITE, r"^strategy returned a velocity of shape \(6, 1\), not \(6,\)$"),
    ("list", Failure.NON_FINITE, r"^strategy returned a velocity of type list, not a real array$"),
    ("text", Failure.NON_FINITE, r"^strategy returned a velocity of type ndarray, not a real array$"),
    ("none", Failure.NON_FINITE, r"^strategy returned NoneType, not a Step$"),
    ("tuple", Failure.NON_FINITE, r"^strategy returned tuple, not a Step$"),
    ("held", Failure.NON_FINITE, r"^strategy returned a held mask of shape \(2,\), not \(6,\)$"),
]
_IDS = [f[0] for f in FAULTS]


@pytest.mark.parametrize(("mode", "failure", "status"), FAULTS, ids=_IDS)
def test_fault_in_the_single_trial_loop_ends_the_run(mode, failure, status):
    res = solve(R, Faulty(mode=mode), Q0, TARGET, SHORT)
    assert res.failure is failure and not res.converged
    assert re.match(status, res.status), res.status
    assert res.iterations == 3  # the three good updates, none after the fault
    assert np.isfinite(res.configuration).all()
    assert res.trace is not None and res.trace.q.shape == (4, 6)
    assert R.check_configuration(res.configuration) is not None  # still within the limits


@pytest.mark.parametrize(("mode", "failure", "status"), FAULTS, ids=_IDS)
def test_fault_in_the_batched_python_path_ends_that_trial_like_the_loop(mode, failure, status):
    """Three trials, the fault in the middle one only: the others run on, as they would alone."""
    modes = iter(["none-yet", mode, "none-yet"])

    def make() -> Strategy:
        m = next(modes)
        return Faulty(mode=m) if m != "none-yet" else Faulty(mode="nan", after=10**6)

    starts = [Q0 + np.array([k, 0, 0, 0, 0, 0]) for k in (0.0, 1.0, 2.0)]
    batch = solve_batch(R, make, starts, [TARGET] * 3, SHORT)
    assert not batch.compiled
    assert batch.failure[1] is failure and re.match(status, batch.status[1]), batch.status[1]
    assert batch.iterations[1] == 3
    for i in (0, 2):
        alone = solve(R, solvers.DRM(), starts[i], TARGET, SHORT)
        assert batch.failure[i] is alone.failure and batch.iterations[i] == alone.iterations
        np.testing.assert_array_equal(batch.configuration[i], alone.configuration)


@pytest.mark.parametrize(("mode", "failure", "status"), FAULTS, ids=_IDS)
def test_fault_in_the_tracking_loop_stops_it_early_and_says_why(mode, failure, status):
    res = track(R, Faulty(mode=mode), Q0, _line(), SHORT)
    assert res.failure is failure and not res.completed
    assert re.match(status, res.status), res.status
    assert res.periods == 3 and res.trace.q.shape[0] == 4
    assert math.isfinite(res.max_position_error)


def test_a_strategy_bug_propagates_from_solve_but_not_from_a_batch():
    """Any other exception is a bug in the strategy: ``solve`` raises it; a batch records it for that trial
    alone (the other trials still run), and the sweep engines store it as an error row."""
    with pytest.raises(RuntimeError, match="bug in the strategy"):
        solve(R, Faulty(mode="raise"), Q0, TARGET, SHORT)
    made = iter([Faulty(mode="raise"), solvers.create("drm"), solvers.create("drm")])
    b = solve_batch(R, lambda: next(made), [Q0, Q0], [TARGET, TARGET], SHORT)
    assert b.errors[0] is not None and b.errors[0].startswith("RuntimeError: bug in the strategy")
    assert b.errors[1] is None and b.failure[0] is None and b.iterations[1] > 0


class _PoisonedAdvance:
    """Wraps the engine's ``advance_trial`` (update, then evaluation): from update ``after`` on, the
    segment lengths the run reads are NaN, so the evaluation after that update is NaN."""

    def __init__(self, real: Callable[..., Any], after: int) -> None:
        self.real, self.after, self.calls = real, after, 0

    def __call__(self, c, lim, *rest):  # type: ignore[no-untyped-def]
        self.calls += 1
        if self.calls >= self.after:
            lim.lengths[:] = np.nan
        return self.real(c, lim, *rest)


@pytest.mark.parametrize("name", solvers.available())
def test_a_non_finite_jacobian_ends_the_run_as_non_finite(monkeypatch, name):
    """The real kernel computes a NaN Jacobian and pose error at the 5th evaluation; the Python loop stops there
    (the compiled loop is checked the same way without numba, below)."""
    real_advance = ik_engine.advance_trial
    monkeypatch.setattr(ik_engine, "advance_trial", _PoisonedAdvance(real_advance, 4))
    res = solve(R, solvers.create(name), Q0, TARGET, SHORT, compiled=False)
    assert res.failure is Failure.NON_FINITE and res.iterations == 4
    monkeypatch.setattr(ik_engine, "advance_trial", _PoisonedAdvance(real_advance, 4))
    b = solve_batch(R, lambda: solvers.create(name), [Q0], [TARGET], SHORT, compiled=False)
    assert b.failure[0] is Failure.NON_FINITE and b.iterations[0] == 4
    monkeypatch.setattr(ik_engine, "advance_trial", _PoisonedAdvance(real_advance, 4))
    tr = track(R, solvers.create(name), Q0, _line(), SHORT, compiled=False)
    assert tr.failure is Failure.NON_FINITE and tr.periods == 4


#: Robots whose numbers overflow: the pose error at the start is infinite (no patching needed).
OVERFLOW = [
    ("length-1e308", Robot((Segment(1e308),), gripper=1e308, name="overflow"), [0.0, 0.0, 0.5, 0.0]),
    ("length-1e200", Robot((Segment(1e200),), gripper=1e200, feed_limits=(0, 1e200), name="huge"), [1e199, 0, 0.5, 0]),
]


@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning", "ignore:invalid value:RuntimeWarning")
@pytest.mark.parametrize("name", solvers.available())
@pytest.mark.parametrize(("label", "robot", "start"), OVERFLOW, ids=[o[0] for o in OVERFLOW])
def test_overflowing_numbers_end_every_engine_as_non_finite(name, label, robot, start):
    """Real overflow inside the compiled kernels, the Python path and the loop: the same clean ending."""
    target = Target([0.0, 0.0, 0.0], I3)
    res = solve(robot, solvers.create(name), start, target, SHORT)
    assert res.failure is Failure.NON_FINITE and res.iterations == 0
    for compiled in (True, False):
        b = solve_batch(robot, lambda: solvers.create(name), [start, start], [target] * 2, SHORT, compiled=compiled)
        assert b.failure == (Failure.NON_FINITE,) * 2 and list(b.iterations) == [0, 0]


#: Run in a fresh interpreter with CKIK_NO_NUMBA=1: the compiled path's kernels are then
#: Python functions, so a fault can be injected into the very code the batch loop runs.
_COMPILED_PATH_SCRIPT = r"""
import json, numpy as np, solvers
import ckik_qp.ik.batch as batch, ckik_qp.ik.rules as rules, solvers.drm as drm_module
from ckik_qp import LoopSettings, Target, paper, solve
from ckik_qp.compiled import HAVE_NUMBA
R = paper(); Q0 = np.array([50.0, 0.0, 0.5, 0.0, 0.5, 0.0])
T = Target.from_configuration(R, [55.0, 0.1, 0.6, 0.1, 0.6, 0.1]); S = LoopSettings(max_iterations=20)
real_drm, real_eval = drm_module.drm_velocity, rules.evaluate
out = {"numba": HAVE_NUMBA}

def poison_velocity(value, after):
    calls = [0]
    def drm_velocity(*args):
        s = real_drm(*args)
        calls[0] += 1
        if calls[0] > after:
            args[11][1] = value  # qd, the output argument
        return s
    return drm_velocity

def poison_evaluate(after):
    calls = [0]
    def evaluate(q, lengths, *rest):
        calls[0] += 1
        return real_eval(q, np.full_like(lengths, np.nan) if calls[0] > after else lengths, *rest)
    return evaluate

for label, value in (("nan-velocity", np.nan), ("inf-velocity", np.inf)):
    drm_module.drm_velocity = poison_velocity(value, 3)
    b = batch.solve_batch(R, solvers.DRM, [Q0], [T], S)
    drm_module.drm_velocity = poison_velocity(value, 3)
    r = solve(R, solvers.DRM(), Q0, T, S, compiled=False)
    out[label] = [b.compiled, str(b.failure[0]), int(b.iterations[0]), str(r.failure), r.iterations]
drm_module.drm_velocity = real_drm
rules.evaluate = poison_evaluate(4)
b = batch.solve_batch(R, solvers.DRM, [Q0], [T], S)
rules.evaluate = poison_evaluate(4)
r = solve(R, solvers.DRM(), Q0, T, S, compiled=False)
out["nan-jacobian"] = [b.compiled, str(b.failure[0]), int(b.iterations[0]), str(r.failure), r.iterations]
rules.evaluate = real_eval

# a QP failure inside the fused, compiled HQP step (backend "activeset") at its 4th call
import solvers.hqp as hqp_module
from ckik_qp.qp.activeset import MAX_ITERATIONS
real_step = hqp_module.hqp_step

def failing_step(after):
    calls = [0]
    def hqp_step(q, J, v, w, lower, upper, qd_max, dt, rho, lam, hard, out, held, vel, state, ws):
        calls[0] += 1
        res = real_step(q, J, v, w, lower, upper, qd_max, dt, rho, lam, hard, out, held, vel, state, ws)
        if calls[0] <= after:
            return res
        state[0], state[1] = hqp_module.STEP_LEVEL1_FAILED, MAX_ITERATIONS
        out[:] = np.nan
        return 1.0, hqp_module.STEP_LEVEL1_FAILED, MAX_ITERATIONS, -1, res[4], 0, 0
    return hqp_step

hqp_module.hqp_step = failing_step(3)
b = batch.solve_batch(R, lambda: solvers.HQP(backend="activeset"), [Q0], [T], S)
hqp_module.hqp_step = failing_step(3)
r = solve(R, solvers.HQP(backend="activeset"), Q0, T, S, compiled=False)
out["qp-failure"] = [b.compiled, str(b.failure[0]), int(b.iterations[0]), str(r.failure), r.iterations,
                     b.status[0] == r.status, r.status]
print(json.dumps(out))
"""


def test_faults_in_the_compiled_path_end_the_trial_like_the_loop():
    """NaN/inf velocity, NaN Jacobian and a failing fused HQP step, injected into the compiled batch loop."""
    env = {**os.environ, "CKIK_NO_NUMBA": "1"}
    proc = subprocess.run(
        [sys.executable, "-c", _COMPILED_PATH_SCRIPT], cwd=ROOT, env=env, capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out.pop("numba") is False
    qp = out.pop("qp-failure")
    assert out == {
        "nan-velocity": [True, "non_finite", 3, "non_finite", 3],
        "inf-velocity": [True, "non_finite", 3, "non_finite", 3],
        "nan-jacobian": [True, "non_finite", 4, "non_finite", 4],
    }
    assert qp[:6] == [True, "qp_failed", 3, "qp_failed", 3, True], qp  # same ending and status in both engines
    assert qp[6].startswith("activeset: level 1: "), qp


# ---------------------------------------------------------------- a QP backend returning garbage
def _garbage(kind: str) -> Callable[..., Any]:
    def _solve(self: QPBackend, problem: QPProblem, setup: bool, settings: Any) -> Any:
        n = problem.n
        if kind == "nan":
            return RawResult(np.full(n, np.nan), QPStatus.SOLVED, "optimal")
        if kind == "short":
            return RawResult(np.zeros(n - 1), QPStatus.SOLVED, "optimal")
        if kind == "outside":
            return RawResult(problem.ub + 10.0, QPStatus.SOLVED, "optimal")
        if kind == "text":
            return RawResult("solution", QPStatus.SOLVED, "optimal")
        if kind == "none":
            return None
        if kind == "status-string":
            return RawResult(np.zeros(n), "solved", "optimal")
        if kind == "raises":
            raise RuntimeError("segmentation fault avoided")
        if kind == "infeasible":
            return RawResult(np.zeros(n), QPStatus.INFEASIBLE, "primal infeasible")
        raise AssertionError(kind)

    return _solve


#: (garbage, the status the QP layer reports for it).
GARBAGE = [
    ("nan", r"optimal \(non-finite solution\)"),
    ("short", r"optimal \(no solution vector\)"),
    ("outside", r"optimal \(bound violated by 10 > "),
    ("text", r"optimal \(no solution vector\)"),
    ("none", r"adapter returned None, not a RawResult with a QPStatus"),
    ("status-string", r"adapter returned RawResult\(.*, not a RawResult with a QPStatus"),
    ("raises", r"RuntimeError: segmentation fault avoided"),
    ("infeasible", r"primal infeasible"),
]


@pytest.mark.parametrize(("kind", "status"), GARBAGE, ids=[g[0] for g in GARBAGE])
def test_a_backend_returning_garbage_is_a_reported_failure_never_a_crash(monkeypatch, kind, status):
    from ckik_qp.qp.backends.daqp import DAQPBackend

    monkeypatch.setattr(DAQPBackend, "_solve", _garbage(kind))
    problem = QPProblem.least_squares(np.eye(2), np.ones(2), 0.1, -np.ones(2), np.ones(2))
    sol = create_backend("daqp").solve(problem)
    assert not sol.found and re.search(status, sol.status), sol.status
    with pytest.raises(QPError, match=rf"^QP backend 'daqp' failed with status ['\"].*{status}"):
        sol.raise_if_failed(problem)
    # in the loops: the run ends as qp_failed with the backend's name and status
    res = solve(R, solvers.HQP(backend="daqp"), Q0, TARGET, SHORT)
    assert res.failure is Failure.QP_FAILED and res.iterations == 0
    assert res.status.startswith("daqp: level 1: ") and re.search(status, res.status), res.status
    b = solve_batch(R, lambda: solvers.HQP(backend="daqp"), [Q0, Q0], [TARGET] * 2, SHORT)
    assert b.failure == (Failure.QP_FAILED,) * 2 and b.status == (res.status,) * 2
    tr = track(R, solvers.HQP(backend="daqp"), Q0, _line(), SHORT)
    assert tr.failure is Failure.QP_FAILED and tr.status == res.status


# ====================================================================== the sweep engine
SWEEP = """
name: faults
robot: paper
settings: {max_iterations: 40}
strategies: [drm, {name: faulty, mode: raise, after: 5, label: faulty}]
sampler: {kind: uniform}
seed: 5
trials: 6
"""


def _rows(df):  # type: ignore[no-untyped-def]
    return df.drop(columns=list(TIMING_COLUMNS)).sort_values("key").reset_index(drop=True)


def test_the_batched_sweep_engine_records_a_raising_trial_as_error_and_runs_the_rest(tmp_path, monkeypatch):
    """``run_batch`` (the default engine): a trial whose strategy raises is an ``error`` row; nothing else changes."""
    import pandas as pd

    monkeypatch.setitem(solvers.REGISTRY._classes, "faulty", Faulty)
    starts = {}

    class SometimesFaulty(Faulty):
        """Raises only for the trial whose start is the third pair's."""

        def compute(self, problem: StepProblem) -> Any:
            if self.calls == 0:  # the first step sees the start: is this the bad trial?
                self.bad = tuple(problem.q) == starts["bad"]
            if self.bad and self.calls >= self.after:
                raise RuntimeError("bug in the strategy")
            self.calls += 1
            return self.inner.compute(problem)

    monkeypatch.setitem(solvers.REGISTRY._classes, "faulty", SometimesFaulty)
    config = parse_sweep(parse_yaml(SWEEP), "faults.yaml")
    pair = config.sampler.pairs(6, 5)[2]
    starts["bad"] = tuple(pair.start)
    loop_rows, batch_rows = {}, {}
    for engine, store in ((engine_module.run_chunk, loop_rows), (engine_module.run_batch, batch_rows)):
        out = tmp_path / engine.__name__
        summary = run_sweep(config, out, workers=0, quiet=True, engine=engine)
        store["summary"], store["df"] = summary, load_trials(out)
    for r in (loop_rows, batch_rows):
        s, df = r["summary"], r["df"]
        assert s.computed == 12 and s.errors == 1
        bad = df[df["failure"] == "error"]
        assert list(bad["trial"]) == [2] and list(bad["strategy"]) == ["faulty"]
        assert list(bad["status"]) == ["RuntimeError: bug in the strategy"]
        good = df[df["failure"] != "error"]
        assert len(good) == 11 and good["final_configuration"].map(len).eq(6).all()
    pd.testing.assert_frame_equal(_rows(loop_rows["df"]), _rows(batch_rows["df"]))


@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning", "ignore:invalid value:RuntimeWarning")
def test_a_sweep_of_overflowing_trials_stores_non_finite_rows(tmp_path):
    """Numerical failures are outcomes (``non_finite``), not errors, in both engines."""
    text = SWEEP.replace("robot: paper", "robot: {segments: [{length: 1.0e200}], gripper: 1.0e200}").replace(
        "strategies: [drm, {name: faulty, mode: raise, after: 5, label: faulty}]", "strategies: [crmrc, drm, sns]"
    )
    config = parse_sweep(parse_yaml(text), "overflow.yaml")
    frames = []
    for engine in (engine_module.run_chunk, engine_module.run_batch):
        out = tmp_path / engine.__name__
        summary = run_sweep(config, out, workers=0, quiet=True, engine=engine)
        assert summary.computed == 18 and summary.errors == 0
        df = load_trials(out)
        assert (df["failure"] == "non_finite").all() and (df["iterations"] == 0).all()
        frames.append(_rows(df))
    import pandas as pd

    pd.testing.assert_frame_equal(frames[0], frames[1])


# ================================================= straight configurations and every limit
def _boundary_starts(robot: Robot) -> list[tuple[str, np.ndarray]]:
    """Straight (every theta = 0) and every bounded variable at each of its limits, alone and all at once."""
    base = np.zeros(robot.n)
    base[0] = 0.5 * (robot.lower[0] + robot.upper[0])
    out = [("straight", base.copy())]
    for i in np.flatnonzero(robot.bounded):
        for side, value in (("lower", robot.lower[i]), ("upper", robot.upper[i])):
            q = base.copy()
            q[i] = value
            out.append((f"{robot.names[i]}-{side}", q))
    out.append(("all-upper", np.where(robot.bounded, robot.upper, 0.3)))
    out.append(("all-lower", np.where(robot.bounded, robot.lower, -0.3)))
    return out


_STARTS = [(name, label, q) for name, robot in ROBOTS.items() for label, q in _boundary_starts(robot)]
GUARDED = ("drm", "hqp", "sns")  # strategies that must never need the loop's clamp


@pytest.mark.parametrize("strategy", solvers.available())
@pytest.mark.parametrize(("robot_name", "label", "start"), _STARTS, ids=[f"{r}-{lab}" for r, lab, _ in _STARTS])
def test_straight_and_limit_starts_run_cleanly_in_both_engines(strategy, robot_name, label, start):
    """From every boundary start, towards a nearby interior pose: no exception, finite, within the limits."""
    robot = ROBOTS[robot_name]
    mid = np.full(robot.n, 0.2)
    b = robot.bounded
    mid[b] = 0.5 * (robot.lower[b] + robot.upper[b])
    target = Target.from_configuration(robot, start + 0.15 * (mid - start))
    settings = LoopSettings(max_iterations=60)
    res = solve(robot, solvers.create(strategy), start, target, settings, record_trace=False)
    assert res.failure in (None, Failure.MAX_ITERATIONS, Failure.STALLED), (res.failure, res.status)
    assert np.isfinite(res.configuration).all() and np.isfinite(res.position_error)
    robot.check_configuration(res.configuration)
    if strategy in GUARDED:
        assert res.limit_violations == 0, res.max_limit_violation
    b = solve_batch(robot, lambda: solvers.create(strategy), [start], [target], settings)
    assert b.failure[0] is res.failure and b.iterations[0] == res.iterations
    np.testing.assert_array_equal(b.configuration[0], res.configuration)


@pytest.mark.parametrize("strategy", solvers.available())
def test_an_unreachable_target_runs_and_reports_why(strategy):
    """1 m above the base: beyond any configuration. The run ends, not converged, with its reason."""
    target = Target([0.0, 0.0, 1000.0], I3)
    res = solve(R, solvers.create(strategy), Q0, target, LoopSettings(max_iterations=300))
    assert not res.converged and res.failure in (Failure.MAX_ITERATIONS, Failure.STALLED)
    assert res.position_error > 800 and np.isfinite(res.configuration).all()
    R.check_configuration(res.configuration)
    if strategy in GUARDED:
        assert res.limit_violations == 0
