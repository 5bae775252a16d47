"""A strategy's ``loop_defaults``: the loop settings it is designed for, used where the caller sets none.

Issue 14 asks for ``theta = 0`` as a chart boundary by default for the radial
strategy; ``theta_boundary`` is a loop setting, so a strategy declares it in
``loop_defaults`` and every entry point (the API with ``settings=None``, case
files, tracking files, sweeps) applies it under the settings the caller gave.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
import pytest

import solvers
from ckik_qp import LoopSettings, Target, paper, solve
from ckik_qp.exceptions import InvalidInput
from ckik_qp.ik.control import Controller
from ckik_qp.ik.settings import ThetaBoundary
from ckik_qp.ik.strategy import Strategy
from experiments.config.cases import parse_case_file
from experiments.config.sweep import parse_sweep
from experiments.config.tracking import parse_tracking_file
from experiments.plots.case import case_title
from experiments.plots.tracking import tracking_title
from experiments.runner import run_case_file

NAMES = solvers.available()
WITH_DEFAULTS = [n for n in NAMES if solvers.REGISTRY.get(n).loop_defaults]
#: Table III #1 (the paper's Fig. 5): radial's run differs between the two boundaries.
START = [62.7827, 0.4484, 1.4036, 1.9846, 2.0943, -1.0885]
GOAL = [74.0130, 0.0147, 1.0412, 1.4377, 2.0389, 1.7679]


def test_the_radial_strategy_declares_theta_zero_a_chart_boundary():
    assert "radial" in WITH_DEFAULTS
    assert solvers.REGISTRY.get("radial").loop_defaults == {"theta_boundary": "reflect"}


@pytest.mark.parametrize("name", NAMES)
def test_loop_settings_are_the_defaults_of_sec_iv_with_the_strategy_s_over_them_and_the_caller_s_over_both(name):
    cls = solvers.REGISTRY.get(name)
    assert cls.loop_settings() == LoopSettings(**cls.loop_defaults)
    given = {"theta_boundary": "limit", "dt": 2e-3}
    assert cls.loop_settings(given) == LoopSettings(**given)


def test_bad_loop_defaults_are_refused_when_the_class_is_defined():
    with pytest.raises(InvalidInput, match=r"^Wrong\.loop_defaults\.theta_boundary: got 'sideways', expected one of"):

        class Wrong(Strategy):
            loop_defaults: ClassVar[dict[str, Any]] = {"theta_boundary": "sideways"}

    with pytest.raises(
        InvalidInput, match=r"^Unknown\.loop_defaults\.boundary: got 'boundary', expected one of 'damping'"
    ):

        class Unknown(Strategy):
            loop_defaults: ClassVar[dict[str, Any]] = {"boundary": "reflect"}

    with pytest.raises(InvalidInput, match=r"^NotAMapping\.loop_defaults: got 'reflect', expected a mapping"):

        class NotAMapping(Strategy):
            loop_defaults = "reflect"  # type: ignore[assignment]


def test_loop_defaults_cannot_be_changed_afterwards():
    with pytest.raises(TypeError):
        solvers.REGISTRY.get("radial").loop_defaults["theta_boundary"] = "limit"  # type: ignore[index]


def test_loop_settings_name_an_unknown_or_bad_key_the_caller_gave():
    radial = solvers.REGISTRY.get("radial")
    with pytest.raises(InvalidInput, match=r"^settings\.boundary: got 'boundary', expected one of"):
        radial.loop_settings({"boundary": "limit"})
    with pytest.raises(InvalidInput, match=r"^settings\.dt: got -1"):
        radial.loop_settings({"dt": -1})


@pytest.mark.parametrize("name", NAMES)
def test_solve_without_settings_runs_the_strategy_s_own_loop(name):
    """``settings=None`` gives the very run of ``strategy.loop_settings()``, to the last bit."""
    robot = paper()
    target = Target.from_configuration(robot, GOAL)
    implicit = solve(robot, solvers.create(name), START, target)
    explicit = solve(robot, solvers.create(name), START, target, solvers.create(name).loop_settings())
    np.testing.assert_array_equal(implicit.configuration, explicit.configuration)
    assert implicit.iterations == explicit.iterations and implicit.reflections == explicit.reflections


def test_radial_reflects_by_default_and_keeps_a_limit_the_caller_sets():
    robot = paper()
    target = Target.from_configuration(robot, GOAL)
    implicit = solve(robot, solvers.create("radial"), START, target)
    reflect = solve(robot, solvers.create("radial"), START, target, LoopSettings(theta_boundary="reflect"))
    limit = solve(robot, solvers.create("radial"), START, target, LoopSettings())
    np.testing.assert_array_equal(implicit.configuration, reflect.configuration)
    assert implicit.iterations == reflect.iterations
    assert implicit.iterations != limit.iterations  # the boundary changes this run: the check above can fail


def test_a_controller_without_settings_takes_the_strategy_s():
    assert Controller(paper(), "radial").settings.theta_boundary is ThetaBoundary.REFLECT
    assert Controller(paper(), "drm").settings == LoopSettings()
    assert Controller(paper(), "radial", LoopSettings()).settings.theta_boundary is ThetaBoundary.LIMIT


def _case_file(settings: dict[str, Any]) -> dict[str, Any]:
    return {
        "settings": settings,
        "strategies": list(NAMES),
        "cases": [{"name": "#1", "start": START, "target": {"configuration": GOAL}}],
    }


@pytest.mark.parametrize(("given", "boundary_of_radial"), [({}, "reflect"), ({"theta_boundary": "limit"}, "limit")])
def test_a_case_file_runs_each_strategy_with_its_loop_defaults_under_the_file_s(given, boundary_of_radial):
    cf = parse_case_file(_case_file({"max_iterations": 200, **given}))
    records = run_case_file(cf, record_trace=False, warm_up=False)
    for rec in records:
        assert rec.settings is not None and rec.settings.max_iterations == 200
        want = boundary_of_radial if rec.label in WITH_DEFAULTS else "limit"
        assert rec.settings.theta_boundary.value == want, rec.label
    radial = next(r for r in records if r.label == "radial")
    again = solve(cf.robot, solvers.create("radial"), START, cf.cases[0].target, radial.settings)
    np.testing.assert_array_equal(radial.result.configuration, again.configuration)


def test_the_case_title_marks_a_strategy_that_ran_with_its_own_boundary():
    cf = parse_case_file(_case_file({"max_iterations": 2}))
    records = run_case_file(cf, record_trace=False, warm_up=False)
    title = case_title(cf.cases[0], cf.settings, records)
    assert "radial (theta_boundary = reflect)" in title and "theta_boundary = limit" in title
    assert "drm (theta" not in title


def _sweep(settings: dict[str, Any], grid: dict[str, Any] | None = None) -> dict[str, Any]:
    return {
        "name": "s",
        "robot": "paper",
        "settings": settings,
        "strategies": ["radial", "drm"],
        "grid": grid or {},
        "sampler": {"kind": "uniform"},
        "seed": 1,
        "trials": 2,
    }


def test_a_sweep_runs_each_strategy_with_its_loop_defaults_unless_the_config_or_the_grid_sets_them():
    boundary = {
        (r.strategy.label, r.point.index): r.settings.theta_boundary.value for r in parse_sweep(_sweep({})).runs()
    }
    assert boundary == {("radial", 0): "reflect", ("drm", 0): "limit"}
    given = parse_sweep(_sweep({"theta_boundary": "limit", "dt": 2e-3})).runs()
    assert {r.settings.theta_boundary.value for r in given} == {"limit"} and {r.settings.dt for r in given} == {2e-3}
    grid = parse_sweep(_sweep({}, {"settings.theta_boundary": ["limit", "reflect"]})).runs()
    assert [(r.strategy.label, r.settings.theta_boundary.value) for r in grid] == [
        ("radial", "limit"),
        ("drm", "limit"),
        ("radial", "reflect"),
        ("drm", "reflect"),
    ]


def test_the_sweep_fingerprint_does_not_change_for_strategies_without_loop_defaults():
    """Stores of sweeps made before ``loop_defaults`` existed resume: the fingerprint is of the config's settings."""
    a = parse_sweep(_sweep({}))
    b = parse_sweep({**_sweep({}), "strategies": ["drm"]})
    assert a.fingerprint() == b.fingerprint()


def test_a_tracking_file_runs_each_strategy_with_its_loop_defaults_under_the_file_s():
    data = {
        "settings": {"dt": 1e-3},
        "strategies": ["radial", "drm"],
        "paths": [{"name": "up", "start": START, "path": {"type": "line", "by": [0, 0, 1], "speed": 20}}],
    }
    tf = parse_tracking_file(data)
    assert {s.label: tf.settings_for(s).theta_boundary.value for s in tf.strategies} == {
        "radial": "reflect",
        "drm": "limit",
    }
    kept = parse_tracking_file(data, overrides={"theta_boundary": "limit"})
    assert {kept.settings_for(s).theta_boundary.value for s in kept.strategies} == {"limit"}
    title = tracking_title("up", tf.settings, ["drm", "radial"], {"radial": "reflect", "drm": "limit"})
    assert "drm, radial (theta_boundary = reflect)" in title


def test_reproduce_names_a_strategy_s_own_setting_under_its_header(capsys):
    from experiments.cli import main

    assert main(["reproduce"]) == 0
    out = capsys.readouterr().out
    for name in WITH_DEFAULTS:
        own = solvers.REGISTRY.get(name).loop_defaults
        assert f"{name} runs with " + ", ".join(f"{k} = {v}" for k, v in own.items()) + " (its loop_defaults)" in out
    assert "drm runs with" not in out


def test_a_resumed_sweep_refuses_a_label_whose_runs_would_now_have_other_settings(tmp_path, monkeypatch):
    """A store made before radial reflected by default must not get rows that reflect under the same label."""
    from types import MappingProxyType

    from experiments.sweeps.runner import run_sweep
    from experiments.sweeps.store import Store

    data = {**_sweep({"max_iterations": 20}), "strategies": ["radial", "drm"]}
    radial = solvers.REGISTRY.get("radial")
    monkeypatch.setattr(radial, "loop_defaults", MappingProxyType({}))  # as before it had loop_defaults
    run_sweep(parse_sweep(data), tmp_path, workers=0, quiet=True)
    monkeypatch.undo()
    more = parse_sweep({**data, "trials": 4})
    with pytest.raises(
        InvalidInput,
        match=r"^strategies\[radial\]: got \{'theta_boundary': 'reflect'\}, expected the "
        r"settings its rows at grid point 0 ran with in .*\(theta_boundary = 'limit'\); give it a new label",
    ):
        run_sweep(more, tmp_path, workers=0, quiet=True)
    with Store(tmp_path) as store:
        assert store.count("s") == 4  # nothing written by the refused resume
    summary = run_sweep(parse_sweep({**data, "trials": 4, "strategies": ["drm"]}), tmp_path, workers=0, quiet=True)
    assert summary.computed == 2  # a label whose settings did not change resumes
