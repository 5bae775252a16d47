"""SNS and WLN in the batched engine: compiled, with the single-trial loop's outcomes bit for bit."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

import solvers
from ckik_qp import LoopSettings, solve
from ckik_qp.ik.batch import solve_batch

from .problems import (
    ROBOTS,
    assert_batch_trial_equals_single,
    limit_problem,
    near_limit_pairs,
    random_pairs_half_at_limit,
)

SPECS = [
    "sns",
    {"name": "sns", "saturation": "inherited", "damping": 1e-4},
    "wln",
    {"name": "wln", "scaling": False, "damping": 1e-3},
]


def test_compiled_steps_parameters_and_state_sizes():
    assert solvers.create("sns").compiled_step().params == (1e-6, 0.0)
    assert solvers.create({"name": "sns", "saturation": "inherited"}).compiled_step().params == (1e-6, 1.0)
    assert solvers.create({"name": "wln", "scaling": False}).compiled_step().params == (1e-6, 0.0)
    wln, sns = solvers.create("wln").compiled_step().kernel, solvers.create("sns").compiled_step().kernel
    for n in (4, 6, 8):
        assert wln.state_entries(n) == n + 2  # the status, a "has history" flag and |dH/dq|
        assert sns.state_entries(n) == 1  # the status only


@pytest.mark.parametrize("robot_name", ["paper", "three_segment"])
@pytest.mark.parametrize("spec", SPECS, ids=["sns", "sns-inherited", "wln", "wln-unscaled"])
def test_batch_outcomes_equal_single_trial_loop(robot_name, spec):
    robot = ROBOTS[robot_name]
    far_starts, far_targets = random_pairs_half_at_limit(robot, 8, seed=40)
    near_starts, near_targets = near_limit_pairs(robot, 8, seed=41)
    starts, targets = np.concatenate([far_starts, near_starts]), far_targets + near_targets
    settings = LoopSettings(max_iterations=1000)
    make = lambda: solvers.create(spec)  # noqa: E731
    batch = solve_batch(robot, make, starts, targets, settings)
    assert batch.compiled
    python = solve_batch(robot, make, starts, targets, settings, compiled=False)
    assert not python.compiled
    for i in range(len(starts)):
        single = solve(robot, make(), starts[i], targets[i], settings, record_trace=False, compiled=False)
        assert_batch_trial_equals_single(batch, i, single)
        assert_batch_trial_equals_single(python, i, single)
    assert 0 < batch.converged.sum() < len(starts)  # the sample holds both outcomes


@pytest.mark.parametrize("name", ["sns", "wln"])
def test_batch_equals_loop_with_theta_reflection(name):
    robot = ROBOTS["paper"]
    starts, targets = random_pairs_half_at_limit(robot, 16, seed=70)
    starts[:, 2] = 0.0  # straight first segment: reflections happen
    settings = LoopSettings(max_iterations=600, theta_boundary="reflect")
    make = lambda: solvers.create(name)  # noqa: E731
    batch = solve_batch(robot, make, starts, targets, settings)
    assert batch.compiled
    for i in range(len(starts)):
        single = solve(robot, make(), starts[i], targets[i], settings, record_trace=False, compiled=False)
        assert_batch_trial_equals_single(batch, i, single)
        assert batch.reflections[i] == single.reflections
    assert batch.reflections.sum() > 0


# ----------------------------------------------------------------- without numba

_CHILD = r"""
import json, sys
import numpy as np
import ckik_qp.compiled as k
assert not k.HAVE_NUMBA
sys.path.insert(0, {root!r})
import solvers
from ckik_qp import LoopSettings
from ckik_qp.ik.batch import solve_batch
from tests.problems import ROBOTS, limit_problem, random_pairs_half_at_limit
out = {{"steps": [], "batch": []}}
for name in ("one_segment", "paper", "three_segment"):
    robot = ROBOTS[name]
    for spec in ({{"name": "sns"}}, {{"name": "sns", "saturation": "inherited"}}, {{"name": "wln", "damping": 0.0}}):
        strategy = solvers.create(spec)
        for seed in range(6):
            step = strategy.compute(limit_problem(robot, seed, at_limit=seed % 4))
            out["steps"].append([float(x).hex() for x in (*step.qd, step.scale)])
    for spec in ("sns", "wln"):
        starts, targets = random_pairs_half_at_limit(robot, 4, seed=3)
        res = solve_batch(robot, lambda: solvers.create(spec), starts, targets, LoopSettings(max_iterations=25))
        out["batch"].append([float(x).hex() for x in res.configuration.ravel()] + [int(i) for i in res.iterations])
print(json.dumps(out))
"""


def _numbers(child: bool) -> dict:
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    code = _CHILD.format(root=root)
    if child:
        env = dict(os.environ, CKIK_NO_NUMBA="1")
        run = subprocess.run(
            [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True, cwd=root
        )
        return json.loads(run.stdout)
    out: dict = {"steps": [], "batch": []}
    for name in ("one_segment", "paper", "three_segment"):
        robot = ROBOTS[name]
        for spec in ({"name": "sns"}, {"name": "sns", "saturation": "inherited"}, {"name": "wln", "damping": 0.0}):
            strategy = solvers.create(spec)
            for seed in range(6):
                step = strategy.compute(limit_problem(robot, seed, at_limit=seed % 4))
                out["steps"].append([float(x).hex() for x in (*step.qd, step.scale)])
        for spec in ("sns", "wln"):
            starts, targets = random_pairs_half_at_limit(robot, 4, seed=3)
            res = solve_batch(robot, lambda s=spec: solvers.create(s), starts, targets, LoopSettings(max_iterations=25))
            assert res.compiled
            out["batch"].append([float(x).hex() for x in res.configuration.ravel()] + [int(i) for i in res.iterations])
    return out


def test_kernels_without_numba_give_the_same_numbers():
    # The plain-Python path (CKIK_NO_NUMBA=1) runs the same scalar code: single steps
    # (SNS both modes, WLN with its history) and short batched runs agree bit for bit.
    assert _numbers(child=True) == _numbers(child=False)
