"""Every strategy through the contract: the package's registered ones and the example plugin.

For each: the bounds are kept or every guard clip is counted; runs are
deterministic; a batch equals single-trial runs bit for bit; the compiled step
and ``compute`` give the same run; records serialise to JSON; parameters
round-trip through YAML. The list comes from the registry, so a new strategy is
checked without editing this file.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

import solvers
from ckik_qp import LoopSettings, Strategy, solve, solve_batch
from ckik_qp.ik.engine import step_limits
from tests.problems import ROBOTS, random_pairs_half_at_limit

ROOT = Path(__file__).resolve().parent.parent
PLUGIN_DIR = ROOT / "examples" / "custom_strategy"
PLUGIN = "my_strategies:DampedJacobianTranspose"
SPECS = [*solvers.available(), PLUGIN]
SETTINGS = [LoopSettings(max_iterations=300), LoopSettings(max_iterations=300, theta_boundary="reflect")]
TIMING = {"wall_time_s", "time_per_iteration_us"}


@pytest.fixture(autouse=True)
def _plugin_path(monkeypatch):
    monkeypatch.syspath_prepend(str(PLUGIN_DIR))


def _record(res):
    return {k: v for k, v in res.record().items() if k not in TIMING}


def _pairs(robot_name, count=4, seed=11):
    robot = ROBOTS[robot_name]
    starts, targets = random_pairs_half_at_limit(robot, count, seed=seed)
    return robot, starts, targets


@pytest.mark.parametrize("settings", SETTINGS, ids=["limit", "reflect"])
@pytest.mark.parametrize("spec", SPECS)
def test_bounds_kept_or_every_clip_counted(spec, settings):
    robot, starts, targets = _pairs("paper")
    lower, _ = step_limits(robot, settings)
    for start, target in zip(starts, targets, strict=True):
        res = solve(robot, solvers.create(spec), start, target, settings)
        q = res.trace.q
        assert (q >= lower).all() and (q <= robot.upper).all()
        assert res.limit_violations == int(res.trace.clamped.any(axis=1).sum())
        assert (res.max_limit_violation > 0) == (res.limit_violations > 0)


@pytest.mark.parametrize("spec", SPECS)
def test_runs_are_deterministic(spec):
    robot, starts, targets = _pairs("three_segment", count=2)
    for start, target in zip(starts, targets, strict=True):
        a = solve(robot, solvers.create(spec), start, target, SETTINGS[0])
        b = solve(robot, solvers.create(spec), start, target, SETTINGS[0])
        assert _record(a) == _record(b)
        np.testing.assert_array_equal(a.trace.q, b.trace.q)


@pytest.mark.parametrize("settings", SETTINGS, ids=["limit", "reflect"])
@pytest.mark.parametrize("spec", SPECS)
def test_a_batch_equals_single_trials_and_compute_equals_the_compiled_step(spec, settings):
    robot, starts, targets = _pairs("paper", count=6, seed=12)
    batch = solve_batch(robot, lambda: solvers.create(spec), starts, targets, settings)
    compiled = solvers.create(spec).compiled_step() is not None
    assert batch.compiled == compiled
    for i, (start, target) in enumerate(zip(starts, targets, strict=True)):
        single = solve(robot, solvers.create(spec), start, target, settings, record_trace=False)
        python = solve(robot, solvers.create(spec), start, target, settings, record_trace=False, compiled=False)
        assert _record(single) == _record(python)
        assert batch.iterations[i] == single.iterations
        assert batch.failure[i] == single.failure and batch.status[i] == single.status
        np.testing.assert_array_equal(batch.configuration[i], single.configuration)
        for field in ("position_error", "orientation_error", "divergence", "max_limit_violation"):
            assert getattr(batch, field)[i] == getattr(single, field)
        assert batch.limit_violations[i] == single.limit_violations
        assert batch.reflections[i] == single.reflections


@pytest.mark.parametrize("spec", SPECS)
def test_records_serialise_to_json(spec):
    robot, starts, targets = _pairs("paper", count=1)
    record = solve(robot, solvers.create(spec), starts[0], targets[0], SETTINGS[0]).record()
    assert json.loads(json.dumps(record, allow_nan=False)) == record


@pytest.mark.parametrize("spec", SPECS)
def test_parameters_round_trip_through_yaml(spec):
    strategy = solvers.create(spec)
    assert isinstance(strategy, Strategy)
    text = yaml.safe_dump({"strategy": {"name": spec, **strategy.parameters()}})
    again = solvers.create(yaml.safe_load(text)["strategy"])
    assert type(again) is type(strategy) and again.parameters() == strategy.parameters()
    step, step_again = strategy.compiled_step(), again.compiled_step()
    assert (step is None) == (step_again is None)
    if step is not None:
        assert step.params == step_again.params and step.kernel is step_again.kernel


def test_the_plugin_is_registered_under_its_own_name_and_no_package_source_names_it():
    strategy = solvers.create(PLUGIN)
    assert strategy.name == "jt" and solvers.create("jt").name == "jt"  # resolved once, then by name
    assert "jt" not in solvers.available()
    for package in ("ckik_qp", "solvers", "experiments"):
        for path in (ROOT / package).rglob("*.py"):
            text = path.read_text()
            assert "DampedJacobianTranspose" not in text and "my_strategies" not in text, path


@pytest.mark.parametrize("spec", SPECS)
def test_a_state_with_status_ok_reads_ok(spec):
    """The compiled-step ABI: a state whose status entry is STEP_OK decodes to "ok" (callers may skip the decoder)."""
    step = solvers.create(spec).compiled_step()
    if step is None:
        pytest.skip(f"{spec} has no compiled step")
    for n in (4, 6, 8):
        state = np.zeros(step.kernel.state_entries(n))
        assert step.kernel.status_text(state) == "ok"
